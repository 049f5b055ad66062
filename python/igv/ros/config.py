"""The IGV node's configuration (``igv ros run --config CFG``): a pydantic model loaded from YAML.

Every section forbids unknown keys: a misspelt key in a robot's config is an error naming the key and the
file, not a silently ignored setting. A minimal config names the target (or a target topic), the prior
scene graph and the backends; everything else has the defaults of the contract (``docs/robot.md``)::

    target: vase
    prior: /data/home_prior.json          # scene-graph JSON of time T (igv scene-graph build)
    backends:
      scorer: {kind: blip2, weights: /models/blip2-itm-vit-g}
      detector: {kind: grounded_sam, grounding_weights: /models/gdino-tiny, sam_weights: /models/mobilesam}

The simulated backends (``scorer: caption|oracle``, ``detector: sim``) read the simulator's semantic
camera and world: they are privileged stand-ins for the real models, usable only with the ``sim:`` block
(the same ``make_setup`` call the sim bridge makes, so both see the same world at time t).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from igv.planning.agent import AgentConfig
from igv.ros import topics
from igv.sim.env import MAX_FORWARD, MAX_TURN


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TopicConfig(topics.SensorTopics):
    """Topic names (defaults: `igv.ros.topics`, the table in docs/robot.md)."""

    camera_info: str | None = Field(
        topics.CAMERA_INFO, description="null: use the camera block's hfov_deg instead of K"
    )
    subgoal: str = topics.SUBGOAL
    map_occupancy: str = topics.MAP_OCCUPANCY
    map_explored: str = topics.MAP_EXPLORED
    map_igm: str = topics.MAP_IGM
    map_vlm: str = topics.MAP_VLM
    markers: str = topics.MARKERS
    status: str = topics.STATUS


class PoseConfig(_Strict):
    """Where the robot pose comes from: ``nav_msgs/Odometry`` or a TF lookup map -> camera frame."""

    source: Literal["odometry", "tf"] = "odometry"
    map_frame: str = "map"
    base_frame: str = "base_link"
    camera_frame: str = Field(
        "camera_link", description="a body-style frame (x forward, z up) above the robot centre, for tf"
    )
    tf_timeout_s: float = Field(0.1, ge=0)


class CameraBlock(_Strict):
    """What CameraInfo does not say: mount height and usable depth range; the HFOV without CameraInfo;
    an optional processing size (frames are resampled to it, e.g. 640x480 -> 160x120 for mapping)."""

    hfov_deg: float = Field(79.0, gt=0, lt=180)
    width: int = Field(160, gt=0, description="frame width when there is no CameraInfo")
    height: int = Field(120, gt=0)
    mount_height: float = Field(0.88, gt=0)
    min_depth: float = Field(0.5, ge=0)
    max_depth: float = Field(5.0, gt=0)
    process_width: int | None = Field(None, gt=0)
    process_height: int | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _paired_size(self) -> CameraBlock:
        if (self.process_width is None) != (self.process_height is None):
            raise ValueError("process_width and process_height must be given together")
        return self


class ScorerConfig(_Strict):
    """The VLM scorer of eq. 6: ``blip2`` (local weights) or the simulator's ``caption`` / ``oracle``."""

    kind: Literal["caption", "oracle", "blip2"] = "caption"
    weights: Path | None = Field(None, description="BLIP-2 directory written by save_pretrained")
    mode: Literal["itc", "itm"] = "itc"
    device: str = "auto"

    @model_validator(mode="after")
    def _weights(self) -> ScorerConfig:
        if self.kind == "blip2" and self.weights is None:
            raise ValueError("scorer kind 'blip2' needs weights: a local BLIP-2 directory")
        return self


class DetectorConfig(_Strict):
    """The target detector: ``grounded_sam`` (local GroundingDINO + SAM weights) or the simulated ``sim``."""

    kind: Literal["sim", "grounded_sam"] = "sim"
    grounding_weights: Path | None = None
    sam_weights: Path | None = None
    box_threshold: float = Field(0.35, ge=0, le=1)
    text_threshold: float = Field(0.25, ge=0, le=1)
    device: str = "auto"

    @model_validator(mode="after")
    def _weights(self) -> DetectorConfig:
        if self.kind == "grounded_sam" and (self.grounding_weights is None or self.sam_weights is None):
            raise ValueError(
                "detector kind 'grounded_sam' needs grounding_weights and sam_weights (local dirs)"
            )
        return self


class EmbedderConfig(_Strict):
    """The text embedder of the IGM (eq. 1) and the prompts: the bundled MiniLM or Numberbatch."""

    kind: Literal["minilm", "numberbatch"] = "minilm"
    model_dir: Path | None = None
    numberbatch_path: Path | None = None


class BackendConfig(_Strict):
    scorer: ScorerConfig = ScorerConfig()
    detector: DetectorConfig = DetectorConfig()
    embedder: EmbedderConfig = EmbedderConfig()

    @property
    def simulated(self) -> bool:
        """True when a backend reads the simulator's world / semantic camera (privileged stand-ins)."""
        return self.scorer.kind in ("caption", "oracle") or self.detector.kind == "sim"


class SimConfig(_Strict):
    """The world the simulated backends read: ``make_setup(houses, index, target, relocation, seed)``."""

    houses: str | None = Field(None, description="ProcTHOR houses file; null = the bundled houses")
    index: int = Field(0, ge=0)
    target: str | None = Field(None, description="null: the node's target")
    relocation: float = Field(1.0, ge=0, le=1)
    seed: int = 0


class NodeConfig(_Strict):
    """Everything ``igv ros run`` needs (see the module docstring for a minimal file)."""

    topics: TopicConfig = TopicConfig()
    pose: PoseConfig = PoseConfig()
    camera: CameraBlock = CameraBlock()
    output: Literal["twist", "subgoal"] = "twist"
    control_period_s: float = Field(0.5, gt=0, description="dt: one Action = one Twist held for dt")
    max_linear: float = Field(MAX_FORWARD / 0.5, gt=0, description="m/s")
    max_angular: float = Field(MAX_TURN / 0.5, gt=0, description="rad/s")
    expire_commands: bool = Field(
        False,
        description="publish a zero Twist once control_period_s after the last command when no newer one "
        "came (for bases without a cmd_vel watchdog; keep off with the lock-step sim bridge)",
    )
    camera_timeout_s: float = Field(2.0, gt=0, description="no frame this long -> zero velocity, 'waiting'")
    pose_jump_m: float = Field(0.75, gt=0, description="a larger pose change between frames resets the tree")
    sync_tolerance_s: float = Field(0.05, ge=0)
    sync_max_age_s: float = Field(1.0, gt=0)
    map_period_s: float = Field(1.0, ge=0, description="min seconds between OccupancyGrid publications")
    marker_period_s: float = Field(0.5, ge=0)
    target: str | None = Field(None, description="target category; null: wait for topics.target")
    prior: Path | None = Field(
        None, description="scene-graph JSON of time T (built there from sim: if absent)"
    )
    map_bounds: tuple[float, float, float, float] | None = Field(
        None, description="x_min, y_min, x_max, y_max (m); null: the scene graph's extent + agent.map_margin"
    )
    backends: BackendConfig = BackendConfig()
    sim: SimConfig | None = None
    agent: AgentConfig = AgentConfig()
    max_steps: int | None = Field(None, gt=0, description="stop spinning after this many frames")
    rerun: Path | None = Field(
        None, description="log every processed frame to this rerun recording (.rrd; igv.viz.rerun_log)"
    )

    @model_validator(mode="after")
    def _consistent(self) -> NodeConfig:
        if self.backends.simulated and self.sim is None:
            raise ValueError(
                "the simulated backends (scorer caption/oracle, detector sim) need a sim: block "
                "(they read the simulated world); use blip2 / grounded_sam on a real robot"
            )
        if self.prior is None and self.sim is None:
            raise ValueError("prior (a scene-graph JSON path) is required without a sim: block")
        if self.map_bounds is not None:
            x0, y0, x1, y1 = self.map_bounds
            if not (all(math.isfinite(v) for v in self.map_bounds) and x1 > x0 and y1 > y0):
                raise ValueError(
                    f"map_bounds must be finite with x_max > x_min, y_max > y_min, got {self.map_bounds}"
                )
        if self.sync_max_age_s <= self.sync_tolerance_s:
            raise ValueError("sync_max_age_s must exceed sync_tolerance_s")
        if self.camera.min_depth >= self.camera.max_depth:
            raise ValueError("camera.min_depth must be below camera.max_depth")
        return self

    @property
    def sim_target(self) -> str | None:
        return (self.sim.target if self.sim is not None else None) or self.target

    @property
    def needs_semantics(self) -> bool:
        """Whether the node subscribes to the simulator's semantic images."""
        return self.backends.simulated


class ConfigError(ValueError):
    """A node config file that cannot be used: names the file and the offending key."""


def _location(loc: tuple) -> str:
    return ".".join(str(p) for p in loc) or "<root>"


def load_node_config(path: str | Path) -> NodeConfig:
    """Reads and validates a YAML node config; relative paths in it resolve against the file's folder."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except OSError as exc:
        raise ConfigError(f"cannot read node config {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"node config {path} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"node config {path} must be a mapping of keys, got {type(data).__name__}")
    try:
        config = NodeConfig.model_validate(data)
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            where = _location(err["loc"])
            if err["type"] == "extra_forbidden":
                problems.append(f"unknown key {where!r}")
            else:
                problems.append(f"{where}: {err['msg']}")
        raise ConfigError(f"node config {path}: " + "; ".join(problems)) from exc
    return _resolve_paths(config, path.parent)


def _resolve_paths(config: NodeConfig, folder: Path) -> NodeConfig:
    """Relative prior / weight paths are relative to the config file, as a user reading it expects."""

    def resolve(p: Path | None) -> Path | None:
        return p if p is None or p.is_absolute() else (folder / p).resolve()

    scorer, detector = config.backends.scorer, config.backends.detector
    embedder = config.backends.embedder
    backends = config.backends.model_copy(
        update={
            "embedder": embedder.model_copy(
                update={
                    "model_dir": resolve(embedder.model_dir),
                    "numberbatch_path": resolve(embedder.numberbatch_path),
                }
            ),
            "scorer": scorer.model_copy(update={"weights": resolve(scorer.weights)}),
            "detector": detector.model_copy(
                update={
                    "grounding_weights": resolve(detector.grounding_weights),
                    "sam_weights": resolve(detector.sam_weights),
                }
            ),
        }
    )
    return config.model_copy(
        update={"prior": resolve(config.prior), "rerun": resolve(config.rerun), "backends": backends}
    )
