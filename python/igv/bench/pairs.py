"""Running one task: a house's prior scene graph, or one (episode, method) pair into its record.

Neither raises for a failure inside the task: a prior that fails to build leaves its traceback next to
where the prior would be (the house's pairs then fail with it), a pair that fails is recorded with
``status = "error"`` and its traceback, and the benchmark goes on.
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from igv.bench.methods import MethodContext, get_method
from igv.bench.tasks import PairTask
from igv.bench.worker import flush_embedder, get_embedder, get_world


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
    from igv.runs.prior import build_prior

    start = time.perf_counter()
    target = Path(path)
    error = None
    if not target.exists():
        try:
            world = get_world(houses, house, dataset)
            config = prior_config(dataset, seed, tour_steps)
            embedder = get_embedder(embed_cache) if config.rooms == "segmented" else None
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
        flush_embedder()
    except OSError as exc:  # a full disk loses cache rows, never the pair
        record["cache_warning"] = f"embedding cache not written: {exc}"
    record["finished_at"] = _now()
    return record


def _run_pair_body(task: PairTask, start: float, keep_trajectory: bool = False) -> dict[str, Any]:
    body, _ = run_search_body(task, _load_prior(task.prior_path), start, keep_trajectory)
    return body


def run_search_body(
    task: PairTask,
    graph,
    start: float,
    keep_trajectory: bool = False,
    on_step=None,
    updates_prior: bool = False,
) -> tuple[dict[str, Any], Any]:
    """One search of ``task``'s episode with the prior ``graph``: the record's outcome fields and the
    agent after the search (a sequence reads its evidence; ``igv.bench.sequence``). ``on_step`` goes to
    ``run_episode``; ``updates_prior``: the search's evidence will update the graph (the agent surveys the
    anchor vocabulary, ``perception.survey``). Raises on a failure inside the search (``run_pair``
    records it)."""
    cpu_origin = time.process_time()  # the worker runs many pairs: start-up is this search's own
    import numpy as np

    from igv.config import RunConfig
    from igv.core.observation import CameraConfig
    from igv.runs.episode import SearchSetup, build_agent, run_episode
    from igv.sim.episodes import Episode, apply_relocations

    method = get_method(task.method)
    episode = Episode.from_dict(task.episode, where=task.key)
    world_T = get_world(task.houses, episode.house, task.dataset)
    world_t = apply_relocations(world_T, episode.relocations)
    setup = SearchSetup(world_T, world_t, episode, CameraConfig())
    config = RunConfig.model_validate(task.run)
    ctx = MethodContext(
        seed=task.seed,
        lookahead=config.agent.lookahead,
        planner=config.planner,
        world_t=world_t,
        category=episode.object_category,
        eye_height=setup.camera.mount_height,
    )
    agent = build_agent(
        setup,
        graph,
        config,
        embedder=get_embedder(task.embed_cache, config.perception.embedder),
        policy=method.build(ctx),
        updates_prior=updates_prior,
    )
    if not method.uses_detector:
        agent.detector = NoDetections()
    setup_s = time.perf_counter() - start
    metrics = run_episode(setup, agent, max_steps=task.max_steps, on_step=on_step, cpu_origin=cpu_origin)
    if not keep_trajectory:
        metrics.pop("trajectory", None)
    timings = agent.trace.timings
    stages = {
        name: round(float(sum(getattr(t, f"{name}_ms") for t in timings)) / 1e3, 3)
        for name in ("perception", "mapping", "planning", "control", "survey")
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
        "planner": _changed_planner_settings(agent),
    }, agent


def _changed_planner_settings(agent) -> dict[str, Any] | None:
    """The native planner's settings that differ from the defaults (read back from C++; the seed is
    the pair's); None for a baseline without the IGV-RRT planner."""
    from igv.runs.episode import native_planner_settings

    settings = native_planner_settings(agent)
    if settings is None:
        return None
    from igv.planning.planner_config import PlannerConfig

    defaults = PlannerConfig().model_dump(mode="json")
    return {k: v for k, v in settings.items() if v != defaults[k]}


def failed_record(task: PairTask, message: str) -> dict[str, Any]:
    """The record of a pair that could not run to its end (its worker died, its Ray task was lost)."""
    return {
        **_record_header(task),
        "status": "error",
        "success": False,
        "spl": 0.0,
        "soft_spl": 0.0,
        "failure_cause": "error",
        "error": message,
        "timing": {},
        "finished_at": _now(),
    }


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


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")
