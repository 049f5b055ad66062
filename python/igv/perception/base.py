"""Interfaces shared by every VLM scorer and target detector, and the input checks they all apply.

A *scorer* turns one camera frame and K text prompts into K image/text similarities; the prompt set then
fuses them into the per-frame score v_obs = sum_k w_k sim(I_t, Q_k) (paper eq. 6). A *detector* turns a frame
and a target name into :class:`Detection` objects carrying the 3D points the planner approaches; its
``detect_many`` looks for a whole vocabulary at once (the survey that feeds the lifelong prior update).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from igv.core.observation import CameraConfig, Observation

if TYPE_CHECKING:
    from igv.knowledge.prompts import PromptSet

ImageLike = Observation | np.ndarray


def rgb_of(obs_or_image: ImageLike) -> np.ndarray:
    """Return the (H, W, 3) uint8 colour image of an Observation or array, validating shape and dtype."""
    image = obs_or_image.rgb if isinstance(obs_or_image, Observation) else obs_or_image
    if not isinstance(image, np.ndarray):
        raise TypeError(f"image must be an Observation or a numpy array, got {type(image).__name__}")
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"image must be (H, W, 3) uint8 RGB, got shape {image.shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, 3) uint8 RGB, got dtype {image.dtype}")
    return image


def check_target(target: str) -> str:
    """Validate a target object name (non-empty string) and return it stripped."""
    if not isinstance(target, str) or not target.strip():
        raise ValueError(f"target must be a non-empty object name, got {target!r}")
    return target.strip()


def check_prompts(prompts: list[str]) -> list[str]:
    """Validate a prompt list: a non-empty list of non-blank strings (an empty query has no meaning)."""
    if isinstance(prompts, str) or not isinstance(prompts, (list, tuple)):
        raise TypeError(f"prompts must be a list of strings, got {type(prompts).__name__}")
    if len(prompts) == 0:
        raise ValueError("prompts must contain at least one prompt, got an empty list")
    for i, p in enumerate(prompts):
        if not isinstance(p, str) or not p.strip():
            raise ValueError(f"prompts[{i}] must be a non-empty string, got {p!r}")
    return list(prompts)


def check_observation(obs: Observation, layers: tuple[str, ...] = ("depth",)) -> tuple[int, int]:
    """Validate the named per-pixel layers of an Observation against its rgb image; returns (H, W).

    The simulator's backends also name its ground-truth layers ("instance", "category")."""
    if not isinstance(obs, Observation):
        raise TypeError(f"obs must be an igv.core.Observation, got {type(obs).__name__}")
    h, w = rgb_of(obs).shape[:2]
    dtypes = {"depth": np.float32, "instance": np.int32, "category": np.int32}
    for name in layers:
        layer, dtype = getattr(obs, name, None), dtypes[name]
        if not isinstance(layer, np.ndarray) or layer.shape != (h, w):
            shape = getattr(layer, "shape", None)
            raise ValueError(f"obs.{name} must be ({h}, {w}) like obs.rgb, got shape {shape}")
        if layer.dtype != dtype:
            raise ValueError(f"obs.{name} must be {np.dtype(dtype).name}, got {layer.dtype}")
    camera = np.asarray(obs.camera, dtype=np.float64)
    if camera.shape != (5,) or not np.all(np.isfinite(camera)):
        raise ValueError(f"obs.camera must be 5 finite values (x, y, z, yaw, pitch), got {obs.camera!r}")
    return h, w


def check_camera_size(camera: CameraConfig, height: int, width: int) -> None:
    """The intrinsics used to back-project must describe the frame (focal length depends on its width)."""
    if (camera.height, camera.width) != (height, width):
        raise ValueError(
            f"camera config is {camera.width}x{camera.height} but the observation is {width}x{height}; "
            "pass the CameraConfig that rendered / captured the frames"
        )


class VlmScorer(ABC):
    """Image/text relevance: one similarity per prompt for the current frame (the sim(I_t, Q_k) of eq. 6)."""

    @abstractmethod
    def scores(self, obs_or_image: ImageLike, prompts: list[str]) -> np.ndarray:
        """Return float32 (K,) similarities of the frame to each of the K prompts."""

    def prepare(self, prompts: list[str]) -> None:
        """Work that depends on the prompts and the scorer's vocabulary but on no frame, done once before
        the first step so that no step pays for it (the agent calls it when it is built). Optional: the
        default does nothing, and :meth:`scores` must give the same answer whether it ran or not."""
        del prompts  # nothing to prepare by default


def observation_value(scorer: VlmScorer, obs: ImageLike, prompt_set: PromptSet) -> float:
    """Per-frame semantic observation v_obs = sum_k w_k sim(I_t, Q_k) (eq. 6) for one prompt set."""
    return prompt_set.fuse(scorer.scores(obs, list(prompt_set.prompts)))


@dataclass
class Detection:
    """One detected target instance in a frame.

    box: (4,) float64 pixel box (x0, y0, x1, y1), x along columns; mask: (H, W) bool pixels of the object;
    score: detector confidence in [0, 1]; category: the detected name; points3d: (M, 3) float64 world points
    back-projected from the depth inside the mask; trustworthy: False for detections that are too close or cut
    by the image border (their extent and position are unreliable, as in VLFM); instance_id: the simulator's
    instance id when known (-1 otherwise), used only for evaluation and blacklisting.
    """

    box: np.ndarray
    mask: np.ndarray
    score: float
    category: str
    points3d: np.ndarray
    trustworthy: bool
    instance_id: int = -1
    extras: dict = field(default_factory=dict)

    @property
    def centroid(self) -> np.ndarray | None:
        """Mean world point of the detection, or None when no pixel had a depth return."""
        return None if len(self.points3d) == 0 else self.points3d.mean(axis=0)


class Detector(ABC):
    """Open-vocabulary target detector: frame + target name -> detections with masks and 3D points."""

    @abstractmethod
    def detect(self, obs: Observation, target: str) -> list[Detection]:
        """Return the detections of ``target`` in ``obs`` (possibly empty), best score first."""

    def detect_many(self, obs: Observation, categories: Sequence[str]) -> list[Detection]:
        """Detections of every category of ``categories`` in ``obs`` (each named by its category), best
        score first: the survey of the anchor vocabulary (``igv.planning.survey``, docs/lifelong.md).

        This fallback runs :meth:`detect` once per category; a backend that can look for many names in
        one pass (the simulated detector, GroundingDINO's multi-phrase prompt) overrides it."""
        names = check_categories(categories)
        found = [d for name in names for d in self.detect(obs, name)]
        found.sort(key=lambda d: -d.score)
        return found


def check_categories(categories: Sequence[str]) -> list[str]:
    """Validate a survey vocabulary: a list of distinct non-blank names (returned stripped)."""
    if isinstance(categories, str) or not isinstance(categories, (list, tuple)):
        raise TypeError(f"categories must be a list of names, got {type(categories).__name__}")
    names = [check_target(c) for c in categories]
    if len(set(names)) != len(names):
        raise ValueError(f"categories repeat a name: {names}")
    return names


@dataclass(frozen=True)
class TrustPolicy:
    """When a detection is too unreliable to act on (VLFM ignores border-cut and too-close detections).

    min_distance: median depth (m) below which a detection is too close; border_px: a mask pixel within this
    many pixels of the image edge means the object is cut off; min_points: fewer valid depth points than this
    means the detection cannot be localised.
    """

    min_distance: float = 1.0
    border_px: int = 1
    min_points: int = 1

    def assess(self, mask: np.ndarray, depth_in_mask: np.ndarray) -> bool:
        """True when the detection is far enough, not touching the border and has depth support."""
        h, w = mask.shape
        b = max(self.border_px, 0)
        if b > 0:
            edge = np.zeros_like(mask)
            edge[:b, :] = edge[-b:, :] = True
            edge[:, :b] = edge[:, -b:] = True
            if np.any(mask & edge):
                return False
        valid = depth_in_mask[np.isfinite(depth_in_mask)]
        if len(valid) < self.min_points:
            return False
        return float(np.median(valid)) >= self.min_distance


def mask_box(mask: np.ndarray) -> np.ndarray:
    """Tight pixel box (x0, y0, x1, y1) of a boolean mask, x1/y1 exclusive; zeros for an empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return np.zeros(4, dtype=np.float64)
    return np.array([cols[0], rows[0], cols[-1] + 1, rows[-1] + 1], dtype=np.float64)
