"""Split-anchor merging (``graph.merge_split_anchors``): pieces of one occluded object join, genuinely
separate neighbours (chairs at a table, two beds, pieces with a night stand between them) stay apart.
Hand-built anchors with boxes whose answer follows from the rule and the size tables."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from igv.knowledge.sizes import CATEGORY_MIN_SIZES, CATEGORY_SIZES, size_prior_from_assets
from igv.scene_graph.graph import Anchor, SplitMergeParams, merge_split_anchors


def box_anchor(i: int, category: str, lo, hi, n: int = 100, n_obs: int = 3, conf: float = 0.8) -> Anchor:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Anchor(i, category, conf, 0.5 * (lo + hi), lo, hi, num_points=n, n_obs=n_obs)


def test_counter_front_seen_in_two_pieces_becomes_one_anchor():
    # A 3 m counter front (x = 3.0, flat) whose middle 0.6 m is hidden behind a stool.
    a = box_anchor(0, "CounterTop", [3.0, 0.0, 0.05], [3.0, 1.2, 0.9], n=300)
    b = box_anchor(1, "CounterTop", [3.0, 1.8, 0.05], [3.0, 3.0, 0.9], n=100, n_obs=5)
    out = merge_split_anchors([a, b])
    assert len(out) == 1
    m = out[0]
    np.testing.assert_allclose(m.box_min, [3.0, 0.0, 0.05])
    np.testing.assert_allclose(m.box_max, [3.0, 3.0, 0.9])
    # Centroid weighted by voxel count: (300 * 0.6 + 100 * 2.4) / 400 = 1.05 in y.
    assert m.centroid[1] == pytest.approx(1.05)
    assert (m.num_points, m.n_obs, m.id) == (400, 5, 0)


def test_counter_in_five_pieces_merges_transitively():
    pieces = [box_anchor(k, "CounterTop", [3.0, 0.6 * k, 0.05], [3.0, 0.6 * k + 0.3, 0.9]) for k in range(5)]
    out = merge_split_anchors(pieces)
    assert len(out) == 1
    np.testing.assert_allclose(out[0].box_max[:2], [3.0, 2.7])


def test_two_chairs_at_a_table_stay_apart():
    # Chairs 0.45 m wide, 0.3 m apart: the union is 1.2 m long, longer than any chair.
    assert 1.2 > CATEGORY_SIZES["Chair"][0] * 1.1 + 0.05
    a = box_anchor(0, "Chair", [0.0, 0.0, 0.0], [0.45, 0.45, 0.9])
    b = box_anchor(1, "Chair", [0.75, 0.0, 0.0], [1.2, 0.45, 0.9])
    assert len(merge_split_anchors([a, b])) == 2
    # Touching chairs too (no gap): the size test alone keeps them apart.
    c = box_anchor(2, "Chair", [0.45, 0.0, 0.0], [0.9, 0.45, 0.9])
    assert len(merge_split_anchors([a, c])) == 2


def test_two_twin_beds_stay_apart_although_their_union_fits_a_king_bed():
    # Two 1.0 x 2.0 beds 0.4 m apart: the 2.4 x 2.0 union fits the largest bed ...
    a = box_anchor(0, "Bed", [0.0, 0.0, 0.0], [1.0, 2.0, 0.6])
    b = box_anchor(1, "Bed", [1.4, 0.0, 0.0], [2.4, 2.0, 0.6])
    long_, short, _ = CATEGORY_SIZES["Bed"]
    assert 2.4 <= long_ * 1.1 + 0.05 and 2.0 <= short * 1.1 + 0.05
    # ... so without the whole-object test they would merge; with it each is a whole bed.
    assert len(merge_split_anchors([a, b], min_size_prior={})) == 1
    assert len(merge_split_anchors([a, b])) == 2


def test_bed_seen_as_foot_face_and_far_side_merges():
    # The bed's foot face (flat, y = 1.7) and its far side 0.5 m beyond: neither is a whole bed.
    face = box_anchor(0, "Bed", [3.8, 1.7, 0.03], [5.2, 1.7, 1.2])
    side = box_anchor(1, "Bed", [5.7, 1.7, 0.03], [6.2, 3.8, 1.2])
    out = merge_split_anchors([face, side])
    assert len(out) == 1
    np.testing.assert_allclose(out[0].box_min[:2], [3.8, 1.7])


def test_night_stand_between_two_pieces_separates_them():
    a = box_anchor(0, "Bed", [0.0, 0.0, 0.0], [0.6, 2.0, 0.6])
    b = box_anchor(1, "Bed", [1.1, 0.0, 0.0], [1.7, 2.0, 0.6])
    stand = box_anchor(2, "SideTable", [0.65, 0.1, 0.0], [1.05, 0.5, 0.55])
    out = merge_split_anchors([a, b, stand])
    assert sorted(x.category for x in out) == ["Bed", "Bed", "SideTable"]
    # A vase standing on top of the pieces is not in the gap's height band: the pieces merge.
    vase = box_anchor(3, "Vase", [0.7, 0.2, 0.6], [0.8, 0.3, 0.9])
    assert sorted(x.category for x in merge_split_anchors([a, b, vase])) == ["Bed", "Vase"]


def test_free_space_evidence_separates_pieces_when_given():
    a = box_anchor(0, "Sofa", [0.0, 0.0, 0.0], [0.6, 0.0, 0.9])
    b = box_anchor(1, "Sofa", [1.0, 0.0, 0.0], [1.6, 0.0, 0.9])
    calls = []

    def free(lo, hi, z0, z1):
        calls.append((lo.copy(), hi.copy(), z0, z1))
        return 0.9

    assert len(merge_split_anchors([a, b], free_fraction=free)) == 2
    lo, hi, z0, z1 = calls[0]  # the gap region: x in [0.6, 1.0] on the shared y = 0 line, z [0, 0.9]
    np.testing.assert_allclose(lo, [0.6, 0.0])
    np.testing.assert_allclose(hi, [1.0, 0.0])
    assert (z0, z1) == (0.0, 0.9)
    assert len(merge_split_anchors([a, b], free_fraction=lambda *args: 0.1)) == 1


def test_limits_unknown_category_other_category_and_far_pieces():
    a = box_anchor(0, "Spaceship", [0.0, 0.0, 0.0], [0.5, 0.0, 0.5])
    b = box_anchor(1, "Spaceship", [0.6, 0.0, 0.0], [1.0, 0.0, 0.5])
    assert len(merge_split_anchors([a, b])) == 2  # no size prior: never merged
    c = box_anchor(2, "CounterTop", [0.0, 0.0, 0.05], [0.0, 1.0, 0.9])
    d = box_anchor(3, "DiningTable", [0.0, 1.2, 0.05], [0.0, 2.0, 0.75])
    assert len(merge_split_anchors([c, d])) == 2  # different categories
    e = box_anchor(4, "CounterTop", [0.0, 2.2, 0.05], [0.0, 2.8, 0.9])
    # 1.2 m apart (the union, 2.8 m, fits a counter): merged only when max_gap allows the gap.
    assert len(merge_split_anchors([c, e], SplitMergeParams(max_gap=1.0))) == 2
    assert len(merge_split_anchors([c, e], SplitMergeParams(max_gap=1.3))) == 1
    assert merge_split_anchors([]) == []


def test_params_are_validated():
    with pytest.raises(ValueError, match="max_gap"):
        SplitMergeParams(max_gap=-1.0)
    with pytest.raises(ValueError, match="max_free_fraction"):
        SplitMergeParams(max_free_fraction=1.5)


SHARED = Path(
    os.environ.get("IGV_SHARED_DATA", Path(__file__).resolve().parents[2] / ".." / "shared" / "data")
)
ASSETS = SHARED / "procthor" / "asset-database.json"


@pytest.mark.skipif(not ASSETS.exists(), reason=f"shared asset catalogue not found at {ASSETS}")
def test_size_tables_equal_the_asset_catalogue():
    from igv.sim.procthor import load_assets

    db = load_assets(ASSETS)
    assert size_prior_from_assets(db) == CATEGORY_SIZES
    assert size_prior_from_assets(db, largest=False) == CATEGORY_MIN_SIZES
    for category, (lo, hi) in {k: (CATEGORY_MIN_SIZES[k], v) for k, v in CATEGORY_SIZES.items()}.items():
        assert all(a <= b for a, b in zip(lo, hi, strict=True)), category
