"""``igv compare``: a benchmark episode rerun from its folder reproduces the stored pairs and is drawn."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from igv.bench.compare import compare_episode
from igv.bench.pairs import build_prior_task
from igv.bench.runner import run_bench
from igv.bench.store import RESULTS_FILE, prepare
from igv.bench.tasks import BenchConfig, BenchError, make_tasks
from igv.bench.worker import init_worker

STEPS = 40
TOUR = 200


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A finished two-method run of the bundled episode (built once for the module)."""
    init_worker(1)
    out = tmp_path_factory.mktemp("bench-compare")
    config = BenchConfig(
        count=[1], relocation=[1.0], methods=["random", "igv-rrt"], max_steps=STEPS, prior_tour_steps=TOUR
    )
    episodes = prepare(config, out)
    task = make_tasks(config, out, episodes)[0]
    assert build_prior_task(None, episodes[0]["house"], task.prior_path, 0, TOUR)["error"] is None
    run_bench(config, out, progress=False)
    return out


def _episode_id(out: Path) -> str:
    return json.loads((out / RESULTS_FILE).read_text().splitlines()[0])["episode_id"]


def test_rerun_reproduces_the_stored_pairs_and_draws_them(run_dir, tmp_path):
    before = sorted(p.relative_to(run_dir) for p in run_dir.rglob("*"))
    figure = tmp_path / "cmp.png"
    result = compare_episode(run_dir, _episode_id(run_dir), figure=figure, progress=False)
    assert [r.method for r in result.runs] == ["random", "igv-rrt"]
    assert all(r.reproduced is True for r in result.runs)
    for run in result.runs:  # the trajectory has one pose per step plus the start
        assert len(run.record["metrics"]["trajectory"]) == run.record["steps"] + 1
    assert figure.stat().st_size > 10_000
    assert sorted(p.relative_to(run_dir) for p in run_dir.rglob("*")) == before  # the run is only read


def test_an_edited_record_is_flagged_as_not_reproduced(run_dir, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    rows = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
    for r in rows:
        if r["method"] == "random":
            r["steps"] += 1
    (out / RESULTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    result = compare_episode(out, _episode_id(out), methods=["random"], progress=False)
    assert [r.reproduced for r in result.runs] == [False]
    assert result.figure is None


def test_bad_episode_or_method_names_the_problem(run_dir, tmp_path):
    with pytest.raises(BenchError, match="no episode 'nope'"):
        compare_episode(run_dir, "nope", progress=False)
    with pytest.raises(BenchError, match="vlfm not in this run"):
        compare_episode(run_dir, _episode_id(run_dir), methods=["vlfm"], progress=False)
    with pytest.raises(FileNotFoundError, match="config.json"):
        compare_episode(tmp_path, "x", progress=False)
