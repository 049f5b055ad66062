"""``igv bench`` on Gibson semantic maps: dataset detection and a run end to end on a hand-made map."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gibson_test_maps import write_map
from igv.bench.datasets import detect_dataset, episode_options, prior_config
from igv.bench.store import load_results
from igv.sim.gibson_change import GIBSON_TARGET_CATEGORIES


def test_dataset_is_detected_from_the_file(tmp_path):
    npz = write_map(tmp_path / "maps.npz")
    assert detect_dataset(str(npz)) == "gibson"
    assert detect_dataset(str(npz), "gibson") == "gibson"
    assert detect_dataset(None) == "procthor"  # the bundled sample
    houses = tmp_path / "houses.jsonl.gz"
    houses.write_bytes(b"")
    assert detect_dataset(str(houses)) == "procthor"
    with pytest.raises(ValueError, match="is a Gibson semantic-map file"):
        detect_dataset(str(npz), "procthor")
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(ValueError, match="cannot tell the dataset"):
        detect_dataset(str(tmp_path / "other.npz"))
    with pytest.raises(ValueError, match="dataset must be one of"):
        detect_dataset(str(npz), "hm3d")
    with pytest.raises(FileNotFoundError):
        detect_dataset(str(tmp_path / "missing.npz"))


def test_gibson_options_use_gibson_targets_and_segmented_rooms():
    assert episode_options("gibson").categories == GIBSON_TARGET_CATEGORIES
    assert prior_config("gibson", 0, 100).rooms == "segmented"
    assert prior_config("procthor", 0, 100).rooms == "dataset"


def test_bench_cli_runs_a_gibson_map_end_to_end(tmp_path):
    from typer.testing import CliRunner

    from igv.cli import app

    npz = write_map(tmp_path / "maps.npz")
    out = tmp_path / "run"
    args = ["bench", "--houses", str(npz), "--count", "1", "--methods", "random,oracle"]
    args += ["--max-steps", "30", "--prior-tour-steps", "60", "--out", str(out), "--no-progress"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    records = load_results(out)
    assert sorted(r["method"] for r in records) == ["oracle", "random"]
    assert all(r["status"] == "ok" for r in records), [r["error"] for r in records]
    assert {r["house"] for r in records} == {"gibson-Testhouse-floor0"}
    assert {r["category"] for r in records} <= set(GIBSON_TARGET_CATEGORIES)
    (prior,) = (out / "priors").glob("gibson-*.json")
    rooms = json.loads(prior.read_text())["metadata"]["rooms"]
    assert rooms["mode"] == "segmented" and rooms["privileged"] is False
    # The oracle walks the shortest path of a small open room: it must succeed.
    assert next(r for r in records if r["method"] == "oracle")["success"]
