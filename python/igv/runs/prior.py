"""Prior exploration at time T in the simulator (paper Sec. II-A): tour -> labeller -> scene graph.

:class:`PriorPipeline` is the one frames -> labels -> anchors -> scene graph pipeline of every source: the
simulator's tour (here), a recorded bag and a frames folder (``igv.runs.prior_from_data``).
:func:`build_prior` wires the simulator's pieces to it: the scripted coverage tour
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
(``igv.sim.prior_eval.SeenPixels``); its provenance (``docs/scene_graph.md``) says source "simulator",
the houses file and index, the frame counts, the labeller and its vocabulary.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from igv.core.observation import CameraConfig
from igv.scene_graph.builder import FUSION_MODES, SceneGraphBuilder, infer_room_types
from igv.scene_graph.graph import Room, SceneGraph, SplitMergeParams
from igv.scene_graph.schema import FrameCounts, Provenance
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


class PriorPipeline:
    """Frames -> labels -> labelled points -> anchors -> scene graph: the one pipeline of every source.

    The simulator's tour (:func:`build_prior`), a recorded bag and a folder of RGB-D frames
    (``igv.runs.prior_from_data``) all feed their ``Observation`` objects to :meth:`add`; the labeller
    (any ``FrameLabeller``: the simulator's ground truth or GroundingDINO + SAM) labels every
    ``cfg.frame_stride``-th frame and the builder fuses it (``SceneGraphBuilder``: PCL clustering and
    merging); :meth:`graph` adds the rooms (the dataset's, or segmented from the observed free space and
    named from their anchors) and the edges. ``categories`` are the names the labeller's ids index;
    ``ignore_categories`` are never anchors (floor, walls); ``grid`` is the map grid of the observed
    occupancy (segmented rooms, free-space evidence); ``seen_pixels`` records the ground-truth
    visibility diagnostic of frames that carry the simulator's instance layer (evaluation only)."""

    def __init__(
        self,
        categories,
        labeller,
        camera: CameraConfig,
        grid,
        cfg: PriorBuildConfig,
        ignore_categories=(),
        seen_pixels: bool = False,
    ) -> None:
        from igv.scene_graph.instances import ClusterParams

        self.cfg = cfg
        self.camera = camera
        self.labeller = labeller
        self.builder = SceneGraphBuilder(
            categories,
            labeller,
            camera,
            grid=grid,
            ignore_categories=ignore_categories,
            track_occupancy=cfg.rooms == "segmented"
            or (cfg.split_merge is not None and cfg.free_space_evidence),
            frame_stride=cfg.frame_stride,
            fusion=cfg.fusion,
            split_merge=cfg.split_merge,
            cluster_params=ClusterParams(
                cluster_tolerance=cfg.cluster_tolerance, min_cluster_size=cfg.effective_min_cluster_size
            ),
        )
        self.seen = SeenPixels() if seen_pixels else None
        self.skipped = 0

    def add(self, obs) -> bool:
        """One frame; returns whether it was labelled and fused."""
        used = self.builder.add(obs)
        if used and self.seen is not None and isinstance(obs, SimObservation):
            self.seen.update(
                obs
            )  # over the frames the builder labelled, as the recall diagnostic counts them
        return used

    def metadata(self) -> dict[str, Any]:
        """The build settings every source records (callers add their source's keys)."""
        cfg, builder = self.cfg, self.builder
        out: dict[str, Any] = {
            "detector": self.labeller.name,
            "label_range": cfg.label_range,
            "fusion": cfg.fusion,
            "frames": {
                "seen": builder.frames_seen,
                "clustered": builder.frames_used,
                "labelled_points": builder.labelled_points,
                "skipped": self.skipped,
                "stride": cfg.frame_stride,
            },
            "camera": asdict(self.camera),
            "rooms": {"mode": cfg.rooms, "privileged": cfg.rooms == "dataset"},
            "merge_params": _params_dict(builder.merger.merge_params),
            "cluster_params": _params_dict(builder.merger.cluster_params),
            "split_merge": None
            if cfg.split_merge is None
            else {**cfg.split_merge.model_dump(), "free_space_evidence": cfg.free_space_evidence},
        }
        if self.seen is not None:
            # Evaluation-only diagnostics (ground truth): the largest pixel count each instance ever had.
            out["diagnostics"] = {"seen_pixels": self.seen.to_metadata()}
        return out

    def provenance(
        self,
        source: str,
        location: str | None,
        vocabulary,
        model_dirs: dict[str, str | None] | None = None,
        map_frame: str = "map",
    ) -> Provenance:
        from igv import __version__

        b = self.builder
        return Provenance(
            source=source,
            location=location,
            map_frame=map_frame,
            frames=FrameCounts(seen=b.frames_seen + self.skipped, used=b.frames_used, skipped=self.skipped),
            frame_stride=self.cfg.frame_stride,
            labeller=self.labeller.name,
            model_dirs={k: (None if v is None else str(v)) for k, v in (model_dirs or {}).items()},
            vocabulary=[str(c) for c in vocabulary],
            igv_version=__version__,
        )

    def graph(
        self,
        rooms: list[Room] | None,
        metadata: dict[str, Any],
        provenance: Provenance,
        embedder=None,
    ) -> SceneGraph:
        """The scene graph; ``rooms`` None = segmented from the observed free space (typed with
        ``infer_room_types`` when an ``embedder`` is given, "room" otherwise)."""
        segmented = rooms is None
        if segmented:
            rooms = self.builder.segmented_rooms()
        graph = self.builder.graph(rooms, metadata=metadata)
        graph.provenance = provenance
        if segmented and embedder is not None:
            infer_room_types(graph, embedder)
            graph.metadata["rooms"]["types"] = "inferred from anchor categories (infer_room_types)"
        return graph


def build_prior(
    world: World,
    config: PriorBuildConfig | None = None,
    progress: bool = False,
    embedder=None,
    house_source: str = "",
    on_frame=None,
) -> tuple[SceneGraph, TourResult]:
    """Tour the world, label and fuse its frames, and assemble the scene graph (module docstring).

    ``embedder`` names segmented rooms (``infer_room_types``) when given; otherwise they stay "room".
    ``on_frame(obs)``, when given, also sees every frame of the tour (e.g. a recorder)."""
    cfg = config or PriorBuildConfig()
    labeller = SimSemanticLabeller(world, cfg.camera, cfg.noise, max_range=cfg.label_range)
    pipeline = PriorPipeline(
        world.categories,
        labeller,
        cfg.camera,
        world.grid,
        cfg,
        ignore_categories=STRUCTURE_CATEGORIES,
        seen_pixels=True,
    )

    def each_frame(obs: SimObservation) -> None:
        pipeline.add(obs)
        if on_frame is not None:
            on_frame(obs)

    result = RoomTour(world, cfg.camera, cfg.tour).run(on_frame=each_frame, progress=progress)
    location = house_source or world.source
    metadata = {
        "house": world.name,
        "house_source": location,
        "seed": cfg.tour.seed,
        "tour": {
            **result.summary(),
            "config": asdict(cfg.tour),
            "privileged": "navigation uses the ground-truth navigable grid and geodesic field",
        },
        "coverage": round(result.coverage, 4),
        "steps": result.steps,
        "noise": asdict(cfg.noise),
        **pipeline.metadata(),
    }
    provenance = pipeline.provenance("simulator", location, sim_vocabulary(world))
    rooms = dataset_rooms(world) if cfg.rooms == "dataset" else None
    graph = pipeline.graph(rooms, metadata, provenance, embedder)
    return graph, result


def sim_vocabulary(world: World) -> list[str]:
    """The categories the simulator's labeller can name: the world's, less structure."""
    return [c for c in world.categories if c not in STRUCTURE_CATEGORIES]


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
