"""What every benchmark script does with its result: print it, and write it to --json when given.

Helpers for the README's benchmark table (benchmarks/render_readme.py renders it from the JSON files in
benchmarks/results/): ``spread`` summarises timings as median and spread, ``readme_row`` makes one row of
the table, and a result that carries rows under ``"readme"`` appears in the README.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any


def emit(result: dict[str, Any], path: Path | None, *, quiet: bool = False) -> None:
    """Writes ``result`` to ``path`` (when given) as JSON; prints it unless ``quiet`` (a script that prints
    its own table)."""
    text = json.dumps(result, indent=2)
    if not quiet:
        print(text)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


def spread(values: list[float] | tuple[float, ...]) -> dict[str, float]:
    """Median with its spread: {"median", "p10", "p90", "min", "max", "n"} (p10/p90 by linear
    interpolation, as numpy.percentile)."""
    v = sorted(float(x) for x in values)
    if not v:
        raise ValueError("spread() needs at least one value")

    def pct(q: float) -> float:
        pos = q * (len(v) - 1)
        lo = int(pos)
        hi = min(lo + 1, len(v) - 1)
        return v[lo] + (pos - lo) * (v[hi] - v[lo])

    return {
        "median": statistics.median(v),
        "p10": pct(0.1),
        "p90": pct(0.9),
        "min": v[0],
        "max": v[-1],
        "n": len(v),
    }


def readme_row(
    what: str,
    value: float,
    unit: str,
    *,
    low: float | None = None,
    high: float | None = None,
    cpu: float | None = None,
    reference: str | None = None,
    ratio: float | None = None,
    target: str | None = None,
    met: bool | None = None,
) -> dict[str, Any]:
    """One row of the README table: the figure ``value`` ``unit`` (a median; ``low``-``high`` its spread,
    ``cpu`` the same figure from CPU time), ``ratio`` against the reference measured in the same run, which
    ``reference`` names so that "<ratio>x <reference>" reads as a phrase ("faster than ...", "the throughput
    of ..."), and the ``target`` with whether it was ``met``."""
    row: dict[str, Any] = {"what": what, "value": float(value), "unit": unit}
    for key, v in (("low", low), ("high", high), ("cpu", cpu), ("ratio", ratio)):
        if v is not None:
            row[key] = float(v)
    for key, v in (("reference", reference), ("target", target)):
        if v is not None:
            row[key] = v
    if met is not None:
        row["met"] = bool(met)
    return row


def machine() -> dict[str, Any]:
    """Where and when a result was measured (the README prints it under the table)."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    cpu = platform.processor() or platform.machine()
    try:  # Linux: the model name
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "load_1min": None if load is None else round(load, 2),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d"),
    }


def command_line(argv: list[str]) -> str:
    """The command that produced a result, with the script path relative to the repository."""
    script = Path(argv[0]).resolve()
    try:
        script = script.relative_to(Path(__file__).resolve().parents[1])
    except ValueError:
        pass
    return " ".join([".venv/bin/python", str(script), *argv[1:]])
