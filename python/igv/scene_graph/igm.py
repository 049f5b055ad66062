"""Information Gain Map construction from a scene graph (paper Sec. II-A, eqs. 1-5).

For a target category o_t and each anchor l_k of the graph:

* association (eq. 2): S(o_t, l_k) = C_conf^(k) * exp(sim(v_target, v_cat^(k)) + sim(v_target, v_space^(k)))
  with cosine similarity (eq. 1) between text embeddings of natural-language names
  (``normalise_category``: "HousePlant" -> "house plant").
* spatial context v_space^(k): the embedding of "<support> in a <room type>" when the anchor rests
  on another anchor (an ``on`` edge), "<room type>" when it only has a room, and no term (sim = 0)
  when it has neither.
* weights (eq. 4, with the lifelong belief): phi_k = b_k S_k / sum_j b_j S_j, where b_k in [0, 1] is
  the anchor's existence belief (``Anchor.belief``, updated from searches by ``igv.scene_graph.update``,
  ``docs/lifelong.md``). A graph that was never updated has b_k = 1 for every anchor, so this is eq. 4
  exactly; an anchor a search failed to see where it should have been weighs less, one seen again
  (or newly added) where the target was last seen weighs more. An anchor at the belief floor stays in
  the graph but contributes ~nothing.
* component (eq. 5): mu_k = the anchor centroid projected on the floor; Sigma_k = the covariance of
  a uniform distribution over the anchor's footprint (half extents a: a^2 / 3 per axis) plus an
  isotropic target spread sigma_t^2 (default 0.4 m: a target sits on or beside its anchor, not in it).
* the mixture (eq. 3) is rasterised to probability mass per cell by ``igv._core.mapping.InfoGainMap``.

A graph with no anchors, or whose scores are all zero, carries no prior knowledge: the IGM is
then uniform over the grid and a warning says so.

Similarity scale: ``IgmParams.temperature`` tau divides the exponent,
S = C_conf * exp((sim_cat + sim_space) / tau); tau = 1 is eq. 2 exactly. Sentence embeddings put
unrelated names at cosine 0.1-0.3 rather than Numberbatch's ~0, so with MiniLM eq. 2's contrast
between the best and an unrelated anchor is at most e^2 and often ~2-3x. The default tau = 0.2
rescales MiniLM's compressed similarities. It is the largest tau that reaches 5x uniform P@1m on
ProcTHOR *train* houses 0-7 while keeping ~12 modes (4.71x at 0.25, 5.96x at 0.2 with 12.4 modes, 7.9x at
0.15, 9.9x at 0.1 with the prior collapsing onto ~4 modes; docs/prior.md), never chosen on the dev houses
the results are reported on. Use tau = 1 with Numberbatch (the paper's setup).

Unknown words: an embedder that cannot embed a phrase (``NumberbatchEmbedder`` raises KeyError for a
phrase none of whose words it knows) makes the target an error (ValueError naming it: there is no
prior for a word the knowledge source does not know), while an anchor category or context it cannot
embed contributes sim = 0 for that term, with one warning listing the phrases.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from igv.knowledge.categories import normalise_category
from igv.knowledge.embeddings import TextEmbedder
from igv.scene_graph.graph import Anchor, SceneGraph


@lru_cache(maxsize=8192)
def _natural(name: str) -> str:
    """normalise_category, memoised: a graph repeats a few dozen names over hundreds of anchors."""
    return normalise_category(name)


DEFAULT_TEMPERATURE = 0.2  # MiniLM similarity scale, selected on train houses (module docstring)


@dataclass(frozen=True)
class IgmParams:
    """How anchors become Gaussian components (eq. 5)."""

    target_spread: float = 0.4  # sigma_t (m): how far a target strays from its anchor
    truncation_sigmas: float = 4.0
    temperature: float = DEFAULT_TEMPERATURE  # tau of the exponent (module docstring); 1 = eq. 2 exactly

    def __post_init__(self) -> None:
        if not self.target_spread > 0:
            raise ValueError(f"target_spread must be > 0 m, got {self.target_spread}")
        if not (np.isfinite(self.temperature) and self.temperature > 0):
            raise ValueError(f"temperature must be a finite value > 0, got {self.temperature}")


@dataclass
class PriorComponents:
    """The GMM of eq. 3: one row per anchor (ids in ``anchor_ids``)."""

    anchor_ids: np.ndarray  # (K,) int
    mu: np.ndarray  # (K, 2)
    sigma: np.ndarray  # (K, 2, 2)
    phi: np.ndarray  # (K,) sums to 1: b_k S_k / sum_j b_j S_j (eq. 4 with belief)
    scores: np.ndarray  # (K,) S(o_t, l_k), eq. 2
    beliefs: np.ndarray | None = None  # (K,) b_k (None: all 1)


def spatial_context(
    graph: SceneGraph,
    anchor: Anchor,
    supports: dict[int, Anchor] | None = None,
    rooms: dict[int, str] | None = None,
) -> str | None:
    """The phrase whose embedding is v_space^(k), or None when the anchor has no context.

    ``supports`` (anchor id -> supporting anchor) and ``rooms`` (room id -> type) may be passed
    precomputed (``_context_maps``) to avoid scanning the edge list once per anchor.
    """
    if supports is None or rooms is None:
        supports, rooms = _context_maps(graph)
    room = _natural(rooms[anchor.room_id]) if anchor.room_id is not None else None
    support = supports.get(anchor.id)
    if support is not None and room is not None:
        return f"{_natural(support.category)} in a {room}"
    if support is not None:
        return _natural(support.category)
    return room


def _context_maps(graph: SceneGraph) -> tuple[dict[int, Anchor], dict[int, str]]:
    by_id = {a.id: a for a in graph.anchors}
    supports: dict[int, Anchor] = {}
    for e in graph.edges:
        if e.kind == "on" and e.source not in supports:  # the first "on" edge, as SceneGraph.find_support
            supports[e.source] = by_id[e.target]
    return supports, {r.id: r.type for r in graph.rooms}


def _embed_known(embedder: TextEmbedder, phrases: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Embeddings of the phrases and a mask of those the embedder knows (unknown rows are zero)."""
    try:
        return embedder.embed(phrases), np.ones(len(phrases), dtype=bool)
    except KeyError:
        pass
    unique = list(dict.fromkeys(phrases))
    rows: dict[str, np.ndarray | None] = {}
    for p in unique:
        try:
            rows[p] = embedder.embed([p])[0]
        except KeyError:
            rows[p] = None
    known = np.array([rows[p] is not None for p in phrases])
    out = np.zeros((len(phrases), embedder.dim), dtype=np.float32)
    for i, p in enumerate(phrases):
        if rows[p] is not None:
            out[i] = rows[p]
    unknown = sorted({p for p in unique if rows[p] is None})
    warnings.warn(f"{embedder.name} cannot embed {unknown}: their similarity terms count as 0", stacklevel=3)
    return out, known


def association_scores(
    graph: SceneGraph, target: str, embedder: TextEmbedder, temperature: float = DEFAULT_TEMPERATURE
) -> np.ndarray:
    """S(o_t, l_k) for every anchor of the graph, in graph order (eq. 2; ``temperature`` 1 = eq. 2)."""
    if not graph.anchors:
        return np.zeros(0)
    target_name = _natural(target)
    try:
        target_vec = embedder.embed([target_name])[0]
    except KeyError as exc:
        raise ValueError(
            f"target {target!r} ({target_name!r}) is unknown to the embedder {embedder.name}: "
            f"no commonsense prior can be built for it"
        ) from exc
    categories, _ = _embed_known(embedder, [_natural(a.category) for a in graph.anchors])
    sim_cat = categories @ target_vec  # rows are L2-normalised: cosine similarity (eq. 1); unknown rows: 0
    supports, rooms = _context_maps(graph)
    contexts = [spatial_context(graph, a, supports, rooms) for a in graph.anchors]
    sim_space = np.zeros(len(contexts))
    with_context = [i for i, c in enumerate(contexts) if c is not None]
    if with_context:
        vectors, _ = _embed_known(embedder, [contexts[i] for i in with_context])
        sim_space[with_context] = vectors @ target_vec
    confidence = np.array([a.confidence for a in graph.anchors])
    return confidence * np.exp((sim_cat + sim_space) / temperature)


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
    scores = association_scores(graph, target, embedder, params.temperature)
    beliefs = np.array([a.belief for a in graph.anchors], dtype=np.float64)
    weights = beliefs * scores  # b_k S_k: eq. 4 with the lifelong belief (module docstring)
    total = float(weights.sum()) if weights.size else 0.0
    if total <= 0.0 or not np.isfinite(total):
        return None
    keep = weights > 0
    anchors = [a for a, k in zip(graph.anchors, keep, strict=True) if k]
    lo = np.array([a.box_min[:2] for a in anchors])
    hi = np.array([a.box_max[:2] for a in anchors])
    # Sigma_k as in anchor_covariance, for all anchors at once.
    variances = (0.5 * (hi - lo)) ** 2 / 3.0 + params.target_spread**2
    sigma = np.zeros((len(anchors), 2, 2))
    sigma[:, 0, 0], sigma[:, 1, 1] = variances[:, 0], variances[:, 1]
    return PriorComponents(
        anchor_ids=np.array([a.id for a in anchors], dtype=np.int64),
        mu=np.array([a.centroid[:2] for a in anchors]),  # the centroid's ground projection (eq. 3)
        sigma=sigma,
        phi=weights[keep] / total,  # eq. 4 with belief: phi_k = b_k S_k / sum_j b_j S_j
        scores=scores[keep],
        beliefs=beliefs[keep],
    )


def build_igm(graph: SceneGraph, target: str, grid, embedder: TextEmbedder, params: IgmParams | None = None):
    """The IGM for ``target`` on ``grid`` (an ``igv._core.mapping.Grid2D``): an ``InfoGainMap``."""
    params = params or IgmParams()
    components = prior_components(graph, target, embedder, params)
    if components is None:
        warnings.warn(
            f"scene graph has no anchor with a positive score for {target!r} "
            f"({len(graph.anchors)} anchors): using a uniform prior",
            stacklevel=2,
        )
    return igm_from_components(components, grid, params)


def igm_from_components(components: PriorComponents | None, grid, params: IgmParams | None = None):
    """Rasterise eq. 3 for already computed components; None (no usable prior) gives a uniform IGM."""
    from igv import native_core

    params = params or IgmParams()
    igm = native_core().mapping.InfoGainMap(grid, truncation_sigmas=params.truncation_sigmas)
    if components is None:
        igm.set_uniform()
    else:
        igm.set_anchors(components.mu, components.sigma, components.phi)
    return igm
