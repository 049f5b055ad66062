"""The prior tour (paper Sec. II-A, time T): drive the benchmark robot through a simulated house so that
its frames can be labelled and fused into the scene graph (``igv.runs.prior.build_prior``).

:class:`RoomTour` drives the real ``ObjectNavEnv`` unicycle (per step a turn of at most 30 deg, then at
most 0.25 m forward, collisions stop motion; the env's RGB-D + semantic camera) until ``coverage_target``
of the ground-truth navigable area lies inside the explored-region mask M_exp
(``igv._core.mapping.ExploredMask``, the same layer the planner uses) or the step budget is spent. It
starts with a full turn on the spot, then repeatedly heads for the geodesically nearest navigable cell
that is not yet explored (greedy coverage). The tour reads the world's navigable grid and geodesic field:
it is privileged navigation for building the prior, stated in the graph's metadata, and never used by
the evaluated search.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from igv.core.observation import CameraConfig
from igv.planning.control import wrap_angle
from igv.sim.observation import SimObservation
from igv.sim.world import World

FULL_TURN_STEPS = 12  # 12 x 30 deg: the opening look-around


@dataclass(frozen=True)
class TourConfig:
    """Greedy coverage tour settings.

    coverage_target: stop once this fraction of the navigable cells is explored; max_steps: step budget;
    explore_range: the range (m) of the tour's M_exp (the planner uses 3.0); lookahead: the robot steers at
    the path point this far ahead (m); give_up_steps: a goal cell still unexplored after this many steps is
    blacklisted (with its neighbours within ``blacklist_radius``); seed: the start cell.
    """

    coverage_target: float = 0.9
    max_steps: int = 1500
    # 1.5 m, not the planner's 3 m: covering the floor from 3 m away leaves the objects along the walls
    # (where receptacles stand) tens of pixels small or out of view; at 1.5 m the tour passes close by.
    explore_range: float = 1.5
    lookahead: float = 0.4
    give_up_steps: int = 40
    blacklist_radius: float = 0.3
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.coverage_target <= 1.0:
            raise ValueError(f"coverage_target must be in (0, 1], got {self.coverage_target}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")
        for name in ("explore_range", "lookahead", "blacklist_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 m, got {getattr(self, name)}")
        if self.give_up_steps < 1:
            raise ValueError(f"give_up_steps must be >= 1, got {self.give_up_steps}")


@dataclass
class TourResult:
    """What the tour did: steps taken, final coverage, path length, robot poses (steps + 1, 3)."""

    steps: int
    coverage: float
    path_length: float
    collisions: int
    reached_target: bool
    poses: np.ndarray
    coverage_curve: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "coverage": round(self.coverage, 4),
            "path_length": round(self.path_length, 3),
            "collisions": self.collisions,
            "reached_coverage_target": self.reached_target,
        }


def tour_start_cell(world: World, seed: int) -> np.ndarray:
    """A seeded random (row, col) in the largest 8-connected component of the navigable grid."""
    comps, n = ndimage.label(world.navigable, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        raise ValueError(f"world {world.name!r} has no navigable cell: nowhere to start the tour")
    sizes = ndimage.sum_labels(np.ones_like(comps), comps, index=np.arange(1, n + 1))
    rows, cols = np.nonzero(comps == 1 + int(np.argmax(sizes)))
    k = int(np.random.default_rng(seed).integers(len(rows)))
    return np.array([rows[k], cols[k]], dtype=np.int64)


def _exploration_env(
    world: World, camera: CameraConfig, start_xy: np.ndarray, start_yaw: float, max_steps: int
):
    """The benchmark env on the snapshot (world_T = world_t). ObjectNavEnv needs an episode; the tour has
    no target, so the episode names the first present category whose goal is reachable (it only affects
    the episode's end-of-run metrics, which the tour ignores)."""
    from igv.sim.env import make_env
    from igv.sim.episodes import Episode, EpisodeError, yaw_quaternion

    counts: dict[str, int] = {}
    for inst in world.instances:
        if not inst.is_structure:
            counts[inst.category] = counts.get(inst.category, 0) + 1
    last_error: Exception | None = None
    for category in sorted(counts, key=lambda c: (-counts[c], c)):
        episode = Episode(
            episode_id="prior-tour",
            house=world.name,
            start_position=[float(start_xy[0]), float(start_xy[1]), 0.0],
            start_rotation=yaw_quaternion(start_yaw),
            object_category=category,
        )
        try:
            return make_env(world, world, episode, camera, max_steps=max_steps + 1)
        except EpisodeError as exc:
            last_error = exc
    raise ValueError(
        f"world {world.name!r}: cannot start the tour at ({start_xy[0]:.2f}, {start_xy[1]:.2f}): {last_error}"
    )


class RoomTour:
    """Greedy coverage tour of one world (module docstring)."""

    def __init__(
        self, world: World, camera: CameraConfig | None = None, config: TourConfig | None = None
    ) -> None:
        from igv import native_core

        self.world = world
        self.camera = camera or CameraConfig()
        self.config = config or TourConfig()
        self.navigable = world.navigable
        self.num_navigable = int(self.navigable.sum())
        if self.num_navigable == 0:
            raise ValueError(f"world {world.name!r} has no navigable cell")
        # An image column without any return is a wall inside the camera's near blind zone (a level camera
        # at 0.88 m always sees the floor within ~1.5 m), not open space: do not look through it.
        self.explored = native_core().mapping.ExploredMask(
            world.grid,
            explore_range=self.config.explore_range,
            visibility="sector",
            empty_column_range=self.camera.min_depth,
        )
        self._blacklist = np.zeros(self.navigable.shape, dtype=bool)
        self._centres = world.cell_centres()

    def coverage(self) -> float:
        """Fraction of the navigable cells inside M_exp."""
        return float((self.explored.mask().astype(bool) & self.navigable).sum()) / self.num_navigable

    def run(
        self, on_frame: Callable[[SimObservation], None] | None = None, progress: bool = False
    ) -> TourResult:
        """Drive until the coverage target or the step budget; ``on_frame`` sees every observation."""
        from igv.core.motion import MAX_FORWARD, MAX_TURN, Action

        cfg = self.config
        start = tour_start_cell(self.world, cfg.seed)
        start_xy = self._centres[start[0], start[1]]
        start_yaw = float(np.random.default_rng(cfg.seed + 1).uniform(-math.pi, math.pi))
        env = _exploration_env(self.world, self.camera, start_xy, start_yaw, cfg.max_steps)
        obs = env.reset()
        bar = _progress_bar(progress, cfg.max_steps, f"tour {self.world.name}")
        poses, curve, collisions = [env.pose.copy()], [], 0
        goal: tuple[int, int] | None = None
        path: np.ndarray | None = None
        goal_steps = 0
        coverage = 0.0
        try:
            while True:
                self.explored.update(obs.depth, obs.camera, self.camera.hfov)
                if on_frame is not None:
                    on_frame(obs)
                coverage = self.coverage()
                curve.append(coverage)
                if coverage >= cfg.coverage_target or env.steps >= cfg.max_steps:
                    break
                if env.steps < FULL_TURN_STEPS:
                    action = Action(0.0, MAX_TURN)
                else:
                    if goal is not None and (self._is_explored(goal) or goal_steps >= cfg.give_up_steps):
                        if not self._is_explored(goal):
                            self._blacklist_around(goal)
                        goal, path = None, None
                    if goal is None or path is None:
                        goal, path = self._next_goal(env.pose)
                        goal_steps = 0
                        if goal is None:
                            break  # every reachable navigable cell is explored or given up
                    action = self._steer(env.pose, path, MAX_FORWARD, MAX_TURN)
                    goal_steps += 1
                obs, _, info = env.step(action)
                poses.append(env.pose.copy())
                if info.get("collided"):
                    collisions += 1
                    path = None  # replan from where the collision left the robot
                if bar is not None:
                    bar.update(1)
                    if env.steps % 20 == 0:
                        bar.set_postfix(coverage=f"{coverage:.2f}", refresh=False)
        finally:
            if bar is not None:
                bar.close()
        return TourResult(
            steps=env.steps,
            coverage=coverage,
            path_length=env.path_length,
            collisions=collisions,
            reached_target=coverage >= cfg.coverage_target,
            poses=np.array(poses),
            coverage_curve=curve,
        )

    # --- goal selection and steering ---------------------------------------------------------------
    def _is_explored(self, cell: tuple[int, int]) -> bool:
        return bool(self.explored.mask()[cell[0], cell[1]])

    def _blacklist_around(self, cell: tuple[int, int]) -> None:
        r = int(math.ceil(self.config.blacklist_radius / self.world.grid.resolution))
        rows, cols = np.ogrid[-r : r + 1, -r : r + 1]
        disc = rows**2 + cols**2 <= r * r
        h, w = self._blacklist.shape
        r0, c0 = cell[0] - r, cell[1] - r
        rr, cc = np.nonzero(disc)
        rr, cc = rr + r0, cc + c0
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        self._blacklist[rr[ok], cc[ok]] = True

    def _robot_cell(self, pose: np.ndarray) -> np.ndarray:
        return self.world.world_to_cells(pose[:2])[0]

    def _next_goal(self, pose: np.ndarray) -> tuple[tuple[int, int] | None, np.ndarray | None]:
        """The nearest (geodesic) unexplored, non-blacklisted navigable cell and a path to it."""
        from igv.mapping.geodesic import geodesic_path

        cell = self._robot_cell(pose)
        if not self.navigable[cell[0], cell[1]]:
            return None, None
        dist = self.world.geodesic_from_cells(cell[None, :])
        candidates = (
            self.navigable & ~self.explored.mask().astype(bool) & ~self._blacklist & np.isfinite(dist)
        )
        if not candidates.any():
            return None, None
        masked = np.where(candidates, dist, np.inf)
        goal = np.unravel_index(int(np.argmin(masked)), masked.shape)
        path = geodesic_path(self.navigable, cell, goal, self.world.grid.resolution)
        if len(path) == 0:
            self._blacklist_around((int(goal[0]), int(goal[1])))
            return None, None
        return (int(goal[0]), int(goal[1])), path

    def _segment_free(self, start: np.ndarray, end: np.ndarray) -> bool:
        """Whether the straight segment stays on navigable cells (sampled every half cell, like the env)."""
        length = float(np.hypot(*(end - start)))
        n = max(1, math.ceil(length / (0.5 * self.world.grid.resolution)))
        samples = start + np.linspace(0.0, 1.0, n + 1)[1:, None] * (end - start)
        g = self.world.grid
        inside = (
            (samples[:, 0] >= g.origin_x)
            & (samples[:, 1] >= g.origin_y)
            & (samples[:, 0] < g.origin_x + g.width * g.resolution)
            & (samples[:, 1] < g.origin_y + g.height * g.resolution)
        )
        if not inside.all():
            return False
        cells = self.world.world_to_cells(samples)
        return bool(self.navigable[cells[:, 0], cells[:, 1]].all())

    def _steer(self, pose: np.ndarray, path: np.ndarray, max_forward: float, max_turn: float):
        """Head for the farthest path point within ``lookahead`` that is in straight-line reach (so the robot
        does not cut corners into obstacles); drive only when the step along the new heading is free."""
        from igv.core.motion import Action

        points = self._centres[path[:, 0], path[:, 1]]
        d = np.linalg.norm(points - pose[:2], axis=1)
        nearest = int(np.argmin(d))
        target = points[min(nearest + 1, len(points) - 1)]
        for k in range(len(points) - 1, nearest, -1):
            if d[k] <= self.config.lookahead and self._segment_free(pose[:2], points[k]):
                target = points[k]
                break
        offset = target - pose[:2]
        distance = float(np.hypot(*offset))
        if distance < 1e-6:
            return Action(0.0, max_turn)  # on the goal cell: look around
        error = wrap_angle(math.atan2(offset[1], offset[0]) - pose[2])
        turn = float(np.clip(error, -max_turn, max_turn))
        forward = 0.0
        if abs(error - turn) < math.radians(20.0):
            heading = pose[2] + turn
            forward = min(max_forward, distance)
            step_end = pose[:2] + forward * np.array([math.cos(heading), math.sin(heading)])
            if not self._segment_free(pose[:2], step_end):
                forward = 0.0
        return Action(forward, turn)


def _progress_bar(enabled: bool, total: int, desc: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", leave=False)
