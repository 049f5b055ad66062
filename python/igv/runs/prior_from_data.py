"""The prior from a robot's own exploration: a recorded bag or a folder of RGB-D frames -> scene graph.

Three sources feed one pipeline (:class:`igv.runs.prior.PriorPipeline`): the simulator's tour
(``igv prior build --index``), a ROS 1 / ROS 2 bag (``--bag``, the topics of ``docs/robot.md``) and a
folder of frames (``--frames``, layout below). Each frame (``Observation``: depth, pose, camera) is
labelled by the backend of :func:`make_prior_labeller` (GroundingDINO + SAM over an anchor vocabulary,
or the simulator's ground-truth labeller when the frames come from the simulator and carry its semantic
images), its masked depth becomes labelled points in the map frame, and the existing PCL clustering and
merging turn them into anchors; rooms are segmented from the free space the exploration observed and
named from their anchors; the graph is written with its format version and provenance.

A frame whose depth or pose is missing or malformed is skipped with a warning that names the file and
the frame, and counted (``strict=True`` turns the first one into an error); a source whose every frame
is skipped, a bag without the needed topics (the error lists the topics it has) or an unreadable poses
file fails before anything is written.

Frames folder layout (``docs/prior.md``)::

    DIR/poses.json           camera intrinsics and one entry per frame (below)
    DIR/rgb/000000.png       8-bit RGB (or grey) PNG
    DIR/depth/000000.png     16-bit PNG, depth_scale metres per unit (default 0.001: millimetres), 0 = none
    DIR/depth/000000.npy     ... or float32 (H, W) metres, NaN / 0 = no return
    DIR/instance/000000.npy  optional, int32 (H, W): the simulator's instance ids (sim labeller only)
    DIR/category/000000.npy  optional, int32 (H, W): the simulator's category ids

    poses.json = {
      "format": "igv-rgbd-frames", "version": 1,
      "camera": {"width": 160, "height": 120, "fx": 96.6, "fy": 96.6, "cx": 79.5, "cy": 59.5,
                 "mount_height": 0.88, "min_depth": 0.5, "max_depth": 5.0},
      "depth_scale": 0.001,
      "sim_episode": {"houses": null, "index": 7, "seed": 0},           (optional: simulator frames)
      "frames": [{"rgb": "rgb/000000.png", "depth": "depth/000000.png", "pose": [x, y, yaw],
                  "stamp": 0.0, "instance": "instance/000000.npy", "category": "category/000000.npy"}]
    }

``pose`` is the robot's (x, y, yaw) in the map frame (metres, radians, REP 103: x forward, z up); the
camera sits ``mount_height`` above it, looking along yaw, level (the project's camera model). K follows
the ROS convention (pixel centres at integers, so a centred principal point is (W-1)/2); a K that is not
the project's square centred pinhole is resampled onto it (``igv.ros.convert.PinholeRectifier``).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from igv.config import DetectorConfig
from igv.core.observation import CameraConfig, Observation
from igv.runs.prior import PriorBuildConfig, PriorPipeline

LOG = logging.getLogger("igv.prior")

FRAMES_FORMAT = "igv-rgbd-frames"
FRAMES_VERSION = 1
POSES_FILE = "poses.json"
LABELLERS = ("auto", "sim", "grounded-sam")
SOURCES = ("bag", "frames")
MAP_RESOLUTION = 0.05  # the grid of the observed occupancy (segmented rooms), as the simulator's


class PriorSourceError(ValueError):
    """A bag or frames folder that cannot give a prior (names the file and the item)."""


@dataclass
class SourceFrame:
    """One frame of a source: the observation (a ``SimObservation`` when it carries the simulator's
    semantic images), its camera config and how warnings name it."""

    obs: Observation
    camera: CameraConfig
    name: str


# --------------------------------------------------------------------------------------------------
# Frames folder: writing (the simulator's tour) and reading


class FramesFolderWriter:
    """Writes observations as a frames folder (module docstring); ``poses.json`` on :meth:`close`.

    depth_format: "png" (16-bit millimetres, the common RGB-D format; 1 mm steps) or "npy" (float32
    metres, lossless); semantics: also write the simulator's instance / category layers."""

    def __init__(
        self,
        folder: Path,
        camera: CameraConfig,
        depth_format: str = "png",
        semantics: bool = True,
        sim_episode: dict | None = None,
    ) -> None:
        if depth_format not in ("png", "npy"):
            raise ValueError(f"depth_format must be 'png' or 'npy', got {depth_format!r}")
        self.folder = Path(folder)
        self.camera, self.depth_format, self.semantics = camera, depth_format, semantics
        self.sim_episode = sim_episode
        self.entries: list[dict[str, Any]] = []
        dirs = ("rgb", "depth", "instance", "category") if semantics else ("rgb", "depth")
        for sub in dirs:
            (self.folder / sub).mkdir(parents=True, exist_ok=True)

    def write_frame(self, obs: Observation, stamp: float) -> None:
        from PIL import Image

        k = len(self.entries)
        entry: dict[str, Any] = {"rgb": f"rgb/{k:06d}.png", "stamp": float(stamp)}
        Image.fromarray(np.ascontiguousarray(obs.rgb)).save(self.folder / entry["rgb"])
        if self.depth_format == "png":
            entry["depth"] = f"depth/{k:06d}.png"
            mm = np.where(np.isfinite(obs.depth), np.round(obs.depth * 1000.0), 0.0)
            Image.fromarray(np.clip(mm, 0, 65535).astype(np.uint16)).save(self.folder / entry["depth"])
        else:
            entry["depth"] = f"depth/{k:06d}.npy"
            np.save(self.folder / entry["depth"], obs.depth.astype(np.float32))
        if self.semantics:
            for layer in ("instance", "category"):
                entry[layer] = f"{layer}/{k:06d}.npy"
                np.save(self.folder / entry[layer], getattr(obs, layer).astype(np.int32))
        entry["pose"] = [float(v) for v in obs.pose]
        self.entries.append(entry)

    def close(self) -> Path:
        c = self.camera
        f = 0.5 * c.width / math.tan(0.5 * c.hfov)
        doc: dict[str, Any] = {
            "format": FRAMES_FORMAT,
            "version": FRAMES_VERSION,
            "camera": {
                "width": c.width,
                "height": c.height,
                "fx": f,
                "fy": f,
                "cx": 0.5 * (c.width - 1),
                "cy": 0.5 * (c.height - 1),
                "mount_height": c.mount_height,
                "min_depth": c.min_depth,
                "max_depth": c.max_depth,
            },
            "depth_scale": 0.001,
        }
        if self.sim_episode is not None:
            doc["sim_episode"] = self.sim_episode
        doc["frames"] = self.entries
        path = self.folder / POSES_FILE
        path.write_text(json.dumps(doc, indent=1))
        return path


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class FramesSource:
    """The frames of a folder (module docstring). The poses file is read and checked at construction
    (a bad camera block or frame list fails naming the file and the field); a bad frame entry or a
    missing / unreadable image is skipped while iterating, counted in ``skipped`` and described in
    ``warnings``."""

    kind = "frames"

    def __init__(self, folder: Path, camera: CameraConfig | None = None) -> None:
        from igv.ros.convert import Intrinsics, PinholeRectifier

        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise PriorSourceError(f"frames folder {self.folder} does not exist or is not a folder")
        self.poses_path = self.folder / POSES_FILE
        if not self.poses_path.is_file():
            raise PriorSourceError(f"frames folder {self.folder} has no {POSES_FILE} (camera and poses)")
        try:
            doc = json.loads(self.poses_path.read_text())
        except json.JSONDecodeError as exc:
            raise PriorSourceError(
                f"{self.poses_path}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})"
            ) from None
        if not isinstance(doc, dict):
            raise PriorSourceError(f"{self.poses_path}: expected a JSON object")
        if doc.get("format", FRAMES_FORMAT) != FRAMES_FORMAT:
            raise PriorSourceError(f"{self.poses_path}: field 'format': expected {FRAMES_FORMAT!r}")
        if doc.get("version", FRAMES_VERSION) != FRAMES_VERSION:
            raise PriorSourceError(
                f"{self.poses_path}: field 'version': {doc.get('version')!r} is not supported "
                f"(this igv reads {FRAMES_VERSION})"
            )
        cam = doc.get("camera")
        if not isinstance(cam, dict):
            raise PriorSourceError(f"{self.poses_path}: field 'camera': missing or not an object")
        for key in ("width", "height", "fx", "fy", "cx", "cy"):
            if not _number(cam.get(key)) or not math.isfinite(cam[key]):
                raise PriorSourceError(f"{self.poses_path}: field 'camera.{key}': missing or not a number")
        base = camera or CameraConfig()
        try:
            self.intrinsics = Intrinsics(
                int(cam["width"]), int(cam["height"]), cam["fx"], cam["fy"], cam["cx"], cam["cy"]
            )
            overrides = {k: float(cam[k]) for k in ("mount_height", "min_depth", "max_depth") if k in cam}
            self.rectifier = PinholeRectifier(self.intrinsics, replace(base, **overrides))
        except (TypeError, ValueError) as exc:
            raise PriorSourceError(f"{self.poses_path}: field 'camera': {exc}") from None
        self.camera = self.rectifier.config
        scale = doc.get("depth_scale", 0.001)
        if not _number(scale) or not scale > 0:
            raise PriorSourceError(f"{self.poses_path}: field 'depth_scale': expected a number > 0")
        self.depth_scale = float(scale)
        frames = doc.get("frames")
        if not isinstance(frames, list):
            raise PriorSourceError(f"{self.poses_path}: field 'frames': missing or not a list")
        if not frames:
            raise PriorSourceError(f"{self.poses_path}: field 'frames': the list is empty")
        self.entries = frames
        # The simulator's labeller needs both semantic layers in every frame.
        self.has_semantics = all(isinstance(e, dict) and "instance" in e and "category" in e for e in frames)
        self.sim_episode = doc.get("sim_episode")
        self.location = str(self.folder.resolve())
        self.skipped: dict[str, int] = {}
        self.warnings: list[str] = []

    @property
    def total(self) -> int:
        return len(self.entries)

    def poses(self) -> np.ndarray:
        """(N, 3) the finite poses of the file (the extent of the map grid)."""
        out = []
        for e in self.entries:
            pose = e.get("pose") if isinstance(e, dict) else None
            if (
                isinstance(pose, list)
                and len(pose) == 3
                and all(_number(v) and math.isfinite(v) for v in pose)
            ):
                out.append(pose)
        return np.asarray(out, dtype=np.float64).reshape(-1, 3)

    def _skip(self, reason: str, message: str) -> None:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1
        self.warnings.append(message)
        LOG.warning("%s (skipped)", message)

    def __iter__(self) -> Iterator[SourceFrame]:
        self.skipped, self.warnings = {}, []
        for i, entry in enumerate(self.entries):
            where = f"{self.poses_path} frames[{i}]"
            try:
                yield self._frame(i, entry, where)
            except _FrameProblem as problem:
                self._skip(problem.reason, f"{where}: {problem}")

    def _frame(self, i: int, entry: Any, where: str) -> SourceFrame:
        from igv.ros.convert import observation_from_frame

        if not isinstance(entry, dict):
            raise _FrameProblem("entry", "expected an object with rgb, depth and pose")
        pose = entry.get("pose")
        if not (isinstance(pose, list) and len(pose) == 3 and all(_number(v) for v in pose)):
            raise _FrameProblem("pose", f"field 'pose': expected [x, y, yaw], got {pose!r}")
        if not all(math.isfinite(v) for v in pose):
            raise _FrameProblem("pose", f"field 'pose': values must be finite, got {pose!r}")
        stamp = entry.get("stamp", 0.0)
        stamp = float(stamp) if _number(stamp) and math.isfinite(stamp) else 0.0
        rgb = self._rgb(entry)
        depth = self._depth(entry)
        if depth.shape != rgb.shape[:2]:
            raise _FrameProblem(
                "depth",
                f"depth {entry['depth']} is {depth.shape[1]}x{depth.shape[0]} but rgb {entry['rgb']} is "
                f"{rgb.shape[1]}x{rgb.shape[0]}",
            )
        k = self.intrinsics
        if depth.shape != (k.height, k.width):
            raise _FrameProblem(
                "depth",
                f"depth {entry['depth']} is {depth.shape[1]}x{depth.shape[0]}, camera {k.width}x{k.height}",
            )
        cam = self.camera
        depth = np.where((depth >= cam.min_depth) & (depth <= cam.max_depth), depth, np.nan).astype(
            np.float32
        )
        instance = self._layer(entry, "instance", depth.shape)
        category = self._layer(entry, "category", depth.shape)
        if (instance is None) != (category is None):
            instance = category = None
        r = self.rectifier
        rgb, depth = r.apply(rgb), r.apply(depth)
        if instance is not None:
            instance, category = r.apply(instance), r.apply(category)
        obs = observation_from_frame(
            rgb, depth, np.asarray(pose), cam, instance, category, step=i, stamp=stamp
        )
        return SourceFrame(obs, cam, where)

    def _file(self, entry: dict, key: str) -> Path:
        name = entry.get(key)
        if not isinstance(name, str) or not name:
            raise _FrameProblem(key, f"field '{key}': missing (a file name relative to {self.folder})")
        path = self.folder / name
        if not path.is_file():
            raise _FrameProblem(key, f"{key} file {path} is missing")
        return path

    def _rgb(self, entry: dict) -> np.ndarray:
        from PIL import Image

        path = self._file(entry, "rgb")
        try:
            with Image.open(path) as image:
                rgb = np.asarray(image.convert("RGB"), dtype=np.uint8)
        except (OSError, ValueError) as exc:
            raise _FrameProblem("rgb", f"rgb file {path} cannot be read: {exc}") from None
        return rgb

    def _depth(self, entry: dict) -> np.ndarray:
        path = self._file(entry, "depth")
        if path.suffix == ".npy":
            try:
                depth = np.load(path, allow_pickle=False)
            except (OSError, ValueError) as exc:
                raise _FrameProblem("depth", f"depth file {path} cannot be read: {exc}") from None
            if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
                raise _FrameProblem(
                    "depth",
                    f"depth file {path}: expected float (H, W) metres, got {depth.dtype} {depth.shape}",
                )
            depth = depth.astype(np.float32)
        elif path.suffix == ".png":
            from PIL import Image

            try:
                with Image.open(path) as image:
                    raw = np.asarray(image)
            except (OSError, ValueError) as exc:
                raise _FrameProblem("depth", f"depth file {path} cannot be read: {exc}") from None
            if raw.ndim != 2 or raw.dtype not in (np.uint16, np.int32, np.uint8):
                raise _FrameProblem(
                    "depth",
                    f"depth file {path}: expected a 16-bit single-channel PNG, got {raw.dtype} {raw.shape}",
                )
            if raw.dtype == np.uint8:
                raise _FrameProblem("depth", f"depth file {path} is an 8-bit PNG; depth needs 16 bits")
            depth = raw.astype(np.float32) * np.float32(self.depth_scale)
            depth[raw == 0] = np.nan
        else:
            raise _FrameProblem(
                "depth", f"depth file {path}: expected .png (16-bit) or .npy (float32 metres)"
            )
        depth[~(np.isfinite(depth) & (depth > 0))] = np.nan
        return depth

    def _layer(self, entry: dict, key: str, shape) -> np.ndarray | None:
        if key not in entry:
            return None
        path = self._file(entry, key)
        try:
            layer = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise _FrameProblem(key, f"{key} file {path} cannot be read: {exc}") from None
        if layer.shape != shape or not np.issubdtype(layer.dtype, np.integer):
            raise _FrameProblem(
                key, f"{key} file {path}: expected int (H, W) = {shape}, got {layer.dtype} {layer.shape}"
            )
        return layer.astype(np.int32)


class _FrameProblem(Exception):
    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


# --------------------------------------------------------------------------------------------------
# Bags


class BagSource:
    """The synchronised frames of a ROS 1 / ROS 2 bag on the node's topics (``igv.ros.bag_reader``), with
    malformed messages skipped and counted. Fails at construction when the bag cannot be opened or lacks
    the depth, colour or odometry topic (the error lists the topics it has)."""

    kind = "bag"

    def __init__(
        self,
        path: Path,
        camera: CameraConfig | None = None,
        tolerance_s: float = 0.05,
        topics=None,
    ) -> None:
        from igv.ros.bag_reader import BagFrames, BagTopics, read_latched_string

        self.path = Path(path)
        self.topics = topics or BagTopics()
        self.frames = BagFrames(
            self.path, self.topics, camera=camera, tolerance_s=tolerance_s, skip_malformed=True
        )
        text = read_latched_string(self.path, self.topics.sim_episode)
        self.sim_episode = None
        if text:
            try:
                self.sim_episode = json.loads(text)
            except json.JSONDecodeError:
                LOG.warning("bag %s: %s is not JSON; ignored", self.path, self.topics.sim_episode)
        self.location = str(self.path.resolve())
        self.has_semantics = self.frames.has_semantics

    @property
    def total(self) -> int:
        return self.frames.depth_messages

    @property
    def skipped(self) -> dict[str, int]:
        """Frames lost, by reason: "pose" / "rgb" / "semantics" (no partner within the tolerance, e.g.
        its odometry message was non-finite and skipped) and "image" (a depth frame that could not be
        decoded or converted). Undecodable messages of other topics are in ``warnings``; the frames
        they cost are counted under their partner's reason."""
        tp = self.topics
        names = {tp.odom: "pose", tp.rgb: "rgb", tp.instance: "semantics", tp.category: "semantics"}
        out: dict[str, int] = {}
        for topic, n in self.frames.dropped.items():
            reason = names.get(topic, topic)
            out[reason] = out.get(reason, 0) + n
        if self.frames.skipped.get(tp.depth):
            out["image"] = self.frames.skipped[tp.depth]
        return out

    @property
    def warnings(self) -> list[str]:
        return list(self.frames.warnings)

    def poses(self) -> np.ndarray:
        from igv.ros.bag_reader import read_poses

        return read_poses(self.path, self.topics, skip_malformed=True)

    def __iter__(self) -> Iterator[SourceFrame]:
        for frame in self.frames:
            stamp = frame.stamp_ns * 1e-9
            yield SourceFrame(
                frame.observation(), frame.camera, f"bag {self.path} frame {frame.index} (t={stamp:.3f} s)"
            )


# --------------------------------------------------------------------------------------------------
# Labellers


def default_vocabulary() -> list[str]:
    """The anchor categories the project uses: the furniture and object types of the ProcTHOR vocabulary
    (``igv.knowledge.categories``; structure such as doors and windows is never an anchor)."""
    from igv.knowledge.categories import PROCTHOR_FURNITURE_TYPES, PROCTHOR_OBJECT_TYPES

    return list(PROCTHOR_FURNITURE_TYPES) + list(PROCTHOR_OBJECT_TYPES)


def read_vocabulary(spec: str | None) -> list[str]:
    """``None``: the default; a path to a text file (one category a line, # comments) or a JSON list;
    otherwise a comma-separated list of categories."""
    if spec is None:
        return default_vocabulary()
    path = Path(spec)
    if path.is_file():
        text = path.read_text()
        if path.suffix == ".json":
            try:
                words = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ValueError(f"vocabulary {path}: not valid JSON ({exc.msg})") from None
            if not isinstance(words, list) or not all(isinstance(w, str) for w in words):
                raise ValueError(f"vocabulary {path}: expected a JSON list of category names")
        else:
            words = [line.split("#", 1)[0].strip() for line in text.splitlines()]
    elif path.suffix in (".txt", ".json") or "/" in spec:
        raise ValueError(f"vocabulary file {path} does not exist")
    else:
        words = spec.split(",")
    words = list(dict.fromkeys(w.strip() for w in words if w.strip()))
    if not words:
        raise ValueError(f"vocabulary {spec!r} names no category")
    return words


def make_prior_labeller(
    kind: str,
    *,
    camera: CameraConfig,
    detector: DetectorConfig | None = None,
    vocabulary: Sequence[str] | None = None,
    world=None,
    noise=None,
    label_range: float = 4.0,
):
    """(labeller, categories its ids index, categories to ignore) for ``kind``.

    ``sim``: the simulator's ground-truth labeller of ``world`` (it reads the frames' semantic images);
    ``grounded-sam``: GroundingDINO + SAM over ``vocabulary`` (default :func:`default_vocabulary`),
    the detector built by the backend factory from ``detector`` (its local model directories)."""
    if kind == "sim":
        from igv.sim.labeller import SimSemanticLabeller
        from igv.sim.world import STRUCTURE_CATEGORIES

        if world is None:
            raise ValueError("the simulator's labeller needs the simulated house (houses / index)")
        labeller = SimSemanticLabeller(world, camera, noise, max_range=label_range)
        return labeller, list(world.categories), tuple(STRUCTURE_CATEGORIES)
    if kind == "grounded-sam":
        from igv.perception.grounded_sam_labeller import GroundedSamLabeller
        from igv.runs.backends import make_detector

        if detector is None or detector.kind != "grounded-sam":
            raise ValueError("the grounded-sam labeller needs a grounded-sam detector config (model dirs)")
        words = list(vocabulary or default_vocabulary())
        gd = make_detector(detector, camera=camera)
        labeller = GroundedSamLabeller(gd, words, max_range=label_range)
        return labeller, words, ()
    raise ValueError(f"labeller must be one of {LABELLERS[1:]}, got {kind!r}")


# --------------------------------------------------------------------------------------------------
# The build


@dataclass
class DataPriorReport:
    """What :func:`build_prior_from_data` did: the source, frames read, used and skipped (per reason)."""

    source: str
    location: str
    labeller: str
    frames_read: int = 0
    frames_used: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def frames_skipped(self) -> int:
        return sum(self.skipped.values())


def open_source(
    bag: Path | None = None,
    frames: Path | None = None,
    camera: CameraConfig | None = None,
    tolerance_s: float = 0.05,
):
    """The :class:`BagSource` or :class:`FramesSource` named (exactly one)."""
    if (bag is None) == (frames is None):
        raise ValueError("give exactly one source: a bag or a frames folder")
    if bag is not None:
        return BagSource(bag, camera=camera, tolerance_s=tolerance_s)
    return FramesSource(frames, camera=camera)


def sim_world(source, houses: str | None = None, index: int | None = None):
    """The simulated house a source was recorded in (its ``sim_episode``), with explicit overrides;
    None when neither says."""
    from igv.sim.procthor import load_procthor

    episode = dict(source.sim_episode or {})
    if houses is not None:
        episode["houses"] = houses
    if index is not None:
        episode["index"] = index
    if "index" not in episode:
        return None, episode
    return load_procthor(episode.get("houses"), index=int(episode["index"])), episode


def resolve_labeller(kind: str, detector: DetectorConfig | None, simulated: bool) -> str:
    """``auto``: grounded-sam when its model directories are given, else the simulator's labeller when
    the frames come from the simulator (semantic images and a known house)."""
    if kind not in LABELLERS:
        raise ValueError(f"labeller must be one of {LABELLERS}, got {kind!r}")
    if kind != "auto":
        return kind
    if detector is not None and detector.kind == "grounded-sam":
        return "grounded-sam"
    if simulated:
        return "sim"
    raise ValueError(
        "no labelling backend: give --grounding-model DIR and --sam-model DIR (GroundingDINO + SAM), or "
        "frames recorded in the simulator (with semantic images and the house) for the simulator's labeller"
    )


def data_grid(poses: np.ndarray, camera: CameraConfig, resolution: float = MAP_RESOLUTION):
    """The grid of the observed occupancy: the trajectory's extent grown by the camera's range, its
    origin on a multiple of the resolution (cell edges on the map frame's metre lattice, as the
    simulator's grids: the room segmentation of the free space depends on where the cell edges fall)."""
    from igv import native_core

    if len(poses) == 0:
        raise PriorSourceError("the source has no finite pose: nothing to build a map on")
    xy = poses[:, :2]
    margin = camera.max_depth + 0.5
    lo = np.floor((xy.min(axis=0) - margin) / resolution) * resolution
    hi = xy.max(axis=0) + margin
    size = hi - lo
    return native_core().mapping.Grid2D.covering(
        float(lo[0]), float(lo[1]), float(size[0]), float(size[1]), resolution
    )


def build_prior_from_data(
    source,
    *,
    labeller: str = "auto",
    detector: DetectorConfig | None = None,
    vocabulary: Sequence[str] | None = None,
    config: PriorBuildConfig | None = None,
    houses: str | None = None,
    index: int | None = None,
    embedder=None,
    strict: bool = False,
    progress: bool = False,
):
    """Label and fuse every ``config.frame_stride``-th frame of ``source`` (a :class:`BagSource` or
    :class:`FramesSource`) into a scene graph with segmented rooms; returns (graph, report).

    labeller: ``auto`` / ``sim`` / ``grounded-sam`` (:func:`resolve_labeller`); detector: the run
    config's detector section (model directories, thresholds) for grounded-sam; houses / index: the
    simulated house for the simulator's labeller when the source does not name it; embedder: names
    the segmented rooms from their anchors; strict: a skipped frame is an error."""
    from tqdm import tqdm

    cfg = config or PriorBuildConfig(rooms="segmented")
    if cfg.rooms != "segmented":
        raise ValueError(
            "a bag or frames folder has no room polygons: rooms are segmented from the observed free space"
        )
    world, episode = (None, {})
    has_semantics = source.has_semantics
    want_sim = labeller == "sim" or (
        labeller == "auto" and not (detector and detector.kind == "grounded-sam")
    )
    if want_sim and has_semantics:
        world, episode = sim_world(source, houses, index)
    kind = resolve_labeller(labeller, detector, simulated=world is not None)
    if kind == "sim" and world is None:
        raise ValueError(
            f"the simulator's labeller needs the simulated house: {source.location} names none "
            "(no sim_episode); pass --index (and --houses)"
        )
    if kind == "sim" and not has_semantics:
        raise ValueError(
            f"the simulator's labeller reads the semantic images, but {source.location} has none"
        )
    grid = data_grid(source.poses(), cfg.camera)
    report = DataPriorReport(source.kind, source.location, kind)
    pipeline: PriorPipeline | None = None
    words: list[str] = []
    camera: CameraConfig | None = None
    bar = tqdm(
        total=source.total or None,
        desc=f"prior {source.kind}",
        unit="frame",
        disable=not progress,
        leave=False,
    )
    try:
        for frame in source:
            bar.update(1)
            report.frames_read += 1
            if pipeline is None:
                camera = frame.camera
                lab, categories, ignore = make_prior_labeller(
                    kind,
                    camera=camera,
                    detector=detector,
                    vocabulary=vocabulary,
                    world=world,
                    noise=cfg.noise,
                    label_range=cfg.label_range,
                )
                words = [c for c in categories if c not in ignore]
                pipeline = PriorPipeline(
                    categories, lab, camera, grid, cfg, ignore, seen_pixels=kind == "sim"
                )
            if frame.camera != camera:
                _skip_or_fail(
                    source,
                    report,
                    strict,
                    "camera",
                    f"{frame.name}: the camera changed ({frame.camera} after {camera})",
                )
                continue
            if kind == "sim" and not hasattr(frame.obs, "instance"):
                _skip_or_fail(source, report, strict, "semantics", f"{frame.name}: no semantic images")
                continue
            if pipeline.add(frame.obs):
                report.frames_used += 1
            if strict and source.warnings:
                raise PriorSourceError(f"{source.warnings[0]} (--strict: no frame may be skipped)")
    finally:
        bar.close()
    for reason, n in source.skipped.items():
        report.skipped[reason] = report.skipped.get(reason, 0) + n
    report.warnings = source.warnings + report.warnings
    if strict and report.frames_skipped:
        first = report.warnings[0] if report.warnings else f"{report.skipped}"
        raise PriorSourceError(f"{first} (--strict: no frame may be skipped)")
    if pipeline is None:
        raise PriorSourceError(
            f"{source.location}: no usable frame (skipped: {report.skipped or 'none'}); "
            + (f"first problem: {report.warnings[0]}" if report.warnings else "the source is empty")
        )
    pipeline.skipped = report.frames_skipped
    model_dirs: dict[str, str | None] = {}
    if kind == "grounded-sam":
        model_dirs = {
            "grounding": str(Path(detector.grounding_weights).resolve()),
            "sam": str(Path(detector.sam_weights).resolve()),
        }
    metadata: dict[str, Any] = {"source": {"kind": source.kind, "location": source.location}}
    if world is not None:
        metadata.update(
            house=world.name,
            house_index=int(episode["index"]),
            house_source=f"{episode.get('houses') or 'bundled'}#{int(episode['index'])}",
            seed=episode.get("seed"),
        )
    metadata.update(pipeline.metadata())
    metadata["frames"]["skipped_by_reason"] = dict(report.skipped)
    if kind == "sim":
        metadata["noise"] = {
            k: getattr(cfg.noise, k)
            for k in ("dropout", "confusion", "score_jitter", "visibility_model", "seed")
        }
    else:
        metadata["thresholds"] = {"box": detector.box_threshold, "text": detector.text_threshold}
    provenance = pipeline.provenance(source.kind, source.location, words, model_dirs)
    graph = pipeline.graph(None, metadata, provenance, embedder)
    return graph, report


def _skip_or_fail(source, report: DataPriorReport, strict: bool, reason: str, message: str) -> None:
    if strict:
        raise PriorSourceError(f"{message} (--strict: no frame may be skipped)")
    report.skipped[reason] = report.skipped.get(reason, 0) + 1
    report.warnings.append(message)
    LOG.warning("%s (skipped)", message)


# --------------------------------------------------------------------------------------------------
# Recording the simulator's tour as a bag and / or a frames folder


@dataclass
class TourRecording:
    """What :func:`record_tour` wrote."""

    frames: int
    bag: Path | None
    frames_dir: Path | None
    sim_episode: dict
    tour: Any  # igv.sim.tour.TourResult


def record_tour(
    houses: str | None,
    index: int,
    *,
    bag: Path | None = None,
    frames_dir: Path | None = None,
    config: PriorBuildConfig | None = None,
    depth_format: str = "png",
    bag_depth_encoding: str = "32FC1",
    compress: bool = True,
    control_period_s: float = 0.5,
    progress: bool = False,
) -> TourRecording:
    """Drive the simulator's prior tour of a house (``igv prior build --index``'s tour: same seed, same
    frames) and write its frames as a ROS 1 bag (the node's topics, with the semantic images and
    ``/igv/sim_episode``) and / or a frames folder (module docstring)."""
    from igv.ros.bag_reader import BagTopics
    from igv.ros.bag_writer import START_NS, FrameBagWriter
    from igv.ros.sync import seconds_to_ns
    from igv.sim.procthor import load_procthor
    from igv.sim.tour import RoomTour

    if bag is None and frames_dir is None:
        raise ValueError("record_tour needs a bag path, a frames folder or both")
    cfg = config or PriorBuildConfig()
    world = load_procthor(houses, index=index)
    episode = {
        "houses": houses,
        "index": index,
        "seed": cfg.tour.seed,
        "kind": "prior-tour",
        "relocation": 0.0,
    }
    topics = BagTopics()
    bag_writer = None
    if bag is not None:
        bag_writer = FrameBagWriter(Path(bag), cfg.camera, topics, bag_depth_encoding, True, True, compress)
        bag_writer.write_latched(topics.sim_episode, json.dumps(episode))
    folder = None
    if frames_dir is not None:
        folder = FramesFolderWriter(Path(frames_dir), cfg.camera, depth_format, True, episode)
    dt = seconds_to_ns(control_period_s)
    count = 0

    def on_frame(obs) -> None:
        nonlocal count
        ns = START_NS + count * dt
        if bag_writer is not None:
            bag_writer.write_frame(obs, ns)
        if folder is not None:
            folder.write_frame(obs, ns * 1e-9)
        count += 1

    try:
        result = RoomTour(world, cfg.camera, cfg.tour).run(on_frame=on_frame, progress=progress)
    finally:
        if bag_writer is not None:
            bag_writer.close()
    if folder is not None:
        folder.close()
    return TourRecording(
        count,
        None if bag is None else Path(bag),
        None if frames_dir is None else Path(frames_dir),
        episode,
        result,
    )
