"""The closed search loop: steering, goal logic (approach, verify, STOP, blacklist), absences, igv search."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from detection_helpers import detection_at
from igv import native_core
from igv.core.motion import MAX_FORWARD, MAX_TURN
from igv.core.observation import CameraConfig, Observation
from igv.mapping.state import MapConfig, MapState
from igv.planning.agent import AgentConfig, GoalTracker, IGVAgent
from igv.planning.control import lookahead_point, steer_towards


@pytest.fixture()
def open_maps() -> MapState:
    """A 6 x 4 m map known to be free everywhere (a hand-built state, no sensing)."""
    core = native_core().mapping
    grid = core.Grid2D(0.0, 0.0, 0.05, 120, 80)
    igm = core.InfoGainMap(grid)
    igm.set_anchors(np.array([[3.0, 2.0]]), np.array([np.eye(2) * 0.25]), np.array([1.0]))
    maps = MapState(igm, CameraConfig(), MapConfig())
    maps.navigable[:] = 1
    maps.projection[:] = 0
    return maps


def test_steer_towards_turns_before_driving():
    ahead = steer_towards(np.array([0.0, 0.0, 0.0]), np.array([2.0, 0.0]))
    assert ahead.turn == pytest.approx(0.0) and ahead.forward == pytest.approx(MAX_FORWARD)
    behind = steer_towards(np.array([0.0, 0.0, 0.0]), np.array([-2.0, 0.1]))
    assert behind.forward == 0.0 and abs(behind.turn) == pytest.approx(MAX_TURN)
    # A 20-degree error: turn fully, then drive (the env turns first).
    side = steer_towards(np.array([0.0, 0.0, 0.0]), np.array([math.cos(0.35), math.sin(0.35)]) * 2)
    assert side.turn == pytest.approx(0.35) and side.forward == pytest.approx(MAX_FORWARD)


def test_lookahead_point_skips_points_closer_than_lookahead():
    path = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.5, 0.0], [0.9, 0.0]])
    np.testing.assert_allclose(lookahead_point(path, np.zeros(2), 0.35), [0.5, 0.0])
    np.testing.assert_allclose(lookahead_point(path, np.zeros(2), 5.0), [0.9, 0.0])


def test_goal_is_approached_verified_and_stopped(open_maps):
    goals = GoalTracker(open_maps, AgentConfig())
    goals.observe([detection_at((4.0, 2.0))])
    assert goals.goal is not None
    far = goals.act(np.array([1.0, 2.0, 0.0]), seen_now=True)
    assert not far.stop and far.forward > 0  # approach along +x
    facing_away = goals.act(np.array([3.5, 2.0, math.pi]), seen_now=True)
    assert not facing_away.stop and facing_away.forward == 0  # turn to face before verifying
    near = goals.act(np.array([3.5, 2.0, 0.0]), seen_now=True)
    assert near.stop


def test_goal_that_does_not_hold_up_is_blacklisted(open_maps):
    cfg = AgentConfig()
    goals = GoalTracker(open_maps, cfg)
    goals.observe([detection_at((4.0, 2.0))])
    for _ in range(cfg.verify_frames):
        action = goals.act(np.array([3.5, 2.0, 0.0]), seen_now=False)
        assert not action.stop
    assert goals.goal is None
    assert len(goals.blacklist) == 1
    goals.observe([detection_at((4.1, 2.0))])  # the same place again: ignored
    assert goals.goal is None
    goals.observe([detection_at((1.0, 1.0))])  # elsewhere: a new goal
    assert goals.goal is not None


def test_low_score_detections_do_not_become_goals(open_maps):
    goals = GoalTracker(open_maps, AgentConfig())
    goals.observe([detection_at((4.0, 2.0), score=0.05)])
    assert goals.goal is None


def test_trustworthy_detection_replaces_an_untrustworthy_goal(open_maps):
    goals = GoalTracker(open_maps, AgentConfig())
    goals.observe([detection_at((4.0, 2.0), trustworthy=False)])
    goals.observe([detection_at((1.0, 3.0), trustworthy=True)])
    np.testing.assert_allclose(goals.goal.position, [1.0, 3.0])


def _observation(world, pose) -> Observation:
    from igv.sim.camera import Camera

    return Camera(world.box_world, CameraConfig()).observe(*pose)


def test_prior_location_seen_without_target_is_recorded_absent():
    from igv.runs.episode import agent_grid
    from igv.sim.procthor import load_procthor

    world = load_procthor(index=0)
    from scipy.ndimage import distance_transform_edt

    clearance = distance_transform_edt(world.navigable)
    cell = np.unravel_index(int(np.argmax(clearance)), clearance.shape)  # the most open spot
    start = world.grid.cell_to_world(np.array([cell], dtype=np.int32))[0]
    config, maps = AgentConfig(), MapConfig()
    grid = agent_grid(world, maps.map_resolution, maps.map_margin)
    igm = native_core().mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([start]), np.array([np.eye(2)]), np.array([1.0]))
    # Find a heading with 2 m of free view, put one prior location 1.8 m ahead (the floor is in view beyond
    # 1.4 m) and one behind.
    for yaw in np.linspace(-math.pi, math.pi, 12, endpoint=False):
        obs = _observation(world, (start[0], start[1], yaw))
        centre = obs.depth[55:65, 75:85]
        if np.isfinite(centre).all() and centre.min() > 2.0:
            break
    ahead = start + 1.8 * np.array([math.cos(yaw), math.sin(yaw)])
    behind = start - 1.2 * np.array([math.cos(yaw), math.sin(yaw)])
    agent = IGVAgent("Vase", igm, None, None, None, config=config, prior_locations=np.array([ahead, behind]))
    agent.maps.update(obs, 0.5)
    agent._record_absences([])
    assert [p.tolist() for _, p in agent.trace.absences] == [ahead.tolist()]
    agent._record_absences([])  # recorded once only
    assert len(agent.trace.absences) == 1


def test_igv_search_cli_writes_metrics_and_figure(tmp_path):
    from igv.runs.episode import run_search

    metrics = run_search(None, 0, "Vase", 1.0, 0, tmp_path, progress=False, max_steps=40)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["steps"] == metrics["steps"] <= 40
    for key in ("success", "spl", "path_length", "failure_cause", "planner_latency_ms", "step_breakdown_ms"):
        assert key in saved
    assert saved["planner_latency_ms"]["p50"] > 0  # the planner ran after the initial spin
    start = np.asarray(saved["episode"]["start_position"][:2])
    np.testing.assert_allclose(saved["trajectory"][0], start, atol=1e-3)
    assert (tmp_path / "episode.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "config.json").read_text())["run"]["maps"]["robot_radius"] == 0.18


def test_blocked_forward_move_marks_the_cells_ahead_not_navigable(open_maps):
    pose = np.array([2.0, 2.0, 0.0])
    open_maps.record_bump(pose)
    ahead = open_maps.cell_of(np.array([2.0 + open_maps.config.robot_radius + 0.05, 2.0]))
    behind = open_maps.cell_of(np.array([1.6, 2.0]))
    here = open_maps.cell_of(pose[:2])
    assert open_maps.navigable[tuple(ahead)] == 0
    assert open_maps.navigable[tuple(behind)] == 1
    assert open_maps.navigable[tuple(here)] == 1  # the robot is never walled in where it stands


def test_goal_without_progress_is_rejected(open_maps):
    cfg = AgentConfig()
    goals = GoalTracker(open_maps, cfg)
    goals.observe([detection_at((5.0, 2.0))])
    pose = np.array([1.0, 2.0, 0.0])  # the robot never gets closer (e.g. blocked by what it cannot see)
    for _ in range(cfg.goal_patience_steps + 2):
        goals.act(pose, seen_now=False)
    assert goals.goal is None and len(goals.blacklist) == 1


def test_a_weak_close_range_detection_does_not_confirm_the_goal(open_maps):
    goals = GoalTracker(open_maps, AgentConfig())
    goals.observe([detection_at((4.0, 2.0), score=0.9)])
    assert not goals.observe([detection_at((4.0, 2.0), score=AgentConfig().verify_score - 0.1)])
    assert goals.observe([detection_at((4.0, 2.0), score=AgentConfig().verify_score)])


def test_the_agent_prepares_its_scorer_with_its_prompts_and_a_guarded_scorer_names_its_failure():
    from igv.knowledge.prompts import PromptSet
    from igv.perception.base import VlmScorer
    from igv.ros.node import BackendError, GuardedScorer

    class Recording(VlmScorer):
        def __init__(self, fail: bool = False) -> None:
            self.prepared, self.fail = [], fail

        def scores(self, obs, prompts):
            return np.zeros(len(prompts), dtype=np.float32)

        def prepare(self, prompts):
            if self.fail:
                raise RuntimeError("CUDA out of memory")
            self.prepared.append(list(prompts))

    core = native_core().mapping
    igm = core.InfoGainMap(core.Grid2D(0.0, 0.0, 0.05, 40, 40))
    prompts = PromptSet("Vase", ("a photo of a vase", "a vase on a table"), (2.0, 1.0), "single")
    scorer = Recording()
    IGVAgent("Vase", igm, GuardedScorer(scorer, "blip2"), prompts, None)
    assert scorer.prepared == [["a photo of a vase", "a vase on a table"]]
    with pytest.raises(BackendError, match="'blip2' failed: RuntimeError: CUDA out of memory"):
        IGVAgent("Vase", igm, GuardedScorer(Recording(fail=True), "blip2"), prompts, None)
