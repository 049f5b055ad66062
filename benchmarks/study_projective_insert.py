"""Study for issue 17's mapping-scaling target: what a projective insert would give against the exact one.

The exact insert (``OccupancyMap.insert_depth``, OctoMap's ``insertPointCloud`` semantics) steps a ray from
the camera to every distinct endpoint voxel, so a frame costs one step per voxel crossed, and frames of
bigger rooms cross many more (``bench_agent.py``: ``ray_work``). A projective insert decides each voxel of
the view frustum up to the sensor's range by projecting points of it into the depth image instead:

* free when its centre is within ``max_range`` of the camera and its centre or one of its 8 corners lies
  in front of the return of the pixel it projects to (depth along the optical axis below the pixel's
  depth): some ray then crosses the voxel before its end; pixels without a return (NaN) decide nothing;
* occupied when a return's point falls in it (the exact insert's discretised endpoints), occupied winning;

then one log-odds update per voxel and frame with OctoMap's default hit / miss probabilities and clamping.
Its work per frame is the voxels of the frustum, the same in every house. This script runs that rule in
numpy on the frames of ``bench_agent.py``'s 26 m2 and 168 m2 episodes and compares it, cell by cell, with
the exact map's band projections (the obstacle and occlusion bands of the default config): the agreement a
C++ projective insert would have, and its work against the exact insert's ray steps. It measures no time
(numpy is not the implementation) and changes nothing in the product.

    .venv/bin/python benchmarks/study_projective_insert.py --json outputs/bench/projective.json
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_agent  # noqa: E402
from _emit import command_line, emit, machine, spread  # noqa: E402
from igv import native_core  # noqa: E402
from igv.config import RunConfig  # noqa: E402
from igv.perception.geometry import back_project, camera_axes, focal_length  # noqa: E402

# octomap::OcTree's defaults (OccupancyMap keeps them): log-odds of P(hit) 0.7, P(miss) 0.4, clamping at
# 0.1192 and 0.971, occupied above 0.5.
HIT, MISS = math.log(0.7 / 0.3), math.log(0.4 / 0.6)
CLAMP_MIN, CLAMP_MAX = math.log(0.1192 / 0.8808), math.log(0.971 / 0.029)
Z_RANGE = (-0.5, 3.0)  # voxel heights decided (the exact insert's clamp mirror covers the same)
# Points of a voxel (in voxels from its centre) projected into the image: the centre and the 8 corners.
SAMPLES = np.array(
    [[0.0, 0.0, 0.0]] + [[a, b, c] for a in (-0.5, 0.5) for b in (-0.5, 0.5) for c in (-0.5, 0.5)]
)


class ProjectiveVoxels:
    """Dense log-odds voxels over the grid's columns and ``Z_RANGE`` (NaN = unknown), fed depth frames by
    the projective rule of the module docstring."""

    def __init__(self, grid, resolution: float) -> None:
        self.res = resolution
        self.i0 = math.floor(grid.origin_x / resolution)
        self.j0 = math.floor(grid.origin_y / resolution)
        self.k0 = math.floor(Z_RANGE[0] / resolution)
        nx = math.floor((grid.origin_x + grid.width * grid.resolution) / resolution) - self.i0 + 1
        ny = math.floor((grid.origin_y + grid.height * grid.resolution) / resolution) - self.j0 + 1
        nz = math.floor(Z_RANGE[1] / resolution) - self.k0 + 1
        self.log_odds = np.full((nx, ny, nz), np.nan)

    def insert(self, depth: np.ndarray, pose: np.ndarray, hfov: float, max_range: float) -> int:
        """Fuses one frame; returns the work: the voxels within range with a point in the image (the view
        frustum's voxels, each projected at 9 points)."""
        h, w = depth.shape
        focal = focal_length(w, hfov)
        forward, right, down = camera_axes(float(pose[3]), float(pose[4]))
        origin = np.asarray(pose[:3], dtype=np.float64)
        occupied = self._endpoints(depth, pose, hfov, max_range)
        idx, centres = self._frustum_box(origin, max_range)
        within = np.linalg.norm(centres - origin, axis=1) <= max_range
        idx, centres = idx[within], centres[within]
        free, seen = np.zeros(len(idx), dtype=bool), np.zeros(len(idx), dtype=bool)
        for offset in SAMPLES * self.res:  # the centre and the 8 corners
            rel = centres + offset - origin
            along = rel @ forward
            ahead = along > 1e-9
            safe = np.where(ahead, along, 1.0)
            u = np.floor(focal * (rel @ right) / safe + 0.5 * w).astype(np.int64)
            v = np.floor(focal * (rel @ down) / safe + 0.5 * h).astype(np.int64)
            inside = ahead & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            pixel = np.full(len(rel), np.nan)
            pixel[inside] = depth[v[inside], u[inside]]
            free |= inside & np.isfinite(pixel) & (pixel > 0) & (along < pixel)
            seen |= inside
        self._update(idx[free], occupied)
        return int(seen.sum())

    def _endpoints(self, depth, pose, hfov, max_range) -> np.ndarray:
        """Distinct voxel indices of the returns within max_range (the exact insert's endpoints)."""
        points = back_project(depth, depth > 0, pose, hfov)
        points = points[np.linalg.norm(points - pose[:3], axis=1) <= max_range]
        return np.unique(self._local(points), axis=0)

    def _frustum_box(self, origin, max_range):
        """Indices (N, 3) and centres (N, 3) of the box's voxels in the cube origin +- max_range."""
        lo = self._local((origin - max_range)[None])[0]
        hi = self._local((origin + max_range)[None])[0]
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, np.array(self.log_odds.shape) - 1)
        axes = [np.arange(a, b + 1) for a, b in zip(lo, hi, strict=True)]
        idx = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        centres = (idx + np.array([self.i0, self.j0, self.k0]) + 0.5) * self.res
        return idx, centres

    def _local(self, points: np.ndarray) -> np.ndarray:
        return np.floor(points / self.res).astype(np.int64) - np.array([self.i0, self.j0, self.k0])

    def _update(self, free: np.ndarray, occupied: np.ndarray) -> None:
        shape = np.array(self.log_odds.shape)
        occupied = occupied[np.all((occupied >= 0) & (occupied < shape), axis=1)]
        flat = self.log_odds.reshape(-1)
        occ = np.ravel_multi_index(occupied.T, self.log_odds.shape)
        fre = np.setdiff1d(np.ravel_multi_index(free.T, self.log_odds.shape), occ)  # occupied wins
        for cells, delta in ((fre, MISS), (occ, HIT)):
            values = np.nan_to_num(flat[cells], nan=0.0) + delta
            flat[cells] = np.clip(values, CLAMP_MIN, CLAMP_MAX)

    def project(self, grid, z_min: float, z_max: float) -> np.ndarray:
        """(H, W) int8 band projection as OccupancyMap.project: 1 occupied, 0 free, -1 unknown."""
        k_lo = math.floor(z_min / self.res) - self.k0
        k_hi = math.floor(z_max / self.res) - self.k0
        band = self.log_odds[:, :, k_lo : k_hi + 1]
        known = np.isfinite(band).any(axis=2)
        occupied = (np.nan_to_num(band, nan=-1.0) > 0.0).any(axis=2)
        columns = np.where(occupied, 1, np.where(known, 0, -1)).astype(np.int8)  # (nx, ny)
        xs = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
        ys = grid.origin_y + (np.arange(grid.height) + 0.5) * grid.resolution
        ci = np.floor(xs / self.res).astype(np.int64) - self.i0
        cj = np.floor(ys / self.res).astype(np.int64) - self.j0
        return columns[ci[None, :], cj[:, None]]


def agreement(exact: np.ndarray, projective: np.ndarray) -> dict:
    """Cell agreement over the cells either map knows, and how the disagreements split."""
    known = (exact >= 0) | (projective >= 0)
    same = (exact == projective) & known
    return {
        "known_cells": int(known.sum()),
        "agreement": round(float(same.sum() / max(int(known.sum()), 1)), 4),
        "exact_free_projective_unknown": int(((exact == 0) & (projective == -1)).sum()),
        "exact_unknown_projective_free": int(((exact == -1) & (projective == 0)).sum()),
        "free_occupied_swaps": int(
            (((exact == 0) & (projective == 1)) | ((exact == 1) & (projective == 0))).sum()
        ),
    }


def study(row: dict, config: RunConfig) -> dict:
    grid, camera = row["_frames"][0][2], row["_setup"].camera
    exact = native_core().mapping.OccupancyMap(grid, config.maps.octree_resolution)
    projective = ProjectiveVoxels(grid, config.maps.octree_resolution)
    ray_steps, voxel_tests = [], []
    for obs, _, _ in row["_frames"]:
        hfov = camera.hfov if obs.hfov is None else obs.hfov
        ray_steps.append(exact.insert_depth(obs.depth, obs.camera, hfov, camera.max_depth).ray_voxels)
        voxel_tests.append(projective.insert(obs.depth, np.asarray(obs.camera), hfov, camera.max_depth))
    bands = {"obstacle": config.maps.obstacle_band, "occlusion": config.maps.occlusion_band}
    return {
        "episode": row["episode"],
        "frames": len(row["_frames"]),
        "exact_ray_voxel_steps": spread(ray_steps),
        "projective_voxel_tests": spread(voxel_tests),
        "bands": {
            name: agreement(np.asarray(exact.project(*band)), projective.project(grid, *band))
            for name, band in bands.items()
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    if not bench_agent.LARGE_HOUSES.exists():
        sys.exit(f"needs {bench_agent.LARGE_HOUSES} (the 168 m2 house)")
    config = RunConfig()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [
            study(bench_agent.run(*e, 200, Path(tmp)), config) for e in (bench_agent.SMALL, bench_agent.LARGE)
        ]
    small, large = rows
    work = {
        key: round(large[key]["median"] / small[key]["median"], 3)
        for key in ("exact_ray_voxel_steps", "projective_voxel_tests")
    }
    for r in rows:
        bands = ", ".join(f"{k} {v['agreement']:.4f}" for k, v in r["bands"].items())
        print(f"{r['episode']}: {r['frames']} frames, cell agreement {bands}")
    print(
        f"work per frame, 168 / 26 m2: exact ray steps {work['exact_ray_voxel_steps']}x, projective voxel "
        f"tests {work['projective_voxel_tests']}x"
    )
    emit(
        {
            "episodes": rows,
            "work_ratio_large_over_small": work,
            "machine": machine(),
            "command": command_line(sys.argv),
        },
        args.json,
    )


if __name__ == "__main__":
    main()
