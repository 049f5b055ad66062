"""Information Gain Map construction from a scene graph (paper Sec. II-A, eqs. 1-5).

For a target category o_t and each anchor l_k of the graph:

* association (eq. 2): S(o_t, l_k) = C_conf^(k) * exp(sim(v_target, v_cat^(k)) + sim(v_target, v_space^(k)))
  with cosine similarity (eq. 1) between text embeddings of natural-language names
  (``normalise_category``: "HousePlant" -> "house plant").
* spatial context v_space^(k): the embedding of "<support> in a <room type>" when the anchor rests
  on another anchor (an ``on`` edge), "<room type>" when it only has a room, and no term (sim = 0)
  when it has neither.
* weights (eq. 4): phi_k = S_k / sum_j S_j.
* component (eq. 5): mu_k = the anchor centroid projected on the floor; Sigma_k = the covariance of
  a uniform distribution over the anchor's footprint (half extents a: a^2 / 3 per axis) plus an
  isotropic target spread sigma_t^2 (default 0.4 m: a target sits on or beside its anchor, not in it).
* the mixture (eq. 3) is rasterised to probability mass per cell by ``igv._core.mapping.InfoGainMap``.

A graph with no anchors, or whose scores are all zero, carries no prior knowledge: the IGM is
then uniform over the grid and a warning says so.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from igv.knowledge.categories import normalise_category
from igv.knowledge.embeddings import TextEmbedder
from igv.scene_graph.graph import Anchor, SceneGraph


@dataclass(frozen=True)
class IgmParams:
    """How anchors become Gaussian components (eq. 5)."""

    target_spread: float = 0.4  # sigma_t (m): how far a target strays from its anchor
    truncation_sigmas: float = 4.0

    def __post_init__(self) -> None:
        if not self.target_spread > 0:
            raise ValueError(f"target_spread must be > 0 m, got {self.target_spread}")


@dataclass
class PriorComponents:
    """The GMM of eq. 3: one row per anchor (ids in ``anchor_ids``)."""

    anchor_ids: np.ndarray  # (K,) int
    mu: np.ndarray  # (K, 2)
    sigma: np.ndarray  # (K, 2, 2)
    phi: np.ndarray  # (K,) sums to 1
    scores: np.ndarray  # (K,) S(o_t, l_k), eq. 2


def spatial_context(graph: SceneGraph, anchor: Anchor) -> str | None:
    """The phrase whose embedding is v_space^(k), or None when the anchor has no context."""
    room = None
    if anchor.room_id is not None:
        room = normalise_category(graph.room(anchor.room_id).type)
    support = graph.find_support(anchor.id)
    if support is not None and room is not None:
        return f"{normalise_category(support.category)} in a {room}"
    if support is not None:
        return normalise_category(support.category)
    return room


def association_scores(graph: SceneGraph, target: str, embedder: TextEmbedder) -> np.ndarray:
    """S(o_t, l_k) for every anchor of the graph, in graph order (eq. 2)."""
    if not graph.anchors:
        return np.zeros(0)
    target_vec = embedder.embed([normalise_category(target)])[0]
    categories = embedder.embed([normalise_category(a.category) for a in graph.anchors])
    sim_cat = categories @ target_vec  # rows are L2-normalised: cosine similarity (eq. 1)
    contexts = [spatial_context(graph, a) for a in graph.anchors]
    sim_space = np.zeros(len(contexts))
    with_context = [i for i, c in enumerate(contexts) if c is not None]
    if with_context:
        vectors = embedder.embed([contexts[i] for i in with_context])
        sim_space[with_context] = vectors @ target_vec
    confidence = np.array([a.confidence for a in graph.anchors])
    return confidence * np.exp(sim_cat + sim_space)


def anchor_covariance(anchor: Anchor, params: IgmParams) -> np.ndarray:
    """Sigma_k: the footprint's uniform-distribution covariance plus the target spread (eq. 5)."""
    lo, hi = anchor.footprint
    half = 0.5 * (hi - lo)
    return np.diag(half**2 / 3.0 + params.target_spread**2)


def prior_components(
    graph: SceneGraph, target: str, embedder: TextEmbedder, params: IgmParams | None = None
) -> PriorComponents | None:
    """The GMM of eqs. 3-5 for a target, or None when the graph carries no usable prior."""
    params = params or IgmParams()
    scores = association_scores(graph, target, embedder)
    total = float(scores.sum()) if scores.size else 0.0
    if total <= 0.0 or not np.isfinite(total):
        return None
    keep = scores > 0
    anchors = [a for a, k in zip(graph.anchors, keep, strict=True) if k]
    return PriorComponents(
        anchor_ids=np.array([a.id for a in anchors], dtype=np.int64),
        mu=np.array([a.position_2d for a in anchors]),
        sigma=np.array([anchor_covariance(a, params) for a in anchors]),
        phi=scores[keep] / total,  # eq. 4
        scores=scores[keep],
    )


def build_igm(graph: SceneGraph, target: str, grid, embedder: TextEmbedder, params: IgmParams | None = None):
    """The IGM for ``target`` on ``grid`` (an ``igv._core.mapping.Grid2D``): an ``InfoGainMap``."""
    from igv import native_core

    params = params or IgmParams()
    igm = native_core().mapping.InfoGainMap(grid, truncation_sigmas=params.truncation_sigmas)
    components = prior_components(graph, target, embedder, params)
    if components is None:
        warnings.warn(
            f"scene graph has no anchor with a positive score for {target!r} "
            f"({len(graph.anchors)} anchors): using a uniform prior",
            stacklevel=2,
        )
        igm.set_uniform()
        return igm
    igm.set_anchors(components.mu, components.sigma, components.phi)
    return igm
