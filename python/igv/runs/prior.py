"""Prior exploration at time T in the simulator (paper Sec. II-A): tour -> labeller -> scene graph.

:func:`build_prior` wires the simulator's pieces to the robot-side builder: the scripted coverage tour
(``igv.sim.tour.RoomTour``, privileged navigation on the world's navigable grid and geodesic field) feeds
every frame to ``igv.scene_graph.builder.SceneGraphBuilder``, which labels it with the simulator's
ground-truth labeller (``igv.sim.labeller.SimSemanticLabeller``, seeded noise) and fuses the labelled
points into anchors; rooms and edges complete the graph.

Rooms: ``"dataset"`` uses the house's room polygons and types (privileged, ``Room.source = "dataset"``);
``"segmented"`` cuts rooms out of the free space observed during the tour (an OctoMap occupancy map fed
with the tour's depth frames, then ``rooms.segment_rooms``), which needs no room labels; with an
embedder, ``infer_room_types`` names each segmented room after its furniture.

The graph's metadata records house, seed, coverage, steps, detector, noise, camera, the fusion and
clustering parameters, the privileged inputs and, for evaluation only, ``diagnostics.seen_pixels``
(``igv.sim.prior_eval.SeenPixels``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from igv.core.observation import CameraConfig
from igv.scene_graph.builder import FUSION_MODES, SceneGraphBuilder, infer_room_types
from igv.scene_graph.graph import Room, SceneGraph, SplitMergeParams
from igv.sim.labeller import LabelNoise, SimSemanticLabeller
from igv.sim.observation import SimObservation
from igv.sim.prior_eval import SeenPixels
from igv.sim.tour import RoomTour, TourConfig, TourResult
from igv.sim.world import STRUCTURE_CATEGORIES, World

ROOM_MODES = ("dataset", "segmented")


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
    """Tour the world, label and fuse its frames, and assemble the scene graph (module docstring).

    ``embedder`` names segmented rooms (``infer_room_types``) when given; otherwise they stay "room".
    """
    from igv.scene_graph.instances import ClusterParams

    cfg = config or PriorBuildConfig()
    labeller = SimSemanticLabeller(world, cfg.camera, cfg.noise, max_range=cfg.label_range)
    builder = SceneGraphBuilder(
        world.categories,
        labeller,
        cfg.camera,
        grid=world.grid,
        ignore_categories=STRUCTURE_CATEGORIES,
        track_occupancy=cfg.rooms == "segmented" or (cfg.split_merge is not None and cfg.free_space_evidence),
        frame_stride=cfg.frame_stride,
        fusion=cfg.fusion,
        split_merge=cfg.split_merge,
        cluster_params=ClusterParams(
            cluster_tolerance=cfg.cluster_tolerance, min_cluster_size=cfg.effective_min_cluster_size
        ),
    )
    seen = SeenPixels()

    def on_frame(obs: SimObservation) -> None:
        if builder.add(obs):
            seen.update(obs)  # over the frames the builder labelled, as the recall diagnostic counts them

    result = RoomTour(world, cfg.camera, cfg.tour).run(on_frame=on_frame, progress=progress)
    rooms = dataset_rooms(world) if cfg.rooms == "dataset" else builder.segmented_rooms()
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
        "diagnostics": {"seen_pixels": seen.to_metadata()},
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


def dataset_rooms(world: World) -> list[Room]:
    """The house's own room polygons and types (privileged: a robot has no such labels)."""
    return [
        Room(id=i, type=r.room_type, polygon=r.polygon, source="dataset") for i, r in enumerate(world.rooms)
    ]
