"""The simulator's default VLM scorer: caption what is visible, then compare caption and prompts as text.

BLIP-2 cannot run here, and the simulator's colour image is a flat category rendering that a real VLM
would not understand anyway. What BLIP-2's ITC score responds to is *which things and which kind of room*
the image shows; this scorer makes that explicit. From the ground-truth layers it writes a caption such
as ``"a photo of a living room with a sofa, a vase and a coffee table"`` (room type at the camera, visible
objects ordered by pixel area), perturbs it the way a captioning model errs (objects omitted, objects named
as a confusable category; seeded), embeds caption and prompts with a :class:`~igv.knowledge.TextEmbedder`
and returns their cosine similarities: sim(I_t, Q_k) of eq. 6 with the image replaced by its caption. By
default the prompt is matched against the best of several views of the caption (whole caption, each named
object, the room alone), mirroring ITC's best-of-32-query-tokens match (see :meth:`views`).

Captions repeat often along a trajectory, so caption embeddings come from the embedder's string cache and
the prompt matrix is computed once per prompt list. The views that name one thing (an object, a room, the
blank wall) form a closed set per world; :meth:`CaptionEmbeddingScorer.prepare` embeds them, with the
prompts, before the first step, so that a step embeds only whole captions, the views that combine names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from igv.knowledge.categories import normalise_category
from igv.knowledge.embeddings import TextEmbedder
from igv.knowledge.prompts import join_together, with_article
from igv.perception.base import VlmScorer, check_observation, check_prompts
from igv.sim.observation import GROUND_TRUTH_LAYERS, SimObservation
from igv.sim.perception.confusion import confusable_with
from igv.sim.perception.frames import content_rng, room_type_at_camera, visible_instances
from igv.sim.world import World


@dataclass(frozen=True)
class CaptionNoise:
    """How the simulated captioner describes a frame.

    max_objects: at most this many object categories are named (largest first: captioners name the salient
    things); min_pixel_fraction: a category covering less of the image than this is too small to be named;
    omission_prob: each nameable category is independently left out; confusion_prob: each named category is
    replaced by a random confusable one (``confusion.CONFUSION_GROUPS``) when it has any; room_prob: the room
    type is mentioned with this probability (a frame facing a wall often does not reveal the room); seed:
    base seed of the per-frame noise.
    """

    max_objects: int = 4
    min_pixel_fraction: float = 0.002
    omission_prob: float = 0.15
    confusion_prob: float = 0.05
    room_prob: float = 0.9
    seed: int = 0

    def __post_init__(self) -> None:
        if self.max_objects < 0:
            raise ValueError(f"max_objects must be >= 0, got {self.max_objects}")
        for name in ("min_pixel_fraction", "omission_prob", "confusion_prob", "room_prob"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")


MATCH_MODES = ("best_view", "caption")

NOISELESS = CaptionNoise(omission_prob=0.0, confusion_prob=0.0, room_prob=1.0)


def describe(room: str | None, objects: list[str]) -> str:
    """Caption text from a room type and object names, e.g. "a photo of a kitchen with a mug and a pan"."""
    if room and objects:
        return f"a photo of {with_article(room)} with {join_together(objects)}"
    if room:
        return f"a photo of {with_article(room)}"
    if objects:
        return f"a photo of {join_together(objects)}"
    return "a photo of a blank wall"


class CaptionEmbeddingScorer(VlmScorer):
    """sim(I_t, Q_k) from cosines between the frame's caption views and the prompt; needs Observations.

    world: supplies category names (index = category id) and room polygons / types; embedder: any
    TextEmbedder (the bundled MiniLM by default in the simulator); noise: the captioner's error model;
    match: "best_view" (default) takes the best cosine over :meth:`views`, as ITC takes the best query
    token; "caption" compares the whole caption only.
    """

    def __init__(
        self,
        world: World,
        embedder: TextEmbedder,
        noise: CaptionNoise | None = None,
        match: str = "best_view",
    ) -> None:
        if match not in MATCH_MODES:
            raise ValueError(f"match must be one of {MATCH_MODES}, got {match!r}")
        self.match = match
        self.world = world
        self.embedder = embedder
        self.noise = noise or CaptionNoise()
        self._prompt_rows: dict[tuple[str, ...], np.ndarray] = {}

    def caption(self, obs: SimObservation) -> str:
        """The (noisy, seeded) caption of an observation, e.g. "a photo of a kitchen with a mug and a pan"."""
        room, named = self.describe_parts(obs)
        return describe(room, named)

    def views(self, obs: SimObservation) -> list[str]:
        """The texts a frame is matched through: the caption, one per named object, and the room alone.

        BLIP-2's ITC score is the best match over its 32 query tokens, each attending to a part of the
        image; the per-object and room-only views play that role, so a small vase in a cluttered frame
        still matches "a photo of a vase" instead of being diluted by a long caption.
        """
        room, named = self.describe_parts(obs)
        texts = [describe(room, named)] + [describe(None, [n]) for n in named]
        if room is not None and named:
            texts.append(describe(room, []))
        return list(dict.fromkeys(texts))

    def vocabulary_views(self) -> list[str]:
        """Every view :meth:`views` can give that names one thing: each object category present in the
        world and each name it can be confused with, alone; each room type alone; the blank wall. Only the
        whole captions, which combine names, fall outside this set."""
        names = {normalise_category(c) for c in self.world.present_categories()}
        names |= {other for name in list(names) for other in confusable_with(name)}
        rooms = {normalise_category(room.room_type) for room in self.world.rooms}
        texts = [describe(None, [n]) for n in sorted(names)] + [describe(r, []) for r in sorted(rooms)]
        return texts + [describe(None, [])]

    def prepare(self, prompts: list[str]) -> None:
        """Embeds the prompts and :meth:`vocabulary_views` before the first step (one string per model run,
        as in a step, so every vector is the one a step would have computed)."""
        self.prompt_embeddings(prompts)
        self.embedder.embed(self.vocabulary_views())

    def describe_parts(self, obs: SimObservation) -> tuple[str | None, list[str]]:
        """(room type or None, named object categories) of the frame's caption, noise applied.

        The noise is keyed by the seed and by *what is visible* (room, nameable categories in area order),
        not by time: like a real captioner, the same view gets the same description, so captions along a
        trajectory repeat and their embeddings come from the cache.
        """
        h, w = check_observation(obs, GROUND_TRUTH_LAYERS)
        noise = self.noise
        pixels: dict[str, int] = {}
        for v in visible_instances(obs, self.world):
            name = normalise_category(v.category)
            pixels[name] = pixels.get(name, 0) + v.pixels
        min_pixels = noise.min_pixel_fraction * h * w
        # Largest first, ties by name, so the caption does not depend on instance ids.
        nameable = [n for n, p in sorted(pixels.items(), key=lambda kv: (-kv[1], kv[0])) if p >= min_pixels]
        room = room_type_at_camera(obs, self.world)
        rng = content_rng(noise.seed, "caption", [room or "", *nameable])
        # Draw every random number for every candidate so one choice does not shift the others' draws.
        omit = rng.random(len(nameable)) < noise.omission_prob
        confuse = rng.random(len(nameable)) < noise.confusion_prob
        picks = rng.random(len(nameable))
        named: list[str] = []
        for name, omitted, confused, pick in zip(nameable, omit, confuse, picks, strict=True):
            if omitted or len(named) >= noise.max_objects:
                continue
            others = confusable_with(name)
            name = others[int(pick * len(others))] if confused and others else name
            if name not in named:
                named.append(name)
        mention_room = rng.random() < noise.room_prob
        return (room if mention_room else None), named

    def prompt_embeddings(self, prompts: list[str]) -> np.ndarray:
        """(K, d) unit rows for a prompt list, computed once per distinct list."""
        key = tuple(check_prompts(prompts))
        rows = self._prompt_rows.get(key)
        if rows is None:
            rows = self.embedder.embed(list(key))
            self._prompt_rows[key] = rows
        return rows

    def scores(self, obs_or_image: SimObservation | np.ndarray, prompts: list[str]) -> np.ndarray:
        """float32 (K,) cosines between the frame's caption (best view) and each prompt, in [-1, 1]."""
        if not isinstance(obs_or_image, SimObservation):
            raise TypeError(
                "CaptionEmbeddingScorer needs a SimObservation (it captions from the instance and category "
                f"layers), got {type(obs_or_image).__name__}"
            )
        rows = self.prompt_embeddings(prompts)
        texts = self.views(obs_or_image) if self.match == "best_view" else [self.caption(obs_or_image)]
        sims = rows @ self.embedder.embed(texts).T  # (K, V)
        return np.clip(sims.max(axis=1), -1.0, 1.0).astype(np.float32)
