"""Cost of the dev protocol (issue 17: 300 episodes x 8 methods = 2,400 pairs in <= 35 min with 2 workers),
measured on a slice of it and projected to the whole, or read off a finished run of the whole protocol
(``--from-run``: with 2,400 pairs and 100 prior tours the projection below is the wall time itself).

Runs ``igv bench`` on the first ``--count`` episodes of the protocol (houses_dev, relocation 1.0, seed 0,
every method, 2 workers; priors built in the run, as a new user's first run builds them) and times it.
The projection separates the two costs, which scale differently: the pairs (x 2,400 / pairs run) and the
prior tours (one per house: 100 for the protocol, ``--count`` here), both measured in this run:

    T_2400 = (wall - prior_s / workers) * 2400 / pairs + 100 * (prior_s / priors) / workers

where prior_s is the summed build time of the priors (``priors/builds.jsonl``). Pairs of relocation 0
and 0.5 are not part of the 2,400.

    .venv/bin/python benchmarks/bench_protocol.py --json benchmarks/results/bench_protocol.json
    .venv/bin/python benchmarks/bench_protocol.py --from-run outputs/bench/dev30 --json ...   # a finished run

``--from-run`` summarises a finished folder instead of running one: its wall time is from the folder's
``config.json`` (written when the run starts) to its last record's ``finished_at``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from datetime import datetime
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _emit import command_line, emit, machine, readme_row  # noqa: E402

DEV_HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor" / "houses_dev.jsonl.gz"
PROTOCOL_PAIRS = 2400  # 300 episodes at relocation 1.0 x 8 methods
PROTOCOL_PRIORS = 100  # one prior tour per dev house
TARGET_MIN = 35.0


def slice_config(count: int, workers: int):
    """The ``igv bench`` config of the slice: the protocol's first ``count`` episodes, its 8 pair methods."""
    from igv.bench.methods import parse_methods
    from igv.bench.tasks import BenchConfig

    return BenchConfig(
        houses=str(DEV_HOUSES),
        count=[count],
        relocation=[1.0],
        episode_seed=0,
        methods=parse_methods("all"),  # the pair methods (an updating method needs --sequence)
        workers=workers,
    )


def run_slice(count: int, workers: int, out: Path) -> None:
    from igv.bench.runner import run_bench

    if not DEV_HOUSES.is_file():
        raise SystemExit(f"{DEV_HOUSES} is missing: the protocol's houses come from ../shared/data")
    run_bench(slice_config(count, workers), out, progress=True)


def _time(stamp: str) -> datetime:
    return datetime.fromisoformat(stamp)


def summarise(folder: Path) -> dict:
    """Pairs, wall time, prior cost and the projection of a finished slice."""
    config = json.loads((folder / "config.json").read_text(encoding="utf-8"))
    records = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines() if line]
    builds = [
        json.loads(line) for line in (folder / "priors" / "builds.jsonl").read_text().splitlines() if line
    ]
    workers = int(config["config"]["workers"])
    wall = (max(_time(r["finished_at"]) for r in records) - _time(config["written_at"])).total_seconds()
    prior_s = sum(float(b["seconds"]) for b in builds)
    pairs_wall = wall - prior_s / workers
    projected_s = (
        pairs_wall * PROTOCOL_PAIRS / len(records) + PROTOCOL_PRIORS * prior_s / len(builds) / workers
    )
    errors = sum(1 for r in records if r.get("status") != "ok")
    return {
        "folder": str(folder),
        "commit": config.get("code", {}).get("commit"),
        "pairs": len(records),
        "errors": errors,
        "methods": len(config["config"]["methods"]),
        "workers": workers,
        "wall_s": round(wall, 1),
        "pairs_per_min": round(60.0 * len(records) / wall, 1),
        "priors": len(builds),
        "prior_build_s": round(prior_s, 1),
        "worker_s_by_method": _worker_seconds(records),
        "projected_2400_pairs_min": round(projected_s / 60.0, 1),
        "projection": "(wall - prior_s / workers) * 2400 / pairs + 100 * (prior_s / priors) / workers",
    }


def bench_command(folder: Path) -> str:
    """The ``igv bench`` command line that made a folder of this benchmark's kind, from its config."""
    c = json.loads((folder / "config.json").read_text(encoding="utf-8"))["config"]
    houses = Path(c["houses"])
    shown = f"../shared/data/procthor/{houses.name}" if houses == DEV_HOUSES else str(houses)
    # A run of a committed episode file draws nothing: its --count and --relocation are not used.
    relocations = ",".join(f"{r:g}" for r in c["relocation"])
    episodes = (
        f"--episodes {c['episodes_file']}"
        if c.get("episodes_file")
        else f"--count {','.join(map(str, c['count']))} --relocation {relocations}"
    )
    return (
        f"igv bench --houses {shown} {episodes} --seed {c['episode_seed']} "
        f"--methods {','.join(c['methods'])} --workers {c['workers']} --out {folder}"
    )


def _worker_seconds(records: list[dict]) -> dict[str, float]:
    out: dict[str, float] = {}
    for r in records:
        out[r["method"]] = out.get(r["method"], 0.0) + float(r.get("timing", {}).get("total_s", 0.0))
    return {m: round(s, 1) for m, s in sorted(out.items())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--count", type=int, default=30, help="episodes of the protocol to run (x 8 methods)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--from-run", type=Path, default=None, help="summarise this finished folder")
    args = parser.parse_args()
    if args.from_run is not None:
        result = summarise(args.from_run)
        started = json.loads((args.from_run / "config.json").read_text(encoding="utf-8"))["written_at"]
        # The machine's load now says nothing about the run's; its date is when the run started.
        result["machine"] = machine() | {"load_1min": None, "date": started[:10]}
        result["command"] = f"{bench_command(args.from_run)}; {command_line(sys.argv)}".replace(
            str(args.from_run), "OUT"
        )
    else:
        with tempfile.TemporaryDirectory() as tmp:
            run_slice(args.count, args.workers, Path(tmp) / "slice")
            result = summarise(Path(tmp) / "slice")
    minutes = result["projected_2400_pairs_min"]
    result.setdefault("command", command_line(sys.argv))
    result.setdefault("machine", machine())
    whole = result["pairs"] == PROTOCOL_PAIRS and result["priors"] == PROTOCOL_PRIORS  # projection = wall
    how = (
        "measured"
        if whole
        else f"projected from {result['pairs']} pairs and {result['priors']} prior tours measured"
    )
    result["readme"] = [
        readme_row(
            f"dev protocol, 2,400 pairs with {result['workers']} workers ({how}: "
            f"{result['pairs_per_min']:g} pairs/min)",
            minutes,
            "min",
            target=f"<= {TARGET_MIN:g} min",
            met=minutes <= TARGET_MIN,
        )
    ]
    emit(result, args.json)


if __name__ == "__main__":
    main()
