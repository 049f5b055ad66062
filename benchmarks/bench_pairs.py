"""Cost of whole benchmark pairs: reruns the pairs of a few episodes of an ``igv bench`` folder in this
process, with empty caches, and prints wall time, steps and ms per agent step.

The reference is the same command under another install (e.g. the package at the commit that ran the
folder), run alternately on the same machine, since a pair's cost depends on the code around the agent
(caches, embedder) as much as on the agent:

    python benchmarks/bench_pairs.py --run outputs/bench/protocol --relocation 1 \\
        --episodes houses_dev-62-0-262,houses_dev-10-0-10,houses_dev-33-0-233
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from igv.bench.runner import CONFIG_FILE, BenchConfig, init_worker, make_tasks, run_pair
from igv.sim.episodes import load_episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a folder written by igv bench")
    parser.add_argument("--episodes", required=True, help="comma-separated episode ids")
    parser.add_argument("--relocation", type=float, required=True)
    parser.add_argument("--json", type=Path, help="write the result here")
    args = parser.parse_args()

    config = BenchConfig.model_validate(json.loads((args.run / CONFIG_FILE).read_text())["config"])
    wanted = set(args.episodes.split(","))
    episodes = [
        e.to_dict()
        for e in load_episodes(args.run / "episodes.json")
        if e.episode_id in wanted and e.relocation_level == args.relocation
    ]
    if len(episodes) != len(wanted):
        raise SystemExit(f"found {len(episodes)} of {len(wanted)} episodes at relocation {args.relocation}")
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "priors").symlink_to((args.run / "priors").resolve())
        init_worker(1)
        tasks = make_tasks(config, Path(tmp), episodes)  # caches under tmp: start empty, like a new run
        start = time.perf_counter()
        steps = sum(run_pair(task)["steps"] for task in tasks)
        wall = time.perf_counter() - start
    result = {
        "pairs": len(tasks),
        "steps": steps,
        "wall_s": round(wall, 2),
        "ms_per_step": round(1e3 * wall / steps, 2),
    }
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
