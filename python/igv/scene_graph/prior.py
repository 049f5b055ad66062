"""Prior exploration at time T (paper Sec. II-A): drive the simulated robot through the house, label
its frames, and assemble the 3D scene graph from the observations.

Three stages, each usable on its own:

1. :class:`RoomTour` drives the benchmark robot (the real ``ObjectNavEnv`` unicycle: per step a turn of at
   most 30 deg, then at most 0.25 m forward, collisions stop motion; the env's RGB-D + semantic camera)
   until ``coverage_target`` of the ground-truth navigable area lies inside the explored-region mask
   M_exp (``igv._core.mapping.ExploredMask``, the same layer the planner uses) or the step budget is
   spent. It starts with a full turn on the spot, then repeatedly heads for the geodesically nearest
   navigable cell that is not yet explored (greedy coverage). The tour reads the world's navigable grid
   and geodesic field: it is privileged navigation for building the prior, stated in the metadata, and
   never used by the evaluated search.
2. :class:`SimSemanticLabeller` turns a frame's instance image into per-pixel category labels and
   scores (the simulator's detector backend for every category at once) with seeded noise: per-frame
   dropout of whole instances, confusion with a look-alike category (``perception.confusion``), score
   jitter, and optionally the simulated detector's area/distance recall model (``SimDetectorParams``).
3. :class:`SceneGraphBuilder` back-projects labelled pixels with the project's pinhole model
   (``perception.geometry.back_project``, identical to ``cpp/igv/mapping/pinhole.hpp``), clusters each
   frame natively (``cluster_frame``: VoxelGrid + per-category Euclidean clustering) and merges the
   instances across frames (``InstanceMerger``), then adds rooms and edges (``graph.build_scene_graph``).

Rooms: ``"dataset"`` uses the house's room polygons and types (privileged, ``Room.source = "dataset"``);
``"segmented"`` cuts rooms out of the free space observed during the tour (an OctoMap occupancy map fed
with the tour's depth frames, then ``rooms.segment_rooms``), which needs no room labels. Segmented
rooms get no type from the segmentation; :func:`infer_room_types` names each after the room type whose
embedding is closest on average to the furniture anchors inside it (documented, optional).

:func:`build_prior` runs everything and returns the graph; the metadata records house, seed, coverage,
steps, detector, noise, camera and the privileged inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from igv.knowledge.categories import normalise_category
from igv.perception.confusion import confusable_with
from igv.perception.frames import frame_rng
from igv.perception.geometry import back_project
from igv.scene_graph.graph import (
    EdgeParams,
    Room,
    SceneGraph,
    SplitMergeParams,
    anchors_from_merger,
    build_scene_graph,
    merge_split_anchors,
)
from igv.sim.observation import CameraConfig, Observation
from igv.sim.world import STRUCTURE_CATEGORIES, World

ROOM_MODES = ("dataset", "segmented")
FULL_TURN_STEPS = 12  # 12 x 30 deg: the opening look-around


# ---------------------------------------------------------------------------------------------------
# Labels


@dataclass(frozen=True)
class LabelNoise:
    """Seeded errors of the semantic labeller (all zero / False = noiseless ground-truth labels).

    dropout: probability that a visible instance gets no label in a frame (a missed detection);
    confusion: probability that a labelled instance is named as one of its look-alike categories
    (``perception.confusion``; instances without look-alikes keep their name); score_jitter: a label's
    score is 1 - score_jitter * u, u ~ U(0, 1); visibility_model: also apply the simulated detector's
    recall model (small and far objects are missed, ``SimDetectorParams.visibility_factor``).
    """

    dropout: float = 0.0
    confusion: float = 0.0
    score_jitter: float = 0.0
    visibility_model: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("dropout", "confusion", "score_jitter"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ValueError(f"label noise {name} must be in [0, 1], got {value!r}")

    @property
    def noiseless(self) -> bool:
        return (
            self.dropout == 0 and self.confusion == 0 and self.score_jitter == 0 and not self.visibility_model
        )


class SimSemanticLabeller:
    """Per-pixel category labels of a simulator frame, as a detector backend would give them.

    ``label(obs)`` returns (labels (H, W) int32 world category ids, -1 = no label; scores (H, W)
    float32). Structure (floor, walls) and pixels farther than ``max_range`` metres are never labelled:
    far detections localise poorly. Every random draw comes from ``frame_rng(noise.seed, ...)``, so the
    same frame always gets the same labels and one instance's draws do not shift another's.
    """

    name = "sim-labeller"

    def __init__(
        self,
        world: World,
        camera: CameraConfig | None = None,
        noise: LabelNoise | None = None,
        max_range: float = 4.0,
    ) -> None:
        if not (math.isfinite(max_range) and max_range > 0):
            raise ValueError(f"max_range must be a finite distance > 0 m, got {max_range}")
        self.world = world
        self.camera = camera or CameraConfig()
        self.noise = noise or LabelNoise()
        self.max_range = max_range
        self._structure = np.array([c in STRUCTURE_CATEGORIES for c in world.categories], dtype=bool)
        by_name = {normalise_category(c): i for i, c in enumerate(world.categories)}
        # Look-alikes that exist in this world's category list (ids), per category id.
        self._lookalikes = [
            tuple(by_name[n] for n in confusable_with(c) if n in by_name) for c in world.categories
        ]
        if self.noise.visibility_model:
            from igv.perception.sim_detector import SimDetectorParams

            self._detector = SimDetectorParams()

    def label(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        instance, category, depth = obs.instance, obs.category, obs.depth
        if instance.shape != depth.shape or category.shape != depth.shape or depth.ndim != 2:
            raise ValueError(
                f"observation layers must share one (H, W) shape, got instance {instance.shape}, "
                f"category {category.shape}, depth {depth.shape}"
            )
        labels = np.full(depth.shape, -1, dtype=np.int32)
        scores = np.zeros(depth.shape, dtype=np.float32)
        in_range = np.isfinite(depth) & (depth <= self.max_range) & (instance >= 0)
        if not in_range.any():
            return labels, scores
        ids, first, counts = np.unique(instance[in_range], return_index=True, return_counts=True)
        cats = category[in_range][first]
        if np.any((cats < 0) | (cats >= len(self.world.categories))):
            raise ValueError(f"obs.category holds ids outside 0..{len(self.world.categories) - 1}")
        rng = frame_rng(self.noise.seed, self.name, obs)
        draws = rng.random((len(ids), 4))  # fixed draws per instance: outcomes independent of each other
        image_pixels = depth.size
        for iid, cid, count, (u_drop, u_confuse, u_pick, u_score) in zip(
            ids, cats, counts, draws, strict=True
        ):
            if self._structure[cid]:
                continue
            mask = (instance == iid) & in_range
            p_keep = 1.0 - self.noise.dropout
            if self.noise.visibility_model:
                p_keep *= self._detector.recall_max * self._detector.visibility_factor(
                    count / image_pixels, float(np.median(depth[mask]))
                )
            if u_drop >= p_keep:
                continue
            label = int(cid)
            lookalikes = self._lookalikes[cid]
            if lookalikes and u_confuse < self.noise.confusion:
                label = lookalikes[min(int(u_pick * len(lookalikes)), len(lookalikes) - 1)]
            labels[mask] = label
            scores[mask] = 1.0 - self.noise.score_jitter * u_score
        return labels, scores


def labelled_points(
    obs: Observation, labels: np.ndarray, scores: np.ndarray, hfov: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points (N, 3) float32, labels (N,) int32 and scores (N,) float32 of the labelled pixels
    with a depth return (row-major order, the order ``back_project`` uses)."""
    mask = (labels >= 0) & np.isfinite(obs.depth)
    points = back_project(obs.depth, mask, obs.camera, hfov).astype(np.float32)
    return points, labels[mask].astype(np.int32), scores[mask].astype(np.float32)


# ---------------------------------------------------------------------------------------------------
# The tour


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


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class RoomTour:
    """Greedy coverage tour of one world (module docstring, stage 1)."""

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
            world.grid, explore_range=self.config.explore_range, empty_column_range=self.camera.min_depth
        )
        self._blacklist = np.zeros(self.navigable.shape, dtype=bool)
        self._centres = world.cell_centres()

    def coverage(self) -> float:
        """Fraction of the navigable cells inside M_exp."""
        return float((self.explored.mask().astype(bool) & self.navigable).sum()) / self.num_navigable

    def run(
        self, on_frame: Callable[[Observation], None] | None = None, progress: bool = False
    ) -> TourResult:
        """Drive until the coverage target or the step budget; ``on_frame`` sees every observation."""
        from igv.sim.env import MAX_FORWARD, MAX_TURN, Action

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
        from igv.sim.geodesic import geodesic_path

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
        from igv.sim.env import Action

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
        error = _wrap(math.atan2(offset[1], offset[0]) - pose[2])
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


# ---------------------------------------------------------------------------------------------------
# Scene graph assembly


class VoxelLabelMap:
    """Labelled voxels fused over all frames in the world frame (the "map" fusion of ``SceneGraphBuilder``).

    Each frame contributes its labelled points, voxelised at ``voxel_size`` (one vote per voxel, label
    and frame). At the end every voxel takes its majority label (so a label confused in a minority of
    frames is outvoted), each category's voxel centres are clustered once with the native
    ``cluster_frame`` (VoxelGrid + Euclidean clustering), and each cluster becomes an anchor with
    n_obs = the frames that voted for its category in a voxel inside its (one-voxel padded) box,
    mean_score = the mean vote score of its voxels and C_conf = ``observation_confidence``. Unlike
    frame-to-frame merging, partial views of a large object (a bed's top seen in one frame, its side in
    another) join because their voxels touch; the price is that same-category objects closer than the
    cluster tolerance (0.2 m in ``build_prior``) become one anchor.
    """

    def __init__(self, voxel_size: float = 0.05) -> None:
        if not voxel_size > 0:
            raise ValueError(f"voxel_size must be > 0 m, got {voxel_size}")
        self.voxel_size = voxel_size
        self._keys: list[np.ndarray] = []
        self._labels: list[np.ndarray] = []
        self._scores: list[np.ndarray] = []
        self._frames: list[np.ndarray] = []
        self.num_frames = 0

    def add(self, points: np.ndarray, labels: np.ndarray, scores: np.ndarray) -> None:
        frame = self.num_frames
        self.num_frames += 1
        if len(points) == 0:
            return
        ijk = np.floor(points / self.voxel_size).astype(np.int64)
        if np.abs(ijk).max() >= 2**20:
            raise ValueError(
                f"points lie too far from the origin for {self.voxel_size} m voxels "
                f"(|coordinate| >= {2**20 * self.voxel_size:.0f} m)"
            )
        keys = ((ijk[:, 0] + 2**20) << 42) | ((ijk[:, 1] + 2**20) << 21) | (ijk[:, 2] + 2**20)
        # One vote per (voxel, label) in this frame, scored by the mean score of its points.
        pair = np.stack([keys, labels.astype(np.int64)], axis=1)
        uniq, inverse = np.unique(pair, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        score_sum = np.bincount(inverse, weights=scores.astype(np.float64), minlength=len(uniq))
        count = np.bincount(inverse, minlength=len(uniq))
        self._keys.append(uniq[:, 0])
        self._labels.append(uniq[:, 1])
        self._scores.append(score_sum / count)
        self._frames.append(np.full(len(uniq), frame, dtype=np.int64))

    def _centres(self, keys: np.ndarray) -> np.ndarray:
        mask = (1 << 21) - 1
        ijk = np.stack([(keys >> 42) & mask, (keys >> 21) & mask, keys & mask], axis=1) - 2**20
        return (ijk + 0.5) * self.voxel_size

    def anchors(self, cluster_params=None, n0: float = 2.0) -> dict[str, np.ndarray]:
        """Anchor arrays in the layout of ``InstanceMerger.anchors()`` (see the class docstring)."""
        from igv.scene_graph.instances import ClusterParams, cluster_frame, observation_confidence

        empty = {
            "id": np.zeros(0, np.int32),
            "category": np.zeros(0, np.int32),
            "confidence": np.zeros(0),
            "centroid": np.zeros((0, 3)),
            "box_min": np.zeros((0, 3)),
            "box_max": np.zeros((0, 3)),
            "num_points": np.zeros(0, np.int64),
            "n_obs": np.zeros(0, np.int32),
        }
        if not self._keys:
            return empty
        keys, labels = np.concatenate(self._keys), np.concatenate(self._labels)
        scores, frames = np.concatenate(self._scores), np.concatenate(self._frames)
        # Majority label per voxel (ties: the smaller category id, deterministic).
        pair, votes = np.unique(np.stack([keys, labels], axis=1), axis=0, return_counts=True)
        order = np.lexsort((pair[:, 1], -votes, pair[:, 0]))
        pair = pair[order]
        first = np.ones(len(pair), dtype=bool)
        first[1:] = pair[1:, 0] != pair[:-1, 0]
        win_keys, win_labels = pair[first, 0], pair[first, 1]  # sorted by key
        keep = win_labels[np.searchsorted(win_keys, keys)] == labels
        keys, labels, scores, frames = keys[keep], labels[keep], scores[keep], frames[keep]
        vox, inv = np.unique(keys, return_inverse=True)
        inv = inv.ravel()
        vox_label = np.zeros(len(vox), dtype=np.int32)
        vox_label[inv] = labels
        vox_score = np.bincount(inv, weights=scores) / np.bincount(inv)
        centres = self._centres(vox).astype(np.float32)
        params = cluster_params or ClusterParams()
        params = ClusterParams(
            voxel_size=self.voxel_size,
            cluster_tolerance=params.cluster_tolerance,
            min_cluster_size=params.min_cluster_size,
            max_cluster_size=params.max_cluster_size,
            oriented_boxes=False,
            num_threads=params.num_threads,
        )
        inst = cluster_frame(centres, vox_label, np.clip(vox_score, 0, 1).astype(np.float32), params)
        point_centres = self._centres(keys)
        pad = self.voxel_size
        out = {k: [] for k in empty}
        for k in range(len(inst["category"])):
            lo, hi = inst["box_min"][k] - pad, inst["box_max"][k] + pad
            inside = (labels == inst["category"][k]) & np.all(
                (point_centres >= lo) & (point_centres <= hi), axis=1
            )
            n_obs = len(np.unique(frames[inside]))
            mean_score = float(inst["mean_score"][k])
            out["id"].append(k)
            out["category"].append(int(inst["category"][k]))
            out["confidence"].append(observation_confidence(mean_score, n_obs, n0))
            out["centroid"].append(inst["centroid"][k])
            out["box_min"].append(inst["box_min"][k])
            out["box_max"].append(inst["box_max"][k])
            out["num_points"].append(int(inst["num_points"][k]))
            out["n_obs"].append(n_obs)
        return {
            k: np.asarray(v, dtype=empty[k].dtype).reshape((-1, *empty[k].shape[1:])) for k, v in out.items()
        }


FUSION_MODES = ("map", "merger")


class SceneGraphBuilder:
    """Labelled frames -> anchors (native clustering + cross-frame merging) -> scene graph.

    ``fusion="map"`` (default) fuses labelled voxels over all frames and clusters once
    (:class:`VoxelLabelMap`); ``fusion="merger"`` clusters every frame and merges the instances across frames
    (``InstanceMerger``). Also accumulates the observed occupancy (for segmented rooms) and, for evaluation
    only, the most pixels each ground-truth instance ever showed (``seen_pixels``: which objects were ever
    in view).
    """

    def __init__(
        self,
        world: World,
        labeller: SimSemanticLabeller,
        camera: CameraConfig | None = None,
        merge_params=None,
        cluster_params=None,
        track_occupancy: bool = False,
        frame_stride: int = 1,
        fusion: str = "map",
        split_merge: SplitMergeParams | None = None,
    ) -> None:
        from igv.scene_graph.instances import ClusterParams, InstanceMerger, MergeParams

        if frame_stride < 1:
            raise ValueError(f"frame_stride must be >= 1, got {frame_stride}")
        if fusion not in FUSION_MODES:
            raise ValueError(f"fusion must be one of {FUSION_MODES}, got {fusion!r}")
        self.fusion = fusion
        self.split_merge = split_merge
        self.voxels = VoxelLabelMap((cluster_params or ClusterParams()).voxel_size)
        self.world = world
        self.labeller = labeller
        self.camera = camera or CameraConfig()
        self.merger = InstanceMerger(merge_params or MergeParams(), cluster_params or ClusterParams())
        self.frame_stride = frame_stride
        self.frames_seen = 0
        self.frames_used = 0
        self.labelled_points = 0
        self.seen_pixels: dict[int, int] = {}
        self.occupancy = None
        if track_occupancy:
            from igv.mapping.occupancy import OccupancyMap

            self.occupancy = OccupancyMap(world.grid)

    def add(self, obs: Observation) -> None:
        """One frame (every ``frame_stride``-th is clustered; all feed the occupancy map)."""
        self.frames_seen += 1
        if self.occupancy is not None:
            self.occupancy.insert_observation(obs, self.camera)
        if (self.frames_seen - 1) % self.frame_stride:
            return
        labels, scores = self.labeller.label(obs)
        points, point_labels, point_scores = labelled_points(obs, labels, scores, self.camera.hfov)
        if self.fusion == "merger":
            self.merger.add_frame(points, point_labels, point_scores)
        else:
            self.voxels.add(points, point_labels, point_scores)
        self.frames_used += 1
        self.labelled_points += len(points)
        ids, counts = np.unique(obs.instance[obs.instance >= 0], return_counts=True)
        for iid, count in zip(ids.tolist(), counts.tolist(), strict=True):
            if count > self.seen_pixels.get(iid, 0):
                self.seen_pixels[iid] = count

    def rooms(self, mode: str) -> list[Room]:
        """Dataset polygons (privileged) or rooms segmented from the observed free space."""
        if mode == "dataset":
            return [
                Room(id=i, type=r.room_type, polygon=r.polygon, source="dataset")
                for i, r in enumerate(self.world.rooms)
            ]
        if mode == "segmented":
            if self.occupancy is None:
                raise ValueError(
                    "segmented rooms need the observed occupancy: build with track_occupancy=True"
                )
            from igv.mapping.occupancy import FREE
            from igv.scene_graph.rooms import rooms_from_labels, segment_rooms

            grid = self.world.grid
            free = self.occupancy.project() == FREE
            labels = segment_rooms(free, grid.resolution)
            return rooms_from_labels(labels, grid.origin_x, grid.origin_y, grid.resolution)
        raise ValueError(f"room mode must be one of {ROOM_MODES}, got {mode!r}")

    def graph(
        self,
        rooms: Sequence[Room],
        edge_params: EdgeParams | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> SceneGraph:
        if self.fusion == "merger":
            arrays = self.merger.anchors()
        else:
            arrays = self.voxels.anchors(self.merger.cluster_params, self.merger.merge_params.n0)
        anchors = anchors_from_merger(arrays, self.world.categories)
        if self.split_merge is not None:
            free = self.free_fraction if self.occupancy is not None else None
            anchors = merge_split_anchors(anchors, self.split_merge, free_fraction=free)
        return build_scene_graph(anchors, rooms, edge_params, metadata)

    def free_fraction(self, lo: np.ndarray, hi: np.ndarray, z0: float, z1: float) -> float:
        """Fraction of the grid cells of the XY box [lo, hi] (widened by half a cell, so a zero-width gap
        is one cell wide) that the observed occupancy map holds as free over the height band [z0, z1]
        (at least one octree voxel thick): evidence that a gap between two pieces is empty space."""
        from igv.mapping.occupancy import FREE

        if self.occupancy is None:
            raise ValueError("free_fraction needs the observed occupancy: build with track_occupancy=True")
        half = 0.5 * self.occupancy.octree_resolution
        mid = 0.5 * (z0 + z1)
        band = self.occupancy.project(min(z0, mid - half), max(z1, mid + half))
        g = self.world.grid
        origin = np.array([g.origin_x, g.origin_y])
        c0 = np.ceil((lo - origin) / g.resolution - 1.0).astype(int)  # cells whose centre is within
        c1 = np.floor((hi - origin) / g.resolution).astype(int)  # half a cell of the box
        c0 = np.clip(c0, 0, [g.width - 1, g.height - 1])
        c1 = np.clip(c1, 0, [g.width - 1, g.height - 1])
        cells = band[c0[1] : c1[1] + 1, c0[0] : c1[0] + 1]
        return float((cells == FREE).mean()) if cells.size else 0.0


def infer_room_types(graph: SceneGraph, embedder, room_types: Sequence[str] | None = None) -> None:
    """Name segmented rooms (type "room") after the room type whose embedding has the highest mean cosine
    similarity to the categories of the anchors inside the room, weighted by C_conf; rooms without
    anchors keep "room". Commonsense only (no dataset statistics); changes the graph in place."""
    from igv.knowledge.categories import PROCTHOR_ROOM_TYPES

    types = list(room_types or PROCTHOR_ROOM_TYPES)
    type_vecs = embedder.embed([normalise_category(t) for t in types])
    for room in graph.rooms:
        members = [a for a in graph.anchors if a.room_id == room.id]
        if room.source != "segmented" or not members:
            continue
        vecs = embedder.embed([normalise_category(a.category) for a in members])
        weights = np.array([max(a.confidence, 1e-6) for a in members])
        score = weights @ (vecs @ type_vecs.T) / weights.sum()
        room.type = types[int(np.argmax(score))]


@dataclass(frozen=True)
class PriorBuildConfig:
    """Everything ``build_prior`` needs besides the world (recorded in the graph's metadata)."""

    tour: TourConfig = field(default_factory=TourConfig)
    noise: LabelNoise = field(default_factory=LabelNoise)
    rooms: str = "dataset"
    label_range: float = 4.0
    frame_stride: int = 1
    fusion: str = "map"
    # Euclidean cluster tolerance (m). 0.2 m (4 voxels) bridges the occlusion shadow a small object casts
    # on its receptacle's top (which splits the top at 0.1 m) at the price of joining same-category
    # objects closer than 0.2 m; docs/prior.md compares 0.1 and 0.2.
    cluster_tolerance: float = 0.2
    # Smallest cluster (voxels) that becomes an anchor; None = 1 with the map fusion, 3 (the native
    # default: a single frame's speckle) with the merger. 1 with the map fusion: each voxel there already
    # won a majority vote over frames, and flat or thin small objects (a phone, a pencil, a card lying
    # on a table seen from 0.88 m) occupy only 1-2 voxels. Train houses 0-11, noiseless labels: small
    # recall 0.674 / 0.689 / 0.707 for 3 / 2 / 1 voxels at precision 1.0 (docs/prior.md).
    min_cluster_size: int | None = None
    camera: CameraConfig = field(default_factory=CameraConfig)
    # Join same-category pieces of one object (``graph.merge_split_anchors``); None keeps every cluster.
    split_merge: SplitMergeParams | None = field(default_factory=SplitMergeParams)
    # Feed an OctoMap with the tour's depth so that the split merge also tests for free space between
    # pieces (off: it blocks true merges of open objects such as chairs; docs/prior.md).
    free_space_evidence: bool = False

    def __post_init__(self) -> None:
        if self.rooms not in ROOM_MODES:
            raise ValueError(f"rooms must be one of {ROOM_MODES}, got {self.rooms!r}")
        if self.fusion not in FUSION_MODES:
            raise ValueError(f"fusion must be one of {FUSION_MODES}, got {self.fusion!r}")
        if self.min_cluster_size is not None and self.min_cluster_size < 1:
            raise ValueError(f"min_cluster_size must be >= 1 voxel, got {self.min_cluster_size}")

    @property
    def effective_min_cluster_size(self) -> int:
        if self.min_cluster_size is not None:
            return self.min_cluster_size
        return 1 if self.fusion == "map" else 3


def build_prior(
    world: World,
    config: PriorBuildConfig | None = None,
    progress: bool = False,
    embedder=None,
    house_source: str = "",
) -> tuple[SceneGraph, TourResult]:
    """Tour the world, label and cluster its frames, and assemble the scene graph (module docstring).

    ``embedder`` names segmented rooms (``infer_room_types``) when given; otherwise they stay "room".
    """
    cfg = config or PriorBuildConfig()
    labeller = SimSemanticLabeller(world, cfg.camera, cfg.noise, max_range=cfg.label_range)
    from igv.scene_graph.instances import ClusterParams

    builder = SceneGraphBuilder(
        world,
        labeller,
        cfg.camera,
        track_occupancy=cfg.rooms == "segmented" or (cfg.split_merge is not None and cfg.free_space_evidence),
        frame_stride=cfg.frame_stride,
        fusion=cfg.fusion,
        split_merge=cfg.split_merge,
        cluster_params=ClusterParams(
            cluster_tolerance=cfg.cluster_tolerance, min_cluster_size=cfg.effective_min_cluster_size
        ),
    )
    tour = RoomTour(world, cfg.camera, cfg.tour)
    result = tour.run(on_frame=builder.add, progress=progress)
    rooms = builder.rooms(cfg.rooms)
    metadata = {
        "house": world.name,
        "house_source": house_source or world.source,
        "seed": cfg.tour.seed,
        "tour": {
            **result.summary(),
            "config": asdict(cfg.tour),
            "privileged": "navigation uses the ground-truth navigable grid and geodesic field",
        },
        "coverage": round(result.coverage, 4),
        "steps": result.steps,
        "detector": labeller.name,
        "noise": asdict(cfg.noise),
        "label_range": cfg.label_range,
        "fusion": cfg.fusion,
        "frames": {
            "seen": builder.frames_seen,
            "clustered": builder.frames_used,
            "labelled_points": builder.labelled_points,
        },
        "camera": asdict(cfg.camera),
        "rooms": {"mode": cfg.rooms, "privileged": cfg.rooms == "dataset"},
        "merge_params": _params_dict(builder.merger.merge_params),
        "cluster_params": _params_dict(builder.merger.cluster_params),
        "split_merge": None
        if cfg.split_merge is None
        else {**cfg.split_merge.model_dump(), "free_space_evidence": cfg.free_space_evidence},
        # Evaluation-only diagnostics (ground truth): the largest pixel count each instance ever had.
        "diagnostics": {"seen_pixels": {str(k): v for k, v in sorted(builder.seen_pixels.items())}},
    }
    graph = builder.graph(rooms, metadata=metadata)
    if cfg.rooms == "segmented" and embedder is not None:
        infer_room_types(graph, embedder)
        graph.metadata["rooms"]["types"] = "inferred from anchor categories (infer_room_types)"
    return graph, result


def _params_dict(params) -> dict[str, Any]:
    """The numeric fields of a native params struct (float32 ones rounded to what was set)."""
    out: dict[str, Any] = {}
    for k in dir(params):
        value = getattr(params, k)
        if not k.startswith("_") and isinstance(value, (int, float, bool)):
            out[k] = round(value, 6) if isinstance(value, float) else value
    return out
