"""bench_agent.py splits the agent step by whether it ran the text model; the split is checked on a
hand-made step list (which steps embedded a string is known, so are the medians)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _bench_agent():
    spec = importlib.util.spec_from_file_location("bench_agent", REPO / "benchmarks" / "bench_agent.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_steps_are_split_by_whether_a_string_was_embedded() -> None:
    bench = _bench_agent()
    cpu = [9.0, 2.0, 8.0, 3.0, 4.0]
    wall = [9.5, 2.5, 8.5, 3.5, 4.5]
    split = bench.caption_split(wall, cpu, [1, 0, 2, 0, 0])
    assert split["steps_with_forward"] == 2
    assert split["share_with_forward"] == 0.4
    assert split["strings_embedded"] == 3
    assert split["cpu_ms_with_forward"]["median"] == 8.5
    assert split["cpu_ms_without_forward"]["median"] == 3.0
    assert split["wall_ms_without_forward"]["median"] == 3.5


def test_the_summary_pools_steps_and_takes_the_median_of_the_episodes() -> None:
    bench = _bench_agent()
    episodes = [
        ([5.0, 1.0, 1.0], [1, 0, 0]),  # no-forward median 1.0
        ([6.0, 6.0, 2.0, 4.0], [1, 1, 0, 0]),  # 3.0
        ([7.0, 5.0], [1, 0]),  # 5.0
    ]
    rows = [
        {"steps": len(cpu), "caption_forwards": bench.caption_split(cpu, cpu, new)} for cpu, new in episodes
    ]
    summary = bench.caption_summary(rows)
    assert summary["share_steps_with_text_forward"] == round(4 / 9, 3)
    assert summary["agent_step_cpu_without_forward_median_ms"] == 3.0
    assert summary["agent_step_wall_without_forward_median_ms"] == 3.0


def test_an_episode_where_every_step_embeds_has_no_cached_part() -> None:
    bench = _bench_agent()
    split = bench.caption_split([4.0], [4.0], [1])
    assert split["cpu_ms_without_forward"] is None
    rows = [{"steps": 1, "caption_forwards": split}]
    assert bench.caption_summary(rows)["agent_step_cpu_without_forward_median_ms"] is None


def test_the_headline_step_median_counts_every_step_once() -> None:
    """A short episode (3 steps at 15 ms, all embedding) beside a long one (7 steps, one embedding): the
    pooled median is the mean of the 5th and 6th of the 10 sorted steps (3.5 and 4.0), not the median of
    the two episodes' medians (15 and 3: 9.0); the no-forward median pools the long episode's six cached
    steps only (2, 2.5, 3, 3, 3.5, 4: 3.0)."""
    bench = _bench_agent()
    long_cpu = [2.0, 3.0, 4.0, 9.0, 3.5, 2.5, 3.0]
    rows = [
        {"_agent_cpu": [15.0] * 3, "_agent_wall": [16.0] * 3, "_new_texts": [1, 2, 1]},
        {"_agent_cpu": long_cpu, "_agent_wall": long_cpu, "_new_texts": [0, 0, 0, 1, 0, 0, 0]},
    ]
    pooled = bench.pooled_steps(rows)
    assert pooled["agent_step_cpu_median_ms"] == 3.75
    assert pooled["agent_step_wall_median_ms"] == 3.75
    assert pooled["agent_step_cpu_without_forward_median_ms"] == 3.0
    assert pooled["agent_step_wall_without_forward_median_ms"] == 3.0
    assert pooled["sim_step_wall_median_ms"] is None  # no simulator steps given: no reference ratio
    assert pooled["agent_step_cpu_over_sim_step"] is None
    rows[0]["_sim_wall"], rows[1]["_sim_wall"] = [0.5] * 3, [1.5] * 7
    assert bench.pooled_steps(rows)["agent_step_cpu_over_sim_step"] == 2.5  # 3.75 over the median 1.5


def test_ray_work_scaling_compares_the_frames_voxel_steps_and_the_cpu_per_step() -> None:
    bench = _bench_agent()
    small = {"_mapping_cpu": [1.0, 2.0, 3.0], "_ray_voxels": [1000, 2000, 3000]}  # 6 ms / 6000: 1000 ns
    large = {"_mapping_cpu": [2.0, 2.0], "_ray_voxels": [4000, 4000]}  # 4 ms / 8000: 500 ns
    work = bench.ray_work_scaling(small, large)
    assert work["ray_voxels_ratio"] == 2.0  # medians 4000 over 2000
    assert work["mapping_ns_per_ray_voxel"] == {"small": 1000.0, "large": 500.0}
    assert work["mapping_cpu_per_ray_voxel_ratio"] == 0.5


def test_repeated_runs_count_each_steps_median_and_must_have_taken_the_same_steps() -> None:
    import pytest

    bench = _bench_agent()

    def row(cpu, new=(1, 0, 0)):
        return {
            "episode": "e",
            "steps": len(cpu),
            "_agent_cpu": list(cpu),
            "_agent_wall": list(cpu),
            "_sim_wall": [1.0] * len(cpu),
            "_new_texts": list(new),
        }

    # the third step was slowed in one run (40 ms): its median over the three runs is 3.0
    combined = bench.combine_runs([row([9.0, 2.0, 3.0]), row([7.0, 2.5, 40.0]), row([8.0, 2.2, 3.0])])
    assert combined["_agent_cpu"] == [8.0, 2.2, 3.0]
    assert combined["agent_step_cpu_ms"]["max"] == 8.0
    assert combined["caption_forwards"]["cpu_ms_without_forward"]["median"] == 2.6
    assert combined["repeats"] == 3
    with pytest.raises(RuntimeError, match="not deterministic"):
        bench.combine_runs([row([1.0, 2.0, 3.0]), row([1.0, 2.0, 3.0], new=(0, 1, 0))])


def test_the_startup_row_is_the_median_of_the_later_runs_and_names_the_first() -> None:
    bench = _bench_agent()
    pooled = {
        "agent_step_cpu_median_ms": 4.0,
        "agent_step_wall_median_ms": 4.1,
        "agent_step_cpu_without_forward_median_ms": None,
        "sim_step_wall_median_ms": 1.0,
        "agent_step_cpu_over_sim_step": 4.0,
    }
    split = bench.caption_split([4.1], [4.0], [0])
    rows = [{"agent_step_wall_ms": {"median": 4.1}, "caption_forwards": split, "steps": 1}]
    (startup,) = [
        r for r in bench.readme_rows(rows, None, pooled, [5.0, 2.5, 3.5]) if "start-up" in r["what"]
    ]
    assert startup["value"] == 3.0 and (startup["low"], startup["high"]) == (2.5, 3.5)
    assert "5.0 s" in startup["what"] and startup["met"] is True
    (slow,) = [r for r in bench.readme_rows(rows, None, pooled, [5.0, 3.2]) if "start-up" in r["what"]]
    assert slow["met"] is False


def test_the_mapping_replay_gives_one_time_per_frame_and_track_and_the_first_tracks_ray_work() -> None:
    """Three frames of the bundled house replayed on its grid as one track and as two: one timing per frame
    and track, and the ray work of the first track once per frame (the same frames on the same grid: the
    same octree work each time)."""
    from igv.core.motion import Action
    from igv.core.observation import Observation
    from igv.runs.episode import agent_grid, make_setup
    from igv.sim.env import make_env

    bench = _bench_agent()
    setup = make_setup(None, 0, "Vase", 1.0, 0)
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=5)
    obs, frames = env.reset(), []
    grid = agent_grid(setup.world_T, 0.05, 1.0)
    for _ in range(3):
        frames.append((Observation(obs.rgb, obs.depth, obs.pose, obs.camera, step=obs.step), None, grid))
        obs, _, _ = env.step(Action(0.0, 0.5))
    rays_once, rays_twice = [], []
    (alone,) = bench.replay_mapping(setup, frames, [0.0] * 3, bench.RunConfig(), ray_voxels=rays_once)
    first, second = bench.replay_mapping(
        setup, frames, [0.0] * 3, bench.RunConfig(), [grid, grid], ray_voxels=rays_twice
    )
    assert len(alone) == len(first) == len(second) == 3
    assert rays_once == rays_twice and min(rays_once) > 0
    # tracks of different lengths: the shorter one stops, the longer one goes on
    long, short = bench.replay_tracks(
        [(setup, frames, [0.0] * 3, grid), (setup, frames[:2], [0.0] * 2, grid)], bench.RunConfig()
    )
    assert (len(long), len(short)) == (3, 2)
