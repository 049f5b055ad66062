"""The README's speed table is the rendering of the committed benchmark JSON (benchmarks/results/), so its
figures cannot go stale; the renderer formats rows from their fields and refuses quick runs."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


render_readme = _load("render_readme")
emit = _load("_emit")


def test_readme_block_is_the_rendering_of_the_committed_results() -> None:
    results = render_readme.load_results(REPO / "benchmarks" / "results")
    assert results, "no benchmark results with README rows are committed"
    text = (REPO / "README.md").read_text()
    start, end = render_readme.readme_block(text)
    assert text[start:end] == render_readme.render(results), (
        "README.md's benchmark block is stale: run .venv/bin/python benchmarks/render_readme.py --write"
    )
    for name, result in results:
        assert not result.get("quick"), name
        assert f"benchmarks/{name}.py" in result["command"], name


def test_a_row_is_rendered_from_its_fields(tmp_path: Path) -> None:
    row = emit.readme_row(
        "planner cycle, 8,000 nodes",
        2.345,
        "ms",
        low=1.9,
        high=6.3,
        cpu=2.11,
        reference="faster than re-scoring every node (2.30 ms CPU)",
        ratio=1.0912,
        target="<= 3 ms (CPU)",
        met=True,
    )
    result = {
        "benchmark": "bench_x",
        "command": ".venv/bin/python benchmarks/bench_x.py --json x.json",
        "machine": {"cpu": "cpu", "cpus": 2, "load_1min": 3.5, "date": "2026-01-02"},
        "readme": [row, emit.readme_row("throughput", 123456.7, "vertices/s")],
    }
    (tmp_path / "bench_x.json").write_text(json.dumps(result))
    (tmp_path / "other.json").write_text(json.dumps({"no": "rows"}))  # ignored: no README rows
    block = render_readme.render(render_readme.load_results(tmp_path))
    lines = block.splitlines()
    assert lines[0] == render_readme.BEGIN and lines[-1] == render_readme.END
    assert lines[3] == (
        "| planner cycle, 8,000 nodes | 2.35 ms [1.90-6.30] | 2.11 ms | 1.09x faster than re-scoring "
        "every node (2.30 ms CPU) | <= 3 ms (CPU): met |"
    )
    assert lines[4] == "| throughput | 123,457 vertices/s |  |  |  |"
    assert lines[-2] == (
        "- `bench_x`: `.venv/bin/python benchmarks/bench_x.py --json x.json` "
        "(cpu, 2 CPUs, load 3.5, 2026-01-02)"
    )

    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{render_readme.BEGIN}\nold\n{render_readme.END}\ntail\n")
    assert render_readme.main(["--results", str(tmp_path), "--readme", str(readme), "--check"]) == 1
    assert render_readme.main(["--results", str(tmp_path), "--readme", str(readme), "--write"]) == 0
    assert readme.read_text() == f"intro\n{block}\ntail\n"
    assert render_readme.main(["--results", str(tmp_path), "--readme", str(readme), "--check"]) == 0


def test_quick_runs_and_rows_without_fields_are_refused(tmp_path: Path, capsys) -> None:
    quick = {"command": "x", "quick": True, "readme": [emit.readme_row("a", 1.0, "ms")]}
    (tmp_path / "bench_q.json").write_text(json.dumps(quick))
    with pytest.raises(render_readme.ResultsError, match="bench_q.json.*quick"):
        render_readme.load_results(tmp_path)
    assert render_readme.main(["--results", str(tmp_path)]) == 2
    assert "bench_q.json" in capsys.readouterr().err
    with pytest.raises(render_readme.ResultsError, match="bench_r.json.*'unit'"):
        render_readme.render_row({"what": "a", "value": 1.0}, "bench_r.json")


def test_spread_is_the_median_with_interpolated_percentiles() -> None:
    s = emit.spread([5.0, 1.0, 3.0, 2.0, 4.0])
    assert s == {"median": 3.0, "p10": 1.4, "p90": 4.6, "min": 1.0, "max": 5.0, "n": 5}
    with pytest.raises(ValueError):
        emit.spread([])


def test_protocol_slice_runs_the_eight_pair_methods() -> None:
    """bench_protocol's own slice is a config the runner accepts: every pair method of ``--methods all``
    (igv-rrt-updated needs a sequence and once made the slice refuse to start)."""
    from igv.bench.methods import get_method

    config = _load("bench_protocol").slice_config(3, 2)
    eight = {"random", "oracle", "frontier", "vlfm", "igm-only", "igm+explored", "igm+vlm", "igv-rrt"}
    assert eight <= set(config.methods)  # (other tests may register more methods in this process)
    assert not any(get_method(m).updates_prior for m in config.methods)
    assert config.relocation == [1.0] and config.count == [3] and config.workers == 2


def test_protocol_command_names_the_episode_file_a_run_used(tmp_path) -> None:
    """A run of a committed episode file is reproduced with --episodes (its --count and --relocation are
    defaults the runner does not use); a drawn slice with its --count and --relocation."""
    bench = _load("bench_protocol")
    config = {
        "houses": "../shared/data/procthor/houses_dev.jsonl.gz",
        "episodes_file": "docs/results/protocol_final/episodes.json.gz",
        "count": [10],
        "relocation": [1.0],
        "episode_seed": 0,
        "methods": ["vlfm", "igv-rrt"],
        "workers": 2,
    }
    (tmp_path / "config.json").write_text(json.dumps({"config": config}))
    command = bench.bench_command(tmp_path)
    assert "--episodes docs/results/protocol_final/episodes.json.gz --seed 0" in command
    assert "--count" not in command and "--relocation" not in command
    config["episodes_file"] = None
    (tmp_path / "config.json").write_text(json.dumps({"config": config}))
    assert "--count 10 --relocation 1 --seed 0 --methods vlfm,igv-rrt" in bench.bench_command(tmp_path)
