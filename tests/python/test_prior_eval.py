"""Prior evaluation: instance matching per group, P@1m masks, baseline priors and IGM mode ranks, on
hand-made graphs and fields whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from igv.knowledge.embeddings import MiniLMEmbedder
from igv.scene_graph.graph import Anchor, SceneGraph
from igv.sim.prior_eval import (
    evaluate_igm,
    evaluate_instances,
    igm_modes,
    mode_rank,
    near_mask,
    room_only_prior,
    uniform_prior,
)
from test_prior_build import room_world


@pytest.fixture(scope="module")
def minilm() -> MiniLMEmbedder:
    return MiniLMEmbedder()


def anchor(i: int, category: str, xyz, half=0.05) -> Anchor:
    c = np.asarray(xyz, dtype=float)
    return Anchor(i, category, 0.9, c, c - half, c + half)


def test_matching_groups_gates_and_one_to_one():
    w = room_world()  # Table (5) at (1.0, 3.2), Vase (6) on it, Bed (7) at (3.8, 1.0) 2.0 x 1.6
    g = SceneGraph(
        anchors=[
            anchor(0, "Vase", [1.3, 3.2, 0.85]),  # 0.3 m off: a match
            anchor(
                1, "Vase", [1.0, 3.25, 0.85]
            ),  # closer: takes the vase, the other becomes a false positive
            anchor(
                2, "Table", [1.0, 2.5, 0.5]
            ),  # 0.7 m from the centre, outside the 1.0 x 0.6 footprint: no match
            anchor(
                3, "Bed", [4.75, 1.0, 0.4]
            ),  # 0.95 m from the centre but on the bed (inside its footprint)
            anchor(
                4, "Bottle", [2.0, 2.0, 0.5]
            ),  # a category with no instance: a small-object false positive
        ],
        metadata={"diagnostics": {"seen_pixels": {"5": 100, "6": 40}}},
    )
    r = evaluate_instances(g, w)
    f, s = r.groups["furniture"], r.groups["small"]
    assert (f.instances, f.matched, f.anchors) == (2, 1, 2)  # bed matched, table not
    assert (s.instances, s.matched, s.anchors) == (1, 1, 3)  # vase matched once; extra vase and bottle
    assert s.precision == pytest.approx(1 / 3) and f.recall == 0.5
    assert s.error_2d == [pytest.approx(0.05)]
    assert {m["category"] for m in r.missed} == {"Table"}
    assert {(p["category"], p["group"]) for p in r.false_positives} == {
        ("Vase", "small"),
        ("Table", "furniture"),
        ("Bottle", "small"),
    }
    # The bed never showed a pixel: it does not count in seen recall.
    assert (f.seen_instances, f.seen_matched) == (1, 0)


def test_visible_recall_threshold_k_keeps_every_instance_in_the_headline():
    w = room_world()  # Table 5 showed 100 pixels, Vase 6 40 pixels, Bed 7 none
    g = SceneGraph(
        anchors=[anchor(0, "Vase", [1.0, 3.2, 0.85]), anchor(1, "Table", [1.0, 3.2, 0.5])],
        metadata={"diagnostics": {"seen_pixels": {"5": 100, "6": 40}}},
    )
    r1, r50 = evaluate_instances(g, w, min_seen_pixels=1), evaluate_instances(g, w, min_seen_pixels=50)
    for r in (r1, r50):  # the headline counts all instances whatever k is
        assert (r.groups["furniture"].instances, r.groups["furniture"].matched) == (2, 1)
        assert (r.groups["small"].instances, r.groups["small"].matched) == (1, 1)
    assert r1.groups["small"].seen_instances == 1 and r50.groups["small"].seen_instances == 0  # 40 < 50
    assert r50.groups["furniture"].seen_recall == 1.0  # the table (100 px) is the only visible one
    with pytest.raises(ValueError, match="min_seen_pixels"):
        evaluate_instances(g, w, min_seen_pixels=0)


def test_near_mask_is_the_success_radius_around_footprints():
    w = room_world()
    near = near_mask(w, [w.instance(6)], radius=1.0)  # vase footprint 0.2 x 0.2 at (1.0, 3.2)
    centres = w.cell_centres()
    d = np.maximum(np.abs(centres - [1.0, 3.2]) - 0.1, 0.0)
    np.testing.assert_array_equal(near, np.hypot(d[..., 0], d[..., 1]) <= 1.0)


def test_uniform_and_room_priors_are_distributions_on_the_floor(minilm):
    w = room_world()
    u = uniform_prior(w)
    assert u.sum() == pytest.approx(1.0) and np.all(u[~w.floor_mask] == 0) and np.ptp(u[w.floor_mask]) == 0
    room, room_type = room_only_prior(w, "Vase", minilm)
    assert room_type == "Bedroom"  # the only room type of this world
    np.testing.assert_allclose(room, u)


def test_modes_are_ordered_and_ranked():
    mass = np.zeros((40, 40))
    mass[10, 10] = 1.0  # weak peak
    mass[30, 30] = 3.0  # strong peak
    mass[30, 31] = 3.0  # plateau: one mode, not two
    mass /= mass.sum()
    modes, strength = igm_modes(mass, resolution=0.05, mode_radius=0.1)
    assert modes.tolist() == [[30, 30], [10, 10]]
    assert strength[0] > strength[1]
    near = np.zeros_like(mass, dtype=bool)
    near[8:13, 8:13] = True
    assert mode_rank(modes, near) == 2
    assert mode_rank(modes, np.zeros_like(near)) is None
    assert len(igm_modes(np.zeros((5, 5)), 0.05)[0]) == 0


def test_igm_evaluation_points_at_the_vase(minilm):
    w = room_world()
    g = SceneGraph(anchors=[anchor(0, "Vase", [1.0, 3.2, 0.85], half=0.1), anchor(1, "Bed", [3.8, 1.0, 0.3])])
    score = evaluate_igm(g, w, "Vase", minilm, relocation_seed=None)
    assert score.p_igm > 3 * score.p_uniform  # the anchor sits on the only vase
    assert score.rank == 1 and score.modes >= 1
    with pytest.raises(ValueError, match="no instance"):
        evaluate_igm(g, w, "Sofa", minilm)
