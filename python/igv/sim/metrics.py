"""ObjectNav success and efficiency metrics (DESIGN.md, "Simulator and benchmark").

Success: the agent calls STOP within ``SUCCESS_RADIUS`` (2D) of the footprint of a target instance's box
at time t, and the segment from the camera to one of the box's sight points (:func:`sight_points`)
crosses no other box (line of sight).
The goal region is the set of navigable cells satisfying the same predicate, so that a stop is a success
exactly when the agent stands in it. SPL = S * l / max(p, l) with l the geodesic distance from the start
to the goal region and p the path length (Anderson et al. 2018). SoftSPL replaces S by the progress
1 - d_T / d_0 (d = geodesic distance to the goal region; Datta et al. 2021).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from igv.sim.geometry import box_to_world, box_top, distance_to_footprint
from igv.sim.world import Instance, World

SUCCESS_RADIUS = 1.0  # metres, 2D, to the target box footprint
STUCK_WINDOW = 100  # steps: a budget failure is "stuck" when the robot moved less than STUCK_DISTANCE in them
STUCK_DISTANCE = 0.5  # metres

FAILURE_NONE = "none"
FAILURE_BUDGET = "budget"
FAILURE_WRONG_STOP = "wrong_stop"
FAILURE_STUCK = "stuck"


def target_instances(world: World, category: str) -> list[Instance]:
    return world.instances_of(category)


# Where "seeing the object" is tested, in the box's own frame: fractions of its half extents (x, y) and
# the height (z: 0 the centre, 1 just under the top face). The centre; the middle of the top face, which
# shows above the front edge of the furniture an object stands on; and the top face's four quarter points
# and the four side faces at mid-height, so that an occluder thinner than the object (a chair leg, a
# one-cell wall post of a scanned floor plan) cannot hide a box whose other half is in plain view.
SIGHT_POINTS = np.array(
    [
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 1.0),
        (0.5, 0.5, 1.0),
        (-0.5, 0.5, 1.0),
        (0.5, -0.5, 1.0),
        (-0.5, -0.5, 1.0),
        (0.9, 0.0, 0.0),
        (-0.9, 0.0, 0.0),
        (0.0, 0.9, 0.0),
        (0.0, -0.9, 0.0),
    ]
)
TOP_INSET = 0.01  # metres below the top face (a point on the face itself would only touch it)


def sight_points(box: np.ndarray) -> np.ndarray:
    """(K, 3) world points of a box (cx, cy, cz, sx, sy, sz, yaw) that success tests for line of sight."""
    z = box[2] + SIGHT_POINTS[:, 2] * (box_top(box) - box[2] - TOP_INSET)
    return np.column_stack([box_to_world(box, SIGHT_POINTS[:, :2]), z])


def success_mask(
    world: World,
    targets: list[Instance],
    points: np.ndarray,
    eye_height: float,
    radius: float = SUCCESS_RADIUS,
) -> np.ndarray:
    """(N,) bool: a robot at (N, 2) points may STOP successfully (near a target and seeing it)."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    ok = np.zeros(len(points), dtype=bool)
    for target in targets:
        near = distance_to_footprint(target.boxes[0], points) <= radius
        idx = np.flatnonzero(near & ~ok)
        if len(idx) == 0:
            continue
        eyes = np.ascontiguousarray(np.column_stack([points[idx], np.full(len(idx), eye_height)]))
        ignore = np.full(len(idx), target.id, dtype=np.int32)
        visible = np.zeros(len(idx), dtype=bool)
        for aim_point in sight_points(target.boxes[0]):
            aim = np.ascontiguousarray(np.broadcast_to(aim_point, eyes.shape))
            visible |= np.asarray(world.box_world.line_of_sight_many(eyes, aim, ignore), dtype=bool)
            if visible.all():
                break  # every point already sees the object: the other sight points cannot add one
        ok[idx[visible]] = True
    return ok


def goal_cells(world: World, category: str, eye_height: float, radius: float = SUCCESS_RADIUS) -> np.ndarray:
    """(K, 2) int (row, col) navigable cells from which a STOP succeeds for the category."""
    targets = target_instances(world, category)
    rows, cols = np.nonzero(world.navigable)
    if len(rows) == 0 or not targets:
        return np.zeros((0, 2), dtype=np.int32)
    centres = world.cell_centres()[rows, cols]
    ok = success_mask(world, targets, centres, eye_height, radius)
    return np.column_stack([rows[ok], cols[ok]]).astype(np.int32)


def goal_distance_field(
    world: World, category: str, eye_height: float, radius: float = SUCCESS_RADIUS
) -> np.ndarray:
    """(H, W) float32 geodesic distance to the goal region; all inf when the region is empty."""
    cells = goal_cells(world, category, eye_height, radius)
    if len(cells) == 0:
        return np.full(world.grid.shape, np.inf, dtype=np.float32)
    return world.geodesic_from_cells(cells)


@dataclass(frozen=True)
class EpisodeMetrics:
    success: bool
    spl: float
    soft_spl: float
    distance_to_goal: float  # geodesic (m) from the final position to the goal region
    path_length: float  # metres actually travelled
    shortest_path: float  # l: geodesic from the start to the goal region
    steps: int
    failure_cause: str  # none / budget / wrong_stop / stuck

    def to_dict(self) -> dict[str, float | int | bool | str]:
        return asdict(self)


def spl(success: bool, shortest: float, path_length: float) -> float:
    """S * l / max(p, l); 0 when the goal is unreachable (l = inf)."""
    if not success or not math.isfinite(shortest):
        return 0.0
    denom = max(path_length, shortest)
    return 1.0 if denom <= 0.0 else shortest / denom


def soft_spl(shortest: float, final_distance: float, path_length: float) -> float:
    """(1 - d_T / d_0) clipped to [0, 1], times l / max(p, l)."""
    if not math.isfinite(shortest):
        return 0.0
    if shortest <= 0.0:
        return 1.0
    progress = 0.0 if not math.isfinite(final_distance) else max(0.0, 1.0 - final_distance / shortest)
    return progress * shortest / max(path_length, shortest)


def failure_cause(success: bool, stopped: bool, recent_positions: np.ndarray) -> str:
    """Why an episode failed: a STOP outside the goal region, or the step budget ran out while moving
    (budget) or while going nowhere (stuck: under STUCK_DISTANCE of net motion in the last STUCK_WINDOW)."""
    if success:
        return FAILURE_NONE
    if stopped:
        return FAILURE_WRONG_STOP
    window = recent_positions[-STUCK_WINDOW:]
    if len(window) >= STUCK_WINDOW and np.ptp(window, axis=0).max() < STUCK_DISTANCE:
        return FAILURE_STUCK
    return FAILURE_BUDGET
