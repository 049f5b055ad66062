"""The oracle baseline (the SPL ceiling): privileged, it navigates on the simulator's ground truth.

It implements the exploration-policy interface of ``igv.planning.baselines`` (``reset``, ``decide``) but
reads the world at time t, so it lives with the simulator.
"""

from __future__ import annotations

import numpy as np

from igv.core.motion import MAX_TURN, STOP, Action
from igv.core.observation import Observation
from igv.mapping.state import MapState
from igv.planning.baselines import aligned_step, descend, farthest_visible
from igv.sim.metrics import goal_distance_field, success_mask, target_instances


class OraclePolicy:
    """Follows the shortest path to the true target region at time t and STOPs inside it.

    Privileged: it is given the world at t, its ground-truth navigable grid and the goal distance field
    (``igv.sim.metrics.goal_distance_field``), i.e. exactly what SPL's shortest path l is measured on.
    It runs inside the same agent loop (same mapping and step budget) and STOPs as soon as the success
    predicate holds at its pose. The benchmark's ``oracle`` method gives its agent no detections
    (``Method.uses_detector``), so the shared goal logic never takes over and the oracle measures the path
    ceiling, not the detector; with a detector, a detection on the way would hand control to the goal
    logic (approach, verify, STOP). Its SPL is below 1 only because of the unicycle motion (turns cost
    steps, not path) and the grid path's discretisation.
    """

    def __init__(self, world_t, category: str, eye_height: float, lookahead_cells: int = 8) -> None:
        self.world_t = world_t
        self.targets = target_instances(world_t, category)
        self.eye_height = eye_height
        self.field = goal_distance_field(world_t, category, eye_height)
        self.free = np.asarray(world_t.navigable, dtype=bool)
        self.lookahead_cells = lookahead_cells

    def reset(self) -> None:
        pass

    def decide(self, obs: Observation, maps: MapState) -> tuple[Action, str]:
        pose = obs.pose
        if success_mask(self.world_t, self.targets, pose[None, :2], self.eye_height)[0]:
            return STOP, "oracle-stop"
        cell = self.world_t.world_to_cells(pose[:2])[0]
        path = descend(self.field, cell, max_cells=4 * self.lookahead_cells)
        grid = self.world_t.grid
        if len(path) == 1:
            # The cell's centre is in the goal region but the exact pose is not: step to the centre.
            centre = grid.cell_to_world(np.ascontiguousarray(path, dtype=np.int32))[0]
            return aligned_step(pose, centre), "oracle"
        if len(path) == 0:
            return Action(turn=MAX_TURN), "oracle-idle"
        points = grid.cell_to_world(np.ascontiguousarray(path[1:], dtype=np.int32))
        target = farthest_visible(grid, self.free, pose[:2], points, self.lookahead_cells)
        return aligned_step(pose, target), "oracle"
