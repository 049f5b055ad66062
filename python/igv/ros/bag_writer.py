"""Writing RGB-D + pose frames to a ROS 1 bag (rosbags, pure Python: no ROS install needed).

The topics are the node's (``docs/robot.md``, :class:`igv.ros.bag_reader.BagTopics`): colour and depth
``sensor_msgs/Image``, the colour camera's ``sensor_msgs/CameraInfo``, the simulator's semantic images
(``32SC1``), ``nav_msgs/Odometry`` (``map`` -> ``base_link``), ``/tf`` + ``/tf_static``, the commanded
``/cmd_vel`` and latched ``std_msgs/String`` messages (the target, the simulated episode). Every topic of
a frame carries the same stamp, so :mod:`igv.ros.bag_reader` pairs them exactly.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

try:
    import rosbags  # noqa: F401  (fail at import: callers report the missing extra before any work)
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("igv.ros.bag_writer needs rosbags: pip install 'igv[ros]'") from exc

from igv.core.observation import CameraConfig, Observation
from igv.ros.bag_reader import BagTopics
from igv.ros.convert import DEPTH_ENCODINGS
from igv.ros.messages import (
    CAMERA_INFO,
    FRAME_BASE,
    FRAME_CAMERA,
    FRAME_MAP,
    IMAGE,
    ODOMETRY,
    STRING,
    TF_MESSAGE,
    TWIST,
    MessageFactory,
    ros1_typestore,
)

START_NS = 1_000_000_000  # stamp of frame 0 (ROS tools treat time 0 as "unset")


class FrameBagWriter:
    """Writes observations to a ROS 1 bag on the node's topics (one stamp per frame on every topic).

    semantics: also write the simulator's instance / category images (the observation must have them);
    tf: also write ``/tf`` (map -> base_link per frame) and the latched camera mount on ``/tf_static``."""

    def __init__(
        self,
        path: Path,
        camera: CameraConfig,
        topics: BagTopics = BagTopics(),
        depth_encoding: str = "32FC1",
        semantics: bool = True,
        tf: bool = True,
        compress: bool = False,
    ) -> None:
        from rosbags.rosbag1 import Writer

        if depth_encoding not in DEPTH_ENCODINGS:
            raise ValueError(f"depth_encoding must be one of {DEPTH_ENCODINGS}, got {depth_encoding!r}")
        self.path = Path(path)
        self.camera, self.topics = camera, topics
        self.depth_encoding, self.semantics, self.with_tf = depth_encoding, semantics, tf
        self.store = ros1_typestore()
        self.msgs = MessageFactory(self.store)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            self.path.unlink()  # rosbags refuses to overwrite; a re-recorded bag replaces the old one
        self._writer = Writer(self.path)
        if compress:
            self._writer.set_compression(Writer.CompressionFormat.LZ4)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.types: dict[str, str] = {}  # topic -> message type, as written
        self._previous: tuple[int, np.ndarray] | None = None
        self.frames = 0

    def _connection(self, topic: str, msgtype: str, latching: bool = False):
        if topic not in self._connections:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self.store, latching=1 if latching else None, callerid="/igv_record"
            )
            self.types[topic] = msgtype
        return self._connections[topic]

    def _write(self, topic: str, msgtype: str, ns: int, msg, latching: bool = False) -> None:
        data = self.store.serialize_ros1(msg, msgtype)
        self._writer.write(self._connection(topic, msgtype, latching), ns, data)

    def write_latched(self, topic: str, text: str) -> None:
        """A latched std_msgs/String at the start of the bag (the target, the simulated episode)."""
        self._write(topic, STRING, START_NS, self.msgs.string(text), latching=True)

    def write_frame(self, obs: Observation, ns: int) -> None:
        """Colour, depth, camera info, semantics, odometry (and TF) of one observation, all stamped ``ns``."""
        m, tp, seq = self.msgs, self.topics, self.frames
        cam_header = m.header(seq, ns, FRAME_CAMERA)
        self._write(tp.rgb, IMAGE, ns, m.image(cam_header, obs.rgb, "rgb8"))
        self._write(tp.depth, IMAGE, ns, m.image(cam_header, obs.depth, self.depth_encoding))
        self._write(tp.camera_info, CAMERA_INFO, ns, m.camera_info(cam_header, self.camera))
        if self.semantics:
            self._write(tp.instance, IMAGE, ns, m.image(cam_header, obs.instance, "32SC1"))
            self._write(tp.category, IMAGE, ns, m.image(cam_header, obs.category, "32SC1"))
        linear, angular = self._velocity(ns, obs.pose)
        odom = m.odometry(m.header(seq, ns, FRAME_MAP), obs.pose, linear, angular)
        self._write(tp.odom, ODOMETRY, ns, odom)
        if self.with_tf:
            self._write_tf(obs.pose, ns)
        self._previous = (ns, obs.pose.copy())
        self.frames += 1

    def _write_tf(self, pose: np.ndarray, ns: int) -> None:
        m, seq = self.msgs, self.frames
        if seq == 0:  # the camera's mount on the robot, latched once
            mount_xyz = (0, 0, self.camera.mount_height)
            mount = m.transform(m.header(0, ns, FRAME_BASE), FRAME_CAMERA, mount_xyz, 0)
            self._write(self.topics.tf_static, TF_MESSAGE, ns, m.tf([mount]), latching=True)
        base = m.transform(m.header(seq, ns, FRAME_MAP), FRAME_BASE, (pose[0], pose[1], 0), pose[2])
        self._write(self.topics.tf, TF_MESSAGE, ns, m.tf([base]))

    def _velocity(self, ns: int, pose: np.ndarray) -> tuple[float, float]:
        """Measured body velocity since the previous frame (forward speed, yaw rate); 0 on frame 0."""
        if self._previous is None:
            return 0.0, 0.0
        before, previous = self._previous
        dt = (ns - before) * 1e-9
        heading = np.array([math.cos(previous[2]), math.sin(previous[2])])
        forward = float(np.dot(pose[:2] - previous[:2], heading)) / dt
        turn = math.atan2(math.sin(pose[2] - previous[2]), math.cos(pose[2] - previous[2])) / dt
        return forward, turn

    def write_command(self, ns: int, forward: float, turn: float) -> None:
        """The command issued on a frame, as the node publishes it: a Twist held for one period."""
        self._write(self.topics.cmd_vel, TWIST, ns, self.msgs.twist(forward, turn))

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> FrameBagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
