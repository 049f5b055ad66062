"""Goal rejection (issue 15): a missing path defers a goal instead of blacklisting it, and a confident
detection may re-open a rejected spot a bounded number of times."""

from __future__ import annotations

import numpy as np
import pytest

from detection_helpers import detection_at
from igv import native_core
from igv.core.observation import CameraConfig
from igv.mapping.state import MapConfig, MapState
from igv.planning.agent import AgentConfig, GoalTracker


def _maps(free: bool) -> MapState:
    """A 6 x 4 m map, all known: free everywhere, or blocked everywhere (no path to any goal)."""
    core = native_core().mapping
    grid = core.Grid2D(0.0, 0.0, 0.05, 120, 80)
    igm = core.InfoGainMap(grid)
    igm.set_anchors(np.array([[3.0, 2.0]]), np.array([np.eye(2) * 0.25]), np.array([1.0]))
    maps = MapState(igm, CameraConfig(), MapConfig())
    maps.navigable[:] = 1 if free else 0
    maps.projection[:] = 0
    return maps


@pytest.mark.parametrize("defer", [True, False])
def test_goal_without_a_path_is_deferred_not_blacklisted(defer):
    goals = GoalTracker(_maps(free=False), AgentConfig(defer_unreachable_goals=defer))
    goals.observe([detection_at((4.0, 2.0))])
    assert goals.goal is not None
    goals.act(np.array([1.0, 2.0, 0.0]), seen_now=True)
    assert goals.goal is None  # the planner takes over this step either way
    if defer:
        assert goals.blacklist == [] and goals.deferred == 1
        goals.observe([detection_at((4.05, 2.0))])  # seen again: a goal again
        assert goals.goal is not None
    else:
        assert len(goals.blacklist) == 1
        goals.observe([detection_at((4.05, 2.0))])
        assert goals.goal is None


def _reject_by_verification(goals: GoalTracker, cfg: AgentConfig) -> None:
    for _ in range(cfg.verify_frames):
        goals.act(np.array([3.5, 2.0, 0.0]), seen_now=False)
    assert goals.goal is None


def test_confident_detection_reopens_a_rejected_spot_a_bounded_number_of_times():
    cfg = AgentConfig(reopen_rejected=1)
    goals = GoalTracker(_maps(free=True), cfg)
    goals.observe([detection_at((4.0, 2.0))])
    _reject_by_verification(goals, cfg)
    assert len(goals.blacklist) == 1
    # Neither a weak nor an untrustworthy detection re-opens it.
    goals.observe([detection_at((4.1, 2.0), score=cfg.verify_score - 0.05)])
    goals.observe([detection_at((4.1, 2.0), score=0.95, trustworthy=False)])
    assert goals.goal is None and len(goals.blacklist) == 1
    # A trustworthy one at verification confidence does, once.
    goals.observe([detection_at((4.1, 2.0), score=cfg.verify_score)])
    assert goals.goal is not None and goals.blacklist == []
    _reject_by_verification(goals, cfg)
    goals.observe([detection_at((4.0, 2.0), score=0.99)])
    assert goals.goal is None and len(goals.blacklist) == 1  # the budget of re-openings is spent


def test_default_defers_pathless_goals_and_keeps_rejected_spots_closed():
    cfg = AgentConfig()
    assert cfg.reopen_rejected == 0 and cfg.defer_unreachable_goals is True
    goals = GoalTracker(_maps(free=True), cfg)
    goals.observe([detection_at((4.0, 2.0))])
    _reject_by_verification(goals, cfg)
    goals.observe([detection_at((4.0, 2.0), score=0.99)])
    assert goals.goal is None


@pytest.mark.parametrize(
    ("stop_radius", "x", "facing", "stops"),
    [
        (None, 3.1, 0.0, False),  # 0.9 m from the goal: outside approach_radius, so it closes in
        (0.95, 3.1, 0.0, True),  # within stop_radius, facing it and seeing it: STOP at once
        (0.95, 3.1, 0.5, False),  # within reach but 29 degrees off: turn to face it first
        (0.95, 2.9, 0.0, False),  # 1.1 m: beyond stop_radius
        (None, 3.3, 0.0, True),  # 0.7 m: inside approach_radius, the default STOP
        (0.5, 3.3, 0.0, True),  # a radius below approach_radius does not undo the default STOP
        ("default", 3.1, 0.0, True),  # the default radius (0.95 m) STOPs at 0.9 m
        ("default", 2.9, 0.0, False),  # ... and not at 1.1 m
    ],
)
def test_a_confirmed_goal_within_stop_radius_ends_the_search(stop_radius, x, facing, stops):
    config = AgentConfig() if stop_radius == "default" else AgentConfig(stop_radius=stop_radius)
    goals = GoalTracker(_maps(free=True), config)
    goals.observe([detection_at((4.0, 2.0))])
    action = goals.act(np.array([x, 2.0, facing]), seen_now=True)
    assert action.stop == stops
    # Not seen in this frame: never a STOP from afar, whatever the radius.
    assert not goals.act(np.array([x, 2.0, facing]), seen_now=False).stop
