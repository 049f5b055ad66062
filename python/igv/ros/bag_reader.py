"""Reading RGB-D + pose frames from ROS 1 / ROS 2 bags (rosbags, pure Python: no ROS install needed).

A ROS 1 ``.bag``, a ROS 2 bag directory or its ``.db3`` / ``.mcap`` file is read on the node's topics
(:class:`BagTopics`, ``docs/robot.md``). :class:`BagFrames` (and :func:`read_frames`) pairs every depth
image with the colour (and semantic) image nearest in ``header.stamp`` within a tolerance, and with the
nearest odometry pose (``igv.ros.sync``: :class:`LookaheadSynchronizer`, :class:`StampIndex`); frames
without a partner are dropped and counted. Images are rectified onto the project's pinhole from the
bag's CameraInfo. A bag that cannot be read as frames raises :class:`BagError` naming the problem.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ConfigDict

try:
    import rosbags  # noqa: F401  (fail at import: callers report the missing extra before any work)
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("igv.ros.bag_reader needs rosbags: pip install 'igv[ros]'") from exc

from igv.core.observation import CameraConfig, Observation
from igv.ros import topics
from igv.ros.convert import (
    DEPTH_ENCODINGS,
    PinholeRectifier,
    camera_config_from_info,
    image_to_numpy,
    intrinsics_from_info,
    observation_from_frame,
    pose_from_odometry,
)
from igv.ros.messages import CAMERA_INFO, IMAGE, ODOMETRY, STRING
from igv.ros.sync import LookaheadSynchronizer, StampIndex, check_tolerance, seconds_to_ns

LOG = logging.getLogger("igv.ros.bag_reader")


class BagError(ValueError):
    """A bag that cannot be read as RGB-D frames: missing topics, wrong types, bad encodings, corrupt file."""


class BagTopics(topics.SensorTopics):
    """Topic names of a recorded bag (the node's defaults, ``docs/robot.md``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    sim_episode: str = topics.SIM_EPISODE
    tf: str = topics.TF
    tf_static: str = topics.TF_STATIC


@dataclass
class Frame:
    """One synchronised RGB-D frame of a bag, already on the project's pinhole (``camera``).

    index: position in the bag (0, 1, ...), used as the observation's step; stamp_ns: the depth image's
    ``header.stamp``; pose: (3,) robot (x, y, yaw) in ``map``; instance / category: the simulator's
    semantic images, None for a real camera."""

    index: int
    stamp_ns: int
    rgb: np.ndarray
    depth: np.ndarray
    pose: np.ndarray
    camera: CameraConfig
    instance: np.ndarray | None = None
    category: np.ndarray | None = None

    def observation(self) -> Observation:
        """The frame as the agent's :class:`Observation` (camera at the mount height, pitch 0)."""
        return observation_from_frame(
            self.rgb, self.depth, self.pose, self.camera, self.instance, self.category, step=self.index
        )


def _resolve_bag_path(path: Path) -> Path:
    """A ROS 1 ``.bag``, a ROS 2 bag directory, or a ROS 2 ``.db3`` / ``.mcap`` (or its bag directory)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"bag {path} does not exist")
    if path.is_file() and path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").exists():
        return path.parent
    if path.is_file() and path.suffix not in (".bag", ".db3", ".mcap"):
        raise BagError(
            f"bag {path}: unknown bag format {path.suffix!r}; expected .bag, .db3, .mcap or a directory"
        )
    return path


def _open_reader(path: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    resolved = _resolve_bag_path(path)
    default = get_typestore(Stores.ROS1_NOETIC if resolved.suffix == ".bag" else Stores.LATEST)
    try:
        reader = AnyReader([resolved], default_typestore=default)
        reader.open()
    except Exception as exc:  # rosbags raises several reader errors (and struct / decode errors) on bad files
        raise BagError(f"cannot read bag {path}: {type(exc).__name__}: {exc}") from exc
    return reader


def _present(reader) -> dict[str, tuple[str, int]]:
    """topic -> (message type, message count) over the bag's connections."""
    found: dict[str, tuple[str, int]] = {}
    for c in reader.connections:
        msgtype, count = found.get(c.topic, (c.msgtype, 0))
        found[c.topic] = (msgtype, count + int(c.msgcount))
    return found


def _describe(present: dict[str, tuple[str, int]]) -> str:
    if not present:
        return "the bag has no topics"
    return "topics present: " + ", ".join(f"{t} ({m}, {n} msgs)" for t, (m, n) in sorted(present.items()))


def bag_topics(path: Path) -> dict[str, tuple[str, int]]:
    """The bag's topics: topic -> (message type, message count)."""
    reader = _open_reader(path)
    try:
        return _present(reader)
    finally:
        reader.close()


def _check_topic(path, present, topic: str, msgtype: str, role: str, required: bool) -> bool:
    if topic not in present:
        if required:
            raise BagError(f"bag {path} has no {role} topic {topic!r} ({msgtype}); {_describe(present)}")
        return False
    actual = present[topic][0]
    if actual != msgtype:
        hint = "; decompress it to a raw Image first" if "Compressed" in actual else ""
        raise BagError(f"bag {path}: {role} topic {topic!r} is {actual}, expected {msgtype}{hint}")
    return True


def _messages(reader, connections: list, path: Path) -> Iterator[tuple[Any, int, bytes]]:
    """The raw messages of ``connections`` in bag order; a damaged chunk becomes a BagError.

    (rosbags reads *every* topic when given no connections, so an empty selection yields nothing.)"""
    if not connections:
        return
    iterator = reader.messages(connections=connections)
    while True:
        try:
            item = next(iterator)
        except StopIteration:
            return
        except Exception as exc:  # decompression, struct and reader errors of a damaged bag
            raise BagError(f"cannot read bag {path}: {type(exc).__name__}: {exc}") from exc
        yield item


def _header_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_latched_string(path: Path, topic: str) -> str | None:
    """The first std_msgs/String on ``topic`` (e.g. the target), or None when the bag has no such topic."""
    reader = _open_reader(path)
    try:
        connections = [c for c in reader.connections if c.topic == topic and c.msgtype == STRING]
        for connection, _, raw in _messages(reader, connections, path):
            return str(reader.deserialize(raw, connection.msgtype).data)
        return None
    finally:
        reader.close()


class BagFrames:
    """The synchronised RGB-D frames of a ROS 1 or ROS 2 bag; iterate for :class:`Frame` objects.

    camera: the base camera (mount height, depth range; also the intrinsics when the bag has no
    CameraInfo); tolerance_s: how far apart in stamp the images and the pose of one frame may be;
    semantics: True requires the semantic images, False ignores them, None uses them when present;
    skip_malformed: a message that cannot be decoded or converted (a bad image, a non-finite pose) is
    skipped, counted in ``skipped`` (per topic) and described in ``warnings``, instead of raising
    (the prior builder's mode; a frame whose pose was skipped is then dropped for a missing partner).
    After iterating, ``dropped`` counts the depth frames dropped per missing partner."""

    def __init__(
        self,
        path: Path,
        topics: BagTopics = BagTopics(),
        camera: CameraConfig | None = None,
        tolerance_s: float = 0.02,
        semantics: bool | None = None,
        max_wait_s: float = 2.0,
        skip_malformed: bool = False,
    ) -> None:
        self.path = Path(path)
        self.skip_malformed = skip_malformed
        self.skipped: dict[str, int] = {}
        self.warnings: list[str] = []
        self.topics = topics
        self.base_camera = camera or CameraConfig()
        self.tol = seconds_to_ns(check_tolerance(tolerance_s))
        self.max_wait = seconds_to_ns(max_wait_s)
        reader = _open_reader(self.path)
        try:
            self.present = _present(reader)
        finally:
            reader.close()
        check = lambda topic, msgtype, role, required: _check_topic(  # noqa: E731
            self.path, self.present, topic, msgtype, role, required
        )
        check(topics.depth, IMAGE, "depth", True)
        check(topics.rgb, IMAGE, "colour", True)
        check(topics.odom, ODOMETRY, "odometry", True)
        self.has_info = check(topics.camera_info, CAMERA_INFO, "camera info", False)
        wanted = semantics is not False
        self.has_semantics = check(topics.instance, IMAGE, "semantic instance", bool(semantics)) and check(
            topics.category, IMAGE, "semantic category", bool(semantics)
        )
        self.has_semantics = self.has_semantics and wanted
        self.dropped: dict[str, int] = {}
        self.frames = 0

    @property
    def depth_messages(self) -> int:
        """Messages on the depth topic (an upper bound on the frames, for a progress bar)."""
        return self.present.get(self.topics.depth, ("", 0))[1]

    def _skip(self, topic: str, exc: BagError) -> None:
        """Count and describe a skipped message (skip_malformed), or raise."""
        if not self.skip_malformed:
            raise exc
        self.skipped[topic] = self.skipped.get(topic, 0) + 1
        self.warnings.append(str(exc))
        LOG.warning("%s (skipped)", exc)

    def __iter__(self) -> Iterator[Frame]:
        self.dropped, self.frames = {}, 0
        self.skipped, self.warnings = {}, []
        reader = _open_reader(self.path)
        try:
            poses, infos = self._read_small(reader)
            yield from self._frames(reader, poses, infos)
        finally:
            reader.close()
        if self.dropped:
            LOG.warning(
                "bag %s: dropped %s frame(s) without a partner within %.3f s",
                self.path,
                self.dropped,
                self.tol * 1e-9,
            )

    def _deserialize(self, reader, connection, raw, ns: int):
        try:
            return reader.deserialize(raw, connection.msgtype)
        except Exception as exc:
            raise BagError(
                f"bag {self.path}: cannot decode {connection.topic} at t={ns * 1e-9:.3f}: {exc}"
            ) from exc

    def _read_small(self, reader) -> tuple[StampIndex, StampIndex]:
        """First pass over the small messages: every odometry pose and camera info, by header stamp."""
        tp = self.topics
        wanted = {tp.odom, tp.camera_info} if self.has_info else {tp.odom}
        connections = [c for c in reader.connections if c.topic in wanted]
        poses, infos = [], []
        for connection, t, raw in _messages(reader, connections, self.path):
            try:
                msg = self._deserialize(reader, connection, raw, t)
            except BagError as exc:
                self._skip(connection.topic, exc)
                continue
            ns = _header_ns(msg)
            if connection.topic == tp.odom:
                try:
                    poses.append((ns, pose_from_odometry(msg)))
                except ValueError as exc:
                    error = BagError(f"bag {self.path}: {tp.odom} at t={ns * 1e-9:.3f}: {exc}")
                    self._skip(tp.odom, error)
            else:
                infos.append((ns, msg))
        if not poses:
            raise BagError(f"bag {self.path}: odometry topic {tp.odom!r} has no messages")
        return StampIndex(poses), StampIndex(infos)

    def _frames(self, reader, poses: StampIndex, infos: StampIndex) -> Iterator[Frame]:
        tp = self.topics
        partners = [tp.rgb] + ([tp.instance, tp.category] if self.has_semantics else [])
        sync = LookaheadSynchronizer(tp.depth, partners, self.tol, self.max_wait)
        connections = [c for c in reader.connections if c.topic in (tp.depth, *partners)]
        rectifiers: dict[tuple, PinholeRectifier] = {}

        def matched_sets() -> Iterator[tuple[int, dict[str, Any]]]:
            for connection, t, raw in _messages(reader, connections, self.path):
                try:
                    msg = self._deserialize(reader, connection, raw, t)
                except BagError as exc:
                    self._skip(connection.topic, exc)
                    continue
                yield from sync.push(connection.topic, _header_ns(msg), msg)
            yield from sync.finish()

        for ns, msgs in matched_sets():
            missing = [p for p in partners if msgs[p] is None]
            pose = poses.near(ns, self.tol)
            if pose is None:
                missing.append(tp.odom)
            if missing:
                for p in missing:
                    self.dropped[p] = self.dropped.get(p, 0) + 1
                continue
            try:
                images = {topic: self._image(topic, msgs[topic], ns) for topic in (tp.depth, *partners)}
                rectifier = self._rectifier(infos, ns, images[tp.depth].shape, rectifiers)
                frame = self._build_frame(ns, pose, images, rectifier)
            except BagError as exc:
                self._skip(tp.depth, exc)
                continue
            self.frames += 1
            yield frame

    def _image(self, topic: str, msg, ns: int) -> np.ndarray:
        tp = self.topics
        allowed = {tp.depth: DEPTH_ENCODINGS, tp.instance: ("32SC1",), tp.category: ("32SC1",)}.get(topic)
        if allowed is not None and str(msg.encoding) not in allowed:
            raise BagError(
                f"bag {self.path}: {topic} at t={ns * 1e-9:.3f} has encoding {msg.encoding!r}, "
                f"expected one of {allowed}"
            )
        try:
            image = image_to_numpy(msg)
        except ValueError as exc:
            raise BagError(f"bag {self.path}: {topic} at t={ns * 1e-9:.3f}: {exc}") from exc
        if topic == tp.rgb and image.dtype != np.uint8:
            raise BagError(f"bag {self.path}: {topic} has encoding {msg.encoding!r}, not a colour image")
        return image

    def _rectifier(
        self, infos: StampIndex, ns: int, shape: tuple[int, int], cache: dict
    ) -> PinholeRectifier | None:
        """The rectifier onto the project's pinhole for the camera info nearest this frame (any distance)."""
        if len(infos) == 0:
            return None
        info = infos.near(ns, math.inf)
        k = intrinsics_from_info(info)
        key = (k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        if key not in cache:
            if (k.height, k.width) != tuple(shape):
                raise BagError(
                    f"bag {self.path}: camera info is {k.width}x{k.height} but the depth image is "
                    f"{shape[1]}x{shape[0]}"
                )
            camera_config_from_info(info, self.base_camera)  # warns once about distortion / rectification
            cache[key] = PinholeRectifier.from_info(info, self.base_camera)
        return cache[key]

    def _build_frame(self, ns: int, pose, images: dict[str, np.ndarray], rectifier) -> Frame:
        tp = self.topics
        depth, rgb = images[tp.depth], images[tp.rgb]
        if rgb.shape[:2] != depth.shape:
            raise BagError(
                f"bag {self.path}: colour image is {rgb.shape[1]}x{rgb.shape[0]} but depth is "
                f"{depth.shape[1]}x{depth.shape[0]} at t={ns * 1e-9:.3f}; register depth to colour first"
            )
        instance = images.get(tp.instance)
        category = images.get(tp.category)
        if rectifier is None:
            camera = replace(self.base_camera, width=depth.shape[1], height=depth.shape[0])
        else:
            camera = rectifier.config
            rgb, depth = rectifier.apply(rgb), rectifier.apply(depth)
            instance = None if instance is None else rectifier.apply(instance)
            category = None if category is None else rectifier.apply(category)
        return Frame(
            self.frames, ns, rgb, depth, np.asarray(pose, dtype=np.float64), camera, instance, category
        )


def read_frames(path: Path, **kwargs) -> Iterator[Frame]:
    """The synchronised frames of a ROS 1 ``.bag`` or a ROS 2 bag (directory, ``.db3``, ``.mcap``).

    Keyword arguments as :class:`BagFrames` (topics, camera, tolerance_s, semantics)."""
    return iter(BagFrames(path, **kwargs))


def read_poses(path: Path, topics: BagTopics = BagTopics(), skip_malformed: bool = False) -> np.ndarray:
    """(N, 3) every odometry pose of the bag (for sizing a map before the frames are read);
    ``skip_malformed``: leave out poses that cannot be decoded or are not finite instead of raising."""
    reader = _open_reader(path)
    try:
        present = _present(reader)
        _check_topic(path, present, topics.odom, ODOMETRY, "odometry", True)
        connections = [c for c in reader.connections if c.topic == topics.odom]
        poses = []
        for c, _, raw in _messages(reader, connections, path):
            try:
                poses.append(pose_from_odometry(reader.deserialize(raw, c.msgtype)))
            except Exception:  # a message rosbags cannot decode, or a non-finite pose
                if not skip_malformed:
                    raise
    finally:
        reader.close()
    return np.asarray(poses, dtype=np.float64).reshape(-1, 3)
