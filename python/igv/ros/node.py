"""The IGV ROS node: the simulator's ``IGVAgent`` loop driven by ROS topics (paper Sec. III-C).

Per synchronised camera frame (RGB + depth + pose [+ the simulator's semantic images]) the node builds an
``Observation``, calls ``agent.act`` and publishes the action as a ``Twist`` (or a sub-goal pose), the status,
the four map layers and the planner markers.

The decisions live in :class:`NodeCore`, which knows nothing of ROS (``on_frame(frame, now) -> Command``,
``on_tick(now) -> Command | None``), so the fault handling is tested without a master:

* camera stops: no frame for ``camera_timeout_s`` -> one zero Twist, status ``waiting``; the next frame
  resumes the search (the interrupted command says nothing about obstacles, so no bump is inferred);
* pose jump: the pose moved more than ``pose_jump_m`` between frames (relocalisation) -> a warning, the
  planner tree is reset (its root rewiring assumes a continuous robot path), no bump is inferred;
* all-NaN depth (a wall inside the sensor's blind zone): a counted, rate-limited warning; the frame still
  goes to the agent, exactly as in ``igv search`` (it adds nothing to the maps and the agent decides from
  what it has; its bump memory covers the unseen wall), so a ROS run reproduces the simulator run;
* a repeated stamp (a lock-step bridge re-publishing a frame the node is still working on) is ignored;
* a backend raising: an error naming the backend, a zero Twist, status ``failed``, and the node stops.

:class:`IgvNode` is the thin rospy layer (subscribers -> synchroniser -> ``NodeCore`` -> publishers);
:func:`run_node` is what ``igv ros run --config CFG`` calls.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from igv.core.motion import Action
from igv.core.observation import CameraConfig
from igv.perception.base import VlmScorer
from igv.planning.agent import IGVAgent
from igv.ros.config import NodeConfig
from igv.ros.control import subgoal_pose, twist_from_action
from igv.ros.convert import observation_from_frame

LOG = logging.getLogger("igv.ros.node")

STATUSES = ("waiting", "searching", "approaching", "found", "failed")


class BackendError(RuntimeError):
    """A perception backend (scorer or detector) failed; the message names it."""


class GuardedScorer(VlmScorer):
    """A VLM scorer whose failures become :class:`BackendError` naming the backend."""

    def __init__(self, scorer, name: str) -> None:
        self.scorer = scorer
        self.name = name

    def scores(self, obs, prompts):
        return self._guarded(self.scorer.scores, obs, prompts)

    def prepare(self, prompts):
        prepare = getattr(self.scorer, "prepare", None)
        if prepare is not None:
            self._guarded(prepare, prompts)

    def _guarded(self, call, *args):
        try:
            return call(*args)
        except Exception as exc:
            raise BackendError(f"scorer backend {self.name!r} failed: {type(exc).__name__}: {exc}") from exc


class GuardedDetector:
    """A detector whose failures become :class:`BackendError`; keeps the last detections for markers."""

    def __init__(self, detector, name: str) -> None:
        self.detector = detector
        self.name = name
        self.last: list = []

    def detect(self, obs, target):
        try:
            self.last = list(self.detector.detect(obs, target))
        except Exception as exc:
            raise BackendError(f"detector backend {self.name!r} failed: {type(exc).__name__}: {exc}") from exc
        return self.last

    def detect_many(self, obs, categories):
        """The survey's detections (``igv.planning.survey``); ``last`` keeps the target's for the markers."""
        from igv.planning.survey import detect_many

        try:
            return detect_many(self.detector, obs, categories)
        except Exception as exc:
            raise BackendError(
                f"detector backend {self.name!r} failed in the survey: {type(exc).__name__}: {exc}"
            ) from exc


@dataclass
class SensorFrame:
    """One synchronised frame, already converted (and rectified) to the agent's camera."""

    rgb: np.ndarray
    depth: np.ndarray
    pose: np.ndarray  # (3,) x, y, yaw in the map frame
    stamp: float
    instance: np.ndarray | None = None
    category: np.ndarray | None = None


@dataclass
class Command:
    """What the node publishes after a frame or a tick."""

    linear: float = 0.0
    angular: float = 0.0
    status: str = "waiting"
    subgoal: np.ndarray | None = None
    action: Action | None = None
    mode: str = ""

    @property
    def is_zero(self) -> bool:
        return self.linear == 0.0 and self.angular == 0.0


@dataclass
class NodeCounters:
    frames: int = 0
    blind_frames: int = 0
    repeated_frames: int = 0
    pose_jumps: int = 0
    camera_timeouts: int = 0
    processing_ms: list[float] = field(default_factory=list)


class RateLimitedWarning:
    """Logs the first occurrence at once, then at most one summary per ``period_s``."""

    def __init__(self, logger: logging.Logger, period_s: float = 5.0) -> None:
        self.logger = logger
        self.period_s = period_s
        self._last = -math.inf
        self._pending = 0

    def __call__(self, now: float, message: str, total: int) -> None:
        self._pending += 1
        if now - self._last >= self.period_s:
            self.logger.warning("%s (%d since the last report, %d in total)", message, self._pending, total)
            self._last, self._pending = now, 0


class NodeCore:
    """The node's decisions, free of ROS. ``build_agent(target, camera) -> IGVAgent`` makes the agent.

    The agent is (re)built when both a target and the camera are known; until then frames are answered
    with a zero command and status ``waiting``.
    """

    def __init__(
        self,
        config: NodeConfig,
        build_agent: Callable[[str, CameraConfig], IGVAgent],
        target: str | None = None,
        camera: CameraConfig | None = None,
        logger=None,
        prior_graph=None,
    ) -> None:
        """``logger``: an optional ``igv.viz.rerun_log.RerunLogger`` that gets every processed frame;
        ``prior_graph``: the scene graph the agents' IGM comes from, for ``config.update_prior`` (default:
        the ``factory.graph`` of ``build_agent``, as ``agent_factory`` makes it)."""
        self.config = config
        self._build_agent = build_agent
        factory = getattr(build_agent, "factory", None)
        self._prior_graph = prior_graph if prior_graph is not None else getattr(factory, "graph", None)
        self._written_agent: IGVAgent | None = None  # the search whose evidence went into update_prior
        self.logger = logger
        self.target: str | None = None
        self.camera: CameraConfig | None = camera
        self.agent: IGVAgent | None = None
        self.status = "waiting"
        self.failed = False
        self.error: str | None = None
        self.finished = False  # the agent called STOP: hold still until a new target
        self.counters = NodeCounters()
        self._last_frame_time: float | None = None
        self._last_pose: np.ndarray | None = None
        self._last_stamp: float | None = None
        self._waiting_for_camera = False
        self._last_command: Command | None = None
        self._last_command_time = -math.inf
        self._blind_warning = RateLimitedWarning(LOG)
        if target is not None:
            self.set_target(target)

    # --- inputs other than frames --------------------------------------------------------------------
    def set_target(self, target: str) -> None:
        """A new target starts a new search (the agent is rebuilt: its maps and goals are per target)."""
        target = target.strip()
        if not target:
            LOG.warning("ignoring an empty target")
            return
        if target == self.target and self.agent is not None:
            return
        self.target = target
        self.finished = False
        self._rebuild()

    def set_camera(self, camera: CameraConfig) -> None:
        """The camera model from CameraInfo; the first one builds the agent, a changed one rebuilds it."""
        if camera == self.camera:
            return
        if self.camera is not None:
            LOG.warning("camera model changed from %s to %s: restarting the search", self.camera, camera)
        self.camera = camera
        self._rebuild()

    def _rebuild(self) -> None:
        if self.target is None or self.camera is None or self.failed:
            return
        LOG.info("building the agent for target %r", self.target)
        try:
            self.agent = self._build_agent(self.target, self.camera)
        except Exception as exc:  # a backend that cannot load is a dead backend too
            self._fail(f"building the agent for {self.target!r} failed: {type(exc).__name__}: {exc}")
            return
        self.agent.reset()
        self._last_pose = None
        self.status = "searching"

    # --- frames ----------------------------------------------------------------------------------------
    def on_frame(self, frame: SensorFrame, now: float) -> Command | None:
        """Processes one synchronised frame; returns the command to publish.

        None while there is no agent yet (no target or no camera model): nothing is commanded, so a
        lock-step bridge keeps waiting (and re-publishing) until the node can decide."""
        self._last_frame_time = now
        if self.failed:
            return self._command(Command(status="failed"), now)
        if self._waiting_for_camera:
            LOG.info("camera frames are back: resuming the search")
            self._waiting_for_camera = False
            self._forget_last_action()
        if self.agent is None:
            self.status = "waiting"
            return None
        if self.finished:  # STOP was called: hold still (the bridge steps STOP on "found")
            return self._command(Command(status="found"), now)
        self.status = "searching" if self.status == "waiting" else self.status
        self.counters.frames += 1
        self._check_pose_jump(frame.pose)
        if self._last_stamp is not None and frame.stamp <= self._last_stamp:
            self.counters.repeated_frames += 1
            return None
        self._last_stamp = frame.stamp
        if not np.isfinite(frame.depth).any():
            self._count_blind_frame(now)
        start = time.perf_counter()
        try:
            obs = observation_from_frame(
                frame.rgb,
                frame.depth,
                frame.pose,
                self.camera,
                frame.instance,
                frame.category,
                step=self.agent.steps,
            )
            action = self.agent.act(obs)
            if self.logger is not None:
                self.logger.log_step(self.agent.steps - 1, obs, self.agent, action)
        except BackendError as exc:
            self._fail(str(exc))
            return self._command(Command(status="failed"), now)
        except Exception as exc:
            self._fail(f"agent step failed: {type(exc).__name__}: {exc}")
            return self._command(Command(status="failed"), now)
        self.counters.processing_ms.append((time.perf_counter() - start) * 1e3)
        mode = self.agent.trace.modes[-1]
        return self._command(self._command_for(action, mode, frame.pose), now)

    def _command_for(self, action: Action, mode: str, pose: np.ndarray) -> Command:
        cfg = self.config
        if action.stop:
            self.finished = True
            self.status = "found"
            self.write_updated_prior()
        else:
            self.status = "approaching" if mode == "goal" else "searching"
        linear, angular = twist_from_action(action, cfg.control_period_s, cfg.max_linear, cfg.max_angular)
        subgoal = None
        if cfg.output == "subgoal":
            subgoal = subgoal_pose(self.agent, pose, action, mode)
            # A navigation stack executes the motion, so "commanded forward but did not move" is no bump.
            self._forget_last_action()
        return Command(linear, angular, self.status, subgoal, action, mode)

    def _check_pose_jump(self, pose: np.ndarray) -> None:
        previous, self._last_pose = self._last_pose, np.asarray(pose, dtype=np.float64).copy()
        if previous is None:
            return
        jump = float(np.linalg.norm(self._last_pose[:2] - previous[:2]))
        if jump > self.config.pose_jump_m:
            self.counters.pose_jumps += 1
            LOG.warning(
                "pose jumped %.2f m between frames (> pose_jump_m %.2f): resetting the planner tree",
                jump,
                self.config.pose_jump_m,
            )
            self.agent.policy.reset()
            self._forget_last_action()

    def _count_blind_frame(self, now: float) -> None:
        """A depth frame without a single return (NaN/0/inf everywhere): worth a warning, not a stop."""
        self.counters.blind_frames += 1
        self._blind_warning(
            now,
            "depth frame has no valid return (all NaN/0/inf): nothing is added to the maps",
            self.counters.blind_frames,
        )

    def _forget_last_action(self) -> None:
        """The agent infers a bump from (last pose, last action) and this frame's pose; after an
        interruption or a relocalisation that pair says nothing about obstacles."""
        if self.agent is not None:
            self.agent.forget_last_action()

    # --- time ------------------------------------------------------------------------------------------
    def on_tick(self, now: float) -> Command | None:
        """Time-driven decisions between frames: camera timeout, command expiry; None = publish nothing."""
        if self.failed or self._last_frame_time is None:
            return None
        if not self._waiting_for_camera and now - self._last_frame_time > self.config.camera_timeout_s:
            self._waiting_for_camera = True
            self.counters.camera_timeouts += 1
            LOG.warning(
                "no camera frame for %.2f s (camera_timeout_s %.2f): stopping the robot",
                now - self._last_frame_time,
                self.config.camera_timeout_s,
            )
            if not self.finished:
                self.status = "waiting"
            return self._command(Command(status=self.status), now)
        last = self._last_command
        if (
            self.config.expire_commands
            and last is not None
            and not last.is_zero
            and now - self._last_command_time > self.config.control_period_s
        ):
            return self._command(Command(status=self.status), now)
        return None

    def _command(self, command: Command, now: float) -> Command:
        self._last_command, self._last_command_time = command, now
        return command

    def _fail(self, message: str) -> None:
        LOG.error("%s; stopping the robot and the node", message)
        self.failed = True
        self.error = message
        self.status = "failed"

    @property
    def done(self) -> bool:
        """The node should stop spinning: failed, or the frame budget ``max_steps`` is spent."""
        budget = self.config.max_steps
        return self.failed or (budget is not None and self.counters.frames >= budget)

    def write_updated_prior(self) -> Path | None:
        """With ``config.update_prior``: the prior updated by this search's evidence (time: seconds since the
        epoch), written there once per search (at the goal or on shutdown). Successive searches of one
        node run accumulate in the file; the agents keep the prior they were built from. A failure is
        logged, never raised: the robot must not stop over a file."""
        path = self.config.update_prior
        agent = self.agent
        if path is None or agent is None or agent is self._written_agent or agent.steps == 0:
            return None
        if self._prior_graph is None:
            LOG.warning("update_prior: no prior scene graph known to the node; nothing written")
            return None
        try:
            from igv.scene_graph.update import evidence_from_agent, update_graph

            evidence = evidence_from_agent(agent, time=time.time(), source=f"igv-node:{self.target}")
            updated = update_graph(self._prior_graph, evidence)
            updated.save(path)
        except Exception as exc:
            LOG.error("update_prior: writing %s failed: %s: %s", path, type(exc).__name__, exc)
            return None
        self._prior_graph, self._written_agent = updated, agent
        LOG.info("wrote the updated prior %s (evidence %s)", path, evidence.evidence_id)
        return Path(path)

    @property
    def detections(self) -> list:
        detector = getattr(self.agent, "detector", None)
        return list(getattr(detector, "last", []))


# --- building the agent from the config -------------------------------------------------------------------
def agent_factory(config: NodeConfig, embedder=None):
    """The node's agent builder: ``factory(target, camera) -> IGVAgent`` with guarded backends."""
    from igv.runs.robot import robot_agent_factory

    factory = robot_agent_factory(
        config, config.prior, config.sim, config.target, config.map_bounds, embedder=embedder
    )
    # A node that writes the updated prior surveys the anchor vocabulary (perception.survey, auto).
    factory.updates_prior = config.update_prior is not None
    names = config.perception.scorer.kind, config.perception.detector.kind

    def build(target: str, camera: CameraConfig) -> IGVAgent:
        def guard(scorer, detector):
            return GuardedScorer(scorer, names[0]), GuardedDetector(detector, names[1])

        return factory(target, camera, wrap=guard)

    build.factory = factory  # the loaded prior, embedder and grid, for tests and tools
    return build


def base_camera(config: NodeConfig) -> CameraConfig:
    """The camera model before (or without) CameraInfo: the config's camera block."""
    c = config.camera
    return CameraConfig(
        width=c.width,
        height=c.height,
        hfov_deg=c.hfov_deg,
        mount_height=c.mount_height,
        min_depth=c.min_depth,
        max_depth=c.max_depth,
    )


# --- the rospy layer ------------------------------------------------------------------------------------
class _ToRosout(logging.Handler):
    """Re-emits ``igv.ros`` log records through rospy's ``rosout`` logger: console, /rosout and log file."""

    def emit(self, record: logging.LogRecord) -> None:
        logging.getLogger("rosout").handle(record)


def _route_logs_to_rosout() -> None:
    logger = logging.getLogger("igv.ros")
    if not any(isinstance(h, _ToRosout) for h in logger.handlers):
        logger.addHandler(_ToRosout())
        logger.setLevel(logging.INFO)


class IgvNode:
    """Subscribers -> :class:`FrameSynchronizer` -> :class:`NodeCore` -> publishers.

    ``init_node=False`` when the process already called ``rospy.init_node`` (tests that host a robot
    and the node in one process)."""

    def __init__(self, config: NodeConfig, core: NodeCore, name: str = "igv_node", init_node: bool = True):
        from igv.ros.system import ensure_ros_modules

        (self.rospy,) = ensure_ros_modules(["rospy"])
        from geometry_msgs.msg import Point, PoseStamped, Twist
        from nav_msgs.msg import OccupancyGrid, Odometry
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import ColorRGBA, String
        from visualization_msgs.msg import Marker, MarkerArray

        from igv.ros.sync import FrameSynchronizer

        rospy = self.rospy
        self.msg = {
            "Twist": Twist,
            "PoseStamped": PoseStamped,
            "OccupancyGrid": OccupancyGrid,
            "String": String,
            "Marker": Marker,
            "MarkerArray": MarkerArray,
            "Point": Point,
            "ColorRGBA": ColorRGBA,
        }
        self.config, self.core = config, core
        if init_node:
            rospy.init_node(name, anonymous=False, disable_signals=False)
        _route_logs_to_rosout()
        t = config.topics
        streams = ["rgb", "depth", "pose"] + (["instance", "category"] if config.needs_semantics else [])
        self.sync = FrameSynchronizer(streams, config.sync_tolerance_s, config.sync_max_age_s)
        self._pending = None
        self._pending_target: str | None = None
        self._pending_camera: CameraConfig | None = None
        self._lock = threading.Lock()
        self._rectifier = None
        self._last_map_time = -math.inf
        self._last_marker_time = -math.inf
        self._last_status: str | None = None
        # Synchronous (queue_size=None): publish() writes to the socket before it returns. With a queue the
        # zero Twist of stop_robot, published as the node shuts down, could be dropped with its writer
        # thread on a loaded machine, leaving the robot's last command in force.
        self.cmd_pub = rospy.Publisher(t.cmd_vel, Twist, queue_size=None)
        self.subgoal_pub = rospy.Publisher(t.subgoal, PoseStamped, queue_size=1, latch=True)
        self.status_pub = rospy.Publisher(t.status, String, queue_size=10, latch=True)
        self.marker_pub = rospy.Publisher(t.markers, MarkerArray, queue_size=1)
        self.map_pubs = {
            layer: rospy.Publisher(getattr(t, f"map_{layer}"), OccupancyGrid, queue_size=1, latch=True)
            for layer in ("occupancy", "explored", "igm", "vlm")
        }
        self._tf = None
        if config.pose.source == "tf":
            (tf2_ros,) = ensure_ros_modules(["tf2_ros"])
            self._tf_buffer = tf2_ros.Buffer()
            self._tf = tf2_ros.TransformListener(self._tf_buffer)
        self._subs = [
            rospy.Subscriber(t.rgb, Image, self._on_image, callback_args="rgb", queue_size=5),
            rospy.Subscriber(t.depth, Image, self._on_image, callback_args="depth", queue_size=5),
            rospy.Subscriber(t.target, String, self._on_target, queue_size=1),
        ]
        if config.pose.source == "odometry":
            self._subs.append(rospy.Subscriber(t.odom, Odometry, self._on_odometry, queue_size=50))
        if config.needs_semantics:
            for stream in ("instance", "category"):
                topic = getattr(t, stream)
                self._subs.append(
                    rospy.Subscriber(topic, Image, self._on_image, callback_args=stream, queue_size=5)
                )
        if t.camera_info is not None:
            self._subs.append(rospy.Subscriber(t.camera_info, CameraInfo, self._on_camera_info, queue_size=1))
        else:
            self.core.set_camera(base_camera(config))
        rospy.on_shutdown(self.stop_robot)
        self._publish_status(force=True)

    # --- callbacks (rospy threads) ---------------------------------------------------------------------
    def _on_image(self, msg, stream: str) -> None:
        from igv.ros.convert import image_to_numpy

        try:
            image = image_to_numpy(msg)
        except ValueError as exc:
            LOG.error("dropping a %s image: %s", stream, exc)
            return
        stamp = msg.header.stamp.to_sec()
        self._offer(self.sync.push(stream, stamp, image))
        if stream == "rgb" and self._tf is not None:
            self._offer(self.sync.push("pose", stamp, self._tf_pose(msg.header.stamp)))

    def _tf_pose(self, stamp):
        from igv.ros.convert import pose_from_transform

        p = self.config.pose
        try:
            transform = self._tf_buffer.lookup_transform(
                p.map_frame, p.camera_frame, stamp, self.rospy.Duration(p.tf_timeout_s)
            )
        except Exception as exc:  # tf2 raises LookupException / ExtrapolationException / ...
            LOG.warning("no TF %s -> %s at the image stamp: %s", p.map_frame, p.camera_frame, exc)
            return None
        return pose_from_transform(transform)

    def _on_odometry(self, msg) -> None:
        from igv.ros.convert import pose_from_odometry

        try:
            pose = pose_from_odometry(msg)
        except ValueError as exc:
            LOG.error("dropping an odometry message: %s", exc)
            return
        self._offer(self.sync.push("pose", msg.header.stamp.to_sec(), pose))

    def _on_target(self, msg) -> None:
        with self._lock:
            self._pending_target = msg.data

    def _on_camera_info(self, msg) -> None:
        """K (and the processing size) define the agent's camera; frames are rectified to it."""
        from igv.ros.convert import PinholeRectifier, intrinsics_from_info

        try:
            intrinsics = intrinsics_from_info(msg)
        except ValueError as exc:
            LOG.error("ignoring a CameraInfo: %s", exc)
            return
        with self._lock:
            if self._rectifier is not None and self._rectifier.intrinsics == intrinsics:
                return  # CameraInfo comes with every frame; only a change matters
            c = self.config.camera
            size = (c.process_width, c.process_height) if c.process_width is not None else None
            self._rectifier = PinholeRectifier.from_info(msg, base_camera(self.config), size)
            if not self._rectifier.identity:
                LOG.info(
                    "rectifying %dx%d frames to the project's pinhole %s",
                    msg.width,
                    msg.height,
                    self._rectifier.config,
                )
            self._pending_camera = self._rectifier.config

    def _offer(self, frame) -> None:
        if frame is None:
            return
        with self._lock:
            self._pending = frame  # the newest complete frame wins: a slow step never works on a backlog

    # --- main loop --------------------------------------------------------------------------------------
    def spin(self, period_s: float = 0.005) -> None:
        """Processes frames until shutdown, failure or the frame budget (``max_steps``)."""
        rospy = self.rospy
        while not rospy.is_shutdown() and not self.core.done:
            self._apply_pending_inputs()
            self._publish_status()  # e.g. "searching" once the agent is built
            with self._lock:
                frame, self._pending = self._pending, None
            now = rospy.get_time()
            command = self._process(frame, now) if frame is not None else self.core.on_tick(now)
            if command is not None:
                self._publish(command, now)
            if frame is None:
                time.sleep(period_s)
        if self.core.failed:
            self.stop_robot()

    def _apply_pending_inputs(self) -> None:
        with self._lock:
            target, camera = self._pending_target, self._pending_camera
            self._pending_target = self._pending_camera = None
        if camera is not None:
            self.core.set_camera(camera)
        if target is not None:
            self.core.set_target(target)
        elif self.core.target is None and self.config.target is not None:
            self.core.set_target(self.config.target)

    def _process(self, synced, now: float) -> Command | None:
        pose = synced["pose"]
        if pose is None:
            return None
        rectify = self._rectifier.apply if self._rectifier is not None else (lambda image, fill=None: image)
        camera = self.core.camera
        rgb, depth = rectify(synced["rgb"]), rectify(synced["depth"])
        if camera is not None and rgb.shape[:2] != (camera.height, camera.width):
            LOG.error(
                "frame is %dx%d but the camera model is %dx%d: dropped (set topics.camera_info or "
                "camera.width/height)",
                rgb.shape[1],
                rgb.shape[0],
                camera.width,
                camera.height,
            )
            return None
        frame = SensorFrame(
            rgb=rgb,
            depth=depth,
            pose=pose,
            stamp=synced.stamp,
            instance=rectify(synced.items["instance"]) if "instance" in synced.items else None,
            category=rectify(synced.items["category"]) if "category" in synced.items else None,
        )
        command = self.core.on_frame(frame, now)
        self._publish_layers(now)
        if command is None:
            self._publish_status()
        return command

    # --- publishing ---------------------------------------------------------------------------------------
    def _publish(self, command: Command, now: float) -> None:
        if self.config.output == "twist" or command.subgoal is None:
            twist = self.msg["Twist"]()
            twist.linear.x, twist.angular.z = command.linear, command.angular
            self.cmd_pub.publish(twist)
        if command.subgoal is not None:
            from igv.ros.publish import fill_pose_stamped

            msg = fill_pose_stamped(
                self.msg["PoseStamped"](), command.subgoal, self.config.pose.map_frame, self.rospy.Time.now()
            )
            self.subgoal_pub.publish(msg)
        self._publish_status(force=True)

    def _publish_status(self, force: bool = False) -> None:
        status = self.core.status
        if force or status != self._last_status:
            self.status_pub.publish(self.msg["String"](data=status))
            self._last_status = status

    def _publish_layers(self, now: float) -> None:
        from igv.ros.publish import fill_marker_array, fill_occupancy_grid, layer_values, marker_specs

        agent = self.core.agent
        if agent is None:
            return
        stamp, frame_id = self.rospy.Time.now(), self.config.pose.map_frame
        if now - self._last_map_time >= self.config.map_period_s:
            self._last_map_time = now
            for layer, pub in self.map_pubs.items():
                msg = self.msg["OccupancyGrid"]()
                pub.publish(
                    fill_occupancy_grid(
                        msg, agent.maps.grid, layer_values(agent.maps, layer), frame_id, stamp
                    )
                )
        if now - self._last_marker_time >= self.config.marker_period_s:
            self._last_marker_time = now
            m = self.msg
            specs = marker_specs(agent, self.core.detections)
            self.marker_pub.publish(
                fill_marker_array(
                    m["MarkerArray"](), m["Marker"], m["Point"], m["ColorRGBA"], specs, frame_id, stamp
                )
            )

    def stop_robot(self) -> None:
        """Publishes a zero Twist (also run by rospy on shutdown)."""
        self.cmd_pub.publish(self.msg["Twist"]())
        self._publish_status(force=True)


def run_node(config: NodeConfig) -> int:
    """``igv ros run``: builds the agent factory and the node, spins until shutdown; 0 ok, 1 failed.

    Requires ROS_MASTER_URI to name a running master."""
    from igv.ros.system import ensure_rospy

    rospy = ensure_rospy()
    factory = agent_factory(config)
    camera = None if config.topics.camera_info is not None else base_camera(config)
    logger = None
    if config.rerun is not None:
        from igv.viz.rerun_log import RerunLogger

        logger = RerunLogger(config.rerun, application_id="igv-ros")
    core = NodeCore(config, factory, target=None, camera=camera, logger=logger)
    node = IgvNode(config, core)
    t = config.topics
    LOG.info(  # what the node waits for: nothing happens until these topics publish
        "waiting for %sframes on %s and %s%s",
        f"the camera model on {t.camera_info}, " if t.camera_info is not None else "",
        t.rgb,
        t.depth,
        "" if config.target is not None else f" and a target on {t.target}",
    )
    if config.target is not None:
        core.set_target(config.target)
    try:
        node.spin()
    finally:
        core.write_updated_prior()  # on shutdown too (no-op when written at the goal or not configured)
        if logger is not None:
            logger.close()
    latency = core.counters.processing_ms
    if latency:
        LOG.info(
            "processed %d frames: agent step p50 %.1f ms, p90 %.1f ms, max %.1f ms",
            len(latency),
            np.percentile(latency, 50),
            np.percentile(latency, 90),
            max(latency),
        )
    if core.failed:
        rospy.signal_shutdown(core.error or "failed")
        return 1
    rospy.signal_shutdown("done")
    return 0


__all__ = [
    "agent_factory",
    "BackendError",
    "Command",
    "IgvNode",
    "NodeCore",
    "SensorFrame",
    "base_camera",
    "run_node",
]
