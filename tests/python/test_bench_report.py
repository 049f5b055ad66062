"""``igv report``: statistics from constructed result records, checked against hand-computed numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from igv.bench.report import spl_sources, summarise, write_report
from igv.bench.store import RESULTS_FILE, append_result, load_results


def _record(method: str, episode: int, success: bool, spl: float, level: float = 1.0, **extra) -> dict:
    record = {
        "key": f"r{level:g}/ep{episode}/{method}",
        "episode_id": f"ep{episode}",
        "relocation": level,
        "method": method,
        "status": "ok",
        "success": success,
        "spl": spl,
        "soft_spl": spl if success else 0.1,
        "path_length": 10.0 + episode,
        "steps": 100,
        "failure_cause": "none" if success else "budget",
        "geodesic_distance": 2.0 + 3.0 * episode,
        "metrics": {"planner_latency_ms": {"p50": 1.0 + episode, "p90": 5.0}},
        "timing": {"total_s": 4.0, "ms_per_step": 20.0, "stages_s": {"mapping": 1.0}, "env_s": 0.5},
    }
    record.update(extra)
    return record


@pytest.fixture
def records() -> list[dict]:
    # Four episodes. igv-rrt: 3 successes; vlfm: 1 success; igm-only: 2 successes, one error.
    rows = [
        _record("igv-rrt", 0, True, 0.5),
        _record("igv-rrt", 1, True, 0.7),
        _record("igv-rrt", 2, True, 0.3),
        _record("igv-rrt", 3, False, 0.0),
        _record("vlfm", 0, True, 0.4),
        _record("vlfm", 1, False, 0.0),
        _record("vlfm", 2, False, 0.0, failure_cause="wrong_stop"),
        _record("vlfm", 3, False, 0.0, failure_cause="stuck"),
        _record("igm-only", 0, True, 0.6),
        _record("igm-only", 1, True, 0.2),
        _record("igm-only", 2, False, 0.0, status="error", failure_cause="error", error="Traceback ..."),
    ]
    return rows


def test_summary_numbers_match_hand_computation(records):
    summary = summarise(records, resamples=2000, seed=0)
    level = summary["levels"]["1"]
    ref = level["methods"]["igv-rrt"]
    assert ref["n"] == 4
    assert ref["sr"]["mean"] == pytest.approx(0.75)
    assert ref["spl"]["mean"] == pytest.approx((0.5 + 0.7 + 0.3) / 4)
    assert ref["soft_spl"] == pytest.approx((0.5 + 0.7 + 0.3 + 0.1) / 4)
    assert ref["path_length"] == pytest.approx(np.mean([10, 11, 12, 13]))
    assert ref["planner_latency_ms"]["p50"] == pytest.approx(2.5)  # median of 1, 2, 3, 4
    vlfm = level["methods"]["vlfm"]
    assert vlfm["failure_causes"] == {"budget": 1, "stuck": 1, "wrong_stop": 1, "error": 0}
    # The error counts as a failed episode: 2 successes out of 3 records.
    igm = level["methods"]["igm-only"]
    assert igm["n"] == 3 and igm["errors"] == 1
    assert igm["sr"]["mean"] == pytest.approx(2 / 3)
    assert igm["failure_causes"]["error"] == 1
    for stats in level["methods"].values():
        assert stats["sr"]["lo"] <= stats["sr"]["mean"] <= stats["sr"]["hi"]


def test_paired_comparison_uses_only_common_episodes(records):
    summary = summarise(records, resamples=2000, seed=0)
    paired = summary["levels"]["1"]["paired"]
    assert paired["vlfm"]["success"]["n"] == 4
    assert paired["vlfm"]["success"]["mean_diff"] == pytest.approx(0.5)  # 3/4 - 1/4
    assert paired["vlfm"]["spl"]["mean_diff"] == pytest.approx((0.1 + 0.7 + 0.3 + 0.0) / 4)
    # igm-only ran episodes 0-2: diffs (0.5-0.6, 0.7-0.2, 0.3-0 [error counts 0]) for SPL, 0, 0, 1 for SR.
    assert paired["igm-only"]["success"]["n"] == 3
    assert paired["igm-only"]["success"]["mean_diff"] == pytest.approx(1 / 3)
    assert paired["igm-only"]["spl"]["mean_diff"] == pytest.approx((-0.1 + 0.5 + 0.3) / 3)


def test_mcnemar_counts_the_discordant_episodes(records):
    paired = summarise(records, resamples=200)["levels"]["1"]["paired"]
    # vs vlfm: ep0 both succeed, ep1 and ep2 only igv-rrt, ep3 neither -> b = 2, c = 0, p = 2 * (1/2)^2.
    assert paired["vlfm"]["mcnemar"] == {"n": 4, "b": 2, "c": 0, "p_value": pytest.approx(0.5)}
    # vs igm-only (episodes 0-2): its error on ep2 is a failure -> b = 1, c = 0, p = 1.
    assert paired["igm-only"]["mcnemar"] == {"n": 3, "b": 1, "c": 0, "p_value": pytest.approx(1.0)}
    assert paired["vlfm"]["success"]["small_sample"] is True


def test_enough_pairs_print_the_interval_and_both_tests(tmp_path):
    # 40 episodes: igv-rrt solves 0-29, vlfm solves 20-39 -> b = 20 (ep0-19), c = 10 (ep30-39), both 10.
    for e in range(40):
        append_result(tmp_path, _record("igv-rrt", e, e < 30, 0.5 if e < 30 else 0.0))
        append_result(tmp_path, _record("vlfm", e, e >= 20, 0.5 if e >= 20 else 0.0))
    write_report(tmp_path, resamples=500)
    summary = json.loads((tmp_path / "summary.json").read_text())
    paired = summary["levels"]["1"]["paired"]["vlfm"]
    p = 2 * sum(math.comb(30, k) for k in range(11)) / 2**30  # two-sided exact: 2 * P(X <= 10), n = 30
    assert paired["mcnemar"] == {"n": 40, "b": 20, "c": 10, "p_value": pytest.approx(p, rel=1e-9)}
    assert paired["success"]["small_sample"] is False
    text = (tmp_path / "report.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| vlfm | 40 | +25.0 ["))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[4] == f"20 / 10, {p:.3f}" and "n < 30" not in row
    lo, hi = (float(v) for v in cells[2].split("[")[1].rstrip("]").split(","))
    assert lo < 25.0 < hi
    assert "| igv-rrt | 40 | 75.0 [" in text


def test_spl_sources_match_hand_computation(records):
    sources = summarise(records, resamples=200)["levels"]["1"]["spl_sources"]
    vlfm = sources["vlfm"]  # ep0 both (0.5 vs 0.4), ep1 and ep2 igv-rrt only (0.7, 0.3), ep3 neither
    assert vlfm["solved"] == {"both": 1, "ref_only": 2, "other_only": 0, "neither": 1}
    assert vlfm["terms"]["both"] == pytest.approx(0.1 / 4)
    assert vlfm["terms"]["ref_only"] == pytest.approx(1.0 / 4)
    assert vlfm["terms"]["other_only"] == 0.0
    assert (vlfm["efficiency_ref"], vlfm["efficiency_other"]) == pytest.approx((0.5, 0.4))
    igm = sources["igm-only"]  # the error on ep2 is a failure: igv-rrt alone solved it
    assert igm["solved"] == {"both": 2, "ref_only": 1, "other_only": 0, "neither": 0}
    assert igm["efficiency_other"] == pytest.approx(0.4)  # (0.6 + 0.2) / 2


def test_spl_sources_add_up_to_the_paired_difference():
    rng = np.random.default_rng(3)
    ref, other = [], []
    for e in range(200):
        for rows, method in ((ref, "igv-rrt"), (other, "vlfm")):
            ok = bool(rng.random() < 0.6)
            rows.append(_record(method, e, ok, float(rng.random()) if ok else 0.0))
    sources = spl_sources(ref, other)
    direct = np.mean([r["spl"] - o["spl"] for r, o in zip(ref, other, strict=True)])
    assert sum(sources["terms"].values()) == pytest.approx(direct)
    assert sum(sources["solved"].values()) == 200
    assert sources["terms"]["ref_only"] >= 0.0 >= sources["terms"]["other_only"]


def test_targets_are_checked_against_the_numbers(records):
    targets = {t["target"]: t for t in summarise(records, resamples=500)["targets"]}
    best_sr = targets["igv-rrt has the best SR of the non-oracle methods (r=1.0)"]
    assert best_sr["met"] is True and "igm-only 0.667" in best_sr["detail"]
    vs_vlfm = targets["igv-rrt ahead of vlfm in success, paired bootstrap p < 0.05 (r=1.0)"]
    assert vs_vlfm["met"] is None  # n = 4 is too few pairs to test
    assert vs_vlfm["detail"].startswith("n = 4 < 30 pairs: not tested")
    assert "McNemar exact p = 0.500 (b = 2, c = 0)" in vs_vlfm["detail"]


def test_latest_record_per_pair_wins(records):
    retried = _record("igm-only", 2, True, 0.9)  # the error of episode 2 was rerun with --retry-errors
    summary = summarise([*records, retried], resamples=500)
    igm = summary["levels"]["1"]["methods"]["igm-only"]
    assert igm["errors"] == 0 and igm["sr"]["mean"] == pytest.approx(1.0)


def test_write_report_files(tmp_path, records):
    for r in records + [
        _record("igv-rrt", 0, False, 0.0, level=0.0),
        _record("vlfm", 0, True, 0.8, level=0.0),
    ]:
        append_result(tmp_path, r)
    paths = write_report(tmp_path, resamples=500)
    assert [p.name for p in paths] == [
        "report.md",
        "summary.json",
        "sr_spl.png",
        "success_vs_distance.png",
        "relocation_trend.png",
    ]
    for p in paths:
        assert p.stat().st_size > 0
    text = (tmp_path / "report.md").read_text()
    assert "## Relocation 1" in text and "## Relocation 0" in text
    assert "| igv-rrt | 4 | 75.0 (n < 30) | 37.5 (n < 30) |" in text  # no interval on 4 episodes
    # dSR 3/4 - 1/4, dSPL (0.1 + 0.7 + 0.3 + 0) / 4; McNemar b = 2 (ep1, ep2), c = 0: p = 2 / 2^2.
    assert "| vlfm | 4 | +50.0 (n < 30) | - | 2 / 0, 0.500 | +27.5 (n < 30) | - |" in text
    assert "| vlfm | 1 / 2 / 0 / 1 | +25.0 | +0.0 | +2.5 | 50.0 vs 40.0 |" in text
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["levels"]["0"]["methods"]["vlfm"]["sr"]["mean"] == 1.0


def test_partial_last_line_is_ignored_and_repaired(tmp_path, records):
    for r in records[:3]:
        append_result(tmp_path, r)
    with open(tmp_path / RESULTS_FILE, "a") as f:
        f.write('{"key": "r1/ep9/igv-rrt", "succ')  # killed mid-write
    assert [r["key"] for r in load_results(tmp_path)] == [r["key"] for r in records[:3]]
    load_results(tmp_path, repair=True)
    append_result(tmp_path, records[3])
    assert len(load_results(tmp_path)) == 4


def test_survey_stage_is_totalled_only_where_records_time_it(tmp_path, records):
    # Without a survey stage in any record: the four stages only, no survey column.
    plain = summarise(records, resamples=200)["levels"]["1"]["methods"]["igv-rrt"]["stage_seconds"]
    assert set(plain) == {"perception", "mapping", "planning", "control", "env", "setup"}
    assert plain["mapping"] == 4.0  # 4 ok records x 1.0 s
    # Sequence records carry stages_s.survey (0 for a method that does not survey, pairs.run_pair).
    timing = {"total_s": 4.0, "ms_per_step": 20.0, "env_s": 0.5, "setup_s": 0.25}
    for e, survey in enumerate((1.5, 2.0, 0.25)):
        stages = {"perception": 1.0, "mapping": 1.0, "planning": 0.5, "control": 0.125, "survey": survey}
        append_result(
            tmp_path, _record("igv-rrt-updated", e, True, 0.5, timing=timing | {"stages_s": stages})
        )
        stages = stages | {"survey": 0.0}
        append_result(tmp_path, _record("igv-rrt", e, True, 0.5, timing=timing | {"stages_s": stages}))
    write_report(tmp_path, resamples=200)
    methods = json.loads((tmp_path / "summary.json").read_text())["levels"]["1"]["methods"]
    assert methods["igv-rrt-updated"]["stage_seconds"]["survey"] == pytest.approx(3.75)  # 1.5 + 2 + 0.25
    assert methods["igv-rrt"]["stage_seconds"]["survey"] == 0.0
    assert methods["igv-rrt-updated"]["stage_seconds"]["planning"] == pytest.approx(1.5)
    text = (tmp_path / "report.md").read_text()
    header = "| Method | pairs | total s | setup | perception | mapping | planning | control | survey | env |"
    assert header in text
    # 3 pairs: total 12, setup 0.75, perception 3, mapping 3, planning 1.5, control 0.375, survey 3.75,
    # env 1.5 (rounded to whole seconds, half to even).
    assert "| igv-rrt-updated | 3 | 12 | 1 | 3 | 3 | 2 | 0 | 4 | 2 |" in text
    assert "| igv-rrt | 3 | 12 | 1 | 3 | 3 | 2 | 0 | 0 | 2 |" in text
