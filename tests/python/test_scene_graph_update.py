"""The lifelong scene-graph update (igv.scene_graph.update, docs/lifelong.md): confirm / move / add /
lose-belief on hand-built graphs and evidence with the beliefs computed by hand, idempotence, the bounded
change log, the IGM of an updated graph, reading format versions 1 and 2, evidence files and the agent's
evidence, and ``igv prior update``.

Hand arithmetic uses the documented defaults: recall r = 0.95, false-positive rate f = 0.05 (0.2 untrusted),
belief cap 0.9, floor 0.02, new-anchor prior 0.5, position gain 0.5, and the simulated detector's curve
P = 0.95 sigmoid((a - 0.0015) / 0.0005) sigmoid((4 - d) / 0.4).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from igv.scene_graph.graph import Anchor, Room, SceneGraph, build_scene_graph
from igv.scene_graph.update import (
    Detection3D,
    DetectionModel,
    EvidenceFormatError,
    EvidenceMismatchError,
    SearchEvidence,
    UpdateParams,
    changes_of,
    update_graph,
)

RES = 0.1
SHAPE = (40, 80)  # 8 x 4 m from the origin


def _sig(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


def _box(cx, cy, z0, sx, sy, sz):
    return np.array([cx - sx / 2, cy - sy / 2, z0]), np.array([cx + sx / 2, cy + sy / 2, z0 + sz])


def home() -> SceneGraph:
    """Living room (x 0-4) with a table and a book on it; bedroom (x 4-8) with a bed."""
    rooms = [
        Room(0, "LivingRoom", [(0, 0), (4, 0), (4, 4), (0, 4)]),
        Room(1, "Bedroom", [(4, 0), (8, 0), (8, 4), (4, 4)]),
    ]
    t_lo, t_hi = _box(1.0, 1.0, 0.0, 1.2, 0.8, 0.7)
    k_lo, k_hi = _box(1.0, 1.0, 0.7, 0.2, 0.2, 0.05)
    b_lo, b_hi = _box(6.0, 2.0, 0.0, 2.0, 1.6, 0.5)
    anchors = [
        Anchor(0, "DiningTable", 0.9, 0.5 * (t_lo + t_hi), t_lo, t_hi),
        Anchor(1, "Book", 0.9, 0.5 * (k_lo + k_hi), k_lo, k_hi),
        Anchor(2, "Bed", 0.8, 0.5 * (b_lo + b_hi), b_lo, b_hi),
    ]
    return build_scene_graph(anchors, rooms, metadata={"house": "home"})


def evidence(detections=(), observed=1.0, time=1.0, searched=("Book",), near=2.0, **kw) -> SearchEvidence:
    obs = np.full(SHAPE, observed, dtype=np.float32) if np.isscalar(observed) else observed
    return SearchEvidence(
        time=time,
        searched_categories=searched,
        detections=list(detections),
        observed=obs,
        grid_origin=(0.0, 0.0),
        grid_resolution=RES,
        nearest_view=None if near is None else np.full(SHAPE, near, dtype=np.float32),
        **kw,
    )


def book_at(x, y, z=0.75, score=0.8, trusted=True, step=5):
    return Detection3D(np.array([x, y, z]), "Book", score, trusted, step)


def book_miss_probability(d: float, o: float = 1.0) -> float:
    """P_d of the 0.2 x 0.2 x 0.05 book at distance d by hand: mean projected area (Cauchy) over the
    image footprint (hfov 79 deg, aspect 0.75), then the simulated detector's curve."""
    area = 0.5 * (0.2 * 0.2 + 0.2 * 0.05 + 0.2 * 0.05)  # 0.03 m^2
    image = (2 * d * math.tan(math.radians(79.0) / 2)) ** 2 * 0.75
    a = area / image
    return o * 0.95 * _sig((a - 0.0015) / 0.0005) * _sig((4.0 - d) / 0.4)


# --- confirm / move / add / lose belief -----------------------------------------------------------------
def test_confirm_raises_belief_refines_position_and_stamps_last_seen():
    g = home()
    out = update_graph(g, evidence([book_at(1.04, 1.0)], time=3.0, source="run-a"))
    book = out.anchor(1)
    # Prior belief 1 (never questioned) is capped at 0.9: b' = 0.9 r / (0.9 r + 0.1 f).
    assert book.belief == pytest.approx(0.9 * 0.95 / (0.9 * 0.95 + 0.1 * 0.05))  # 0.994186
    np.testing.assert_allclose(book.centroid, [1.02, 1.0, 0.725])  # xy half-way to the detection, z kept
    np.testing.assert_allclose(book.box_min[:2], [0.92, 0.9])
    assert book.last_seen == 3.0 and book.confirmed_by == "run-a" and book.created_by == "prior"
    assert book.n_obs == 2  # one more view
    (change,) = changes_of(out, evidence([book_at(1.04, 1.0)], time=3.0, source="run-a").evidence_id)
    assert change.kind == "confirm" and change.old_belief == 1.0 and change.anchor == 1
    assert g.anchor(1).belief == 1.0 and g.anchor(1).centroid[0] == 1.0  # the input is not modified


def test_a_confirmation_that_moves_the_anchor_is_logged_as_move():
    out = update_graph(home(), evidence([book_at(1.4, 1.0)]))
    assert out.anchor(1).centroid[0] == pytest.approx(1.2)  # 1.0 + 0.5 * 0.4
    (change,) = out.history.changes
    assert (
        change.kind == "move"
        and change.old_centroid[0] == 1.0
        and change.new_centroid[0] == pytest.approx(1.2)
    )


def test_untrusted_detection_confirms_weakly_and_adds_nothing():
    out = update_graph(home(), evidence([book_at(1.0, 1.0, trusted=False), book_at(6.5, 3.0, trusted=False)]))
    assert out.anchor(1).belief == pytest.approx(0.9 * 0.95 / (0.9 * 0.95 + 0.1 * 0.2))  # 0.977143
    assert len(out.anchors) == 3


def test_detection_far_from_any_anchor_adds_one_in_its_room_and_the_missed_anchor_loses_belief():
    g = home()
    ev = evidence(
        [book_at(6.5, 3.0, z=0.55, score=0.7), book_at(6.6, 3.0, z=0.55, score=0.7, step=6)], time=2.0
    )
    out = update_graph(g, ev)
    new = out.anchors[-1]
    assert new.id == 3 and new.category == "Book" and new.room_id == 1  # the bedroom
    np.testing.assert_allclose(new.centroid, [6.55, 3.0, 0.55])  # score-weighted mean
    assert new.belief == pytest.approx(0.5 * 0.95 / (0.5 * 0.95 + 0.5 * 0.05))  # 0.95
    assert new.last_seen == 2.0 and new.created_by == "search" and new.n_obs == 2
    assert new.confidence == pytest.approx(0.7)
    assert ("in_room", 3, 1) in {(e.kind, e.source, e.target) for e in out.edges}
    # The book at T lies in observed space (o = 1) viewed from d = 2 m, and was not seen:
    p_d = book_miss_probability(2.0)  # ~0.939
    expected = 0.9 * (1 - p_d) / (0.9 * (1 - p_d) + 0.1 * (1 - 0.05))  # ~0.367
    assert out.anchor(1).belief == pytest.approx(expected)
    assert 0.3 < expected < 0.45  # the arithmetic above, in words: one clear miss leaves about a third
    kinds = sorted(c.kind for c in out.history.changes)
    assert kinds == ["add", "lose_belief"]
    # Only the searched category can lose belief: the bed and the table, also in view, are untouched.
    assert out.anchor(2).belief == 1.0 and out.anchor(0).belief == 1.0


def test_miss_probability_scales_with_observation_confidence_and_distance():
    obs = np.zeros(SHAPE, dtype=np.float32)
    obs[8:12, 8:12] = 0.8  # the book's footprint cells (x, y in [0.9, 1.1]) seen with confidence 0.8
    near = np.full(SHAPE, 3.0, dtype=np.float32)
    ev = SearchEvidence(1.0, ("Book",), [], obs, (0.0, 0.0), RES, nearest_view=near)
    p_d = book_miss_probability(3.0, o=0.8)  # far view: small pixel fraction, lower recall (~0.41)
    expected = 0.9 * (1 - p_d) / (0.9 * (1 - p_d) + 0.1 * 0.95)
    assert update_graph(home(), ev).anchor(1).belief == pytest.approx(expected)
    # Views closer than min_view_distance (1 m) count as 1 m.
    close = update_graph(home(), evidence(near=0.2)).anchor(1).belief
    p1 = book_miss_probability(1.0)
    assert close == pytest.approx(0.9 * (1 - p1) / (0.9 * (1 - p1) + 0.1 * 0.95))


def test_a_high_anchor_counts_as_seen_from_where_it_enters_the_frame():
    g = home()
    g.anchor(1).centroid[2] = 2.3  # a book on a high shelf; the camera (0.88 m, level) passed 1 m from it
    tan_half_v = math.tan(math.radians(79.0) / 2) * 0.75  # vertical half field of view
    d = (2.3 - 0.88) / tan_half_v  # ~2.30 m: no closer view has it in the frame
    p_d = book_miss_probability(d)
    expected = 0.9 * (1 - p_d) / (0.9 * (1 - p_d) + 0.1 * 0.95)
    assert update_graph(g, evidence(near=1.0)).anchor(1).belief == pytest.approx(expected)


def test_poorly_observed_anchor_keeps_its_belief():
    out = update_graph(home(), evidence(observed=0.4))  # below min_observed = 0.5
    assert out.anchor(1).belief == 1.0 and out.history.changes == []
    assert len(out.history.evidence) == 1  # the search is still recorded as applied


def test_repeated_misses_stop_at_the_floor_and_the_anchor_stays():
    g = home()
    beliefs = []
    for t in range(1, 8):
        g = update_graph(g, evidence(time=float(t)))
        beliefs.append(g.anchor(1).belief)
    assert beliefs[0] > beliefs[1] > beliefs[2] == beliefs[-1] == pytest.approx(0.02)  # the floor
    assert len(g.anchors) == 3 and len(g.history.changes) == 3  # at the floor a miss changes nothing
    # Back from the floor with one trusted detection: 0.02 r / (0.02 r + 0.98 f).
    g = update_graph(g, evidence([book_at(1.0, 1.0)], time=9.0))
    assert g.anchor(1).belief == pytest.approx(0.02 * 0.95 / (0.02 * 0.95 + 0.98 * 0.05))  # 0.2794


def test_a_detection_near_an_anchor_explains_it_away():
    g = home()
    lo, hi = _box(1.3, 1.0, 0.7, 0.2, 0.2, 0.05)
    g.anchors.append(Anchor(3, "Book", 0.9, 0.5 * (lo + hi), lo, hi, room_id=0))
    out = update_graph(g, evidence([book_at(1.1, 1.0)]))  # one cluster between two books 0.3 m apart
    assert [c.kind for c in out.history.changes] == ["confirm"]
    assert out.anchor(3).belief == 1.0  # not a miss: a detection of its category is 0.2 m away


# --- matching by the footprint box (large furniture) ----------------------------------------------------
def bed_at(x, y, z=0.5, score=0.8, trusted=True, step=5):
    return Detection3D(np.array([x, y, z]), "Bed", score, trusted, step)


# The confirmation of an anchor never questioned: b~ = min(1, 0.9), b' = 0.9 r / (0.9 r + 0.1 f).
CONFIRMED = 0.9 * 0.95 / (0.9 * 0.95 + 0.1 * 0.05)  # 0.994186


def test_a_detection_on_the_far_end_of_a_bed_confirms_it_in_place():
    # The 2 x 1.6 m bed: centroid (6, 2), footprint x [5, 7], y [1.2, 2.8]. A view from its foot sees the
    # visible-surface centre near one end, 0.8 m from the centroid (> match_radius 0.6) but inside the box.
    g = home()
    ends = [bed_at(6.8, 2.0, score=0.8), bed_at(5.2, 2.0, score=0.7, step=9)]
    assert np.linalg.norm(ends[0].position[:2] - g.anchor(2).centroid[:2]) == pytest.approx(0.8)
    out = update_graph(g, evidence(ends, searched=("Bed",)))
    # 1.6 m apart (> cluster_radius 0.5): two clusters; both lie in the footprint (distance 0), one confirms
    # the bed, the other is a second view of the same anchor: nothing added, nothing loses belief.
    assert len(out.anchors) == 3
    assert [c.kind for c in out.history.changes] == ["confirm"]
    bed = out.anchor(2)
    assert bed.belief == pytest.approx(CONFIRMED)
    # A 2 m anchor is not small (> small_anchor_size 0.5 m) and the detection is inside it: no shift.
    np.testing.assert_array_equal(bed.centroid, g.anchor(2).centroid)
    np.testing.assert_array_equal(bed.box_min, g.anchor(2).box_min)
    assert bed.n_obs == 2 and bed.last_seen == 1.0


def test_a_detection_outside_a_large_anchor_moves_its_box_towards_containing_it():
    # 0.3 m beyond the bed's foot (x = 7): the box moves gain * (x - q) = 0.5 * (7.3 - 7.0) = 0.15 m,
    # q = (7.0, 2.0) the footprint point closest to the detection (not 0.5 * (7.3 - 6.0) = 0.65 m).
    out = update_graph(home(), evidence([bed_at(7.3, 2.0)], searched=("Bed",)))
    bed = out.anchor(2)
    np.testing.assert_allclose(bed.centroid, [6.15, 2.0, 0.25])
    np.testing.assert_allclose(bed.box_max[:2], [7.15, 2.8])
    (change,) = out.history.changes
    assert change.kind == "move" and bed.belief == pytest.approx(CONFIRMED)  # 0.15 m >= move_threshold


def test_a_detection_just_outside_a_small_anchors_box_moves_it():
    # The 0.2 m book: footprint x, y in [0.9, 1.1]. A detection at (1.0, 1.4) is 0.3 m outside the box
    # (0.4 m from the centroid): matched, and a small anchor's centroid goes half-way to it, y 1 + 0.5 * 0.4.
    out = update_graph(home(), evidence([book_at(1.0, 1.4)]))
    book = out.anchor(1)
    np.testing.assert_allclose(book.centroid, [1.0, 1.2, 0.725])
    np.testing.assert_allclose(book.box_min[:2], [0.9, 1.1])
    assert len(out.anchors) == 3 and [c.kind for c in out.history.changes] == ["move"]
    assert book.belief == pytest.approx(CONFIRMED)


def test_matching_radius_is_measured_from_the_footprint_not_the_centroid():
    # (1.65, 1): 0.65 m from the book's centroid, 0.55 m from its box (x <= 1.1): matched, moved 0.325 m.
    near = update_graph(home(), evidence([book_at(1.65, 1.0)]))
    assert len(near.anchors) == 3 and near.anchor(1).centroid[0] == pytest.approx(1.325)
    # (1.75, 1): 0.65 m from its box (> 0.6): a new anchor, and the book (observed, unseen) loses belief.
    far = update_graph(home(), evidence([book_at(1.75, 1.0)]))
    assert sorted(c.kind for c in far.history.changes) == ["add", "lose_belief"]


def test_a_detection_two_metres_from_every_anchor_adds_one():
    # (3.1, 1): 2.0 m from the book's box (x <= 1.1), 1.5 m from the table's, 1.9 m from the bed's.
    g = home()
    ev = evidence([book_at(3.1, 1.0, z=0.4)], searched=("Book",))
    out = update_graph(g, ev)
    new = out.anchors[-1]
    assert len(out.anchors) == 4 and new.id == 3 and new.room_id == 0  # the living room (x 0-4)
    np.testing.assert_allclose(new.centroid, [3.1, 1.0, 0.4])
    np.testing.assert_allclose(new.box_max - new.box_min, [0.2, 0.2, 0.2])  # new_anchor_size cube
    assert new.belief == pytest.approx(0.5 * 0.95 / (0.5 * 0.95 + 0.5 * 0.05))  # 0.95
    np.testing.assert_array_equal(out.anchor(1).centroid, g.anchor(1).centroid)  # the book did not move


def test_a_detection_near_a_large_anchors_footprint_explains_its_miss():
    # A second bed along the first (x [5, 7], y [0, 1]: centroid (6, 0.5)). One detection inside the first
    # bed at (6, 1.5) confirms it; it is 0.5 m from the second bed's box (1.0 m from its centroid), which
    # two beds seen as one cluster explain: no miss for it.
    g = home()
    lo, hi = _box(6.0, 0.5, 0.0, 2.0, 1.0, 0.5)
    g.anchors.append(Anchor(3, "Bed", 0.8, 0.5 * (lo + hi), lo, hi, room_id=1))
    out = update_graph(g, evidence([bed_at(6.0, 1.5)], searched=("Bed",)))
    assert [(c.anchor, c.kind) for c in out.history.changes] == [(2, "confirm")]
    assert out.anchor(3).belief == 1.0
    # Without the detection it is a clear miss from d = 2 m: its pixel fraction (0.5 (2 + 1 + 0.5) m^2 over
    # (2 * 2 tan(39.5 deg))^2 * 0.75 = 8.15 m^2: 0.21) is far above area50, so P_d = 0.95 sigmoid(2 / 0.4).
    missed = update_graph(g, evidence([], searched=("Bed",)))
    p_d = 0.95 * _sig((1.75 / 8.153 - 0.0015) / 0.0005) * _sig((4.0 - 2.0) / 0.4)  # 0.9436
    assert missed.anchor(3).belief == pytest.approx(
        0.9 * (1 - p_d) / (0.9 * (1 - p_d) + 0.1 * 0.95), rel=1e-6
    )


def test_change_log_is_bounded_and_counts_what_it_dropped():
    g = home()
    p = UpdateParams(max_changes=2, max_evidence=2)
    for t in range(1, 5):
        g = update_graph(g, evidence(time=float(t)), p)
    # Misses at t = 1, 2, 3 change the book (at t = 4 it is at the floor): 3 changes, the oldest dropped.
    assert len(g.history.changes) == 2 and g.history.dropped_changes == 1
    assert [c.time for c in g.history.changes] == [2.0, 3.0]
    assert len(g.history.evidence) == 2 and g.history.dropped_evidence == 2


# --- idempotence and the file ---------------------------------------------------------------------------
def test_applying_the_same_evidence_twice_changes_nothing(tmp_path):
    ev = evidence([book_at(6.5, 3.0), book_at(1.3, 1.0, trusted=False)], time=4.0)
    once = update_graph(home(), ev)
    twice = update_graph(once, ev)
    assert twice.to_dict() == once.to_dict()
    back = SearchEvidence.load(ev.save(tmp_path / "evidence.npz"))
    assert back.evidence_id == ev.evidence_id
    assert update_graph(once, back).to_dict() == once.to_dict()
    # Different evidence (another time) is applied.
    assert update_graph(once, evidence([book_at(6.5, 3.0)], time=5.0)).to_dict() != once.to_dict()


def test_version_3_round_trip_keeps_beliefs_and_history(tmp_path):
    out = update_graph(home(), evidence([book_at(6.5, 3.0)], time=2.0, source="runs/a"))
    back = SceneGraph.load(out.save(tmp_path / "sg.json"))
    assert back.to_dict() == out.to_dict()
    doc = json.loads((tmp_path / "sg.json").read_text())
    assert doc["format_version"] == 3 and doc["history"]["evidence"][0]["source"] == "runs/a"
    assert doc["anchors"][3]["created_by"] == "runs/a" and doc["anchors"][3]["last_seen"] == 2.0


@pytest.mark.parametrize("version", [1, 2])
def test_version_1_and_2_files_load_with_belief_1_and_no_history(tmp_path, version):
    doc = home().to_dict()
    doc["format_version"] = version
    del doc["history"]
    for a in doc["anchors"]:
        for key in ("belief", "last_seen", "created_by", "confirmed_by"):
            del a[key]
    if version == 1:
        del doc["provenance"]
    path = tmp_path / f"v{version}.json"
    path.write_text(json.dumps(doc))
    g = SceneGraph.load(path)
    assert [a.belief for a in g.anchors] == [1.0, 1.0, 1.0]
    assert all(a.last_seen is None and a.created_by == "prior" for a in g.anchors)
    assert g.history.changes == [] and g.history.evidence == []
    # A version-2 anchor carrying a v3 field is an unknown field, not silently read.
    doc["anchors"][0]["belief"] = 0.5
    path.write_text(json.dumps(doc))
    from igv.scene_graph.graph import SceneGraphFormatError

    with pytest.raises(SceneGraphFormatError, match=r"anchors\[0\]\.belief': unknown field"):
        SceneGraph.load(path)


def test_version_3_file_errors_name_the_field(tmp_path):
    from igv.scene_graph.graph import SceneGraphFormatError

    doc = update_graph(home(), evidence([book_at(6.5, 3.0)])).to_dict()
    doc["anchors"][1]["belief"] = 1.5
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneGraphFormatError, match=r"anchors\[1\]\.belief"):
        SceneGraph.load(path)
    doc["anchors"][1]["belief"] = 0.5
    doc["history"]["changes"][0]["anchor"] = 99
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneGraphFormatError, match=r"history\.changes\[0\]\.anchor': anchor 99"):
        SceneGraph.load(path)


def test_transform_moves_the_change_log_with_the_anchors():
    out = update_graph(home(), evidence([book_at(6.5, 3.0)]))
    moved = out.transformed(1.0, 0.0, 0.0)
    assert moved.history.changes[-1].new_centroid[0] == pytest.approx(
        out.history.changes[-1].new_centroid[0] + 1
    )


# --- the IGM of an updated graph ------------------------------------------------------------------------
@pytest.fixture()
def embedder(tmp_path):
    from igv.knowledge.embeddings import NumberbatchEmbedder

    e = np.eye(5)  # every name orthogonal to "book" but the book itself: S_k = C_conf e^(1/tau) or C_conf
    vectors = {
        "book": e[0],
        "dining_table": e[1],
        "bed": e[2],
        "living_room": e[3],
        "bedroom": e[3],
        "in": e[4],
    }
    vectors["a"] = e[4]
    path = tmp_path / "numberbatch.txt"
    rows = [f"{k} " + " ".join(f"{v:.6f}" for v in vec) for k, vec in vectors.items()]
    path.write_text(f"{len(rows)} 5\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return NumberbatchEmbedder(path)


def _mass_near(igm, grid, xy, radius=0.5) -> float:
    mass = np.array(igm.mass())
    xs = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    ys = grid.origin_y + (np.arange(grid.height) + 0.5) * grid.resolution
    px, py = np.meshgrid(xs, ys)
    return float(mass[np.hypot(px - xy[0], py - xy[1]) <= radius].sum())


def test_updated_igm_puts_more_mass_where_the_object_was_last_seen(embedder):
    from igv import native_core
    from igv.scene_graph.igm import build_igm, prior_components

    grid = native_core().mapping.Grid2D.covering(0.0, 0.0, 8.0, 4.0, 0.05)
    at_t, last_seen = (1.0, 1.0), (6.5, 3.0)
    static = home()
    updated = update_graph(static, evidence([book_at(*last_seen)], time=1.0))
    before = build_igm(static, "Book", grid, embedder)
    after = build_igm(updated, "Book", grid, embedder)
    assert _mass_near(before, grid, at_t) > _mass_near(before, grid, last_seen)
    assert _mass_near(after, grid, last_seen) > _mass_near(after, grid, at_t)
    # phi_k = b_k S_k / sum_j b_j S_j (eq. 4 with belief), checked against the scores.
    comp = prior_components(updated, "Book", embedder)
    w = comp.beliefs * comp.scores
    np.testing.assert_allclose(comp.phi, w / w.sum())
    beliefs = {a.id: a.belief for a in updated.anchors}
    np.testing.assert_allclose(comp.beliefs, [beliefs[i] for i in comp.anchor_ids])


def test_anchor_at_the_floor_contributes_almost_nothing(embedder):
    from igv.scene_graph.igm import prior_components

    g = home()
    for t in range(1, 8):
        g = update_graph(g, evidence(time=float(t)))
    g = update_graph(g, evidence([book_at(6.5, 3.0)], time=8.0))
    comp = prior_components(g, "Book", embedder)
    phi = dict(zip(comp.anchor_ids.tolist(), comp.phi, strict=True))
    assert phi[1] < 0.03 * phi[3]  # 0.02 vs 0.95 belief, the same association score


# --- the detection model is the simulated detector's ----------------------------------------------------
def test_default_detection_model_is_the_simulated_detectors_error_model():
    from igv.core.observation import CameraConfig
    from igv.sim.perception.sim_detector import SimDetectorParams

    sim = SimDetectorParams()
    model = DetectionModel()
    assert model == DetectionModel.like(sim, CameraConfig())
    for a, d in [(0.001, 1.0), (0.002, 3.0), (0.01, 4.5), (0.0015, 4.0)]:
        assert model.probability(a, d) == pytest.approx(sim.recall_max * sim.visibility_factor(a, d))
    assert UpdateParams().false_positive_rate == sim.false_positive_rate


# --- evidence: validation, files, the agent's evidence --------------------------------------------------
def test_evidence_validation_names_the_field():
    with pytest.raises(EvidenceFormatError, match="'observed'"):
        evidence(observed=np.zeros((3,), np.float32))
    with pytest.raises(EvidenceFormatError, match="'observed'.*\\[0, 1\\]"):
        evidence(observed=2.0)
    with pytest.raises(EvidenceFormatError, match="'nearest_view'.*does not match"):
        SearchEvidence(0.0, ("Book",), [], np.zeros(SHAPE, np.float32), (0, 0), 0.1, np.zeros((2, 2)))
    with pytest.raises(EvidenceFormatError, match="'grid_resolution'"):
        SearchEvidence(0.0, ("Book",), [], np.zeros(SHAPE, np.float32), (0, 0), 0.0)
    with pytest.raises(EvidenceFormatError, match="score"):
        book_at(1, 1, score=1.5)


def test_evidence_file_errors(tmp_path):
    with pytest.raises(EvidenceFormatError, match="no search evidence file"):
        SearchEvidence.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip")
    with pytest.raises(EvidenceFormatError, match="not a search-evidence"):
        SearchEvidence.load(bad)
    np.savez(tmp_path / "other.npz", observed=np.zeros((2, 2)))
    with pytest.raises(EvidenceFormatError, match="field 'meta': missing"):
        SearchEvidence.load(tmp_path / "other.npz")


def test_evidence_of_another_house_or_grid_is_refused():
    with pytest.raises(EvidenceMismatchError, match="house 'other'"):
        update_graph(home(), evidence(house="other"))
    far = SearchEvidence(0.0, ("Book",), [], np.ones((10, 10), np.float32), (100.0, 100.0), 0.1)
    with pytest.raises(EvidenceMismatchError, match="covers none of the graph's 3 anchors"):
        update_graph(home(), far)


def _looking_agent():
    """A real IGVAgent whose map saw one flat 2.5 m wall ahead of (1, 2) facing +x, with two detections
    recorded, the second at a goal it rejected."""
    from igv import native_core
    from igv.core.observation import CameraConfig, Observation
    from igv.planning.agent import IGVAgent

    grid = native_core().mapping.Grid2D(0.0, 0.0, 0.05, 120, 80)
    igm = native_core().mapping.InfoGainMap(grid)
    igm.set_uniform()
    agent = IGVAgent("Book", igm, None, None, None)
    cam = CameraConfig()
    depth = np.full((cam.height, cam.width), 2.5, dtype=np.float32)
    rgb = np.zeros((cam.height, cam.width, 3), dtype=np.uint8)
    pose = np.array([1.0, 2.0, 0.0])
    obs = Observation(rgb=rgb, depth=depth, pose=pose, camera=np.array([1.0, 2.0, 0.88, 0.0, 0.0]))
    agent.maps.update(obs, 0.5)
    agent.trace.positions = [pose[:2].copy()]
    agent.trace.detections = [
        (3, np.array([3.0, 2.0, 0.5]), 0.8, True),
        (4, np.array([4.0, 1.0, 0.5]), 0.7, True),
    ]
    agent.goals.blacklist = [np.array([4.1, 1.0])]
    agent.steps = 5
    return agent


def test_evidence_from_an_agent_after_its_steps():
    from igv.scene_graph.update import evidence_from_agent

    agent = _looking_agent()
    ev = evidence_from_agent(agent, time=2.0, source="runs/x", house="home")
    assert ev.searched_categories == ("Book",) and ev.time == 2.0 and ev.house == "home"
    assert [d.trusted for d in ev.detections] == [True, False] and ev.detections[0].step == 3
    expected = np.asarray(agent.maps.explored.mask(), np.float32) * np.asarray(agent.maps.vlm.confidence())
    np.testing.assert_allclose(ev.observed, expected)
    assert ev.observed.max() > 0.9  # cells straight ahead were seen head-on
    # nearest_view: distance from each cell centre to the robot's cell (1.0, 2.0) -> cell (40, 20).
    row, col = 40, 60  # centre (3.025, 2.025): 2.0 m (20 cells) to the right along x
    assert ev.nearest_view[row, col] == pytest.approx(2.0)
    assert ev.grid_origin == (0.0, 0.0) and ev.grid_resolution == 0.05


# --- igv prior update ----------------------------------------------------------------------------------
def _cli(args: list[str]):
    from typer.testing import CliRunner

    from igv.cli import app

    result = CliRunner().invoke(app, [str(a) for a in args])
    text = result.output + (result.stderr if result.stderr_bytes is not None else "")
    assert "Traceback" not in text
    return result, text


@pytest.fixture()
def run_dir(tmp_path):
    graph = home().save(tmp_path / "sg.json")
    run = tmp_path / "run"
    evidence([book_at(6.5, 3.0)], time=1.0, source=str(run), house="home").save(run / "evidence.npz")
    return graph, run


def test_cli_prior_update_writes_the_updated_graph_and_figure(run_dir, tmp_path):
    graph, run = run_dir
    out, png = tmp_path / "sg2.json", tmp_path / "change.png"
    result, text = _cli(["prior", "update", graph, "--from", run, "--out", out, "--figure", png])
    assert result.exit_code == 0, text
    assert "0 confirm, 0 move, 1 add, 1 lose_belief" in text
    updated = SceneGraph.load(out)
    expected = update_graph(SceneGraph.load(graph), SearchEvidence.load(run / "evidence.npz"))
    assert updated.to_dict() == expected.to_dict()
    assert png.stat().st_size > 10_000
    shown = tmp_path / "shown.png"
    result, text = _cli(["prior", "show", out, "--before", graph, "--out", shown])
    assert result.exit_code == 0 and "the change from" in text and shown.stat().st_size > 10_000
    # Again from the updated graph: already applied, nothing changes.
    out3 = tmp_path / "sg3.json"
    result, text = _cli(["prior", "update", out, "--from", run / "evidence.npz", "--out", out3])
    assert result.exit_code == 0 and "already applied" in text
    assert SceneGraph.load(out3).to_dict() == updated.to_dict()


def test_cli_prior_update_refuses_bad_input_in_one_line(run_dir, tmp_path):
    graph, run = run_dir
    before = graph.read_text()
    cases = [
        (["--from", tmp_path / "nowhere", "--out", tmp_path / "o.json"], "no search evidence file"),
        (["--from", run, "--out", graph], "is the input graph"),
    ]
    (tmp_path / "junk.npz").write_text("junk")
    cases.append((["--from", tmp_path / "junk.npz", "--out", tmp_path / "o.json"], "not a search-evidence"))
    far = SearchEvidence(0.0, ("Book",), [], np.ones((5, 5), np.float32), (50.0, 50.0), 0.1)
    cases.append((["--from", far.save(tmp_path / "far.npz"), "--out", tmp_path / "o.json"], "covers none"))
    for args, message in cases:
        result, text = _cli(["prior", "update", graph, *args])
        assert result.exit_code == 2 and message in text, text
        assert len([line for line in result.stderr.splitlines() if line.strip()]) == 1
    bad_graph = tmp_path / "bad.json"
    bad_graph.write_text('{"format_version": 9}')
    result, text = _cli(["prior", "update", bad_graph, "--from", run, "--out", tmp_path / "o.json"])
    assert result.exit_code == 2 and "version 9 is not supported" in text
    assert graph.read_text() == before and not (tmp_path / "o.json").exists()
    result, text = _cli(["prior", "update", graph, "--from", run, "--out", graph, "--force"])
    assert result.exit_code == 0 and SceneGraph.load(graph).history.evidence


def test_plot_graph_change_marks_what_changed(tmp_path):
    from igv.scene_graph.plot import plot_graph_change
    from igv.scene_graph.update import diff_graphs

    before = home()
    after = update_graph(before, evidence([book_at(6.5, 3.0)], searched=("Book", "DiningTable")))
    after = update_graph(after, evidence([book_at(6.8, 3.0)], time=2.0))
    diff = diff_graphs(before, after)
    assert diff.added == (3,) and diff.lost_belief == (0, 1) and diff.moved == () and diff.removed == ()
    assert plot_graph_change(before, after, tmp_path / "c.png", categories=["Book"]).stat().st_size > 10_000
    moved = update_graph(before, evidence([book_at(1.4, 1.0)]))
    assert diff_graphs(before, moved).moved == (1,)


def test_a_confirmation_at_the_belief_cap_counts_as_confirmed_not_lost():
    """A prior anchor (b = 1) seen again in place ends just under 1, since the update starts from
    min(b, belief_max) = 0.9: by Bayes 0.9 r / (0.9 r + 0.1 f) with the default rates. The diff calls it
    confirmed; a miss after the sighting brings it under belief_max, and then it is lost."""
    from igv.scene_graph.update import UpdateParams, diff_graphs

    before = home()
    seen = update_graph(before, evidence([book_at(1.0, 1.0)], searched=("Book",)))
    params = UpdateParams()
    b, r, f = params.belief_max, params.detector.recall_max, params.false_positive_rate
    assert seen.anchor(1).belief == pytest.approx(b * r / (b * r + (1 - b) * f))
    assert seen.anchor(1).belief < before.anchor(1).belief  # fell from 1: the old diff called it lost
    diff = diff_graphs(before, seen)
    assert 1 in diff.confirmed and 1 not in diff.lost_belief
    missed = update_graph(seen, evidence([], searched=("Book",), time=2.0))
    assert missed.anchor(1).belief < params.belief_max
    assert 1 in diff_graphs(before, missed).lost_belief


def test_ros_node_writes_the_updated_prior_once_per_search(tmp_path):
    from igv.config import SimConfig
    from igv.core.observation import CameraConfig
    from igv.ros.config import NodeConfig
    from igv.ros.node import NodeCore

    out = tmp_path / "updated.json"
    config = NodeConfig(target="Book", prior=tmp_path / "prior.json", update_prior=out, sim=SimConfig())
    agent = _looking_agent()
    core = NodeCore(config, lambda target, camera: agent, camera=CameraConfig(), prior_graph=home())
    core.set_target("Book")  # builds (and resets) the agent: a search has started, nothing to write yet
    assert core.write_updated_prior() is None and not out.exists()
    filled = _looking_agent()
    agent.trace, agent.steps = filled.trace, filled.steps
    agent.maps, agent.goals = filled.maps, filled.goals
    assert core.write_updated_prior() == out
    written = SceneGraph.load(out)
    added = written.anchors[-1]
    assert added.category == "Book" and added.created_by == "igv-node:Book" and added.id == 3
    np.testing.assert_allclose(
        added.centroid, [3.0, 2.0, 0.5]
    )  # the trusted detection; not the rejected goal
    assert len(written.history.evidence) == 1
    out.unlink()
    assert core.write_updated_prior() is None and not out.exists()  # once per search
    with pytest.raises(ValueError, match="update_prior must not be the prior"):
        NodeConfig(target="Book", prior=out, update_prior=out, sim=SimConfig())


def test_igv_search_saves_its_evidence_and_the_updated_prior(tmp_path):
    out, updated = tmp_path / "run", tmp_path / "sg1.json"
    result, text = _cli(
        [
            "search",
            "--target",
            "Vase",
            "--max-steps",
            "25",
            "--out",
            out,
            "--update-prior",
            updated,
            "--time",
            "4",
        ]
    )
    assert result.exit_code == 0, text
    ev = SearchEvidence.load(out / "evidence.npz")
    assert ev.time == 4.0 and ev.source == str(out)
    assert ev.observed.max() > 0.5 and ev.house is not None
    (prior,) = out.glob("prior_*.json")
    # --update-prior surveys the prior's vocabulary (perception.survey, auto): the target, then the rest.
    vocabulary = SceneGraph.load(prior).provenance.vocabulary
    assert ev.searched_categories == ("Vase", *[c for c in vocabulary if c != "Vase"])
    assert {d.category for d in ev.detections} - {"Vase"}, "the survey saw other anchors' categories"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["survey"]["every"] == 2  # the default: steps 0, 2, 4, ...
    assert metrics["survey"]["steps"] == math.ceil(metrics["steps"] / 2) > 0
    expected = update_graph(SceneGraph.load(prior), ev)
    assert SceneGraph.load(updated).to_dict() == expected.to_dict()
    assert json.loads((out / "config.json").read_text())["evidence"]["id"] == ev.evidence_id
    result, text = _cli(["search", "--prior", prior, "--update-prior", prior, "--out", tmp_path / "r2"])
    assert result.exit_code == 2 and "is the --prior file" in text
