"""Map-layer speed: VLM-SM and explored-mask updates, IGM build, and E/S queries on a 20 x 20 m map.

Setup (issue 2): a 400 x 400 grid at 0.05 m, 160 x 120 depth frames (HFOV 79 deg, camera at 0.88 m, depth
0.5-5 m) ray-cast once up front in numpy from a seeded box room (12 x 10 m, furniture boxes) along a loop
of camera poses. Per-frame costs of the native layers are compared with the numpy references measured in
the same run (``tests/python/reference/mapping_reference.py``): ``vlm_update`` is a VLFM-style full-map
update (every cell's angle, occlusion and eqs. 7-9 over the whole map), ``explored_update`` the same for
M_exp.

Targets: VLM-SM update >= 20x faster than the full-map reference and <= 1 ms; explored mask <= 1 ms; IGM
build for 200 anchors <= 10 ms; E and S for 2,000 points <= 1 ms.

    .venv/bin/python benchmarks/bench_mapping.py --json outputs/bench/bench_mapping.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from igv import native_core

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


def time_per_call(fn: Callable[[int], object], calls: int, repeats: int = 5) -> dict[str, float]:
    """Per-call milliseconds over `repeats` batches of `calls` calls (fn gets the call index).

    ``cpu_ms`` is this thread's CPU time (the native calls run on the calling thread), the figure the targets
    are checked against: on a shared machine wall time also counts the time other processes hold the core.
    ``wall_ms`` is reported next to it. Both are minima over batches; ``wall_median_ms`` shows the spread.
    """
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.thread_time(), time.perf_counter()
        for i in range(calls):
            fn(i)
        cpu.append((time.thread_time() - c0) / calls * 1e3)
        wall.append((time.perf_counter() - w0) / calls * 1e3)
    return {"cpu_ms": float(min(cpu)), "wall_ms": float(min(wall)), "wall_median_ms": float(np.median(wall))}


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

    results: dict[str, dict[str, float]] = {}
    vlm = mapping.VlmScoreMap(grid)
    scores = rng.uniform(0.0, 1.0, n)
    results["vlm_update"] = time_per_call(
        lambda i: vlm.update(poses[i % n], depths[i % n], scores[i % n], HFOV, VLM_MAX_RANGE), n
    )
    explored = mapping.ExploredMask(grid, explore_range=EXPLORE_RANGE)
    results["explored_update"] = time_per_call(
        lambda i: explored.update(depths[i % n], poses[i % n], HFOV), n
    )

    conf = np.zeros(grid.shape, np.float32)
    value = np.zeros(grid.shape, np.float32)

    def reference_vlm(i: int) -> None:
        nonlocal conf, value
        conf, value = ref.vlm_update(conf, value, grid, poses[i], depths[i], scores[i], HFOV, VLM_MAX_RANGE)

    results["vlm_update_numpy_full_map"] = time_per_call(reference_vlm, 4, repeats=2)
    mask_ref = np.zeros(grid.shape, np.uint8)
    results["explored_update_numpy_full_map"] = time_per_call(
        lambda i: ref.explored_update(mask_ref, grid, depths[i], poses[i], HFOV, EXPLORE_RANGE), 4, repeats=2
    )

    mu, sigma, phi = random_anchors(rng, 200)
    igm = mapping.InfoGainMap(grid)
    results["igm_build_200"] = time_per_call(lambda i: igm.set_anchors(mu, sigma, phi), 5)
    results["igm_build_200_numpy_full_map"] = time_per_call(
        lambda i: ref.igm_mass(grid, mu, sigma, phi), 1, 1
    )
    results["igm_refresh"] = time_per_call(lambda i: igm.refresh(explored, vlm), 10)

    points = np.column_stack([rng.uniform(-6.0, 6.0, 2000), rng.uniform(-5.0, 5.0, 2000)])
    results["gain_query_2000"] = time_per_call(lambda i: igm.query(points, QUERY_RADIUS), 20)
    # The direct numpy disc sums are O(map) per point: time 50 points and scale to 2,000.
    sub = points[:50]
    sums = time_per_call(
        lambda i: ref.gain_queries(grid, igm.entropy(), explored.mask(), vlm.value(), sub, QUERY_RADIUS), 1, 1
    )
    results["gain_query_2000_numpy_disc_sums"] = {k: v * len(points) / len(sub) for k, v in sums.items()}

    def ratio(reference: str, native: str) -> float:
        return results[reference]["cpu_ms"] / results[native]["cpu_ms"]

    ratios = {
        "vlm_speedup_vs_full_map": ratio("vlm_update_numpy_full_map", "vlm_update"),
        "explored_speedup_vs_full_map": ratio("explored_update_numpy_full_map", "explored_update"),
        "igm_build_speedup_vs_numpy": ratio("igm_build_200_numpy_full_map", "igm_build_200"),
        "query_speedup_vs_numpy": ratio("gain_query_2000_numpy_disc_sums", "gain_query_2000"),
    }
    targets = {
        "vlm_update <= 1 ms": results["vlm_update"]["cpu_ms"] <= 1.0,
        "vlm >= 20x full-map numpy": ratios["vlm_speedup_vs_full_map"] >= 20.0,
        "explored_update <= 1 ms": results["explored_update"]["cpu_ms"] <= 1.0,
        "igm_build_200 <= 10 ms": results["igm_build_200"]["cpu_ms"] <= 10.0,
        "gain_query_2000 <= 1 ms": results["gain_query_2000"]["cpu_ms"] <= 1.0,
    }

    print(f"{'measurement':34s} {'cpu ms':>10s} {'wall ms':>10s} {'wall med':>10s}")
    for key, t in results.items():
        print(f"{key:34s} {t['cpu_ms']:10.3f} {t['wall_ms']:10.3f} {t['wall_median_ms']:10.3f}")
    for key, ratio in ratios.items():
        print(f"{key:34s} {ratio:10.1f}x")
    for key, ok in targets.items():
        print(f"target {key:27s} {'PASS' if ok else 'MISS'}")

    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "setup": {
                "grid": [grid.height, grid.width, grid.resolution],
                "frame": [HEIGHT, WIDTH],
                "frames": n,
                "vlm_max_range_m": VLM_MAX_RANGE,
                "explore_range_m": EXPLORE_RANGE,
                "query_radius_m": QUERY_RADIUS,
                "anchors": 200,
                "seed": args.seed,
                "timing": "per call, min over batches; targets use this thread's CPU time",
            },
            "results_ms": results,
            "ratios": ratios,
            "targets": targets,
            "machine": {
                "platform": platform.platform(),
                "cpus": os.cpu_count(),
                "load_average": os.getloadavg(),
            },
        }
        args.json.write_text(json.dumps(payload, indent=2))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
