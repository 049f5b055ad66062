"""Typed Python face of the IGV-RRT planner (paper Sec. II-C; C++ in cpp/igv/planning/).

`PlannerConfig` is the pydantic model of the planner's parameters (saved next to results, loadable from
YAML); `IGVPlanner` forwards one `plan()` call per decision step to the native planner, which releases
the GIL. The native defaults are the single source of truth: the model's defaults are checked against
them by the tests.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from igv import _core

_native = _core.planning
PlanMode = _native.PlanMode
PlanResult = _native.PlanResult


class PlannerConfig(BaseModel):
    """IGV-RRT parameters. Lengths in metres, angles in radians; see planner_config.hpp for each field."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    # Tree (RRT* / RT-RRT*).
    max_nodes: int = Field(2000, ge=2)
    samples_per_cycle: int = Field(100, ge=0)
    step_size: float = Field(0.5, gt=0)
    rewire_radius: float = Field(1.0, gt=0)
    max_neighbors: int = Field(20, ge=1)
    turning_radius: float = Field(0.0, ge=0, description="Dubins radius; 0 = straight edges, turn in place")
    local_radius: float = Field(5.0, ge=0, description="half-size of the sampling window; 0 = whole map")
    repair_budget: int = Field(400, ge=0)
    root_rewire_budget: int = Field(150, ge=0)
    prune_fraction: float = Field(0.1, gt=0, lt=1)
    # Expansion mixture.
    w_igm: float = Field(0.3, ge=0)
    w_vlm: float = Field(0.25, ge=0)
    w_frontier: float = Field(0.25, ge=0)
    w_uniform: float = Field(0.2, ge=0)
    seed: int = Field(0, ge=0)
    # Utility, eq. (10).
    lambda_d: float = Field(0.2, ge=0)
    lambda_e: float = Field(0.3, ge=0)
    lambda_s: float = Field(0.5, ge=0)
    lambda_c: float = Field(0.0, ge=0, description="travel-cost weight (not in the paper; 0 = eq. 10)")
    use_distance: bool = True
    use_entropy: bool = True
    use_semantic: bool = True
    use_gating: bool = True
    gain_radius: float = Field(0.5, gt=0)
    # Sub-goal.
    hysteresis_margin: float = Field(0.05, ge=0)
    min_subgoal_distance: float = Field(0.3, ge=0)
    prefix_length: float = Field(0.5, gt=0)
    waypoint_spacing: float = Field(0.1, gt=0)
    # Global graph and region fallback.
    min_valid_subgoals: int = Field(3, ge=0)
    min_subgoal_gain: float = Field(1e-3, ge=0)
    graph_spacing: float = Field(0.4, gt=0)
    region_size: float = Field(2.0, gt=0)
    # Stuck detection and escape, eq. (13).
    stuck_window: int = Field(15, ge=2)
    stuck_displacement: float = Field(0.2, ge=0)
    escape_radius: float = Field(1.0, gt=0)
    escape_distance: float = Field(0.6, gt=0)
    escape_cycles: int = Field(4, ge=1)

    @model_validator(mode="after")
    def _cross_field(self) -> PlannerConfig:
        if self.rewire_radius < self.step_size:
            raise ValueError(f"rewire_radius ({self.rewire_radius}) must be >= step_size ({self.step_size})")
        if self.w_igm + self.w_vlm + self.w_frontier + self.w_uniform <= 0:
            raise ValueError("at least one sampling weight (w_igm, w_vlm, w_frontier, w_uniform) must be > 0")
        return self

    def to_native(self) -> Any:
        """The igv._core.planning.PlannerConfig with these values (validated again in C++)."""
        native = _native.PlannerConfig()
        for name, value in self.model_dump().items():
            setattr(native, name, value)
        native.validate()
        return native


class IGVPlanner:
    """One IGV-RRT planner instance: keeps its tree and global graph across `plan()` calls."""

    def __init__(self, config: PlannerConfig | None = None) -> None:
        self.config = config or PlannerConfig()
        self._planner = _native.IgvPlanner(self.config.to_native())

    def plan(
        self,
        grid: Any,
        navigable: np.ndarray,
        robot: tuple[float, float, float] | np.ndarray,
        *,
        explored: np.ndarray | None = None,
        occupancy: np.ndarray | None = None,
        vlm_value: np.ndarray | None = None,
        igm: Any | None = None,
        frontiers: np.ndarray | None = None,
    ) -> Any:
        """One cycle. Layers are (H, W) arrays on `grid` (navigable/explored uint8, occupancy int8,
        vlm_value float32); `igm` is an igv._core.mapping.InfoGainMap refreshed with the same M_exp and
        V_t; `frontiers` (N, 2) int (row, col). Returns the native PlanResult (mode, sub_goal, path,
        prefix, terms, tree_size, cycle_ms and per-stage times)."""
        return self._planner.plan(
            grid,
            navigable,
            np.asarray(robot, dtype=np.float64),
            explored=explored,
            occupancy=occupancy,
            vlm_value=vlm_value,
            igm=igm,
            frontiers=frontiers,
        )

    def reset(self) -> None:
        """Forget the tree, the graph, the sub-goal and the stuck history (a new episode)."""
        self._planner.reset()

    @property
    def tree_size(self) -> int:
        """Number of tree nodes, root included."""
        return int(self._planner.tree_size)

    def tree(self) -> dict[str, np.ndarray]:
        """The tree as arrays: pose (N, 3), parent (N,) (-1 at the root), cost, edge_cost, utility."""
        return dict(self._planner.tree())

    def graph(self) -> dict[str, np.ndarray]:
        """The global graph: vertices (V, 2) and edges (E, 2) as vertex indices."""
        return dict(self._planner.graph())
