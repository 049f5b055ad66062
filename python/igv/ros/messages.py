"""The ROS messages IGV writes: message type names, frame ids, the camera's CameraInfo, and the factory
that builds rosbags messages from numpy data.

``camera_info_fields`` is the one place where the project's pinhole becomes a ``sensor_msgs/CameraInfo``
(K, P): the simulator bridge fills rospy messages with it, :class:`MessageFactory` rosbags messages for
the bag writer. Nothing here imports rosbags or rospy at import time: a typestore is passed in (or made
by :func:`ros1_typestore` when a bag is written), so the bridge can use this module under the system
ROS Python without the ``igv[ros]`` extra.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from igv.core.observation import CameraConfig
from igv.ros.convert import numpy_to_image_fields, quaternion_from_yaw

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
STRING = "std_msgs/msg/String"
TWIST = "geometry_msgs/msg/Twist"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
# tf2_msgs is not in rosbags' bundled ROS 1 store; its definition is one line.
TF_MESSAGE_DEF = "geometry_msgs/TransformStamped[] transforms\n"

FRAME_MAP, FRAME_BASE, FRAME_CAMERA = "map", "base_link", "camera_link"


def camera_info_fields(camera: CameraConfig) -> dict[str, Any]:
    """sensor_msgs/CameraInfo fields of the project's pinhole (``cpp/igv/mapping/pinhole.hpp``).

    fx = fy = (W/2) / tan(hfov/2) and the principal point at the image centre, no distortion; P = [K | 0].
    The pinhole puts pixel centres at (u + 0.5, v + 0.5), ROS (OpenCV) at integers, so the centre W/2 of
    the pinhole is (W - 1)/2 in K (and likewise for y); ``igv.ros.convert`` reads it back the same way."""
    focal = (camera.width / 2.0) / math.tan(camera.hfov / 2.0)
    cx, cy = (camera.width - 1) / 2.0, (camera.height - 1) / 2.0
    return {
        "width": camera.width,
        "height": camera.height,
        "distortion_model": "plumb_bob",
        "D": [0.0] * 5,
        "K": [focal, 0.0, cx, 0.0, focal, cy, 0.0, 0.0, 1.0],
        "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "P": [focal, 0.0, cx, 0.0, 0.0, focal, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }


def ros1_typestore():
    """rosbags' ROS 1 (Noetic) message types, plus tf2_msgs/TFMessage."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(TF_MESSAGE_DEF, TF_MESSAGE))
    return store


class MessageFactory:
    """Builds messages of a rosbags typestore (its dataclasses) from numpy data."""

    def __init__(self, store) -> None:
        self.store = store
        self.t = store.types

    def stamp(self, ns: int):
        return self.t["builtin_interfaces/msg/Time"](
            sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000)
        )

    def header(self, seq: int, ns: int, frame_id: str):
        return self.t["std_msgs/msg/Header"](seq=seq, stamp=self.stamp(ns), frame_id=frame_id)

    def image(self, header, array: np.ndarray, encoding: str):
        fields = numpy_to_image_fields(array, encoding)
        fields["data"] = np.frombuffer(fields["data"], dtype=np.uint8)
        return self.t[IMAGE](header=header, **fields)

    def camera_info(self, header, camera: CameraConfig):
        """The pinhole's CameraInfo (:func:`camera_info_fields`); rosbags wants arrays for D, K, R, P."""
        fields = camera_info_fields(camera)
        arrays = {name: np.asarray(fields[name], dtype=np.float64) for name in ("D", "K", "R", "P")}
        roi = self.t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        return self.t[CAMERA_INFO](
            header=header,
            height=fields["height"],
            width=fields["width"],
            distortion_model=fields["distortion_model"],
            **arrays,
            binning_x=0,
            binning_y=0,
            roi=roi,
        )

    def vector3(self, x: float = 0.0, y: float = 0.0, z: float = 0.0):
        return self.t["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def quaternion(self, yaw: float):
        qx, qy, qz, qw = quaternion_from_yaw(yaw)
        return self.t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)

    def twist(self, linear: float, angular: float):
        return self.t[TWIST](linear=self.vector3(linear), angular=self.vector3(0.0, 0.0, angular))

    def odometry(self, header, pose: np.ndarray, linear: float, angular: float):
        """Odometry of the robot (x, y, yaw) in ``header.frame_id``, child ``base_link``, with its twist."""
        t = self.t
        p = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=float(pose[0]), y=float(pose[1]), z=0.0),
            orientation=self.quaternion(float(pose[2])),
        )
        return t[ODOMETRY](
            header=header,
            child_frame_id=FRAME_BASE,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=self.twist(linear, angular), covariance=np.zeros(36)
            ),
        )

    def transform(self, header, child: str, xyz: tuple[float, float, float], yaw: float):
        t = self.t
        transform = t["geometry_msgs/msg/Transform"](
            translation=self.vector3(*xyz), rotation=self.quaternion(yaw)
        )
        return t["geometry_msgs/msg/TransformStamped"](
            header=header, child_frame_id=child, transform=transform
        )

    def tf(self, transforms: list):
        return self.t[TF_MESSAGE](transforms=transforms)

    def string(self, text: str):
        return self.t[STRING](data=text)
