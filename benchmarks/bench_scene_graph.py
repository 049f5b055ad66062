"""Speed of per-frame scene-graph clustering (issue 4 goal: 200k labelled points <= 0.3 s).

Cloud: 200k points, 20 categories, 100 objects (5 per category) on a 2 m grid. Each object is a
box with random sides in [0.1, 1.0] m whose camera-facing surfaces (top and two sides) are
sampled as a depth camera would see them, with 1 cm noise: the shape of the data that
``igv prior build`` feeds in. A second, harder "volumetric" cloud (isotropic Gaussian blobs,
sigma 0.15 m, about one point per voxel so VoxelGrid removes almost nothing) is timed as well.

Reference, timed in the same run on the same input: ``tests/python/reference/scene_graph_reference.py``
(numpy voxelisation + scipy cKDTree pairs + connected components, per category). Both paths must give
the same clusters; the ratio reference / native is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from igv import native_core

# The numpy reference is test code, not part of the installed package: it lives beside the tests.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
from reference.scene_graph_reference import reference_clusters  # noqa: E402

GOAL_S = 0.3


def surface_objects(n_points: int, n_objects: int, n_categories: int, seed: int) -> tuple[np.ndarray, ...]:
    """Points on the top and two camera-facing sides of random boxes, labelled and scored."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n_objects)))
    per = n_points // n_objects
    pts, labels = [], []
    for k in range(n_objects):
        centre = np.array([2.0 * (k % side), 2.0 * (k // side), 0.0])
        size = rng.uniform(0.1, 1.0, 3)
        centre[2] = size[2] / 2 + rng.uniform(0.0, 0.8)  # on the floor or on furniture
        u = rng.uniform(-0.5, 0.5, (per, 3)) * size
        face = rng.integers(0, 3, per)  # 0: top (+z), 1: -x side, 2: -y side
        u[face == 0, 2] = size[2] / 2
        u[face == 1, 0] = -size[0] / 2
        u[face == 2, 1] = -size[1] / 2
        pts.append(centre + u + rng.normal(0.0, 0.01, (per, 3)))
        labels.append(np.full(per, k % n_categories))
    scores = rng.uniform(0.5, 1.0, per * n_objects)
    return (
        np.concatenate(pts).astype(np.float32),
        np.concatenate(labels).astype(np.int32),
        scores.astype(np.float32),
    )


def volumetric_blobs(n_points: int, n_objects: int, n_categories: int, seed: int) -> tuple[np.ndarray, ...]:
    """Isotropic Gaussian blobs (sigma 0.15 m): nearly one point per voxel, the worst case."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n_objects)))
    per = n_points // n_objects
    k = np.arange(n_objects)
    centres = np.column_stack([2.0 * (k % side), 2.0 * (k // side), rng.uniform(0.3, 1.5, n_objects)])
    pts = np.repeat(centres, per, axis=0) + rng.normal(0.0, 0.15, (per * n_objects, 3))
    labels = np.repeat(k % n_categories, per)
    return pts.astype(np.float32), labels.astype(np.int32), rng.uniform(0.5, 1.0, len(pts)).astype(np.float32)


def best_of(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def same_clusters(native: dict, reference: list[dict]) -> bool:
    """Same multiset of (category, size) and matching centroids (order-free)."""
    if len(native["category"]) != len(reference):
        return False
    nat = sorted(
        zip(
            native["category"].tolist(),
            native["num_points"].tolist(),
            native["centroid"].tolist(),
            strict=True,
        )
    )
    ref = sorted((r["category"], r["num_points"], r["centroid"].tolist()) for r in reference)
    return all(
        a[0] == b[0] and a[1] == b[1] and np.allclose(a[2], b[2], atol=1e-4)
        for a, b in zip(nat, ref, strict=True)
    )


def run_case(name: str, cloud: tuple[np.ndarray, ...], repeats: int, threads: int) -> dict:
    sg = native_core().scene_graph
    points, labels, scores = cloud
    params = sg.ClusterParams(num_threads=threads)
    sg.cluster_frame(points, labels, scores, params)  # warm-up (page faults, thread start)
    t_native, native = best_of(lambda: sg.cluster_frame(points, labels, scores, params), repeats)
    t_ref, ref = best_of(lambda: reference_clusters(points, labels, scores), max(1, repeats // 2))
    voxels = sum(
        len(sg.voxel_downsample(points[labels == c], scores[labels == c])[0]) for c in np.unique(labels)
    )
    return {
        "case": name,
        "points": int(len(points)),
        "voxels": int(voxels),
        "clusters": int(len(native["category"])),
        "native_s": t_native,
        "reference_s": t_ref,
        "speedup_vs_reference": t_ref / t_native,
        "agree_with_reference": same_clusters(native, ref),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0, help="native worker threads (0 = all cores)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    cases = [
        run_case(
            "surface_objects", surface_objects(args.points, 100, 20, args.seed), args.repeats, args.threads
        ),
        run_case(
            "volumetric_blobs", volumetric_blobs(args.points, 100, 20, args.seed), args.repeats, args.threads
        ),
    ]
    for c in cases:
        print(
            f"{c['case']:>17}: {c['points']} pts -> {c['voxels']} voxels -> {c['clusters']} clusters | "
            f"native {c['native_s'] * 1e3:.1f} ms, reference {c['reference_s'] * 1e3:.1f} ms, "
            f"ratio {c['speedup_vs_reference']:.2f}x, agree={c['agree_with_reference']}"
        )
    goal_met = cases[0]["native_s"] <= GOAL_S
    print(f"goal: surface_objects native <= {GOAL_S} s: {'met' if goal_met else 'NOT met'}")
    result = {
        "benchmark": "scene_graph_clustering",
        "goal_s": GOAL_S,
        "goal_met": goal_met,
        "cases": cases,
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "loadavg_1min": os.getloadavg()[0],
        },
        "threads": args.threads,
        "seed": args.seed,
    }
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
