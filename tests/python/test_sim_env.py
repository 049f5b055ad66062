"""Environment and metrics on hand-built worlds: corridor, L-shaped room, unreachable target."""

from __future__ import annotations

import math

import numpy as np
import pytest

from igv.core.motion import MAX_FORWARD, STOP
from igv.sim.env import make_env
from igv.sim.episodes import Episode, EpisodeError, yaw_quaternion
from igv.sim.metrics import FAILURE_BUDGET, FAILURE_STUCK, FAILURE_WRONG_STOP, soft_spl, spl
from sim_test_worlds import corridor, l_room


def episode(x: float, y: float, yaw: float = 0.0, category: str = "Vase") -> Episode:
    return Episode("e0", "test", [x, y, 0.0], yaw_quaternion(yaw), category)


def test_corridor_straight_drive_succeeds_with_expected_spl():
    world = corridor()
    env = make_env(world, world, episode(1.0, 0.6))
    # Goal region: within 1 m of the vase footprint (x >= 8.4) and off the table's inflated footprint.
    # The start cell centre is at x = 1.025, so l is 8.4 - 1.025 up to one cell of quantisation.
    assert 7.3 <= env.shortest_path <= 7.45
    obs = env.reset()
    assert obs.depth.shape == (120, 160) and obs.rgb.shape == (120, 160, 3)
    for _ in range(30):
        obs, done, info = env.step((MAX_FORWARD, 0.0))
        assert not done and not info["collided"]
    assert obs.pose[0] == pytest.approx(8.5)
    assert world.category_id("Vase") in obs.category  # the target is in view straight ahead
    obs, done, info = env.step(STOP)
    m = info["metrics"]
    assert done and m["success"] and m["failure_cause"] == "none"
    assert m["path_length"] == pytest.approx(7.5)
    assert m["spl"] == pytest.approx(env.shortest_path / 7.5)
    assert m["soft_spl"] == pytest.approx(m["spl"])


def test_wrong_stop_and_budget_and_stuck():
    world = corridor()
    env = make_env(world, world, episode(1.0, 0.6))
    env.reset()
    _, done, info = env.step("stop")
    assert done and not info["metrics"]["success"] and info["metrics"]["failure_cause"] == FAILURE_WRONG_STOP
    assert info["metrics"]["spl"] == 0.0 and info["metrics"]["soft_spl"] == 0.0
    # Turning on the spot until the budget runs out: stuck (no net motion in the last 100 steps).
    env = make_env(world, world, episode(1.0, 0.6), max_steps=120)
    env.reset()
    done = False
    while not done:
        _, done, info = env.step((0.0, 0.3))
    assert info["metrics"]["failure_cause"] == FAILURE_STUCK and info["metrics"]["steps"] == 120
    # Driving back and forth 1 m each way for the whole budget: budget.
    env = make_env(world, world, episode(1.0, 0.6), max_steps=120)
    env.reset()
    for k in range(120):  # 4 steps of 0.25 m, then 6 turns of 30 deg: shuttles over 1 m
        _, done, info = env.step((0.0, math.pi / 6) if k % 10 >= 4 else (MAX_FORWARD, 0.0))
    assert done and info["metrics"]["failure_cause"] == FAILURE_BUDGET
    assert info["metrics"]["path_length"] == pytest.approx(12 * 1.0)


def test_collision_stops_at_the_inflated_wall_and_clips_actions():
    world = corridor()
    env = make_env(world, world, episode(1.0, 0.6, yaw=math.pi / 2))  # facing the side wall at y = 1.2
    env.reset()
    _, _, info = env.step((5.0, 0.0))  # clipped to 0.25 m
    assert info["clipped"] and not info["collided"]
    assert env.pose[1] == pytest.approx(0.85)
    _, _, info = env.step((MAX_FORWARD, 0.0))
    assert info["collided"]
    # The wall's inner face is at y = 1.15; the disc (0.18 m) stops the centre within a cell of y = 0.97.
    assert 0.9 <= env.pose[1] < 1.15 - 0.18 + 1e-9
    assert world.is_navigable(env.pose[:2])
    _, _, info = env.step((0.0, 2.0))  # turn clipped to 30 deg
    assert info["clipped"] and env.pose[2] == pytest.approx(math.pi / 2 + math.pi / 6)


def _around_corner(start, goal, corner, r):
    """Shortest path from start to goal wrapping around a disc of radius r at a convex corner: two tangents
    and an arc. The straight segment start-goal crosses the wall, so the path sweeps the reflex side:
    the arc angle is 2 pi - angle(start, corner, goal) minus the two tangent angles."""
    s, g, c = (np.asarray(v, dtype=float) for v in (start, goal, corner))
    ds, dg = np.linalg.norm(s - c), np.linalg.norm(g - c)
    reflex = 2.0 * math.pi - math.acos(np.dot(s - c, g - c) / (ds * dg))
    arc = reflex - math.acos(r / ds) - math.acos(r / dg)
    assert arc > 0.0
    return math.sqrt(ds**2 - r**2) + math.sqrt(dg**2 - r**2) + r * arc


def test_l_shaped_room_geodesic_matches_the_path_around_the_corner():
    world = l_room()
    start, goal = (0.525, 0.725), (3.275, 3.475)  # cell centres
    field = world.geodesic_from_points(np.array([start]))
    row, col = world.world_to_cells(np.array([goal]))[0]
    # The convex corner of the wall material is at (2.55, 1.45); the robot centre keeps 0.18 m from it.
    # The grid distance may exceed the continuous one by the 32-neighbour bound (1.31 %) plus a cell.
    expected = _around_corner(start, goal, (2.55, 1.45), 0.18)
    assert expected > math.dist(start, goal) + 0.1  # the corner matters
    assert field[row, col] == pytest.approx(expected, rel=0.02)
    env = make_env(world, world, episode(*start))
    assert env.shortest_path > 2.5  # the vase is out of sight until the robot turns the corner


def test_unreachable_target_is_rejected():
    world = corridor(blocked=True)
    with pytest.raises(EpisodeError, match="can be reached"):
        make_env(world, world, episode(1.0, 0.6))
    assert spl(False, math.inf, 3.0) == 0.0 and soft_spl(math.inf, math.inf, 3.0) == 0.0


def test_start_in_wall_and_absent_category_are_rejected():
    world = corridor()
    with pytest.raises(EpisodeError, match="not navigable.*Wall"):
        make_env(world, world, episode(1.0, 0.05))
    with pytest.raises(EpisodeError, match="has no instance"):
        make_env(world, world, episode(1.0, 0.6, category="Book"))


def test_spl_and_soft_spl_formulas():
    assert spl(True, 4.0, 8.0) == pytest.approx(0.5)
    assert spl(True, 4.0, 3.0) == pytest.approx(1.0)  # p < l cannot beat 1
    assert soft_spl(4.0, 1.0, 8.0) == pytest.approx(0.75 * 0.5)
    assert soft_spl(4.0, 6.0, 8.0) == 0.0  # moved away: no progress
