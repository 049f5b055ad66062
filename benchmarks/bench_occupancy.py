"""OccupancyMap speed: OctoMap insert + incremental 2D projection per 160 x 120 frame on a 20 x 20 m map.

Target (issue 2): insert + projection <= 15 ms per frame at 0.1 m voxels. The reference measured in the same
run is the full re-projection (``project_full``: a walk over every octree leaf in the height band), so the
printed ratio is what the incremental projection saves. Frames are rendered up front by the simulator's
ray caster (``igv._core.sim.BoxWorld``) in a seeded 16 x 16 m box house (floor, outer and inner walls,
furniture), along a scripted loop with the benchmark camera (79 deg HFOV, 0.88 m, depth 0.5-5 m, NaN
outside); rendering is not timed.

    .venv/bin/python benchmarks/bench_occupancy.py --json outputs/bench/bench_occupancy.json
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from igv import native_core
from igv.core.observation import CameraConfig

core = native_core()
TARGET_MS = 15.0
HOUSE = 16.0  # metres, centred in the 20 x 20 m map


def box_house(seed: int) -> np.ndarray:
    """(N, 7) boxes [cx, cy, cz, sx, sy, sz, yaw]: floor, outer walls, two inner walls, furniture."""
    rng = np.random.default_rng(seed)
    h, t, wall = 0.5 * HOUSE, 0.1, 2.6
    boxes = [[0.0, 0.0, -0.05, HOUSE, HOUSE, 0.1, 0.0]]
    boxes += [[0.0, s * h, 0.5 * wall, HOUSE, t, wall, 0.0] for s in (-1, 1)]
    boxes += [[s * h, 0.0, 0.5 * wall, t, HOUSE, wall, 0.0] for s in (-1, 1)]
    boxes += [[-4.0, 5.5, 0.5 * wall, 8.0, t, wall, 0.0], [5.5, -3.0, 0.5 * wall, t, 10.0, wall, 0.0]]
    while len(boxes) < 36:  # furniture off the camera loop (radius 4.5 m around the centre)
        x, y = rng.uniform(-h + 0.6, h - 0.6, size=2)
        if abs(math.hypot(x, y) - 4.5) < 1.2:
            continue
        sx, sy, sz = rng.uniform(0.4, 1.6), rng.uniform(0.4, 1.0), rng.uniform(0.3, 2.0)
        boxes.append([x, y, 0.5 * sz, sx, sy, sz, rng.uniform(-math.pi, math.pi)])
    return np.asarray(boxes, dtype=np.float64)


def render_frames(frames: int, seed: int, cfg: CameraConfig) -> tuple[np.ndarray, list[np.ndarray]]:
    """Camera poses on a loop (looking outward-ahead, slight pitch wobble) and their depth frames."""
    boxes = box_house(seed)
    ids = np.arange(len(boxes), dtype=np.int32)
    world = core.sim.BoxWorld(boxes, ids, ids)
    poses, depths = [], []
    for i in range(frames):
        a = 2.0 * math.pi * i / frames
        pose = np.array(
            [
                4.5 * math.cos(a),
                4.5 * math.sin(a),
                cfg.mount_height,
                a + 0.5 * math.pi + 0.6 * math.sin(3 * a),
            ]
            + [0.1 * math.sin(5 * a)]
        )
        depth, _, _ = world.render(pose, cfg.width, cfg.height, cfg.hfov, cfg.min_depth, cfg.max_depth)
        poses.append(pose)
        depths.append(depth)
    return np.asarray(poses), depths


def timed(fn, *args) -> tuple[float, float, object]:
    """Wall and CPU milliseconds of one call. The work is single-threaded C++ in this thread (GIL
    released), so thread CPU time is the wall time minus waiting for a core on a shared machine."""
    wall, cpu = time.perf_counter(), time.thread_time()
    result = fn(*args)
    return 1e3 * (time.perf_counter() - wall), 1e3 * (time.thread_time() - cpu), result


def bench(frames: int, seed: int, grid_resolution: float, octree_resolution: float) -> dict:
    cfg = CameraConfig()
    poses, depths = render_frames(frames, seed, cfg)
    grid = core.mapping.Grid2D.covering(-10.0, -10.0, 20.0, 20.0, grid_resolution)
    occ = core.mapping.OccupancyMap(grid, octree_resolution)
    band = core.mapping.OccupancyMap.DEFAULT_BAND
    steps = ("insert", "project", "insert_project", "project_full", "navigable", "frontiers")
    wall: dict[str, list[float]] = {k: [] for k in steps}
    cpu: dict[str, list[float]] = {k: [] for k in steps}

    def record(step: str, wall_ms: float, cpu_ms: float) -> None:
        wall[step].append(wall_ms)
        cpu[step].append(cpu_ms)

    occ.project(*band)  # the first projection of a band is a full one; later ones are incremental
    for pose, depth in zip(poses, depths, strict=True):
        w_insert, c_insert, _ = timed(occ.insert_depth, depth, pose, cfg.hfov, cfg.max_depth, cfg.min_depth)
        w_project, c_project, incremental = timed(occ.project, *band)
        w_full, c_full, full = timed(occ.project_full, *band)
        if not np.array_equal(incremental, full):
            raise AssertionError("incremental projection differs from the full recompute")
        record("insert", w_insert, c_insert)
        record("project", w_project, c_project)
        record("insert_project", w_insert + w_project, c_insert + c_project)
        record("project_full", w_full, c_full)
        record("navigable", *timed(occ.navigable, 0.18, *band)[:2])
        record("frontiers", *timed(occ.frontiers, *band)[:2])
    median = {k: float(np.median(v)) for k, v in wall.items()}
    median_cpu = {k: float(np.median(v)) for k, v in cpu.items()}
    p = occ.project(*band)
    return {
        "frames": frames,
        "depth": f"{cfg.width}x{cfg.height}",
        "grid": f"{grid.width}x{grid.height} @ {grid_resolution} m",
        "octree_resolution_m": octree_resolution,
        "band_m": list(band),
        "median_ms": {k: round(v, 3) for k, v in median.items()},
        "p90_ms": {k: round(float(np.percentile(v, 90)), 3) for k, v in wall.items()},
        "median_cpu_ms": {k: round(v, 3) for k, v in median_cpu.items()},
        "full_over_incremental_projection": round(median_cpu["project_full"] / median_cpu["project"], 1),
        "target_insert_project_ms": TARGET_MS,
        "meets_target": bool(median["insert_project"] <= TARGET_MS),
        "meets_target_cpu": bool(median_cpu["insert_project"] <= TARGET_MS),
        "octree_nodes": int(occ.num_nodes),
        "cells": {
            "free": int((p == 0).sum()),
            "occupied": int((p == 1).sum()),
            "unknown": int((p == -1).sum()),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--frames", type=int, default=100, help="frames timed (median over them), >= 50")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--grid-resolution", type=float, default=0.05)
    parser.add_argument("--octree-resolution", type=float, default=0.1)
    args = parser.parse_args()
    if args.frames < 50:
        parser.error(f"--frames must be >= 50, got {args.frames}")
    result = bench(args.frames, args.seed, args.grid_resolution, args.octree_resolution)
    result["machine"] = {"platform": platform.platform(), "processor": platform.processor()}
    print(
        f"OccupancyMap, {result['frames']} frames {result['depth']}, grid {result['grid']}, octree "
        f"{result['octree_resolution_m']} m, band {result['band_m']} m"
    )
    print(f"{'step':<16}{'median ms':>11}{'p90 ms':>9}{'median CPU ms':>15}")
    for key, value in result["median_ms"].items():
        print(f"{key:<16}{value:>11.2f}{result['p90_ms'][key]:>9.2f}{result['median_cpu_ms'][key]:>15.2f}")
    for label, times, ok in (
        ("wall", result["median_ms"], result["meets_target"]),
        ("CPU", result["median_cpu_ms"], result["meets_target_cpu"]),
    ):
        verdict = "meets" if ok else "MISSES"
        print(
            f"insert + project ({label}) {times['insert_project']:.2f} ms "
            f"vs target <= {TARGET_MS} ms: {verdict}"
        )
    print(f"full re-projection / incremental projection (CPU): {result['full_over_incremental_projection']}x")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
