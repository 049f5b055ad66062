"""Planner speed benchmark: `python benchmarks/bench_planner.py --json OUT`.

Runs the C++ core benchmark (benchmarks/bench_planner_core.cpp, built with BUILD_TESTING=ON by
`make install`) which, in one run on one seeded 20 x 20 m map at 0.05 m, measures
  * insertion + rewiring throughput (vertices/s) of our tree (R^2 and Dubins edges) against OMPL's
    geometric::RRTstar in R^2 with the same grid-lookup validity checker, grown to the same vertex count;
  * the full planning-cycle latency with a 2,000-node tree (IGM, M_exp, VLM-SM and frontiers set),
    with a per-stage breakdown;
and adds the cycle latency seen from Python through the bindings (GIL released) on a map of the same
size. Targets: cycle <= 5 ms median; throughput >= OMPL RRTstar's. Prints a table and the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CYCLE_TARGET_MS = 5.0


def find_core() -> Path:
    """The bench_planner_core executable: $IGV_BENCH_PLANNER_CORE, else the `make install` build dir."""
    env = os.environ.get("IGV_BENCH_PLANNER_CORE")
    candidates = [Path(env)] if env else []
    candidates += [REPO / "build" / "dev" / "tests" / "cpp" / "bench_planner_core"]
    found = shutil.which("bench_planner_core")
    if found:
        candidates.append(Path(found))
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise SystemExit(
        "bench_planner_core not found; build it with `make install` (BUILD_TESTING=ON) "
        "or set IGV_BENCH_PLANNER_CORE"
    )


def python_cycles(cycles: int, seed: int) -> dict[str, float]:
    """plan() latency through the bindings on a 20 x 20 m box map with an IGM of 40 anchors."""
    from igv import _core
    from igv.planning.planner_config import PlannerConfig

    grid = _core.mapping.Grid2D.covering(0.0, 0.0, 20.0, 20.0, 0.05)
    h, w = grid.shape
    rng = np.random.default_rng(seed)
    nav = np.ones((h, w), np.uint8)
    nav[:4, :] = nav[-4:, :] = 0
    nav[:, :4] = nav[:, -4:] = 0
    for _ in range(60):
        r, c = rng.integers(10, h - 40, size=2)
        if np.hypot(r - 200, c - 200) < 30:
            continue
        nav[r : r + rng.integers(6, 30), c : c + rng.integers(6, 30)] = 0
    igm = _core.mapping.InfoGainMap(grid)
    mu = rng.uniform(1.0, 19.0, size=(40, 2))
    igm.set_anchors(mu, np.repeat(np.eye(2)[None] * 0.4, 40, axis=0), rng.uniform(0.2, 1.0, 40))
    explored = np.zeros((h, w), np.uint8)
    explored[150:250, 200:300] = 1
    vlm = np.zeros((h, w), np.float32)
    vlm[100:300, 100:300] = rng.uniform(0, 1, size=(200, 200)).astype(np.float32)
    planner = _core.planning.IgvPlanner(PlannerConfig(seed=seed).to_native())
    robot = (10.0, 10.0, 0.0)
    while planner.tree_size < 1900:
        planner.plan(grid, nav, robot, explored=explored, vlm_value=vlm, igm=igm)
    import time

    wall = []
    inner = []
    for _ in range(cycles):
        t0 = time.perf_counter()
        res = planner.plan(grid, nav, robot, explored=explored, vlm_value=vlm, igm=igm)
        wall.append(1e3 * (time.perf_counter() - t0))
        inner.append(res.cycle_ms)
    return {
        "cycles": cycles,
        "median_ms": statistics.median(wall),
        "p90_ms": float(np.percentile(wall, 90)),
        "native_median_ms": statistics.median(inner),
        "tree_size": planner.tree_size,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, required=True, help="output JSON path")
    parser.add_argument("--ompl-seconds", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cycles", type=int, default=200)
    args = parser.parse_args()

    core = find_core()
    cmd = [str(core), "--ompl-seconds", str(args.ompl_seconds), "--repeats", str(args.repeats)]
    cmd += ["--cycles", str(args.cycles)]
    native = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    runs = native["throughput"]
    ompl = statistics.median(r["ompl_vertices_per_s"] for r in runs)
    ours_r2 = statistics.median(r["ours_r2_vertices_per_s"] for r in runs)
    ours_dubins = statistics.median(r["ours_dubins_vertices_per_s"] for r in runs)
    cycle = native["cycle"]
    py = python_cycles(min(args.cycles, 100), seed=7)

    result = {
        "map": native["map"],
        "throughput_runs": runs,
        "throughput_vertices_per_s": {
            "ompl_rrtstar_r2": ompl,
            "ours_r2": ours_r2,
            "ours_dubins": ours_dubins,
        },
        "ratio_ours_r2_vs_ompl": ours_r2 / ompl,
        "ratio_ours_dubins_vs_ompl": ours_dubins / ompl,
        "cycle_native": cycle,
        "cycle_python": py,
        "targets": {
            "cycle_median_ms_max": CYCLE_TARGET_MS,
            "cycle_met": cycle["median_ms"] <= CYCLE_TARGET_MS,
            "throughput_met": ours_r2 >= ompl,
        },
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))

    size, res = native["map"]["size_m"], native["map"]["resolution"]
    print(f"map {size} m at {res} m, vertices per run {runs[0]['vertices']}")
    print(f"{'tree':<28}{'vertices/s':>14}{'vs OMPL':>10}")
    print(f"{'OMPL RRTstar (R^2)':<28}{ompl:>14.0f}{1.0:>10.2f}")
    print(f"{'ours, R^2 edges':<28}{ours_r2:>14.0f}{ours_r2 / ompl:>10.2f}")
    print(f"{'ours, Dubins r=0.2 m':<28}{ours_dubins:>14.0f}{ours_dubins / ompl:>10.2f}")
    stages = cycle["stage_median_ms"]
    print(
        f"plan() with ~{cycle['mean_tree_size']:.0f} nodes: median {cycle['median_ms']:.2f} ms "
        f"(target {CYCLE_TARGET_MS} ms, ratio {cycle['median_ms'] / CYCLE_TARGET_MS:.2f}), "
        f"p90 {cycle['p90_ms']:.2f}, p99 {cycle['p99_ms']:.2f}; "
        f"thread CPU median {cycle['cpu_median_ms']:.2f}, "
        f"p90 {cycle['cpu_p90_ms']:.2f} (wall minus CPU = time the scheduler gave to other processes)"
    )
    print("  stages (median ms): " + ", ".join(f"{k} {v:.2f}" for k, v in stages.items()))
    print(f"plan() from Python: median {py['median_ms']:.2f} ms (native {py['native_median_ms']:.2f} ms)")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
