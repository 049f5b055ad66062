"""IGM construction (eqs. 2-5): association scores by hand, Sigma_k, the rasterised GMM against numpy, and
the documented bad-input behaviour (no anchors, all-zero scores, unknown words).

The embedder is a real ``NumberbatchEmbedder`` reading a small file in the official text format whose
vectors are chosen here, so every cosine similarity - and hence every S(o_t, l_k) - is known exactly.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from igv import native_core
from igv.knowledge.embeddings import NumberbatchEmbedder
from igv.scene_graph.graph import Anchor, Room, build_scene_graph
from igv.scene_graph.igm import IgmParams, association_scores, build_igm, prior_components, spatial_context

# Unit vectors in R^4 with hand-picked cosines to "vase".
E = np.eye(4)
VECTORS = {
    "vase": E[0],
    "table": 0.6 * E[0] + 0.8 * E[1],  # cos(vase, table) = 0.6
    "bed": E[2],  # cos(vase, bed) = 0
    "living_room": 0.8 * E[0] + 0.6 * E[3],  # cos = 0.8
    "bedroom": E[3],  # cos = 0
    "in": E[1],  # only reached through OOV back-off of "table in a living room"
    "a": E[2],
}


@pytest.fixture()
def embedder(tmp_path) -> NumberbatchEmbedder:
    path = tmp_path / "numberbatch.txt"
    rows = [f"{k} " + " ".join(f"{v:.6f}" for v in vec) for k, vec in VECTORS.items()]
    path.write_text(f"{len(rows)} 4\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return NumberbatchEmbedder(path)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _box(cx: float, cy: float, z0: float, sx: float, sy: float, sz: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([cx - sx / 2, cy - sy / 2, z0]), np.array([cx + sx / 2, cy + sy / 2, z0 + sz])


def house_graph(confidences=(0.9, 0.8, 0.5)):
    """A table (living room) with a vase on it, and a bed (bedroom)."""
    rooms = [
        Room(0, "LivingRoom", [(0, 0), (4, 0), (4, 4), (0, 4)]),
        Room(1, "Bedroom", [(4, 0), (8, 0), (8, 4), (4, 4)]),
    ]
    t_lo, t_hi = _box(1.0, 1.0, 0.0, 1.2, 0.8, 0.7)
    v_lo, v_hi = _box(1.0, 1.0, 0.7, 0.2, 0.2, 0.3)
    b_lo, b_hi = _box(6.0, 2.0, 0.0, 2.0, 1.6, 0.5)
    anchors = [
        Anchor(0, "Table", confidences[0], 0.5 * (t_lo + t_hi), t_lo, t_hi),
        Anchor(1, "Vase", confidences[1], 0.5 * (v_lo + v_hi), v_lo, v_hi),
        Anchor(2, "Bed", confidences[2], 0.5 * (b_lo + b_hi), b_lo, b_hi),
    ]
    return build_scene_graph(anchors, rooms)


def test_spatial_context_phrases():
    g = house_graph()
    assert [spatial_context(g, a) for a in g.anchors] == ["living room", "table in a living room", "bedroom"]


def test_association_scores_equal_eq2_by_hand(embedder):
    g = house_graph()
    # "table in a living room" is not a Numberbatch row: OOV back-off = mean of its known unit word vectors
    # ("living" and "room" are not rows; "living_room" is one only as a whole phrase).
    context_vase = _unit(np.mean([VECTORS["table"], VECTORS["in"], VECTORS["a"]], axis=0))
    expected = np.array(
        [
            0.9 * math.exp(0.6 + 0.8),  # table: sim(vase, table) + sim(vase, living room)
            0.8 * math.exp(1.0 + float(context_vase @ VECTORS["vase"])),  # vase on the table
            0.5 * math.exp(0.0 + 0.0),  # bed in the bedroom
        ]
    )
    np.testing.assert_allclose(association_scores(g, "Vase", embedder, temperature=1.0), expected, rtol=1e-5)


def test_temperature_divides_the_exponent(embedder):
    g = house_graph()
    s1 = association_scores(g, "vase", embedder, temperature=1.0)
    s_half = association_scores(g, "vase", embedder, temperature=0.5)
    c = np.array([a.confidence for a in g.anchors])
    # S/C = exp(x) at tau = 1 and exp(2x) at tau = 0.5.
    np.testing.assert_allclose(s_half / c, (s1 / c) ** 2, rtol=1e-5)
    with pytest.raises(ValueError, match="temperature"):
        IgmParams(temperature=0.0)


def test_components_weights_and_covariance(embedder):
    g = house_graph()
    comp = prior_components(g, "vase", embedder, IgmParams(target_spread=0.4))
    scores = association_scores(g, "vase", embedder)
    np.testing.assert_allclose(comp.phi, scores / scores.sum())  # eq. 4
    np.testing.assert_allclose(comp.mu, [[1.0, 1.0], [1.0, 1.0], [6.0, 2.0]])
    # Table footprint 1.2 x 0.8: uniform variance (a^2 / 3 with half sides a) plus sigma_t^2.
    np.testing.assert_allclose(comp.sigma[0], np.diag([0.6**2 / 3 + 0.16, 0.4**2 / 3 + 0.16]))
    assert comp.sigma[0][0, 1] == 0.0


def test_igm_mass_equals_numpy_gmm(embedder):
    g = house_graph()
    grid = native_core().mapping.Grid2D.covering(-1.0, -1.0, 10.0, 6.0, 0.05)
    params = IgmParams(truncation_sigmas=12.0)  # no truncation to speak of: compare with the exact mixture
    mass = np.array(build_igm(g, "vase", grid, embedder, params).mass())
    comp = prior_components(g, "vase", embedder, params)
    xs = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    ys = grid.origin_y + (np.arange(grid.height) + 0.5) * grid.resolution
    pts = np.stack(np.meshgrid(xs, ys), axis=-1)
    density = np.zeros(grid.shape)
    for mu, sigma, phi in zip(comp.mu, comp.sigma, comp.phi, strict=True):
        d = pts - mu
        q = np.einsum("...i,ij,...j->...", d, np.linalg.inv(sigma), d)
        density += phi * np.exp(-0.5 * q) / (2 * np.pi * np.sqrt(np.linalg.det(sigma)))
    np.testing.assert_allclose(mass, density / density.sum(), atol=1e-10)
    assert mass.sum() == pytest.approx(1.0)


def test_no_anchors_gives_uniform_prior_with_warning(embedder):
    g = build_scene_graph([], [Room(0, "Bedroom", [(0, 0), (1, 0), (1, 1)])])
    grid = native_core().mapping.Grid2D.covering(0.0, 0.0, 2.0, 1.0, 0.1)
    with pytest.warns(UserWarning, match="uniform prior"):
        igm = build_igm(g, "vase", grid, embedder)
    np.testing.assert_allclose(np.array(igm.mass()), 1.0 / (grid.height * grid.width))
    assert prior_components(g, "vase", embedder) is None


def test_all_zero_scores_give_uniform_prior_with_warning(embedder):
    g = house_graph(confidences=(0.0, 0.0, 0.0))  # never confirmed: C_conf = 0 for every anchor
    np.testing.assert_array_equal(association_scores(g, "vase", embedder), 0.0)
    grid = native_core().mapping.Grid2D.covering(-1.0, -1.0, 10.0, 6.0, 0.1)
    with pytest.warns(UserWarning, match="3 anchors.*uniform prior"):
        igm = build_igm(g, "vase", grid, embedder)
    assert np.ptp(np.array(igm.mass())) == 0.0


def test_unknown_target_is_a_clear_error(embedder):
    with pytest.raises(ValueError, match="'zebra'.*unknown to the embedder"):
        association_scores(house_graph(), "Zebra", embedder)


def test_unknown_anchor_category_counts_as_zero_similarity(embedder):
    g = house_graph()
    g.anchors[2].category = "Hammock"  # no Numberbatch row, no known word
    with pytest.warns(UserWarning, match="hammock"):
        scores = association_scores(g, "vase", embedder, temperature=1.0)
    assert scores[2] == pytest.approx(0.5 * math.exp(0.0 + 0.0))  # sim_cat = 0, context "bedroom" = 0
    assert scores[0] == pytest.approx(0.9 * math.exp(0.6 + 0.8), rel=1e-5)


def test_higher_scoring_anchor_holds_the_igm_peak(embedder):
    g = house_graph()
    grid = native_core().mapping.Grid2D.covering(-1.0, -1.0, 10.0, 6.0, 0.05)
    mass = np.array(build_igm(g, "vase", grid, embedder).mass())
    row, col = np.unravel_index(np.argmax(mass), mass.shape)
    peak = np.array([grid.origin_x + (col + 0.5) * 0.05, grid.origin_y + (row + 0.5) * 0.05])
    assert np.linalg.norm(peak - [1.0, 1.0]) < 0.1  # the table + vase, not the bed
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a normal build warns about nothing
        build_igm(g, "vase", grid, embedder)


def test_set_uniform_binding_replaces_a_gmm():
    grid = native_core().mapping.Grid2D.covering(0.0, 0.0, 3.0, 2.0, 0.1)
    igm = native_core().mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[1.0, 1.0]]), np.eye(2)[None] * 0.1, np.array([1.0]))
    assert igm.has_anchors and igm.best_unexplored_mode() is not None
    igm.set_uniform()
    n = grid.height * grid.width
    assert not igm.has_anchors and igm.best_unexplored_mode() is None
    np.testing.assert_allclose(np.array(igm.mass()), 1.0 / n)
    assert np.array(igm.entropy()).sum() == pytest.approx(math.log2(n))  # entropy of a uniform law
