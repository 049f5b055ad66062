"""A parametric VLM stand-in for fast tests and sensitivity studies: score = evidence the prompt names.

For each prompt the oracle finds which things it mentions (whole-word, after
:func:`~igv.knowledge.categories.normalise_category`): the target, other object categories of the world,
and room types. Its similarity is

    sim_k = base + target_gain * [target in Q_k] * presence(target)
                 + context_gain * [Q_k names context] * max_{c in context(Q_k)} presence(c) + N(0, noise_std)

clipped to [0, 1], where presence(c) = min(1, pixel fraction of category c / saturation_fraction) ** 0.5
for objects (a target filling 2 % of a 160x120 frame is unmistakable) and 1 / 0 for the room type at the
camera. Context terms take the max because prompt lists are alternatives ("a side table or a shelf") or
co-occurrences, where any one visible cue already counts. Noise is seeded per frame (``frames.frame_rng``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from igv.knowledge.categories import PROCTHOR_ROOM_TYPES, normalise_category
from igv.perception.base import VlmScorer, check_observation, check_prompts, check_target
from igv.sim.observation import GROUND_TRUTH_LAYERS, SimObservation
from igv.sim.perception.frames import frame_rng, room_type_at_camera, visible_instances
from igv.sim.world import STRUCTURE_CATEGORIES, World


@dataclass(frozen=True)
class OracleParams:
    """Coefficients of the oracle's score (module docstring); all non-negative."""

    base: float = 0.1
    target_gain: float = 0.7
    context_gain: float = 0.3
    saturation_fraction: float = 0.02
    noise_std: float = 0.03
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("base", "target_gain", "context_gain", "noise_std"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.saturation_fraction > 0.0:
            raise ValueError(f"saturation_fraction must be > 0, got {self.saturation_fraction}")


def _word_pattern(phrase: str) -> re.Pattern[str]:
    # Optional plural "s" so that "chairs" mentions "chair".
    return re.compile(rf"\b{re.escape(phrase)}s?\b")


class OracleScorer(VlmScorer):
    """Ground-truth-driven sim(I_t, Q_k) for one target in one world (see the module docstring)."""

    def __init__(self, world: World, target: str, params: OracleParams | None = None) -> None:
        self.world = world
        self.target = normalise_category(check_target(target))
        self.params = params or OracleParams()
        objects = {normalise_category(c) for c in world.categories if c not in STRUCTURE_CATEGORIES}
        rooms = {normalise_category(r) for r in PROCTHOR_ROOM_TYPES} | {
            normalise_category(r.room_type) for r in world.rooms
        }
        self._terms = {
            t: _word_pattern(t) for t in sorted(objects | rooms | {self.target}, key=lambda s: (-len(s), s))
        }
        self._rooms = rooms
        self._mentions: dict[str, tuple[bool, tuple[str, ...]]] = {}

    def mentions(self, prompt: str) -> tuple[bool, tuple[str, ...]]:
        """(prompt names the target, context terms it names), longest terms matched first."""
        cached = self._mentions.get(prompt)
        if cached is not None:
            return cached
        text = prompt.lower()
        found = []
        for term, pattern in self._terms.items():
            if pattern.search(text):
                found.append(term)
                text = pattern.sub(" ", text)  # "coffee table" must not also count as "table"
        result = (self.target in found, tuple(t for t in found if t != self.target))
        self._mentions[prompt] = result
        return result

    def presence(self, obs: SimObservation) -> dict[str, float]:
        """Evidence in [0, 1] per visible object category and for the room type at the camera."""
        h, w = check_observation(obs, GROUND_TRUTH_LAYERS)
        pixels: dict[str, int] = {}
        for v in visible_instances(obs, self.world):
            name = normalise_category(v.category)
            pixels[name] = pixels.get(name, 0) + v.pixels
        sat = self.params.saturation_fraction * h * w
        evidence = {name: min(1.0, count / sat) ** 0.5 for name, count in pixels.items()}
        room = room_type_at_camera(obs, self.world)
        if room is not None:
            evidence[room] = 1.0
        return evidence

    def scores(self, obs_or_image: SimObservation | np.ndarray, prompts: list[str]) -> np.ndarray:
        """float32 (K,) oracle similarities in [0, 1]."""
        if not isinstance(obs_or_image, SimObservation):
            raise TypeError(f"OracleScorer needs a SimObservation, got {type(obs_or_image).__name__}")
        texts = check_prompts(prompts)
        p = self.params
        evidence = self.presence(obs_or_image)
        noise = frame_rng(p.seed, "oracle", obs_or_image).normal(0.0, 1.0, len(texts)) * p.noise_std
        out = np.empty(len(texts), dtype=np.float64)
        for k, prompt in enumerate(texts):
            names_target, context = self.mentions(prompt)
            score = p.base
            if names_target:
                score += p.target_gain * evidence.get(self.target, 0.0)
            if context:
                score += p.context_gain * max(evidence.get(c, 0.0) for c in context)
            out[k] = score
        return np.clip(out + noise, 0.0, 1.0).astype(np.float32)
