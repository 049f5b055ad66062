"""SceneGraph data model: edge rules on hand-built cases, JSON round trip and rejected files."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from igv.scene_graph.graph import (
    Anchor,
    Edge,
    EdgeParams,
    Room,
    SceneGraph,
    SceneGraphFormatError,
    anchors_from_merger,
    assign_rooms,
    build_scene_graph,
    near_edges,
    support_edges,
)


def anchor(aid, category, lo, hi, confidence=0.8):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Anchor(
        id=aid,
        category=category,
        confidence=confidence,
        centroid=(lo + hi) / 2,
        box_min=lo,
        box_max=hi,
        num_points=100,
        n_obs=2,
    )


def square(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


@pytest.fixture
def kitchen_and_bedroom():
    rooms = [
        Room(0, "kitchen", square(0, 0, 4, 4)),
        Room(1, "bedroom", square(4, 0, 8, 4), source="segmented"),
    ]
    anchors = [
        anchor(0, "table", [1, 1, 0], [2, 2, 0.75]),
        anchor(1, "cup", [1.4, 1.4, 0.76], [1.5, 1.5, 0.86]),  # on the table (gap 1 cm)
        anchor(2, "vase", [1.5, 1.5, 1.3], [1.6, 1.6, 1.5]),  # floating 0.55 m above: not supported
        anchor(3, "bed", [5, 1, 0], [7, 3, 0.5]),
        anchor(4, "book", [6.0, 2.0, 0.52], [6.3, 2.2, 0.56]),  # on the bed
        anchor(5, "plant", [8.1, 2, 0], [8.3, 2.2, 0.6]),  # 0.1 m outside the bedroom wall
    ]
    return rooms, anchors


def test_support_edges_hand_cases(kitchen_and_bedroom):
    _, anchors = kitchen_and_bedroom
    edges = support_edges(anchors, support_gap=0.08, min_overlap=0.3)
    assert set(edges) == {Edge("on", 1, 0), Edge("on", 4, 3)}


def test_support_needs_footprint_overlap_and_picks_the_closest_top():
    table = anchor(0, "table", [0, 0, 0], [1, 1, 0.75])
    beside = anchor(1, "cup", [1.2, 0, 0.75], [1.3, 0.1, 0.85])  # right height, no XY overlap
    tray = anchor(2, "tray", [0.2, 0.2, 0.76], [0.6, 0.6, 0.80])
    mug = anchor(3, "mug", [0.3, 0.3, 0.81], [0.4, 0.4, 0.9])  # on the tray, 5 cm above the table top
    edges = support_edges([table, beside, tray, mug], support_gap=0.08, min_overlap=0.3)
    assert set(edges) == {Edge("on", 2, 0), Edge("on", 3, 2)}
    # A cup half over the table edge is supported at overlap 0.5 but not when 0.6 is required.
    half = anchor(4, "cup", [0.95, 0.5, 0.75], [1.05, 0.6, 0.85])
    assert support_edges([table, half], min_overlap=0.5) == [Edge("on", 4, 0)]
    assert support_edges([table, half], min_overlap=0.6) == []


def test_near_edges_use_centroid_distance_threshold():
    a = anchor(0, "a", [0, 0, 0], [0.2, 0.2, 0.2])
    b = anchor(7, "b", [0.8, 0, 0], [1.0, 0.2, 0.2])  # centroid distance 0.8
    c = anchor(3, "c", [3, 0, 0], [3.2, 0.2, 0.2])
    assert near_edges([a, b, c], near_distance=1.0) == [Edge("near", 0, 7)]
    assert near_edges([a, b, c], near_distance=0.8) == []  # strict
    assert near_edges([a], near_distance=1.0) == []


def test_room_assignment_with_margin(kitchen_and_bedroom):
    rooms, anchors = kitchen_and_bedroom
    assert assign_rooms(anchors, rooms, margin=0.3) == [0, 0, 0, 1, 1, 1]
    assert assign_rooms(anchors, rooms, margin=0.05)[5] is None
    assert assign_rooms(anchors, [], margin=0.3) == [None] * 6


def test_build_sets_room_ids_and_edges(kitchen_and_bedroom):
    rooms, anchors = kitchen_and_bedroom
    g = build_scene_graph(anchors, rooms, EdgeParams(near_distance=0.5), metadata={"house": "test"})
    assert [a.room_id for a in g.anchors] == [0, 0, 0, 1, 1, 1]
    assert len(g.edges_of("in_room")) == 6
    assert g.find_support(1).category == "table"
    assert g.find_support(2) is None
    # table-cup centroids 0.44 m apart, bed-book 0.34 m; cup-vase 0.60 m is not near.
    assert set(g.edges_of("near")) == {Edge("near", 0, 1), Edge("near", 3, 4)}
    assert g.room(1).privileged is False and g.room(0).privileged is True
    assert g.metadata["edge_params"]["near_distance"] == 0.5
    with pytest.raises(KeyError, match="42"):
        g.anchor(42)


def test_json_round_trip(tmp_path, kitchen_and_bedroom):
    rooms, anchors = kitchen_and_bedroom
    g = build_scene_graph(anchors, rooms, metadata={"house": "x", "seed": 3})
    path = g.save(tmp_path / "sg.json")
    back = SceneGraph.load(path)
    assert back.to_dict() == g.to_dict()
    assert json.loads(path.read_text())["format_version"] == 3  # v3 adds beliefs and the history
    assert back.anchors[1].room_id == 0
    np.testing.assert_array_equal(back.rooms[1].polygon, rooms[1].polygon)


def write(tmp_path, doc, name="bad.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def valid_doc():
    rooms = [Room(0, "kitchen", square(0, 0, 4, 4))]
    return build_scene_graph([anchor(0, "table", [1, 1, 0], [2, 2, 0.75])], rooms).to_dict()


def mutate(path, value):
    doc = valid_doc()
    target = doc
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return doc


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (["format_version"], 99, "format_version.*version 99 is not supported"),
        (["format_version"], KeyError, "format_version.*missing"),
        (["format_version"], "1", "format_version.*expected an integer"),
        (["anchors", 0, "centroid"], [1, 2], r"anchors\[0\]\.centroid.*3 numbers"),
        (["anchors", 0, "confidence"], 1.5, r"anchors\[0\]\.confidence"),
        (["anchors", 0, "category"], KeyError, r"anchors\[0\]\.category.*missing"),
        (["anchors", 0, "room_id"], 5, r"anchors\[0\]\.room_id.*room 5 does not exist"),
        (["anchors", 0, "box_min"], [3, 3, 3], r"anchors\[0\]\.box_max.*exceeds"),
        (["rooms", 0, "polygon"], [[0, 0], [1, 1]], r"rooms\[0\]\.polygon"),
        (["rooms", 0, "source"], "oracle", r"rooms\[0\]\.source"),
        (["edges", 0, "target"], 9, r"edges\[0\]\.target.*room 9 does not exist"),
        (["edges", 0, "kind"], "under", r"edges\[0\]\.kind"),
        (["metadata"], [], "metadata"),
    ],
)
def test_malformed_fields_are_rejected_naming_file_and_field(tmp_path, path, value, message):
    p = write(tmp_path, mutate(path, value))
    with pytest.raises(SceneGraphFormatError, match=message) as info:
        SceneGraph.load(p)
    assert str(p) in str(info.value)


def test_corrupted_and_missing_files(tmp_path):
    good = json.dumps(valid_doc())
    p = write(tmp_path, good[: len(good) // 2], "truncated.json")
    with pytest.raises(SceneGraphFormatError, match=r"truncated\.json: not valid JSON"):
        SceneGraph.load(p)
    with pytest.raises(SceneGraphFormatError, match="expected a JSON object"):
        SceneGraph.load(write(tmp_path, "[1, 2]", "list.json"))
    with pytest.raises(SceneGraphFormatError, match="cannot read"):
        SceneGraph.load(tmp_path / "absent.json")
    assert isinstance(SceneGraphFormatError("x"), ValueError)


def test_anchor_and_room_constructors_validate():
    with pytest.raises(ValueError, match="confidence"):
        anchor(0, "x", [0, 0, 0], [1, 1, 1], confidence=-0.1)
    with pytest.raises(ValueError, match="box_min"):
        anchor(0, "x", [1, 0, 0], [0, 1, 1])
    with pytest.raises(ValueError, match="polygon"):
        Room(0, "hall", np.zeros((2, 2)))
    with pytest.raises(ValueError, match="source"):
        Room(0, "hall", square(0, 0, 1, 1), source="gt")  # type: ignore[arg-type]


def test_anchors_from_merger_names_categories():
    from igv.scene_graph.instances import InstanceMerger

    rng = np.random.default_rng(0)
    pts = (rng.uniform(-0.2, 0.2, (2000, 3)) + [1, 1, 0.5]).astype(np.float32)
    merger = InstanceMerger()
    merger.add_frame(pts, np.full(2000, 1, np.int32), np.full(2000, 0.9, np.float32))
    anchors = anchors_from_merger(merger.anchors(), ["table", "chair"])
    assert [a.category for a in anchors] == ["chair"]
    np.testing.assert_allclose(anchors[0].position_2d, [1, 1], atol=0.02)
    with pytest.raises(KeyError, match="category id 1 has no name"):
        anchors_from_merger(merger.anchors(), ["table"])


def test_cli_prior_show_writes_png_and_rejects_bad_files(tmp_path, kitchen_and_bedroom):
    rooms, anchors = kitchen_and_bedroom
    sg = build_scene_graph(anchors, rooms).save(tmp_path / "sg.json")
    png = tmp_path / "sg.png"
    run = subprocess.run(
        [sys.executable, "-m", "igv", "prior", "show", str(sg), "--out", str(png)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = write(tmp_path, "{not json", "broken.json")
    run = subprocess.run(
        [sys.executable, "-m", "igv", "prior", "show", str(bad), "--out", str(png)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert "broken.json: not valid JSON" in run.stderr


def test_plot_handles_an_empty_graph(tmp_path):
    from igv.scene_graph.plot import plot_scene_graph

    out = plot_scene_graph(SceneGraph(), tmp_path / "empty.png")
    assert out.stat().st_size > 0


def test_points_in_polygon_of_an_l_shaped_room():
    from igv.scene_graph.graph import points_in_polygon

    # An L: the 4 x 4 square without its top-right 2 x 2 quarter (a concave corner at (2, 2)).
    polygon = np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]], dtype=float)
    inside = [[1, 1], [3, 1], [1, 3], [0.1, 3.9], [3.9, 1.9]]
    outside = [[3, 3], [5, 1], [-1, 1], [1, 5], [2.5, 2.5], [4.1, 0.5]]
    got = points_in_polygon(np.array(inside + outside, dtype=float), polygon)
    assert got.tolist() == [True] * len(inside) + [False] * len(outside)


def test_points_in_polygon_agrees_with_matplotlib_away_from_edges():
    from matplotlib.path import Path as MplPath

    from igv.scene_graph.graph import points_in_polygon

    rng = np.random.default_rng(3)
    for _ in range(50):
        angles = np.sort(rng.uniform(0, 2 * np.pi, rng.integers(3, 12)))
        radii = rng.uniform(0.5, 3.0, angles.size)
        polygon = np.c_[radii * np.cos(angles), radii * np.sin(angles)]
        points = rng.uniform(-3, 3, (400, 2))
        reference = MplPath(polygon).contains_points(points)
        assert np.array_equal(points_in_polygon(points, polygon), reference)
