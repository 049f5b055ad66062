"""Baseline policies: geometric helpers on hand-built grids, and every registered method running a short
episode on a bundled house through the shared agent loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from igv.bench.methods import available_methods, get_method, parse_methods
from igv.bench.pairs import build_prior_task, run_pair
from igv.bench.store import prepare
from igv.bench.tasks import BenchConfig, make_tasks
from igv.bench.worker import init_worker
from igv.mapping.geodesic import geodesic_distance
from igv.planning.baselines import (
    Frontier,
    ValueFrontierPolicy,
    descend,
    segment_free,
    shortcut_waypoint,
    window_min,
)

SHORT_STEPS = 25  # 12 of them are the agent's initial 360-degree look


def _wall_grid() -> np.ndarray:
    """10 x 10 free grid with a wall in column 5 from row 0 to row 7 (a gap at rows 8-9)."""
    free = np.ones((10, 10), dtype=bool)
    free[0:8, 5] = False
    return free


def test_descend_follows_the_field_around_a_wall():
    free = _wall_grid()
    field = geodesic_distance(free, np.array([[0, 9]]), 1.0)
    path = descend(field, np.array([0, 0]))
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (0, 9)
    values = field[path[:, 0], path[:, 1]]
    assert np.all(np.diff(values) < 0)  # strictly downhill
    assert free[path[:, 0], path[:, 1]].all()
    assert path[:, 0].max() >= 8  # it went through the gap
    # Its length is the geodesic distance up to the 8- vs 32-connected discretisation.
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert steps == pytest.approx(field[0, 0], rel=0.1)


def test_descend_from_unreachable_or_outside_is_empty():
    free = _wall_grid()
    free[8:, 5] = False  # close the gap
    field = geodesic_distance(free, np.array([[0, 9]]), 1.0)
    assert descend(field, np.array([0, 0])).shape == (0, 2)
    assert descend(field, np.array([-1, 3])).shape == (0, 2)


def test_segment_free_and_shortcut():
    free = _wall_grid()
    assert segment_free(free, np.array([2, 0]), np.array([2, 4]))
    assert not segment_free(free, np.array([2, 0]), np.array([2, 9]))
    path = np.array([[2, 0], [4, 2], [6, 3], [8, 4], [9, 5], [8, 7], [2, 8]])
    # The farthest point reachable in a straight line from (2, 0) within the first 6 is (9, 5).
    assert tuple(shortcut_waypoint(free, path, 6)) == (9, 5)


def test_window_min_finds_the_nearest_reachable_cell():
    field = np.full((5, 5), np.inf)
    field[0, 0], field[1, 1] = 3.0, 2.0
    values, where = window_min(field, np.array([[2, 2], [4, 4]]), 1)
    assert values[0] == 2.0 and tuple(where[0]) == (1, 1)
    assert np.isinf(values[1])


def _frontier(row: int, score: float, distance: float = 1.0) -> Frontier:
    return Frontier(cell=np.array([row, 0]), goal=np.array([row, 1]), distance=distance, size=10, score=score)


def test_vlfm_hysteresis_keeps_the_current_frontier_unless_clearly_beaten():
    policy = ValueFrontierPolicy(value_radius=0.5, hysteresis=0.05)
    first = policy.choose([_frontier(0, 0.30), _frontier(100, 0.20)], resolution=0.05)
    assert first.cell[0] == 0
    policy.target = first
    # The current frontier (now 2 cells away, within 0.5 m) scores 0.30; a rival at 0.33 is not enough.
    assert policy.choose([_frontier(2, 0.30), _frontier(100, 0.33)], 0.05).cell[0] == 2
    assert policy.choose([_frontier(2, 0.30), _frontier(100, 0.36)], 0.05).cell[0] == 100
    # Equal values: the nearer frontier wins.
    policy.target = None
    assert policy.choose([_frontier(5, 0.3, 4.0), _frontier(9, 0.3, 2.0)], 0.05).cell[0] == 9


def test_registry_lists_the_eight_methods_and_rejects_unknown_names():
    names = [m.name for m in available_methods()]
    assert names[:8] == [
        "random",
        "oracle",
        "frontier",
        "vlfm",
        "igm-only",
        "igm+explored",
        "igm+vlm",
        "igv-rrt",
    ]
    assert get_method("igm-only").planner_overrides == {
        "use_semantic": False,
        "use_gating": False,
        "w_vlm": 0.0,
    }
    assert get_method("igm+vlm").planner_overrides == {"use_gating": False}
    assert parse_methods("vlfm, random,vlfm") == ["vlfm", "random"]
    with pytest.raises(KeyError, match="unknown method 'nope'"):
        parse_methods("random,nope")


@pytest.fixture(scope="module")
def short_tasks(tmp_path_factory):
    init_worker(1)  # one torch thread: the 2-core CI machine is shared
    out = tmp_path_factory.mktemp("baselines")
    config = BenchConfig(
        count=[1], relocation=[1.0], methods=parse_methods("all"), max_steps=SHORT_STEPS, prior_tour_steps=200
    )
    episodes = prepare(config, out)
    tasks = make_tasks(config, out, episodes)
    result = build_prior_task(None, episodes[0]["house"], tasks[0].prior_path, 0, 200)
    assert result["error"] is None, result["error"]
    return {t.method: t for t in tasks}


EXPECTED_MODES = {
    "random": {"random", "random-turn"},
    "oracle": {"oracle", "oracle-stop", "oracle-idle"},  # no detector: the shared goal logic never runs
    "frontier": {"frontier", "frontier-idle", "frontier-wander", "goal"},
    "vlfm": {"vlfm", "vlfm-idle", "vlfm-wander", "goal"},
}


@pytest.mark.parametrize("method", [m.name for m in available_methods()][:8])
def test_every_method_runs_a_short_episode(short_tasks, method):
    record = run_pair(short_tasks[method])
    assert record["status"] == "ok", record["error"]
    assert 1 <= record["steps"] <= SHORT_STEPS
    assert record["failure_cause"] in ("none", "budget", "stuck", "wrong_stop")
    modes = set(record["mode_counts"])
    assert "spin" in modes
    decided = modes - {"spin"}
    if method in EXPECTED_MODES:
        assert decided and decided <= EXPECTED_MODES[method]
    else:  # IGV-RRT planner modes
        assert decided and not decided & {"random", "oracle", "frontier", "vlfm"}


def test_random_walk_is_seeded(short_tasks):
    task = short_tasks["random"]
    a, b = run_pair(task), run_pair(task)
    c = run_pair(dataclasses.replace(task, seed=task.seed + 1))
    assert a["path_length"] == b["path_length"] and a["mode_counts"] == b["mode_counts"]
    assert (a["path_length"], a["mode_counts"]) != (c["path_length"], c["mode_counts"])


def test_start_up_cpu_is_the_pairs_own_in_a_worker_that_ran_others(short_tasks):
    """startup_cpu_s of a pair is part of the CPU time the pair itself took, however many pairs this
    process ran before (it used to be the process's CPU time since it started)."""
    import time

    run_pair(short_tasks["random"])  # this process has done other work before the pair below
    cpu_before = time.process_time()
    record = run_pair(short_tasks["frontier"])
    spent = time.process_time() - cpu_before
    assert 0.0 < record["metrics"]["startup_cpu_s"] <= spent + 1e-3
    assert cpu_before > spent  # the test means something: the old measure would have exceeded `spent`


def test_oracle_finds_the_target_efficiently(short_tasks):
    record = run_pair(dataclasses.replace(short_tasks["oracle"], max_steps=500))
    assert record["status"] == "ok", record["error"]
    assert record["success"], record["failure_cause"]
    # Its path is close to the shortest one (unicycle motion and the approach point cost a little).
    assert record["spl"] > 0.5


def _oracle_outcome(world_T, episode, max_steps: int = 300) -> dict:
    """The oracle alone in the environment (its decision ignores the maps)."""
    from igv.core.observation import CameraConfig
    from igv.sim.env import make_env
    from igv.sim.episodes import apply_relocations
    from igv.sim.oracle_policy import OraclePolicy

    world_t = apply_relocations(world_T, episode.relocations)
    env = make_env(world_T, world_t, episode, max_steps=max_steps)
    policy = OraclePolicy(world_t, episode.object_category, CameraConfig().mount_height)
    obs, done, info = env.reset(), False, {}
    while not done:
        obs, done, info = env.step(policy.decide(obs, None)[0])
    return info["metrics"]


def test_oracle_succeeds_on_every_episode_of_the_bundled_houses():
    """The SPL ceiling must not get stuck: a diagonal step of the descent past a blocked cell's corner
    once trapped it (houses_dev episode 0 below)."""
    from igv.sim.episodes import generate_episodes
    from igv.sim.procthor import load_procthor

    worlds = [load_procthor(index=i) for i in range(10)]
    for episode in generate_episodes(worlds, 10, relocation=1.0, seed=3):
        world_T = next(w for w in worlds if w.name == episode.house)
        metrics = _oracle_outcome(world_T, episode)
        assert metrics["success"], (episode.episode_id, metrics["failure_cause"])


def test_oracle_passes_the_corner_that_trapped_it():
    from igv.sim.episodes import generate_episodes
    from igv.sim.procthor import load_procthor
    from sim_test_worlds import shared_data

    houses = shared_data() / "procthor" / "houses_dev.jsonl.gz"
    if not houses.exists():
        pytest.skip(f"ProcTHOR development data absent ({houses})")
    world = load_procthor(houses, index=0)
    (episode,) = generate_episodes([world], 1, relocation=1.0, seed=0)  # the benchmark's first episode
    metrics = _oracle_outcome(world, episode)
    assert metrics["success"], metrics["failure_cause"]
