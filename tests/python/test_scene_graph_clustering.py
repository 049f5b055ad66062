"""Native clustering and merging against independent expectations (numpy/scipy reference,
sklearn DBSCAN, hand-made frames)."""

from __future__ import annotations

import numpy as np
import pytest

from igv.scene_graph import instances as inst
from reference.scene_graph_reference import euclidean_components, reference_clusters, voxelise


def blob_cloud(seed: int, n_blobs: int = 12, n_categories: int = 4, per_blob: int = 800):
    """Gaussian blobs at random well-spread centres, random categories and scores."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-4, 4, (n_blobs, 3)) * np.array([1, 1, 0.3])
    sigma = rng.uniform(0.05, 0.2, n_blobs)
    pts = np.concatenate([c + rng.normal(0, s, (per_blob, 3)) for c, s in zip(centres, sigma, strict=True)])
    labels = np.repeat(rng.integers(0, n_categories, n_blobs), per_blob)
    labels[rng.random(len(labels)) < 0.05] = -1  # detector misses
    scores = rng.uniform(0.2, 1.0, len(pts))
    return pts.astype(np.float32), labels.astype(np.int32), scores.astype(np.float32)


def sort_key(category, size, centroid):
    return (int(category), int(size), *np.round(centroid, 3))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clusters_match_numpy_scipy_reference(seed):
    pts, labels, scores = blob_cloud(seed)
    native = inst.cluster_frame(pts, labels, scores)
    ref = reference_clusters(pts, labels, scores, voxel_size=0.05, tolerance=0.10, min_size=3)
    assert len(native["category"]) == len(ref) > 0
    order = sorted(
        range(len(ref)), key=lambda k: sort_key(ref[k]["category"], ref[k]["num_points"], ref[k]["centroid"])
    )
    nat_order = sorted(
        range(len(ref)),
        key=lambda k: sort_key(native["category"][k], native["num_points"][k], native["centroid"][k]),
    )
    for r_k, n_k in zip(order, nat_order, strict=True):
        r = ref[r_k]
        assert native["category"][n_k] == r["category"]
        assert native["num_points"][n_k] == r["num_points"]
        np.testing.assert_allclose(native["centroid"][n_k], r["centroid"], atol=1e-4)
        np.testing.assert_allclose(native["box_min"][n_k], r["box_min"], atol=1e-5)
        np.testing.assert_allclose(native["box_max"][n_k], r["box_max"], atol=1e-5)
        assert native["mean_score"][n_k] == pytest.approx(r["mean_score"], abs=1e-4)


def test_voxel_downsample_matches_numpy_voxelisation():
    pts, _, scores = blob_cloud(3, n_blobs=3)
    vox, vs = inst.voxel_downsample(pts, scores, 0.05)
    ref, ref_s = voxelise(pts, scores, 0.05)
    assert vox.shape == ref.shape
    a, b = np.lexsort(vox.T), np.lexsort(ref.T)
    np.testing.assert_allclose(vox[a], ref[b], atol=1e-5)
    np.testing.assert_allclose(vs[a], ref_s[b], atol=1e-5)


def test_reference_components_equal_dbscan_with_one_sample():
    # DBSCAN(min_samples=1) is exactly "connected components of the eps-graph": it checks the
    # reference that the benchmark also relies on.
    cluster = pytest.importorskip("sklearn.cluster")
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 2, (600, 3))
    ours = euclidean_components(pts, 0.12)
    theirs = cluster.DBSCAN(eps=0.12, min_samples=1).fit_predict(pts)
    # Same partition up to renaming: a bijection between label sets.
    pairs = set(zip(ours.tolist(), theirs.tolist(), strict=True))
    assert len(pairs) == len(set(ours.tolist())) == len(set(theirs.tolist()))


def test_result_does_not_depend_on_threads():
    pts, labels, scores = blob_cloud(5, n_categories=6)
    one = inst.cluster_frame(pts, labels, scores, inst.ClusterParams(num_threads=1))
    many = inst.cluster_frame(pts, labels, scores, inst.ClusterParams(num_threads=4))
    for key in one:
        np.testing.assert_array_equal(one[key], many[key])


def test_empty_and_unlabelled_clouds_give_empty_results():
    empty = inst.cluster_frame(np.zeros((0, 3), np.float32), np.zeros(0, np.int32), np.zeros(0, np.float32))
    assert all(len(v) == 0 for v in empty.values())
    assert empty["centroid"].shape == (0, 3)
    pts, _, scores = blob_cloud(6)
    none = inst.cluster_frame(pts, np.full(len(pts), -1, np.int32), scores)
    assert len(none["category"]) == 0


def test_cluster_params_change_the_result_as_documented():
    # Two blobs 0.3 m apart (surface gap about 0.1 m): one cluster with a 0.25 m tolerance.
    rng = np.random.default_rng(7)
    a = rng.uniform(-0.1, 0.1, (2000, 3))
    pts = np.concatenate([a, a + [0.3, 0, 0]]).astype(np.float32)
    labels = np.zeros(len(pts), np.int32)
    scores = np.ones(len(pts), np.float32)
    assert len(inst.cluster_frame(pts, labels, scores)["category"]) == 2
    assert (
        len(inst.cluster_frame(pts, labels, scores, inst.ClusterParams(cluster_tolerance=0.25))["category"])
        == 1
    )
    # min_cluster_size above the blob size removes both.
    big = inst.ClusterParams(min_cluster_size=10_000, max_cluster_size=20_000)
    assert len(inst.cluster_frame(pts, labels, scores, big)["category"]) == 0


@pytest.mark.parametrize(
    ("points", "labels", "scores", "message"),
    [
        (np.zeros((4, 2), np.float32), np.zeros(4, np.int32), np.zeros(4, np.float32), "points must be"),
        (np.zeros((4, 3), np.float32), np.zeros(3, np.int32), np.zeros(4, np.float32), "labels must be"),
        (np.zeros((4, 3), np.float32), np.zeros(4, np.float32), np.zeros(4, np.float32), "labels must be"),
        (np.zeros((4, 3), np.float32), np.zeros(4, np.int32), np.zeros(5, np.float32), "scores must be"),
        (np.zeros((4, 3), np.int32), np.zeros(4, np.int32), np.zeros(4, np.float32), "points must be"),
        (np.full((4, 3), np.nan, np.float32), np.zeros(4, np.int32), np.zeros(4, np.float32), "finite"),
        (np.zeros((4, 3), np.float32), np.zeros(4, np.int32), np.full(4, 2.0, np.float32), r"\[0, 1\]"),
    ],
)
def test_bad_input_is_a_value_error_naming_the_argument(points, labels, scores, message):
    with pytest.raises(ValueError, match=message):
        inst.cluster_frame(points, labels, scores)
    with pytest.raises(ValueError, match=message):
        inst.InstanceMerger().add_frame(points, labels, scores)


def test_int64_labels_are_accepted_when_they_fit_int32():
    pts = np.random.default_rng(0).uniform(0, 0.2, (500, 3)).astype(np.float32)
    scores = np.ones(500, np.float32)
    assert inst.cluster_frame(pts, np.full(500, 7, np.int64), scores)["category"].tolist() == [7]
    with pytest.raises(
        ValueError, match=r"labels must hold integers in .*\(int32\), got 3000000000 at \[499\]"
    ):
        inst.cluster_frame(pts, np.r_[np.full(499, 7), 3_000_000_000].astype(np.int64), scores)


def test_bad_params_are_rejected():
    with pytest.raises(ValueError, match="voxel_size"):
        inst.ClusterParams(voxel_size=0.0)
    with pytest.raises(ValueError, match=r"voxel_size must be a finite value >= 0\.0001 m .*got 1e-20"):
        inst.ClusterParams(voxel_size=1e-20)
    assert inst.ClusterParams(voxel_size=1e-4).voxel_size == pytest.approx(1e-4)  # the documented minimum
    with pytest.raises(ValueError, match="min_cluster_size"):
        inst.ClusterParams(min_cluster_size=10, max_cluster_size=5)
    with pytest.raises(ValueError, match="n0"):
        inst.MergeParams(n0=-1.0)


def box_points(rng, centre, half, n=3000):
    return (np.asarray(centre) + rng.uniform(-1, 1, (n, 3)) * np.asarray(half)).astype(np.float32)


def test_merger_same_object_three_frames_and_confidence_formula():
    rng = np.random.default_rng(8)
    merger = inst.InstanceMerger()
    frame_scores = [0.9, 0.6, 0.75]
    for s in frame_scores:
        jitter = rng.normal(0, 0.03, 3) * [1, 1, 0]
        cup = box_points(rng, np.array([1.0, -2.0, 0.8]) + jitter, [0.05, 0.05, 0.06], 600)
        table = box_points(rng, [1.0, -2.0, 0.35], [0.5, 0.4, 0.35], 4000)
        pts = np.concatenate([cup, table])
        labels = np.r_[np.full(len(cup), 2), np.full(len(table), 0)].astype(np.int32)
        scores = np.r_[np.full(len(cup), s), np.full(len(table), 0.95)].astype(np.float32)
        ids = merger.add_frame(pts, labels, scores)
        assert sorted(ids.tolist()) == [0, 1]
    a = merger.anchors()
    assert len(merger) == 2 and merger.num_frames == 3
    np.testing.assert_array_equal(a["n_obs"], [3, 3])
    cup_k = int(np.flatnonzero(a["category"] == 2)[0])
    mean = np.mean(frame_scores)
    assert a["mean_score"][cup_k] == pytest.approx(mean, abs=1e-6)
    assert a["confidence"][cup_k] == pytest.approx(mean * (1 - np.exp(-3 / 2.0)), abs=1e-6)
    assert inst.observation_confidence(mean, 3) == pytest.approx(a["confidence"][cup_k])
    np.testing.assert_allclose(a["centroid"][cup_k], [1.0, -2.0, 0.8], atol=0.05)
    assert np.all((a["confidence"] >= 0) & (a["confidence"] <= 1))


def test_merger_keeps_distinct_objects_and_counts_empty_frames():
    rng = np.random.default_rng(9)
    merger = inst.InstanceMerger()
    pts = np.concatenate(
        [box_points(rng, [0, 0, 0.4], [0.2, 0.2, 0.4]), box_points(rng, [2, 0, 0.4], [0.2, 0.2, 0.4])]
    )
    labels = np.full(len(pts), 5, np.int32)
    scores = np.full(len(pts), 0.8, np.float32)
    merger.add_frame(pts, labels, scores)
    merger.add_frame(np.zeros((0, 3), np.float32), np.zeros(0, np.int32), np.zeros(0, np.float32))
    assert len(merger) == 2 and merger.num_frames == 2
    np.testing.assert_array_equal(merger.anchors()["n_obs"], [1, 1])
