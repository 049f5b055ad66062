"""OccupancyMap speed: OctoMap insert + incremental 2D projection per 160 x 120 frame, against the library's
own insertion on the same frames.

Target (issue 17): insert + projection <= 3 ms per frame at 0.1 m voxels (median thread CPU time), with the
occupancy of the library's full insertion (``insertPointCloud``, discretised: what the map did before).
Both sides run on the same frames, in alternating passes (batched, reference, batched, reference, ...), each
on a fresh map so that only one octree is in memory at a time (as in the agent), times pooled per method:

* ``batched``: ``insert_depth`` (default method) + ``project`` of the obstacle band;
* ``octomap``: ``insert_depth(method="octomap")`` into a second map + its ``project``: the reference.

The printed ratio is reference / batched (CPU medians). Agreement: the fraction of grid cells whose
projected state (unknown / free / occupied) is the same in both maps, for two bands, after every 10th frame
and at the end. Frames (rendering is not timed):

* ``episode``: a scripted episode in the bundled house 0 through the simulator (a 360 look, then drives and
  turns), the camera's observations as the agent receives them;
* ``episode_large``: the same in the 168 m2 house 0 of ``houses_large_dev`` (when ../shared/data has it);
* ``loop``: a loop around a seeded 16 x 16 m box house (``BoxWorld``), pitch wobbling +-0.1 rad.

Per step: median, 10th and 90th percentile of thread CPU time and of wall time (ms).

    .venv/bin/python benchmarks/bench_occupancy.py --json outputs/bench/bench_occupancy.json
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _emit import command_line, emit, machine, readme_row  # noqa: E402
from igv import native_core  # noqa: E402
from igv.core.observation import CameraConfig  # noqa: E402

core = native_core()
TARGET_MS = 3.0
AGREEMENT_TARGET = 0.99
HOUSE = 16.0  # metres, centred in the 20 x 20 m map of the loop frames
BANDS = ((0.1, 1.5), (0.3, 0.9))
LARGE_HOUSES = (
    Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor" / "houses_large_dev.jsonl.gz"
)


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


def loop_frames(frames: int, seed: int, cfg: CameraConfig):
    """(grid, [(depth, camera pose)]) on a loop looking outward-ahead in the box house."""
    boxes = box_house(seed)
    ids = np.arange(len(boxes), dtype=np.int32)
    world = core.sim.BoxWorld(boxes, ids, ids)
    out = []
    for i in range(frames):
        a = 2.0 * math.pi * i / frames
        yaw = a + 0.5 * math.pi + 0.6 * math.sin(3 * a)
        pose = np.array([4.5 * math.cos(a), 4.5 * math.sin(a), cfg.mount_height, yaw, 0.1 * math.sin(5 * a)])
        depth, _, _ = world.render(pose, cfg.width, cfg.height, cfg.hfov, cfg.min_depth, cfg.max_depth)
        out.append((depth, pose))
    return core.mapping.Grid2D.covering(-10.0, -10.0, 20.0, 20.0, 0.05), out


def episode_frames(frames: int, houses: str | None = None, house: int = 0):
    """(grid, [(depth, camera pose)]) of a simulator episode in a ProcTHOR house (default: the bundled
    house 0): a 360 look, then it drives while the view ahead is open for 1 m and turns otherwise (a
    wanderer, deterministic)."""
    from igv.core.motion import Action
    from igv.runs.episode import make_setup
    from igv.sim.env import make_env

    setup = make_setup(houses, house, "Book", 1.0, 0)
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=frames + 1)
    obs = env.reset()
    out = [(obs.depth, obs.camera)]
    for k in range(frames - 1):
        ahead = obs.depth[50:70, 70:90]
        open_ahead = np.isfinite(ahead).all() and float(ahead.min()) > 1.0
        action = Action(turn=math.radians(30)) if k < 12 or not open_ahead else Action(forward=0.25)
        obs, done, _ = env.step(action)
        out.append((obs.depth, obs.camera))
        if done:
            break
    return setup.world_T.grid, out


def timed(fn, *args, **kwargs) -> tuple[float, float, object]:
    """Wall and thread-CPU milliseconds of one call (single-threaded C++ in this thread, GIL released)."""
    wall, cpu = time.perf_counter(), time.thread_time()
    result = fn(*args, **kwargs)
    return 1e3 * (time.perf_counter() - wall), 1e3 * (time.thread_time() - cpu), result


def spread(values: list[float]) -> dict[str, float]:
    v = np.asarray(values)
    return {
        "median": round(float(np.median(v)), 3),
        "p10": round(float(np.percentile(v, 10)), 3),
        "p90": round(float(np.percentile(v, 90)), 3),
    }


def agreement(a, b) -> float:
    return float((np.asarray(a) == np.asarray(b)).mean())


def run_pass(grid, frames, cfg: CameraConfig, octree_resolution: float, method: str):
    """One map fed every frame with `method`: per-frame (wall, CPU) of insert and of the band's projection,
    the projections of both bands at every 10th frame and at the end, and the map."""
    occ = core.mapping.OccupancyMap(grid, octree_resolution)
    band = BANDS[0]
    occ.project(*band)  # the first projection of a band is a full one; later ones are incremental
    times: dict[str, list[tuple[float, float]]] = {
        "insert": [],
        "project": [],
        "frontiers": [],
        "project_full": [],
    }
    snapshots = []
    for k, (depth, pose) in enumerate(frames):
        w_i, c_i, _ = timed(occ.insert_depth, depth, pose, cfg.hfov, cfg.max_depth, method=method)
        w_p, c_p, _ = timed(occ.project, *band)
        times["insert"].append((w_i, c_i))
        times["project"].append((w_p, c_p))
        if method == "batched":
            times["frontiers"].append(timed(occ.frontiers, *band)[:2])
            times["project_full"].append(timed(occ.project_full, *band)[:2])
        if k % 10 == 9 or k == len(frames) - 1:
            snapshots.append([occ.project(*b) for b in BANDS])
    return times, snapshots, occ


def bench(grid, frames, cfg: CameraConfig, octree_resolution: float, repeats: int) -> dict:
    """Both methods on the same frames: `repeats` rounds of a batched pass then a reference pass, each on a
    fresh map (one map in memory at a time, as the agent has), per-frame times pooled over the rounds."""
    wall: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}

    def add(step: str, pairs) -> None:
        wall.setdefault(step, []).extend(w for w, _ in pairs)
        cpu.setdefault(step, []).extend(c for _, c in pairs)

    for _ in range(repeats):
        ours, our_snaps, batched = run_pass(grid, frames, cfg, octree_resolution, "batched")
        theirs, their_snaps, reference = run_pass(grid, frames, cfg, octree_resolution, "octomap")
        add("insert", ours["insert"])
        add("project", ours["project"])
        add(
            "insert_project",
            [(a[0] + b[0], a[1] + b[1]) for a, b in zip(ours["insert"], ours["project"], strict=True)],
        )
        add("frontiers", ours["frontiers"])
        add("project_full", ours["project_full"])
        add("reference_insert", theirs["insert"])
        add(
            "reference_insert_project",
            [(a[0] + b[0], a[1] + b[1]) for a, b in zip(theirs["insert"], theirs["project"], strict=True)],
        )
    checks = [
        min(agreement(x, y) for x, y in zip(a, b, strict=True))
        for a, b in zip(our_snaps, their_snaps, strict=True)
    ]
    final = {
        f"{lo}-{hi} m": agreement(batched.project(lo, hi), reference.project(lo, hi)) for lo, hi in BANDS
    }
    p = batched.project(*BANDS[0])
    ratio = float(np.median(cpu["reference_insert_project"]) / np.median(cpu["insert_project"]))
    return {
        "frames": len(frames),
        "repeats": repeats,
        "grid": f"{grid.width}x{grid.height} @ {grid.resolution} m",
        "octree_resolution_m": octree_resolution,
        "cpu_ms": {k: spread(v) for k, v in cpu.items()},
        "wall_ms": {k: spread(v) for k, v in wall.items()},
        "reference_over_batched_cpu": round(ratio, 2),
        "cell_agreement_final": final,
        "cell_agreement_min_over_checks": round(min(checks), 6),
        "octree_nodes": {"batched": int(batched.num_nodes), "reference": int(reference.num_nodes)},
        "cells": {
            "free": int((p == 0).sum()),
            "occupied": int((p == 1).sum()),
            "unknown": int((p == -1).sum()),
        },
        "meets_target_cpu": bool(np.median(cpu["insert_project"]) <= TARGET_MS),
        "meets_agreement": bool(min(final.values()) >= AGREEMENT_TARGET),
    }


SCENARIO_NAMES = {
    "episode": "a recorded episode, bundled house",
    "episode_large": "a recorded episode, 168 m2 house",
    "loop": "a synthetic loop",
}


def readme(name: str, r: dict) -> dict:
    """The README row of one scenario: batched insert + projection against OctoMap's own insertion."""
    c, w = r["cpu_ms"]["insert_project"], r["wall_ms"]["insert_project"]
    return readme_row(
        f"OctoMap insert + 2D projection at 0.1 m, {SCENARIO_NAMES.get(name, name)} "
        f"(cell agreement with the library's insertion {min(r['cell_agreement_final'].values()):.4f})",
        w["median"],
        "ms",
        low=w["p10"],
        high=w["p90"],
        cpu=c["median"],
        reference="faster than OctoMap's insertPointCloud on the same frames",
        ratio=r["reference_over_batched_cpu"],
        target=f"<= {TARGET_MS:g} ms (CPU)",
        met=bool(r["meets_target_cpu"]),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument(
        "--frames", type=int, default=100, help="frames per scenario (median over them), >= 20"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--octree-resolution", type=float, default=0.1)
    parser.add_argument("--repeats", type=int, default=2, help="rounds of (batched pass, reference pass)")
    args = parser.parse_args()
    if args.frames < 20:
        parser.error(f"--frames must be >= 20, got {args.frames}")
    cfg = CameraConfig()
    scenarios = {"episode": episode_frames(args.frames)}
    if LARGE_HOUSES.exists():  # the 168 m2 house of the shared development data
        scenarios["episode_large"] = episode_frames(args.frames, str(LARGE_HOUSES), 0)
    scenarios["loop"] = loop_frames(args.frames, args.seed, cfg)
    result = {
        "setup": {
            "depth": f"{cfg.width}x{cfg.height}",
            "band_m": list(BANDS[0]),
            "target_insert_project_cpu_ms": TARGET_MS,
            "agreement_target": AGREEMENT_TARGET,
            "timing": "per frame, thread CPU and wall; both methods on the same frames, alternating passes; "
            "median / p10 / p90 over frames and rounds",
        },
        "scenarios": {
            name: bench(g, f, cfg, args.octree_resolution, args.repeats) for name, (g, f) in scenarios.items()
        },
        "machine": machine(),
        "command": command_line(sys.argv),
        "quick": False,
    }
    result["readme"] = [readme(name, r) for name, r in result["scenarios"].items()]
    print(f"{'scenario':13s} {'step':26s} {'cpu med':>8s} {'p10':>7s} {'p90':>7s} {'wall med':>9s}")
    for name, r in result["scenarios"].items():
        for step in ("insert_project", "reference_insert_project", "project", "frontiers"):
            c, w = r["cpu_ms"][step], r["wall_ms"][step]
            print(
                f"{name:9s} {step:26s} {c['median']:8.2f} {c['p10']:7.2f} {c['p90']:7.2f} {w['median']:9.2f}"
            )
        print(
            f"{name:13s} reference / batched {r['reference_over_batched_cpu']}x CPU; agreement "
            f"{r['cell_agreement_final']}; target <= {TARGET_MS} ms CPU: "
            f"{'meets' if r['meets_target_cpu'] else 'MISSES'}"
        )
    emit(result, args.json)


if __name__ == "__main__":
    main()
