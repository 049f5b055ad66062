"""Baseline exploration policies for the benchmark (paper Table I): random walk, privileged oracle,
nearest frontier (CoW) and value frontiers (VLFM); the oracle itself is ``igv.sim.oracle_policy``.

Each policy plugs into :class:`igv.planning.agent.IGVAgent` exactly like :class:`IgvRrtPolicy`: it has
``reset()`` and ``decide(obs, maps) -> (Action, mode)``. The agent owns mapping (occupancy, M_exp,
VLM-SM, IGM), perception and the goal logic (detection -> approach -> verify -> STOP, blacklist), so only
the exploration decision differs between methods. Every policy except the oracle sees only the agent's
own maps; the oracle is given the world at time t (privileged, the SPL ceiling).

Geodesic fields on a 400x400 grid cost ~40 ms, so the frontier policies recompute their target only
every ``replan_every`` steps (or when the target is reached, vanishes, or stops making progress) and
follow the stored path in between.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from igv.core.motion import MAX_FORWARD, MAX_TURN, Action
from igv.core.observation import Observation
from igv.mapping.geodesic import geodesic_distance
from igv.mapping.state import MapState

# 8-neighbour moves and their lengths in cells, for descending a geodesic field.
_MOVES = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64)


def descend(field: np.ndarray, start: np.ndarray, max_cells: int = 10_000) -> np.ndarray:
    """(M, 2) cells of a steepest descent on a distance ``field`` from ``start`` until a cell of value 0
    (a source) or a local minimum; every cell on it is finite, so it stays where the field was computed.
    (0, 2) when ``start`` is off the grid or unreachable (inf)."""
    h, w = field.shape
    cell = np.asarray(start, dtype=np.int64).copy()
    if not (0 <= cell[0] < h and 0 <= cell[1] < w) or not np.isfinite(field[cell[0], cell[1]]):
        return np.zeros((0, 2), dtype=np.int64)
    path = [cell.copy()]
    for _ in range(max_cells):
        value = field[cell[0], cell[1]]
        if value <= 0.0:
            break
        nbrs = cell[None, :] + _MOVES
        ok = (nbrs[:, 0] >= 0) & (nbrs[:, 0] < h) & (nbrs[:, 1] >= 0) & (nbrs[:, 1] < w)
        nbrs = nbrs[ok]
        values = field[nbrs[:, 0], nbrs[:, 1]]
        best = int(np.argmin(values))
        if not values[best] < value:
            break  # local minimum (cannot happen on a Dijkstra field, guards against plateaus)
        cell = nbrs[best]
        path.append(cell.copy())
    return np.asarray(path, dtype=np.int64)


def segment_free(free: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the straight segment between cells a and b crosses only cells where ``free`` is true."""
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) * 2 + 1
    rows = np.rint(np.linspace(a[0], b[0], n)).astype(np.int64)
    cols = np.rint(np.linspace(a[1], b[1], n)).astype(np.int64)
    return bool(np.all(free[rows, cols]))


def shortcut_waypoint(free: np.ndarray, path: np.ndarray, max_index: int) -> np.ndarray:
    """The farthest cell among ``path[:max_index + 1]`` reachable from ``path[0]`` in a straight line.

    Steering at it instead of at the next grid cell gives smooth motion without cutting corners."""
    best = path[min(1, len(path) - 1)]
    for k in range(min(max_index, len(path) - 1), 0, -1):
        if segment_free(free, path[0], path[k]):
            return path[k]
    return best


def aligned_step(pose: np.ndarray, target: np.ndarray) -> Action:
    """Turn towards ``target``; drive only when the whole turn fits in one step, then exactly along the
    line to it. Unlike ``steer_towards`` (which drives with up to 30 degrees of residual heading error) the
    motion stays on the segment that was checked for collisions, so a path that grazes a corner cannot
    make the robot hit the same wall step after step."""
    dx, dy = float(target[0] - pose[0]), float(target[1] - pose[1])
    error = math.atan2(math.sin(math.atan2(dy, dx) - pose[2]), math.cos(math.atan2(dy, dx) - pose[2]))
    if abs(error) > MAX_TURN:
        return Action(turn=math.copysign(MAX_TURN, error))
    return Action(turn=error, forward=min(MAX_FORWARD, math.hypot(dx, dy)))


def segment_free_world(grid, free: np.ndarray, a: np.ndarray, b: np.ndarray, spacing: float = 0.5) -> bool:
    """Whether the straight world segment a-b stays on ``free`` cells, sampled every ``spacing`` cells
    (half a cell, as the simulator checks motion; finer to catch the corners a different sampling of the
    same line would clip)."""
    n = max(2, int(math.ceil(float(np.linalg.norm(b - a)) / (spacing * grid.resolution))) + 1)
    pts = a[None, :] + np.linspace(0.0, 1.0, n)[:, None] * (b - a)[None, :]
    cells = grid.world_to_cell(np.ascontiguousarray(pts, dtype=np.float64))
    h, w = free.shape
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
    return bool(inside.all() and free[cells[:, 0], cells[:, 1]].all())


def farthest_visible(grid, free: np.ndarray, position: np.ndarray, path: np.ndarray, max_index: int):
    """The farthest of ``path[:max_index + 1]`` (world points) joined to ``position`` by a free segment.

    Segments are sampled every quarter cell: the simulator checks the same line at other points, and a
    coarser test passes lines that clip a blocked cell's corner, where the robot then collides step after
    step. When no segment is free (a diagonal of the grid path past such a corner), the robot first
    re-centres in its own cell (a motion inside that cell), then heads for the first path point."""
    for k in range(min(max_index, len(path) - 1), -1, -1):
        if segment_free_world(grid, free, position, path[k], spacing=0.25):
            return path[k]
    cell = grid.world_to_cell(np.ascontiguousarray(position[None, :2], dtype=np.float64))
    centre = grid.cell_to_world(np.ascontiguousarray(cell, dtype=np.int32))[0]
    return centre if np.linalg.norm(position[:2] - centre) > 1e-3 else path[0]


def window_min(field: np.ndarray, cells: np.ndarray, radius_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """For each cell, the minimum of ``field`` within a square window and the cell where it is attained.

    Frontier cells are free but usually not navigable (the robot disc does not fit next to unknown
    space); the nearest navigable cell around them is where the robot goes to see past them."""
    h, w = field.shape
    values = np.full(len(cells), np.inf)
    where = np.asarray(cells, dtype=np.int64).copy()
    for i, (r, c) in enumerate(cells):
        r0, r1 = max(0, r - radius_cells), min(h, r + radius_cells + 1)
        c0, c1 = max(0, c - radius_cells), min(w, c + radius_cells + 1)
        win = field[r0:r1, c0:c1]
        k = int(np.argmin(win))
        values[i] = win.flat[k]
        where[i] = (r0 + k // win.shape[1], c0 + k % win.shape[1])
    return values, where


# ---------------------------------------------------------------------------------------------------
# Random walk (lower bound)
# ---------------------------------------------------------------------------------------------------
class RandomWalkPolicy:
    """Seeded random walk with collision-aware turning: drive straight while the agent's map shows
    free space ahead, otherwise turn towards a random free heading (or a random turn when none is free).
    With probability ``turn_prob`` per step a new random heading is drawn anyway."""

    def __init__(self, seed: int, probe: float = 0.5, turn_prob: float = 0.05, headings: int = 12) -> None:
        self.seed = int(seed)
        self.probe = probe
        self.turn_prob = turn_prob
        self.headings = headings
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng([self.seed, 0x52414E44])  # "RAND"
        self.heading: float | None = None

    def _free_ahead(self, maps: MapState, pose: np.ndarray, heading: float) -> bool:
        steps = np.arange(1, int(self.probe / maps.grid.resolution) + 1) * maps.grid.resolution
        pts = pose[None, :2] + steps[:, None] * np.array([math.cos(heading), math.sin(heading)])[None, :]
        cells = maps.grid.world_to_cell(np.ascontiguousarray(pts))
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < maps.grid.height)
        inside &= (cells[:, 1] >= 0) & (cells[:, 1] < maps.grid.width)
        return bool(inside.all() and maps.navigable[cells[:, 0], cells[:, 1]].all())

    def decide(self, obs: Observation, maps: MapState) -> tuple[Action, str]:
        pose = obs.pose
        if self.heading is None or self.rng.random() < self.turn_prob:
            self.heading = float(self.rng.uniform(-math.pi, math.pi))
        if not self._free_ahead(maps, pose, self.heading):
            options = pose[2] + np.linspace(0.0, 2 * math.pi, self.headings, endpoint=False)
            free = [h for h in options if self._free_ahead(maps, pose, float(h))]
            if free:
                self.heading = float(free[int(self.rng.integers(len(free)))])
            else:
                return Action(turn=float(self.rng.choice([-MAX_TURN, MAX_TURN]))), "random-turn"
        error = math.atan2(math.sin(self.heading - pose[2]), math.cos(self.heading - pose[2]))
        if abs(error) > 1e-6:
            return Action(turn=float(np.clip(error, -MAX_TURN, MAX_TURN))), "random-turn"
        return Action(forward=MAX_FORWARD), "random"


# ---------------------------------------------------------------------------------------------------
# Frontier policies (CoW nearest frontier, VLFM value frontiers)
# ---------------------------------------------------------------------------------------------------
@dataclass
class Frontier:
    cell: np.ndarray  # (2,) representative frontier cell (row, col)
    goal: np.ndarray  # (2,) navigable cell from which the robot looks past it
    distance: float  # geodesic metres from the robot to ``goal``
    size: int  # frontier cells in its component
    score: float = 0.0


class FrontierPolicyBase(ABC):
    """Shared frontier machinery: extraction, clustering, reachability, path following, replanning."""

    mode = "frontier"

    def __init__(
        self,
        replan_every: int = 5,
        min_frontier_cells: int = 5,
        min_distance: float = 0.75,
        reach_radius: float = 0.4,
        lookahead_cells: int = 8,
        progress_window: int = 12,
        progress_distance: float = 0.15,
        blacklist_radius: float = 0.5,
        idle_reset: int = 12,
        wander_steps: int = 10,
        seed: int = 0,
    ) -> None:
        self.replan_every = replan_every
        self.min_frontier_cells = min_frontier_cells
        self.min_distance = min_distance
        self.reach_radius = reach_radius
        self.lookahead_cells = lookahead_cells
        self.progress_window = progress_window
        self.progress_distance = progress_distance
        self.blacklist_radius = blacklist_radius
        self.idle_reset = idle_reset
        self.wander_steps = wander_steps
        self.fallback = RandomWalkPolicy(seed)
        self.reset()

    def reset(self) -> None:
        self.target: Frontier | None = None
        self.path = np.zeros((0, 2))  # world points robot -> target goal
        self.age = 0
        self.recent: deque[np.ndarray] = deque(maxlen=self.progress_window)
        self.blacklist: list[np.ndarray] = []
        self.replans = 0
        self.idle = 0
        self.wander = 0
        if hasattr(self, "fallback"):
            self.fallback.reset()

    # -- to specialise --------------------------------------------------------------------------------
    @abstractmethod
    def score(self, frontiers: list[Frontier], maps: MapState) -> None:
        """Fill ``Frontier.score`` (higher is better)."""

    def choose(self, frontiers: list[Frontier], resolution: float) -> Frontier:
        """The frontier to go to (``resolution``: metres per cell of the frontier cells)."""
        return max(frontiers, key=lambda f: f.score)

    # -- machinery ------------------------------------------------------------------------------------
    def frontiers(self, maps: MapState, robot_cell: np.ndarray) -> tuple[list[Frontier], np.ndarray]:
        """Frontier components reachable on the agent's navigable map, with the field from the robot."""
        z_lo, z_hi = maps.config.obstacle_band
        mask = maps.occupancy.frontier_mask(z_lo, z_hi) > 0
        free = maps.navigable.copy()
        # The robot stands on its cell, whatever the map says (e.g. a bump marked just in front of it).
        free[robot_cell[0], robot_cell[1]] = 1
        field = geodesic_distance(free, robot_cell[None, :], maps.grid.resolution)
        labels, count = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
        if count == 0:
            return [], field
        radius = int(math.ceil((maps.config.robot_radius + 2 * maps.grid.resolution) / maps.grid.resolution))
        # Distance from the robot to the nearest navigable cell around each cell (frontier cells are free
        # but the robot disc rarely fits next to unknown space).
        near = ndimage.minimum_filter(np.where(np.isfinite(field), field, np.inf), size=2 * radius + 1)
        found: list[Frontier] = []
        for index, cells in enumerate(ndimage.find_objects(labels), start=1):
            rows, cols = np.nonzero(labels[cells] == index)
            if len(rows) < self.min_frontier_cells:
                continue
            comp = np.column_stack([rows + cells[0].start, cols + cells[1].start])
            reach = near[comp[:, 0], comp[:, 1]]
            ok = np.isfinite(reach) & (reach >= self.min_distance)
            if not ok.any():
                continue
            # Representative: the reachable component cell nearest the mean (VLFM's frontier midpoint).
            cand = comp[ok]
            rep = cand[int(np.argmin(np.linalg.norm(cand - comp.mean(axis=0), axis=1)))]
            xy = maps.grid.cell_to_world(rep[None, :].astype(np.int32))[0]
            if any(np.linalg.norm(xy - b) < self.blacklist_radius for b in self.blacklist):
                continue
            values, where = window_min(field, rep[None, :], radius)
            found.append(Frontier(cell=rep, goal=where[0], distance=float(values[0]), size=len(comp)))
        return found, field

    def _needs_replan(self, pose: np.ndarray, maps: MapState) -> bool:
        if self.target is None or len(self.path) == 0 or self.age >= self.replan_every:
            return True
        goal_xy = maps.grid.cell_to_world(self.target.goal[None, :].astype(np.int32))[0]
        return bool(np.linalg.norm(goal_xy - pose[:2]) < self.reach_radius)

    def _stalled(self) -> bool:
        if len(self.recent) < self.progress_window:
            return False
        pts = np.asarray(self.recent)
        return bool(np.ptp(pts, axis=0).max() < self.progress_distance)

    def _plan(self, pose: np.ndarray, maps: MapState) -> None:
        robot_cell = maps.cell_of(pose[:2]).astype(np.int64)
        frontiers, field = self.frontiers(maps, robot_cell)
        self.age = 0
        self.replans += 1
        if not frontiers:
            self.target, self.path = None, np.zeros((0, 2))
            return
        self.score(frontiers, maps)
        self.target = self.choose(frontiers, maps.grid.resolution)
        cells = descend(field, self.target.goal)[::-1]  # descent runs goal -> robot
        self.path = maps.grid.cell_to_world(np.ascontiguousarray(cells, dtype=np.int32))

    def decide(self, obs: Observation, maps: MapState) -> tuple[Action, str]:
        pose = obs.pose
        self.recent.append(pose[:2].copy())
        if self._stalled() and self.target is not None:
            self.blacklist.append(maps.grid.cell_to_world(self.target.cell[None, :].astype(np.int32))[0])
            self.target, self.path = None, np.zeros((0, 2))
            self.recent.clear()
        if self._needs_replan(pose, maps):
            self._plan(pose, maps)
        self.age += 1
        if self.wander > 0:
            self.wander -= 1
            action, _ = self.fallback.decide(obs, maps)
            return action, f"{self.mode}-wander"
        if self.target is None or len(self.path) == 0:
            self.idle += 1
            self.age = self.replan_every  # look for frontiers again next step
            if self.idle >= self.idle_reset:
                # A full look around found no reachable frontier (the known navigable map around the robot
                # can be cut off by inflation or unseen floor): forget the blacklist and wander a little.
                self.blacklist.clear()
                self.idle = 0
                self.wander = self.wander_steps
            return Action(turn=MAX_TURN), f"{self.mode}-idle"
        self.idle = 0
        # Drop the path points already passed, then head for the farthest point ahead in straight sight.
        nearest = int(np.argmin(np.linalg.norm(self.path - pose[None, :2], axis=1)))
        self.path = self.path[nearest:]
        ahead = self.path[1:] if len(self.path) > 1 else self.path
        waypoint = farthest_visible(maps.grid, maps.navigable > 0, pose[:2], ahead, self.lookahead_cells)
        return aligned_step(pose, waypoint), self.mode


class NearestFrontierPolicy(FrontierPolicyBase):
    """CoW's exploration (Gadre et al. 2023): go to the frontier with the smallest geodesic distance."""

    mode = "frontier"

    def score(self, frontiers: list[Frontier], maps: MapState) -> None:
        for f in frontiers:
            f.score = -f.distance


class ValueFrontierPolicy(FrontierPolicyBase):
    """VLFM's exploration (Yokoyama et al. 2024): go to the frontier of highest value on the VLM score map.

    A frontier's value is the median V_t over the observed cells (C_t > 0) within ``value_radius`` of its
    midpoint. Hysteresis: the current frontier is kept unless another one beats its value by
    ``hysteresis`` (so the robot does not oscillate between two similar frontiers). No prior is used.
    Ties (values equal within 1e-6) go to the nearer frontier.
    """

    mode = "vlfm"

    def __init__(self, value_radius: float = 0.5, hysteresis: float = 0.02, **kwargs) -> None:
        self.value_radius = value_radius
        self.hysteresis = hysteresis
        super().__init__(**kwargs)

    def score(self, frontiers: list[Frontier], maps: MapState) -> None:
        value = np.asarray(maps.vlm.value())
        confidence = np.asarray(maps.vlm.confidence())
        r = int(math.ceil(self.value_radius / maps.grid.resolution))
        offsets = np.argwhere(np.ones((2 * r + 1, 2 * r + 1), dtype=bool)) - r
        offsets = offsets[np.hypot(offsets[:, 0], offsets[:, 1]) <= r]
        h, w = value.shape
        for f in frontiers:
            cells = f.cell[None, :] + offsets
            ok = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
            cells = cells[ok]
            seen = confidence[cells[:, 0], cells[:, 1]] > 0
            values = value[cells[seen, 0], cells[seen, 1]]
            f.score = float(np.median(values)) if len(values) else 0.0

    def choose(self, frontiers: list[Frontier], resolution: float) -> Frontier:
        best = max(frontiers, key=lambda f: (round(f.score, 6), -f.distance))
        if self.target is None:
            return best
        near = self.value_radius / resolution
        current = [f for f in frontiers if np.linalg.norm(f.cell - self.target.cell) < near]
        if current:
            keep = max(current, key=lambda f: f.score)
            if best.score < keep.score + self.hysteresis:
                return keep
        return best
