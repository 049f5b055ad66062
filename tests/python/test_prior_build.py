"""Prior exploration -> scene graph: the labeller, back-projection, voxel fusion, the coverage tour and the
assembled graph, on hand-built worlds and one bundled house with a small step budget."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from igv.core.observation import CameraConfig, Observation
from igv.runs.prior import PriorBuildConfig, build_prior, dataset_rooms
from igv.scene_graph.builder import SceneGraphBuilder, VoxelLabelMap, labelled_points
from igv.scene_graph.graph import SceneGraph
from igv.sim.camera import Camera
from igv.sim.geometry import make_box, wall_panel_boxes
from igv.sim.labeller import LabelNoise, SimSemanticLabeller
from igv.sim.prior_eval import evaluate_instances
from igv.sim.tour import RoomTour, TourConfig
from igv.sim.world import FLOOR, WALL, Instance, Room, World

CATS = [FLOOR, WALL, "Table", "Vase", "Bottle", "Bed"]


def room_world() -> World:
    """A 5 x 4 m room: a table with a vase on it, and a bed."""
    corners = [(0, 0), (5, 0), (5, 4), (0, 4)]
    inst = [Instance(0, FLOOR, np.array([make_box(2.5, 2.0, -0.025, 5, 4, 0.05)]), "r0")]
    for i in range(4):
        p0, p1 = corners[i], corners[(i + 1) % 4]
        inst.append(Instance(len(inst), WALL, np.array(wall_panel_boxes(p0, p1, 2.5, 0.1, [])), "r0"))
    inst.append(Instance(5, "Table", make_box(1.0, 3.2, 0.35, 1.0, 0.6, 0.7)[None], "r0", None, "table"))
    inst.append(Instance(6, "Vase", make_box(1.0, 3.2, 0.85, 0.2, 0.2, 0.3)[None], "r0", 5, "vase"))
    inst.append(Instance(7, "Bed", make_box(3.8, 1.0, 0.25, 2.0, 1.6, 0.5)[None], "r0", None, "bed"))
    return World("room", CATS, inst, [Room("r0", "Bedroom", np.array(corners, dtype=float))])


def frame(world: World, x: float, y: float, yaw: float, step: int = 0) -> Observation:
    return Camera(world.box_world).observe(x, y, yaw, step)


def test_noiseless_labels_are_the_object_pixels():
    w = room_world()
    obs = frame(w, 2.5, 2.0, 2.6)  # looking at the table and vase
    labels, scores = SimSemanticLabeller(w, max_range=10.0).label(obs)
    objects = (obs.instance >= 5) & np.isfinite(obs.depth)
    assert objects.any()
    np.testing.assert_array_equal(labels[objects], obs.category[objects])
    assert np.all(labels[~objects] == -1)  # floor, walls, no return
    assert np.all(scores[objects] == 1.0)


def test_label_range_and_dropout():
    w = room_world()
    obs = frame(w, 2.5, 2.0, 2.6)
    labels, _ = SimSemanticLabeller(w, max_range=1.0).label(obs)
    assert np.all(labels[obs.depth > 1.0] == -1)
    labels, _ = SimSemanticLabeller(w, noise=LabelNoise(dropout=1.0)).label(obs)
    assert np.all(labels == -1)  # a frame with no labels


def test_confusion_names_a_lookalike_and_is_seeded():
    w = room_world()
    obs = frame(w, 2.5, 2.0, 2.6)
    lab = SimSemanticLabeller(w, noise=LabelNoise(confusion=1.0, score_jitter=0.5, seed=3))
    a, sa = lab.label(obs)
    b, sb = lab.label(obs)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(sa, sb)
    vase = (obs.instance == 6) & np.isfinite(obs.depth)
    assert set(np.unique(a[vase])) == {w.category_id("Bottle")}  # Vase's only look-alike in this world
    table = obs.instance == 5
    assert set(np.unique(a[table & np.isfinite(obs.depth)])) == {w.category_id("Table")}  # none in world
    assert np.all((sa[vase] >= 0.5) & (sa[vase] <= 1.0))
    with pytest.raises(ValueError, match="dropout"):
        LabelNoise(dropout=1.5)


def test_back_projected_points_lie_on_their_object():
    w = room_world()
    obs = frame(w, 2.5, 2.0, 2.6)
    labels, scores = SimSemanticLabeller(w, max_range=10.0).label(obs)
    points, point_labels, _ = labelled_points(obs, labels, scores, CameraConfig().hfov)
    for cid, inst in ((w.category_id("Vase"), w.instance(6)), (w.category_id("Table"), w.instance(5))):
        p = points[point_labels == cid]
        assert len(p) > 10
        lo = inst.box[:3] - inst.box[3:6] / 2 - 1e-3
        hi = inst.box[:3] + inst.box[3:6] / 2 + 1e-3
        assert np.all((p >= lo) & (p <= hi)), "pinhole back-projection must land on the rendered surface"


def test_voxel_map_votes_and_counts_observations():
    vm = VoxelLabelMap(0.05)
    a = np.array([[x, 0.0, 0.5] for x in np.arange(0.0, 0.5, 0.05)], dtype=np.float32) + 0.01
    b = a + np.array([2.0, 0.0, 0.0], dtype=np.float32)  # a second object 2 m away
    ones = np.ones(len(a), dtype=np.float32)
    vm.add(
        np.vstack([a, b]), np.r_[np.full(len(a), 3), np.full(len(b), 3)].astype(np.int32), np.r_[ones, ones]
    )
    vm.add(a, np.full(len(a), 3, np.int32), ones * 0.5)
    vm.add(a, np.full(len(a), 4, np.int32), ones)  # outvoted 2:1 on every voxel of a
    vm.add(np.zeros((0, 3), np.float32), np.zeros(0, np.int32), np.zeros(0, np.float32))  # an empty frame
    out = vm.anchors()
    assert vm.num_frames == 4
    assert sorted(out["category"].tolist()) == [3, 3]
    first = int(np.argmin(out["centroid"][:, 0]))
    assert out["n_obs"][first] == 2 and out["n_obs"][1 - first] == 1
    np.testing.assert_allclose(out["centroid"][first], [0.25, 0.025, 0.525], atol=1e-6)  # voxel centres
    assert out["confidence"][first] > out["confidence"][1 - first]  # seen twice vs once
    assert len(VoxelLabelMap().anchors()["id"]) == 0


def test_tour_reaches_the_coverage_target_and_is_seeded():
    w = room_world()
    cfg = TourConfig(coverage_target=0.9, max_steps=300, seed=1)
    r1 = RoomTour(w, config=cfg).run()
    r2 = RoomTour(w, config=cfg).run()
    assert r1.reached_target and r1.coverage >= 0.9
    assert r1.steps < 300 and r1.collisions == 0
    np.testing.assert_array_equal(r1.poses, r2.poses)
    assert np.all([w.is_navigable(p[:2]) for p in r1.poses])
    with pytest.raises(ValueError, match="coverage_target"):
        TourConfig(coverage_target=0.0)


def test_build_prior_finds_the_objects():
    w = room_world()
    graph, tour = build_prior(w, PriorBuildConfig(tour=TourConfig(max_steps=300, seed=2)))
    report = evaluate_instances(graph, w)
    assert report.total().recall == 1.0 and report.total().precision == 1.0
    vase = next(a for a in graph.anchors if a.category == "Vase")
    table = next(a for a in graph.anchors if a.category == "Table")
    assert graph.find_support(vase.id).id == table.id  # the "on" edge from vertical adjacency
    assert {a.room_id for a in graph.anchors} == {0}
    meta = graph.metadata
    assert meta["house"] == "room" and meta["steps"] == tour.steps and meta["rooms"]["privileged"]
    assert meta["coverage"] >= 0.9 and meta["detector"] == "sim-labeller" and meta["fusion"] == "map"


def test_free_fraction_reads_the_observed_occupancy():
    w = room_world()  # bed box x 2.8..4.8, y 0.2..1.8, z 0..0.5
    builder = SceneGraphBuilder(w.categories, SimSemanticLabeller(w), grid=w.grid, track_occupancy=True)
    builder.add(frame(w, 1.5, 1.0, 0.0))  # looking +x at the bed from 1.3 m
    # The air between the robot and the bed, below the bed's top, was seen through: free.
    assert builder.free_fraction(np.array([2.2, 0.8]), np.array([2.5, 1.2]), 0.2, 0.45) == 1.0
    # Behind the bed's near face (inside the bed, occluded): never free.
    assert builder.free_fraction(np.array([3.5, 0.8]), np.array([4.5, 1.2]), 0.1, 0.4) == 0.0
    with pytest.raises(ValueError, match="track_occupancy"):
        SceneGraphBuilder(w.categories, SimSemanticLabeller(w)).free_fraction(
            np.zeros(2), np.ones(2), 0.0, 1.0
        )


def test_build_config_split_merge_and_cluster_size():
    assert PriorBuildConfig().effective_min_cluster_size == 1
    assert PriorBuildConfig(fusion="merger").effective_min_cluster_size == 3
    assert PriorBuildConfig(min_cluster_size=4).effective_min_cluster_size == 4
    with pytest.raises(ValueError, match="min_cluster_size"):
        PriorBuildConfig(min_cluster_size=0)
    w = room_world()
    graph, _ = build_prior(w, PriorBuildConfig(tour=TourConfig(max_steps=60, seed=2)))
    assert graph.metadata["split_merge"]["max_gap"] == 1.0
    assert graph.metadata["cluster_params"]["min_cluster_size"] == 1
    assert sorted(a.id for a in graph.anchors) == list(range(len(graph.anchors)))


def test_merger_fusion_and_segmented_rooms():
    w = room_world()
    graph, _ = build_prior(
        w, PriorBuildConfig(tour=TourConfig(max_steps=300), fusion="merger", rooms="segmented")
    )
    assert {a.category for a in graph.anchors} >= {"Table", "Vase", "Bed"}
    assert graph.rooms and all(r.source == "segmented" for r in graph.rooms)
    assert not graph.metadata["rooms"]["privileged"]


def test_frames_without_labels_give_an_empty_graph():
    w = room_world()
    labeller = SimSemanticLabeller(w, noise=LabelNoise(dropout=1.0))
    for fusion in ("map", "merger"):
        builder = SceneGraphBuilder(w.categories, labeller, fusion=fusion)
        builder.add(frame(w, 2.5, 2.0, 2.6))
        graph = builder.graph(dataset_rooms(w))
        assert graph.anchors == [] and len(graph.rooms) == 1
    with pytest.raises(ValueError, match="fusion"):
        SceneGraphBuilder(w.categories, labeller, fusion="magic")


class LayerLabeller:
    """A labeller that is not the simulator's: every pixel with a return gets the rendered category,
    floor and walls included, score 1 (what an ideal open-vocabulary segmenter would give)."""

    name = "layer"

    def __init__(self, category: np.ndarray) -> None:
        self.category = category

    def label(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        labels = np.where(np.isfinite(obs.depth), self.category, -1).astype(np.int32)
        return labels, (labels >= 0).astype(np.float32)


def test_builder_takes_plain_observations_and_ignores_structure():
    w = room_world()
    sim = frame(w, 2.5, 2.0, 2.6)
    plain = Observation(rgb=sim.rgb, depth=sim.depth, pose=sim.pose, camera=sim.camera)  # no ground truth
    builder = SceneGraphBuilder(w.categories, LayerLabeller(sim.category), ignore_categories={FLOOR, WALL})
    assert builder.add(plain)
    reference = SceneGraphBuilder(w.categories, SimSemanticLabeller(w, max_range=10.0))
    reference.add(sim)
    got, want = builder.graph([]), reference.graph([])
    assert {a.category for a in got.anchors} == {"Table", "Vase"}  # the bed is out of view
    assert [(a.category, a.n_obs) for a in got.anchors] == [(a.category, a.n_obs) for a in want.anchors]
    for a, b in zip(got.anchors, want.anchors, strict=True):
        np.testing.assert_allclose(a.centroid, b.centroid)
    unfiltered = SceneGraphBuilder(w.categories, LayerLabeller(sim.category))
    unfiltered.add(plain)
    assert {FLOOR, WALL} <= {a.category for a in unfiltered.graph([]).anchors}


def test_builder_checks_its_inputs_and_strides_frames():
    w = room_world()
    obs = frame(w, 2.5, 2.0, 2.6)
    builder = SceneGraphBuilder(w.categories, SimSemanticLabeller(w), frame_stride=2)
    assert [builder.add(obs) for _ in range(5)] == [True, False, True, False, True]
    assert builder.frames_seen == 5 and builder.frames_used == 3
    labels = np.full(obs.depth.shape, len(CATS), dtype=np.int32)
    scores = np.ones(obs.depth.shape, dtype=np.float32)
    with pytest.raises(ValueError, match="category list"):
        builder.add_labels(obs, labels, scores)
    with pytest.raises(ValueError, match="must match depth"):
        builder.add_labels(obs, labels[:, :-1], scores[:, :-1])
    with pytest.raises(ValueError, match="grid"):
        SceneGraphBuilder(w.categories, SimSemanticLabeller(w), track_occupancy=True)
    with pytest.raises(ValueError, match="track_occupancy"):
        builder.segmented_rooms()


def test_cli_build_and_eval_on_a_bundled_house(tmp_path):
    from igv.cli import app

    out = tmp_path / "sg.json"
    runner = CliRunner()
    res = runner.invoke(
        app, ["prior", "build", "--index", "0", "--out", str(out), "--max-steps", "40", "--no-progress"]
    )
    assert res.exit_code == 0, res.output
    assert "NOT reached" in res.output  # 40 steps cannot cover a house: said, not hidden
    graph = SceneGraph.load(out)
    assert graph.metadata["house_index"] == 0 and graph.metadata["steps"] == 40 and graph.anchors
    res = runner.invoke(app, ["prior", "eval", str(out), "--json", str(tmp_path / "ev.json")])
    assert res.exit_code == 0, res.output
    report = json.loads((tmp_path / "ev.json").read_text())
    assert 0 < report["instances"]["furniture"]["anchors"] <= len(graph.anchors)
    bad = tmp_path / "bad.json"
    bad.write_text(out.read_text()[:200])
    res = runner.invoke(app, ["prior", "eval", str(bad), "--index", "0"])
    assert res.exit_code == 2 and "not valid JSON" in res.output
