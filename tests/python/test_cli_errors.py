"""Bad input through every ``igv`` command: exit code 2, one ``error:`` line naming the file (and the line
or field where there is one), no traceback, and no file written or changed (``igv.cli_errors``)."""

from __future__ import annotations

import copy
import gzip
import hashlib
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from igv.cli import app
from igv.sim.procthor import bundled_houses_path

HAS_ROSBAGS = importlib.util.find_spec("rosbags") is not None


@pytest.fixture(scope="module")
def bad(tmp_path_factory) -> Path:
    """A folder of bad inputs (and a few good ones they are made from)."""
    from igv.sim.episodes import generate_episodes, save_episodes
    from igv.sim.procthor import load_procthor

    d = tmp_path_factory.mktemp("bad_input")
    lines = gzip.open(bundled_houses_path(), "rt", encoding="utf-8").read().splitlines()
    house = json.loads(lines[0])
    two = gzip.compress(("\n".join(lines[:2]) + "\n").encode())
    (d / "truncated.jsonl.gz").write_bytes(two[: len(two) // 2])
    (d / "notgzip.jsonl.gz").write_text("hello, I am not compressed\n")
    (d / "empty.jsonl.gz").write_bytes(b"")
    (d / "emptygzip.jsonl.gz").write_bytes(gzip.compress(b""))
    (d / "corrupt.jsonl.gz").write_bytes(two[:20] + b"\x00" * 60 + two[80:])
    (d / "badjson.jsonl").write_text(lines[0] + "\n{not json\n")
    for key in ("rooms", "objects", "walls"):
        (d / f"no_{key}.jsonl").write_text(json.dumps({k: v for k, v in house.items() if k != key}) + "\n")
    broken = copy.deepcopy(house)
    del broken["rooms"][1]["floorPolygon"]
    (d / "no_floorPolygon.jsonl").write_text(json.dumps(broken) + "\n")
    broken = copy.deepcopy(house)
    broken["objects"][3]["position"]["z"] = float("nan")  # json writes NaN, which json.loads reads
    (d / "nan_position.jsonl").write_text(json.dumps(broken) + "\n")

    world = load_procthor(index=0)
    episodes = generate_episodes([world], 2, relocation=1.0, seed=3)
    good = json.loads(save_episodes(episodes, d / "good_episodes.json").read_text())

    def episodes_file(name: str, change) -> None:
        data = copy.deepcopy(good)
        change(data)
        (d / name).write_text(json.dumps(data))

    episodes_file("ep_no_episodes.json", lambda e: e.pop("episodes"))
    episodes_file("ep_empty.json", lambda e: e.update(episodes=[]))
    episodes_file("ep_unicorn.json", lambda e: e["episodes"][1].update(object_category="Unicorn"))
    episodes_file("ep_nan_start.json", lambda e: e["episodes"][0].update(start_position=[float("nan"), 1, 0]))
    episodes_file("ep_off_map.json", lambda e: e["episodes"][1].update(start_position=[900.0, -900.0, 0.0]))
    episodes_file(
        "ep_unknown_house.json", lambda e: [ep.update(house="procthor-dev-999") for ep in e["episodes"]]
    )
    (d / "ep_badjson.json").write_text('{"format": "igv-objectnav-episodes",\n "version": 1,,\n}')

    np.savez_compressed(
        d / "gibson.npz",
        Home__floor0__sem_map=np.zeros((16, 30, 30), bool),
        Home__floor0__origin_cm=np.zeros(2),
    )
    blob = (d / "gibson.npz").read_bytes()
    (d / "gibson_truncated.npz").write_bytes(blob[: len(blob) // 2])
    (d / "gibson_garbage.npz").write_text("not a zip archive")

    (d / "a_file.txt").write_text("I am a file\n")
    (d / "a_folder").mkdir()
    (d / "graph_bad.json").write_text('{"rooms": [\n')
    (d / "prompts_bad.json").write_text("[1, 2,")
    (d / "vocabulary_bad.json").write_text('{"rooms": ["kitchen"]')
    (d / "garbage.bag").write_bytes(b"#ROSBAG V9.9 this is not a bag")
    (d / "config_bad_key.yaml").write_text("planner:\n  no_such_setting: 3\n")
    (d / "config_bad_yaml.yaml").write_text("agent: [1, 2\nplanner: {\n")
    (d / "node_missing_models.yaml").write_text(
        "prior: graph_bad.json\n"
        "topics: {camera_info: /camera/camera_info}\n"
        "perception:\n"
        "  scorer: {kind: blip2, weights: /nonexistent/blip2-itm}\n"
        "  detector:\n"
        "    {kind: grounded-sam, grounding_weights: /nonexistent/gdino, sam_weights: /nonexistent/sam}\n"
    )
    bench_dir = d / "bench_corrupt"
    bench_dir.mkdir()
    (bench_dir / "results.jsonl").write_text('{"key": "a", "method": "random"}\n{"key": \n')
    return d


def snapshot(folder: Path) -> dict[str, str]:
    """Every path under ``folder`` with the sha256 of its bytes ("dir" for a folder)."""
    return {
        str(p.relative_to(folder)): "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
    }


NEW = "new_output"  # a path in the fixture folder that must not appear

# (command line with {d} for the fixture folder, substrings the error line must hold)
CASES = [
    # igv sim episodes: every kind of broken houses file, --index out of range, --out a folder
    ("sim episodes --houses {d}/truncated.jsonl.gz --out {d}/new.json", ["truncated.jsonl.gz", "truncated"]),
    ("sim episodes --houses {d}/notgzip.jsonl.gz --out {d}/new.json", ["notgzip.jsonl.gz", "not a gzip"]),
    ("sim episodes --houses {d}/empty.jsonl.gz --out {d}/new.json", ["empty.jsonl.gz", "no houses"]),
    ("sim episodes --houses {d}/emptygzip.jsonl.gz --out {d}/new.json", ["emptygzip.jsonl.gz", "no houses"]),
    ("sim episodes --houses {d}/corrupt.jsonl.gz --out {d}/new.json", ["corrupt.jsonl.gz", "corrupt gzip"]),
    ("sim episodes --houses {d}/badjson.jsonl --out {d}/new.json", ["badjson.jsonl:2", "not valid JSON"]),
    ("sim episodes --houses {d}/no_rooms.jsonl --out {d}/new.json", ["no_rooms.jsonl:1", "'rooms'"]),
    ("sim episodes --houses {d}/no_objects.jsonl --out {d}/new.json", ["no_objects.jsonl:1", "'objects'"]),
    ("sim episodes --houses {d}/no_walls.jsonl --out {d}/new.json", ["no_walls.jsonl:1", "'walls'"]),
    (
        "sim episodes --houses {d}/no_floorPolygon.jsonl --out {d}/new.json",
        ["no_floorPolygon.jsonl:1", "rooms[1]", "'floorPolygon'"],
    ),
    (
        "sim episodes --houses {d}/nan_position.jsonl --out {d}/new.json",
        ["nan_position.jsonl:1", "objects[3].position.z", "finite"],
    ),
    ("sim episodes --houses {d}/missing.jsonl --out {d}/new.json", ["missing.jsonl", "no such file"]),
    ("sim episodes --index 99 --out {d}/new.json", ["houses.jsonl.gz", "index 99", "holds 10 houses"]),
    ("sim episodes --out {d}/a_folder", ["--out", "a_folder", "is a folder"]),
    # igv sim render: broken houses, damaged episodes, --out a folder
    ("sim render --houses {d}/corrupt.jsonl.gz --out {d}/new.png", ["corrupt.jsonl.gz", "corrupt gzip"]),
    ("sim render --index 99 --out {d}/new.png", ["houses.jsonl.gz", "index 99", "holds 10 houses"]),
    ("sim render --episode {d}/ep_no_episodes.json --out {d}/new.png", ["ep_no_episodes.json", "'episodes'"]),
    ("sim render --episode {d}/ep_badjson.json --out {d}/new.png", ["ep_badjson.json", "line 2"]),
    (
        "sim render --episode {d}/ep_unicorn.json --out {d}/new.png",
        ["ep_unicorn.json", "episodes[1]", "object_category 'Unicorn'"],
    ),
    (
        "sim render --episode {d}/ep_nan_start.json --out {d}/new.png",
        ["ep_nan_start.json", "episodes[0]", "'start_position'"],
    ),
    (
        "sim render --episode {d}/ep_off_map.json --out {d}/new.png",
        ["ep_off_map.json", "episodes[1]", "start_position", "off the map"],
    ),
    (
        "sim render --episode {d}/ep_unknown_house.json --out {d}/new.png",
        ["ep_unknown_house.json", "no episode for house"],
    ),
    ("sim render --out {d}/a_folder", ["--out", "a_folder", "is a folder"]),
    # igv search / igv demo
    ("search --houses {d}/notgzip.jsonl.gz --out {d}/" + NEW, ["notgzip.jsonl.gz", "not a gzip"]),
    ("search --houses {d}/emptygzip.jsonl.gz --out {d}/" + NEW, ["emptygzip.jsonl.gz", "no house"]),
    ("search --houses {d}/truncated.jsonl.gz --out {d}/" + NEW, ["truncated.jsonl.gz", "truncated"]),
    ("search --index 99 --out {d}/" + NEW, ["houses.jsonl.gz", "index 99", "holds 10 houses"]),
    ("search --out {d}/a_file.txt", ["--out", "a_file.txt", "is a file"]),
    ("search --target Unicorn --out {d}/" + NEW, ["'Unicorn'", "procthor-dev-41"]),
    ("search --config {d}/config_bad_key.yaml --out {d}/" + NEW, ["config_bad_key.yaml", "no_such_setting"]),
    ("demo --out {d}/a_file.txt", ["--out", "a_file.txt", "is a file"]),
    ("demo --config {d}/config_bad_yaml.yaml --out {d}/" + NEW, ["config_bad_yaml.yaml", "line"]),
    # igv replay (a bag that is not one, a missing bag, --out a file)
    ("replay {d}/nothing.bag --prior {d}/graph_bad.json --out {d}/" + NEW, ["nothing.bag", "does not exist"]),
    (
        "replay {d}/garbage.bag --prior {d}/graph_bad.json --out {d}/" + NEW,
        ["garbage.bag", "cannot read bag"],
    ),
    ("replay {d}/garbage.bag --prior {d}/graph_bad.json --out {d}/a_file.txt", ["a_file.txt", "is a file"]),
    # igv prior build / eval / show
    ("prior build --houses {d}/truncated.jsonl.gz --out {d}/new.json", ["truncated.jsonl.gz", "truncated"]),
    ("prior build --index 99 --out {d}/new.json", ["houses.jsonl.gz", "index 99"]),
    ("prior build --out {d}/a_folder", ["--out", "a_folder", "is a folder"]),
    ("prior eval {d}/graph_bad.json", ["graph_bad.json", "not valid JSON", "line 2"]),
    ("prior eval {d}/nothing.json", ["nothing.json", "cannot read"]),
    ("prior show {d}/graph_bad.json --out {d}/new.png", ["graph_bad.json", "not valid JSON", "line 2"]),
    ("prior show {d}/graph_bad.json --out {d}/a_folder", ["--out", "a_folder", "is a folder"]),
    ("prior build --frames {d}/a_folder --out {d}/new.json", ["a_folder", "has no poses.json"]),
    ("prior build --bag {d}/graph_bad.json --out {d}/new.json", ["graph_bad.json", "unknown bag format"]),
    ("prior record --bag {d}/a_folder", ["--bag", "a_folder", "is a folder"]),
    ("prior schema --out {d}/a_folder", ["--out", "a_folder", "is a folder"]),
    (
        "prior update {d}/nothing.json --from {d}/a_folder --out {d}/new.json",
        ["a_folder", "no search evidence"],
    ),
    (
        "prior update {d}/nothing.json --from {d}/gibson.npz --out {d}/new.json",
        ["gibson.npz", "'meta': missing"],
    ),
    (
        "prior update {d}/nothing.json --from {d}/gibson_garbage.npz --out {d}/new.json",
        ["not a search-evidence"],
    ),
    (
        "prior update {d}/graph_bad.json --from {d}/a_folder --out {d}/a_folder",
        ["--out", "a_folder", "is a folder"],
    ),
    # igv bench: houses, episodes files, counts, workers, --out a file
    (
        "bench --houses {d}/truncated.jsonl.gz --methods random --out {d}/" + NEW,
        ["truncated.jsonl.gz", "truncated"],
    ),
    ("bench --houses {d}/notgzip.jsonl.gz --methods random --out {d}/" + NEW, ["notgzip.jsonl.gz", "gzip"]),
    ("bench --houses {d}/no_walls.jsonl --methods random --out {d}/" + NEW, ["no_walls.jsonl:1", "'walls'"]),
    (
        "bench --houses {d}/gibson_truncated.npz --methods random --out {d}/" + NEW,
        ["gibson_truncated.npz", "not an .npz"],
    ),
    ("bench --houses {d}/gibson_garbage.npz --methods random --out {d}/" + NEW, ["gibson_garbage.npz"]),
    (
        "bench --houses {d}/gibson.npz --methods random --out {d}/" + NEW,
        ["gibson.npz", "Home__floor0__sem_map"],
    ),
    (
        "bench --episodes {d}/ep_no_episodes.json --methods random --out {d}/" + NEW,
        ["ep_no_episodes.json", "'episodes'"],
    ),
    ("bench --episodes {d}/ep_empty.json --methods random --out {d}/" + NEW, ["ep_empty.json", "empty"]),
    (
        "bench --episodes {d}/ep_unicorn.json --methods random --out {d}/" + NEW,
        ["ep_unicorn.json", "episodes[1]", "object_category 'Unicorn'"],
    ),
    (
        "bench --episodes {d}/ep_unknown_house.json --methods random --out {d}/" + NEW,
        ["ep_unknown_house.json", "episodes[0]", "house 'procthor-dev-999'"],
    ),
    (
        "bench --episodes {d}/ep_nan_start.json --methods random --out {d}/" + NEW,
        ["ep_nan_start.json", "episodes[0]", "'start_position'"],
    ),
    (
        "bench --episodes {d}/ep_off_map.json --methods random --out {d}/" + NEW,
        ["ep_off_map.json", "episodes[1]", "start_position", "off the map"],
    ),
    ("bench --count -1 --methods random --out {d}/" + NEW, ["--count must be >= 1"]),
    ("bench --count 0 --methods random --out {d}/" + NEW, ["--count must be >= 1"]),
    ("bench --count 2,0 --relocation 0,1 --methods random --out {d}/" + NEW, ["--count must be >= 1"]),
    ("bench --workers 0 --methods random --out {d}/" + NEW, ["--workers must be >= 1"]),
    ("bench --methods random --out {d}/a_file.txt", ["--out", "a_file.txt", "is a file"]),
    # igv report / igv compare
    ("report {d}/a_file.txt", ["a_file.txt", "is a file"]),
    ("report {d}/" + NEW, [NEW, "results.jsonl does not exist"]),
    ("report {d}/bench_corrupt", ["bench_corrupt/results.jsonl", "line 2"]),
    ("compare {d}/" + NEW + " --episode x", [NEW, "config.json does not exist"]),
    ("compare {d}/a_file.txt --episode x", ["a_file.txt", "is a file"]),
    # igv ros record / igv ros run
    ("ros record --index 99 --out {d}/new.bag", ["houses.jsonl.gz", "index 99", "holds 10 houses"]),
    ("ros record --houses {d}/notgzip.jsonl.gz --out {d}/new.bag", ["notgzip.jsonl.gz", "not a gzip"]),
    ("ros record --out {d}/a_folder", ["--out", "a_folder", "is a folder"]),
    (
        "ros run --config {d}/node_missing_models.yaml",
        ["node_missing_models.yaml", "perception.scorer.weights", "/nonexistent/blip2-itm"],
    ),
    ("ros run --config {d}/nothing.yaml", ["nothing.yaml"]),
    ("ros run --config {d}/config_bad_yaml.yaml", ["config_bad_yaml.yaml", "line"]),
    # igv prompts build / show
    ("prompts build --target vase --out {d}/a_folder", ["--out", "a_folder", "is a folder"]),
    (
        "prompts build --target vase --embedder numberbatch --numberbatch {d}/nothing.txt --out {d}/new.json",
        ["nothing.txt", "does not exist"],
    ),
    (
        "prompts build --target vase --embedder numberbatch --numberbatch {d}/nothing.txt "
        "--vocabulary {d}/vocabulary_bad.json --out {d}/new.json",
        ["vocabulary_bad.json"],
    ),
    ("prompts show {d}/prompts_bad.json", ["prompts_bad.json", "JSON"]),
    ("prompts show {d}/nothing.json", ["nothing.json"]),
    # igv config
    ("config --config {d}/config_bad_key.yaml", ["config_bad_key.yaml", "planner.no_such_setting"]),
    ("config --config {d}/config_bad_yaml.yaml", ["config_bad_yaml.yaml", "line"]),
    ("config --config {d}/nothing.yaml", ["nothing.yaml"]),
]

ROSBAGS_COMMANDS = ("replay", "ros record")


def error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("error:")]


@pytest.mark.parametrize(("command", "expected"), CASES, ids=[c[0].replace("{d}/", "") for c in CASES])
def test_bad_input_is_one_error_line_and_exit_code_2(bad, command, expected):
    if command.startswith(ROSBAGS_COMMANDS) and not HAS_ROSBAGS:
        pytest.skip("needs rosbags (igv[ros])")
    before = snapshot(bad)
    result = CliRunner(env={"COLUMNS": "200"}).invoke(app, command.format(d=bad).split())
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "Aborted" not in result.output, result.output
    (line,) = error_lines(result.stderr)  # exactly one error line, on stderr
    for part in expected:
        assert part in line, (part, line)
    assert snapshot(bad) == before  # nothing written, created or changed


def test_every_command_has_a_bad_input_case():
    """The table covers every command of ``igv`` (a new command needs its bad-input cases)."""
    import typer.main

    def leaves(group, prefix=""):
        for name, cmd in group.commands.items():
            if hasattr(cmd, "commands"):
                yield from leaves(cmd, f"{prefix}{name} ")
            else:
                yield f"{prefix}{name}"

    untested = {"sim calibrate", "sim make-sample", "ros sim-bridge"}  # developer tools, a ROS master
    covered = {c for c in leaves(typer.main.get_command(app)) if any(k.startswith(c + " ") for k, _ in CASES)}
    assert set(leaves(typer.main.get_command(app))) - covered == untested


def test_bad_input_shows_the_traceback_with_igv_debug(bad):
    """IGV_DEBUG=1 keeps the exception (and its traceback) for a developer."""
    result = CliRunner(env={"IGV_DEBUG": "1"}).invoke(
        app, ["sim", "episodes", "--houses", str(bad / "no_walls.jsonl"), "--out", str(bad / "new.json")]
    )
    assert result.exit_code != 0 and isinstance(result.exception, ValueError)


def _igv(args: list[str], cwd: Path, prelude: str = "") -> subprocess.CompletedProcess:
    """``igv ARGS`` in a fresh interpreter, as a user's terminal runs it (``prelude`` runs first)."""
    code = f"{prelude}\nimport sys\nsys.argv = ['igv', *{args!r}]\nfrom igv.cli import main\nmain()\n"
    env = {k: v for k, v in os.environ.items() if k != "IGV_DEBUG"} | {"COLUMNS": "200"}
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize(
    "args",
    [
        ["sim", "episodes", "--houses", "truncated.jsonl.gz", "--out", "new.json"],
        ["bench", "--houses", "truncated.jsonl.gz", "--methods", "random", "--out", NEW],
        ["search", "--houses", "corrupt.jsonl.gz", "--out", NEW],
    ],
    ids=["sim-episodes", "bench", "search"],
)
def test_truncated_and_corrupt_gzip_reach_the_terminal_without_a_traceback(bad, args):
    before = snapshot(bad)
    run = _igv(args, bad)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr + run.stdout and "Aborted" not in run.stderr, run.stderr
    (line,) = error_lines(run.stderr)
    assert args[args.index("--houses") + 1] in line and "gzip" in line
    assert snapshot(bad) == before


BLOCK_MODELS = """
import importlib.abc
class _NoModels(importlib.abc.MetaPathFinder):  # as if installed without the models extra
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in ("torch", "sentence_transformers"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
import sys
sys.meta_path.insert(0, _NoModels())
"""


def test_demo_without_the_models_extra_prints_the_install_hint(tmp_path):
    run = _igv(["demo", "--out", str(tmp_path / "demo")], tmp_path, prelude=BLOCK_MODELS)
    assert run.returncode == 3, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    (line,) = error_lines(run.stderr)
    assert "pip install 'igv[models]'" in line and "torch" in line
    assert not (tmp_path / "demo").exists()  # refused before any work
