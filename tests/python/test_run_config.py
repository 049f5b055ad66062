"""The run config (igv.config): YAML loading, errors that name the key, the one spelling of backend
names, stored-run migration, and ``igv search --config`` honouring it end to end (also with the real
BLIP-2 and GroundingDINO + SAM loaders on tiny saved models)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from igv import native_core
from igv.cli import app
from igv.config import ConfigError, RunConfig, load_run_config


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_defaults_are_the_native_planner_defaults_and_round_trip_through_json():
    config = RunConfig()
    native = native_core().planning.PlannerConfig()
    assert config.planner.max_nodes == native.max_nodes and config.planner.lambda_s == native.lambda_s
    assert RunConfig.model_validate(json.loads(config.model_dump_json())) == config


def test_yaml_sets_every_section(tmp_path):
    path = write(
        tmp_path / "run.yaml",
        """
        agent: {verify_frames: 5}
        maps: {explore_range: 2.5, obstacle_band: [0.05, 1.2]}
        planner: {max_nodes: 777, use_gating: false}
        perception: {scorer: {kind: oracle}, detector: {kind: none}}
        """,
    )
    config = load_run_config(path)
    assert config.agent.verify_frames == 5
    assert config.maps.explore_range == 2.5 and config.maps.obstacle_band == (0.05, 1.2)
    assert config.planner.max_nodes == 777 and config.planner.use_gating is False
    native = config.planner.to_native()
    assert native.max_nodes == 777 and native.use_gating is False
    assert config.perception.scorer.kind == "oracle" and config.perception.detector.kind == "none"
    assert config.perception.simulated


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("planner: {max_nodez: 5}\n", "unknown key 'planner.max_nodez'"),
        ("maps: {robot_radious: 0.2}\n", "unknown key 'maps.robot_radious'"),
        ("colour: red\n", "unknown key 'colour'"),
        ("planner: {max_nodes: 1}\n", "max_nodes"),
        ("perception: {detector: {kind: grounded_sam}}\n", "did you mean 'grounded-sam'"),
        ("perception: {scorer: {kind: blip}}\n", "scorer kind must be one of caption, oracle, blip2, none"),
        ("perception: {scorer: {kind: blip2}}\n", "needs weights"),
        (
            "perception: {detector: {kind: grounded-sam, grounding_weights: /no/gd, sam_weights: /no/sam}}\n",
            "perception.detector.grounding_weights: model directory '/no/gd' does not exist",
        ),
        ("- 1\n", "must be a mapping"),
        ("a: [\n", "not valid YAML"),
    ],
)
def test_bad_files_fail_naming_the_file_and_the_key(tmp_path, text, message):
    path = write(tmp_path / "bad.yaml", text)
    with pytest.raises(ConfigError, match=message) as info:
        load_run_config(path)
    assert str(path) in str(info.value)


def test_relative_model_directories_resolve_against_the_file(tmp_path):
    (tmp_path / "models" / "blip2").mkdir(parents=True)
    path = write(tmp_path / "run.yaml", "perception: {scorer: {kind: blip2, weights: models/blip2}}\n")
    assert Path(load_run_config(path).perception.scorer.weights) == tmp_path / "models" / "blip2"


def test_a_stored_agent_section_with_map_keys_migrates_to_maps():
    # What docs/results/protocol*/config.json hold: map-layer keys inside "agent" (before "maps" existed).
    stored = {"agent": {"map_resolution": 0.1, "explore_range": 2.0, "verify_frames": 4}}
    config = RunConfig.model_validate(stored)
    assert config.maps.map_resolution == 0.1 and config.maps.explore_range == 2.0
    assert config.agent.verify_frames == 4


def _search(tmp_path: Path, config: Path, out: str, *extra: str):
    result = CliRunner().invoke(
        app,
        [
            "search",
            "--target",
            "Book",
            "--max-steps",
            "3",
            "--config",
            str(config),
            "--out",
            str(tmp_path / out),
        ]
        + list(extra),
    )
    assert result.exit_code == 0, result.output
    return json.loads((tmp_path / out / "config.json").read_text())


def test_search_honours_a_changed_planner_setting(tmp_path):
    config = write(tmp_path / "run.yaml", "planner: {max_nodes: 777, rewire_radius: 1.25}\n")
    saved = _search(tmp_path, config, "search")
    assert saved["run"]["planner"]["max_nodes"] == 777
    assert saved["planner_native"]["max_nodes"] == 777  # read back from the C++ planner that ran
    assert saved["planner_native"]["rewire_radius"] == 1.25
    assert RunConfig.model_validate(saved["run"]).planner.max_nodes == 777


def test_search_with_a_missing_model_directory_fails_before_running(tmp_path):
    config = write(tmp_path / "real.yaml", "perception: {scorer: {kind: blip2, weights: nowhere}}\n")
    result = CliRunner().invoke(app, ["search", "--config", str(config), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "perception.scorer.weights" in result.output and str(tmp_path / "nowhere") in result.output
    assert not (tmp_path / "o").exists()


def test_search_runs_with_the_real_backends_from_local_directories(tmp_path):
    pytest.importorskip("transformers")
    from tiny_models import save_tiny_blip2, save_tiny_grounding_dino, save_tiny_sam

    save_tiny_blip2(tmp_path / "models" / "blip2")
    save_tiny_grounding_dino(tmp_path / "models" / "gdino")
    save_tiny_sam(tmp_path / "models" / "sam")
    config = write(
        tmp_path / "real.yaml",
        """
        perception:
          scorer: {kind: blip2, weights: models/blip2, device: cpu}
          detector:
            kind: grounded-sam
            grounding_weights: models/gdino
            sam_weights: models/sam
            device: cpu
        """,
    )
    saved = _search(tmp_path, config, "real")
    perception = saved["run"]["perception"]
    assert perception["scorer"]["kind"] == "blip2" and perception["detector"]["kind"] == "grounded-sam"
    metrics = json.loads((tmp_path / "real" / "metrics.json").read_text())
    assert metrics["steps"] == 3


def test_igv_config_prints_a_file_that_loads_back_to_the_same_config(tmp_path):
    source = write(tmp_path / "run.yaml", "planner: {lambda_s: 0.7}\nperception: {scorer: {kind: oracle}}\n")
    result = CliRunner().invoke(app, ["config", "--config", str(source)])
    assert result.exit_code == 0, result.output
    printed = write(tmp_path / "printed.yaml", result.output)
    assert load_run_config(printed) == load_run_config(source)
    assert load_run_config(printed).planner.lambda_s == 0.7
