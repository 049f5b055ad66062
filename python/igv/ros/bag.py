"""RGB-D + pose bags: record a ROS 1 bag from the simulator, read ROS 1 / ROS 2 bags back as frames.

Only ``rosbags`` (pure Python) is used, so neither writing nor reading needs a ROS install. The topics are
the node's (``docs/robot.md``, :class:`BagTopics`): colour and depth ``sensor_msgs/Image``, the colour
camera's ``sensor_msgs/CameraInfo``, the simulator's semantic images (``32SC1``), ``nav_msgs/Odometry``
(``map`` -> ``base_link``), ``/tf`` + ``/tf_static``, the commanded ``/cmd_vel`` and the target
(``std_msgs/String``). A recorded bag also carries ``/igv/sim_episode`` (JSON: houses, index, target,
relocation, seed) so that a replay with the simulated perception backends can rebuild the same world.

Reading (:class:`BagFrames`, :func:`read_frames`) pairs every depth image with the colour (and semantic)
image nearest in ``header.stamp`` within a tolerance, and with the nearest odometry pose; frames without a
partner are dropped and counted. Unlike the node's live synchroniser (``igv.ros.sync``), which must act on
the newest frame at once, a bag reader can wait for later messages, so it keeps every frame and picks the
nearest partner rather than the first one within tolerance.
"""

from __future__ import annotations

import bisect
import json
import logging
import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ConfigDict

try:
    import rosbags  # noqa: F401  (fail at import: callers report the missing extra before any work)
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("igv.ros.bag needs rosbags: pip install 'igv[ros]'") from exc

from igv.ros import topics
from igv.ros.convert import (
    PinholeRectifier,
    camera_config_from_info,
    image_to_numpy,
    intrinsics_from_info,
    numpy_to_image_fields,
    observation_from_frame,
    pose_from_odometry,
    quaternion_from_yaw,
)
from igv.sim.observation import CameraConfig, Observation

LOG = logging.getLogger("igv.ros.bag")

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
STRING = "std_msgs/msg/String"
TWIST = "geometry_msgs/msg/Twist"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
# tf2_msgs is not in rosbags' bundled ROS 1 store; its definition is one line.
TF_MESSAGE_DEF = "geometry_msgs/TransformStamped[] transforms\n"

START_NS = 1_000_000_000  # stamp of frame 0 (ROS tools treat time 0 as "unset")
DEPTH_ENCODINGS = ("32FC1", "16UC1")


class BagError(ValueError):
    """A bag that cannot be read as RGB-D frames: missing topics, wrong types, bad encodings, corrupt file."""


class BagTopics(topics.SensorTopics):
    """Topic names of a recorded bag (the node's defaults, ``docs/robot.md``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    sim_episode: str = topics.SIM_EPISODE
    tf: str = topics.TF
    tf_static: str = topics.TF_STATIC


FRAME_MAP, FRAME_BASE, FRAME_CAMERA = "map", "base_link", "camera_link"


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


@dataclass
class RecordResult:
    """What :func:`record_bag` wrote: the bag, the frame stamps and the actions taken on each frame."""

    path: Path
    frames: int
    stamps_ns: list[int]
    actions: list[Any]  # igv.sim.env.Action issued on frame k (the last frame may have none)
    episode: dict
    prior: Path | None = None
    metrics: dict | None = None  # the episode's metrics when it ended (STOP or step budget)
    topics: dict[str, str] = field(default_factory=dict)  # topic -> message type


# --- writing -----------------------------------------------------------------------------------------------
def _ros1_typestore():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(TF_MESSAGE_DEF, TF_MESSAGE))
    return store


def _stamp(store, ns: int):
    return store.types["builtin_interfaces/msg/Time"](
        sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000)
    )


class _MessageFactory:
    """Builds ROS 1 messages of the recorder's types from numpy data (rosbags' dataclasses)."""

    def __init__(self, store) -> None:
        self.store = store
        self.t = store.types

    def header(self, seq: int, ns: int, frame_id: str):
        return self.t["std_msgs/msg/Header"](seq=seq, stamp=_stamp(self.store, ns), frame_id=frame_id)

    def image(self, header, array: np.ndarray, encoding: str):
        fields = numpy_to_image_fields(array, encoding)
        fields["data"] = np.frombuffer(fields["data"], dtype=np.uint8)
        return self.t[IMAGE](header=header, **fields)

    def camera_info(self, header, camera: CameraConfig):
        """K of the project's pinhole in ROS convention: fx = fy, principal point (W-1)/2, (H-1)/2."""
        w, h = camera.width, camera.height
        f = 0.5 * w / math.tan(0.5 * camera.hfov)
        cx, cy = 0.5 * (w - 1), 0.5 * (h - 1)
        k = np.array([f, 0, cx, 0, f, cy, 0, 0, 1], dtype=np.float64)
        p = np.array([f, 0, cx, 0, 0, f, cy, 0, 0, 0, 1, 0], dtype=np.float64)
        roi = self.t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        return self.t[CAMERA_INFO](
            header=header,
            height=h,
            width=w,
            distortion_model="plumb_bob",
            D=np.zeros(5),
            K=k,
            R=np.eye(3).ravel(),
            P=p,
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


class FrameBagWriter:
    """Writes simulator frames to a ROS 1 bag on the node's topics (one stamp per frame on every topic)."""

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
        self.store = _ros1_typestore()
        self.msgs = _MessageFactory(self.store)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            self.path.unlink()  # rosbags refuses to overwrite; a re-recorded bag replaces the old one
        self._writer = Writer(self.path)
        if compress:
            self._writer.set_compression(Writer.CompressionFormat.LZ4)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.types: dict[str, str] = {}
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
            if self.frames == 0:  # the camera's mount on the robot, latched once
                mount = m.transform(
                    m.header(0, ns, FRAME_BASE), FRAME_CAMERA, (0, 0, self.camera.mount_height), 0
                )
                self._write(tp.tf_static, TF_MESSAGE, ns, m.tf([mount]), latching=True)
            base = m.transform(
                m.header(seq, ns, FRAME_MAP), FRAME_BASE, (obs.pose[0], obs.pose[1], 0), obs.pose[2]
            )
            self._write(tp.tf, TF_MESSAGE, ns, m.tf([base]))
        self._previous = (ns, obs.pose.copy())
        self.frames += 1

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


def _make_policy(policy, setup, prior: Path | None, out: Path, seed: int, progress: bool):
    """(decide(obs) -> Action, prior path) for "igv" (the IGV-RRT agent), "spin" or a callable."""
    from igv.sim.env import MAX_TURN, Action

    if callable(policy):
        return policy, None
    if policy == "spin":
        return (lambda obs: Action(turn=MAX_TURN)), None
    if policy != "igv":
        raise ValueError(f"policy must be 'igv', 'spin' or a callable obs -> Action, got {policy!r}")
    from igv.planning.agent import AgentConfig
    from igv.planning.search import build_agent, load_or_build_prior

    prior = Path(prior) if prior else out.parent / f"prior_{setup.world_T.name}_seed{seed}.json"
    graph = load_or_build_prior(setup, prior, seed, progress)
    agent = build_agent(setup, graph, AgentConfig())
    agent.reset()
    return agent.act, prior


def record_bag(
    houses: str | None,
    index: int,
    target: str,
    relocation: float,
    seed: int,
    out: Path,
    *,
    steps: int | None = None,
    policy: str | Callable[[Observation], Any] = "igv",
    prior: Path | None = None,
    depth_encoding: str = "32FC1",
    semantics: bool = True,
    tf: bool = True,
    control_period_s: float = 0.5,
    topics: BagTopics = BagTopics(),
    compress: bool = False,
    progress: bool = False,
) -> RecordResult:
    """Drives one simulated episode and writes it as a ROS 1 bag at ``out``.

    The world and episode are ``igv.planning.search.make_setup(houses, index, target, relocation, seed)``
    (``houses`` None: the bundled sample), exactly what ``igv search`` and the sim bridge use. Frame k is
    the observation after k actions, stamped ``START_NS + k * control_period_s``; the action taken on it
    goes to ``/cmd_vel`` with the same stamp (``forward / dt``, ``turn / dt``, as the node publishes).
    ``policy``: "igv" (the IGV-RRT agent with the simulated backends; its prior scene graph is loaded from
    or built into ``prior``, default next to the bag), "spin" (30-degree turns in place, no prior), or a
    callable obs -> Action. ``steps``: frames to record (None: until STOP or the 500-step budget).
    ``depth_encoding``: "32FC1" metres (lossless) or "16UC1" millimetres."""
    from tqdm import tqdm

    from igv.planning.search import make_setup
    from igv.sim.env import MAX_STEPS, make_env

    if steps is not None and steps < 1:
        raise ValueError(f"steps must be >= 1 (frames to record) or None, got {steps}")
    if not control_period_s > 0:
        raise ValueError(f"control_period_s must be > 0, got {control_period_s}")
    out = Path(out)
    setup = make_setup(houses, index, target, relocation, seed)
    decide, prior_path = _make_policy(policy, setup, prior, out, seed, progress)
    budget = MAX_STEPS if steps is None else max(steps - 1, 1)
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=budget)
    category = setup.episode.object_category
    sim = {"houses": houses, "index": index, "target": category, "relocation": relocation, "seed": seed}
    dt_ns = int(round(control_period_s * 1e9))
    stamps, actions, metrics = [], [], None
    with FrameBagWriter(out, setup.camera, topics, depth_encoding, semantics, tf, compress) as writer:
        writer.write_latched(topics.target, category)
        writer.write_latched(topics.sim_episode, json.dumps(sim))
        obs, done = env.reset(), False
        limit = steps or MAX_STEPS + 1
        with tqdm(total=limit, desc="record", disable=not progress, leave=False) as bar:
            while True:
                ns = START_NS + len(stamps) * dt_ns
                writer.write_frame(obs, ns)
                stamps.append(ns)
                bar.update(1)
                if done or len(stamps) >= limit:
                    break
                action = decide(obs)
                actions.append(action)
                writer.write_command(ns, action.forward / control_period_s, action.turn / control_period_s)
                obs, done, info = env.step(action)
                if action.stop:
                    metrics = info["metrics"]
                    break
                if done:
                    metrics = info["metrics"]
        types = dict(writer.types)
    return RecordResult(
        out, len(stamps), stamps, actions, setup.episode.to_dict(), prior_path, metrics, types
    )


# --- reading -----------------------------------------------------------------------------------------------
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


class _Nearest:
    """Stamped values sorted by stamp; ``near(ns, tol)`` is the one closest to ``ns`` within ``tol``."""

    def __init__(self, entries: list[tuple[int, Any]]) -> None:
        entries.sort(key=lambda e: e[0])
        self.stamps = [s for s, _ in entries]
        self.values = [v for _, v in entries]

    def near(self, ns: int, tol: int) -> Any | None:
        i = bisect.bisect_left(self.stamps, ns)
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(self.stamps) and abs(self.stamps[j] - ns) <= tol:
                if best is None or abs(self.stamps[j] - ns) < abs(self.stamps[best] - ns):
                    best = j
        return None if best is None else self.values[best]

    def __len__(self) -> int:
        return len(self.stamps)


class _ImageSync:
    """Pairs each depth message with the partner topics' message nearest in stamp, looking ahead.

    A depth message is decided once every partner has shown a stamp beyond ``stamp + tol`` (nothing
    closer can still come), or the bag has moved ``max_wait`` past it (a stalled partner must not make
    the reader buffer the whole bag), or the bag has ended."""

    def __init__(self, driver: str, partners: list[str], tol: int, max_wait: int) -> None:
        self.driver, self.partners, self.tol, self.max_wait = driver, partners, tol, max_wait
        self.pending: deque[tuple[int, Any]] = deque()
        self.buffers: dict[str, deque[tuple[int, Any]]] = {p: deque() for p in partners}
        self.latest = {p: -math.inf for p in partners}
        self.newest = -math.inf

    def push(self, topic: str, ns: int, msg) -> Iterator[tuple[int, dict[str, Any]]]:
        if topic == self.driver:
            self.pending.append((ns, msg))
        else:
            self.buffers[topic].append((ns, msg))
            self.latest[topic] = max(self.latest[topic], ns)
        self.newest = max(self.newest, ns)
        yield from self._decide(final=False)

    def finish(self) -> Iterator[tuple[int, dict[str, Any]]]:
        yield from self._decide(final=True)

    def _decide(self, final: bool) -> Iterator[tuple[int, dict[str, Any]]]:
        while self.pending:
            ns, msg = self.pending[0]
            waiting = any(self.latest[p] <= ns + self.tol for p in self.partners)
            if waiting and not final and self.newest - ns < self.max_wait:
                return
            self.pending.popleft()
            matched = {self.driver: msg}
            for p in self.partners:
                buffer = self.buffers[p]
                while buffer and buffer[0][0] < ns - self.tol:  # too old for this and every later frame
                    buffer.popleft()
                best = min(buffer, key=lambda e: abs(e[0] - ns), default=None)
                matched[p] = best[1] if best is not None and abs(best[0] - ns) <= self.tol else None
            yield ns, matched


class BagFrames:
    """The synchronised RGB-D frames of a ROS 1 or ROS 2 bag; iterate for :class:`Frame` objects.

    camera: the base camera (mount height, depth range; also the intrinsics when the bag has no
    CameraInfo); tolerance_s: how far apart in stamp the images and the pose of one frame may be;
    semantics: True requires the semantic images, False ignores them, None uses them when present.
    After iterating, ``dropped`` counts the depth frames dropped per missing partner."""

    def __init__(
        self,
        path: Path,
        topics: BagTopics = BagTopics(),
        camera: CameraConfig | None = None,
        tolerance_s: float = 0.02,
        semantics: bool | None = None,
        max_wait_s: float = 2.0,
    ) -> None:
        if not tolerance_s >= 0:
            raise ValueError(f"tolerance_s must be >= 0, got {tolerance_s}")
        self.path = Path(path)
        self.topics = topics
        self.base_camera = camera or CameraConfig()
        self.tol = int(round(tolerance_s * 1e9))
        self.max_wait = int(round(max_wait_s * 1e9))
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

    def __iter__(self) -> Iterator[Frame]:
        self.dropped, self.frames = {}, 0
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

    def _read_small(self, reader) -> tuple[_Nearest, _Nearest]:
        """First pass over the small messages: every odometry pose and camera info, by header stamp."""
        tp = self.topics
        wanted = {tp.odom, tp.camera_info} if self.has_info else {tp.odom}
        connections = [c for c in reader.connections if c.topic in wanted]
        poses, infos = [], []
        for connection, t, raw in _messages(reader, connections, self.path):
            msg = self._deserialize(reader, connection, raw, t)
            ns = _header_ns(msg)
            if connection.topic == tp.odom:
                try:
                    poses.append((ns, pose_from_odometry(msg)))
                except ValueError as exc:
                    raise BagError(f"bag {self.path}: {tp.odom} at t={ns * 1e-9:.3f}: {exc}") from exc
            else:
                infos.append((ns, msg))
        if not poses:
            raise BagError(f"bag {self.path}: odometry topic {tp.odom!r} has no messages")
        return _Nearest(poses), _Nearest(infos)

    def _frames(self, reader, poses: _Nearest, infos: _Nearest) -> Iterator[Frame]:
        tp = self.topics
        partners = [tp.rgb] + ([tp.instance, tp.category] if self.has_semantics else [])
        sync = _ImageSync(tp.depth, partners, self.tol, self.max_wait)
        connections = [c for c in reader.connections if c.topic in (tp.depth, *partners)]
        rectifiers: dict[tuple, PinholeRectifier] = {}

        def matched_sets() -> Iterator[tuple[int, dict[str, Any]]]:
            for connection, t, raw in _messages(reader, connections, self.path):
                msg = self._deserialize(reader, connection, raw, t)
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
            images = {topic: self._image(topic, msgs[topic], ns) for topic in (tp.depth, *partners)}
            rectifier = self._rectifier(infos, ns, images[tp.depth].shape, rectifiers)
            frame = self._build_frame(ns, pose, images, rectifier)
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
        self, infos: _Nearest, ns: int, shape: tuple[int, int], cache: dict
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


def read_poses(path: Path, topics: BagTopics = BagTopics()) -> np.ndarray:
    """(N, 3) every odometry pose of the bag (for sizing a map before the frames are read)."""
    reader = _open_reader(path)
    try:
        present = _present(reader)
        _check_topic(path, present, topics.odom, ODOMETRY, "odometry", True)
        connections = [c for c in reader.connections if c.topic == topics.odom]
        poses = [
            pose_from_odometry(reader.deserialize(raw, c.msgtype))
            for c, _, raw in _messages(reader, connections, path)
        ]
    finally:
        reader.close()
    return np.asarray(poses, dtype=np.float64).reshape(-1, 3)
