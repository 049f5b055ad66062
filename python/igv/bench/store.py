"""A benchmark's output folder: its config and episodes, the results file, and the code's provenance.

Layout of an output folder DIR:

* ``config.json``   the effective configuration (``BenchConfig``); a rerun must match its experiment fields
* ``episodes.json`` the episodes (generated from ``--count`` or copied from ``--episodes``)
* ``priors/``       one prior scene graph per house (the exploration at T), built once, shared by all pairs;
  ``priors/builds.jsonl`` logs each build
* ``embeddings/``   per-worker text-embedding caches (captions and prompts repeat across episodes)
* ``results.jsonl`` one line per finished pair, appended as it finishes; a rerun skips the pairs in it
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from igv.bench.methods import get_method
from igv.bench.tasks import EXPERIMENT_FIELDS, BenchConfig, BenchError, make_episodes

RESULTS_FILE = "results.jsonl"
CONFIG_FILE = "config.json"
EPISODES_FILE = "episodes.json"
PRIOR_BUILDS_FILE = "priors/builds.jsonl"


def load_run(out: str | Path) -> tuple[BenchConfig, list[dict[str, Any]]]:
    """The config and episodes of an existing benchmark folder (for tools that rerun its pairs)."""
    from igv.sim.episodes import load_episodes

    out = Path(out)
    for name in (CONFIG_FILE, EPISODES_FILE):
        if not (out / name).exists():
            raise FileNotFoundError(f"{out / name} does not exist (is {out} a folder written by igv bench?)")
    config = BenchConfig.model_validate(json.loads((out / CONFIG_FILE).read_text(encoding="utf-8"))["config"])
    return config, [e.to_dict() for e in load_episodes(out / EPISODES_FILE)]


def load_results(out: str | Path, repair: bool = False) -> list[dict[str, Any]]:
    """Records of DIR/results.jsonl. A run killed mid-write leaves a partial last line: it is ignored,
    and with ``repair`` cut off so that the next append starts on a fresh line."""
    path = Path(out) / RESULTS_FILE
    if not path.exists():
        return []
    data = path.read_bytes()
    records: list[dict[str, Any]] = []
    good_end = 0
    offset = 0
    for line in data.splitlines(keepends=True):
        offset += len(line)
        if not line.endswith(b"\n"):
            break  # partial last line
        text = line.strip()
        if text:
            try:
                records.append(json.loads(text))
            except json.JSONDecodeError as exc:
                raise BenchError(f"{path}: line {len(records) + 1} is not JSON ({exc.msg})") from exc
        good_end = offset
    if repair and good_end < len(data):
        with open(path, "r+b") as f:
            f.truncate(good_end)
    return records


def latest_records(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per pair key: the last one written (a retried error is superseded)."""
    return list({r["key"]: r for r in records}.values())


def append_result(out: Path, record: dict[str, Any]) -> None:
    with open(out / RESULTS_FILE, "a", encoding="utf-8") as f:
        f.write(json.dumps(record, sort_keys=True) + "\n")
        f.flush()


def append_prior_build(out: Path, result: dict[str, Any]) -> None:
    """Logs one prior build (``pairs.build_prior_task``'s result: house, seconds, error)."""
    (out / "priors").mkdir(parents=True, exist_ok=True)
    with open(out / PRIOR_BUILDS_FILE, "a", encoding="utf-8") as f:
        f.write(json.dumps(result, sort_keys=True) + "\n")


def prepare(config: BenchConfig, out: Path) -> list[dict[str, Any]]:
    """Checks/creates DIR, saves the config, and returns the episodes (generated once, then reused)."""
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / CONFIG_FILE
    if cfg_path.exists():
        _check_resumable(config, out, json.loads(cfg_path.read_text(encoding="utf-8")))
    episodes = _episodes(config, out)
    cfg_path.write_text(
        json.dumps(
            {
                "config": config.model_dump(mode="json"),
                "methods": {m: get_method(m).description for m in config.methods},
                "planner_overrides": {m: get_method(m).planner_overrides for m in config.methods},
                "episodes": len(episodes),
                "code": _code_version(),
                "written_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            },
            indent=2,
        ),
        encoding="utf-8",
    )
    return episodes


def _check_resumable(config: BenchConfig, out: Path, previous: dict[str, Any]) -> None:
    """BenchError when DIR holds a run that this config cannot continue."""
    old = BenchConfig.model_validate(previous["config"])
    if old.experiment() != config.experiment():
        diff = [k for k in EXPERIMENT_FIELDS if old.experiment()[k] != config.experiment()[k]]
        raise BenchError(
            f"{out} holds a run with other settings ({', '.join(diff)} differ); "
            "use another --out or the same settings to resume"
        )
    if old.episode_spec() != config.episode_spec() and (out / EPISODES_FILE).exists():
        raise BenchError(
            f"{out} holds episodes made from {old.episode_spec()}, this run asks for "
            f"{config.episode_spec()}; use another --out"
        )


def _episodes(config: BenchConfig, out: Path) -> list[dict[str, Any]]:
    """The folder's episodes: those it stores, or the config's, stored now for every later rerun."""
    from igv.sim.episodes import load_episodes, save_episodes

    stored = out / EPISODES_FILE
    if stored.exists():
        return [e.to_dict() for e in load_episodes(stored)]
    episodes = make_episodes(config)
    save_episodes(episodes, stored, houses=config.houses)
    return [e.to_dict() for e in episodes]


def _code_version(package_file: Path | None = None) -> dict[str, Any]:
    """The git commit of the code that ran, and whether tracked files had local changes.

    From a source checkout (an editable install) git is asked; an installed package reads the
    ``build_info.json`` its build wrote next to ``igv._core`` (cmake/IgvBuildInfo.cmake). Unknown: None.
    ``package_file``: a file of ``igv/bench`` (default: this one).
    """
    here = (package_file or Path(__file__)).resolve()
    package = here.parents[1]  # .../igv
    root = package.parents[1]  # the checkout, when the package is python/igv inside one
    if package.parent.name == "python" and (root / ".git").exists():
        return _git_version(root)
    info = package / "build_info.json"
    if info.exists():
        try:
            data = json.loads(info.read_text(encoding="utf-8"))
            return {"commit": data.get("commit"), "dirty": data.get("dirty")}
        except (OSError, ValueError):
            pass
    return {"commit": None, "dirty": None}


def _git_version(root: Path) -> dict[str, Any]:
    import subprocess

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(status.strip())}
