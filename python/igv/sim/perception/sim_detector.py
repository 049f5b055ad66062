"""The simulator's target detector: ground-truth instances seen through a detector's error model.

Each visible instance of the target category is detected with probability

    p = recall_max * sigmoid((a - area50) / area_width) * sigmoid((distance50 - d) / distance_width)

where a is its visible pixel fraction and d its median depth: small and far objects are missed, as
GroundingDINO misses them. Each visible instance of a *confusable* category (``confusion.CONFUSION_GROUPS``)
fires a false positive with probability ``false_positive_rate`` times the same area/distance factors, and is
reported as the target (``extras["true_category"]`` keeps the truth for evaluation). Masks are the
instance's visible pixels, points come from the depth, and a detection closer than
``TrustPolicy.min_distance`` (1 m) or touching the image border is flagged untrustworthy, as VLFM does.
Draws are seeded per frame. ``detect_many`` (the survey of a vocabulary) applies the same model to every
(visible instance, category) pair in one pass, from its own seeded stream.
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
    check_categories,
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
        self._pairs: dict[tuple[str, ...], dict[str, list[tuple[int, bool]]]] = {}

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
            score = self._draw(
                true_positive, p.visibility_factor(v.pixels / (h * w), v.distance), u_detect, u_score
            )
            if score is not None:
                detections.append(self._detection(obs, v.instance_id, v.category, name, score))
        detections.sort(key=lambda d: -d.score)
        return detections

    def detect_many(self, obs: SimObservation, categories) -> list[Detection]:
        """Detections of the categories in one pass over the visible instances (the survey,
        docs/lifelong.md), best score first. Each (instance, category) pair is drawn like :meth:`detect`
        draws it (same recall curve, same confusions) from the survey's own stream (salt ``sim-survey``):
        surveying a frame never changes what the target search draws, and one pair's draws do not depend
        on which other pairs exist. An instance is then reported once, under its best-scoring name, as a
        multi-phrase GroundingDINO prompt names each box by its best phrase (``GroundedSamLabeller``): a
        look-alike only wins when the true name was missed (or is not in ``categories``)."""
        h, w = check_observation(obs, GROUND_TRUTH_LAYERS)
        check_camera_size(self.camera, h, w)
        names = tuple(check_categories(categories))
        p = self.params
        candidates = visible_instances(obs, self.world)
        rng = frame_rng(p.seed, "sim-survey", obs)
        draws = rng.random((len(candidates), len(names), 2))  # fixed draws per (instance, category)
        detections = []
        for v, row in zip(candidates, draws, strict=True):
            pairs = self._survey_pairs(v.category, names)
            if not pairs:
                continue
            factor = p.visibility_factor(v.pixels / (h * w), v.distance)
            best: tuple[float, int] | None = None
            for k, true_positive in pairs:
                score = self._draw(true_positive, factor, row[k, 0], row[k, 1])
                if score is not None and (best is None or score > best[0]):
                    best = (score, k)
            if best is not None:
                detections.append(self._detection(obs, v.instance_id, v.category, names[best[1]], best[0]))
        detections.sort(key=lambda d: -d.score)
        return detections

    def _survey_pairs(self, category: str, names: tuple[str, ...]) -> list[tuple[int, bool]]:
        """(index into ``names``, true positive?) of the names a visible ``category`` can be reported as:
        its own and its look-alikes (cached per vocabulary: a frame asks for every visible instance)."""
        table = self._pairs.setdefault(names, {})
        if category not in table:
            table[category] = [
                (k, category_matches(category, n))
                for k, n in enumerate(names)
                if category_matches(category, n) or are_confusable(category, n)
            ]
        return table[category]

    def _draw(self, true_positive: bool, factor: float, u_detect: float, u_score: float) -> float | None:
        """The score of one candidate, or None when it is missed (module docstring's error model)."""
        p = self.params
        prob = (p.recall_max if true_positive else p.false_positive_rate) * factor
        if u_detect >= prob:
            return None
        if true_positive:
            return float(np.clip(prob + p.score_jitter * (2.0 * u_score - 1.0), 0.0, 1.0))
        return float(np.clip(p.false_positive_score_scale * factor * u_score, 0.0, 1.0))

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
