"""Planner speed benchmark: `python benchmarks/bench_planner.py --json OUT [--quick]`.

Runs the C++ core benchmark (benchmarks/bench_planner_core.cpp, built with BUILD_TESTING=ON by
`make install`) on one seeded 20 x 20 m map at 0.05 m:
  * insertion + rewiring throughput (vertices/s, wall and thread CPU, median over repeats with min-max)
    of our tree (R^2 and Dubins edges) against OMPL's geometric::RRTstar in R^2 with the same grid-lookup
    validity checker, every tree grown to the same vertex count. OMPL runs twice: with its defaults
    (k-nearest rewiring, k = ceil(35.9 ln n), about 260 neighbours at 4,000 vertices) and with our
    neighbourhood (the 20 nearest within 1 m), so the ratio at matched neighbour counts is printed beside
    the default one;
  * full planning cycles at node budgets of 2,000, 8,000 and 32,000 while the maps change every cycle as in
    an episode, for the default planner (incremental E/S) and the reference that re-queries every candidate
    (same run, same inputs; their decisions must be identical, else the script fails), wall and CPU time
    with median and p10-p90, and the stage split;
and adds the cycle latency seen from Python through the bindings. Target (issue 17): cycle <= 3 ms at 8,000
nodes. --quick: fewer vertices, repeats and cycles, budgets 2,000 and 8,000 (a check, not a measurement).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _emit import command_line, emit, machine, readme_row, spread  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CYCLE_TARGET_MS = 3.0
TARGET_NODES = 8000
TREES = {
    "ompl_default": "OMPL RRTstar, defaults",
    "ompl_matched": "OMPL RRTstar, 20 nearest in 1 m",
    "ours_r2": "ours, R^2 edges",
    "ours_dubins": "ours, Dubins r = 0.2 m",
}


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


def python_cycles(cycles: int, seed: int) -> dict[str, object]:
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
    wall, cpu, inner = [], [], []
    for _ in range(cycles):
        t0, c0 = time.perf_counter(), time.thread_time()
        res = planner.plan(grid, nav, robot, explored=explored, vlm_value=vlm, igm=igm)
        wall.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.thread_time() - c0))
        inner.append(res.cycle_ms)
    return {
        "cycles": cycles,
        "tree_size": planner.tree_size,
        "wall_ms": spread(wall),
        "cpu_ms": spread(cpu),
        "native_wall_ms": spread(inner),
    }


def throughput_summary(runs: list[dict]) -> dict[str, dict]:
    """Per tree: vertices/s (wall and CPU) over the repeats, and the per-repeat ratios of ours vs OMPL."""
    out: dict[str, dict] = {}
    for key in TREES:
        out[key] = {
            "vertices": runs[0][key]["vertices"],
            "vertices_per_s": spread([r[key]["vertices_per_s"] for r in runs]),
            "vertices_per_cpu_s": spread([r[key]["vertices_per_cpu_s"] for r in runs]),
            # OMPL's measured mean neighbourhood; ours is a rule (the 20 nearest within 1 m), not counted.
            "mean_neighbours": (
                statistics.median(r[key]["mean_neighbours"] for r in runs) if key.startswith("ompl") else None
            ),
        }
    for ours in ("ours_r2", "ours_dubins"):
        for ompl in ("ompl_default", "ompl_matched"):
            ratios = [r[ours]["vertices_per_cpu_s"] / r[ompl]["vertices_per_cpu_s"] for r in runs]
            out[ours][f"cpu_ratio_vs_{ompl}"] = spread(ratios)
    return out


def readme_rows(through: dict, cycles: list[dict], py: dict) -> list[dict]:
    rows = []
    ours = through["ours_r2"]
    for ompl, label in (
        ("ompl_matched", "our neighbourhood (the 20 nearest within 1 m)"),
        (
            "ompl_default",
            f"its defaults ({through['ompl_default']['mean_neighbours']:.0f} neighbours on average)",
        ),
    ):
        o = through[ompl]
        rows.append(
            readme_row(
                f"tree insertion + rewiring, R^2, {ours['vertices']:,} vertices; OMPL RRTstar with {label}",
                ours["vertices_per_s"]["median"],
                "vertices/s",
                low=ours["vertices_per_s"]["min"],
                high=ours["vertices_per_s"]["max"],
                cpu=ours["vertices_per_cpu_s"]["median"],
                reference=f"OMPL's throughput ({o['vertices_per_cpu_s']['median']:,.0f} vertices/CPU-s)",
                ratio=ours[f"cpu_ratio_vs_{ompl}"]["median"],
            )
        )
    for c in cycles:
        inc, full = c["incremental"], c["full_rescoring"]
        is_target = c["max_nodes"] == TARGET_NODES
        rows.append(
            readme_row(
                f"planner cycle, {c['max_nodes']:,}-node budget (maps changing every cycle)",
                inc["wall_ms"]["median"],
                "ms",
                low=inc["wall_ms"]["p10"],
                high=inc["wall_ms"]["p90"],
                cpu=inc["cpu_ms"]["median"],
                reference=f"faster than re-scoring every node ({full['cpu_ms']['median']:.2f} ms CPU)",
                ratio=full["cpu_ms"]["median"] / inc["cpu_ms"]["median"],
                target=f"<= {CYCLE_TARGET_MS:g} ms (CPU)" if is_target else None,
                met=inc["cpu_ms"]["median"] <= CYCLE_TARGET_MS if is_target else None,
            )
        )
    rows.append(
        readme_row(
            f"planner cycle through the Python bindings, {py['tree_size']:,} nodes",
            py["wall_ms"]["median"],
            "ms",
            low=py["wall_ms"]["p10"],
            high=py["wall_ms"]["p90"],
            cpu=py["cpu_ms"]["median"],
        )
    )
    return rows


def print_tables(through: dict, cycles: list[dict], py: dict) -> None:
    print(f"{'tree':<34}{'vertices/s':>12}{'[min':>10}{'max]':>10}{'per CPU-s':>12}{'nbrs':>6}")
    for key, label in TREES.items():
        t = through[key]
        v = t["vertices_per_s"]
        print(
            f"{label:<34}{v['median']:>12,.0f}{v['min']:>10,.0f}{v['max']:>10,.0f}"
            f"{t['vertices_per_cpu_s']['median']:>12,.0f}"
            f"{'<=20' if t['mean_neighbours'] is None else format(t['mean_neighbours'], '.0f'):>6}"
        )
    for ours in ("ours_r2", "ours_dubins"):
        for ompl in ("ompl_matched", "ompl_default"):
            r = through[ours][f"cpu_ratio_vs_{ompl}"]
            print(
                f"  {TREES[ours]} / {TREES[ompl]} (CPU): {r['median']:.1f}x [{r['min']:.1f}, {r['max']:.1f}]"
            )
    head = f"{'budget':>7} {'planner':<15}{'wall ms':>8}{'[p10':>7}{'p90]':>7}{'CPU ms':>8}"
    print(f"\n{head}   stages (median ms)")
    for c in cycles:
        for key in ("incremental", "full_rescoring"):
            s = c[key]
            w, cpu = s["wall_ms"], s["cpu_ms"]
            stages = ", ".join(f"{k} {v:.2f}" for k, v in s["stage_median_ms"].items())
            print(
                f"{c['max_nodes']:>7} {key:<15}{w['median']:>8.2f}{w['p10']:>7.2f}{w['p90']:>7.2f}"
                f"{cpu['median']:>8.2f}   {stages}; IGM queries {100 * s['queried_share_median']:.0f} %"
            )
        ratio = c["full_rescoring"]["cpu_ms"]["median"] / c["incremental"]["cpu_ms"]["median"]
        print(
            f"{'':>7} full / incremental CPU: {ratio:.2f}x; decisions compared {c['decisions_compared']}, "
            f"differing {c['differing_decisions']}"
        )
    target = next((c for c in cycles if c["max_nodes"] == TARGET_NODES), None)
    if target is not None:
        cpu = target["incremental"]["cpu_ms"]["median"]
        wall = target["incremental"]["wall_ms"]["median"]
        verdict = "met" if cpu <= CYCLE_TARGET_MS else "NOT met"
        print(
            f"target: cycle <= {CYCLE_TARGET_MS} ms at {TARGET_NODES} nodes: CPU median {cpu:.2f} ms "
            f"({cpu / CYCLE_TARGET_MS:.2f} of the target, {verdict}); wall {wall:.2f} ms"
        )
    print(
        f"plan() from Python ({py['tree_size']} nodes): wall median {py['wall_ms']['median']:.2f} ms, "
        f"CPU {py['cpu_ms']['median']:.2f} ms"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None, help="output JSON path")
    parser.add_argument("--quick", action="store_true", help="a short check run (not for the README)")
    parser.add_argument("--vertices", type=int, default=None, help="throughput target (default 4000)")
    parser.add_argument("--repeats", type=int, default=None, help="throughput repeats (default 5)")
    parser.add_argument("--cycles", type=int, default=None, help="timed cycles per budget (default 200)")
    parser.add_argument("--nodes", default=None, help="node budgets (default 2000,8000,32000)")
    args = parser.parse_args()
    quick = args.quick
    vertices = args.vertices or (1500 if quick else 4000)
    repeats = args.repeats or (1 if quick else 5)
    cycles = args.cycles or (40 if quick else 200)
    nodes = args.nodes or ("2000,8000" if quick else "2000,8000,32000")

    core = find_core()
    cmd = [str(core), "--vertices", str(vertices), "--repeats", str(repeats), "--cycles", str(cycles)]
    cmd += ["--nodes", nodes, "--ompl-seconds", "30"]
    native = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    through = throughput_summary(native["throughput"])
    py = python_cycles(min(cycles, 100), seed=7)
    result = {
        "benchmark": "bench_planner",
        "command": command_line(sys.argv),
        "quick": quick,
        "machine": machine(),
        "map": native["map"],
        "throughput_runs": native["throughput"],
        "throughput": through,
        "cycles": native["cycles"],
        "cycle_python": py,
        "targets": {"cycle_cpu_median_ms_max": CYCLE_TARGET_MS, "at_nodes": TARGET_NODES},
        "readme": readme_rows(through, native["cycles"], py),
    }
    print_tables(through, native["cycles"], py)
    emit(result, args.json, quiet=True)
    if args.json:
        print(f"wrote {args.json}")
    differing = [c["max_nodes"] for c in native["cycles"] if c["differing_decisions"] != 0]
    if differing:
        print(f"incremental and full rescoring disagree at budgets {differing}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
