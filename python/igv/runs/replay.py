"""Bag replay (``igv replay BAG --target vase --prior SG.json``): recorded RGB-D + pose through mapping
and perception, no planning (the robot's motion is in the bag).

Each synchronised frame of a ROS 1 / ROS 2 bag (``igv.ros.bag_reader``) goes through the agent's own pieces:
the multi-prompt VLM score v_obs (eq. 6), the target detector, and ``MapState.update`` (occupancy,
M_exp, VLM-SM eqs. 7-9, IGM refresh); the IGM comes from the prior scene graph exactly as in
``igv search`` (``igv.runs.agent.agent_from_prior``). Detections are logged, not acted on.

Backends: ``caption`` / ``oracle`` scorers and the ``sim`` detector are the simulator's privileged
stand-ins: they read the semantic images and need the simulated world at time t, which a bag written by
``igv ros record`` names in ``/igv/sim_episode`` (or pass houses / index / relocation / seed).
``blip2`` and ``grounded-sam`` load local weights; ``none`` maps geometry only (v_obs = 0, no
detections). ``auto`` picks the real model when its weights are given, else the simulated backend when
the bag comes from the simulator, else ``none``.

Outputs in ``out``: ``maps.npz`` (layers, grid, trajectory, stamps, v_obs, detections), ``replay.json``
(what was run and counts), ``replay.png`` (figure), and optionally a rerun recording.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import igv.config as config_names
from igv.config import DetectorConfig, PerceptionConfig, RunConfig, ScorerConfig
from igv.core.observation import CameraConfig
from igv.ros.bag_reader import BagError, BagFrames, BagTopics, read_latched_string, read_poses
from igv.viz import save_figure

SCORERS = ("auto", *config_names.SCORERS)  # the run config's names, and "auto" (module docstring)
DETECTORS = ("auto", *config_names.DETECTORS)
SIM_KEYS = ("houses", "index", "relocation", "seed")


@dataclass
class ModelPaths:
    """Local weights of the real backends (directories written by ``save_pretrained``)."""

    blip2: Path | None = None
    grounding: Path | None = None
    sam: Path | None = None
    device: str = "auto"


@dataclass
class ReplayResult:
    """The replayed maps and what was seen; ``outputs`` names the files written."""

    target: str
    scorer: str
    detector: str
    maps: object  # igv.mapping.state.MapState
    trajectory: np.ndarray  # (N, 3) x, y, yaw per frame
    stamps_ns: np.ndarray  # (N,)
    v_obs: np.ndarray  # (N,)
    detections: list[dict] = field(default_factory=list)
    dropped: dict[str, int] = field(default_factory=dict)
    outputs: dict[str, Path] = field(default_factory=dict)
    prior_transform: list[float] | None = None  # (x, y, yaw) applied to the prior, when one was

    @property
    def frames(self) -> int:
        return len(self.stamps_ns)


def resolve_backends(scorer: str, detector: str, models: ModelPaths, simulated: bool) -> tuple[str, str]:
    """The concrete backend names for ``auto`` (see the module docstring); validates the names."""
    if scorer not in SCORERS:
        raise ValueError(f"scorer must be one of {SCORERS}, got {scorer!r}")
    if detector not in DETECTORS:
        raise ValueError(f"detector must be one of {DETECTORS}, got {detector!r}")
    if scorer == "auto":
        scorer = "blip2" if models.blip2 else ("caption" if simulated else "none")
    if detector == "auto":
        real = models.grounding and models.sam
        detector = "grounded-sam" if real else ("sim" if simulated else "none")
    if scorer == "blip2" and not models.blip2:
        raise ValueError("scorer 'blip2' needs the local BLIP-2 weights (--blip2-model DIR)")
    if detector == "grounded-sam" and not (models.grounding and models.sam):
        raise ValueError("detector 'grounded-sam' needs --grounding-model DIR and --sam-model DIR")
    return scorer, detector


def _sim_episode(bag: Path, topics: BagTopics, overrides: dict | None) -> dict | None:
    """The simulated episode of the bag (``/igv/sim_episode``) with explicit overrides applied."""
    text = read_latched_string(bag, topics.sim_episode)
    sim = json.loads(text) if text else None
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    if given:
        sim = {"houses": None, "index": 0, "relocation": 1.0, "seed": 0, **(sim or {}), **given}
    return sim


def replay_perception(
    scorer: str, detector: str, models: ModelPaths, base: PerceptionConfig | None = None
) -> PerceptionConfig:
    """The run config's perception section for the resolved backend names and the local model folders;
    thresholds, modes and the embedder come from ``base`` (the run config's)."""
    base = base or PerceptionConfig()
    return PerceptionConfig(
        scorer=ScorerConfig(
            kind=scorer,
            weights=models.blip2 if scorer == "blip2" else None,
            mode=base.scorer.mode,
            device=models.device,
        ),
        detector=DetectorConfig(
            kind=detector,
            grounding_weights=models.grounding if detector == "grounded-sam" else None,
            sam_weights=models.sam if detector == "grounded-sam" else None,
            box_threshold=base.detector.box_threshold,
            text_threshold=base.detector.text_threshold,
            device=models.device,
        ),
        embedder=base.embedder,
    )


def replay_grid(graph, poses: np.ndarray, config: RunConfig, camera: CameraConfig):
    """A map grid over the prior scene graph and the recorded trajectory, grown by the camera's range.

    Used when no simulated house gives the prior map's extent: the camera sees up to ``max_depth``
    beyond the trajectory, and the prior's rooms and anchors must lie on the grid for the IGM."""
    from igv.runs.agent import grid_covering

    points = [np.asarray(poses, dtype=np.float64).reshape(-1, 3)[:, :2]]
    points += [room.polygon for room in graph.rooms]
    points += [np.stack([a.box_min[:2], a.box_max[:2]]) for a in graph.anchors]
    xy = np.concatenate(points, axis=0)
    bounds = (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max()))
    maps = config.maps
    return grid_covering(bounds, maps.map_resolution, max(maps.map_margin, camera.max_depth))


def _detection_record(step: int, stamp_ns: int, det) -> dict:
    centre = det.centroid
    return {
        "step": step,
        "stamp_ns": int(stamp_ns),
        "category": det.category,
        "score": float(det.score),
        "trustworthy": bool(det.trustworthy),
        "centroid": None if centre is None else [float(v) for v in centre],
        "box": [float(v) for v in det.box],
    }


class _Replayer:
    """Holds the backends and the maps; built on the first frame (its camera sizes everything)."""

    def __init__(self, bag, graph, target, sim_setup, config: RunConfig, embedder) -> None:
        self.bag, self.graph, self.target = bag, graph, target
        self.setup, self.config, self.embedder = sim_setup, config, embedder
        self.agent = None

    def start(self, camera: CameraConfig, topics: BagTopics):
        from igv.runs.agent import agent_from_prior
        from igv.runs.backends import make_backends
        from igv.runs.episode import agent_grid

        world_t = self.setup.world_t if self.setup is not None else None
        maps = self.config.maps
        if self.setup is not None:
            grid = agent_grid(self.setup.world_T, maps.map_resolution, maps.map_margin)
        else:
            grid = replay_grid(self.graph, read_poses(self.bag, topics), self.config, camera)
        scorer, detector = make_backends(
            self.config.perception, target=self.target, camera=camera, embedder=self.embedder, world_t=world_t
        )
        self.agent = agent_from_prior(
            self.target, self.graph, grid, self.embedder, scorer, detector, camera, self.config
        )
        return self.agent

    def perceive(self, obs) -> tuple[float, list]:
        agent = self.agent
        v_obs = float(agent.prompts.fuse(agent.scorer.scores(obs, agent.prompts.prompts)))  # eq. 6
        return v_obs, agent.detector.detect(obs, self.target)


def replay_bag(
    bag: Path,
    prior: Path,
    out: Path,
    *,
    target: str | None = None,
    scorer: str = "auto",
    detector: str = "auto",
    sim: dict | None = None,
    models: ModelPaths | None = None,
    topics: BagTopics = BagTopics(),
    tolerance_s: float = 0.05,
    config: RunConfig | None = None,
    camera: CameraConfig | None = None,
    embedder=None,
    rerun: Path | None = None,
    figure: bool = True,
    progress: bool = False,
    prior_transform: tuple[float, float, float] | None = None,
) -> ReplayResult:
    """Replays ``bag`` through mapping and perception; writes maps.npz, replay.json and replay.png.

    prior: scene-graph JSON of time T (``igv prior build`` / the ``prior_*.json`` next to a search);
    target: the object category (default: the bag's ``/igv/target``); sim: overrides of the simulated
    episode (keys houses, index, relocation, seed; default from the bag's ``/igv/sim_episode``);
    camera: base camera (mount height, depth range; intrinsics come from the bag's CameraInfo);
    config: the run config (agent, maps, planner; its perception gives thresholds and the embedder,
    the backends are the resolved ``scorer`` / ``detector`` names with ``models``);
    embedder: the text embedder for the IGM and the prompts (default: the run config's);
    prior_transform: (x, y, yaw) from the prior's map frame into the bag's (``SceneGraph.transformed``)."""
    from igv.scene_graph.graph import SceneGraph

    bag, out, prior = Path(bag), Path(out), Path(prior)
    models = models or ModelPaths()
    config = config or RunConfig()
    frames = BagFrames(bag, topics, camera=camera, tolerance_s=tolerance_s)
    target = target or read_latched_string(bag, topics.target)
    if not target:
        raise BagError(f"no target: pass --target (the bag {bag} has no {topics.target} message)")
    sim_episode = _sim_episode(bag, topics, sim)
    scorer, detector = resolve_backends(scorer, detector, models, simulated=sim_episode is not None)
    setup = None
    if scorer in ("caption", "oracle") or detector == "sim":
        setup = _simulated_setup(bag, topics, frames, sim_episode, target, scorer, detector)
        target = setup.episode.object_category  # the world's spelling of the category
    perception = replay_perception(scorer, detector, models, config.perception)
    config = config.model_copy(update={"perception": perception})
    if embedder is None:
        from igv.runs.backends import make_embedder

        embedder = make_embedder(perception.embedder)
    graph = SceneGraph.load(prior)
    if prior_transform is not None:
        graph = graph.transformed(*prior_transform)
    replayer = _Replayer(bag, graph, target, setup, config, embedder)
    logger = None
    if rerun is not None:
        from igv.viz.rerun_log import RerunLogger

        logger = RerunLogger(Path(rerun), application_id="igv-replay")
    try:
        poses, stamps, v_obs, detections = _replay_frames(bag, frames, replayer, topics, logger, progress)
    finally:
        if logger is not None:
            logger.close()
    if replayer.agent is None:
        raise BagError(
            f"bag {bag}: no complete frame (dropped: {frames.dropped or 'none'}; {frames.present})"
        )
    result = ReplayResult(
        target=target,
        scorer=scorer,
        detector=detector,
        maps=replayer.agent.maps,
        trajectory=np.asarray(poses).reshape(-1, 3),
        stamps_ns=np.asarray(stamps, dtype=np.int64),
        v_obs=np.asarray(v_obs, dtype=np.float64),
        detections=detections,
        dropped=dict(frames.dropped),
        prior_transform=None if prior_transform is None else [float(v) for v in prior_transform],
    )
    _write_outputs(result, out, bag, prior, sim_episode, config, figure)
    if rerun is not None:
        result.outputs["rerun"] = Path(rerun)
    return result


def _simulated_setup(
    bag: Path, topics: BagTopics, frames, sim_episode, target: str, scorer: str, detector: str
):
    """The simulated world the simulated backends read (privileged stand-ins for a VLM and a detector)."""
    from igv.runs.episode import make_setup

    if sim_episode is None:
        raise ValueError(
            f"the simulated backends (scorer {scorer!r}, detector {detector!r}) need the simulated world: "
            f"the bag {bag} has no {topics.sim_episode}; pass houses/index/relocation/seed"
        )
    if not frames.has_semantics:
        raise BagError(
            f"the simulated backends read the semantic images, but the bag {bag} has no "
            f"{topics.instance} / {topics.category}"
        )
    return make_setup(
        sim_episode["houses"],
        int(sim_episode["index"]),
        target,
        float(sim_episode["relocation"]),
        int(sim_episode["seed"]),
    )


def _replay_frames(bag: Path, frames, replayer, topics: BagTopics, logger, progress: bool):
    """Every frame through perception and the map update; (poses, stamps, v_obs, detection records)."""
    from tqdm import tqdm

    poses, stamps, v_obs, detections = [], [], [], []
    for frame in tqdm(frames, desc="replay", disable=not progress, leave=False):
        agent = replayer.agent or replayer.start(frame.camera, topics)
        if frame.camera != agent.camera:
            raise BagError(
                f"bag {bag}: the camera changed at frame {frame.index} ({frame.camera} after {agent.camera})"
            )
        obs = frame.observation()
        value, found = replayer.perceive(obs)
        agent.maps.update(obs, value)  # eqs. 7-9 and the IGM refresh
        poses.append(obs.pose.copy())
        stamps.append(frame.stamp_ns)
        v_obs.append(value)
        detections += [_detection_record(frame.index, frame.stamp_ns, d) for d in found]
        if logger is not None:
            _log_frame(logger, frame, obs, agent.maps, np.asarray(poses), found, value)
    return poses, stamps, v_obs, detections


def _log_frame(logger, frame, obs, maps, poses: np.ndarray, detections: list, value: float) -> None:
    logger.set_step(frame.index, frame.stamp_ns)
    logger.log_camera(obs)
    if frame.index % logger.map_every == 0:
        logger.log_maps(maps)
    logger.log_trajectory(maps.grid, poses[:, :2], obs.pose)
    logger.log_detections(maps.grid, detections)
    logger.log_status(f"replaying: {len(detections)} detection(s)")
    logger.log_scalar("metrics/v_obs", value)


def map_layers(maps) -> dict[str, np.ndarray]:
    """Copies of the map layers of a ``MapState`` (the native views are read-only and owned by C++)."""
    grid = maps.grid
    return {
        "occupancy": np.array(maps.projection, dtype=np.int8),  # -1 unknown, 0 free, 1 occupied
        "navigable": np.array(maps.navigable, dtype=np.uint8),
        "explored": np.array(maps.explored.mask(), dtype=np.uint8),
        "vlm": np.array(maps.vlm.value(), dtype=np.float32),
        "vlm_confidence": np.array(maps.vlm.confidence(), dtype=np.float32),
        "igm": np.array(maps.igm.mass(), dtype=np.float64),
        "grid": np.array([grid.origin_x, grid.origin_y, grid.resolution, grid.width, grid.height]),
    }


def _write_outputs(
    result: ReplayResult, out: Path, bag: Path, prior: Path, sim, config, figure: bool
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    dets = result.detections
    centroids = np.array(
        [d["centroid"] if d["centroid"] is not None else [math.nan] * 3 for d in dets], dtype=np.float64
    ).reshape(-1, 3)
    np.savez_compressed(
        out / "maps.npz",
        **map_layers(result.maps),
        trajectory=result.trajectory,
        stamps_ns=result.stamps_ns,
        v_obs=result.v_obs,
        det_step=np.array([d["step"] for d in dets], dtype=np.int64),
        det_score=np.array([d["score"] for d in dets], dtype=np.float64),
        det_trustworthy=np.array([d["trustworthy"] for d in dets], dtype=bool),
        det_centroid=centroids,
        det_box=np.array([d["box"] for d in dets], dtype=np.float64).reshape(-1, 4),
    )
    result.outputs["maps"] = out / "maps.npz"
    summary = {
        "bag": str(bag),
        "prior": str(prior),
        "prior_transform": result.prior_transform,
        "target": result.target,
        "scorer": result.scorer,
        "detector": result.detector,
        "sim_episode": sim,
        "frames": result.frames,
        "dropped": result.dropped,
        "detections": len(dets),
        "trustworthy_detections": int(sum(d["trustworthy"] for d in dets)),
        "explored_m2": float(result.maps.explored.mask().sum()) * result.maps.grid.resolution**2,
        "run": config.model_dump(mode="json"),
    }
    (out / "replay.json").write_text(json.dumps(summary, indent=2))
    result.outputs["summary"] = out / "replay.json"
    if figure:
        result.outputs["figure"] = replay_figure(result, out / "replay.png")


def replay_figure(result: ReplayResult, path: Path) -> Path:
    """Four panels: IGM, VLM-SM, M_exp over occupancy, occupancy with trajectory and detections."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from igv.viz.episode_figure import _extent

    maps = result.maps
    extent = _extent(maps.grid)
    layers = map_layers(maps)
    occ = layers["occupancy"].astype(float)[..., None]
    occ_rgb = np.repeat(np.where(occ > 0, 0.15, np.where(occ == 0, 0.95, 0.7)), 3, axis=2)
    traj = result.trajectory
    dets = [d for d in result.detections if d["centroid"] is not None]

    def overlay(ax) -> None:
        if len(traj):
            ax.plot(traj[:, 0], traj[:, 1], "-", color="tab:red", lw=1.2, label="trajectory (bag)")
            ax.plot(*traj[0, :2], "o", color="tab:green", ms=6, label="start")
        for trusted, marker in ((True, "*"), (False, "+")):
            pts = np.array([d["centroid"][:2] for d in dets if d["trustworthy"] == trusted]).reshape(-1, 2)
            if len(pts):
                label = f"{result.target} detections" + ("" if trusted else " (untrusted)")
                ax.scatter(
                    pts[:, 0], pts[:, 1], marker=marker, s=90, color="gold", edgecolor="k", label=label
                )

    fig, axes = plt.subplots(2, 2, figsize=(12, 11), constrained_layout=True)
    for ax, (title, layer, cmap) in zip(
        axes[0],
        [
            ("Information Gain Map P(x|o_t) (eq. 3)", layers["igm"], "magma"),
            ("VLM score map V_t (eqs. 7-9)", layers["vlm"], "viridis"),
        ],
        strict=True,
    ):
        im = ax.imshow(layer, origin="lower", extent=extent, cmap=cmap)
        fig.colorbar(im, ax=ax, shrink=0.8)
        ax.set_title(title)
        overlay(ax)
    ax = axes[1, 0]
    ax.imshow(occ_rgb, origin="lower", extent=extent)
    explored = np.ma.masked_where(layers["explored"] == 0, np.ones(maps.grid.shape))
    ax.imshow(explored, origin="lower", extent=extent, cmap="Blues", alpha=0.35, vmin=0, vmax=1.5)
    ax.set_title("explored mask M_exp over the occupancy map")
    overlay(ax)
    ax = axes[1, 1]
    ax.imshow(occ_rgb, origin="lower", extent=extent)
    ax.set_title("occupancy, trajectory and detections")
    overlay(ax)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.85)
    fig.suptitle(
        f"replay: find {result.target} — {result.frames} frames, {len(result.detections)} detections "
        f"(scorer {result.scorer}, detector {result.detector})",
        fontsize=13,
    )
    return save_figure(fig, path, dpi=100)
