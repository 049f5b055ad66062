"""The IGV node's configuration (``igv ros run --config CFG``): a pydantic model loaded from YAML.

Every section forbids unknown keys: a misspelt key in a robot's config is an error naming the key and the
file, not a silently ignored setting. A minimal config names the target (or a target topic), the prior
scene graph and the backends; everything else has the defaults of the contract (``docs/robot.md``)::

    target: vase
    prior: /data/home_prior.json          # scene-graph JSON of time T (igv prior build)
    prior_transform: [0.0, 0.0, 0.0]      # optional: x, y, yaw from the prior's map into this one
    perception:
      scorer: {kind: blip2, weights: /models/blip2-itm-vit-g}
      detector: {kind: grounded-sam, grounding_weights: /models/gdino-tiny, sam_weights: /models/mobilesam}

The node config is a run config (``igv.config.RunConfig``: ``agent``, ``maps``, ``planner``,
``perception``) plus the node's own keys, so one file can serve ``igv search --config`` and the robot.

The simulated backends (``scorer: caption|oracle``, ``detector: sim``) read the simulator's semantic
camera and world: they are privileged stand-ins for the real models, usable only with the ``sim:`` block
(the same ``make_setup`` call the sim bridge makes, so both see the same world at time t).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError, model_validator

from igv.config import (
    ConfigError,
    RunConfig,
    SimConfig,
    StrictModel,
    describe_validation_error,
    read_yaml_mapping,
    resolve_relative_paths,
)
from igv.core.motion import MAX_FORWARD, MAX_TURN
from igv.ros import topics

__all__ = ["ConfigError", "NodeConfig", "load_node_config"]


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


class PoseConfig(StrictModel):
    """Where the robot pose comes from: ``nav_msgs/Odometry`` or a TF lookup map -> camera frame."""

    source: Literal["odometry", "tf"] = "odometry"
    map_frame: str = "map"
    base_frame: str = "base_link"
    camera_frame: str = Field(
        "camera_link", description="a body-style frame (x forward, z up) above the robot centre, for tf"
    )
    tf_timeout_s: float = Field(0.1, ge=0)


class CameraBlock(StrictModel):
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


class NodeConfig(RunConfig):
    """Everything ``igv ros run`` needs: the run config (agent, maps, planner, perception) and the
    node's own settings (see the module docstring for a minimal file)."""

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
    prior_transform: tuple[float, float, float] | None = Field(
        None,
        description="x, y, yaw (m, m, rad) from the prior's map frame into this map (docs/robot.md); "
        "null: the prior was built in this map",
    )
    update_prior: Path | None = Field(
        None,
        description="write the prior updated by each search's evidence here (scene-graph JSON, "
        "docs/lifelong.md) when the goal is reached and on shutdown; null: the prior is never changed",
    )
    map_bounds: tuple[float, float, float, float] | None = Field(
        None, description="x_min, y_min, x_max, y_max (m); null: the scene graph's extent + maps.map_margin"
    )
    sim: SimConfig | None = None
    max_steps: int | None = Field(None, gt=0, description="stop spinning after this many frames")
    rerun: Path | None = Field(
        None, description="log every processed frame to this rerun recording (.rrd; igv.viz.rerun_log)"
    )

    @model_validator(mode="after")
    def _consistent(self) -> NodeConfig:
        if self.perception.simulated and self.sim is None:
            raise ValueError(
                "the simulated backends (scorer caption/oracle, detector sim) need a sim: block "
                "(they read the simulated world); use blip2 / grounded-sam on a real robot"
            )
        if self.prior is None and self.sim is None:
            raise ValueError("prior (a scene-graph JSON path) is required without a sim: block")
        if self.update_prior is not None and self.prior is not None and self.update_prior == self.prior:
            raise ValueError("update_prior must not be the prior file: the prior of time T is kept")
        if self.prior_transform is not None and not all(math.isfinite(v) for v in self.prior_transform):
            raise ValueError(f"prior_transform must be finite (x, y, yaw), got {self.prior_transform}")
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
        return self.perception.simulated


def load_node_config(path: str | Path) -> NodeConfig:
    """Reads and validates a YAML node config; relative paths in it resolve against the file's folder."""
    path = Path(path)
    data = resolve_relative_paths(read_yaml_mapping(path, "node config"), path.parent)
    for key in ("prior", "rerun", "update_prior"):
        value = data.get(key)
        if isinstance(value, str) and not Path(value).is_absolute():
            data[key] = str((path.parent / value).resolve())
    try:
        return NodeConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(exc, f"node config {path}")) from exc
