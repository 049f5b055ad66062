"""Map-layer speed: the visible wedge, M_exp and VLM-SM updates, the IGM refresh, build and E/S queries, and
the navigable mask, native against numpy references and whole-map passes on the same frames.

Setup: a 400 x 400 grid at 0.05 m, 160 x 120 depth frames (HFOV 79 deg, camera at 0.88 m, depth 0.5-5 m)
ray-cast once up front in numpy from a seeded box room (12 x 10 m, furniture boxes) along a loop of camera
poses. Every frame goes through both sides of each comparison, one after the other, and each call is timed
on its own: per-call medians with 10th / 90th percentiles, thread CPU time (the figure targets use) next to
wall time.

* ``vlm_update`` / ``explored_update``: the native layers (each with its own wedge) against the numpy
  full-map references (``tests/python/reference/mapping_reference.py``: every cell's visibility and eqs. 7-9
  over the whole map, VLFM-style);
* ``wedge`` + ``explored_from_wedge`` + ``vlm_from_wedge``: the agent's path, one shared wedge;
* ``igm_refresh_window`` against ``igm_refresh_full``: the IGM refreshed over the wedge's box or the map;
* ``navigable_update`` (NavigableMap: the cells the frame changed) against ``navigable_full`` (the exact EDT
  over the map, as the agent did before), both after the same OccupancyMap insert;
* ``igm_build_200`` and ``gain_query_2000`` against numpy (repeated calls, not per frame).

Targets: VLM-SM update >= 20x faster than the full-map reference and <= 1 ms; explored mask <= 1 ms; IGM
build for 200 anchors <= 10 ms; E and S for 2,000 points <= 1 ms.

    .venv/bin/python benchmarks/bench_mapping.py --json outputs/bench/bench_mapping.json
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from igv import native_core

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _emit import emit  # noqa: E402

# The numpy references are test code, not part of the installed package: they live beside the tests.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
from reference import mapping_reference as ref  # noqa: E402

mapping = native_core().mapping

HFOV = math.radians(79.0)
WIDTH, HEIGHT = 160, 120
CAMERA_Z = 0.88
ROOM = (-6.0, -5.0, 6.0, 5.0, 2.6)
VLM_MAX_RANGE = 5.0
EXPLORE_RANGE = 3.0
QUERY_RADIUS = 0.5
ROBOT_RADIUS = 0.18
BAND = (0.1, 1.5)


def room_boxes(rng: np.random.Generator, count: int = 14) -> np.ndarray:
    """Furniture: seeded axis-aligned boxes (x0, y0, z0, x1, y1, z1) of 0.4-1.5 m footprint, 0.4-2 m tall."""
    centre = np.column_stack([rng.uniform(-5.0, 5.0, count), rng.uniform(-4.0, 4.0, count)])
    half = rng.uniform(0.2, 0.75, (count, 2))
    tall = rng.uniform(0.4, 2.0, count)
    return np.column_stack([centre - half, np.zeros(count), centre + half, tall])


def camera_loop(n: int) -> list[np.ndarray]:
    """A loop of poses around the room, looking along the direction of travel with a slow sweep."""
    poses = []
    for i in range(n):
        s = 2 * math.pi * i / n
        yaw = s + math.pi / 2 + 0.6 * math.sin(3 * s)
        poses.append(np.array([3.8 * math.cos(s), 3.0 * math.sin(s), CAMERA_Z, yaw, 0.0]))
    return poses


def random_anchors(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K anchors in the room; sigma from the anchor footprint plus target spread: 0.3-1.0 m, random axes."""
    mu = np.column_stack([rng.uniform(-6.0, 6.0, k), rng.uniform(-5.0, 5.0, k)])
    angle = rng.uniform(0, np.pi, k)
    scales = rng.uniform(0.3, 1.0, (k, 2))
    rot = np.stack([np.cos(angle), -np.sin(angle), np.sin(angle), np.cos(angle)], axis=1).reshape(k, 2, 2)
    sigma = rot @ (scales[:, :, None] ** 2 * np.eye(2)) @ rot.transpose(0, 2, 1)
    return mu, 0.5 * (sigma + sigma.transpose(0, 2, 1)), rng.uniform(0.1, 1.0, k)


class Timer:
    """Per-call thread CPU and wall milliseconds of named steps."""

    def __init__(self) -> None:
        self.cpu: dict[str, list[float]] = {}
        self.wall: dict[str, list[float]] = {}

    def __call__(self, step: str, fn: Callable[..., object], *args, **kwargs) -> object:
        c0, w0 = time.thread_time(), time.perf_counter()
        out = fn(*args, **kwargs)
        self.cpu.setdefault(step, []).append(1e3 * (time.thread_time() - c0))
        self.wall.setdefault(step, []).append(1e3 * (time.perf_counter() - w0))
        return out

    def summary(self) -> dict[str, dict[str, float]]:
        def spread(v: list[float]) -> dict[str, float]:
            return {
                "median": float(np.median(v)),
                "p10": float(np.percentile(v, 10)),
                "p90": float(np.percentile(v, 90)),
            }

        return {
            k: {"calls": len(v), "cpu_ms": spread(v), "wall_ms": spread(self.wall[k])}
            for k, v in self.cpu.items()
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--frames", type=int, default=48, help="camera poses in the loop")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)

    grid = mapping.Grid2D.covering(-10.0, -10.0, 20.0, 20.0, 0.05)
    boxes = room_boxes(rng)
    poses = camera_loop(args.frames)
    t0 = time.perf_counter()
    depths = [ref.ray_cast_boxes(p, WIDTH, HEIGHT, HFOV, ROOM, boxes) for p in poses]
    print(
        f"ray-cast {len(depths)} frames of {WIDTH}x{HEIGHT} in {time.perf_counter() - t0:.1f} s (numpy, once)"
    )
    n = len(poses)
    scores = rng.uniform(0.0, 1.0, n)
    mu, sigma, phi = random_anchors(rng, 200)
    timer = Timer()

    # Per frame, every side of every comparison on the same frame.
    vlm, explored = mapping.VlmScoreMap(grid), mapping.ExploredMask(grid, explore_range=EXPLORE_RANGE)
    shared_vlm, shared_explored = (
        mapping.VlmScoreMap(grid),
        mapping.ExploredMask(grid, explore_range=EXPLORE_RANGE),
    )
    igm_window, igm_full = mapping.InfoGainMap(grid), mapping.InfoGainMap(grid)
    igm_window.set_anchors(mu, sigma, phi)
    igm_full.set_anchors(mu, sigma, phi)
    occupancy = mapping.OccupancyMap(grid, 0.1)
    navigable = mapping.NavigableMap(grid, ROBOT_RADIUS, *BAND)
    conf = np.zeros(grid.shape, np.float32)
    value = np.zeros(grid.shape, np.float32)
    mask_ref = np.zeros(grid.shape, np.uint8)
    for i in range(n):
        pose, depth = poses[i], depths[i]
        timer("vlm_update", vlm.update, pose, depth, scores[i], HFOV, VLM_MAX_RANGE)
        timer("explored_update", explored.update, depth, pose, HFOV)
        conf, value = timer(
            "vlm_update_numpy_full_map",
            ref.vlm_update,
            conf,
            value,
            grid,
            pose,
            depth,
            scores[i],
            HFOV,
            VLM_MAX_RANGE,
        )
        mask_ref = timer(
            "explored_update_numpy_full_map",
            ref.explored_update,
            mask_ref,
            grid,
            depth,
            pose,
            HFOV,
            EXPLORE_RANGE,
        )
        wedge = timer("wedge", mapping.VisibleWedge, grid, depth, pose, HFOV, VLM_MAX_RANGE)
        timer("explored_from_wedge", shared_explored.update_from, wedge)
        timer("vlm_from_wedge", shared_vlm.update_from, wedge, scores[i], VLM_MAX_RANGE)
        timer("igm_refresh_window", igm_window.refresh, shared_explored, shared_vlm, wedge.bounding_box)
        timer("igm_refresh_full", igm_full.refresh, shared_explored, shared_vlm)
        occupancy.insert_depth(depth, pose, HFOV, VLM_MAX_RANGE)
        timer("navigable_update", navigable.update, occupancy, float(pose[0]), float(pose[1]))
        timer("navigable_full", occupancy.navigable, ROBOT_RADIUS, *BAND)
    if not np.array_equal(np.asarray(shared_explored.mask()), mask_ref):
        raise AssertionError("the native explored mask differs from the numpy reference")

    for _ in range(5):
        timer("igm_build_200", igm_window.set_anchors, mu, sigma, phi)
    timer("igm_build_200_numpy_full_map", ref.igm_mass, grid, mu, sigma, phi)
    points = np.column_stack([rng.uniform(-6.0, 6.0, 2000), rng.uniform(-5.0, 5.0, 2000)])
    for _ in range(20):
        timer("gain_query_2000", igm_window.query, points, QUERY_RADIUS)
    # The direct numpy disc sums are O(map) per point: 50 points per call, scaled to 2,000 below.
    sub = points[:50]
    for _ in range(3):
        timer(
            "gain_query_50_numpy_disc_sums",
            ref.gain_queries,
            grid,
            igm_window.entropy(),
            shared_explored.mask(),
            shared_vlm.value(),
            sub,
            QUERY_RADIUS,
        )
    results = timer.summary()
    scaled = results.pop("gain_query_50_numpy_disc_sums")
    factor = len(points) / len(sub)
    results["gain_query_2000_numpy_disc_sums"] = {
        "calls": scaled["calls"],
        **{k: {s: v * factor for s, v in d.items()} for k, d in scaled.items() if k != "calls"},
    }

    def ratio(reference: str, native: str) -> float:
        return results[reference]["cpu_ms"]["median"] / results[native]["cpu_ms"]["median"]

    ratios = {
        "vlm_speedup_vs_full_map": ratio("vlm_update_numpy_full_map", "vlm_update"),
        "explored_speedup_vs_full_map": ratio("explored_update_numpy_full_map", "explored_update"),
        "igm_window_speedup_vs_full_refresh": ratio("igm_refresh_full", "igm_refresh_window"),
        "navigable_speedup_vs_full_edt": ratio("navigable_full", "navigable_update"),
        "igm_build_speedup_vs_numpy": ratio("igm_build_200_numpy_full_map", "igm_build_200"),
        "query_speedup_vs_numpy": ratio("gain_query_2000_numpy_disc_sums", "gain_query_2000"),
    }
    cpu = {k: v["cpu_ms"]["median"] for k, v in results.items()}
    targets = {
        "vlm_update <= 1 ms": cpu["vlm_update"] <= 1.0,
        "vlm >= 20x full-map numpy": ratios["vlm_speedup_vs_full_map"] >= 20.0,
        "explored_update <= 1 ms": cpu["explored_update"] <= 1.0,
        "igm_build_200 <= 10 ms": cpu["igm_build_200"] <= 10.0,
        "gain_query_2000 <= 1 ms": cpu["gain_query_2000"] <= 1.0,
    }

    print(f"{'measurement':34s} {'calls':>5s} {'cpu med':>9s} {'p10':>8s} {'p90':>8s} {'wall med':>9s}")
    for key, t in results.items():
        c = t["cpu_ms"]
        print(
            f"{key:34s} {t['calls']:5d} {c['median']:9.3f} {c['p10']:8.3f} {c['p90']:8.3f} "
            f"{t['wall_ms']['median']:9.3f}"
        )
    for key, value_ in ratios.items():
        print(f"{key:34s} {value_:10.1f}x")
    for key, ok in targets.items():
        print(f"target {key:27s} {'PASS' if ok else 'MISS'}")

    emit(
        {
            "setup": {
                "grid": [grid.height, grid.width, grid.resolution],
                "frame": [HEIGHT, WIDTH],
                "frames": n,
                "vlm_max_range_m": VLM_MAX_RANGE,
                "explore_range_m": EXPLORE_RANGE,
                "query_radius_m": QUERY_RADIUS,
                "anchors": 200,
                "seed": args.seed,
                "timing": "per call; median, p10, p90; targets use this thread's CPU time",
            },
            "results_ms": results,
            "ratios": ratios,
            "targets": targets,
            "machine": {
                "platform": platform.platform(),
                "cpus": os.cpu_count(),
                "load_average": os.getloadavg(),
            },
        },
        args.json,
    )


if __name__ == "__main__":
    main()
