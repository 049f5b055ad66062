"""The benchmark runner: every (episode, method) pair through the same agent loop, resumable.

Layout of an output folder DIR:

* ``config.json``   the effective configuration (``BenchConfig``); a rerun must match its experiment fields
* ``episodes.json`` the episodes (generated from ``--count`` or copied from ``--episodes``)
* ``priors/``       one prior scene graph per house (the exploration at T), built once, shared by all pairs
* ``embeddings/``   per-worker text-embedding caches (captions and prompts repeat across episodes)
* ``results.jsonl`` one line per finished pair, appended as it finishes; a rerun skips the pairs in it

Execution: ``workers <= 1`` runs the pairs in this process; ``workers = K > 1`` in a spawn-based process
pool of K workers; ``ray_address`` (``"auto"`` or ``host:port``) sends the same pair tasks to a Ray
cluster. A pair that raises is recorded with ``status = "error"`` and its traceback; a worker process
that dies is recorded the same way for the pairs it held (after one retry), and the run goes on.
"""

from __future__ import annotations

import json
import math
import os
import socket
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from igv.bench.methods import get_method
from igv.planning.agent import AgentConfig

RESULTS_FILE = "results.jsonl"
CONFIG_FILE = "config.json"
EPISODES_FILE = "episodes.json"
# Fields that change what a pair computes: a rerun into the same folder must agree on them.
EXPERIMENT_FIELDS = ("houses", "max_steps", "prior_seed", "prior_tour_steps", "agent")


class BenchError(ValueError):
    """A benchmark that cannot run as asked (the message says why and what to do)."""


class BenchConfig(BaseModel):
    """The effective benchmark configuration, saved as DIR/config.json."""

    model_config = ConfigDict(extra="forbid")

    houses: str = Field(
        "bundled",
        description="ProcTHOR houses (.jsonl[.gz]), Gibson semantic maps (.npz), or 'bundled' (sample)",
    )
    dataset: str = Field("auto", description="'auto' (from the houses file), 'procthor' or 'gibson'")
    episodes_file: str | None = None
    count: list[int] = Field(default_factory=lambda: [10], description="episodes per relocation level")
    relocation: list[float] = Field(default_factory=lambda: [1.0])
    episode_seed: int = 0
    max_houses: int | None = Field(None, ge=1, description="generate episodes on the first N houses only")
    methods: list[str] = Field(default_factory=lambda: ["igv-rrt"])
    workers: int = Field(1, ge=0)
    ray_address: str | None = None
    max_steps: int = Field(500, ge=1)
    prior_seed: int = 0
    prior_tour_steps: int = Field(1500, ge=1)
    torch_threads: int = Field(1, ge=0, description="per worker; 0 = torch default (oversubscribes 2 cores)")
    agent: AgentConfig = Field(default_factory=AgentConfig)

    def houses_path(self) -> str | None:
        return None if self.houses == "bundled" else self.houses

    def dataset_name(self) -> str:
        """The dataset of the houses file (``bench.datasets.detect_dataset``)."""
        from igv.bench.datasets import detect_dataset

        return detect_dataset(self.houses_path(), self.dataset)

    def experiment(self) -> dict[str, Any]:
        data = self.model_dump(mode="json")
        return {k: data[k] for k in EXPERIMENT_FIELDS}

    def episode_spec(self) -> dict[str, Any]:
        return {
            "houses": self.houses,
            "episodes_file": self.episodes_file,
            "count": self.count,
            "relocation": self.relocation,
            "episode_seed": self.episode_seed,
            "max_houses": self.max_houses,
        }


@dataclass(frozen=True)
class PairTask:
    """One (episode, method) pair; plain data so that it pickles for the pool and for Ray."""

    key: str
    episode: dict[str, Any]
    method: str
    houses: str | None
    prior_path: str
    max_steps: int
    agent: dict[str, Any]
    seed: int
    embed_cache: str | None
    dataset: str = "procthor"


def pair_key(episode: dict[str, Any], method: str) -> str:
    """Unique across relocation levels (episode ids repeat across levels: same house, seed, index)."""
    return f"r{float(episode['relocation_level']):g}/{episode['episode_id']}/{method}"


def prior_path(out: Path, house: str, seed: int, tour_steps: int) -> Path:
    return out / "priors" / f"{house}_seed{seed}_tour{tour_steps}.json"


# ---------------------------------------------------------------------------------------------------
# Results file
# ---------------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------------
# Worker side
# ---------------------------------------------------------------------------------------------------
_STATE: dict[str, Any] = {"embedder": None, "worlds": {}, "slot": "main"}


def init_worker(torch_threads: int = 1, slots=None) -> None:
    """Per-process setup: torch threads (on a small shared machine one thread per worker is ~10x faster
    than the default pool of threads fighting for the cores) and this worker's embedding-cache slot."""
    if torch_threads > 0:
        os.environ.setdefault("OMP_NUM_THREADS", str(torch_threads))
        import torch

        torch.set_num_threads(torch_threads)
    if slots is not None:
        _STATE["slot"] = f"slot{slots.get()}"


def init_pool_worker(torch_threads: int = 1, slots=None) -> None:
    """``init_worker`` for a pool process that also dies with the driver: a driver killed without the
    chance to shut its pool down (``kill``, OOM) would otherwise leave workers computing for nobody."""
    exit_with_parent()
    init_worker(torch_threads, slots)


def exit_with_parent() -> None:
    """Linux: ask the kernel to SIGTERM this process when its parent dies (prctl PR_SET_PDEATHSIG)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM))


def _embedder(cache_root: str | None):
    if _STATE["embedder"] is None:
        from igv.knowledge.embeddings import MiniLMEmbedder

        cache = None if cache_root is None else Path(cache_root) / _STATE["slot"]
        _STATE["embedder"] = MiniLMEmbedder(cache_dir=cache)
    return _STATE["embedder"]


def _world(houses: str | None, name: str, dataset: str = "procthor"):
    """The house at T by name, cached per worker (a few: pairs arrive grouped by episode)."""
    from igv.bench.datasets import load_world

    worlds: dict = _STATE["worlds"]
    key = (dataset, houses, name)
    if key not in worlds:
        if len(worlds) >= 4:
            worlds.pop(next(iter(worlds)))
        worlds[key] = load_world(dataset, houses, name)
    return worlds[key]


class NoDetections:
    """The detector of a method that does not search by sight (the oracle knows where the target is and
    STOPs by the success predicate): every frame yields no detection, so the shared goal logic stays idle."""

    def detect(self, obs, target: str) -> list:
        return []


def build_prior_task(
    houses: str | None,
    house: str,
    path: str,
    seed: int,
    tour_steps: int,
    dataset: str = "procthor",
    embed_cache: str | None = None,
) -> dict[str, Any]:
    """Builds and saves the prior scene graph of one house (the exploration at time T). Houses without
    room labels (Gibson) get rooms segmented from the tour's map, named by the embedder."""
    from igv.bench.datasets import prior_config
    from igv.scene_graph.prior import build_prior

    start = time.perf_counter()
    target = Path(path)
    error = None
    if not target.exists():
        try:
            world = _world(houses, house, dataset)
            config = prior_config(dataset, seed, tour_steps)
            embedder = _embedder(embed_cache) if config.rooms == "segmented" else None
            graph, _ = build_prior(world, config, embedder=embedder)
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{target.stem}.{os.getpid()}.json")
            graph.save(tmp)
            os.replace(tmp, target)  # atomic: a killed build never leaves a half-written prior
        except Exception:  # noqa: BLE001 - the house's pairs then fail with this traceback
            error = traceback.format_exc()
            target.parent.mkdir(parents=True, exist_ok=True)
            _prior_error_path(target).write_text(error, encoding="utf-8")
    return {"house": house, "path": path, "seconds": round(time.perf_counter() - start, 3), "error": error}


def _prior_error_path(prior: Path) -> Path:
    return prior.with_suffix(".error.txt")


def _load_prior(path: str):
    from igv.scene_graph.graph import SceneGraph

    prior = Path(path)
    if not prior.exists() and _prior_error_path(prior).exists():
        raise RuntimeError(
            f"the prior of this house failed to build:\n{_prior_error_path(prior).read_text()}"
        )
    return SceneGraph.load(prior)


def run_pair(task: PairTask, keep_trajectory: bool = False) -> dict[str, Any]:
    """Runs one pair and returns its record; never raises for a failure inside the pair.

    ``keep_trajectory``: leave the (steps, 3) poses in ``metrics["trajectory"]`` (``igv compare``); the
    benchmark drops them, ~10 kB per pair."""
    start = time.perf_counter()
    record = {**_record_header(task), "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        record.update(_run_pair_body(task, start, keep_trajectory))
        record["status"] = "ok"
        record["error"] = None
    except Exception:  # noqa: BLE001 - a crash in one pair must not stop the benchmark
        record.update(status="error", success=False, spl=0.0, soft_spl=0.0, failure_cause="error")
        record["error"] = traceback.format_exc()
        record.setdefault("timing", {"total_s": round(time.perf_counter() - start, 3)})
    try:  # once per pair, not per caption: see TextEmbedder
        if _STATE["embedder"] is not None:
            _STATE["embedder"].flush()
    except OSError as exc:  # a full disk loses cache rows, never the pair
        record["cache_warning"] = f"embedding cache not written: {exc}"
    record["finished_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return record


def _run_pair_body(task: PairTask, start: float, keep_trajectory: bool = False) -> dict[str, Any]:
    import numpy as np

    from igv.planning.search import SearchSetup, build_agent, run_episode
    from igv.sim.episodes import Episode, apply_relocations
    from igv.sim.observation import CameraConfig

    method = get_method(task.method)
    episode = Episode.from_dict(task.episode, where=task.key)
    world_T = _world(task.houses, episode.house, task.dataset)
    world_t = apply_relocations(world_T, episode.relocations)
    setup = SearchSetup(world_T, world_t, episode, CameraConfig())
    graph = _load_prior(task.prior_path)
    config = AgentConfig.model_validate(task.agent)
    from igv.bench.methods import MethodContext

    ctx = MethodContext(
        seed=task.seed,
        lookahead=config.lookahead,
        world_t=world_t,
        category=episode.object_category,
        eye_height=setup.camera.mount_height,
    )
    agent = build_agent(setup, graph, config, embedder=_embedder(task.embed_cache), policy=method.build(ctx))
    if not method.uses_detector:
        agent.detector = NoDetections()
    setup_s = time.perf_counter() - start
    metrics = run_episode(setup, agent, max_steps=task.max_steps)
    if not keep_trajectory:
        metrics.pop("trajectory", None)
    timings = agent.trace.timings
    stages = {
        name: round(float(sum(getattr(t, f"{name}_ms") for t in timings)) / 1e3, 3)
        for name in ("perception", "mapping", "planning", "control")
    }
    episode_s = float(metrics.get("wall_s", 0.0))
    return {
        "success": bool(metrics["success"]),
        "spl": float(metrics["spl"]),
        "soft_spl": float(metrics["soft_spl"]),
        "path_length": float(metrics["path_length"]),
        "shortest_path": float(metrics["shortest_path"]),
        "steps": int(metrics["steps"]),
        "failure_cause": str(metrics["failure_cause"]),
        "metrics": metrics,
        "timing": {
            "setup_s": round(setup_s, 3),
            "episode_s": round(episode_s, 3),
            "stages_s": stages,
            "env_s": round(max(0.0, episode_s - sum(stages.values())), 3),
            "ms_per_step": round(1e3 * episode_s / max(1, int(metrics["steps"])), 2),
            "total_s": round(time.perf_counter() - start, 3),
        },
        "mode_counts": {
            m: int(c) for m, c in zip(*np.unique(agent.trace.modes, return_counts=True), strict=True)
        },
    }


# ---------------------------------------------------------------------------------------------------
# Driver side
# ---------------------------------------------------------------------------------------------------
def prepare(config: BenchConfig, out: Path) -> list[dict[str, Any]]:
    """Checks/creates DIR, saves the config, and returns the episodes (generated once, then reused)."""
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / CONFIG_FILE
    if cfg_path.exists():
        previous = json.loads(cfg_path.read_text(encoding="utf-8"))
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


def _code_version(package_file: Path | None = None) -> dict[str, Any]:
    """The git commit of the code that ran, and whether tracked files had local changes.

    From a source checkout (an editable install) git is asked; an installed package reads the
    ``build_info.json`` its build wrote next to ``igv._core`` (cmake/IgvBuildInfo.cmake). Unknown: None.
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


def _episodes(config: BenchConfig, out: Path) -> list[dict[str, Any]]:
    from igv.sim.episodes import generate_episodes, load_episodes, save_episodes

    stored = out / EPISODES_FILE
    if stored.exists():
        return [e.to_dict() for e in load_episodes(stored)]
    if config.episodes_file is not None:
        episodes = load_episodes(config.episodes_file)
    else:
        episodes = _generate(config, generate_episodes)
    keys = [pair_key(e.to_dict(), "") for e in episodes]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise BenchError(f"duplicate episode (relocation, id) {dup!r} in the episodes")
    save_episodes(episodes, stored, houses=config.houses)
    return [e.to_dict() for e in episodes]


def _generate(config: BenchConfig, generate_episodes) -> list:
    from igv.bench.datasets import episode_options, generation_worlds

    if len(config.count) not in (1, len(config.relocation)):
        raise BenchError(
            f"--count has {len(config.count)} values for {len(config.relocation)} relocation levels"
        )
    counts = config.count * len(config.relocation) if len(config.count) == 1 else config.count
    dataset = config.dataset_name()
    worlds = generation_worlds(dataset, config.houses_path(), max(counts), config.max_houses)
    if not worlds:
        raise BenchError(f"{config.houses}: no house with a target category to search for")
    options = episode_options(dataset)
    episodes = []
    for level, count in zip(config.relocation, counts, strict=True):
        episodes += generate_episodes(worlds, count, level, config.episode_seed, **options.kwargs())
    return episodes


def make_tasks(config: BenchConfig, out: Path, episodes: list[dict[str, Any]]) -> list[PairTask]:
    """All pairs, grouped by episode (so running SRs compare methods on the same episodes)."""
    tasks = []
    dataset = config.dataset_name()
    for ep in episodes:
        for method in config.methods:
            tasks.append(
                PairTask(
                    key=pair_key(ep, method),
                    episode=ep,
                    method=method,
                    houses=config.houses_path(),
                    prior_path=str(prior_path(out, ep["house"], config.prior_seed, config.prior_tour_steps)),
                    max_steps=config.max_steps,
                    agent=config.agent.model_dump(mode="json"),
                    seed=int(ep.get("seed", 0)),
                    embed_cache=str(out / "embeddings") if config.ray_address is None else None,
                    dataset=dataset,
                )
            )
    return tasks


class Progress:
    """Progress bar: pairs done, ETA, and the running success rate of each method."""

    def __init__(self, total: int, done: list[dict[str, Any]], methods: list[str], enabled: bool) -> None:
        from tqdm import tqdm

        self.methods = methods
        self.tally = {m: [0, 0] for m in methods}
        for r in done:
            self._count(r)
        self.bar = tqdm(
            total=total, initial=len(done), desc="bench", unit="pair", disable=not enabled, dynamic_ncols=True
        )
        self._show()

    def _count(self, record: dict[str, Any]) -> None:
        if record.get("method") in self.tally:
            self.tally[record["method"]][0] += int(bool(record.get("success")))
            self.tally[record["method"]][1] += 1

    def _show(self) -> None:
        parts = [f"{m} {s / n:.2f}" for m, (s, n) in self.tally.items() if n]
        self.bar.set_postfix_str("SR " + ", ".join(parts) if parts else "")

    def update(self, record: dict[str, Any]) -> None:
        self._count(record)
        self.bar.update(1)
        self._show()

    def close(self) -> None:
        self.bar.close()


def run_bench(
    config: BenchConfig, out: str | Path, progress: bool = True, retry_errors: bool = False
) -> dict[str, Any]:
    """Runs every pending pair of the benchmark in ``out``; returns counts and wall time.

    ``retry_errors``: pairs recorded as errors run again (their new record supersedes the old one)."""
    for m in config.methods:
        get_method(m)
    out = Path(out)
    start = time.perf_counter()
    episodes = prepare(config, out)
    tasks = make_tasks(config, out, episodes)
    done = load_results(out, repair=True)
    if retry_errors:
        done = latest_records(done)
        done = [r for r in done if r.get("status") == "ok"]
    finished = {r["key"] for r in done}
    pending = [t for t in tasks if t.key not in finished]
    relevant = [r for r in done if r["key"] in {t.key for t in tasks}]
    bar = Progress(len(tasks), relevant, config.methods, progress)

    def on_result(record: dict[str, Any]) -> None:
        append_result(out, record)
        bar.update(record)

    def on_prior(result: dict[str, Any]) -> None:
        (out / "priors").mkdir(parents=True, exist_ok=True)
        with open(out / "priors" / "builds.jsonl", "a", encoding="utf-8") as f:
            f.write(json.dumps(result, sort_keys=True) + "\n")

    try:
        priors = _missing_priors(config, out, pending)
        if config.ray_address is not None:
            _run_ray(config, priors, pending, on_result, on_prior)
        elif config.workers > 1:
            _run_pool(config, priors, pending, on_result, on_prior)
        else:
            init_worker(config.torch_threads)
            for args in priors:
                on_prior(build_prior_task(*args))
            for task in pending:
                on_result(run_pair(task))
    finally:
        bar.close()
    return {
        "pairs": len(tasks),
        "skipped": len(tasks) - len(pending),
        "ran": len(pending),
        "wall_s": round(time.perf_counter() - start, 3),
    }


def _missing_priors(config: BenchConfig, out: Path, pending: Iterable[PairTask]) -> list[tuple]:
    houses = dict.fromkeys(t.episode["house"] for t in pending)
    needed = []
    dataset = config.dataset_name()
    cache = str(out / "embeddings") if config.ray_address is None else None
    for house in houses:
        path = prior_path(out, house, config.prior_seed, config.prior_tour_steps)
        if not path.exists():
            needed.append(
                (
                    config.houses_path(),
                    house,
                    str(path),
                    config.prior_seed,
                    config.prior_tour_steps,
                    dataset,
                    cache,
                )
            )
    return needed


def _record_header(task: PairTask) -> dict[str, Any]:
    """The fields that identify a pair in results.jsonl."""
    return {
        "key": task.key,
        "episode_id": task.episode["episode_id"],
        "house": task.episode["house"],
        "relocation": float(task.episode["relocation_level"]),
        "category": task.episode["object_category"],
        "geodesic_distance": float(task.episode.get("info", {}).get("geodesic_distance", math.nan)),
        "method": task.method,
        "seed": task.seed,
    }


def _failed_record(task: PairTask, message: str) -> dict[str, Any]:
    return {
        **_record_header(task),
        "status": "error",
        "success": False,
        "spl": 0.0,
        "soft_spl": 0.0,
        "failure_cause": "error",
        "error": message,
        "timing": {},
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def _run_pool(
    config: BenchConfig,
    priors: list[tuple],
    pending: list[PairTask],
    on_result: Callable[[dict], None],
    on_prior: Callable[[dict], None],
) -> None:
    """Spawn-based pool (no fork after torch/OpenMP threads exist). A worker that dies breaks the pool:
    the pool is rebuilt and its in-flight pairs are retried once, then recorded as errors."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")
    attempts: dict[str, int] = {}
    queue = list(pending)
    prior_jobs = list(priors)
    while queue or prior_jobs:
        slots = ctx.Queue()
        for k in range(config.workers):
            slots.put(k)
        with ProcessPoolExecutor(
            config.workers,
            mp_context=ctx,
            initializer=init_pool_worker,
            initargs=(config.torch_threads, slots),
        ) as pool:
            try:
                jobs, prior_jobs = prior_jobs, []  # a prior build never raises; a dead worker is not retried
                for fut in [pool.submit(build_prior_task, *args) for args in jobs]:
                    on_prior(fut.result())
                futures = {pool.submit(run_pair, t): t for t in queue}
                remaining = set(futures)
                while remaining:
                    finished, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        task = futures[fut]
                        on_result(fut.result())
                        queue.remove(task)
            except BrokenProcessPool:
                for task in list(queue):
                    attempts[task.key] = attempts.get(task.key, 0) + 1
                    if attempts[task.key] >= 2:
                        on_result(_failed_record(task, "worker process died (twice) while running this pair"))
                        queue.remove(task)


def _run_ray(
    config: BenchConfig,
    priors: list[tuple],
    pending: list[PairTask],
    on_result: Callable[[dict], None],
    on_prior: Callable[[dict], None],
) -> None:
    """The same tasks as Ray tasks (one CPU each) on the cluster at ``ray_address``."""
    try:
        import ray
    except ImportError as exc:
        raise BenchError("--ray-address needs ray: pip install 'igv[ray]'") from exc
    if not ray.is_initialized():
        ray.init(address=config.ray_address, log_to_driver=False)

    @ray.remote(num_cpus=1)
    def remote_prior(args: tuple) -> dict[str, Any]:
        init_worker(config.torch_threads)
        return build_prior_task(*args)

    @ray.remote(num_cpus=1, max_retries=1)
    def remote_pair(task: PairTask) -> dict[str, Any]:
        init_worker(config.torch_threads)
        return run_pair(task)

    for result in ray.get([remote_prior.remote(args) for args in priors]):
        on_prior(result)
    refs = {remote_pair.remote(t): t for t in pending}
    waiting = list(refs)
    while waiting:
        ready, waiting = ray.wait(waiting, num_returns=1)
        task = refs[ready[0]]
        try:
            record = ray.get(ready[0])
        except Exception as exc:  # noqa: BLE001 - a lost worker or node is a failed pair, not a failed run
            record = _failed_record(task, f"ray task failed: {type(exc).__name__}: {exc}")
        on_result(record)
