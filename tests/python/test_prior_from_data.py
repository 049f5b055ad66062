"""The prior from recorded data (issue 14): a bag and a frames folder of the simulator's tour give the scene
graph ``igv prior build --index`` gives; GroundingDINO + SAM end to end on tiny models; the published
format (schema, versions, provenance); frames of reference (--prior-transform); malformed inputs.

The reference of the equivalence tests is the index build of the same tour (bundled house 7, the
shortest tour: 156 frames): same anchors per category, centroids within 0.1 m, eval P/R within 0.02."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from typer.testing import CliRunner

from igv.cli import app
from igv.runs.prior import PriorBuildConfig, build_prior, sim_vocabulary
from igv.runs.prior_from_data import (
    BagSource,
    FramesSource,
    build_prior_from_data,
    record_tour,
)
from igv.scene_graph.graph import SceneGraph, SceneGraphFormatError
from igv.sim.prior_eval import evaluate_instances
from igv.sim.procthor import load_procthor
from igv.sim.tour import TourConfig

HOUSE = 7  # procthor-dev-82: the bundled house with the shortest tour to 0.9 coverage (155 steps)
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tour(tmp_path_factory):
    """The tour of house 7 recorded as a bag (32FC1 depth) and a frames folder (16-bit PNG mm), and the
    index build of the same tour (segmented rooms, no embedder: rooms stay "room")."""
    out = tmp_path_factory.mktemp("tour")
    config = PriorBuildConfig(rooms="segmented")
    rec = record_tour(None, HOUSE, bag=out / "tour.bag", frames_dir=out / "frames", config=config)
    world = load_procthor(None, index=HOUSE)
    index_graph, result = build_prior(world, config)
    return {"dir": out, "rec": rec, "world": world, "index": index_graph, "tour": result, "config": config}


@pytest.fixture(scope="module")
def bag_graph(tour):
    graph, report = build_prior_from_data(BagSource(tour["rec"].bag), labeller="sim", config=tour["config"])
    path = graph.save(tour["dir"] / "bag.json")
    return graph, report, path


@pytest.fixture(scope="module")
def frames_graph(tour):
    graph, report = build_prior_from_data(FramesSource(tour["rec"].frames_dir), config=tour["config"])
    return graph, report


def match_by_category(a: SceneGraph, b: SceneGraph) -> tuple[dict, dict, list[float]]:
    """Anchor counts per category of both graphs and the one-to-one (per category) centroid distances."""
    counts_a, counts_b, dists = {}, {}, []
    for g, counts in ((a, counts_a), (b, counts_b)):
        for anchor in g.anchors:
            counts[anchor.category] = counts.get(anchor.category, 0) + 1
    for cat in set(counts_a) & set(counts_b):
        ca = np.array([x.centroid for x in a.anchors if x.category == cat])
        cb = np.array([x.centroid for x in b.anchors if x.category == cat])
        d = np.linalg.norm(ca[:, None] - cb[None], axis=-1)
        rows, cols = linear_sum_assignment(d)
        dists += d[rows, cols].tolist()
    return counts_a, counts_b, dists


# --- recording ------------------------------------------------------------------------------------
def test_the_recording_holds_every_frame_of_the_tour(tour):
    from igv.ros.bag_reader import bag_topics

    rec, frames = tour["rec"], tour["tour"].steps + 1  # the first observation, then one per step
    assert rec.frames == frames == len(tour["tour"].poses)
    topics = bag_topics(rec.bag)
    for topic in ("/camera/depth/image_raw", "/camera/rgb/image_raw", "/odom", "/camera/semantic/instance"):
        assert topics[topic][1] == frames
    doc = json.loads((rec.frames_dir / "poses.json").read_text())
    assert len(doc["frames"]) == frames and doc["sim_episode"]["index"] == HOUSE
    cam = doc["camera"]
    assert cam["fx"] == pytest.approx(80 / math.tan(math.radians(79.0) / 2))  # (W/2) / tan(hfov/2)
    assert (cam["cx"], cam["cy"]) == (79.5, 59.5)  # ROS pixel centres: (W-1)/2, (H-1)/2
    np.testing.assert_allclose([f["pose"] for f in doc["frames"]], tour["tour"].poses, atol=1e-12)


# --- the three sources give one prior ----------------------------------------------------------------
def test_a_bag_of_the_tour_gives_the_index_prior(tour, bag_graph):
    graph, report, _ = bag_graph
    counts_index, counts_bag, dists = match_by_category(tour["index"], graph)
    assert counts_bag == counts_index
    assert len(dists) == len(graph.anchors) == len(tour["index"].anchors) > 50
    assert max(dists) < 1e-6  # 32FC1 depth, float64 poses: the same points, the same voxels
    # Rooms: the same free space on a grid of another extent (the trajectory's, not the house's), whose
    # cell edges fall on the same 0.05 m lattice: the same rooms up to a few border cells.
    areas = [sorted(r.area for r in g.rooms) for g in (tour["index"], graph)]
    assert len(areas[0]) == len(areas[1]) and np.allclose(areas[0], areas[1], atol=0.05)
    assert report.frames_read == report.frames_used == tour["rec"].frames and report.frames_skipped == 0
    world = tour["world"]
    ref, got = evaluate_instances(tour["index"], world), evaluate_instances(graph, world)
    for group in ("furniture", "small"):
        a, b = ref.groups[group].to_dict(), got.groups[group].to_dict()
        assert abs(a["precision"] - b["precision"]) <= 0.02 and abs(a["recall"] - b["recall"]) <= 0.02


def test_a_frames_folder_of_the_tour_gives_the_index_prior(tour, frames_graph):
    graph, report = frames_graph
    counts_index, counts_frames, dists = match_by_category(tour["index"], graph)
    assert counts_frames == counts_index
    # 16-bit PNG depth rounds to 1 mm: points move by <= 0.5 mm, a few voxels change sides.
    assert max(dists) < 0.1
    assert report.labeller == "sim" and report.frames_used == tour["rec"].frames
    world = tour["world"]
    ref, got = evaluate_instances(tour["index"], world), evaluate_instances(graph, world)
    for group in ("furniture", "small"):
        a, b = ref.groups[group].to_dict(), got.groups[group].to_dict()
        assert abs(a["precision"] - b["precision"]) <= 0.02 and abs(a["recall"] - b["recall"]) <= 0.02


def test_provenance_and_metadata_of_a_bag_prior(tour, bag_graph):
    graph, _, path = bag_graph
    back = SceneGraph.load(path)
    p = back.provenance
    assert p.source == "bag" and p.location == str(tour["rec"].bag.resolve())
    assert (p.frames.seen, p.frames.used, p.frames.skipped) == (tour["rec"].frames, tour["rec"].frames, 0)
    assert p.labeller == "sim-labeller" and p.model_dirs == {} and p.frame_stride == 1
    assert p.vocabulary == sim_vocabulary(tour["world"]) and "Floor" not in p.vocabulary
    assert back.metadata["house_index"] == HOUSE and back.metadata["house"] == tour["world"].name
    assert tour["index"].provenance.source == "simulator"
    assert {r.source for r in back.rooms} == {"segmented"} and len(back.rooms) >= 2


def test_every_kth_frame_is_labelled_and_every_frame_maps(tour):
    cfg = PriorBuildConfig(rooms="segmented", frame_stride=4)
    graph, report = build_prior_from_data(BagSource(tour["rec"].bag), config=cfg)
    n = tour["rec"].frames
    assert report.frames_used == math.ceil(n / 4) and report.frames_read == n
    assert graph.provenance.frame_stride == 4 and graph.provenance.frames.used == math.ceil(n / 4)
    assert 0 < len(graph.anchors) <= len(tour["index"].anchors)


# --- GroundingDINO + SAM (tiny random models: real weights are not available here) ------------------
@pytest.fixture(scope="module")
def tiny_models(tmp_path_factory):
    pytest.importorskip("transformers")
    from tiny_models import save_tiny_grounding_dino, save_tiny_sam

    root = tmp_path_factory.mktemp("tiny")
    return save_tiny_grounding_dino(root / "gdino"), save_tiny_sam(root / "sam")


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("short")
    config = PriorBuildConfig(tour=TourConfig(max_steps=2))
    return record_tour(None, HOUSE, bag=out / "short.bag", config=config).bag


def test_grounded_sam_prior_runs_end_to_end_on_a_short_bag(tiny_models, short_bag, tmp_path):
    from igv.config import DetectorConfig

    gd, sam = tiny_models
    detector = DetectorConfig(
        kind="grounded-sam", grounding_weights=gd, sam_weights=sam, box_threshold=0.0, text_threshold=0.0
    )
    words = ["Chair", "DiningTable", "Vase"]
    graph, report = build_prior_from_data(
        BagSource(short_bag), labeller="auto", detector=detector, vocabulary=words
    )
    assert report.labeller == "grounded-sam" and report.frames_used == report.frames_read == 3
    assert len(graph.anchors) > 0 and {a.category for a in graph.anchors} <= set(words)
    path = graph.save(tmp_path / "gd.json")
    back = SceneGraph.load(path)
    p = back.provenance
    assert p.labeller == "grounded-sam" and p.vocabulary == words and p.source == "bag"
    assert p.model_dirs == {"grounding": str(gd.resolve()), "sam": str(sam.resolve())}
    assert back.metadata["thresholds"] == {"box": 0.0, "text": 0.0} and "house" not in back.metadata
    # Nothing passes a box threshold of 1: no anchor, and the graph is still written.
    strict = detector.model_copy(update={"box_threshold": 1.0})
    empty, _ = build_prior_from_data(BagSource(short_bag), detector=strict, vocabulary=words)
    assert empty.anchors == [] and SceneGraph.load(empty.save(tmp_path / "empty.json")).anchors == []


def test_grounded_sam_labels_shapes_and_range(tiny_models, short_bag):
    from igv.perception.grounded_sam import GroundingDinoSamDetector
    from igv.perception.grounded_sam_labeller import GroundedSamLabeller
    from igv.ros.bag_reader import read_frames

    gd, sam = tiny_models
    frame = next(read_frames(short_bag))
    obs = frame.observation()
    detector = GroundingDinoSamDetector(gd, sam, camera=frame.camera, box_threshold=0.0, text_threshold=0.0)
    labeller = GroundedSamLabeller(detector, ["Chair", "Vase"], max_range=2.0)
    labels, scores = labeller.label(obs)
    assert labels.shape == scores.shape == obs.depth.shape and labels.dtype == np.int32
    assert set(np.unique(labels)) <= {-1, 0, 1} and (labels >= 0).any()
    assert np.all(labels[~(obs.depth <= 2.0)] == -1)  # beyond range or no return: unlabelled
    assert np.all((scores >= 0) & (scores <= 1)) and np.all(scores[labels < 0] == 0)


class _FakeOutputs:
    def __init__(self, logits, boxes):
        self.logits, self.pred_boxes = logits, boxes


class _FakeGroundingDino:
    """Returns fixed logits: query 0 matches the second phrase, query 1 the first, query 2 nothing."""

    def __init__(self, spans, max_len):
        import torch

        self.config = type("C", (), {"max_text_len": max_len})()
        logits = torch.full((1, 3, max_len), -10.0)
        (a0, b0), (a1, b1) = spans
        logits[0, 0, a1:b1] = 3.0  # sigmoid 0.95
        logits[0, 1, a0] = 1.0  # sigmoid 0.73, one token of the phrase suffices
        self.logits = logits
        # cx, cy, w, h (normalised): query 0 the left half, query 1 the middle (overlapping query 0)
        self.boxes = torch.tensor([[[0.25, 0.5, 0.5, 1.0], [0.5, 0.5, 0.4, 1.0], [0.9, 0.5, 0.2, 1.0]]])

    def __call__(self, **inputs):
        return _FakeOutputs(self.logits, self.boxes)


def test_grounded_sam_labeller_assigns_each_box_its_phrase(tiny_models):
    """Independent of the random tiny weights: scripted GroundingDINO outputs, box-shaped masks."""
    from transformers import AutoProcessor

    from igv.core.observation import Observation
    from igv.perception.grounded_sam_labeller import GroundedSamLabeller

    gd, _ = tiny_models
    processor = AutoProcessor.from_pretrained(gd)

    class Detector:
        gd_processor = processor
        device, box_threshold, text_threshold, nms_iou = "cpu", 0.5, 0.5, 0.5

        def masks(self, rgb, boxes):
            h, w = rgb.shape[:2]
            out = np.zeros((len(boxes), h, w), dtype=bool)
            for k, (x0, y0, x1, y1) in enumerate(boxes):
                out[k, round(y0) : round(y1), round(x0) : round(x1)] = True
            return out

    import torch

    det = Detector()
    det.dtype = torch.float32
    det.gd_model = type("M", (), {"config": type("C", (), {"max_text_len": 32})()})()
    labeller = GroundedSamLabeller(det, ["DiningTable", "HousePlant"], max_range=3.0)
    (text, members, spans), *rest = labeller.prompts
    assert rest == [] and text == "dining table. house plant." and members == [0, 1]
    det.gd_model = _FakeGroundingDino(spans, 32)
    depth = np.full((10, 20), 2.0, dtype=np.float32)
    depth[:, 0] = 5.0  # beyond max_range
    obs = Observation(np.zeros((10, 20, 3), np.uint8), depth, np.zeros(3), np.array([0, 0, 0.88, 0, 0]))
    labels, scores = labeller.label(obs)
    # Query 0 (house plant, 0.95) covers columns 0-9, query 1 (dining table, 0.73) columns 6-13; the
    # higher score wins the overlap; query 2 scores below the thresholds.
    assert np.all(labels[:, 1:10] == 1) and np.all(labels[:, 10:14] == 0) and np.all(labels[:, 14:] == -1)
    assert np.all(labels[:, 0] == -1)
    np.testing.assert_allclose(scores[0, 5], 1 / (1 + math.exp(-3.0)), rtol=1e-6)
    np.testing.assert_allclose(scores[0, 12], 1 / (1 + math.exp(-1.0)), rtol=1e-6)


def test_vocabulary_prompts_fit_the_text_encoder(tiny_models):
    from transformers import AutoProcessor

    from igv.perception.grounded_sam_labeller import GroundedSamLabeller
    from igv.runs.prior_from_data import default_vocabulary

    gd, _ = tiny_models
    processor = AutoProcessor.from_pretrained(gd)
    det = type("D", (), {"gd_processor": processor})()
    det.gd_model = type("M", (), {"config": type("C", (), {"max_text_len": 32})()})()
    words = default_vocabulary()
    labeller = GroundedSamLabeller(det, words)
    assert len(labeller.prompts) > 1
    seen = []
    for text, members, spans in labeller.prompts:
        ids = processor.tokenizer(text)["input_ids"]
        assert len(ids) <= 32
        for k, (a, b) in zip(members, spans, strict=True):
            assert processor.tokenizer.decode(ids[a:b]) == labeller.phrases[k]
        seen += members
    assert seen == list(range(len(words)))


# --- the published format --------------------------------------------------------------------------
def test_the_published_schema_is_the_exported_one_and_validates_files(bag_graph):
    import jsonschema

    from igv.scene_graph.schema import scene_graph_json_schema

    published = json.loads((REPO / "docs" / "scene_graph.schema.json").read_text())
    assert (
        published == scene_graph_json_schema()
    )  # regenerate: igv prior schema --out docs/scene_graph.schema.json
    doc = json.loads(bag_graph[2].read_text())
    jsonschema.validate(doc, published)
    del doc["provenance"]["vocabulary"]
    with pytest.raises(jsonschema.ValidationError, match="vocabulary"):
        jsonschema.validate(doc, published)


def _doc(bag_graph) -> dict:
    return json.loads(bag_graph[2].read_text())


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(format_version=4), r"field 'format_version': version 4 is not supported"),
        (lambda d: d.pop("provenance"), r"field 'provenance': missing"),
        (lambda d: d["provenance"].pop("labeller"), r"field 'provenance\.labeller': missing"),
        (lambda d: d["provenance"]["frames"].update(used=-1), r"provenance\.frames\.used"),
        (lambda d: d["anchors"][2].update(centroid=[0, 1]), r"field 'anchors\[2\]\.centroid': expected 3"),
        (lambda d: d["anchors"][0].update(colour="red"), r"anchors\[0\]\.colour': unknown field"),
        (lambda d: d["anchors"][1].pop("n_obs"), r"field 'anchors\[1\]\.n_obs': missing"),
    ],
)
def test_a_bad_file_names_the_file_and_the_field(bag_graph, tmp_path, edit, message):
    doc = _doc(bag_graph)
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneGraphFormatError, match=message) as info:
        SceneGraph.load(path)
    assert str(path) in str(info.value)


def test_version_1_files_still_load(bag_graph, tmp_path):
    doc = _doc(bag_graph)
    doc["format_version"] = 1
    del doc["provenance"]
    del doc["history"]  # version 3's lifelong fields (test_scene_graph_update checks versions 1 and 2)
    for anchor in doc["anchors"]:
        for key in ("belief", "last_seen", "created_by", "confirmed_by"):
            del anchor[key]
    path = tmp_path / "v1.json"
    path.write_text(json.dumps(doc))
    graph = SceneGraph.load(path)
    assert graph.provenance is None and len(graph.anchors) == len(bag_graph[0].anchors)
    assert json.loads(graph.save(tmp_path / "v3.json").read_text())["format_version"] == 3
    doc["provenance"] = _doc(bag_graph)["provenance"]  # version 1 has no provenance field
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneGraphFormatError, match="'provenance': unknown field"):
        SceneGraph.load(path)


# --- frames of reference ------------------------------------------------------------------------------
def test_transform_moves_anchors_and_rooms_rigidly(bag_graph):
    from igv.scene_graph.graph import parse_transform

    graph = bag_graph[0]
    x, y, yaw = parse_transform("1.5,-2,90deg")
    assert yaw == pytest.approx(math.pi / 2)
    moved = graph.transformed(x, y, yaw)
    for a, b in zip(graph.anchors, moved.anchors, strict=True):
        # R(90 deg) (x, y) + t = (-y + 1.5, x - 2); heights kept; boxes stay the same size (90 deg)
        np.testing.assert_allclose(b.centroid, [-a.centroid[1] + 1.5, a.centroid[0] - 2, a.centroid[2]])
        np.testing.assert_allclose(b.box_max - b.box_min, (a.box_max - a.box_min)[[1, 0, 2]], atol=1e-12)
    np.testing.assert_allclose(moved.rooms[0].area, graph.rooms[0].area)
    assert moved.edges == graph.edges and moved.metadata["prior_transforms"][-1]["x"] == 1.5
    assert "prior_transforms" not in graph.metadata  # a copy
    back = moved.transformed(*inverse(x, y, yaw))
    for a, b in zip(graph.anchors, back.anchors, strict=True):
        np.testing.assert_allclose(a.centroid, b.centroid, atol=1e-9)
    for bad in ("1,2", "1,a,3", "1,2,nan"):
        with pytest.raises(ValueError, match="--prior-transform"):
            parse_transform(bad)


def inverse(x: float, y: float, yaw: float) -> tuple[float, float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return -(c * x + s * y), -(-s * x + c * y), -yaw


def test_search_with_a_prior_from_a_bag_in_another_frame(tour, bag_graph, tmp_path):
    """A prior written in a frame T^-1 away from the simulator's map, given with --prior-transform T,
    gives the IGM the prior in the map frame gives (exactly for a yaw of 90 degrees: the anchor boxes
    stay boxes; other angles grow them, SceneGraph.transformed)."""
    from igv.runs.episode import build_agent, load_prior, make_setup

    graph, _, path = bag_graph
    t = (2.0, -1.0, math.pi / 2)
    away = graph.transformed(*inverse(*t)).save(tmp_path / "away.json")
    setup = make_setup(None, HOUSE, "Vase", 1.0, 0)
    from igv.config import RunConfig

    config = RunConfig.model_validate(
        {"perception": {"scorer": {"kind": "none"}, "detector": {"kind": "none"}}}
    )
    direct = build_agent(setup, load_prior(path), config)
    moved = build_agent(setup, load_prior(away, t), config)
    np.testing.assert_allclose(moved.maps.igm.mass(), direct.maps.igm.mass(), atol=1e-9)
    result = CliRunner().invoke(
        app,
        [
            "search",
            "--index",
            str(HOUSE),
            "--target",
            "Vase",
            "--prior",
            str(away),
            "--prior-transform",
            ",".join(map(str, t)),
            "--max-steps",
            "3",
            "--out",
            str(tmp_path / "search"),
        ],
    )
    assert result.exit_code == 0, result.output
    saved = json.loads((tmp_path / "search" / "config.json").read_text())
    assert saved["prior"] == str(away) and saved["prior_transform"] == list(t)
    assert not list((tmp_path / "search").glob("prior_*.json"))  # no prior was built


def test_the_node_accepts_a_prior_built_from_a_bag(tour, bag_graph, tmp_path):
    from igv.core.observation import CameraConfig
    from igv.ros.bag_reader import read_frames
    from igv.ros.config import load_node_config
    from igv.ros.node import NodeCore, SensorFrame, agent_factory

    graph, _, path = bag_graph
    cfg = tmp_path / "node.yaml"
    cfg.write_text(
        f"target: Vase\nprior: {path}\nprior_transform: [0.0, 0.0, 0.0]\n"
        "perception: {scorer: {kind: none}, detector: {kind: none}}\n"
    )
    config = load_node_config(cfg)
    build = agent_factory(config)
    assert len(build.factory.graph.anchors) == len(graph.anchors)
    core = NodeCore(config, build, target="Vase", camera=CameraConfig())
    commands = []
    for k, frame in enumerate(read_frames(tour["rec"].bag)):
        if k == 3:
            break
        sensor = SensorFrame(rgb=frame.rgb, depth=frame.depth, pose=frame.pose, stamp=k * 0.5)
        commands.append(core.on_frame(sensor, now=k * 0.5))
    assert all(c is not None and c.status != "failed" for c in commands)
    cfg.write_text(cfg.read_text().replace("[0.0, 0.0, 0.0]", "[1.0, 0.0, 0.0]"))
    shifted = agent_factory(load_node_config(cfg)).factory.graph
    np.testing.assert_allclose(shifted.anchors[0].centroid[0], graph.anchors[0].centroid[0] + 1.0)
    cfg.write_text(cfg.read_text().replace("[1.0, 0.0, 0.0]", "[1.0, .nan, 0.0]"))
    with pytest.raises(ValueError, match="prior_transform"):
        load_node_config(cfg)


# --- malformed inputs --------------------------------------------------------------------------------
def _run(args: list[str]):
    result = CliRunner().invoke(app, args)
    text = result.output + (result.stderr if result.stderr_bytes is not None else "")
    assert "Traceback" not in text
    return result, text


def _guarded_out(tmp_path) -> tuple[Path, str]:
    out = tmp_path / "existing.json"
    out.write_text('{"not": "overwritten"}')
    return out, out.read_text()


def test_a_truncated_bag_fails_naming_the_bag(tour, tmp_path):
    bag = tmp_path / "truncated.bag"
    data = tour["rec"].bag.read_bytes()
    bag.write_bytes(data[: len(data) // 2])
    out, before = _guarded_out(tmp_path)
    result, text = _run(["prior", "build", "--bag", str(bag), "--out", str(out), "--no-progress"])
    assert result.exit_code == 2 and f"cannot read bag {bag}" in text
    assert out.read_text() == before


def test_a_bag_without_the_topics_fails_listing_the_topics_it_has(tmp_path):
    from rosbags.rosbag1 import Writer

    from igv.ros.messages import STRING, MessageFactory, ros1_typestore

    store = ros1_typestore()
    bag = tmp_path / "chatter.bag"
    with Writer(bag) as writer:
        conn = writer.add_connection("/chatter", STRING, typestore=store)
        writer.write(conn, 1, store.serialize_ros1(MessageFactory(store).string("hi"), STRING))
    out, before = _guarded_out(tmp_path)
    result, text = _run(["prior", "build", "--bag", str(bag), "--out", str(out), "--no-progress"])
    assert result.exit_code == 2
    assert "no depth topic '/camera/depth/image_raw'" in text and "topics present: /chatter" in text
    assert out.read_text() == before


@pytest.fixture()
def frames_copy(tour, tmp_path):
    folder = tmp_path / "frames"
    shutil.copytree(tour["rec"].frames_dir, folder)
    return folder


def test_a_missing_depth_file_is_skipped_with_a_warning_or_fails_strict(frames_copy, tmp_path, caplog):
    (frames_copy / "depth" / "000005.png").unlink()
    poses = frames_copy / "poses.json"
    source = FramesSource(frames_copy)
    graph, report = build_prior_from_data(source, config=PriorBuildConfig(rooms="segmented", frame_stride=8))
    assert report.skipped == {"depth": 1} and report.frames_read == len(source.entries) - 1
    assert graph.provenance.frames.skipped == 1 and graph.metadata["frames"]["skipped_by_reason"] == {
        "depth": 1
    }
    assert (
        f"{poses} frames[5]: depth file {frames_copy / 'depth' / '000005.png'} is missing"
        in report.warnings[0]
    )
    assert any("frames[5]" in r.message for r in caplog.records)
    out, before = _guarded_out(tmp_path)
    result, text = _run(
        [
            "prior",
            "build",
            "--frames",
            str(frames_copy),
            "--strict",
            "--every",
            "8",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert result.exit_code == 2 and "frames[5]: depth file" in text and "--strict" in text
    assert out.read_text() == before


def test_a_nan_pose_is_skipped_naming_the_file_and_frame(frames_copy, tmp_path):
    poses = frames_copy / "poses.json"
    doc = json.loads(poses.read_text())
    doc["frames"][3]["pose"][1] = float("nan")  # json writes NaN, as a C++ or numpy writer would
    poses.write_text(json.dumps(doc))
    graph, report = build_prior_from_data(
        FramesSource(frames_copy), config=PriorBuildConfig(rooms="segmented", frame_stride=8)
    )
    assert (
        report.skipped == {"pose": 1}
        and "frames[3]: field 'pose': values must be finite" in report.warnings[0]
    )
    out, before = _guarded_out(tmp_path)
    result, text = _run(
        ["prior", "build", "--frames", str(frames_copy), "--strict", "--out", str(out), "--no-progress"]
    )
    assert result.exit_code == 2 and f"{poses} frames[3]: field 'pose'" in text
    assert out.read_text() == before
    for frame in doc["frames"]:  # every pose bad: nothing to build on
        frame["pose"] = None
    poses.write_text(json.dumps(doc))
    result, text = _run(["prior", "build", "--frames", str(frames_copy), "--out", str(out), "--no-progress"])
    assert result.exit_code == 2 and "no finite pose" in text and out.read_text() == before


def test_a_nan_odometry_pose_in_a_bag_is_skipped(tour, tmp_path):
    from igv.core.observation import CameraConfig
    from igv.ros.bag_reader import BagError, BagFrames, read_frames
    from igv.ros.bag_writer import START_NS, FrameBagWriter

    bag = tmp_path / "nan.bag"
    with FrameBagWriter(bag, CameraConfig()) as writer:
        for k, frame in enumerate(read_frames(tour["rec"].bag)):
            if k == 4:
                break
            obs = frame.observation()
            if k == 2:
                obs.pose = np.array([np.nan, 0.0, 0.0])
            writer.write_frame(obs, START_NS + k * 500_000_000)
    with pytest.raises(BagError, match=r"/odom at t=2\.000.*finite"):
        list(BagFrames(bag))
    source = BagSource(bag)
    frames = list(source)
    assert len(frames) == 3 and source.skipped == {"pose": 1}
    assert len(source.warnings) == 1 and "/odom at t=2.000" in source.warnings[0]


def test_cli_rejects_a_wrong_version_prior_everywhere(bag_graph, tmp_path):
    doc = _doc(bag_graph)
    doc["format_version"] = 99
    bad = tmp_path / "v99.json"
    bad.write_text(json.dumps(doc))
    png = tmp_path / "sg.png"
    for args in (
        ["prior", "show", str(bad), "--out", str(png)],
        ["prior", "eval", str(bad)],
        [
            "search",
            "--index",
            str(HOUSE),
            "--target",
            "Vase",
            "--prior",
            str(bad),
            "--out",
            str(tmp_path / "s"),
        ],
    ):
        result, text = _run(args)
        assert result.exit_code == 2, args
        assert f"{bad}: field 'format_version': version 99 is not supported" in text
    assert not png.exists() and not (tmp_path / "s").exists()


def test_cli_build_from_bag_and_schema_and_eval(tour, tmp_path):
    out = tmp_path / "sg.json"
    result, text = _run(
        ["prior", "build", "--bag", str(tour["rec"].bag), "--every", "6", "--out", str(out), "--no-progress"]
    )
    assert result.exit_code == 0, text
    assert f"wrote {out}" in text and "labelled by sim" in text
    result, text = _run(["prior", "eval", str(out)])
    assert result.exit_code == 0 and "furniture: P=" in text
    result, text = _run(
        ["prior", "build", "--bag", str(tour["rec"].bag), "--rooms", "dataset", "--out", str(out)]
    )
    assert result.exit_code == 2 and "rooms are segmented" in text
    result, text = _run(["prior", "schema"])
    assert result.exit_code == 0 and json.loads(result.output)["properties"]["format_version"]["const"] == 3


def test_cli_grounded_sam_from_a_node_config(tiny_models, short_bag, tmp_path):
    gd, sam = tiny_models
    node = tmp_path / "igv_node.yaml"
    node.write_text(
        "target: Vase\nprior: home_prior.json\nperception:\n  scorer: {kind: none}\n"
        f"  detector: {{kind: grounded-sam, grounding_weights: {gd}, sam_weights: {sam}, "
        "box_threshold: 0.0, text_threshold: 0.0}\n"
    )
    out = tmp_path / "home_prior.json"
    result, text = _run(
        [
            "prior",
            "build",
            "--bag",
            str(short_bag),
            "--config",
            str(node),
            "--vocabulary",
            "Chair,Vase",
            "--every",
            "2",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert result.exit_code == 0, text
    assert "labelled by grounded-sam" in text and "3 frames" in text
    p = SceneGraph.load(out).provenance
    assert (
        p.vocabulary == ["Chair", "Vase"] and p.frames.used == 2 and p.model_dirs["sam"] == str(sam.resolve())
    )
    result, text = _run(
        [
            "prior",
            "build",
            "--bag",
            str(short_bag),
            "--labeller",
            "grounded-sam",
            "--out",
            str(tmp_path / "x.json"),
        ]
    )
    assert result.exit_code == 2 and "--grounding-model" in text
