"""Environment speed: a 500-step episode with a trivial policy (render + step) should take <= 1 s wall.

The policy drives forward and turns 30 deg after a collision, so every step renders a frame (depth,
instance, category and the RGB picture) and moves the robot with collision checks. The reference in the
same run renders the same 500 poses with the camera only (no RGB, no motion), so the printed ratio is
the environment's overhead over bare rendering. Worlds: the bundled ProcTHOR house with the most boxes
(3 rooms; the ProcTHOR houses have 2-3) and a 6-room world made of two bundled houses side by side.
Each world runs --repeats episodes (seeds 0, 1, ...); the figures are medians over them with min-max,
wall and thread-CPU time. --quick: one episode per world (a check, not a measurement).

    .venv/bin/python benchmarks/bench_env.py --json benchmarks/results/bench_env.json
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from igv.core.motion import MAX_FORWARD
from igv.sim.env import make_env
from igv.sim.episodes import generate_episodes
from igv.sim.procthor import bundled_houses_path, count_houses, load_procthor
from igv.sim.world import World

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _emit import command_line, emit, machine, readme_row, spread  # noqa: E402

STEPS = 500
GOAL_S = 1.0


def side_by_side(a: World, b: World, gap: float = 1.0) -> World:
    """One world holding house a and house b shifted along +x (ids, room ids and parents renumbered)."""
    ax0, _, ax1, _ = a.bounds()
    bx0, _, _, _ = b.bounds()
    shift = ax1 + gap - bx0
    offset = len(a.instances)
    moved = []
    for inst in b.instances:
        boxes = inst.boxes.copy()
        boxes[:, 0] += shift
        moved.append(
            dataclasses.replace(
                inst,
                id=inst.id + offset,
                boxes=boxes,
                room=None if inst.room is None else f"b:{inst.room}",
                parent=None if inst.parent is None else inst.parent + offset,
            )
        )
    rooms = [
        dataclasses.replace(r, id=f"b:{r.id}", polygon=r.polygon + np.array([shift, 0.0])) for r in b.rooms
    ]
    return World(
        f"{a.name}+{b.name}", list(a.categories), [*a.instances, *moved], [*a.rooms, *rooms], a.navigation
    )


def run_episode(world: World, seed: int) -> dict:
    episode = generate_episodes([world], 1, relocation=1.0, seed=seed)[0]
    from igv.sim.episodes import apply_relocations

    world_t = apply_relocations(world, episode.relocations)
    env = make_env(world, world_t, episode)
    _ = world_t.box_world, world_t.navigable  # built once per episode, outside the timed loop
    t0, c0 = time.perf_counter(), time.thread_time()
    env.reset()
    poses = []
    collided = False
    for _ in range(STEPS):
        poses.append(env.camera_pose())
        _, done, info = env.step((MAX_FORWARD, math.radians(30.0) if collided else 0.0))
        collided = info["collided"]
        if done:
            break
    episode_s, episode_cpu_s = time.perf_counter() - t0, time.thread_time() - c0
    t0, c0 = time.perf_counter(), time.thread_time()
    for pose in poses:
        env.camera.render(pose)
    render_s, render_cpu_s = time.perf_counter() - t0, time.thread_time() - c0
    frame = env.camera.render(poses[0])
    t0 = time.perf_counter()
    for _ in poses:
        env.camera.render_rgb(frame["category"], frame["depth"], env.palette)
    rgb_s = time.perf_counter() - t0
    return {
        "steps": len(poses),
        "episode_s": episode_s,
        "episode_cpu_s": episode_cpu_s,
        "render_only_s": render_s,
        "render_only_cpu_s": render_cpu_s,
        "rgb_s": rgb_s,
        "ratio_vs_render_only": episode_cpu_s / render_cpu_s,
        "path_length": env.path_length,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--quick", action="store_true", help="one episode per world (a check)")
    parser.add_argument("--repeats", type=int, default=None, help="episodes per world (default 5)")
    args = parser.parse_args()
    repeats = args.repeats or (1 if args.quick else 5)
    houses = [load_procthor(index=i) for i in range(count_houses(bundled_houses_path()))]
    largest = sorted(houses, key=lambda w: sum(len(i.boxes) for i in w.instances))
    worlds = {
        f"{largest[-1].name} ({len(largest[-1].rooms)} rooms)": largest[-1],
        f"two houses side by side ({len(largest[-1].rooms) + len(largest[-2].rooms)} rooms)": side_by_side(
            largest[-1], largest[-2]
        ),
    }
    results, rows = {}, []
    for name, world in worlds.items():
        runs = [run_episode(world, seed) for seed in range(repeats)]
        summary = {
            key: spread([r[key] for r in runs])
            for key in ("episode_s", "episode_cpu_s", "render_only_s", "render_only_cpu_s", "rgb_s")
        }
        ratio = spread([r["ratio_vs_render_only"] for r in runs])
        boxes = int(sum(len(i.boxes) for i in world.instances))
        episode = summary["episode_s"]
        render_cpu = summary["render_only_cpu_s"]["median"]
        results[name] = {
            "runs": runs,
            **summary,
            "ratio_vs_render_only": ratio,
            "boxes": boxes,
            "goal_s": GOAL_S,
            "meets_goal": episode["median"] <= GOAL_S,
        }
        rows.append(
            readme_row(
                f"environment, {STEPS}-step episode (render + RGB + motion), {name}",
                episode["median"],
                "s",
                low=episode["min"],
                high=episode["max"],
                cpu=summary["episode_cpu_s"]["median"],
                reference=f"the CPU time of rendering the same poses only ({render_cpu:.3f} s)",
                ratio=ratio["median"],
                target=f"<= {GOAL_S:g} s",
                met=episode["median"] <= GOAL_S,
            )
        )
        print(
            f"{name}: {runs[0]['steps']} steps in {episode['median']:.3f} s median "
            f"[{episode['min']:.3f}, {episode['max']:.3f}] over {repeats} (CPU "
            f"{summary['episode_cpu_s']['median']:.3f} s; goal <= {GOAL_S:g} s); render only "
            f"{summary['render_only_cpu_s']['median']:.3f} CPU-s -> ratio {ratio['median']:.2f}; RGB "
            f"{summary['rgb_s']['median']:.3f} s; {boxes} boxes"
        )
    out = {
        "benchmark": "bench_env",
        "command": command_line(sys.argv),
        "quick": args.quick,
        "machine": machine(),
        "results": results,
        "readme": rows,
    }
    emit(out, args.json, quiet=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
