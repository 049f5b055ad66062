"""The survey: during a search the detector also looks for the prior's other anchor categories.

The target detector of a search looks for one category, so a search's evidence (``scene_graph.update``)
could only revise the anchors of its target. The survey runs the detector over the anchor vocabulary
(``Detector.detect_many``: one pass over the visible instances in the simulator, one multi-phrase
GroundingDINO prompt on a robot) every ``every``-th step. Its detections are evidence for the prior update
and nothing else: they never reach the goal tracker or the absence record, so the search itself - every
action, hence the trajectory - is the same with and without the survey (the simulated survey draws from
its own seeded stream).

A miss counts against an anchor only where the detector looked for its category (``docs/lifelong.md``). When
the survey skips frames (``every`` > 1) the frames it saw are not the search's, so it keeps its own
observation layers: M_exp (eq. 10's explored mask) and the VLM-SM confidence C_t (eqs. 7-8) of the surveyed
frames alone, built like the agent's (``MapState.semantic_layers``). With ``every`` = 1 they would equal the
agent's, which are used instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from igv.core.observation import Observation
from igv.knowledge.categories import normalise_category
from igv.perception.base import check_categories


def detect_many(detector, obs: Observation, categories: Sequence[str]) -> list:
    """``detector.detect_many`` when the backend has it, else one ``detect`` per category."""
    many = getattr(detector, "detect_many", None)
    if many is not None:
        return list(many(obs, categories))
    found = [d for name in categories for d in detector.detect(obs, name)]
    found.sort(key=lambda d: -d.score)
    return found


def survey_vocabulary(graph, vocabulary: str | Sequence[str], target: str) -> list[str]:
    """The categories to survey, less the target (the search's detector looks for it every step).

    ``"prior"``: the graph's provenance vocabulary (what its labeller could name, so an object new to the
    home can be added), or its anchor categories when the graph records none; ``"anchors"``: the anchor
    categories (first appearance order); a list: those names."""
    if vocabulary == "prior":
        recorded = list(getattr(getattr(graph, "provenance", None), "vocabulary", None) or [])
        names = recorded or _anchor_categories(graph)
    elif vocabulary == "anchors":
        names = _anchor_categories(graph)
    else:
        names = list(vocabulary)
    goal = normalise_category(target)
    out, seen = [], {goal}
    for name in names:
        key = normalise_category(name)
        if key not in seen:
            seen.add(key)
            out.append(name)
    return out


def _anchor_categories(graph) -> list[str]:
    return list(dict.fromkeys(a.category for a in graph.anchors)) if graph is not None else []


class Survey:
    """Detections of ``categories`` every ``every``-th step of a search, as evidence only.

    ``detector``: any backend (``detect_many`` or ``detect``); the agent calls :meth:`attach` with its maps,
    :meth:`reset` with its own reset and :meth:`observe` on steps where :meth:`due` holds. ``target``: the
    search's target, asked for along with the vocabulary and its detections dropped (the search's detector
    records the target): in one multi-phrase query a target must be able to win its own box, or a vase
    would be surveyed as its look-alike "bowl" whenever "vase" is not in the prompt."""

    def __init__(
        self, detector, categories: Sequence[str], every: int = 1, target: str | None = None
    ) -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"survey every must be an integer >= 1, got {every!r}")
        self.detector = detector
        self.categories = tuple(check_categories(list(categories)))
        if not self.categories:
            raise ValueError("the survey's vocabulary is empty")
        self.target = target
        goal = None if target is None else normalise_category(target)
        if goal is not None and any(normalise_category(c) == goal for c in self.categories):
            raise ValueError(
                f"the survey's vocabulary holds the target {target!r}: its detector looks for it"
            )
        self._query = self.categories if target is None else (*self.categories, target)
        self.every = every
        self._maps = None
        self._layers = None

    def attach(self, maps) -> None:
        """The agent's map state: its grid and settings for the survey's own layers (``every`` > 1)."""
        self._maps = maps
        self.reset()

    def reset(self) -> None:
        """A new search: the surveyed frames' layers start empty."""
        self._layers = self._maps.semantic_layers() if self._maps is not None and self.every > 1 else None

    def due(self, step: int) -> bool:
        return step % self.every == 0

    def observe(self, obs: Observation, v_obs: float) -> list:
        """This frame's survey detections (its layers updated when it keeps its own)."""
        found = detect_many(self.detector, obs, self._query)
        detections = [d for d in found if d.category != self.target]
        if self._layers is not None:
            self._maps.fuse_semantic(self._layers, obs, v_obs)
        return detections

    def observed(self) -> np.ndarray | None:
        """(H, W) float32 M_exp * C_t of the surveyed frames; None when it surveys every frame (then the
        agent's layers are the surveyed frames' layers)."""
        if self._layers is None:
            return None
        explored, vlm = self._layers
        mask = np.asarray(explored.mask(), dtype=np.float32)
        return mask * np.clip(np.asarray(vlm.confidence(), dtype=np.float32), 0.0, 1.0)
