"""The simulator's semantic labeller: per-pixel category labels and scores from a frame's ground truth.

It plays the part a detector plays on a robot (every category at once) for the prior tour, with seeded
errors (:class:`LabelNoise`). Its output is what ``igv.scene_graph.builder.SceneGraphBuilder`` consumes
from any labeller: (H, W) int32 category ids into ``world.categories`` (-1 = no label) and (H, W)
float32 scores.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from igv.core.observation import CameraConfig
from igv.knowledge.categories import normalise_category
from igv.sim.observation import SimObservation
from igv.sim.perception.confusion import confusable_with
from igv.sim.perception.frames import frame_rng
from igv.sim.world import STRUCTURE_CATEGORIES, World


@dataclass(frozen=True)
class LabelNoise:
    """Seeded errors of the semantic labeller (all zero / False = noiseless ground-truth labels).

    dropout: probability that a visible instance gets no label in a frame (a missed detection);
    confusion: probability that a labelled instance is named as one of its look-alike categories
    (``sim.perception.confusion``; instances without look-alikes keep their name); score_jitter: a label's
    score is 1 - score_jitter * u, u ~ U(0, 1); visibility_model: also apply the simulated detector's
    recall model (small and far objects are missed, ``SimDetectorParams.visibility_factor``).
    """

    dropout: float = 0.0
    confusion: float = 0.0
    score_jitter: float = 0.0
    visibility_model: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("dropout", "confusion", "score_jitter"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ValueError(f"label noise {name} must be in [0, 1], got {value!r}")

    @property
    def noiseless(self) -> bool:
        return (
            self.dropout == 0 and self.confusion == 0 and self.score_jitter == 0 and not self.visibility_model
        )


class SimSemanticLabeller:
    """Per-pixel category labels of a simulator frame, as a detector backend would give them.

    ``label(obs)`` returns (labels (H, W) int32 world category ids, -1 = no label; scores (H, W)
    float32). Structure (floor, walls) and pixels farther than ``max_range`` metres are never labelled:
    far detections localise poorly. Every random draw comes from ``frame_rng(noise.seed, ...)``, so the
    same frame always gets the same labels and one instance's draws do not shift another's.
    """

    name = "sim-labeller"

    def __init__(
        self,
        world: World,
        camera: CameraConfig | None = None,
        noise: LabelNoise | None = None,
        max_range: float = 4.0,
    ) -> None:
        if not (math.isfinite(max_range) and max_range > 0):
            raise ValueError(f"max_range must be a finite distance > 0 m, got {max_range}")
        self.world = world
        self.camera = camera or CameraConfig()
        self.noise = noise or LabelNoise()
        self.max_range = max_range
        self._structure = np.array([c in STRUCTURE_CATEGORIES for c in world.categories], dtype=bool)
        by_name = {normalise_category(c): i for i, c in enumerate(world.categories)}
        # Look-alikes that exist in this world's category list (ids), per category id.
        self._lookalikes = [
            tuple(by_name[n] for n in confusable_with(c) if n in by_name) for c in world.categories
        ]
        if self.noise.visibility_model:
            from igv.sim.perception.sim_detector import SimDetectorParams

            self._detector = SimDetectorParams()

    def label(self, obs: SimObservation) -> tuple[np.ndarray, np.ndarray]:
        instance, category, depth = obs.instance, obs.category, obs.depth
        if instance.shape != depth.shape or category.shape != depth.shape or depth.ndim != 2:
            raise ValueError(
                f"observation layers must share one (H, W) shape, got instance {instance.shape}, "
                f"category {category.shape}, depth {depth.shape}"
            )
        labels = np.full(depth.shape, -1, dtype=np.int32)
        scores = np.zeros(depth.shape, dtype=np.float32)
        in_range = np.isfinite(depth) & (depth <= self.max_range) & (instance >= 0)
        if not in_range.any():
            return labels, scores
        ids, first, counts = np.unique(instance[in_range], return_index=True, return_counts=True)
        cats = category[in_range][first]
        if np.any((cats < 0) | (cats >= len(self.world.categories))):
            raise ValueError(f"obs.category holds ids outside 0..{len(self.world.categories) - 1}")
        rng = frame_rng(self.noise.seed, self.name, obs)
        draws = rng.random((len(ids), 4))  # fixed draws per instance: outcomes independent of each other
        image_pixels = depth.size
        for iid, cid, count, (u_drop, u_confuse, u_pick, u_score) in zip(
            ids, cats, counts, draws, strict=True
        ):
            if self._structure[cid]:
                continue
            mask = (instance == iid) & in_range
            p_keep = 1.0 - self.noise.dropout
            if self.noise.visibility_model:
                p_keep *= self._detector.recall_max * self._detector.visibility_factor(
                    count / image_pixels, float(np.median(depth[mask]))
                )
            if u_drop >= p_keep:
                continue
            label = int(cid)
            lookalikes = self._lookalikes[cid]
            if lookalikes and u_confuse < self.noise.confusion:
                label = lookalikes[min(int(u_pick * len(lookalikes)), len(lookalikes) - 1)]
            labels[mask] = label
            scores[mask] = 1.0 - self.noise.score_jitter * u_score
        return labels, scores
