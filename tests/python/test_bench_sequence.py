"""The multi-day protocol (``igv bench --sequence K``): accumulated changes, paired episodes, records per
search, resume, the updated prior reaching the next search, and the report's numbers by hand."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from igv.bench.report import summarise, write_report
from igv.bench.runner import run_bench
from igv.bench.sequence import graph_digest, group_sequences, sequence_episodes, world_at
from igv.bench.stats import cluster_paired_bootstrap, paired_bootstrap
from igv.bench.store import EPISODES_FILE, RESULTS_FILE, load_results
from igv.bench.tasks import BenchConfig, BenchError
from igv.bench.worker import init_worker
from igv.scene_graph.graph import SceneGraph
from igv.sim.episodes import apply_relocations, load_episodes
from igv.sim.procthor import load_procthor

K = 3
STEPS = 40
TOUR = 200
# The static and updated prior, and the oracle last (the resume test reruns the last sequence: cheap).
METHODS = ["igv-rrt", "igv-rrt-updated", "oracle"]


def _config(**kw) -> BenchConfig:
    base = dict(
        count=[1],
        relocation=[1.0],
        sequence=K,
        methods=METHODS,
        max_steps=STEPS,
        prior_tour_steps=TOUR,
    )
    return BenchConfig(**(base | kw))


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """One sequence of K searches on the first bundled house, every method of METHODS."""
    init_worker(1)
    out = tmp_path_factory.mktemp("sequence") / "run"
    summary = run_bench(_config(), out, progress=False)
    assert summary["sequences"] == len(METHODS) and summary["ran"] == len(METHODS)
    return out


def _boxes(world) -> dict[int, np.ndarray]:
    return {inst.id: inst.boxes for inst in world.instances}


def test_changes_accumulate_between_searches():
    episodes = [e.to_dict() for e in sequence_episodes(_config(relocation=[0.5]))]
    (sequence,) = group_sequences(episodes, K, "generated")
    world_T = load_procthor(None, house_id=sequence[0]["house"])
    at_T = _boxes(world_T)
    moved_by_step = []
    world = world_T
    for ep in sequence:
        step = ep["info"]["step_relocations"]
        assert step, "every search moves something (targets at 0.5 and distractors)"
        # Each step's moves were drawn on the world of the search before: they start where it left them.
        for move in step:
            assert np.allclose(_boxes(world)[move["instance_id"]][0], move["from_box"])
        world = apply_relocations(world, step)
        moved_by_step.append({m["instance_id"] for m in step})
        # The stored (cumulative) relocations rebuild the same world from T in one go.
        direct = apply_relocations(world_T, ep["relocations"])
        assert all(np.array_equal(direct_b, _boxes(world)[k]) for k, direct_b in _boxes(direct).items())
        assert all(np.allclose(at_T[m["instance_id"]][0], m["from_box"]) for m in ep["relocations"])
    # World 3 differs from T exactly on the union of the three steps' moves.
    world_3 = world_at(world_T, sequence, 3)
    differ = {k for k, b in _boxes(world_3).items() if not np.array_equal(b, at_T[k])}
    assert differ == set().union(*moved_by_step)
    assert moved_by_step[0] - moved_by_step[1] - moved_by_step[2], "changes of search 1 persist at 3"
    categories = [ep["object_category"] for ep in sequence]
    assert len(set(categories)) == K, f"targets differ along the sequence: {categories}"
    assert [ep["info"]["sequence_index"] for ep in sequence] == [1, 2, 3]
    # Seeded: drawn again, the same sequence.
    assert [e.to_dict() for e in sequence_episodes(_config(relocation=[0.5]))] == episodes


def test_a_day_of_change_moves_every_target_category_not_only_the_next_target():
    """At level 1 the change before search 1 moves every movable instance of the house's target
    categories (a day in the home), so what later searches look for has moved too; the old change step
    moved only search 1's own category."""
    from igv.bench.datasets import episode_options

    episodes = [e.to_dict() for e in sequence_episodes(_config(relocation=[1.0]))]
    first = group_sequences(episodes, K, "generated")[0][0]
    world_T = load_procthor(None, house_id=first["house"])
    categories = episode_options("procthor").kwargs()["categories"]
    movable = {i.id for i in world_T.instances if i.category in set(categories) and i.parent is not None}
    moved = {m["instance_id"] for m in first["info"]["step_relocations"] if m["category"] in set(categories)}
    assert moved == movable
    assert len({world_T.instance(i).category for i in moved}) >= 2


def test_records_carry_indices_and_the_episodes_are_the_methods_own(run):
    records = load_results(run)
    assert len(records) == K * len(METHODS)
    assert all(r["status"] == "ok" for r in records), [r["error"] for r in records if r["error"]]
    assert len({r["key"] for r in records}) == len(records)
    stored = [e.to_dict() for e in load_episodes(run / EPISODES_FILE)]
    assert len(stored) == K and [e["info"]["sequence_index"] for e in stored] == [1, 2, 3]
    for method in METHODS:
        mine = sorted((r for r in records if r["method"] == method), key=lambda r: r["sequence_index"])
        assert [r["sequence_index"] for r in mine] == [1, 2, 3]
        assert {r["sequence_id"] for r in mine} == {stored[0]["info"]["sequence_id"]}
        # The same episodes for every method: ids, targets and (seeded) starts.
        assert [r["episode_id"] for r in mine] == [e["episode_id"] for e in stored]
        assert [r["category"] for r in mine] == [e["object_category"] for e in stored]
        assert [r["start"]["position"] for r in mine] == [e["start_position"][:2] for e in stored]
        assert all(r["start"]["mode"] == "seeded" for r in mine)


def test_updated_method_searches_with_the_graph_of_its_earlier_searches(run):
    records = {(r["method"], r["sequence_index"]): r for r in load_results(run)}
    sequence_id = records["igv-rrt", 1]["sequence_id"]
    folder = run / "graphs" / sequence_id
    graphs = [SceneGraph.load(folder / f"{i}.json") for i in range(K + 1)]
    prior_T = SceneGraph.load(next((run / "priors").glob("*.json")))
    assert graph_digest(graphs[0]) == graph_digest(prior_T)
    for i in range(1, K + 1):
        # The static method always has T's prior; the updated one the graph after searches 1..i-1.
        assert records["igv-rrt", i]["prior"]["digest"] == graph_digest(prior_T)
        assert records["igv-rrt-updated", i]["prior"]["digest"] == graph_digest(graphs[i - 1])
        assert records["igv-rrt-updated", i]["update"]["error"] is None
        applied = [e["source"] for e in graphs[i].to_dict()["history"]["evidence"]]
        assert applied == [records["igv-rrt-updated", j]["key"] for j in range(1, i + 1)]
    assert records["igv-rrt-updated", 2]["prior"]["digest"] != graph_digest(prior_T)
    if records["igv-rrt-updated", 1]["success"]:
        # Found its target: the detections confirm or add an anchor of that category in graph 1.
        changes = graphs[1].to_dict()["history"]["changes"]
        assert any(c["kind"] in ("confirm", "move", "add") for c in changes), changes
        assert graphs[1].to_dict()["anchors"] != graphs[0].to_dict()["anchors"]
    assert not (run / "graphs" / sequence_id / "igv-rrt").exists()  # only the updating method's


def test_the_updating_method_surveys_without_changing_its_first_search(run):
    """igv-rrt-updated surveys the prior's vocabulary (perception.survey, auto); at index 1 both methods
    search with the prior of T, and the survey changes nothing of the search: the same path."""
    records = {(r["method"], r["sequence_index"]): r for r in load_results(run)}
    first_static, first_updated = records["igv-rrt", 1], records["igv-rrt-updated", 1]
    assert first_static["trajectory_digest"] == first_updated["trajectory_digest"]
    assert (first_static["steps"], first_static["success"]) == (
        first_updated["steps"],
        first_updated["success"],
    )
    assert first_static["end_pose"] == first_updated["end_pose"]
    for i in range(1, K + 1):
        static, updated = records["igv-rrt", i], records["igv-rrt-updated", i]
        assert "survey" not in static["metrics"] and static["timing"]["stages_s"]["survey"] == 0.0
        survey = updated["metrics"]["survey"]
        assert survey["categories"] > 1 and survey["steps"] == math.ceil(updated["steps"] / survey["every"])
        assert updated["timing"]["stages_s"]["survey"] > 0.0
    # The survey's evidence reaches categories other than the targets searched so far.
    sequence_id = records["igv-rrt", 1]["sequence_id"]
    graph_1 = SceneGraph.load(run / "graphs" / sequence_id / "1.json")
    touched = {c.anchor for c in graph_1.history.changes}
    categories = {a.category for a in graph_1.anchors if a.id in touched}
    assert categories - {records["igv-rrt-updated", 1]["category"]}


def test_resume_skips_finished_sequences_and_reruns_a_partial_one_without_duplicates(run, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(run, out)
    lines = (out / RESULTS_FILE).read_bytes().splitlines(keepends=True)
    assert run_bench(_config(), out, progress=False)["ran"] == 0
    assert (out / RESULTS_FILE).read_bytes().splitlines(keepends=True) == lines
    # A run stopped in the last sequence's write: its last search is missing.
    (out / RESULTS_FILE).write_bytes(b"".join(lines[:-1]))
    summary = run_bench(_config(), out, progress=False)
    assert summary == summary | {"sequences": len(METHODS), "skipped": len(METHODS) - 1, "ran": 1}
    after = load_results(out)
    keys = [r["key"] for r in after]
    assert len(keys) == len(set(keys)) == K * len(METHODS)
    kept = (out / RESULTS_FILE).read_bytes().splitlines(keepends=True)
    assert kept[:-K] == lines[:-K]  # the finished sequences' records are untouched
    rerun = [r for r in after if r["method"] == METHODS[-1]]
    assert [r["sequence_index"] for r in rerun] == [1, 2, 3]


def test_compare_reruns_a_later_search_with_the_prior_each_method_had(run, tmp_path):
    """igv compare on search 2 of the sequence: the updated method is rerun with graphs/<seq>/1.json (the
    others with the prior of T), and every rerun reproduces the record the sequence wrote."""
    from igv.bench.compare import compare_episode

    stored = [e.to_dict() for e in load_episodes(run / EPISODES_FILE)]
    second = next(e for e in stored if e["info"]["sequence_index"] == 2)
    result = compare_episode(run, second["episode_id"], figure=tmp_path / "c.png", progress=False)
    assert sorted(r.method for r in result.runs) == sorted(METHODS)
    assert all(r.reproduced for r in result.runs), [
        (r.method, r.record["steps"], r.stored["steps"]) for r in result.runs
    ]
    assert (tmp_path / "c.png").stat().st_size > 10_000


def test_compare_refuses_a_search_that_started_where_the_last_one_ended(run, tmp_path):
    from igv.bench.compare import compare_episode

    out = tmp_path / "last"
    shutil.copytree(run / "priors", out / "priors")
    run_bench(_config(methods=["igv-rrt"], sequence_start="last", max_steps=15), out, progress=False)
    second = next(e.to_dict() for e in load_episodes(out / EPISODES_FILE) if e.info["sequence_index"] == 2)
    with pytest.raises(BenchError, match="cannot be rerun alone"):
        compare_episode(out, second["episode_id"], progress=False)


def test_last_start_begins_where_the_previous_search_ended(run, tmp_path):
    out = tmp_path / "last"
    shutil.copytree(run / "priors", out / "priors")
    config = _config(methods=["igv-rrt"], sequence_start="last", max_steps=15)
    run_bench(config, out, progress=False)
    records = sorted(load_results(out), key=lambda r: r["sequence_index"])
    stored = [e.to_dict() for e in load_episodes(out / EPISODES_FILE)]
    assert records[0]["start"]["mode"] == "seeded"
    assert records[0]["start"]["position"] == stored[0]["start_position"][:2]
    for before, now, episode in zip(records[:-1], records[1:], stored[1:], strict=True):
        if now["start"]["mode"] == "last":
            assert now["start"]["position"] == pytest.approx(before["end_pose"][:2])
            assert now["start"]["yaw"] == pytest.approx(before["end_pose"][2])
            assert now["geodesic_distance"] >= 1.0
        else:  # the end pose could not start this search (e.g. already at its target): the record says so
            assert now["start"]["note"].startswith("last pose not used")
            assert now["start"]["position"] == episode["start_position"][:2]
    # In this sequence search 2 would start at its target (fallback) and search 3 where 2 ended.
    assert "last" in {r["start"]["mode"] for r in records[1:]}


def test_sequences_run_in_a_process_pool(run, tmp_path):
    """Units (a whole sequence) pickle to spawned workers; their graphs come back to the driver."""
    out = tmp_path / "pool"
    shutil.copytree(run / "priors", out / "priors")
    config = _config(methods=["oracle", "igv-rrt-updated"], sequence=2, max_steps=10, workers=2)
    assert run_bench(config, out, progress=False)["ran"] == 2
    records = load_results(out)
    assert all(r["status"] == "ok" for r in records), [r["error"] for r in records]
    assert all(not r["worker"].endswith(f":{os.getpid()}") for r in records)
    assert sorted((r["method"], r["sequence_index"]) for r in records) == [
        ("igv-rrt-updated", 1),
        ("igv-rrt-updated", 2),
        ("oracle", 1),
        ("oracle", 2),
    ]
    folder = out / "graphs" / records[0]["sequence_id"]
    assert sorted(p.name for p in folder.glob("*.json")) == ["0.json", "1.json", "2.json"]


def test_cli_refuses_an_updating_method_without_a_sequence(tmp_path):
    from typer.testing import CliRunner

    from igv.cli import app

    runner = CliRunner()
    pairs = runner.invoke(app, ["bench", "--methods", "igv-rrt-updated", "--out", str(tmp_path / "x")])
    assert pairs.exit_code == 2 and "runs only with --sequence" in pairs.output
    assert not (tmp_path / "x").exists()
    start = runner.invoke(
        app, ["bench", "--sequence", "2", "--sequence-start", "first", "--out", str(tmp_path / "y")]
    )
    assert start.exit_code == 2 and "--sequence-start" in start.output
    episodes = [{"episode_id": "e", "house": "h", "info": {}}]
    with pytest.raises(BenchError, match="no info.sequence_id"):
        group_sequences(episodes, 2, "episodes.json")


# ---------------------------------------------------------------------------------------------------
# The report, from constructed records
# ---------------------------------------------------------------------------------------------------
def _record(method: str, seq: int, index: int, success: bool, spl: float) -> dict:
    return {
        "key": f"r0.5/s{seq}-{index}/{method}",
        "episode_id": f"s{seq}-{index}",
        "sequence_id": f"s{seq}",
        "sequence_index": index,
        "relocation": 0.5,
        "method": method,
        "status": "ok",
        "success": success,
        "spl": spl,
        "soft_spl": spl,
        "path_length": 5.0,
        "steps": 50,
        "failure_cause": "none" if success else "budget",
        "geodesic_distance": 4.0,
        "metrics": {"planner_latency_ms": {"p50": 1.0, "p90": 2.0}},
        "timing": {"total_s": 1.0, "ms_per_step": 10.0},
    }


def _tiny() -> list[dict]:
    """Four sequences of three searches (SPL of each success). Static: s0, s1 at index 1 and s3 at 3.
    Updated: s0, s1 at index 1, s0-s2 at index 2 and s0 at 3."""
    static = {(0, 1): 0.6, (1, 1): 0.4, (3, 3): 0.9}
    updated = {(0, 1): 0.6, (1, 1): 0.4, (0, 2): 0.5, (1, 2): 0.5, (2, 2): 0.5, (0, 3): 0.8}
    rows = []
    for method, wins in (("igv-rrt", static), ("igv-rrt-updated", updated)):
        for seq in range(4):
            for index in (1, 2, 3):
                spl = wins.get((seq, index), 0.0)
                rows.append(_record(method, seq, index, spl > 0, spl))
    return rows


def test_sequence_report_matches_hand_computation(tmp_path):
    summary = summarise(_tiny(), resamples=2000, seed=0)
    seq = summary["sequence"]["levels"]["0.5"]
    assert seq["indices"] == [1, 2, 3] and seq["sequences"] == 4
    sr = {m: [seq["methods"][m][str(i)]["sr"]["mean"] for i in (1, 2, 3)] for m in seq["methods"]}
    assert sr["igv-rrt"] == pytest.approx([0.5, 0.0, 0.25])
    assert sr["igv-rrt-updated"] == pytest.approx([0.5, 0.75, 0.25])
    spl2 = seq["methods"]["igv-rrt-updated"]["2"]["spl"]
    assert spl2["mean"] == pytest.approx(1.5 / 4) and spl2["n"] == 4
    # Index 1: identical outcomes -> no discordant pair.
    one = seq["paired"]["1"]
    assert one["mcnemar"] == {"n": 4, "b": 0, "c": 0, "p_value": 1.0}
    assert one["success"]["mean_diff"] == 0.0
    # Index 2: b = 3 (updated only), c = 0: exact two-sided p = 2 * (1/2)^3 = 0.25.
    two = seq["paired"]["2"]
    assert (two["mcnemar"]["b"], two["mcnemar"]["c"]) == (3, 0)
    assert two["mcnemar"]["p_value"] == pytest.approx(0.25)
    assert two["spl"]["mean_diff"] == pytest.approx(1.5 / 4)
    # Pooled over indices 2 and 3 (8 pairs): b = 4 (s0, s1, s2 at 2; s0 at 3), c = 1 (s3 at 3):
    # p = 2 * P(X <= 1 | n = 5, 1/2) = 2 * 6/32 = 0.375; dSR = 3/8; dSPL = (1.5 + 0.8 - 0.9) / 8.
    pooled = seq["pooled"]
    assert (pooled["mcnemar"]["b"], pooled["mcnemar"]["c"], pooled["mcnemar"]["n"]) == (4, 1, 8)
    assert pooled["mcnemar"]["p_value"] == pytest.approx(0.375)
    assert pooled["success"]["mean_diff"] == pytest.approx(3 / 8)
    assert pooled["spl"]["mean_diff"] == pytest.approx(1.4 / 8)
    assert pooled["cluster_success"]["mean_diff"] == pytest.approx(3 / 8)
    assert pooled["success"]["small_sample"] is True
    # Fewer than 30 pairs: the targets are not tested, and say so.
    targets = summary["sequence"]["targets"]
    assert [t["met"] for t in targets] == [None, None]
    assert all("< 30 pairs" in t["detail"] for t in targets)
    # The report writes the table and the plot next to report.md.
    with open(tmp_path / RESULTS_FILE, "w", encoding="utf-8") as f:
        f.writelines(json.dumps(r) + "\n" for r in _tiny())
    paths = write_report(tmp_path, resamples=200)
    assert tmp_path / "sr_spl_vs_index.png" in paths
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "## Multi-day sequences" in text and "| >= 2 | 8 | +37.5 (n < 30) | - | 4 / 1, 0.375 |" in text


def test_sequence_targets_on_enough_pairs():
    rows = []
    for seq in range(30):
        for index in (1, 2):
            rows.append(_record("igv-rrt", seq, index, index == 1, 0.5 if index == 1 else 0.0))
            rows.append(_record("igv-rrt-updated", seq, index, True, 0.5))
    targets = summarise(rows, resamples=500, seed=0)["sequence"]["targets"]
    assert [t["met"] for t in targets] == [True, True]  # b = 30, c = 0 pooled; equal at index 1


def test_cluster_bootstrap_of_singletons_is_the_paired_bootstrap_and_pairs_resample_whole():
    rng = np.random.default_rng(4)
    a, b = rng.random(12), rng.random(12)
    single = cluster_paired_bootstrap(a, b, np.arange(12), resamples=3000, seed=2)
    plain = paired_bootstrap(a, b, resamples=3000, seed=2)
    assert single.mean_diff == pytest.approx(plain.mean_diff)
    assert (single.lo, single.hi) == pytest.approx((plain.lo, plain.hi))
    assert single.p_value == pytest.approx(plain.p_value, abs=2 / 3001)
    # Two clusters of two pairs, differences (1, 1) and (0, 0): resampled means are 1 (AA), 0.5 (AB, BA)
    # and 0 (BB), so the percentile interval is [0, 1]; over the four pairs it would be much narrower.
    test = cluster_paired_bootstrap([1, 1, 0, 0], [0, 0, 0, 0], ["A", "A", "B", "B"], resamples=4000)
    assert (test.mean_diff, test.lo, test.hi, test.n) == (0.5, 0.0, 1.0, 4)
