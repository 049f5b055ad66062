"""``igv compare DIR --episode ID``: every method's path on one benchmark episode, in one picture.

ID may be a search of an ``igv bench --sequence`` run (its episode id, e.g. ``...-q3-4`` for search 4): each
method is rerun with the prior it searched with (see ``_with_sequence_prior``).

The benchmark stores metrics, not trajectories (they would add ~10 kB per pair), so this reruns the
episode's pairs with the run's own settings and prior scene graphs. Pairs are deterministic, so a rerun
must reproduce the stored record; one that does not is flagged, because it means the code changed since
the run (or the run's folder was edited) and the picture no longer shows what the numbers measured.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from igv.bench.pairs import run_pair
from igv.bench.store import RESULTS_FILE, latest_records, load_results, load_run
from igv.bench.tasks import BenchConfig, BenchError, make_tasks

# What a rerun must reproduce of the stored record.
REPRODUCED_FIELDS = ("success", "steps", "spl", "path_length", "failure_cause")


@dataclass
class MethodRun:
    """One method's rerun of the episode, beside the benchmark's stored record of it (None if absent)."""

    method: str
    record: dict[str, Any]
    stored: dict[str, Any] | None

    @property
    def reproduced(self) -> bool | None:
        if self.stored is None:
            return None
        return all(_same(self.record.get(f), self.stored.get(f)) for f in REPRODUCED_FIELDS)


@dataclass
class Comparison:
    episode: dict[str, Any]
    runs: list[MethodRun]
    figure: Path | None


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)
    return a == b


def _find_episode(episodes: list[dict[str, Any]], episode_id: str, relocation: float | None) -> dict:
    matches = [
        e
        for e in episodes
        if e["episode_id"] == episode_id and (relocation is None or e["relocation_level"] == relocation)
    ]
    if not matches:
        known = ", ".join(e["episode_id"] for e in episodes[:5])
        raise BenchError(f"no episode {episode_id!r} in the run (of {len(episodes)}; first: {known}, ...)")
    if len(matches) > 1:
        levels = ", ".join(f"{e['relocation_level']:g}" for e in matches)
        raise BenchError(f"episode {episode_id!r} exists at relocation {levels}: pass --relocation")
    return matches[0]


def compare_episode(
    out: str | Path,
    episode_id: str,
    methods: list[str] | None = None,
    relocation: float | None = None,
    figure: str | Path | None = None,
    progress: bool = True,
) -> Comparison:
    """Reruns ``methods`` (default: all of the run's) on one episode of the benchmark folder ``out`` and,
    with ``figure``, draws their paths on the house. The run's folder is only read."""
    from tqdm import tqdm

    out = Path(out)
    config, episodes = load_run(out)
    methods = list(config.methods) if methods is None else methods
    unknown = [m for m in methods if m not in config.methods]
    if unknown:
        raise BenchError(f"method(s) {', '.join(unknown)} not in this run ({', '.join(config.methods)})")
    episode = _find_episode(episodes, episode_id, relocation)
    results = out / RESULTS_FILE
    stored = {r["key"]: r for r in latest_records(load_results(out))} if results.exists() else {}
    runs = []
    tasks = [t for t in make_tasks(config, out, [episode]) if t.method in methods]
    for task in tqdm(tasks, desc=f"rerun {episode_id}", disable=not progress):
        task = _with_sequence_prior(config, out, episode, task)
        if not Path(task.prior_path).exists():
            raise FileNotFoundError(f"prior {task.prior_path} missing: the run never built it")
        task = dataclasses.replace(task, embed_cache=None)  # leave the run's embedding caches alone
        record = run_pair(task, keep_trajectory=True)
        if record["status"] != "ok":
            raise BenchError(f"{task.key} failed on rerun:\n{record['error']}")
        runs.append(MethodRun(task.method, record, stored.get(task.key)))
    path = episode_figure_grid(config, episode, runs, Path(figure)) if figure is not None else None
    return Comparison(episode, runs, path)


def _with_sequence_prior(config: BenchConfig, out: Path, episode: dict[str, Any], task):
    """A search of an ``igv bench --sequence`` run is rerun with the prior it had: an updating method's
    search i with the graph its searches 1..i-1 left (``OUT/graphs/<sequence>/<i-1>.json``, written by the
    run), every other method with the prior of T. Its survey is left out: it never changes a search
    (``igv.bench.sequence``), so the path is the run's. Only seeded starts can be rerun alone: with
    ``--sequence-start last`` search i starts where search i-1 of the same method ended."""
    from igv.bench.methods import get_method
    from igv.bench.sequence import graphs_dir

    info = episode.get("info", {})
    if config.sequence is None or "sequence_index" not in info:
        return task
    index = int(info["sequence_index"])
    if config.sequence_start != "seeded" and index > 1:
        raise BenchError(
            f"episode {episode['episode_id']!r} is search {index} of a sequence run with "
            f"--sequence-start {config.sequence_start}: it starts where search {index - 1} ended, so it "
            "cannot be rerun alone (rerun the sequence with igv bench)"
        )
    if not get_method(task.method).updates_prior:
        return task
    graph = graphs_dir(out, info["sequence_id"], task.method) / f"{index - 1}.json"
    return dataclasses.replace(task, prior_path=str(graph))


def episode_figure_grid(
    config: BenchConfig, episode: dict[str, Any], runs: list[MethodRun], path: Path
) -> Path:
    """One panel per method: its trajectory over the floor plan, with the outcome in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from igv.bench.worker import get_world
    from igv.sim.episodes import Episode, apply_relocations
    from igv.sim.render import draw_house
    from igv.viz import save_figure

    ep = Episode.from_dict(episode)
    world_T = get_world(config.houses_path(), ep.house, config.dataset_name())
    world_t = apply_relocations(world_T, ep.relocations)
    cols = min(4, len(runs))
    rows = math.ceil(len(runs) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows + 0.6), squeeze=False)
    for ax in axes.flat[len(runs) :]:
        ax.set_visible(False)
    for ax, run in zip(axes.flat, runs, strict=False):
        draw_house(ax, world_T, ep, world_t, labels=False)
        traj = np.asarray(run.record["metrics"]["trajectory"])
        ax.plot(traj[:, 0], traj[:, 1], "-", color="white", lw=2.4, zorder=9)
        ax.plot(traj[:, 0], traj[:, 1], "-", color="#1155cc", lw=1.3, zorder=10)
        r = run.record
        outcome = "found" if r["success"] else r["failure_cause"]
        flag = {True: "", False: " [differs from the run]", None: ""}[run.reproduced]
        ax.set_title(
            f"{run.method}: {outcome}, SPL {r['spl']:.2f}\n"
            f"{r['path_length']:.1f} m, {r['steps']} steps{flag}",
            fontsize=9,
            color="#cc0000" if run.reproduced is False else "black",
        )
        ax.set_xlabel("")
        ax.set_ylabel("")
    fig.suptitle(
        f"{ep.house}: find {ep.object_category}, relocation {ep.relocation_level:g}, episode {ep.episode_id} "
        f"(shortest path {runs[0].record['shortest_path']:.1f} m; dashed: at T, filled: at t)",
        fontsize=11,
    )
    fig.tight_layout()
    return save_figure(fig, path)
