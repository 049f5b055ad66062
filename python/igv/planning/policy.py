"""The IGV-RRT decision (paper Sec. II-C, eqs. 10-13): the one wrapper of the native planner.

:class:`IgvRrtPolicy` runs one planner cycle per decision step on the agent's :class:`MapState` and
follows the executed prefix of the tree path. The same class with switched-off terms gives the paper's
Table II ablations (``PlannerConfig``: use_semantic, use_gating, ...). Other exploration policies
(baselines) implement the same two methods, ``reset()`` and ``decide(obs, maps) -> (Action, mode)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from igv import native_core
from igv.core.motion import MAX_TURN, Action
from igv.core.observation import Observation
from igv.mapping.state import MapState
from igv.planning.control import lookahead_point, steer_towards


def native_planner_config(config: Any = None) -> Any:
    """The ``igv._core.planning.PlannerConfig`` for a pydantic ``PlannerConfig``, a native one or None
    (the defaults); validated in C++ (ValueError naming the first bad field)."""
    native = native_core().planning
    if config is None:
        config = native.PlannerConfig()
    elif hasattr(config, "to_native"):
        config = config.to_native()
    config.validate()
    return config


class IgvRrtPolicy:
    """One IGV-RRT planner (its tree and global graph persist across decisions) and its path follower."""

    def __init__(self, planner_config: Any = None, lookahead: float = 0.35) -> None:
        self.planner = native_core().planning.IgvPlanner(native_planner_config(planner_config))
        self.lookahead = lookahead
        self.last_plan = None
        self.latency_ms: list[float] = []

    def reset(self) -> None:
        """Forget the tree, the graph, the sub-goal and the stuck history (a new episode)."""
        self.planner.reset()
        self.last_plan = None
        self.latency_ms = []

    def plan(self, maps: MapState, robot: np.ndarray) -> Any:
        """One planner cycle on the maps for the robot pose (x, y, yaw); the native PlanResult (mode,
        sub_goal, path, prefix, terms, tree_size, cycle_ms and per-stage times)."""
        return self.planner.plan(
            maps.grid,
            maps.navigable,
            (float(robot[0]), float(robot[1]), float(robot[2])),
            explored=maps.explored.mask(),
            occupancy=maps.projection,
            vlm_value=maps.vlm.value(),
            igm=maps.igm,
            frontiers=maps.frontiers(),
        )

    def decide(self, obs: Observation, maps: MapState) -> tuple[Action, str]:
        result = self.plan(maps, obs.pose)
        self.last_plan = result
        self.latency_ms.append(result.cycle_ms)
        mode = native_core().planning.mode_name(result.mode)
        prefix = np.asarray(result.prefix)
        if len(prefix) == 0 or mode == "idle":
            return Action(turn=MAX_TURN), mode
        return steer_towards(obs.pose, lookahead_point(prefix, obs.pose[:2], self.lookahead)), mode

    def tree(self) -> dict[str, np.ndarray]:
        """The tree as arrays: pose (N, 3), parent (N,) (-1 at the root), cost, edge_cost, utility."""
        return dict(self.planner.tree())

    def graph(self) -> dict[str, np.ndarray]:
        """The global graph: vertices (V, 2) and edges (E, 2) as vertex indices."""
        return dict(self.planner.graph())
