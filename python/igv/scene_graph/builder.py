"""Labelled RGB-D frames -> anchor instances -> 3D scene graph (paper Sec. II-A), from any labeller.

This is the robot-side half of the prior: it knows nothing about where the frames come from (the
simulator's tour, ``igv.runs.prior``; a recorded bag; a live robot) or who labelled them (the simulator's
ground-truth labeller, a detector). Its input contract:

* per frame, an ``igv.core.Observation``: ``depth`` (H, W) float32 metres along the optical axis, NaN =
  no return, and ``camera`` (5,) = (x, y, z, yaw, pitch) of the camera in the map frame (the pinhole model
  of ``cpp/igv/mapping/pinhole.hpp``); ``rgb`` is only the labeller's business;
* per frame, from the labeller, ``labels`` (H, W) int category ids (indices into ``categories``, -1 = no
  label) and ``scores`` (H, W) float detection scores in [0, 1];
* once, ``categories`` (the names the ids index), the ``CameraConfig`` (its hfov back-projects the
  pixels; its depth range bounds the occupancy rays), the set of category names to ignore (structure such
  as floor and walls, which are not anchors) and, only when the observed occupancy is tracked (segmented
  rooms, the free-space test of the split merge), the 2D ``grid`` its products are computed on.

Pipeline: labelled pixels are back-projected (``perception.geometry.back_project``, identical to
``pinhole.hpp``) and fused either as voxel votes over all frames (:class:`VoxelLabelMap`, the default) or
per frame with native clustering (``cluster_frame``: VoxelGrid + per-category Euclidean clustering) and
merged across frames (``InstanceMerger``); then split pieces of one object are joined
(``graph.merge_split_anchors``) and rooms and edges are added (``graph.build_scene_graph``). Rooms come
from the caller (e.g. a dataset's polygons) or from :meth:`SceneGraphBuilder.segmented_rooms`, which cuts
them out of the observed free space; :func:`infer_room_types` then names them from their anchors.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import Any, Protocol

import numpy as np

from igv.core.observation import CameraConfig, Observation
from igv.knowledge.categories import normalise_category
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

FUSION_MODES = ("map", "merger")


class FrameLabeller(Protocol):
    """What :class:`SceneGraphBuilder` needs from a labeller: a name (recorded in metadata by callers)
    and ``label(obs) -> (labels, scores)`` in the layout of the module docstring."""

    name: str

    def label(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]: ...


def labelled_points(
    obs: Observation, labels: np.ndarray, scores: np.ndarray, hfov: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points (N, 3) float32, labels (N,) int32 and scores (N,) float32 of the labelled pixels
    with a depth return (row-major order, the order ``back_project`` uses)."""
    mask = (labels >= 0) & np.isfinite(obs.depth)
    points = back_project(obs.depth, mask, obs.camera, hfov).astype(np.float32)
    return points, labels[mask].astype(np.int32), scores[mask].astype(np.float32)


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
    cluster tolerance (0.2 m in ``igv.runs.prior.build_prior``) become one anchor.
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


class SceneGraphBuilder:
    """Labelled frames -> anchors (native clustering + cross-frame merging) -> scene graph.

    Inputs as in the module docstring. ``add(obs)`` labels every ``frame_stride``-th frame with
    ``labeller`` and fuses it (every frame feeds the occupancy map when ``track_occupancy``);
    ``add_labels(obs, labels, scores)`` fuses a frame labelled elsewhere. ``fusion="map"`` (default) fuses
    labelled voxels over all frames and clusters once (:class:`VoxelLabelMap`); ``fusion="merger"``
    clusters every frame and merges the instances across frames (``InstanceMerger``). Labels of
    ``ignore_categories`` are dropped before fusion.
    """

    def __init__(
        self,
        categories: Sequence[str],
        labeller: FrameLabeller,
        camera: CameraConfig | None = None,
        *,
        grid=None,
        ignore_categories: Collection[str] = (),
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
        if track_occupancy and grid is None:
            raise ValueError("track_occupancy needs the grid of the occupancy products")
        self.categories = list(categories)
        self._ignored = np.array([c in ignore_categories for c in self.categories], dtype=bool)
        self.fusion = fusion
        self.split_merge = split_merge
        self.voxels = VoxelLabelMap((cluster_params or ClusterParams()).voxel_size)
        self.labeller = labeller
        self.camera = camera or CameraConfig()
        self.grid = grid
        self.merger = InstanceMerger(merge_params or MergeParams(), cluster_params or ClusterParams())
        self.frame_stride = frame_stride
        self.frames_seen = 0
        self.frames_used = 0
        self.labelled_points = 0
        self.occupancy = None
        if track_occupancy:
            from igv.mapping.occupancy import OccupancyMap

            self.occupancy = OccupancyMap(grid)

    def add(self, obs: Observation) -> bool:
        """One frame; returns whether it was labelled and fused (every ``frame_stride``-th is)."""
        self.frames_seen += 1
        if self.occupancy is not None:
            self.occupancy.insert_observation(obs, self.camera)
        if (self.frames_seen - 1) % self.frame_stride:
            return False
        labels, scores = self.labeller.label(obs)
        self.add_labels(obs, labels, scores)
        return True

    def add_labels(self, obs: Observation, labels: np.ndarray, scores: np.ndarray) -> None:
        """Fuse one frame's per-pixel labels and scores (module docstring); no occupancy update."""
        if labels.shape != obs.depth.shape or scores.shape != obs.depth.shape:
            raise ValueError(
                f"labels {labels.shape} and scores {scores.shape} must match depth {obs.depth.shape}"
            )
        if labels.size and labels.max() >= len(self.categories):
            raise ValueError(f"labels hold ids outside 0..{len(self.categories) - 1} (the category list)")
        if self._ignored.any():
            labels = np.where((labels >= 0) & self._ignored[np.maximum(labels, 0)], -1, labels)
        points, point_labels, point_scores = labelled_points(obs, labels, scores, self.camera.hfov)
        if self.fusion == "merger":
            self.merger.add_frame(points, point_labels, point_scores)
        else:
            self.voxels.add(points, point_labels, point_scores)
        self.frames_used += 1
        self.labelled_points += len(points)

    def segmented_rooms(self) -> list[Room]:
        """Rooms cut out of the observed free space (``rooms.segment_rooms``); they carry no type."""
        if self.occupancy is None:
            raise ValueError("segmented rooms need the observed occupancy: build with track_occupancy=True")
        from igv.mapping.occupancy import FREE
        from igv.scene_graph.rooms import rooms_from_labels, segment_rooms

        free = self.occupancy.project() == FREE
        labels = segment_rooms(free, self.grid.resolution)
        return rooms_from_labels(labels, self.grid.origin_x, self.grid.origin_y, self.grid.resolution)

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
        anchors = anchors_from_merger(arrays, self.categories)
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
        g = self.grid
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
