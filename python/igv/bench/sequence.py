"""The multi-day protocol (``igv bench --sequence K``): per house, a seeded sequence of K searches in one
home that keeps changing, so that a method which learns from its own searches can be measured.

The sequence (issue 16, item 3). World 0 is the house as loaded: the snapshot of time T, the prior scene
graph is built on it once (``pairs.build_prior_task``, as for pairs). Before search i (1..K) a day of
change happens *in the world of search i-1*: every movable instance of the house's target categories
moves, independently, with probability ``level`` (and distractors move as the change model calibrates
them; ``sim.change.relocate_house``)::

    world_i = relocate_house(world_{i-1}, categories, level, seed_i)      (world_0 = T)

so the changes accumulate: world_i differs from T by the union of the moves of searches 1..i (an object
moved twice is where its last move put it). Each stored episode is self-contained: its ``relocations``
are the moves from T to world_i (``apply_relocations(T, relocations) == world_i``; each object's
``from_*`` is its place at T, ``to_*`` its last place), ``info.step_relocations`` the moves drawn for
this search alone. The targets differ along a sequence while the house has categories left (then they
repeat, never twice in a row when it has two or more); the start is a navigable cell from which a target
at t is reachable at >= ``MIN_GEODESIC``, drawn like ``generate_episodes`` does.

The episodes are drawn once, stored in ``episodes.json`` (``info.sequence_id``, ``info.sequence_index``)
and are the same for every method. Where search i > 1 starts:

* ``seeded`` (default): at the episode's seeded start, so that the methods stay paired at every index;
* ``last``: where the same method's search i-1 ended (what a robot that lives in the house does); when
  that pose cannot start search i (not navigable, or closer than ``MIN_GEODESIC`` to the target, where
  SPL says nothing) the seeded start is used and the record says why (``start.note``).

Methods: any registered one; ``all`` = ``igv-rrt`` (static prior of T at every index),
``igv-rrt-updated`` (before search i its prior is the graph updated with the evidence of its own searches
1..i-1: ``scene_graph.update.update_graph``; during each search it surveys the prior's anchor vocabulary,
``perception.survey``, so its evidence covers the categories of later targets too), ``vlfm`` (no prior)
and ``oracle``. The survey never changes a search: at index 1, where both have the prior of T, igv-rrt and
igv-rrt-updated walk the same path (records carry ``trajectory_digest``).

Units of work. One sequence of one method is one task (its searches depend on each other: start pose,
updated prior) and runs in the usual executors (``bench.executors``: in this process, a spawned pool, or
Ray). Its result comes back whole: one record per search (``key`` = the pair key of the search's
episode, plus ``sequence_id``, ``sequence_index``, ``sequence_key``) and, for an updating method, the graph
after each search, written by the driver to ``OUT/graphs/<sequence_id>/<i>.json`` (``0.json`` = the prior
of T; ``i.json`` = the graph after the evidence of searches 1..i, the prior of search i + 1). Graphs are
written before the records, and all records of a sequence in one write.

Resume: a sequence counts as finished when all its K search records are in ``results.jsonl``; any other
(not started, or in flight when the run was stopped, or with an error record under ``--retry-errors``)
runs again from its first search, and whatever records it left are removed from ``results.jsonl`` first
(``drop_records``), so a resumed folder holds each search once. Resuming *inside* a sequence is not done:
it would need the robot's end pose and the agent's graph at the interrupted index, and a sequence is a few
minutes of work.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import sys
import time
import traceback
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from igv.bench.methods import UPDATED_METHOD, get_method
from igv.bench.tasks import BenchConfig, BenchError, PairTask, pair_key, prior_path

START_MODES = ("seeded", "last")


# ---------------------------------------------------------------------------------------------------
# Drawing the sequences
# ---------------------------------------------------------------------------------------------------
def sequence_id(house: str, level: float, seed: int, slot: int) -> str:
    """Unique across relocation levels and slots (the graphs folder is named by it)."""
    return f"{house}-r{float(level):g}-{seed}-q{slot}"


def generate_sequences(
    worlds: list,
    count: int,
    length: int,
    relocation: float,
    seed: int,
    categories,
    camera=None,
    model=None,
    rules=None,
    max_tries: int = 20,
) -> list[list]:
    """``count`` sequences of ``length`` episodes (``sim.episodes.Episode``), spread round-robin over the
    worlds; sequence slot s draws search i from the seed (seed, s, i). A house that cannot host a whole
    sequence is dropped with a warning and the slot goes to the next house (as ``generate_episodes``
    does); BenchError when no house can."""
    import warnings

    from igv.core.observation import CameraConfig
    from igv.sim.change import PlacementRules

    if length < 1 or count < 0:
        raise ValueError(f"need length >= 1 and count >= 0, got {length} and {count}")
    camera = camera or CameraConfig()
    rules = rules or PlacementRules.load()
    unusable: dict[int, str] = {}
    sequences = []
    for slot in range(count):
        drawn = None
        for w in (k % len(worlds) for k in range(slot, slot + len(worlds))):
            if w in unusable:
                continue
            args = (slot, length, relocation, seed, categories, camera, model, rules, max_tries)
            drawn, why = draw_sequence(worlds[w], *args)
            if drawn is not None:
                break
            unusable[w] = why
            warnings.warn(f"{why}; house skipped", stacklevel=2)
        if drawn is None:
            raise BenchError("no house can host a sequence: " + "; ".join(unusable.values()))
        sequences.append(drawn)
    return sequences


def draw_sequence(
    world_T,
    slot: int,
    length: int,
    relocation: float,
    seed: int,
    categories,
    camera,
    model,
    rules,
    max_tries: int,
) -> tuple[list | None, str]:
    """The ``length`` episodes of sequence ``slot`` in this house, or (None, why not)."""
    present = [c for c in categories if world_T.instances_of(c)]
    if not present:
        return None, f"house {world_T.name!r} has none of the target categories {list(categories)}"
    ident = sequence_id(world_T.name, relocation, seed, slot)
    world, moved, used, episodes = world_T, {}, [], []
    for index in range(1, length + 1):
        rng = np.random.default_rng([seed, slot, index])
        pool = _target_pool(present, used)
        step = None
        for _ in range(max_tries):
            category = pool[int(rng.integers(len(pool)))]
            step = _draw_step(world, category, present, relocation, rng, camera, model, rules)
            if step is not None:
                break
        if step is None:
            return None, f"house {world_T.name!r}: search {index} has no start with a reachable target"
        world, category = step[0], step[1]
        for m in step[3]:
            moved[m.instance_id] = _from_T(moved.get(m.instance_id), m)
        used.append(category)
        episodes.append(_episode(world_T.name, f"{ident}-{index}", relocation, moved, step))
    for index, episode in enumerate(episodes, start=1):
        episode.info |= {"sequence_id": ident, "sequence_index": index, "sequence_length": length}
    return episodes, ""


def _target_pool(present: list[str], used: list[str]) -> list[str]:
    """Categories not searched yet; once all were, any but the last one (when there is another)."""
    fresh = [c for c in present if c not in used]
    if fresh:
        return fresh
    others = [c for c in present if not used or c != used[-1]]
    return others or present


def _draw_step(world, category, present, relocation, rng, camera, model, rules):
    """One try at search i: a day of change in ``world`` (that of search i-1: every instance of the
    house's target categories ``present`` moves with probability ``relocation``), then a start from
    which a ``category`` instance is reachable and visible at >= MIN_GEODESIC; None when there is none."""
    from igv.sim.change import relocate_house
    from igv.sim.episodes import MIN_GEODESIC
    from igv.sim.metrics import goal_distance_field

    change_seed = int(rng.integers(2**31))
    world_i, moves = relocate_house(world, present, relocation, change_seed, model, rules)
    field_t = goal_distance_field(world_i, category, camera.mount_height)
    candidates = np.argwhere(np.isfinite(field_t) & (field_t >= MIN_GEODESIC) & world_i.navigable)
    if len(candidates) == 0:
        return None
    row, col = candidates[int(rng.integers(len(candidates)))]
    xy = world_i.grid.cell_to_world(np.array([[row, col]], dtype=np.int32))[0]
    yaw = float(rng.uniform(-math.pi, math.pi))
    return world_i, category, change_seed, moves, xy, yaw, float(field_t[row, col])


def _from_T(previous, move):
    """The move from T to the object's newest place: ``from_*`` of its first move, ``to_*`` of this one."""
    if previous is None:
        return move
    return replace(
        move, from_parent=previous.from_parent, from_room=previous.from_room, from_box=previous.from_box
    )


def _episode(house: str, ident: str, level: float, moved: dict, step):
    """Search i's episode: its start, its target, and the moves from T (``moved``) and of this step."""
    from igv.sim.episodes import Episode, yaw_quaternion
    from igv.sim.geometry import distance_to_footprint

    world_i, category, change_seed, moves, xy, yaw, geodesic = step
    cumulative = [replace(m, distractor=m.category != category) for m in moved.values()]
    targets = world_i.instances_of(category)
    return Episode(
        episode_id=ident,
        house=house,
        start_position=[float(xy[0]), float(xy[1]), 0.0],
        start_rotation=yaw_quaternion(yaw),
        object_category=category,
        relocation_level=float(level),
        seed=change_seed,
        relocations=[m.to_dict() for m in cumulative],
        info={
            "geodesic_distance": geodesic,
            "euclidean_distance": float(
                min(distance_to_footprint(t.boxes[0], xy[None, :])[0] for t in targets)
            ),
            "start_room": world_i.room_at(xy),
            "target_instances": [t.id for t in targets],
            "relocated_targets": sum(1 for m in cumulative if not m.distractor),
            "distractor_moves": sum(1 for m in cumulative if m.distractor),
            "step_relocations": [m.to_dict() for m in moves],
        },
    )


def sequence_episodes(config: BenchConfig) -> list:
    """The episodes of every sequence the config asks for (``--count`` sequences per relocation level on
    the first houses), flat, in sequence then index order (``tasks.make_episodes`` calls this)."""
    from igv.bench.tasks import generation_inputs

    levels, worlds, options = generation_inputs(config)
    episodes = []
    for level, count in levels:
        for seq in generate_sequences(
            worlds, count, int(config.sequence), level, config.episode_seed, **options.kwargs()
        ):
            episodes += seq
    return episodes


def group_sequences(episodes: list[dict[str, Any]], length: int, source: str) -> list[list[dict[str, Any]]]:
    """The stored episodes as sequences (ordered by index); BenchError naming ``source``, the episode and
    the field when one is not part of a whole sequence of ``length`` searches (an ``--episodes`` file
    written by a pair run, or by a run with another K)."""
    groups: dict[str, dict[int, dict[str, Any]]] = {}
    for k, ep in enumerate(episodes):
        info = ep.get("info", {})
        ident, index = info.get("sequence_id"), info.get("sequence_index")
        if not isinstance(ident, str) or not isinstance(index, int) or isinstance(index, bool):
            raise BenchError(
                f"{source}: episodes[{k}] (id {ep['episode_id']!r}) has no info.sequence_id / "
                "info.sequence_index: not an episode of a sequence run (igv bench --sequence K)"
            )
        if index in groups.setdefault(ident, {}):
            raise BenchError(
                f"{source}: sequence {ident!r} has two episodes with info.sequence_index {index}"
            )
        groups[ident][index] = ep
    for ident, by_index in groups.items():
        if sorted(by_index) != list(range(1, length + 1)):
            raise BenchError(
                f"{source}: sequence {ident!r} has searches {sorted(by_index)}, --sequence {length} needs "
                f"1..{length}"
            )
        if len({ep["house"] for ep in by_index.values()}) != 1:
            raise BenchError(f"{source}: sequence {ident!r} spans several houses")
    return [[groups[ident][i] for i in range(1, length + 1)] for ident in groups]


def world_at(world_T, episodes: list[dict[str, Any]], index: int):
    """World i of a sequence rebuilt by applying the per-search moves one after the other (the
    cross-check of the stored cumulative relocations: both must give the same world)."""
    from igv.sim.episodes import apply_relocations

    world = world_T
    for ep in episodes[:index]:
        world = apply_relocations(world, ep["info"]["step_relocations"])
    return world


# ---------------------------------------------------------------------------------------------------
# Tasks: one sequence of one method
# ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SequenceTask:
    """One sequence of one method; plain data (it pickles for the pool and for Ray)."""

    key: str
    sequence_id: str
    episodes: tuple[dict[str, Any], ...]
    method: str
    houses: str | None
    prior_path: str
    max_steps: int
    run: dict[str, Any]
    embed_cache: str | None
    dataset: str = "procthor"
    start: str = "seeded"

    @property
    def episode(self) -> dict[str, Any]:
        """The first search's episode (its house is the sequence's; ``tasks.missing_priors`` reads it)."""
        return self.episodes[0]

    def search_keys(self) -> list[str]:
        return [pair_key(ep, self.method) for ep in self.episodes]

    def search(self, episode: dict[str, Any]) -> PairTask:
        """The pair task of one search (the pair protocol's record header and search body run on it)."""
        return PairTask(
            key=pair_key(episode, self.method),
            episode=episode,
            method=self.method,
            houses=self.houses,
            prior_path=self.prior_path,
            max_steps=self.max_steps,
            run=self.run,
            seed=int(episode.get("seed", 0)),
            embed_cache=self.embed_cache,
            dataset=self.dataset,
        )


def sequence_key(episodes: list[dict[str, Any]], method: str) -> str:
    first = episodes[0]
    return f"r{float(first['relocation_level']):g}/{first['info']['sequence_id']}/{method}"


def make_sequence_tasks(
    config: BenchConfig, out: Path, sequences: list[list[dict[str, Any]]]
) -> list[SequenceTask]:
    """Every (sequence, method), grouped by sequence (running SRs compare methods on the same houses)."""
    dataset = config.dataset_name()
    tasks = []
    for episodes in sequences:
        house = episodes[0]["house"]
        for method in config.methods:
            tasks.append(
                SequenceTask(
                    key=sequence_key(episodes, method),
                    sequence_id=episodes[0]["info"]["sequence_id"],
                    episodes=tuple(episodes),
                    method=method,
                    houses=config.houses_path(),
                    prior_path=str(prior_path(out, house, config.prior_seed, config.prior_tour_steps)),
                    max_steps=config.max_steps,
                    run=config.run.model_dump(mode="json"),
                    embed_cache=config.embed_cache(out),
                    dataset=dataset,
                    start=config.sequence_start,
                )
            )
    return tasks


def graphs_dir(out: Path, ident: str, method: str) -> Path:
    """Where an updating method's graphs of one sequence go (another updating variant: a subfolder)."""
    base = Path(out) / "graphs" / ident
    return base if method == UPDATED_METHOD else base / method


# ---------------------------------------------------------------------------------------------------
# Running one sequence
# ---------------------------------------------------------------------------------------------------
def graph_digest(graph) -> str:
    """A short content hash of a scene graph (records say which prior each search had)."""
    text = json.dumps(graph.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def trajectory_digest(trajectory) -> str:
    """A short hash of a search's trajectory (the env's positions, mm): equal digests at one index of two
    methods = the same path (e.g. igv-rrt and igv-rrt-updated at index 1, where their priors are equal)."""
    text = json.dumps(np.asarray(trajectory, dtype=np.float64).round(3).tolist(), separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


class _EndPose:
    """``run_episode``'s per-step hook: the pose the robot ends the search in. The env's final position
    is the trajectory's last point; its yaw is the last frame's plus that action's (clipped) turn."""

    def __init__(self) -> None:
        self.yaw: float | None = None

    def __call__(self, step, obs, agent, action) -> None:
        from igv.core.motion import MAX_TURN, Action

        act = Action.parse(action)
        yaw = float(obs.pose[2])
        if not act.stop and math.isfinite(act.turn):
            yaw += float(np.clip(act.turn, -MAX_TURN, MAX_TURN))
        self.yaw = math.atan2(math.sin(yaw), math.cos(yaw))


def run_sequence(task: SequenceTask) -> dict[str, Any]:
    """Runs the K searches of one sequence in order; never raises for a failure inside a search (its
    record is an error, the next search starts at its seeded start with the graph as it was)."""
    from igv.bench.pairs import _load_prior

    method = get_method(task.method)
    graphs: dict[int, dict[str, Any]] = {}
    records = []
    try:
        prior_T = _load_prior(task.prior_path)
        prior_error = None
    except Exception:  # noqa: BLE001 - every search of the sequence then fails with this traceback
        prior_T, prior_error = None, traceback.format_exc()
    graph = prior_T
    if method.updates_prior and prior_T is not None:
        graphs[0] = prior_T.to_dict()
    end = None
    for index, episode in enumerate(task.episodes, start=1):
        search, start_info = _start_of(task, episode, end)
        used = graph if method.updates_prior else prior_T
        record, agent, end = _run_search(
            task, search, index, used, start_info, prior_error, method.updates_prior
        )
        if method.updates_prior and agent is not None:
            graph = _update(graph, agent, index, search, record)
            graphs[index] = graph.to_dict()
        elif method.updates_prior and graph is not None:
            graphs[index] = graph.to_dict()  # a failed search adds no evidence
        records.append(record)
    return {"key": task.key, "records": records, "graphs": graphs}


def _start_of(task: SequenceTask, episode: dict[str, Any], end) -> tuple[PairTask, dict[str, Any]]:
    """The search's pair task, started where the config says (see the module docstring)."""
    from igv.sim.episodes import Episode

    seeded = Episode.from_dict(episode, where=episode["episode_id"])
    info = {"mode": "seeded", "position": seeded.start_position[:2], "yaw": seeded.start_yaw, "note": None}
    if task.start != "last" or end is None:
        return task.search(episode), info
    moved, why = _episode_from(task, episode, end)
    if moved is None:
        return task.search(episode), info | {"note": f"last pose not used: {why}"}
    return task.search(moved), {"mode": "last", "position": list(end[:2]), "yaw": end[2], "note": None}


def _episode_from(task: SequenceTask, episode: dict[str, Any], end) -> tuple[dict | None, str]:
    """``episode`` started at the pose ``end`` = (x, y, yaw), or (None, why it cannot start there)."""
    from igv.bench.worker import get_world
    from igv.sim.episodes import (
        MIN_GEODESIC,
        Episode,
        EpisodeError,
        apply_relocations,
        validate_episode,
        yaw_quaternion,
    )

    x, y, yaw = end
    moved = dict(episode, start_position=[x, y, 0.0], start_rotation=yaw_quaternion(yaw))
    world_T = get_world(task.houses, episode["house"], task.dataset)
    world_t = apply_relocations(world_T, episode["relocations"])
    try:
        distance = validate_episode(world_T, world_t, Episode.from_dict(moved, where=episode["episode_id"]))
    except EpisodeError as exc:
        return None, str(exc)
    if distance < MIN_GEODESIC:
        return None, f"{distance:.2f} m from the target, under the {MIN_GEODESIC} m of a start"
    moved["info"] = dict(episode["info"], geodesic_distance=distance)
    return moved, ""


def _run_search(task, search: PairTask, index: int, graph, start_info, prior_error, updates_prior=False):
    """One search's record (the pair protocol's fields and the sequence's), its agent, its end pose.
    ``updates_prior``: its evidence updates the graph, so its agent surveys the anchor vocabulary
    (``perception.survey``; the record's ``metrics.survey`` says what the survey did)."""
    from igv.bench.pairs import _now, _record_header, run_search_body
    from igv.bench.worker import flush_embedder

    start = time.perf_counter()
    record = {
        **_record_header(search),
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "sequence_id": task.sequence_id,
        "sequence_index": index,
        "sequence_length": len(task.episodes),
        "sequence_key": task.key,
        "start": start_info,
    }
    agent = end = None
    try:
        if prior_error is not None:
            raise RuntimeError(f"the prior of this house failed to build:\n{prior_error}")
        record["prior"] = {"digest": graph_digest(graph), "anchors": len(graph.anchors)}
        pose = _EndPose()
        body, agent = run_search_body(
            search, graph, start, keep_trajectory=True, on_step=pose, updates_prior=updates_prior
        )
        trajectory = body["metrics"].pop("trajectory")
        end = (float(trajectory[-1][0]), float(trajectory[-1][1]), pose.yaw)
        record.update(body, status="ok", error=None, end_pose=list(end))
        record["trajectory_digest"] = trajectory_digest(trajectory)
    except Exception:  # noqa: BLE001 - a crash in one search must not stop the benchmark
        record.update(status="error", success=False, spl=0.0, soft_spl=0.0, failure_cause="error")
        record["error"] = traceback.format_exc()
        record.setdefault("timing", {"total_s": round(time.perf_counter() - start, 3)})
    try:
        flush_embedder()
    except OSError as exc:
        record["cache_warning"] = f"embedding cache not written: {exc}"
    record["finished_at"] = _now()
    return record, agent, end


def _update(graph, agent, index: int, search: PairTask, record: dict[str, Any]):
    """The graph with search ``index``'s evidence (``scene_graph.update``); on a failure the graph as it
    was, and the record says why (the search itself stands)."""
    start = time.perf_counter()
    try:
        from igv.scene_graph.update import UpdateParams, evidence_from_agent, update_graph

        house = search.episode["house"]
        evidence = evidence_from_agent(agent, time=float(index), source=search.key, house=house)
        updated = update_graph(graph, evidence, UpdateParams())
        record["update"] = {"seconds": round(time.perf_counter() - start, 3), "error": None}
        record["update"]["anchors_after"] = len(updated.anchors)
        return updated
    except Exception:  # noqa: BLE001 - a failed update must not lose the search's record
        record["update"] = {"seconds": round(time.perf_counter() - start, 3), "error": traceback.format_exc()}
        return graph


def failed_sequence(task: SequenceTask, message: str) -> dict[str, Any]:
    """The result of a sequence whose worker was lost: every search recorded as an error."""
    from igv.bench.pairs import failed_record

    records = []
    for index, episode in enumerate(task.episodes, start=1):
        record = failed_record(task.search(episode), message)
        record.update(
            sequence_id=task.sequence_id,
            sequence_index=index,
            sequence_length=len(task.episodes),
            sequence_key=task.key,
        )
        records.append(record)
    return {"key": task.key, "records": records, "graphs": {}}


# ---------------------------------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------------------------------
def run_sequence_bench(
    config: BenchConfig, out: str | Path, progress: bool = True, retry_errors: bool = False
) -> dict[str, Any]:
    """Runs every sequence of every method not finished in ``out`` (see the module docstring); returns
    counts and wall time. ``retry_errors``: a sequence with an error record runs again, whole."""
    from igv.bench.executors import execute
    from igv.bench.runner import BenchInterrupted, Progress
    from igv.bench.store import append_prior_build, latest_records, load_results, prepare
    from igv.bench.tasks import missing_priors

    if any(get_method(m).updates_prior for m in config.methods):
        _check_update_module()
    out = Path(out)
    start = time.perf_counter()
    episodes = prepare(config, out)
    source = config.episodes_file or str(out / "episodes.json")
    tasks = make_sequence_tasks(config, out, group_sequences(episodes, int(config.sequence), source))
    done = {r["key"]: r for r in latest_records(load_results(out, repair=True))}
    pending = [t for t in tasks if not _finished(t, done, retry_errors)]
    drop_records(out, {k for t in pending for k in t.search_keys()})
    finished = [done[k] for t in tasks if t not in pending for k in t.search_keys()]
    searches = sum(len(t.episodes) for t in tasks)
    bar = Progress(searches, finished, config.methods, progress)
    bar.bar.unit = "search"
    recorded: list[str] = []

    def on_result(result: dict[str, Any]) -> None:
        save_graphs(out, result)
        _append_records(out, result["records"])
        recorded.append(result["key"])
        for record in result["records"]:
            bar.update(record)

    try:
        priors = missing_priors(config, out, pending)
        execute(
            config,
            priors,
            pending,
            on_result,
            lambda r: append_prior_build(out, r),
            run_task=run_sequence,
            fail_task=failed_sequence,
        )
    except KeyboardInterrupt:
        bar.close()
        message = (
            f"interrupted: {len(tasks) - len(pending) + len(recorded)} of {len(tasks)} sequences are "
            f"finished and kept in {out / 'results.jsonl'}; the other {len(pending) - len(recorded)} run "
            f"(from their first search) when the same command is run again"
        )
        summary = {"sequences": len(tasks), "ran": len(recorded), "not_run": len(pending) - len(recorded)}
        print(message, file=sys.stderr, flush=True)
        raise BenchInterrupted(message, summary) from None
    finally:
        bar.close()
    return {
        "sequences": len(tasks),
        "searches": searches,
        "skipped": len(tasks) - len(pending),
        "ran": len(pending),
        "wall_s": round(time.perf_counter() - start, 3),
    }


def _check_update_module() -> None:
    """BenchError before anything runs when the graph update cannot be imported: every search of an
    updating method would otherwise run with the prior of T and only its record would say so."""
    try:
        from igv.scene_graph.update import UpdateParams, evidence_from_agent, update_graph  # noqa: F401
    except ImportError as exc:
        raise BenchError(
            f"an updating method needs igv.scene_graph.update, which does not import: {exc}"
        ) from exc


def _finished(task: SequenceTask, done: dict[str, dict[str, Any]], retry_errors: bool) -> bool:
    """All K searches recorded (and, with ``retry_errors``, none of them an error)."""
    records = [done.get(k) for k in task.search_keys()]
    if any(r is None for r in records):
        return False
    return not (retry_errors and any(r.get("status") != "ok" for r in records))


def drop_records(out: Path, keys: set[str]) -> int:
    """Removes the records with these keys from results.jsonl (those of sequences that run again: a
    sequence stopped midway, or one with errors under ``retry_errors``), so that a resumed folder holds
    each search once. The file is rewritten next to itself and renamed over it; returns how many went."""
    from igv.bench.store import RESULTS_FILE

    path = out / RESULTS_FILE
    if not path.exists() or not keys:
        return 0
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    kept = [line for line in lines if not line.strip() or json.loads(line)["key"] not in keys]
    if len(kept) == len(lines):
        return 0
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_text("".join(kept), encoding="utf-8")
    os.replace(tmp, path)
    return len(lines) - len(kept)


def _append_records(out: Path, records: list[dict[str, Any]]) -> None:
    """All records of a sequence in one write (a kill leaves at most a partial last line)."""
    from igv.bench.store import RESULTS_FILE

    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    with open(out / RESULTS_FILE, "a", encoding="utf-8") as f:
        f.write(text)
        f.flush()


def save_graphs(out: Path, result: dict[str, Any]) -> list[Path]:
    """Writes an updating method's graphs of one sequence (``graphs_dir``), each atomically."""
    if not result["graphs"]:
        return []
    first = result["records"][0]
    folder = graphs_dir(out, first["sequence_id"], first["method"])
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for index, data in sorted(result["graphs"].items(), key=lambda kv: int(kv[0])):
        path = folder / f"{int(index)}.json"
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.json")
        tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
        os.replace(tmp, path)
        paths.append(path)
    return paths
