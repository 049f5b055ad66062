"""Conversions between ROS messages and the project's numpy types (pure numpy, no rospy import).

Every reader is duck-typed: it reads message fields by name, so rospy messages (``data`` is ``bytes``)
and rosbags messages (``data`` is a uint8 ndarray) both work, as do plain objects with those fields.

Images (``sensor_msgs/Image``): colour encodings become (H, W, 3) uint8 RGB; depth ``16UC1`` millimetres
and ``32FC1`` metres become float32 metres with NaN for "no return" (0, NaN, +-inf, negative); ``32SC1``
(the simulator's semantic camera) becomes int32. Big-endian data and rows padded beyond ``width *
bytes_per_pixel`` (``step``) are handled.

Intrinsics (``sensor_msgs/CameraInfo``): the project has ONE pinhole model (``cpp/igv/mapping/pinhole.hpp``,
mirrored by ``igv.perception.geometry``): fx = fy = (W/2) / tan(hfov/2), principal point at the image centre,
no distortion. A camera whose K differs (fx != fy, off-centre principal point) or whose frames must be
processed at a smaller size is *rectified* to that model by :class:`PinholeRectifier`: a nearest-neighbour
resampling that keeps the source's horizontal field of view. Lens distortion (non-zero D) is not undone
(subscribe to an ``image_rect`` topic for that); a warning says so.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from igv.core.observation import CameraConfig, Observation
from igv.sim.observation import SimObservation

# encoding -> (numpy dtype without byte order, channels)
_ENCODINGS: dict[str, tuple[str, int]] = {
    "rgb8": ("u1", 3),
    "bgr8": ("u1", 3),
    "rgba8": ("u1", 4),
    "bgra8": ("u1", 4),
    "mono8": ("u1", 1),
    "16UC1": ("u2", 1),
    "32FC1": ("f4", 1),
    "32SC1": ("i4", 1),
}
COLOUR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
DEPTH_ENCODINGS = ("16UC1", "32FC1")
MAX_16UC1_METRES = 65.535  # the largest millimetre count a uint16 holds

# How far K may be from the project's pinhole before frames are resampled: half a pixel of principal
# point (ROS puts pixel centres at integers, so the exact centre is (W-1)/2; publishers that write W/2
# are off by 0.5, which nearest-neighbour resampling could only turn into a one-pixel shift), and a
# relative focal-length difference that moves the image edge by less than half a pixel.
CENTRE_TOLERANCE_PX = 0.5


def _raw_bytes(data: Any) -> np.ndarray:
    """The message's ``data`` as a flat uint8 array (bytes for rospy, ndarray for rosbags, or a list)."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return np.frombuffer(data, dtype=np.uint8)
    return np.asarray(data, dtype=np.uint8).reshape(-1)


def image_to_numpy(msg: Any) -> np.ndarray:
    """A ``sensor_msgs/Image`` as numpy: colour -> (H, W, 3) uint8 RGB, depth -> (H, W) float32 metres
    (NaN = no return), ``32SC1`` -> (H, W) int32. Raises ValueError naming a bad encoding, size or step."""
    encoding = str(msg.encoding)
    if encoding not in _ENCODINGS:
        raise ValueError(
            f"image encoding {encoding!r} is not supported; expected one of {sorted(_ENCODINGS)}"
        )
    kind, channels = _ENCODINGS[encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height <= 0 or width <= 0:
        raise ValueError(f"image size must be positive, got height={height}, width={width}")
    dtype = np.dtype(kind).newbyteorder(">" if msg.is_bigendian else "<")
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise ValueError(
            f"image step {step} is smaller than width*bytes_per_pixel = {width}*{channels * dtype.itemsize} "
            f"= {row_bytes} for encoding {encoding!r}"
        )
    raw = _raw_bytes(msg.data)
    if raw.size < step * height:
        raise ValueError(
            f"image data has {raw.size} bytes, expected step*height = {step}*{height} = {step * height} "
            f"for a {width}x{height} {encoding!r} image"
        )
    # Rows may be padded beyond width * bytes_per_pixel: cut each row to its pixels.
    rows = raw[: step * height].reshape(height, step)[:, :row_bytes]
    pixels = np.ascontiguousarray(rows).view(dtype).reshape(height, width, channels)
    pixels = pixels.astype(dtype.newbyteorder("="), copy=False)
    if encoding in COLOUR_ENCODINGS:
        return _to_rgb(pixels, encoding)
    image = pixels[:, :, 0]
    if encoding == "16UC1":
        metres = image.astype(np.float32) * np.float32(1e-3)
        metres[image == 0] = np.nan
        return metres
    if encoding == "32FC1":
        depth = image.astype(np.float32, copy=True)
        depth[~(np.isfinite(depth) & (depth > 0))] = np.nan  # 0 / inf / negative: no return
        return depth
    return image.astype(np.int32, copy=False)


def _to_rgb(pixels: np.ndarray, encoding: str) -> np.ndarray:
    if encoding == "mono8":
        return np.repeat(pixels, 3, axis=2)
    rgb = pixels[:, :, :3]
    if encoding.startswith("bgr"):
        rgb = rgb[:, :, ::-1]
    return np.ascontiguousarray(rgb, dtype=np.uint8)


def numpy_to_image_fields(array: np.ndarray, encoding: str) -> dict[str, Any]:
    """The fields of a ``sensor_msgs/Image`` (height, width, encoding, is_bigendian, step, data: bytes).

    array: (H, W, 3) uint8 RGB for the colour encodings (``mono8`` also takes (H, W) uint8; colour input
    is reduced to its luminance), (H, W) float metres (NaN = no return) for ``16UC1`` / ``32FC1``, (H, W)
    integer ids for ``32SC1``. The publisher fills its own message class with these fields."""
    if encoding not in _ENCODINGS:
        raise ValueError(
            f"image encoding {encoding!r} is not supported; expected one of {sorted(_ENCODINGS)}"
        )
    array = np.asarray(array)
    pixels = _encode_pixels(array, encoding)
    height, width = pixels.shape[:2]
    data = np.ascontiguousarray(pixels).tobytes()
    return {
        "height": int(height),
        "width": int(width),
        "encoding": encoding,
        "is_bigendian": 0,
        "step": int(len(data) // height),
        "data": data,
    }


def _encode_pixels(array: np.ndarray, encoding: str) -> np.ndarray:
    if encoding in COLOUR_ENCODINGS:
        if encoding == "mono8" and array.ndim == 2:
            grey = array
        else:
            if array.ndim != 3 or array.shape[2] != 3:
                raise ValueError(f"{encoding} needs an (H, W, 3) RGB array, got shape {array.shape}")
            grey = None
        if array.dtype != np.uint8:
            raise ValueError(f"{encoding} needs uint8 pixels, got dtype {array.dtype}")
        if encoding == "mono8":
            if grey is None:  # ITU-R BT.601 luma, as cv_bridge's rgb8 -> mono8
                grey = np.rint(array.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32))
            return grey.astype(np.uint8)
        out = array[:, :, ::-1] if encoding.startswith("bgr") else array
        if encoding.endswith("a8"):
            alpha = np.full(array.shape[:2] + (1,), 255, dtype=np.uint8)
            out = np.concatenate([out, alpha], axis=2)
        return out
    if array.ndim != 2:
        raise ValueError(f"{encoding} needs an (H, W) array, got shape {array.shape}")
    if encoding == "32SC1":
        if not np.issubdtype(array.dtype, np.integer):
            raise ValueError(f"32SC1 needs integer ids, got dtype {array.dtype}")
        return array.astype("<i4")
    metres = array.astype(np.float64)
    valid = np.isfinite(metres) & (metres > 0)
    if encoding == "32FC1":
        return np.where(valid, metres, np.nan).astype("<f4")
    # 16UC1: millimetres; no return (and anything a uint16 cannot hold) is 0.
    valid &= metres <= MAX_16UC1_METRES
    millimetres = np.where(valid, np.rint(metres * 1e3), 0.0)
    return millimetres.astype("<u2")


# --- poses -----------------------------------------------------------------------------------------------
def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about world z, CCW from +x) of a unit quaternion.

    A pure yaw (x = y = 0, what odometry of a ground robot sends) uses 2 atan2(z, w): the general formula
    cannot return exactly +-90 degrees for any double, and 30-degree turns land there often."""
    if x == 0.0 and y == 0.0:
        yaw = 2.0 * math.atan2(z, w)
        return yaw if -math.pi <= yaw <= math.pi else math.atan2(math.sin(yaw), math.cos(yaw))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def pose_from_odometry(msg: Any) -> np.ndarray:
    """(x, y, yaw) of a ``nav_msgs/Odometry`` (``pose.pose``), or of a bare ``geometry_msgs/Pose``."""
    pose = msg.pose.pose if hasattr(msg, "pose") else msg
    p, q = pose.position, pose.orientation
    out = np.array([p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w)], dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"odometry pose must be finite, got (x, y, yaw) = {out.tolist()}")
    return out


def pose_from_transform(msg: Any) -> np.ndarray:
    """(x, y, yaw) of a ``geometry_msgs/TransformStamped`` (``transform.translation/rotation``)."""
    t = msg.transform if hasattr(msg, "transform") else msg
    v, q = t.translation, t.rotation
    return np.array([v.x, v.y, yaw_from_quaternion(q.x, q.y, q.z, q.w)], dtype=np.float64)


# --- intrinsics ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Intrinsics:
    """K of a ``sensor_msgs/CameraInfo`` (ROS convention: pixel centres at integer coordinates)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distorted: bool = False

    @property
    def hfov(self) -> float:
        """Horizontal field of view (radians) of the focal length fx: 2 atan(W / (2 fx))."""
        return 2.0 * math.atan(self.width / (2.0 * self.fx))

    def matches_pinhole(self) -> bool:
        """True when K is the project's pinhole (fx = fy, centred principal point) within half a pixel."""
        edge_shift = abs(self.fx - self.fy) / self.fx * 0.5 * max(self.width, self.height)
        return (
            edge_shift <= CENTRE_TOLERANCE_PX
            and abs(self.cx - 0.5 * (self.width - 1)) <= CENTRE_TOLERANCE_PX + 1e-9
            and abs(self.cy - 0.5 * (self.height - 1)) <= CENTRE_TOLERANCE_PX + 1e-9
        )


def intrinsics_from_info(msg: Any) -> Intrinsics:
    """Reads K (row-major 3x3; ``K`` in ROS 1, ``k`` in ROS 2 / rosbags) and D of a CameraInfo."""
    k = getattr(msg, "K", None)
    if k is None:
        k = getattr(msg, "k", None)
    d = getattr(msg, "D", None)
    if d is None:
        d = getattr(msg, "d", ())
    k = np.asarray(k, dtype=np.float64).reshape(-1)
    if k.shape != (9,):
        raise ValueError(f"CameraInfo K must have 9 values, got {k.size}")
    width, height = int(msg.width), int(msg.height)
    fx, fy, cx, cy = float(k[0]), float(k[4]), float(k[2]), float(k[5])
    if width <= 0 or height <= 0:
        raise ValueError(f"CameraInfo size must be positive, got width={width}, height={height}")
    if not (fx > 0 and fy > 0 and math.isfinite(fx) and math.isfinite(fy)):
        raise ValueError(f"CameraInfo K must have positive focal lengths, got fx={fx}, fy={fy}")
    distorted = bool(np.any(np.abs(np.asarray(d, dtype=np.float64)) > 1e-12))
    return Intrinsics(width, height, fx, fy, cx, cy, distorted)


def camera_config_from_info(msg: Any, base: CameraConfig, warn: bool = True) -> CameraConfig:
    """``base`` with the CameraInfo's size and the horizontal FOV of its fx, hfov = 2 atan(W / (2 fx)).

    Mount height and depth range stay those of ``base``. When K is not the project's pinhole (fx != fy or
    an off-centre principal point) the returned config describes the frames only after rectification
    with :class:`PinholeRectifier` (the node does this); ``warn`` says so once per call."""
    k = intrinsics_from_info(msg)
    if warn and not k.matches_pinhole():
        warnings.warn(
            f"camera intrinsics fx={k.fx:.2f} fy={k.fy:.2f} cx={k.cx:.2f} cy={k.cy:.2f} "
            f"({k.width}x{k.height}) differ from the project's centred square pinhole: "
            "rectify frames with PinholeRectifier",
            stacklevel=2,
        )
    if warn and k.distorted:
        warnings.warn(
            "CameraInfo D is non-zero: lens distortion is not undone (use image_rect)", stacklevel=2
        )
    return replace(base, width=k.width, height=k.height, hfov_deg=math.degrees(k.hfov))


class PinholeRectifier:
    """Nearest-neighbour resampling of a camera with intrinsics K onto the project's pinhole.

    The target camera keeps the source's horizontal field of view (its fx) and has ``size`` (W, H)
    pixels (default: the source's): focal length f = (W_t/2) / tan(hfov/2), principal point at the centre,
    pixel centres at (u + 0.5, v + 0.5) as in ``pinhole.hpp``. Target pixel (u, v) looks along the
    camera-frame ray x = (u + 0.5 - W_t/2) / f, y = (v + 0.5 - H_t/2) / f, which the source sees at
    (fx x + cx, fy y + cy) in ROS pixel coordinates (centres at integers); the nearest source pixel is
    taken. Depth stays a z-buffer (the optical axis is unchanged). Target pixels the source does not see
    get a fill value (NaN depth, black colour, -1 ids).
    """

    def __init__(
        self, intrinsics: Intrinsics, base: CameraConfig, size: tuple[int, int] | None = None
    ) -> None:
        self.intrinsics = intrinsics
        width, height = size or (intrinsics.width, intrinsics.height)
        self.config = replace(
            base, width=int(width), height=int(height), hfov_deg=math.degrees(intrinsics.hfov)
        )
        self.identity = intrinsics.matches_pinhole() and (width, height) == (
            intrinsics.width,
            intrinsics.height,
        )
        f = 0.5 * width / math.tan(0.5 * intrinsics.hfov)
        x = (np.arange(width) + 0.5 - 0.5 * width) / f
        y = (np.arange(height) + 0.5 - 0.5 * height) / f
        # floor(s + 0.5): round half up, so that a source coordinate exactly between two pixels is stable.
        cols = np.floor(intrinsics.fx * x + intrinsics.cx + 0.5).astype(np.int64)
        rows = np.floor(intrinsics.fy * y + intrinsics.cy + 0.5).astype(np.int64)
        self._cols, self._rows = cols, rows
        self._col_ok = (cols >= 0) & (cols < intrinsics.width)
        self._row_ok = (rows >= 0) & (rows < intrinsics.height)

    @classmethod
    def from_info(cls, msg: Any, base: CameraConfig, size: tuple[int, int] | None = None) -> PinholeRectifier:
        k = intrinsics_from_info(msg)
        if k.distorted:
            warnings.warn(
                "CameraInfo D is non-zero: lens distortion is not undone (use image_rect)", stacklevel=2
            )
        return cls(k, base, size)

    def apply(self, image: np.ndarray, fill: float | int | None = None) -> np.ndarray:
        """The image resampled onto the target pinhole ((H_t, W_t[, C]) with the input's dtype)."""
        k = self.intrinsics
        if image.shape[:2] != (k.height, k.width):
            raise ValueError(
                f"image is {image.shape[1]}x{image.shape[0]} but its CameraInfo says {k.width}x{k.height}"
            )
        if self.identity:
            return image
        if fill is None:
            fill = np.nan if np.issubdtype(image.dtype, np.floating) else (-1 if image.ndim == 2 else 0)
        rows = np.clip(self._rows, 0, k.height - 1)
        cols = np.clip(self._cols, 0, k.width - 1)
        out = image[rows[:, None], cols[None, :]].copy()
        out[~(self._row_ok[:, None] & self._col_ok[None, :])] = fill
        return out


# --- observations ----------------------------------------------------------------------------------------
def observation_from_frame(
    rgb: np.ndarray,
    depth: np.ndarray,
    pose: np.ndarray,
    camera_config: CameraConfig,
    instance: np.ndarray | None = None,
    category: np.ndarray | None = None,
    step: int = 0,
    stamp: float = 0.0,
) -> Observation:
    """An :class:`Observation` from converted images and the robot pose (x, y, yaw).

    The camera row is the pose lifted to the mount height with pitch 0 (the project's robot camera).
    With the semantic layers of the simulator bridge (both or neither) the frame is a
    :class:`~igv.sim.observation.SimObservation`."""
    h, w = camera_config.height, camera_config.width
    if rgb.shape != (h, w, 3) or rgb.dtype != np.uint8:
        raise ValueError(
            f"rgb must be ({h}, {w}, 3) uint8 for the camera config, got {rgb.shape} {rgb.dtype}"
        )
    if depth.shape != (h, w):
        raise ValueError(f"depth must be ({h}, {w}) like rgb, got shape {depth.shape}")
    pose = np.asarray(pose, dtype=np.float64).reshape(-1)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose must be 3 finite values (x, y, yaw), got {pose.tolist()}")

    camera = np.array([pose[0], pose[1], camera_config.mount_height, pose[2], 0.0], dtype=np.float64)
    obs = Observation(
        rgb=rgb,
        depth=depth.astype(np.float32, copy=False),
        pose=pose.copy(),
        camera=camera,
        step=int(step),
        stamp=float(stamp),
    )
    if instance is None and category is None:
        return obs
    # The simulator bridge's semantic camera: its ground truth feeds the simulated backends.
    for values, name in ((instance, "instance"), (category, "category")):
        if values is None or values.shape != (h, w):
            shape = None if values is None else values.shape
            raise ValueError(f"{name} must be ({h}, {w}) like rgb, got {shape}")
    return SimObservation(
        **vars(obs),
        instance=instance.astype(np.int32, copy=False),
        category=category.astype(np.int32, copy=False),
    )
