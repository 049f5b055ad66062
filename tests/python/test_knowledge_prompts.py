"""Prompt sets (eq. 6): templates, weights, fusion, JSON, offline knowledge and the `igv prompts` CLI."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from igv.cli import app
from igv.knowledge.categories import Vocabulary
from igv.knowledge.embeddings import MiniLMEmbedder, NumberbatchEmbedder
from igv.knowledge.prompts import (
    DEFAULT_TEMPLATES,
    DEFAULT_WEIGHTS,
    FORMAT_VERSION,
    ContextKnowledge,
    PromptSet,
    build_prompt_set,
    derive_offline_knowledge,
    fill_templates,
    normalise_weights,
    with_article,
)

KNOWLEDGE = ContextKnowledge(
    rooms=("living room", "bedroom"),
    furniture=("side table", "armchair"),
    objects=("candle", "book", "boots"),
)


def test_default_weights_sum_to_one_and_fall_with_granularity():
    assert sum(DEFAULT_WEIGHTS) == pytest.approx(1.0)
    assert list(DEFAULT_WEIGHTS) == sorted(DEFAULT_WEIGHTS, reverse=True)
    assert len(DEFAULT_TEMPLATES) == len(DEFAULT_WEIGHTS) == 4


def test_templates_fill_at_four_granularities():
    prompts = fill_templates("Vase", KNOWLEDGE)
    assert prompts == (
        "a photo of a vase",
        "a photo of a vase on a side table or an armchair",
        "a photo of a vase next to a candle, a book and boots",
        "a photo of a living room or a bedroom",
    )


def test_articles():
    assert [with_article(w) for w in ("apple", "unit", "uniform", "house plant", "boots", "glass")] == [
        "an apple",
        "a unit",
        "a uniform",
        "a house plant",
        "boots",
        "a glass",
    ]


def test_bad_template_is_named():
    with pytest.raises(ValueError, match=r"template 1 .*\{colour\}"):
        fill_templates("vase", KNOWLEDGE, ["a photo of {target}", "a {colour} {target}"])


def test_weights_are_normalised_by_their_sum():
    assert normalise_weights([2, 1, 1, 1], 4) == pytest.approx((0.4, 0.2, 0.2, 0.2))
    assert normalise_weights(DEFAULT_WEIGHTS, 4) == pytest.approx(DEFAULT_WEIGHTS)


@pytest.mark.parametrize(
    "weights", [(0.5, 0.5, 0.0, 0.1), (0.5, -0.1, 0.3, 0.3), (0.5, float("nan"), 0.2, 0.3)]
)
def test_non_positive_or_nan_weights_rejected(weights):
    with pytest.raises(ValueError, match=r"weights\[\d\] must be finite and > 0"):
        normalise_weights(weights, 4)


def test_weight_count_must_match_prompts():
    with pytest.raises(ValueError, match="expected 4 values"):
        build_prompt_set("vase", KNOWLEDGE, source="test", weights=(0.5, 0.5))


def test_fuse_is_eq6_weighted_sum():
    ps = build_prompt_set("vase", KNOWLEDGE, source="test")
    sims = np.array([0.3, 0.2, 0.1, 0.5])
    assert ps.fuse(sims) == pytest.approx(0.4 * 0.3 + 0.25 * 0.2 + 0.2 * 0.1 + 0.15 * 0.5)
    batch = np.random.default_rng(3).uniform(-1, 1, size=(7, 4))
    np.testing.assert_allclose(ps.fuse_many(batch), [ps.fuse(row) for row in batch])
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        ps.fuse([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="finite"):
        ps.fuse([0.1, np.nan, 0.3, 0.2])
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        ps.fuse_many(np.zeros((3, 2)))


def test_single_prompt_baseline():
    single = PromptSet.single("HousePlant")
    assert single.prompts == ("a photo of a house plant",) and single.weights == (1.0,)
    assert single.fuse([0.7]) == pytest.approx(0.7)


def test_json_round_trip_and_version_check(tmp_path):
    ps = build_prompt_set("vase", KNOWLEDGE, source="llm:test-model", weights=(4, 3, 2, 1))
    path = ps.save(tmp_path / "p.json")
    loaded = PromptSet.load(path)
    assert loaded == ps and loaded.weights == pytest.approx((0.4, 0.3, 0.2, 0.1))
    data = json.loads(path.read_text())
    assert data["format_version"] == FORMAT_VERSION and data["source"] == "llm:test-model"
    assert data["knowledge"]["furniture"] == ["side table", "armchair"]

    data["format_version"] = 99
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="format_version 99 is not supported"):
        PromptSet.load(path)
    del data["format_version"]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="format_version None"):
        PromptSet.load(path)
    path.write_text("{truncated")
    with pytest.raises(ValueError, match="not valid JSON"):
        PromptSet.load(path)
    path.write_text(
        json.dumps(
            {
                "format_version": FORMAT_VERSION,
                "target": "vase",
                "source": "x",
                "prompts": ["a"],
                "weights": ["heavy"],
            }
        )
    )
    with pytest.raises(ValueError, match="'weights' must be numbers"):
        PromptSet.load(path)


def test_knowledge_validation_rejects_whole_answer():
    good = {"rooms": ["Living Room"], "furniture": ["shelf", "shelf", "vase"], "objects": ["candle"]}
    knowledge = ContextKnowledge.from_dict(good, "vase")
    assert knowledge.rooms == ("living room",) and knowledge.furniture == (
        "shelf",
    )  # deduped, target dropped
    with pytest.raises(ValueError, match=r"missing key\(s\) \['objects'\]"):
        ContextKnowledge.from_dict({"rooms": ["a"], "furniture": ["b"]}, "vase")
    with pytest.raises(ValueError, match="'rooms' is an empty list"):
        ContextKnowledge.from_dict({**good, "rooms": []}, "vase")
    with pytest.raises(ValueError, match=r"furniture\[1\] must be a non-empty string"):
        ContextKnowledge.from_dict({**good, "furniture": ["shelf", 3]}, "vase")
    with pytest.raises(ValueError, match="'objects' must be a list"):
        ContextKnowledge.from_dict({**good, "objects": "candle"}, "vase")
    with pytest.raises(ValueError, match="only the target"):
        ContextKnowledge.from_dict({**good, "objects": ["Vase"]}, "vase")


# ---------------------------------------------------------------------------------------------------------
# Offline knowledge
# ---------------------------------------------------------------------------------------------------------
# Hand-made 3-d vectors where raw similarity and the hubness-corrected score disagree on furniture:
# "hub" is close to every object (and a little closer to the target than "shelf" is).
TOY_VECTORS = {
    "mug": (1.0, 0.2, 0.0),
    "cup": (1.0, 0.0, 0.0),
    "plate": (0.0, 1.0, 0.0),
    "spoon": (0.0, 0.0, 1.0),
    "hub": (1.0, 1.0, 1.0),
    "shelf": (0.6, 0.0, -0.8),
    "kitchen": (1.0, 0.1, 0.0),
    "garage": (0.0, 0.0, 1.0),
}
TOY_VOCAB = Vocabulary(
    rooms=("kitchen", "garage"), furniture=("hub", "shelf"), objects=("cup", "plate", "spoon")
)


@pytest.fixture
def toy_numberbatch(tmp_path):
    path = tmp_path / "toy.txt"
    rows = [f"/c/en/{t} " + " ".join(str(x) for x in v) for t, v in TOY_VECTORS.items()]
    path.write_text(f"{len(rows)} 3\n" + "\n".join(rows) + "\n")
    return path


def test_offline_ranking_applies_the_hubness_correction(toy_numberbatch):
    nb = NumberbatchEmbedder(toy_numberbatch, terms=TOY_VECTORS)
    unit = {t: np.array(v) / np.linalg.norm(v) for t, v in TOY_VECTORS.items()}
    raw = {f: unit["mug"] @ unit[f] for f in ("hub", "shelf")}
    corrected = {f: raw[f] - np.mean([unit[o] @ unit[f] for o in ("cup", "plate", "spoon")]) for f in raw}
    assert raw["hub"] > raw["shelf"] and corrected["shelf"] > corrected["hub"]  # the case is a real test

    knowledge = derive_offline_knowledge(
        "mug", nb, TOY_VOCAB, top_k={"rooms": 1, "furniture": 2, "objects": 2}
    )
    assert knowledge.furniture == ("shelf", "hub")
    assert knowledge.rooms == ("kitchen",)
    assert knowledge.objects == ("cup", "plate")


def test_offline_knowledge_excludes_the_target(toy_numberbatch):
    nb = NumberbatchEmbedder(toy_numberbatch, terms=TOY_VECTORS)
    knowledge = derive_offline_knowledge("cup", nb, TOY_VOCAB, top_k={"objects": 3})
    assert "cup" not in knowledge.objects and len(knowledge.objects) == 2


def test_top_k_validated(toy_numberbatch):
    nb = NumberbatchEmbedder(toy_numberbatch, terms=TOY_VECTORS)
    with pytest.raises(ValueError, match="top_k"):
        derive_offline_knowledge("mug", nb, TOY_VOCAB, top_k={"rooms": 0})
    with pytest.raises(ValueError, match="unknown key"):
        derive_offline_knowledge("mug", nb, TOY_VOCAB, top_k={"shelves": 2})


@pytest.fixture(scope="module")
def minilm():
    pytest.importorskip("sentence_transformers", reason="MiniLM needs sentence-transformers (igv[models])")
    return MiniLMEmbedder()


@pytest.mark.parametrize(
    ("target", "room", "furniture"),
    [
        ("toilet paper", "bathroom", "toilet"),
        ("Pillow", "bedroom", "bed"),
        ("Television", "living room", "tv stand"),
    ],
)
def test_offline_knowledge_from_minilm_is_commonsense(minilm, target, room, furniture):
    knowledge = derive_offline_knowledge(target, minilm)
    assert knowledge.rooms[0] == room
    assert furniture in knowledge.furniture
    assert len(knowledge.rooms) == 2 and len(knowledge.furniture) == 2 and len(knowledge.objects) == 3


# ---------------------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------------------
def test_cli_offline_with_numberbatch(tmp_path, toy_numberbatch):
    vocab = tmp_path / "vocab.json"
    vocab.write_text(
        json.dumps(
            {
                "rooms": ["Kitchen", "Garage"],
                "furniture": ["Hub", "Shelf"],
                "objects": ["Cup", "Plate", "Spoon"],
            }
        )
    )
    out = tmp_path / "mug.json"
    args = [
        "prompts",
        "build",
        "--target",
        "mug",
        "--embedder",
        "numberbatch",
        "--numberbatch",
        str(toy_numberbatch),
        "--vocabulary",
        str(vocab),
        "--top-rooms",
        "1",
        "--top-objects",
        "2",
        "--weights",
        "4,3,2,1",
        "--cache-dir",
        str(tmp_path / "cache"),
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ps = PromptSet.load(out)
    assert ps.source == "offline:numberbatch:toy.txt"
    assert ps.prompts == (
        "a photo of a mug",
        "a photo of a mug on a shelf or a hub",
        "a photo of a mug next to a cup and a plate",
        "a photo of a kitchen",
    )
    assert ps.weights == pytest.approx((0.4, 0.3, 0.2, 0.1))

    show = CliRunner().invoke(app, ["prompts", "show", str(out)])
    assert show.exit_code == 0 and "Q2  w=0.300  a photo of a mug on a shelf or a hub" in show.output


def test_cli_default_minilm(tmp_path, minilm):
    out = tmp_path / "vase.json"
    result = CliRunner().invoke(
        app, ["prompts", "build", "--target", "Vase", "--cache-dir", str(tmp_path), "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    ps = PromptSet.load(out)
    assert ps.source == "offline:minilm:all-MiniLM-L6-v2" and ps.prompts[0] == "a photo of a vase"
    assert ps.weights == pytest.approx(DEFAULT_WEIGHTS)
    assert all(room in Vocabulary.default().rooms for room in ps.knowledge.rooms)


def test_cli_errors(tmp_path, toy_numberbatch):
    runner = CliRunner(env={"COLUMNS": "200"})  # wide enough that rich does not wrap the usage error
    lone = runner.invoke(app, ["prompts", "build", "--target", "vase", "--llm-model", "m", "--out", "x.json"])
    assert lone.exit_code != 0 and "must be given together" in lone.output
    unknown = runner.invoke(
        app,
        [
            "prompts",
            "build",
            "--target",
            "zebra",
            "--embedder",
            "numberbatch",
            "--numberbatch",
            str(toy_numberbatch),
            "--out",
            str(tmp_path / "z.json"),
        ],
    )
    assert unknown.exit_code == 2 and "zebra" in unknown.output
    bad_w = runner.invoke(
        app,
        [
            "prompts",
            "build",
            "--target",
            "mug",
            "--embedder",
            "numberbatch",
            "--numberbatch",
            str(toy_numberbatch),
            "--weights",
            "1,0,1,1",
            "--out",
            str(tmp_path / "w.json"),
        ],
    )
    assert bad_w.exit_code == 2 and "weights[1] must be finite and > 0" in bad_w.output
