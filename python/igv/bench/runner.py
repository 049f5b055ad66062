"""The benchmark driver: every (episode, method) pair through the same agent loop, resumable.

``run_bench`` prepares the output folder (``igv.bench.store``), lists the pairs not yet in its results
(``igv.bench.tasks``), and has an executor run them (``igv.bench.executors``: this process, a process
pool, or Ray), appending each record as it arrives and showing the running success rates.

Ctrl-C stops the run without waiting for the pairs in flight (see ``igv.bench.executors``): the driver
says how many pairs are kept in ``results.jsonl`` and raises :class:`BenchInterrupted`; running the same
command again resumes the folder (the pairs that were in flight or not started run then).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from igv.bench.executors import execute
from igv.bench.methods import get_method
from igv.bench.store import (
    RESULTS_FILE,
    append_prior_build,
    append_result,
    latest_records,
    load_results,
    prepare,
)
from igv.bench.tasks import BenchConfig, BenchError, make_tasks, missing_priors


class BenchInterrupted(KeyboardInterrupt):
    """``run_bench`` was interrupted; ``str()`` says what was kept and how to resume, ``summary`` counts."""

    def __init__(self, message: str, summary: dict[str, Any]) -> None:
        super().__init__(message)
        self.message = message
        self.summary = summary

    def __str__(self) -> str:
        return self.message


def run_bench(
    config: BenchConfig, out: str | Path, progress: bool = True, retry_errors: bool = False
) -> dict[str, Any]:
    """Runs every pending pair of the benchmark in ``out``; returns counts and wall time.

    ``retry_errors``: pairs recorded as errors run again (their new record supersedes the old one).
    With ``config.sequence`` set, the multi-day protocol runs instead (``igv.bench.sequence``)."""
    if config.sequence is not None:
        from igv.bench.sequence import run_sequence_bench

        return run_sequence_bench(config, out, progress=progress, retry_errors=retry_errors)
    for m in config.methods:
        if get_method(m).updates_prior:
            raise BenchError(
                f"method {m!r} updates its prior from the earlier searches of a sequence: "
                "it runs only with --sequence K"
            )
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

    recorded: list[str] = []

    def on_result(record: dict[str, Any]) -> None:
        append_result(out, record)
        recorded.append(record["key"])
        bar.update(record)

    def on_prior(result: dict[str, Any]) -> None:
        append_prior_build(out, result)

    try:
        execute(config, missing_priors(config, out, pending), pending, on_result, on_prior)
    except KeyboardInterrupt:
        bar.close()
        summary = {
            "pairs": len(tasks),
            "skipped": len(tasks) - len(pending),
            "ran": len(recorded),
            "not_run": len(pending) - len(recorded),
            "wall_s": round(time.perf_counter() - start, 3),
        }
        message = interrupted_message(out, summary)
        print(message, file=sys.stderr, flush=True)
        raise BenchInterrupted(message, summary) from None
    finally:
        bar.close()
    return {
        "pairs": len(tasks),
        "skipped": len(tasks) - len(pending),
        "ran": len(pending),
        "wall_s": round(time.perf_counter() - start, 3),
    }


def interrupted_message(out: Path, summary: dict[str, Any]) -> str:
    """What an interrupted run kept, and how to resume it."""
    kept = summary["skipped"] + summary["ran"]
    return (
        f"interrupted: {kept} of {summary['pairs']} pairs are finished and kept in {out / RESULTS_FILE} "
        f"({summary['ran']} of them from this run); the other {summary['not_run']} (the ones in flight "
        f"and the ones not started) were not recorded and run when the same command is run again "
        f"(the folder {out} resumes)"
    )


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
