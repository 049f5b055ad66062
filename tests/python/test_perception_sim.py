"""Simulated perception backends on a hand-built living room rendered by the project's camera."""

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from igv import native_core
from igv.core.observation import CameraConfig
from igv.knowledge.categories import normalise_category
from igv.sim.camera import Camera, default_palette
from igv.sim.geometry import make_box
from igv.sim.perception.caption import NOISELESS, CaptionEmbeddingScorer, CaptionNoise, describe
from igv.sim.perception.confusion import are_confusable, confusable_with
from igv.sim.perception.frames import visible_instances
from igv.sim.perception.oracle import OracleParams, OracleScorer
from igv.sim.perception.sim_detector import SimDetector, SimDetectorParams
from igv.sim.world import Instance, Room, World, default_categories

# The Fig. 3 contrast experiment is a script beside the benchmarks (it reads the simulator's ground truth).
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

CAMERA = CameraConfig()
VASE_BOX = make_box(4.0, 2.0, 0.75, 0.15, 0.15, 0.3)


@pytest.fixture(scope="module")
def world():
    """A 6 x 4 m living room: side table with a vase at (4, 2), a sofa in a corner, a bottle by the wall."""
    cats = default_categories(["Vase", "Sofa", "SideTable", "Bottle", "Mug"])
    walls = [
        make_box(3, -0.05, 1.25, 6.2, 0.1, 2.5),
        make_box(3, 4.05, 1.25, 6.2, 0.1, 2.5),
        make_box(-0.05, 2, 1.25, 0.1, 4, 2.5),
        make_box(6.05, 2, 1.25, 0.1, 4, 2.5),
    ]
    instances = [
        Instance(0, "Floor", make_box(3, 2, -0.05, 6, 4, 0.1)[None], "r0"),
        Instance(1, "Wall", np.stack(walls), "r0"),
        Instance(2, "SideTable", make_box(4, 2, 0.3, 0.5, 0.5, 0.6)[None], "r0"),
        Instance(3, "Vase", VASE_BOX[None], "r0", 2),
        Instance(4, "Sofa", make_box(5.4, 0.8, 0.4, 0.9, 1.6, 0.8)[None], "r0"),
        Instance(5, "Bottle", make_box(1.0, 3.8, 0.15, 0.08, 0.08, 0.3)[None], "r0"),
    ]
    room = Room("r0", "LivingRoom", np.array([[0, 0], [6, 0], [6, 4], [0, 4]], float))
    return World("living", cats, instances, [room])


@pytest.fixture(scope="module")
def shoot(world):
    camera = Camera(world.box_world, CAMERA)
    palette = default_palette(len(world.categories))

    def render(x, y, yaw, step=0):
        return camera.observe(x, y, yaw, step, palette)

    return render


@pytest.fixture(scope="module")
def embedder():
    pytest.importorskip("sentence_transformers")
    from igv.knowledge.embeddings import MiniLMEmbedder

    return MiniLMEmbedder()


# --- frames -----------------------------------------------------------------------------------------------
def test_visible_instances_count_pixels_and_skip_structure(world, shoot):
    obs = shoot(1.0, 2.0, 0.0)
    seen = visible_instances(obs, world)
    ids = {v.instance_id for v in seen}
    assert 3 in ids and 2 in ids and not ids & {0, 1}
    for v in seen:
        mask = obs.instance == v.instance_id
        assert v.pixels == np.count_nonzero(mask)
        assert v.distance == pytest.approx(float(np.median(obs.depth[mask])))
    assert [v.pixels for v in seen] == sorted((v.pixels for v in seen), reverse=True)


def _numpy_instance_stats(instance, category, depth):
    """The reference: np.unique for ids, first pixels and counts, np.median of each id's finite depths."""
    inst = instance.ravel()
    valid = inst >= 0
    ids, first, counts = np.unique(inst[valid], return_index=True, return_counts=True)
    d = depth.ravel()[valid]
    medians = []
    for iid in ids:
        finite = d[(inst[valid] == iid) & np.isfinite(d)]
        medians.append(np.median(finite) if len(finite) else np.float32("nan"))
    return ids, category.ravel()[valid][first], counts, np.asarray(medians, dtype=np.float32)


@pytest.mark.parametrize("id_range", [8, 10_000, 2_000_000_000])  # dense table and sorted-id paths
def test_native_instance_stats_match_numpy(id_range):
    rng = np.random.default_rng(id_range)
    core = native_core().sim
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(1, 30, 2))
        pool = rng.integers(-1, id_range, int(rng.integers(1, 12)))
        instance = rng.choice(pool, (h, w)).astype(np.int32)
        category = rng.integers(0, 40, (h, w)).astype(np.int32)
        depth = rng.uniform(0.1, 5.0, (h, w)).astype(np.float32)
        depth = np.round(depth, 1) if rng.random() < 0.5 else depth  # ties at the median
        depth[rng.random((h, w)) < 0.2] = np.nan  # no return
        want = _numpy_instance_stats(instance, category, depth)
        got = core.instance_stats(instance, category, depth)
        for name, a, b in zip(("ids", "categories", "pixels", "medians"), want, got, strict=True):
            np.testing.assert_array_equal(b, a, err_msg=name)  # exact: the same float32 arithmetic


def test_native_instance_stats_rejects_mismatched_layers():
    core = native_core().sim
    with pytest.raises(ValueError, match="depth must be"):
        core.instance_stats(
            np.zeros((4, 5), np.int32), np.zeros((4, 5), np.int32), np.zeros((5, 4), np.float32)
        )


def test_confusion_table_is_symmetric_and_normalised():
    assert "bottle" in confusable_with("Vase") and "vase" in confusable_with("bottle")
    assert are_confusable("HousePlant", "Vase") and not are_confusable("Sofa", "Vase")
    assert confusable_with("Toilet") == ()


# --- captions ---------------------------------------------------------------------------------------------
def test_noiseless_caption_names_room_and_objects_by_area(world, shoot, embedder):
    obs = shoot(1.0, 2.0, 0.0)
    scorer = CaptionEmbeddingScorer(world, embedder, NOISELESS)
    names = []
    for iid in (2, 3, 4, 5):
        n = np.count_nonzero(obs.instance == iid)
        if n >= NOISELESS.min_pixel_fraction * obs.instance.size:
            names.append((n, normalise_category(world.instance(iid).category)))
    expected = [name for _, name in sorted(names, key=lambda t: (-t[0], t[1]))][: NOISELESS.max_objects]
    assert "vase" in expected
    assert scorer.caption(obs) == describe("living room", expected)
    assert describe("living room", expected).startswith("a photo of a living room with a ")


def test_caption_noise_is_seeded_and_does_what_it_says(world, shoot, embedder):
    obs = shoot(1.0, 2.0, 0.0)
    noisy = CaptionEmbeddingScorer(world, embedder, CaptionNoise(seed=4))
    assert noisy.caption(obs) == CaptionEmbeddingScorer(world, embedder, CaptionNoise(seed=4)).caption(obs)
    omit_all = CaptionEmbeddingScorer(world, embedder, CaptionNoise(omission_prob=1.0, room_prob=1.0))
    assert omit_all.caption(obs) == "a photo of a living room"
    confuse_all = CaptionEmbeddingScorer(world, embedder, CaptionNoise(omission_prob=0.0, confusion_prob=1.0))
    caption = confuse_all.caption(obs)
    assert " vase" not in caption and any(f" {c}" in caption for c in confusable_with("vase"))
    captions = {CaptionEmbeddingScorer(world, embedder, CaptionNoise(seed=s)).caption(obs) for s in range(30)}
    assert len(captions) > 1  # the noise does vary with the seed


def test_caption_scores_are_cosines_and_favour_the_target_view(world, shoot, embedder):
    scorer = CaptionEmbeddingScorer(world, embedder, NOISELESS)
    prompts = ["a photo of a vase", "a photo of a living room"]
    towards = shoot(1.0, 2.0, 0.0)
    away = shoot(1.0, 2.0, math.pi)  # facing the bare wall behind
    s = scorer.scores(towards, prompts)
    assert s.dtype == np.float32 and s.shape == (2,)
    views = scorer.views(towards)
    assert (
        views[0] == scorer.caption(towards)
        and "a photo of a vase" in views
        and "a photo of a living room" in views
    )
    expected = (embedder.embed(prompts) @ embedder.embed(views).T).max(axis=1)
    np.testing.assert_allclose(s, expected, atol=1e-6)
    np.testing.assert_allclose(s, 1.0, atol=1e-5)  # both prompts are literally among the views
    whole = CaptionEmbeddingScorer(world, embedder, NOISELESS, match="caption").scores(towards, prompts)
    expected_whole = embedder.embed(prompts) @ embedder.embed([scorer.caption(towards)])[0]
    np.testing.assert_allclose(whole, expected_whole, atol=1e-6)
    assert s[0] > scorer.scores(away, prompts)[0]


def test_observation_value_fuses_with_the_prompt_weights(world, shoot, embedder):
    from igv.knowledge.prompts import PromptSet
    from igv.perception import observation_value

    scorer = CaptionEmbeddingScorer(world, embedder, NOISELESS)
    prompt_set = PromptSet("vase", ("a photo of a vase", "a photo of a kitchen"), (3.0, 1.0), "test")
    obs = shoot(1.0, 2.0, 0.0)
    sims = scorer.scores(obs, list(prompt_set.prompts))
    assert observation_value(scorer, obs, prompt_set) == pytest.approx(0.75 * sims[0] + 0.25 * sims[1])


def test_caption_embeddings_are_cached(world, shoot, embedder):
    scorer = CaptionEmbeddingScorer(world, embedder, NOISELESS)
    obs = shoot(2.0, 1.0, 0.3)
    prompts = ["a photo of a sofa", "a photo of a mug"]
    first = scorer.scores(obs, prompts)
    computed = embedder.stats.computed
    for _ in range(5):
        np.testing.assert_array_equal(scorer.scores(obs, prompts), first)
    assert embedder.stats.computed == computed


def test_prepare_embeds_every_view_naming_one_thing_so_frames_embed_only_whole_captions(
    world, shoot, embedder
):
    from igv.knowledge.embeddings import MiniLMEmbedder

    names = {"vase", "sofa", "side table", "bottle"}  # the fixture's objects (the mug is not in the house)
    names |= {other for name in list(names) for other in confusable_with(name)}
    expected = {describe(None, [n]) for n in names} | {"a photo of a living room", "a photo of a blank wall"}
    noise = CaptionNoise(seed=3, confusion_prob=0.5, room_prob=0.5)
    prepared = CaptionEmbeddingScorer(world, MiniLMEmbedder(), noise)
    assert set(prepared.vocabulary_views()) == expected
    prompts = ["a photo of a vase", "a photo of a vase on a side table"]
    prepared.prepare(prompts)
    lazy = CaptionEmbeddingScorer(world, embedder, noise)
    stats, seen = prepared.embedder.stats, set()
    for k, (x, y, yaw) in enumerate([(1.0, 1.0, 0.0), (2.0, 1.0, 0.3), (1.5, 3.0, -0.8), (3.0, 2.0, 0.0)]):
        obs = shoot(x, y, yaw, step=k)
        room, named = prepared.describe_parts(obs)
        caption = prepared.caption(obs)
        computed = stats.computed
        # exact: both embedders run the same graph on one thread, one string per run, on this CPU
        np.testing.assert_array_equal(prepared.scores(obs, prompts), lazy.scores(obs, prompts))
        # what a frame embeds: at most its whole caption, when it combines names and is new
        assert stats.computed - computed == (caption not in expected | seen)
        assert (caption in expected) == (len(named) + (room is not None) <= 1)
        seen.add(caption)
    assert len(seen - expected) >= 2  # the poses gave whole captions to embed


def test_caption_scorer_rejects_bad_input(world, shoot, embedder):
    scorer = CaptionEmbeddingScorer(world, embedder)
    obs = shoot(1.0, 2.0, 0.0)
    with pytest.raises(TypeError, match="needs a SimObservation"):
        scorer.scores(obs.rgb, ["a vase"])
    with pytest.raises(ValueError, match="at least one prompt"):
        scorer.scores(obs, [])
    with pytest.raises(ValueError, match="match must be one of"):
        CaptionEmbeddingScorer(world, embedder, match="mean")
    with pytest.raises(ValueError, match="omission_prob must be in"):
        CaptionNoise(omission_prob=1.5)
    bad = dataclasses.replace(obs, instance=obs.instance[:, :5])
    with pytest.raises(ValueError, match=r"obs.instance must be \(120, 160\)"):
        scorer.scores(bad, ["a vase"])


# --- oracle -----------------------------------------------------------------------------------------------
def test_oracle_parses_prompt_mentions(world):
    oracle = OracleScorer(world, "Vase")
    assert oracle.mentions("a photo of a vase on a side table or a sofa") == (True, ("side table", "sofa"))
    assert oracle.mentions("a photo of a living room") == (False, ("living room",))
    assert oracle.mentions("a photo of bottles") == (False, ("bottle",))


def test_oracle_matches_its_formula_without_noise(world, shoot):
    params = OracleParams(noise_std=0.0)
    oracle = OracleScorer(world, "vase", params)
    obs = shoot(1.0, 2.0, 0.0)
    frac = np.count_nonzero(obs.instance == 3) / obs.instance.size
    presence = min(1.0, frac / params.saturation_fraction) ** 0.5
    s = oracle.scores(obs, ["a photo of a vase", "a photo of a vase on a side table", "a photo of a kitchen"])
    np.testing.assert_allclose(
        s,
        [
            params.base + params.target_gain * presence,
            params.base + params.target_gain * presence + params.context_gain,  # side table fills > 2 %
            params.base,
        ],  # the camera is in a living room
        atol=1e-6,
    )
    away = oracle.scores(shoot(1.0, 2.0, math.pi), ["a photo of a vase", "a photo of a living room"])
    np.testing.assert_allclose(away, [params.base, params.base + params.context_gain], atol=1e-6)


def test_oracle_noise_is_seeded_and_bounded(world, shoot):
    obs = shoot(1.0, 2.0, 0.0)
    prompts = ["a photo of a vase", "a photo of a living room"]
    a = OracleScorer(world, "vase", OracleParams(noise_std=0.5, seed=1)).scores(obs, prompts)
    b = OracleScorer(world, "vase", OracleParams(noise_std=0.5, seed=1)).scores(obs, prompts)
    c = OracleScorer(world, "vase", OracleParams(noise_std=0.5, seed=2)).scores(obs, prompts)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c) and np.all((a >= 0) & (a <= 1))
    with pytest.raises(ValueError, match="target_gain must be >= 0"):
        OracleParams(target_gain=-1.0)


# --- detector ---------------------------------------------------------------------------------------------
def test_detection_points_lie_on_the_rendered_vase(world, shoot):
    det = SimDetector(world, CAMERA, SimDetectorParams(recall_max=1.0, area50=0.0, area_width=1e-6))
    obs = shoot(2.0, 2.0, 0.0)
    found = [d for d in det.detect(obs, "vase") if d.instance_id == 3]
    assert len(found) == 1
    d = found[0]
    assert d.category == "vase" and d.trustworthy and d.extras["true_category"] == "Vase"
    np.testing.assert_array_equal(d.mask, obs.instance == 3)
    lo, hi = VASE_BOX[:3] - VASE_BOX[3:6] / 2, VASE_BOX[:3] + VASE_BOX[3:6] / 2
    assert np.all((d.points3d >= lo - 1e-3) & (d.points3d <= hi + 1e-3))
    x0, y0, x1, y1 = d.box
    rows, cols = np.nonzero(d.mask)
    assert (x0, y0, x1, y1) == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)


def test_recall_matches_the_model_and_falls_with_distance(world, shoot):
    params = [SimDetectorParams(seed=s) for s in range(300)]
    rates = {}
    for x in (2.0, 0.6):
        obs = shoot(x, 2.0, 0.0)
        mask = obs.instance == 3
        factor = params[0].visibility_factor(mask.sum() / mask.size, float(np.median(obs.depth[mask])))
        hits = sum(
            any(d.instance_id == 3 for d in SimDetector(world, CAMERA, p).detect(obs, "vase")) for p in params
        )
        rates[x] = hits / len(params)
        expected = params[0].recall_max * factor
        assert abs(rates[x] - expected) <= 4 * math.sqrt(expected * (1 - expected) / len(params)) + 0.01
    assert rates[2.0] > rates[0.6]


def test_close_and_border_detections_are_untrustworthy(world, shoot):
    det = SimDetector(world, CAMERA, SimDetectorParams(recall_max=1.0, area50=0.0, area_width=1e-6))
    close = [d for d in det.detect(shoot(3.3, 2.0, 0.0), "vase") if d.instance_id == 3]
    assert close and np.nanmedian(close[0].points3d[:, 0]) < 4.0 and not close[0].trustworthy
    # Turn until the vase sits at the left image edge (hfov/2 = 39.5 deg): cut by the border.
    edge = [d for d in det.detect(shoot(2.0, 2.0, -math.radians(39.0)), "vase") if d.instance_id == 3]
    assert edge and edge[0].mask[:, 0].any() and not edge[0].trustworthy


def test_false_positives_on_confusable_categories(world, shoot):
    obs = shoot(2.0, 2.0, 0.0)
    fp = SimDetector(world, CAMERA, SimDetectorParams(false_positive_rate=1.0, area50=0.0, area_width=1e-6))
    bottles = fp.detect(obs, "bottle")  # no bottle in view: the vase is what fires
    assert [d.instance_id for d in bottles] == [3]
    assert bottles[0].category == "bottle" and bottles[0].extras["true_category"] == "Vase"
    none = SimDetector(world, CAMERA, SimDetectorParams(false_positive_rate=0.0)).detect(obs, "bottle")
    assert none == []
    assert SimDetector(world, CAMERA).detect(obs, "toilet") == []


def test_detector_is_seeded_and_checks_its_input(world, shoot):
    obs = shoot(2.5, 2.0, 0.1)
    a = SimDetector(world, CAMERA, SimDetectorParams(seed=3)).detect(obs, "vase")
    b = SimDetector(world, CAMERA, SimDetectorParams(seed=3)).detect(obs, "vase")
    assert [(d.instance_id, d.score) for d in a] == [(d.instance_id, d.score) for d in b]
    with pytest.raises(ValueError, match="camera config is 80x60"):
        SimDetector(world, CameraConfig(width=80, height=60)).detect(obs, "vase")
    with pytest.raises(ValueError, match="target must be"):
        SimDetector(world, CAMERA).detect(obs, "")
    with pytest.raises(ValueError, match="recall_max must be in"):
        SimDetectorParams(recall_max=2.0)


# --- Fig. 3 contrast helpers ------------------------------------------------------------------------------
def test_contrast_statistics_hand_cases():
    from perception_contrast import auc, cohens_d

    assert auc(np.array([3.0, 4.0]), np.array([1.0, 2.0])) == 1.0
    assert auc(np.array([1.0]), np.array([1.0])) == 0.5
    assert auc(np.array([1.0, 3.0]), np.array([2.0])) == 0.5
    assert math.isnan(auc(np.array([]), np.array([1.0])))
    # means 2 and 0, both sample variances 2 -> d = 2 / sqrt(2)
    assert cohens_d(np.array([1.0, 3.0]), np.array([-1.0, 1.0])) == pytest.approx(math.sqrt(2.0))


def test_frames_are_labelled_by_target_then_receptacle(world, shoot):
    from perception_contrast import label_frame

    assert label_frame(shoot(1.0, 2.0, 0.0), world, "vase") == "target"
    assert label_frame(shoot(1.0, 2.0, math.pi), world, "vase") == "other"
    # From 3.4 m the vase covers fewer pixels than the 0.2 % threshold; its side table is plainly visible.
    far = shoot(0.6, 2.0, 0.0)
    assert 0 < np.count_nonzero(far.instance == 3) < 0.002 * far.instance.size
    assert np.count_nonzero(far.instance == 2) >= 0.002 * far.instance.size
    assert label_frame(far, world, "vase") == "context"
