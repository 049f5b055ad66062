"""The simulator's target detector: ground-truth instances seen through a detector's error model.

Each visible instance of the target category is detected with probability

    p = recall_max * sigmoid((a - area50) / area_width) * sigmoid((distance50 - d) / distance_width)

where a is its visible pixel fraction and d its median depth: small and far objects are missed, as
GroundingDINO misses them. Each visible instance of a *confusable* category (``confusion.CONFUSION_GROUPS``)
fires a false positive with probability ``false_positive_rate`` times the same area/distance factors, and is
reported as the target (``extras["true_category"]`` keeps the truth for evaluation). Masks are the
instance's visible pixels, points come from the depth, and a detection closer than
``TrustPolicy.min_distance`` (1 m) or touching the image border is flagged untrustworthy, as VLFM does.
Draws are seeded per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from igv.core.observation import CameraConfig
from igv.perception.base import (
    Detection,
    Detector,
    TrustPolicy,
    check_camera_size,
    check_observation,
    check_target,
    mask_box,
)
from igv.perception.geometry import back_project
from igv.sim.observation import GROUND_TRUTH_LAYERS, SimObservation
from igv.sim.perception.confusion import are_confusable
from igv.sim.perception.frames import category_matches, frame_rng, visible_instances
from igv.sim.world import World


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


@dataclass(frozen=True)
class SimDetectorParams:
    """Error model of the simulated detector (module docstring). Areas are fractions of the image.

    score_jitter: half-width of the uniform noise added to a true detection's score (its probability p);
    false positives score ``false_positive_score_scale`` times their probability factor, so a threshold on
    the score removes most of them.
    """

    recall_max: float = 0.95
    area50: float = 0.0015  # ~29 px of a 160x120 frame
    area_width: float = 0.0005
    distance50: float = 4.0
    distance_width: float = 0.4
    false_positive_rate: float = 0.05
    false_positive_score_scale: float = 0.6
    score_jitter: float = 0.05
    seed: int = 0
    trust: TrustPolicy = field(default_factory=TrustPolicy)

    def __post_init__(self) -> None:
        for name in ("recall_max", "false_positive_rate", "false_positive_score_scale", "score_jitter"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("area_width", "distance_width"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    def visibility_factor(self, area_fraction: float, distance: float) -> float:
        """Area and distance factors of the detection probability, in (0, 1); 0 without depth."""
        if not math.isfinite(distance):
            return 0.0
        area = _sigmoid((area_fraction - self.area50) / self.area_width)
        near = _sigmoid((self.distance50 - distance) / self.distance_width)
        return area * near


class SimDetector(Detector):
    """Seeded detector over a simulated SimObservation of ``world`` (category names come from the world)."""

    def __init__(
        self, world: World, camera: CameraConfig | None = None, params: SimDetectorParams | None = None
    ) -> None:
        self.world = world
        self.camera = camera or CameraConfig()
        self.params = params or SimDetectorParams()

    def detect(self, obs: SimObservation, target: str) -> list[Detection]:
        """Detections of ``target`` (true ones and confusions), best score first."""
        h, w = check_observation(obs, GROUND_TRUTH_LAYERS)
        check_camera_size(self.camera, h, w)
        name = check_target(target)
        p = self.params
        candidates = visible_instances(obs, self.world)
        rng = frame_rng(p.seed, "sim-detector:" + name, obs)
        # Fixed number of draws per candidate, so one object's outcome does not shift another's.
        draws = rng.random((len(candidates), 2))
        detections = []
        for v, (u_detect, u_score) in zip(candidates, draws, strict=True):
            true_positive = category_matches(v.category, name)
            if not true_positive and not are_confusable(v.category, name):
                continue
            factor = p.visibility_factor(v.pixels / (h * w), v.distance)
            prob = (p.recall_max if true_positive else p.false_positive_rate) * factor
            if u_detect >= prob:
                continue
            if true_positive:
                score = float(np.clip(prob + p.score_jitter * (2.0 * u_score - 1.0), 0.0, 1.0))
            else:
                score = float(np.clip(p.false_positive_score_scale * factor * u_score, 0.0, 1.0))
            detections.append(self._detection(obs, v.instance_id, v.category, name, score))
        detections.sort(key=lambda d: -d.score)
        return detections

    def _detection(
        self, obs: SimObservation, instance_id: int, category: str, target: str, score: float
    ) -> Detection:
        mask = obs.instance == instance_id
        points = back_project(obs.depth, mask, obs.camera, self.camera.hfov)
        trustworthy = self.params.trust.assess(mask, obs.depth[mask])
        return Detection(
            box=mask_box(mask),
            mask=mask,
            score=score,
            category=target,
            points3d=points,
            trustworthy=trustworthy,
            instance_id=instance_id,
            extras={"true_category": category},
        )
