"""The goal approach's geodesic field is settled only around the robot (issue 17: no whole-map pass per
step); the waypoints must be those of the whole-map field, whatever the robot does between refreshes."""

from __future__ import annotations

import numpy as np
import pytest

from detection_helpers import detection_at
from igv import native_core
from igv.core.observation import CameraConfig
from igv.mapping.geodesic import geodesic_distance
from igv.mapping.state import MapConfig, MapState
from igv.planning.agent import AgentConfig, GoalTracker

RES = 0.05


def _maps(unknown_goal_side: bool = False) -> MapState:
    """A 10 x 6 m map, all known free but for a wall at x = 5 m with a gap near y = 5.5 m; with
    ``unknown_goal_side`` the region x > 7 m is unknown (no approach cell known)."""
    core = native_core().mapping
    grid = core.Grid2D(0.0, 0.0, RES, 200, 120)
    igm = core.InfoGainMap(grid)
    igm.set_anchors(np.array([[5.0, 3.0]]), np.array([np.eye(2) * 0.25]), np.array([1.0]))
    maps = MapState(igm, CameraConfig(), MapConfig())
    maps.navigable[:] = 1
    maps.projection[:] = 0
    maps.navigable[:100, 98:102] = 0  # rows are y: the wall spans y < 5 m
    maps.projection[:100, 98:102] = 1
    if unknown_goal_side:
        maps.navigable[:, 140:] = 0
        maps.projection[:, 140:] = -1
    return maps


def _reference_waypoint(maps: MapState, goal: np.ndarray, pose: np.ndarray, cfg: AgentConfig):
    """The whole-map computation: every cell tested against the approach disc, the field settled
    everywhere, the lowest cell of the window around the robot (first in row-major order on ties)."""
    h, w = maps.navigable.shape
    rows, cols = np.mgrid[0:h, 0:w]
    centres = maps.grid.cell_to_world(np.column_stack([rows.ravel(), cols.ravel()]).astype(np.int32))
    near = (np.linalg.norm(centres - goal, axis=1) <= cfg.approach_radius).reshape(h, w)
    sources = np.argwhere(near & (maps.navigable > 0)).astype(np.int32)
    free = maps.navigable
    if len(sources) == 0:
        row, col = maps.cell_of(goal)
        free = maps.navigable.copy()
        free[maps.projection < 0] = 1
        free[row, col] = 1
        sources = np.array([[row, col]], dtype=np.int32)
    field = geodesic_distance(free, sources, RES)
    row, col = maps.cell_of(pose[:2])
    r = max(1, int(round(cfg.lookahead / RES)))
    r0, c0 = max(0, row - r), max(0, col - r)
    window = field[r0 : row + r + 1, c0 : col + r + 1]
    if not np.isfinite(window).any():
        return None, field
    best = np.unravel_index(int(np.argmin(window)), window.shape)
    return maps.grid.cell_to_world(np.array([[best[0] + r0, best[1] + c0]], dtype=np.int32))[0], field


# Poses the robot takes between field refreshes (every approach_replan_steps = 4): by the gap, then a
# jump of 6 m back (far beyond the range the field was settled for) before the next refresh, then on.
POSES = [
    (4.0, 5.5),
    (0.5, 0.5),
    (0.7, 0.7),
    (0.9, 0.9),
    (1.1, 1.1),
    (1.3, 1.3),
    (3.0, 5.5),
    (3.2, 5.5),
    (3.4, 5.5),
    (4.0, 5.5),
    (4.6, 5.4),
]
JUMP = 1  # the index of the pose outside the settled range


@pytest.mark.parametrize("unknown_goal_side", [False, True])
def test_approach_waypoints_equal_the_whole_map_field(unknown_goal_side):
    maps = _maps(unknown_goal_side)
    cfg = AgentConfig()
    goal = np.array([8.5, 1.5])
    tracker = GoalTracker(maps, cfg)
    tracker.observe([detection_at(goal)])
    truncated = 0
    for i, (x, y) in enumerate(POSES):
        pose = np.array([x, y, 0.0])
        expected, full = _reference_waypoint(maps, goal, pose, cfg)
        got = tracker._next_waypoint(pose)
        if i == JUMP:  # the field had to be settled everywhere to answer there
            assert tracker._field_inputs is None
            assert np.isfinite(tracker._field).sum() == np.isfinite(full).sum()
        if expected is None:
            assert got is None
        else:
            assert got is not None and np.array_equal(got, expected), (x, y)
        settled = np.isfinite(tracker._field)
        assert np.array_equal(tracker._field[settled], full[settled])  # settled values are the full ones
        truncated += int(np.isfinite(full).sum() > settled.sum())
    assert truncated > 0  # the field was settled around the robot only, at least once


def test_approach_cells_are_the_navigable_cells_of_the_disc():
    maps = _maps()
    cfg = AgentConfig()
    tracker = GoalTracker(maps, cfg)
    for goal in ([8.5, 1.5], [5.0, 4.8], [0.1, 0.1], [9.99, 5.99], [-0.5, 3.0]):
        tracker.observe([detection_at(goal)])
        tracker.goal.position = np.array(goal, dtype=float)
        h, w = maps.navigable.shape
        rows, cols = np.mgrid[0:h, 0:w]
        centres = maps.grid.cell_to_world(np.column_stack([rows.ravel(), cols.ravel()]).astype(np.int32))
        near = (np.linalg.norm(centres - np.array(goal), axis=1) <= cfg.approach_radius).reshape(h, w)
        expected = np.argwhere(near & (maps.navigable > 0))
        assert np.array_equal(tracker._approach_cells(), expected)
        tracker.goal = None
