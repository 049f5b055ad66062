"""Multi-prompt query sets for the VLM score map (paper Sec. II-B, eq. 6).

A target's *context knowledge* (rooms it is found in, furniture it rests on, objects it appears with)
fills four templates of decreasing granularity:

====  ==========================================  =================================================
Q1    direct presence                              ``a photo of a vase``
Q2    object on furniture                          ``a photo of a vase on a side table or a shelf``
Q3    co-occurring objects                         ``a photo of a vase next to a candle, a book and ...``
Q4    room / scene context (no target word)        ``a photo of a living room or a bedroom``
====  ==========================================  =================================================

and the per-frame observation is fused as ``v_obs = sum_k w_k * sim(I_t, Q_k)`` (eq. 6) by
:meth:`PromptSet.fuse`. Default weights :data:`DEFAULT_WEIGHTS` = (0.4, 0.25, 0.2, 0.15): direct
evidence counts most, and the weight falls as the prompt moves away from the target itself, because
context is shared by many objects and so is weaker evidence for *this* one. Q4 carries no target word
so that it responds to the right kind of room even when the target is too small to be seen.

Weights rule (documented, applied everywhere): every weight must be finite and > 0 (otherwise
ValueError); the weights are then divided by their sum, so ``(2, 1, 1, 1)`` means
``(0.4, 0.2, 0.2, 0.2)``.

Knowledge comes from an LLM (:mod:`igv.knowledge.llm`) or, offline, from
:func:`derive_offline_knowledge`, which ranks a vocabulary of room / furniture / object names by their
hubness-corrected embedding similarity to the target.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from igv.knowledge.categories import Vocabulary, normalise_category
from igv.knowledge.embeddings import TextEmbedder

FORMAT_VERSION = 1

DEFAULT_TEMPLATES: tuple[str, ...] = (
    "a photo of {target}",  # Q1 direct presence
    "a photo of {target} on {furniture}",  # Q2 object-on-furniture
    "a photo of {target} next to {objects}",  # Q3 co-occurring objects
    "a photo of {rooms}",  # Q4 room / scene context
)
DEFAULT_WEIGHTS: tuple[float, ...] = (0.4, 0.25, 0.2, 0.15)

# How many entries of each knowledge list reach the prompts (long prompts dilute the match).
DEFAULT_TOP_K: Mapping[str, int] = {"rooms": 2, "furniture": 2, "objects": 3}

KNOWLEDGE_FIELDS: tuple[str, ...] = ("rooms", "furniture", "objects")

# Words starting with a vowel letter that take "a" (pronounced with a consonant sound).
_A_BEFORE_VOWEL_LETTER = ("uni", "use", "usu", "euro", "one", "ewe")


# ---------------------------------------------------------------------------------------------------------
# Knowledge
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ContextKnowledge:
    """Where a target is usually found: room types, supporting furniture, co-occurring objects.

    Entries are natural words (normalised), most likely first, no duplicates, never the target itself.
    """

    rooms: tuple[str, ...]
    furniture: tuple[str, ...]
    objects: tuple[str, ...]

    @classmethod
    def from_dict(cls, data: object, target: str, where: str = "knowledge") -> ContextKnowledge:
        """Strictly validate ``{"rooms": [str], "furniture": [str], "objects": [str]}``.

        Every list must be a non-empty list of non-empty strings and must keep at least one entry after
        removing duplicates and the target itself; any violation raises ValueError naming ``where``
        and the field, so a bad answer is rejected as a whole rather than partly used.
        """
        if not isinstance(data, dict):
            raise ValueError(
                f"{where}: expected a JSON object with keys {list(KNOWLEDGE_FIELDS)}, "
                f"got {type(data).__name__}"
            )
        missing = [k for k in KNOWLEDGE_FIELDS if k not in data]
        if missing:
            raise ValueError(f"{where}: missing key(s) {missing}; got keys {sorted(data)}")
        target_words = normalise_category(target)
        cleaned: dict[str, tuple[str, ...]] = {}
        for key in KNOWLEDGE_FIELDS:
            value = data[key]
            if not isinstance(value, list):
                raise ValueError(f"{where}: {key!r} must be a list of strings, got {type(value).__name__}")
            if not value:
                raise ValueError(f"{where}: {key!r} is an empty list")
            for i, item in enumerate(value):
                if not isinstance(item, str) or not item.strip():
                    raise ValueError(f"{where}: {key}[{i}] must be a non-empty string, got {item!r}")
            words = [normalise_category(item) for item in value]
            words = [w for w in dict.fromkeys(words) if w != target_words]
            if not words:
                raise ValueError(f"{where}: {key!r} names only the target itself")
            cleaned[key] = tuple(words)
        return cls(**cleaned)

    def to_dict(self) -> dict[str, list[str]]:
        return {k: list(getattr(self, k)) for k in KNOWLEDGE_FIELDS}

    def truncated(self, top_k: Mapping[str, int] = DEFAULT_TOP_K) -> ContextKnowledge:
        """Keep the first ``top_k[field]`` entries of each list (each count must be >= 1)."""
        counts = _check_top_k(top_k)
        return ContextKnowledge(**{k: getattr(self, k)[: counts[k]] for k in KNOWLEDGE_FIELDS})


def _check_top_k(top_k: Mapping[str, int]) -> dict[str, int]:
    counts = {k: top_k.get(k, DEFAULT_TOP_K[k]) for k in KNOWLEDGE_FIELDS}
    for key, n in counts.items():
        if not isinstance(n, int) or n < 1:
            raise ValueError(f"top_k[{key!r}] must be an int >= 1, got {n!r}")
    unknown = set(top_k) - set(KNOWLEDGE_FIELDS)
    if unknown:
        raise ValueError(f"top_k has unknown key(s) {sorted(unknown)}; expected {list(KNOWLEDGE_FIELDS)}")
    return counts


def derive_offline_knowledge(
    target: str,
    embedder: TextEmbedder,
    vocabulary: Vocabulary | None = None,
    top_k: Mapping[str, int] = DEFAULT_TOP_K,
) -> ContextKnowledge:
    """Context knowledge without an LLM: rank the vocabulary by relatedness to the target.

    Score of a vocabulary word w: ``sim(target, w) - mean_o sim(o, w)`` over the object words o of the
    vocabulary. The subtracted term is a hubness correction: some words (e.g. "fridge", "toilet") are
    close to *every* household object in embedding space and would otherwise top every list. The
    target itself is excluded. The ranking is only as good as the embedder's notion of relatedness;
    an LLM is the better source when one is available.
    """
    vocabulary = vocabulary or Vocabulary.default()
    counts = _check_top_k(top_k)
    target_words = normalise_category(target)
    target_vec = embedder.embed([target_words])[0]
    hub_reference = embedder.embed(list(vocabulary.objects))
    ranked: dict[str, tuple[str, ...]] = {}
    for key in KNOWLEDGE_FIELDS:
        words = [w for w in getattr(vocabulary, key) if w != target_words]
        if not words:
            raise ValueError(
                f"vocabulary field {key!r} has no entries other than the target {target_words!r}"
            )
        vectors = embedder.embed(words)
        scores = vectors @ target_vec - (vectors @ hub_reference.T).mean(axis=1)
        order = np.argsort(-scores, kind="stable")[: counts[key]]
        ranked[key] = tuple(words[i] for i in order)
    return ContextKnowledge(**ranked)


# ---------------------------------------------------------------------------------------------------------
# Templates
# ---------------------------------------------------------------------------------------------------------
def with_article(noun: str) -> str:
    """``"vase" -> "a vase"``, ``"armchair" -> "an armchair"``; plurals ("boots") get no article."""
    if noun.endswith("s") and not noun.endswith(("ss", "us", "is")):
        return noun
    first = noun[:1].lower()
    article = "an" if first in "aeiou" and not noun.lower().startswith(_A_BEFORE_VOWEL_LETTER) else "a"
    return f"{article} {noun}"


def join_alternatives(nouns: Sequence[str]) -> str:
    """``["side table", "shelf"] -> "a side table or a shelf"`` (alternative places)."""
    return _join([with_article(n) for n in nouns], "or")


def join_together(nouns: Sequence[str]) -> str:
    """``["candle", "book", "statue"] -> "a candle, a book and a statue"`` (things seen together)."""
    return _join([with_article(n) for n in nouns], "and")


def _join(parts: list[str], conjunction: str) -> str:
    if len(parts) <= 1:
        return "".join(parts)
    return f"{', '.join(parts[:-1])} {conjunction} {parts[-1]}"


def fill_templates(
    target: str, knowledge: ContextKnowledge, templates: Sequence[str] = DEFAULT_TEMPLATES
) -> tuple[str, ...]:
    """Fill ``{target}``, ``{furniture}``, ``{objects}``, ``{rooms}`` placeholders of each template."""
    values = {
        "target": with_article(normalise_category(target)),
        "furniture": join_alternatives(knowledge.furniture),
        "objects": join_together(knowledge.objects),
        "rooms": join_alternatives(knowledge.rooms),
    }
    prompts = []
    for i, template in enumerate(templates):
        try:
            prompts.append(template.format(**values))
        except (KeyError, IndexError, ValueError) as exc:
            raise ValueError(
                f"template {i} {template!r} is invalid: {exc!r}; placeholders are {sorted(values)}"
            ) from exc
    return tuple(prompts)


def normalise_weights(weights: Sequence[float], n_prompts: int) -> tuple[float, ...]:
    """Validate prompt weights and divide them by their sum (rule in the module docstring)."""
    weights = [float(w) for w in weights]
    if len(weights) != n_prompts:
        raise ValueError(f"weights: expected {n_prompts} values (one per prompt), got {len(weights)}")
    for i, w in enumerate(weights):
        if not math.isfinite(w) or w <= 0.0:
            raise ValueError(f"weights[{i}] must be finite and > 0, got {w}")
    total = math.fsum(weights)
    return tuple(w / total for w in weights)


# ---------------------------------------------------------------------------------------------------------
# PromptSet
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PromptSet:
    """The query set T = {Q_k} with weights w_k for one target, and where its knowledge came from.

    ``source`` is ``"llm:<model>"``, ``"offline:<embedder>"`` or ``"single"`` (the one-prompt baseline).
    Weights are normalised on construction (see :func:`normalise_weights`).
    """

    target: str
    prompts: tuple[str, ...]
    weights: tuple[float, ...]
    source: str
    knowledge: ContextKnowledge | None = None
    templates: tuple[str, ...] | None = None
    version: int = field(default=FORMAT_VERSION)

    def __post_init__(self) -> None:
        if not self.prompts:
            raise ValueError("PromptSet needs at least one prompt")
        for i, prompt in enumerate(self.prompts):
            if not isinstance(prompt, str) or not prompt.strip():
                raise ValueError(f"prompts[{i}] must be a non-empty string, got {prompt!r}")
        object.__setattr__(self, "prompts", tuple(self.prompts))
        object.__setattr__(self, "weights", normalise_weights(self.weights, len(self.prompts)))
        if self.templates is not None:
            object.__setattr__(self, "templates", tuple(self.templates))

    @property
    def num_prompts(self) -> int:
        return len(self.prompts)

    def fuse(self, similarities: Sequence[float] | np.ndarray) -> float:
        """v_obs = sum_k w_k * sim_k (eq. 6) for one frame's (K,) prompt similarities."""
        sims = np.asarray(similarities, dtype=np.float64)
        if sims.shape != (self.num_prompts,):
            raise ValueError(f"similarities must have shape ({self.num_prompts},), got {sims.shape}")
        if not np.all(np.isfinite(sims)):
            raise ValueError(f"similarities must be finite, got {sims.tolist()}")
        return float(np.dot(self.weights, sims))

    def fuse_many(self, similarities: np.ndarray) -> np.ndarray:
        """Eq. (6) for a batch: (N, K) similarities -> (N,) float64 v_obs."""
        sims = np.asarray(similarities, dtype=np.float64)
        if sims.ndim != 2 or sims.shape[1] != self.num_prompts:
            raise ValueError(f"similarities must have shape (N, {self.num_prompts}), got {sims.shape}")
        if not np.all(np.isfinite(sims)):
            raise ValueError("similarities must be finite")
        return sims @ np.asarray(self.weights)

    @classmethod
    def single(cls, target: str, template: str = DEFAULT_TEMPLATES[0]) -> PromptSet:
        """The single-prompt baseline ("a photo of a vase", weight 1) that Fig. 3 compares against."""
        prompt = template.format(target=with_article(normalise_category(target)))
        return cls(
            target=normalise_category(target),
            prompts=(prompt,),
            weights=(1.0,),
            source="single",
            templates=(template,),
        )

    # -- JSON ---------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format_version": self.version,
            "target": self.target,
            "source": self.source,
            "knowledge": self.knowledge.to_dict() if self.knowledge is not None else None,
            "templates": list(self.templates) if self.templates is not None else None,
            "prompts": list(self.prompts),
            "weights": list(self.weights),
        }

    @classmethod
    def from_dict(cls, data: object, where: str = "prompt set") -> PromptSet:
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
        version = data.get("format_version")
        if version != FORMAT_VERSION:
            raise ValueError(
                f"{where}: format_version {version!r} is not supported (this igv reads {FORMAT_VERSION})"
            )
        for key in ("target", "source", "prompts", "weights"):
            if key not in data:
                raise ValueError(f"{where}: missing field {key!r}")
        if not isinstance(data["prompts"], list) or not isinstance(data["weights"], list):
            raise ValueError(f"{where}: 'prompts' and 'weights' must be lists")
        if not all(isinstance(w, (int, float)) and not isinstance(w, bool) for w in data["weights"]):
            raise ValueError(f"{where}: 'weights' must be numbers, got {data['weights']!r}")
        knowledge = data.get("knowledge")
        try:
            return cls(
                target=str(data["target"]),
                prompts=tuple(data["prompts"]),
                weights=tuple(data["weights"]),
                source=str(data["source"]),
                knowledge=(
                    ContextKnowledge.from_dict(knowledge, str(data["target"]), f"{where}: knowledge")
                    if knowledge is not None
                    else None
                ),
                templates=tuple(data["templates"]) if data.get("templates") is not None else None,
            )
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from exc

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        return path

    @classmethod
    def load(cls, path: str | Path) -> PromptSet:
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from exc
        return cls.from_dict(data, where=str(path))


def build_prompt_set(
    target: str,
    knowledge: ContextKnowledge,
    source: str,
    weights: Sequence[float] = DEFAULT_WEIGHTS,
    templates: Sequence[str] = DEFAULT_TEMPLATES,
) -> PromptSet:
    """Fill the templates with ``knowledge`` and attach weights and provenance."""
    prompts = fill_templates(target, knowledge, templates)
    return PromptSet(
        target=normalise_category(target),
        prompts=prompts,
        weights=tuple(weights),
        source=source,
        knowledge=knowledge,
        templates=tuple(templates),
    )
