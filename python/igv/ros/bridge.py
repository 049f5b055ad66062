"""``igv ros sim-bridge``: the simulator as a ROS robot, so the whole ROS loop runs headless.

The bridge owns one ``ObjectNavEnv`` episode and runs it lock-step with the IGV node (issue 8 contract):
publish one frame (RGB ``rgb8``, depth ``32FC1`` metres or ``16UC1`` millimetres, CameraInfo, the
simulator-only semantic images ``32SC1``, Odometry and TF, all with one ``header.stamp``), wait for the
next ``cmd_vel``, turn it back into one ``Action`` with the same control period ``dt`` the node used
(``forward = linear.x * dt``, ``turn = angular.z * dt``), step the environment, publish the next frame.
Status ``found`` on ``/igv/status`` steps STOP. When the episode ends the metrics go to
``/igv/episode_result`` (a latched JSON ``std_msgs/String``) and, optionally, a JSON file.

Lock-step makes a ROS run deterministic: the node sees exactly the frames ``igv search`` would feed
the agent, in the same order, and the environment executes exactly the agent's actions. Everything
that does not need a master (twist <-> action, image encoding, the episode bookkeeping; the intrinsics
come from ``igv.ros.messages.camera_info_fields``) is plain Python below :class:`SimBridge` and is tested
without ROS.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from igv.core.motion import STOP, Action
from igv.core.observation import Observation
from igv.ros import topics
from igv.ros.control import action_from_twist
from igv.ros.messages import FRAME_BASE, FRAME_CAMERA, FRAME_MAP, camera_info_fields

DepthEncoding = Literal["32FC1", "16UC1"]


class BridgeTopics(topics.SensorTopics):
    """Topic names of the bridge (the node config names the same ones)."""

    status: str = topics.STATUS
    result: str = topics.EPISODE_RESULT


class BridgeFrames(BaseModel):
    model_config = ConfigDict(extra="forbid")

    map: str = FRAME_MAP
    base: str = FRAME_BASE
    camera: str = FRAME_CAMERA


class BridgeConfig(BaseModel):
    """One simulated episode served over ROS (the same arguments as ``make_setup``) and the protocol."""

    model_config = ConfigDict(extra="forbid")

    houses: str | None = Field(None, description="ProcTHOR houses (.jsonl[.gz]); None = the bundled sample")
    index: int = Field(0, ge=0)
    target: str = "Vase"
    relocation: float = Field(1.0, ge=0, le=1)
    seed: int = 0
    max_steps: int = Field(500, ge=1)
    control_period_s: float = Field(0.5, gt=0, description="dt of the contract: must equal the node's")
    depth_encoding: DepthEncoding = "32FC1"
    cmd_timeout_s: float = Field(5.0, gt=0, description="re-publish the current frame after this long")
    step_timeout_s: float = Field(300.0, gt=0, description="give up when no cmd_vel comes for this long")
    connect_timeout_s: float = Field(120.0, gt=0, description="wait this long for the node to subscribe")
    found_grace_s: float = Field(
        0.5, ge=0, description="after a zero Twist, wait this long for status 'found' (separate topics)"
    )
    linger_s: float = Field(1.0, ge=0, description="keep the latched result up this long before exiting")
    result: Path | None = None
    topics: BridgeTopics = BridgeTopics()
    frames: BridgeFrames = BridgeFrames()


# --- ROS-free pieces (tested without a master) --------------------------------------------------------


def _ulp_steps(value: float, count: int) -> list[float]:
    """``value`` and its neighbours up to ``count`` ulps away, nearest first."""
    out, up, down = [value], value, value
    for _ in range(count):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        out += [up, down]
    return out


def yaw_exact_quaternion(yaw: float, z_ulps: int = 4, w_ulps: int = 512) -> tuple[float, float, float, float]:
    """A unit quaternion about z that ``igv.ros.convert.yaw_from_quaternion`` decodes to ``yaw`` bit for bit.

    ``quaternion_from_yaw`` followed by ``yaw_from_quaternion`` is off by an ulp for about a fifth of all
    headings, and the agent's planner is sensitive enough that such a difference, fed back every step,
    eventually changes a decision (seen: the demo episode diverged after 132 steps and then failed). The
    quaternion's z and w are nudged by a few ulps (the norm changes by < 1e-13) until the decoded yaw is
    exact: z moves the atan2 denominator 1 - 2 z^2 coarsely, w the numerator 2 w z finely (needed near
    +-90 deg). When no candidate decodes exactly, the closest one is returned: with the decoder
    atan2(2wz, 1 - 2z^2) that is the case at exactly +-90 deg (1 - 2z^2 is never 0 in floating point)."""
    from igv.ros.convert import quaternion_from_yaw, yaw_from_quaternion

    x, y, z, w = quaternion_from_yaw(yaw)
    if yaw_from_quaternion(x, y, z, w) == yaw:
        return x, y, z, w
    best, best_error = (x, y, z, w), abs(yaw_from_quaternion(x, y, z, w) - yaw)
    for zz in _ulp_steps(z, z_ulps):
        for ww in _ulp_steps(w, w_ulps):
            error = abs(yaw_from_quaternion(x, y, zz, ww) - yaw)
            if error == 0.0:
                return x, y, zz, ww
            if error < best_error:
                best, best_error = (x, y, zz, ww), error
    return best


def frame_image_fields(obs: Observation, depth_encoding: DepthEncoding) -> dict[str, dict[str, Any]]:
    """The sensor_msgs/Image fields of one frame: rgb, depth, instance, category."""
    from igv.ros.convert import numpy_to_image_fields

    if depth_encoding not in ("32FC1", "16UC1"):
        raise ValueError(f"depth encoding must be '32FC1' or '16UC1', got {depth_encoding!r}")
    # 32FC1 keeps NaN for no return (REP 118); 16UC1 is rounded millimetres with 0 for no return.
    return {
        "rgb": numpy_to_image_fields(np.ascontiguousarray(obs.rgb, dtype=np.uint8), "rgb8"),
        "depth": numpy_to_image_fields(obs.depth, depth_encoding),
        "instance": numpy_to_image_fields(np.ascontiguousarray(obs.instance, dtype=np.int32), "32SC1"),
        "category": numpy_to_image_fields(np.ascontiguousarray(obs.category, dtype=np.int32), "32SC1"),
    }


def _percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50": 0.0, "p90": 0.0, "max": 0.0, "mean": 0.0}
    v = np.asarray(values, dtype=np.float64)
    return {
        "p50": round(float(np.percentile(v, 50)), 3),
        "p90": round(float(np.percentile(v, 90)), 3),
        "max": round(float(v.max()), 3),
        "mean": round(float(v.mean()), 3),
    }


@dataclass
class StepRecord:
    action: Action
    wait_ms: float  # frame published -> its cmd_vel (or status) received: the node's share of a step
    republished: int
    cycle_ms: float = 0.0  # one whole lock-step: publish, the node's answer, env.step + render


class LockStepEpisode:
    """The bridge's episode bookkeeping: one env, the current frame, what each step executed.

    ``apply(action)`` is one lock-step: it executes the action and returns the next frame (None when
    the episode has ended)."""

    def __init__(self, setup, max_steps: int) -> None:
        from igv.sim.env import make_env

        self.setup = setup
        self.env = make_env(
            setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=max_steps
        )
        self.obs: Observation = self.env.reset()
        self.records: list[StepRecord] = []
        self.info: dict[str, Any] = {}
        self.done = False
        self.aborted: str | None = None

    def apply(
        self, action: Action, wait_ms: float = 0.0, republished: int = 0, started: float | None = None
    ) -> Observation | None:
        """Executes ``action``; ``started`` (perf_counter at the frame's publication) times the cycle."""
        if self.done:
            raise RuntimeError("apply() after the episode ended")
        self.obs, self.done, self.info = self.env.step(action)
        cycle_ms = 0.0 if started is None else (time.perf_counter() - started) * 1e3
        self.records.append(StepRecord(action, wait_ms, republished, cycle_ms))
        return None if self.done else self.obs

    def abort(self, reason: str) -> None:
        """Ends the episode without STOP (the node failed or went silent): scored as not stopped."""
        self.aborted = reason
        self.done = True
        self.info = {"metrics": self.env.metrics(stopped=False).to_dict()}

    def result(self, config: BridgeConfig) -> dict[str, Any]:
        """The episode metrics (as ``igv search`` reports them) plus the bridge's protocol figures."""
        metrics = dict(self.info.get("metrics") or self.env.metrics(stopped=False).to_dict())
        waits = [r.wait_ms for r in self.records]
        metrics.update(
            {
                "aborted": self.aborted,
                "trajectory": np.asarray(self.env.positions).round(3).tolist(),
                "final_pose": [float(v) for v in self.env.pose],
                "node_step_ms": _percentiles(waits),
                "cycle_ms": _percentiles([r.cycle_ms for r in self.records]),
                "republished_frames": int(sum(r.republished for r in self.records)),
                "episode": self.setup.episode.to_dict(),
                "bridge": config.model_dump(mode="json", exclude={"topics", "frames"}),
            }
        )
        return metrics


# --- the ROS side -----------------------------------------------------------------------------------


class SimBridge:
    """The simulator as a ROS robot (rospy); ``run()`` serves one episode and returns its result dict."""

    def __init__(self, config: BridgeConfig, node_name: str = "igv_sim_bridge") -> None:
        from igv.ros.system import ensure_ros_modules

        self.rospy, _ = ensure_ros_modules(["rospy", "tf2_ros"])
        from igv.runs.episode import make_setup

        self.config = config
        setup = make_setup(config.houses, config.index, config.target, config.relocation, config.seed)
        self.episode = LockStepEpisode(setup, config.max_steps)
        self._commands: queue.Queue = queue.Queue()
        self._found = threading.Event()
        self._failed = threading.Event()
        self._warned_lateral = False
        self._last_stamp = None
        self._status: str | None = None  # the node's latest /igv/status
        self.rospy.init_node(node_name, anonymous=False)
        self._make_io()

    def _make_io(self) -> None:
        import tf2_ros
        from geometry_msgs.msg import TransformStamped, Twist
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import String

        rospy, topics = self.rospy, self.config.topics
        self._msg = {"Image": Image, "CameraInfo": CameraInfo, "Odometry": Odometry, "TF": TransformStamped}
        # Image queues hold a few frames: lock-step publishes one at a time, re-publishing the same one.
        self.pub = {
            name: rospy.Publisher(getattr(topics, name), Image, queue_size=2)
            for name in ("rgb", "depth", "instance", "category")
        }
        # Latched: a node builds its agent from the intrinsics, so it gets them on connecting, before frame 0.
        self.pub["camera_info"] = rospy.Publisher(topics.camera_info, CameraInfo, queue_size=2, latch=True)
        self.pub["odom"] = rospy.Publisher(topics.odom, Odometry, queue_size=2)
        self.pub["target"] = rospy.Publisher(topics.target, String, queue_size=1, latch=True)
        self.pub["result"] = rospy.Publisher(topics.result, String, queue_size=1, latch=True)
        self.tf = tf2_ros.TransformBroadcaster()
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        self.static_tf.sendTransform(self._camera_mount(TransformStamped))
        self.sub_cmd = rospy.Subscriber(topics.cmd_vel, Twist, self._on_cmd_vel, queue_size=10)
        self.sub_status = rospy.Subscriber(topics.status, String, self._on_status, queue_size=10)
        self.pub["target"].publish(String(data=self.episode.setup.episode.object_category))
        self._info_fields = camera_info_fields(self.episode.setup.camera)
        self.pub["camera_info"].publish(self._camera_info(self.rospy.Time.now()))

    # --- callbacks (rospy threads) ---
    def _on_cmd_vel(self, msg) -> None:
        if not self._warned_lateral and (msg.linear.y or msg.linear.z or msg.angular.x or msg.angular.y):
            self._warned_lateral = True
            self.rospy.logwarn("cmd_vel: the simulated robot is a unicycle; linear.y/z, angular.x/y ignored")
        self._commands.put((time.perf_counter(), float(msg.linear.x), float(msg.angular.z)))

    def _on_status(self, msg) -> None:
        self._status = msg.data
        if msg.data == "found":
            self._found.set()
        elif msg.data == "failed":
            self._failed.set()
        if self._found.is_set() or self._failed.is_set():
            self._commands.put(None)  # wake the waiting loop

    # --- publishing ---
    def _camera_mount(self, transform_type):
        """base_link -> camera_link: the camera at the mount height, looking along +x (pitch 0)."""
        t = transform_type()
        t.header.stamp = self.rospy.Time.now()
        t.header.frame_id = self.config.frames.base
        t.child_frame_id = self.config.frames.camera
        t.transform.translation.z = float(self.episode.setup.camera.mount_height)
        t.transform.rotation.w = 1.0
        return t

    def _next_stamp(self):
        """Wall-clock stamps (the node compares them with its clock), strictly increasing per frame."""
        stamp = self.rospy.Time.now()
        if self._last_stamp is not None and stamp <= self._last_stamp:
            stamp = self._last_stamp + self.rospy.Duration(0, 1000)
        self._last_stamp = stamp
        return stamp

    def _image(self, fields: dict[str, Any], stamp):
        msg = self._msg["Image"]()
        msg.header.stamp = stamp
        msg.header.frame_id = self.config.frames.camera
        msg.height, msg.width = fields["height"], fields["width"]
        msg.encoding, msg.is_bigendian = fields["encoding"], fields["is_bigendian"]
        msg.step, msg.data = fields["step"], fields["data"]
        return msg

    def _camera_info(self, stamp):
        info = self._msg["CameraInfo"](**self._info_fields)
        info.header.stamp, info.header.frame_id = stamp, self.config.frames.camera
        return info

    def publish_frame(self, obs: Observation, stamp) -> None:
        """One frame: TF, odometry, camera info and the four images, all stamped ``stamp``."""
        frames = self.config.frames
        qx, qy, qz, qw = yaw_exact_quaternion(float(obs.pose[2]))
        tf = self._msg["TF"]()
        tf.header.stamp, tf.header.frame_id, tf.child_frame_id = stamp, frames.map, frames.base
        tf.transform.translation.x, tf.transform.translation.y = float(obs.pose[0]), float(obs.pose[1])
        r = tf.transform.rotation
        r.x, r.y, r.z, r.w = qx, qy, qz, qw
        self.tf.sendTransform(tf)

        odom = self._msg["Odometry"]()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, frames.map, frames.base
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(obs.pose[0]), float(obs.pose[1])
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        self.pub["odom"].publish(odom)

        self.pub["camera_info"].publish(self._camera_info(stamp))
        for name, fields in frame_image_fields(obs, self.config.depth_encoding).items():
            self.pub[name].publish(self._image(fields, stamp))

    # --- the loop ---
    def wait_for_node(self) -> None:
        """Blocks until a node subscribes to the camera topics and publishes cmd_vel.

        A message published before the connection exists is lost, and lock-step would then stall, so
        the first frame goes out only when both directions are connected."""
        deadline = time.monotonic() + self.config.connect_timeout_s
        needed = [self.pub["rgb"], self.pub["depth"], self.sub_cmd]
        pose = [self.pub["odom"], self.tf.pub_tf]  # the node reads its pose from one of them
        while not self.rospy.is_shutdown():
            pose_connected = any(p.get_num_connections() > 0 for p in pose)
            if pose_connected and all(p.get_num_connections() > 0 for p in needed):
                return
            if time.monotonic() > deadline:
                names = [p.resolved_name for p in needed if p.get_num_connections() == 0]
                if not pose_connected:
                    names.append(" or ".join(p.resolved_name for p in pose))
                raise TimeoutError(
                    f"no node connected to {names} within connect_timeout_s={self.config.connect_timeout_s}"
                )
            time.sleep(0.05)

    def _drain(self) -> None:
        while True:
            try:
                self._commands.get_nowait()
            except queue.Empty:
                return

    def _await_action(self, obs: Observation, stamp) -> tuple[Action | None, float, int]:
        """The node's answer to the frame just published: (action or None = node failed, wait ms, re-pubs)."""
        published = time.perf_counter()
        republished = 0
        silent_since = time.monotonic()
        while not self.rospy.is_shutdown():
            if self._found.is_set():
                return STOP, (time.perf_counter() - published) * 1e3, republished
            if self._failed.is_set():
                return None, (time.perf_counter() - published) * 1e3, republished
            try:
                item = self._commands.get(timeout=self.config.cmd_timeout_s)
            except queue.Empty:
                if time.monotonic() - silent_since > self.config.step_timeout_s:
                    raise TimeoutError(
                        f"no cmd_vel for step {self.episode.env.steps} within "
                        f"step_timeout_s={self.config.step_timeout_s}"
                    ) from None
                # The node may have missed the frame (started late, dropped it): same frame, same stamp.
                self.publish_frame(obs, stamp)
                republished += 1
                continue
            if item is None:
                continue  # a status wake-up; the flags are checked at the top
            received, linear_x, angular_z = item
            try:
                action = action_from_twist(linear_x, angular_z, self.config.control_period_s)  # the contract
            except ValueError as exc:
                self.rospy.logerr(f"ignoring cmd_vel: {exc}")
                continue
            if action.forward == 0.0 and action.turn == 0.0:
                # The node's STOP is a zero Twist plus status 'found' on another topic (another connection,
                # so either may arrive first): give the status a moment before executing a zero motion.
                if self._found.wait(self.config.found_grace_s):
                    return STOP, (received - published) * 1e3, republished
                if self._status == "waiting":
                    # Not an action: the node has no agent yet (no target / camera model) and holds the
                    # robot still. The frame is still current: offer it again rather than step.
                    time.sleep(0.05)  # the node is busy building its agent; do not flood it
                    self.publish_frame(obs, stamp)
                    republished += 1
                    continue
            return action, (received - published) * 1e3, republished
        raise RuntimeError("ROS shut down during the episode")

    def run(self) -> dict[str, Any]:
        """Serves the episode to its end; publishes and (optionally) writes the result; returns it."""
        from std_msgs.msg import String

        self.wait_for_node()
        episode = self.episode
        obs: Observation | None = episode.obs
        while obs is not None:
            stamp = self._next_stamp()
            self._drain()  # anything that arrived before this frame answers an earlier one
            started = time.perf_counter()
            self.publish_frame(obs, stamp)
            action, wait_ms, republished = self._await_action(obs, stamp)
            if action is None:
                episode.abort("node status 'failed'")
                break
            obs = episode.apply(action, wait_ms, republished, started)
        result = episode.result(self.config)
        text = json.dumps(result)
        if self.config.result is not None:
            self.config.result.parent.mkdir(parents=True, exist_ok=True)
            self.config.result.write_text(json.dumps(result, indent=2))
        self.pub["result"].publish(String(data=text))
        self.rospy.loginfo(
            f"episode ended: success={result['success']} spl={result['spl']:.3f} steps={result['steps']}"
        )
        time.sleep(self.config.linger_s)  # latched: late subscribers still get the result meanwhile
        return result

    def shutdown(self, reason: str = "episode finished") -> None:
        self.rospy.signal_shutdown(reason)


def run_sim_bridge(config: BridgeConfig) -> dict[str, Any]:
    """Starts the bridge node, serves one episode, shuts the node down; returns the result dict."""
    bridge = SimBridge(config)
    try:
        return bridge.run()
    finally:
        bridge.shutdown()
