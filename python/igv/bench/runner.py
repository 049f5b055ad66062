"""The benchmark driver: every (episode, method) pair through the same agent loop, resumable.

``run_bench`` prepares the output folder (``igv.bench.store``), lists the pairs not yet in its results
(``igv.bench.tasks``), and has an executor run them (``igv.bench.executors``: this process, a process
pool, or Ray), appending each record as it arrives and showing the running success rates.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from igv.bench.executors import execute
from igv.bench.methods import get_method
from igv.bench.store import append_prior_build, append_result, latest_records, load_results, prepare
from igv.bench.tasks import BenchConfig, make_tasks, missing_priors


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
        append_prior_build(out, result)

    try:
        execute(config, missing_priors(config, out, pending), pending, on_result, on_prior)
    finally:
        bar.close()
    return {
        "pairs": len(tasks),
        "skipped": len(tasks) - len(pending),
        "ran": len(pending),
        "wall_s": round(time.perf_counter() - start, 3),
    }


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
