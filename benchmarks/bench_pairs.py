"""Cost of whole benchmark pairs: reruns the pairs of a few episodes of an ``igv bench`` folder in this
process, with empty caches, and prints wall time, steps and ms per agent step.

The reference is the same command under another install (e.g. the package at the commit that ran the
folder), run alternately on the same machine, since a pair's cost depends on the code around the agent
(caches, embedder) as much as on the agent:

    python benchmarks/bench_pairs.py --run outputs/bench/protocol --relocation 1 \\
        --episodes houses_dev-62-0-262,houses_dev-10-0-10,houses_dev-33-0-233

Without --run (as in ``make bench``) it first runs a small benchmark of its own on the bundled houses
(2 episodes, every method, 300 steps) in a temporary folder, then reruns those pairs timed.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from _emit import emit
from igv.bench.methods import available_methods
from igv.bench.pairs import run_pair
from igv.bench.runner import run_bench
from igv.bench.store import load_run
from igv.bench.tasks import BenchConfig, make_tasks
from igv.bench.worker import init_worker


def _own_run(folder: Path) -> tuple[Path, str, float]:
    """A small finished benchmark on the bundled houses (priors built, pairs run once)."""
    methods = [m.name for m in available_methods()]
    config = BenchConfig(
        count=[2], relocation=[1.0], methods=methods, max_steps=300, prior_tour_steps=800, workers=1
    )
    run_bench(config, folder, progress=False)
    _, episodes = load_run(folder)
    return folder, ",".join(e["episode_id"] for e in episodes), 1.0


def time_pairs(run: Path, episode_ids: str, relocation: float) -> dict:
    config, episodes = load_run(run)
    wanted = set(episode_ids.split(","))
    episodes = [e for e in episodes if e["episode_id"] in wanted and e["relocation_level"] == relocation]
    if len(episodes) != len(wanted):
        raise SystemExit(f"found {len(episodes)} of {len(wanted)} episodes at relocation {relocation}")
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "priors").symlink_to((run / "priors").resolve())
        init_worker(1)
        tasks = make_tasks(config, Path(tmp), episodes)  # caches under tmp: start empty, like a new run
        start = time.perf_counter()
        steps = sum(run_pair(task)["steps"] for task in tasks)
        wall = time.perf_counter() - start
    return {
        "pairs": len(tasks),
        "steps": steps,
        "wall_s": round(wall, 2),
        "ms_per_step": round(1e3 * wall / steps, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, help="a folder written by igv bench (default: a small own run)")
    parser.add_argument("--episodes", help="comma-separated episode ids (with --run)")
    parser.add_argument("--relocation", type=float, default=1.0)
    parser.add_argument("--json", type=Path, help="write the result here")
    args = parser.parse_args()
    if args.run is None:
        with tempfile.TemporaryDirectory() as own:
            emit(time_pairs(*_own_run(Path(own))), args.json)
        return
    if not args.episodes:
        parser.error("--episodes is required with --run")
    emit(time_pairs(args.run, args.episodes, args.relocation), args.json)


if __name__ == "__main__":
    main()
