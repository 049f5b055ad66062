"""Whole agent step (camera + mapping + perception + planning), where its time goes, and how mapping scales
with the house.

Runs search episodes with the full IGV-RRT agent (caption scorer, sim detector) on the bundled houses and,
when ../shared/data holds them, on the 26 m2 bundled house 0 and the 168 m2 house 0 of houses_large_dev.
Per episode: the agent step's median and 10th / 90th percentile in wall time and process CPU time, the
per-stage medians of the agent's own timings (wall: perception, mapping, planning, control), and the
simulator step measured in the same run (render + env.step: the reference).

Mapping CPU: each episode's frames (and its v_obs) are replayed through a fresh ``MapState`` after the
episode, timing ``update`` in thread CPU time frame by frame: the mapping stage on exactly the agent's
frames without perception or planning between them. Scaling (issue 17: the 168 m2 house within 1.3x of the
26 m2 one):

* ``houses``: mapping CPU median of the 168 m2 house's episode over the 26 m2 house's (each its own frames:
  bigger rooms also mean longer rays, so more voxels per frame), over all steps and over the first k steps
  of both (k the shorter episode's length: the same phases, look-around then planning), from a second
  replay of both episodes in the order small, large, large, small (``paired_replay_cpu_ms``, each frame the
  mean of its two replays: a steady drift of the machine's speed weighs on both alike);
* ``grid``: the 26 m2 episode's frames replayed on a grid the size of the 168 m2 house's agent grid over the
  same frames on its own grid (map size alone; replayed in the order own, large, large, own like the
  houses);
* ``ray_work``: what the frames ask of the occupancy insert, which casts one ray per distinct endpoint voxel
  and pays per voxel step (``OccupancyInsertStats.ray_voxels``): the 168 m2 frames' median voxel steps over
  the 26 m2 frames', and the mapping CPU per voxel step, large over small (near 1 when the cost follows
  the frames' rays and not the map's size).

bench_map_houses.py makes the same comparison over groups of houses (every bundled 3-room house against
houses of 4-10 rooms), raw and at equal ray work.

Each bundled episode runs ``--repeats`` times (3 by default; seeded, so the same steps each time) and each
step counts with its median time over the runs: a step slowed by another process in one run does not move
the headline, and each run's own pooled median is kept beside it (``..._of_each_run``) as its spread.

Start-up: ``igv search`` run three times in one output folder (the first builds and caches the prior), its
own ``startup_cpu_s`` each time: process CPU from its start to the first step.

Targets (issue 17): agent step <= 5 ms median CPU over every step of the episodes; the scaling ratios
<= 1.3; start-up <= 3 s CPU after the first run.

    .venv/bin/python benchmarks/bench_agent.py --json outputs/bench/bench_agent.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _emit import command_line, emit, machine, readme_row, spread  # noqa: E402
from igv import native_core  # noqa: E402
from igv.config import RunConfig  # noqa: E402
from igv.core.observation import Observation  # noqa: E402
from igv.mapping.state import MapState  # noqa: E402
from igv.runs.episode import build_agent, load_or_build_prior, make_setup  # noqa: E402
from igv.sim.env import make_env  # noqa: E402

LARGE_HOUSES = (
    Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor" / "houses_large_dev.jsonl.gz"
)
# (houses file or None for the bundled sample, index, target, seed)
EPISODES = [(None, 1, "HousePlant", 0), (None, 0, "Vase", 0), (None, 2, "Laptop", 0)]
SMALL = (None, 0, "Book", 0)  # 26 m2 of navigable floor
LARGE = (str(LARGE_HOUSES), 0, "Book", 0)  # 168 m2
STAGES = ("perception_ms", "mapping_ms", "planning_ms", "control_ms")
TARGET_STEP_CPU_MS = 5.0
TARGET_SCALING = 1.3
TARGET_STARTUP_S = 3.0


def replay_state(setup, grid, config: RunConfig) -> MapState:
    """A fresh map state on an IGM with 20 seeded anchors over ``grid``, so that the refresh keeps the best
    unexplored mode as the agent's does."""
    igm = native_core().mapping.InfoGainMap(grid)
    rng = np.random.default_rng(0)
    x0, y0 = grid.origin_x, grid.origin_y
    size_x, size_y = grid.width * grid.resolution, grid.height * grid.resolution
    mu = np.column_stack([x0 + rng.uniform(0.2, 0.8, 20) * size_x, y0 + rng.uniform(0.2, 0.8, 20) * size_y])
    igm.set_anchors(mu, np.stack([np.eye(2) * 0.5] * 20), rng.uniform(0.2, 1.0, 20))
    return MapState(igm, setup.camera, config.maps)


def replay_tracks(
    tracks: list[tuple], config: RunConfig, ray_voxels: list | None = None
) -> list[list[float]]:
    """Thread-CPU milliseconds of MapState.update for each recorded frame of each track, a track being
    (setup, frames, v_obs, grid) replayed through a fresh :func:`replay_state` on its grid. Each track is
    replayed twice, in the order A B ... B A, and each frame's time is the mean of its two replays: a
    steady drift of the machine's speed then weighs on every track alike, while each replay keeps the
    caches to itself as the agent's one map does (taking the tracks' frames in turn would make the maps
    evict each other, the larger one more). Appends each frame's ray-casting work on the first track
    (voxel steps of its rays, ``OccupancyInsertStats.ray_voxels``) to ``ray_voxels`` when given."""
    passes: list[list[list[float]]] = [[] for _ in tracks]
    order = list(range(len(tracks)))
    for k in order + order[::-1]:
        setup, frames, v_obs, grid = tracks[k]
        maps, times = replay_state(setup, grid, config), []
        for (obs, _, _), v in zip(frames, v_obs, strict=True):
            c = time.thread_time()
            maps.update(obs, v)
            times.append(1e3 * (time.thread_time() - c))
            if k == 0 and ray_voxels is not None and not passes[0]:
                ray_voxels.append(maps.last_insert.ray_voxels)
        passes[k].append(times)
    return [np.mean(np.asarray(both), axis=0).tolist() for both in passes]


def replay_mapping(
    setup, frames, v_obs, config: RunConfig, grids=None, ray_voxels: list | None = None
) -> list[list[float]]:
    """:func:`replay_tracks` of one episode's frames on each of ``grids`` (default: its own grid)."""
    grids = grids if grids is not None else [frames[0][2]]
    return replay_tracks([(setup, frames, v_obs, grid) for grid in grids], config, ray_voxels)


def run(houses: str | None, index: int, target: str, seed: int, steps: int, cache: Path) -> dict:
    setup = make_setup(houses, index, target, 1.0, seed)
    graph = load_or_build_prior(
        setup, cache / f"prior_{Path(houses or 'bundled').stem}_{index}_{seed}.json", seed
    )
    config = RunConfig()
    agent = build_agent(setup, graph, config)
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=steps)
    obs, done = env.reset(), False
    agent.reset()
    agent_wall, agent_cpu, env_ms, frames, new_texts = [], [], [], [], []
    grid = agent.maps.grid
    text_stats = agent.scorer.embedder.stats  # the caption scorer's string cache: what each step embedded
    while not done:
        computed = text_stats.computed
        w0, c0 = time.perf_counter(), time.process_time()
        action = agent.act(obs)
        w1, c1 = time.perf_counter(), time.process_time()
        new_texts.append(text_stats.computed - computed)
        frames.append((Observation(obs.rgb, obs.depth, obs.pose, obs.camera, step=obs.step), action, grid))
        obs, done, _ = env.step(action)
        env_ms.append(1e3 * (time.perf_counter() - w1))
        agent_wall.append(1e3 * (w1 - w0))
        agent_cpu.append(1e3 * (c1 - c0))
    timings = agent.trace.timings
    ray_voxels: list[int] = []
    (mapping_cpu,) = replay_mapping(setup, frames, agent.trace.v_obs, config, ray_voxels=ray_voxels)
    return {
        "episode": f"{setup.world_T.name}/{target}/seed{seed}",
        "grid": list(grid.shape),
        "steps": len(agent_wall),
        "agent_step_wall_ms": spread(agent_wall),
        "agent_step_cpu_ms": spread(agent_cpu),
        "sim_step_wall_ms": spread(env_ms),
        "stages_median_wall_ms": {
            s: round(float(np.median([getattr(t, s) for t in timings])), 3) for s in STAGES
        },
        "mapping_replay_cpu_ms": spread(mapping_cpu),
        "ray_voxels_per_frame": spread(ray_voxels),
        "caption_forwards": caption_split(agent_wall, agent_cpu, new_texts),
        "_mapping_cpu": mapping_cpu,
        "_ray_voxels": ray_voxels,
        "_agent_cpu": agent_cpu,
        "_agent_wall": agent_wall,
        "_new_texts": new_texts,
        "_sim_wall": env_ms,
        "_frames": frames,
        "_v_obs": list(agent.trace.v_obs),
        "_setup": setup,
    }


def combine_runs(runs: list[dict]) -> dict:
    """One row from repeated runs of the same seeded episode: each step's median time over the runs (a
    step slowed in one run by another process on the machine does not count), the rest from the first run.
    The runs must have taken the same steps and embedded the same strings (the episode is deterministic)."""
    first = runs[0]
    for r in runs[1:]:
        if r["steps"] != first["steps"] or r["_new_texts"] != first["_new_texts"]:
            raise RuntimeError(
                f"{first['episode']}: the repeated runs differ ({r['steps']} steps against {first['steps']}, "
                "or other strings embedded): the episode is not deterministic"
            )
    if len(runs) == 1:
        return first
    row = dict(first)
    for key in ("_agent_cpu", "_agent_wall", "_sim_wall"):
        row[key] = np.median(np.asarray([r[key] for r in runs]), axis=0).tolist()
    row["agent_step_wall_ms"], row["agent_step_cpu_ms"] = (
        spread(row["_agent_wall"]),
        spread(row["_agent_cpu"]),
    )
    row["sim_step_wall_ms"] = spread(row["_sim_wall"])
    row["caption_forwards"] = caption_split(row["_agent_wall"], row["_agent_cpu"], row["_new_texts"])
    row["repeats"] = len(runs)
    return row


def caption_split(step_wall: list[float], step_cpu: list[float], new_texts: list[int]) -> dict:
    """The agent step split by whether it ran the text model: a step whose caption views were all cached
    costs mapping + planning + the cached scoring; one with a new view adds a MiniLM forward per new string
    (bench_embeddings.py times that forward alone)."""
    ran = [n > 0 for n in new_texts]

    def part(values: list[float], forward: bool) -> dict | None:
        picked = [v for v, r in zip(values, ran, strict=True) if r == forward]
        return spread(picked) if picked else None

    return {
        "steps_with_forward": sum(ran),
        "share_with_forward": round(sum(ran) / len(ran), 3),
        "strings_embedded": int(sum(new_texts)),
        "cpu_ms_with_forward": part(step_cpu, True),
        "cpu_ms_without_forward": part(step_cpu, False),
        "wall_ms_without_forward": part(step_wall, False),
    }


def caption_summary(rows: list[dict]) -> dict:
    """Over the episodes: the share of steps that ran the text model, and the median (of the episodes'
    medians, CPU and wall) of the steps that did not."""
    splits = [r["caption_forwards"] for r in rows]
    steps = sum(r["steps"] for r in rows)
    out = {"share_steps_with_text_forward": round(sum(s["steps_with_forward"] for s in splits) / steps, 3)}
    for clock in ("cpu", "wall"):
        parts = [s[f"{clock}_ms_without_forward"] for s in splits]
        medians = [part["median"] for part in parts if part]
        out[f"agent_step_{clock}_without_forward_median_ms"] = (
            round(float(np.median(medians)), 3) if medians else None
        )
    return out


def pooled_steps(rows: list[dict]) -> dict:
    """Medians over every step of every episode, each step counted once (the headline figures): an
    episode that succeeds at its 11th step, all of it the initial 360 look with a new caption view per
    turn, weighs 11 steps and not as much as a 200-step search, as it would in a median of medians."""
    cpu, wall = (np.concatenate([r[f"_agent_{clock}"] for r in rows]) for clock in ("cpu", "wall"))
    cached = np.concatenate([np.asarray(r["_new_texts"]) == 0 for r in rows])
    sim = np.concatenate([r.get("_sim_wall", []) for r in rows])

    def median(values: np.ndarray) -> float | None:
        return round(float(np.median(values)), 3) if len(values) else None

    return {
        "agent_step_cpu_median_ms": median(cpu),
        "agent_step_wall_median_ms": median(wall),
        "agent_step_cpu_without_forward_median_ms": median(cpu[cached]),
        "agent_step_wall_without_forward_median_ms": median(wall[cached]),
        # the simulator's step in the same run: how fast this machine was (compare runs by this ratio)
        "sim_step_wall_median_ms": median(sim),
        "agent_step_cpu_over_sim_step": round(float(np.median(cpu) / np.median(sim)), 2)
        if len(sim)
        else None,
    }


def ray_work_scaling(small: dict, large: dict) -> dict:
    """What the frames ask of the occupancy insert, 168 over 26 m2: the median voxel steps of a frame's rays
    (exact ray casting pays one per step; bigger rooms have more distinct endpoint voxels and longer rays),
    and the mapping CPU per voxel step (each episode's total CPU over its total steps)."""

    def per_step_ns(row: dict) -> float:
        return 1e6 * float(np.sum(row["_mapping_cpu"])) / max(int(np.sum(row["_ray_voxels"])), 1)

    return {
        "ray_voxels_ratio": round(
            float(np.median(large["_ray_voxels"]) / max(np.median(small["_ray_voxels"]), 1.0)), 3
        ),
        "mapping_ns_per_ray_voxel": {
            "small": round(per_step_ns(small), 2),
            "large": round(per_step_ns(large), 2),
        },
        "mapping_cpu_per_ray_voxel_ratio": round(per_step_ns(large) / per_step_ns(small), 3),
    }


def grid_scaling(small: dict, large_grid_shape: list[int]) -> dict:
    """The small house's frames on its own grid and on a grid of the large house's size (same frames)."""
    config = RunConfig()
    own = small["_frames"][0][2]
    h, w = large_grid_shape
    big = native_core().mapping.Grid2D(
        own.origin_x - 0.5 * (w - own.width) * own.resolution,
        own.origin_y - 0.5 * (h - own.height) * own.resolution,
        own.resolution,
        w,
        h,
    )
    on_own, on_big = replay_mapping(small["_setup"], small["_frames"], small["_v_obs"], config, [own, big])
    return {
        "own_grid": list(own.shape),
        "large_grid": [h, w],
        "own_cpu_ms": spread(on_own),
        "large_cpu_ms": spread(on_big),
        "ratio": round(float(np.median(on_big) / np.median(on_own)), 3),
    }


def search_startup(out: Path, runs: int = 2) -> list[float]:
    """``igv search``'s own start-up figure (``startup_cpu_s``: process CPU from its start to the first
    step, imports, prior and agent), for ``runs`` processes in one output folder: the first builds and
    caches the prior, the later ones load it (issue 17: <= 3 s after the first run)."""
    seconds = []
    for _ in range(runs):
        command = [sys.executable, "-m", "igv", "search", "--out", str(out), "--max-steps", "1"]
        subprocess.run(command, check=True, capture_output=True)
        seconds.append(json.loads((out / "metrics.json").read_text())["startup_cpu_s"])
    return seconds


def public(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.startswith("_")}


def readme_rows(
    rows: list[dict], scaling: dict | None, pooled: dict, startup: list[float] | None = None
) -> list[dict]:
    """The README rows: the whole agent step (``pooled``: :func:`pooled_steps`, CPU median over every step
    of the episodes, one core), the per-step mapping cost of the 168 m2 house against the 26 m2 one
    (each on its own frames) and ``igv search``'s start-up (``startup``: :func:`search_startup`)."""
    walls = [r["agent_step_wall_ms"]["median"] for r in rows]  # the episodes' medians: the spread
    step_cpu = pooled["agent_step_cpu_median_ms"]
    out = [
        readme_row(
            f"whole agent step (perception + mapping + planning), {len(rows)} bundled-house episodes"
            + (f", each step's median of {rows[0]['repeats']} runs" if rows[0].get("repeats", 1) > 1 else ""),
            pooled["agent_step_wall_median_ms"],
            "ms",
            low=min(walls),
            high=max(walls),
            cpu=step_cpu,
            reference=f"the simulator's step in the same run ({pooled['sim_step_wall_median_ms']:.2f} ms: "
            "how fast the machine was)",
            ratio=pooled["agent_step_cpu_over_sim_step"],
            target=f"<= {TARGET_STEP_CPU_MS:g} ms (CPU)",
            met=step_cpu <= TARGET_STEP_CPU_MS,
        )
    ]
    share = caption_summary(rows)["share_steps_with_text_forward"]
    if pooled["agent_step_cpu_without_forward_median_ms"] is not None:
        out.append(
            readme_row(
                f"the same, the steps that embed no new caption view ({100 * (1 - share):.0f} % of them; the "
                "others add a MiniLM forward per new view)",
                pooled["agent_step_wall_without_forward_median_ms"],
                "ms",
                cpu=pooled["agent_step_cpu_without_forward_median_ms"],
            )
        )
    if scaling:
        large = scaling["paired_replay_cpu_ms"]["large"]
        out.append(
            readme_row(
                "mapping per step in a 168 m2 house, its own episode",
                large["median"],
                "ms",
                low=large["p10"],
                high=large["p90"],
                cpu=large["median"],
                reference="the per-step mapping CPU of a 26 m2 house (same grid, other frames)",
                ratio=scaling["houses_ratio"],
                target=f"<= {TARGET_SCALING:g}x the 26 m2 house",
                met=scaling["houses_ratio"] <= TARGET_SCALING,
            )
        )
        rays, work = scaling["large"]["ray_voxels_per_frame"], scaling["ray_work"]
        out.append(
            readme_row(
                "what those frames ask of exact ray casting: voxel steps of a frame's rays, 168 m2 house "
                f"(the mapping CPU per voxel step is {work['mapping_cpu_per_ray_voxel_ratio']:.2f}x the "
                "26 m2 house's)",
                rays["median"],
                "voxel steps",
                low=rays["p10"],
                high=rays["p90"],
                reference="the 26 m2 house's frames",
                ratio=work["ray_voxels_ratio"],
            )
        )
    if startup and len(startup) > 1:
        later = float(np.median(startup[1:]))
        out.append(
            readme_row(
                f"igv search, start-up to its first step (imports, prior, agent), {len(startup) - 1} later "
                f"runs (the first, which builds and caches the prior: {startup[0]:.1f} s)",
                later,
                "s",
                low=min(startup[1:]),
                high=max(startup[1:]),
                cpu=later,
                target=f"<= {TARGET_STARTUP_S:g} s (CPU) after the first run",
                met=later <= TARGET_STARTUP_S,
            )
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--no-scaling", action="store_true", help="skip the 26 / 168 m2 episodes")
    parser.add_argument(
        "--repeats", type=int, default=3, help="runs of each bundled episode; each step's median counts"
    )
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    with tempfile.TemporaryDirectory() as tmp:
        repeated = {e: [run(*e, args.steps, Path(tmp)) for _ in range(args.repeats)] for e in EPISODES}
        runs = {episode: combine_runs(each) for episode, each in repeated.items()}
        rows = list(runs.values())
        # each run's own pooled median: the spread of the headline figure over the repeats
        by_run = [pooled_steps([each[k] for each in repeated.values()]) for k in range(args.repeats)]
        startup = search_startup(Path(tmp) / "search", runs=3)
        scaling = None
        if not args.no_scaling and LARGE_HOUSES.exists():
            small = runs[SMALL] if SMALL in runs else run(*SMALL, args.steps, Path(tmp))
            large = run(*LARGE, args.steps, Path(tmp))
            # Both episodes' frames replayed again, each on its own grid, in the order small large large
            # small (replay_tracks): a drift of the machine's speed weighs on both alike.
            on_small, on_large = replay_tracks(
                [(r["_setup"], r["_frames"], r["_v_obs"], r["_frames"][0][2]) for r in (small, large)],
                RunConfig(),
            )
            houses_ratio = float(np.median(on_large) / np.median(on_small))
            # The same phases of both searches (the initial 360 look, then planning): their first k steps.
            k = min(small["steps"], large["steps"])
            prefix_ratio = float(np.median(on_large[:k]) / np.median(on_small[:k]))
            scaling = {
                "small": public(small),
                "large": public(large),
                "paired_replay_cpu_ms": {"small": spread(on_small), "large": spread(on_large)},
                "houses_ratio": round(houses_ratio, 3),
                "houses_ratio_first_steps": {"steps": k, "ratio": round(prefix_ratio, 3)},
                "ray_work": ray_work_scaling(
                    {**small, "_mapping_cpu": on_small}, {**large, "_mapping_cpu": on_large}
                ),
                "grid": grid_scaling(small, large["grid"]),
            }
    print(
        f"{'episode':34s} {'steps':>5s} {'cpu med':>8s} {'wall med':>8s} {'map cpu':>8s}  "
        "stage medians (wall ms)"
    )
    for r in rows + ([scaling["large"]] if scaling else []):
        stages = "  ".join(f"{k[:-3]} {v:.2f}" for k, v in r["stages_median_wall_ms"].items())
        print(
            f"{r['episode']:34s} {r['steps']:5d} {r['agent_step_cpu_ms']['median']:8.2f} "
            f"{r['agent_step_wall_ms']['median']:8.2f} {r['mapping_replay_cpu_ms']['median']:8.2f}  {stages}"
        )
    pooled = pooled_steps(rows)
    step_cpu = pooled["agent_step_cpu_median_ms"]
    by_episode = caption_summary(rows)
    summary = {
        **pooled,
        "repeats": args.repeats,
        "agent_step_cpu_median_ms_of_each_run": [r["agent_step_cpu_median_ms"] for r in by_run],
        "sim_step_wall_median_ms_of_each_run": [r["sim_step_wall_median_ms"] for r in by_run],
        "meets_step_target": step_cpu <= TARGET_STEP_CPU_MS,
        "search_startup_cpu_s": {"first_run": startup[0], "later_runs": startup[1:]},
        "share_steps_with_text_forward": by_episode["share_steps_with_text_forward"],
        "agent_step_cpu_median_of_episode_medians_ms": round(
            float(np.median([r["agent_step_cpu_ms"]["median"] for r in rows])), 3
        ),
        "agent_step_cpu_without_forward_median_of_episode_medians_ms": by_episode[
            "agent_step_cpu_without_forward_median_ms"
        ],
        "agent_step_wall_without_forward_median_of_episode_medians_ms": by_episode[
            "agent_step_wall_without_forward_median_ms"
        ],
    }
    print(
        f"agent step median {step_cpu:.2f} ms CPU over all {sum(r['steps'] for r in rows)} steps "
        f"({'meets' if summary['meets_step_target'] else 'misses'} <= {TARGET_STEP_CPU_MS} ms; median of the "
        f"episodes' medians {summary['agent_step_cpu_median_of_episode_medians_ms']:.2f}); "
        f"{100 * summary['share_steps_with_text_forward']:.0f} % of the steps embed a new caption view, the "
        f"others take {summary['agent_step_cpu_without_forward_median_ms']:.2f} ms CPU"
    )
    print(
        f"igv search start-up to its first step: {startup[0]:.2f} s CPU on the first run (builds the prior), "
        f"{', '.join(f'{x:.2f}' for x in startup[1:])} s on the later ones (target <= {TARGET_STARTUP_S:g} s)"
    )
    if scaling:
        summary["mapping_scaling_houses"] = scaling["houses_ratio"]
        summary["mapping_scaling_houses_first_steps"] = scaling["houses_ratio_first_steps"]["ratio"]
        summary["mapping_scaling_grid"] = scaling["grid"]["ratio"]
        summary["mapping_ray_voxels_ratio"] = scaling["ray_work"]["ray_voxels_ratio"]
        summary["mapping_cpu_per_ray_voxel_ratio"] = scaling["ray_work"]["mapping_cpu_per_ray_voxel_ratio"]
        print(
            f"mapping CPU per step, 168 / 26 m2: houses {scaling['houses_ratio']}x (own frames; "
            f"{scaling['houses_ratio_first_steps']['ratio']}x over the first "
            f"{scaling['houses_ratio_first_steps']['steps']} steps of each), grid "
            f"{scaling['grid']['ratio']}x (same frames on a {scaling['grid']['large_grid']} grid); target <= "
            f"{TARGET_SCALING}x. Its frames' rays: {scaling['ray_work']['ray_voxels_ratio']}x the voxel "
            f"steps, {scaling['ray_work']['mapping_cpu_per_ray_voxel_ratio']}x the mapping CPU per voxel step"
        )
    result = {
        "episodes": [public(r) for r in rows],
        "scaling": scaling,
        "summary": summary,
        "machine": machine(),
        "command": command_line(sys.argv),
        "quick": False,
        "readme": readme_rows(rows, scaling, pooled, startup),
    }
    emit(result, args.json)


if __name__ == "__main__":
    main()
