"""Renders the README's benchmark table from the JSON the benchmarks write, so its figures cannot go stale.

    .venv/bin/python benchmarks/render_readme.py            # print the table
    .venv/bin/python benchmarks/render_readme.py --write    # rewrite the marked block of README.md
    .venv/bin/python benchmarks/render_readme.py --check    # exit 1 when README.md differs from the JSON

Every benchmarks/results/<name>.json that carries rows under "readme" (benchmarks/_emit.py readme_row)
contributes them, in the order of ORDER then by name; each result also names the command that wrote it
and the machine. Results of a --quick run are refused (they are checks, not measurements).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
README = REPO / "README.md"
BEGIN = "<!-- benchmarks:begin (rendered by benchmarks/render_readme.py from benchmarks/results/*.json) -->"
END = "<!-- benchmarks:end -->"
ORDER = (
    "bench_agent",
    "bench_map_houses",
    "bench_planner",
    "bench_mapping",
    "bench_occupancy",
    "bench_sim",
    "bench_env",
)
HEADER = (
    "| what | median [spread] | from CPU time | ratio to the reference measured in the same run | target |",
    "| --- | --- | --- | --- | --- |",
)


class ResultsError(ValueError):
    """A results file that cannot be rendered (names the file and the field)."""


def number(v: float) -> str:
    """Three significant figures, thousands separated."""
    a = abs(v)
    if a >= 1000:
        return f"{v:,.0f}"
    if a >= 100:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    if a >= 1:
        return f"{v:.2f}"
    return f"{v:.3g}"


def render_row(row: dict[str, Any], source: str) -> str:
    for key in ("what", "value", "unit"):
        if key not in row:
            raise ResultsError(f"{source}: a readme row lacks {key!r}: {row}")
    unit = row["unit"]
    figure = f"{number(row['value'])} {unit}"
    if "low" in row and "high" in row:
        figure += f" [{number(row['low'])}-{number(row['high'])}]"
    cpu = f"{number(row['cpu'])} {unit}" if "cpu" in row else ""
    ratio = ""
    if "ratio" in row:
        ratio = f"{row['ratio']:.2f}x"
        if "reference" in row:
            ratio += f" {row['reference']}"
    target = row.get("target", "")
    if target and "met" in row:
        target += ": met" if row["met"] else ": NOT met"
    cells = [row["what"], figure, cpu, ratio, target]
    return "| " + " | ".join(c.replace("|", "/") for c in cells) + " |"


def load_results(directory: Path) -> list[tuple[str, dict[str, Any]]]:
    """(name, result) of every results file with README rows, in table order."""
    found = []
    for path in sorted(directory.glob("*.json")):
        try:
            result = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise ResultsError(f"{path}: not JSON ({err})") from None
        if not isinstance(result, dict) or not result.get("readme"):
            continue
        if result.get("quick"):
            raise ResultsError(f"{path}: a --quick run (field 'quick'); rerun without --quick for the README")
        if "command" not in result:
            raise ResultsError(f"{path}: no 'command' field (the command that wrote it)")
        found.append((path.stem, result))
    rank = {name: k for k, name in enumerate(ORDER)}
    return sorted(found, key=lambda item: (rank.get(item[0], len(ORDER)), item[0]))


def render(results: list[tuple[str, dict[str, Any]]]) -> str:
    """The block between (and including) the markers."""
    lines = [BEGIN, *HEADER]
    for name, result in results:
        lines += [render_row(row, f"{name}.json") for row in result["readme"]]
    lines.append("")
    lines.append("Each row comes from `benchmarks/results/<name>.json`, written by:")
    for name, result in results:
        m = result.get("machine", {})
        where = ", ".join(
            str(x)
            for x in (
                m.get("cpu"),
                f"{m['cpus']} CPUs" if m.get("cpus") else None,
                f"load {m['load_1min']}" if m.get("load_1min") is not None else None,
                m.get("date"),
            )
            if x
        )
        lines.append(f"- `{name}`: `{result['command']}`" + (f" ({where})" if where else ""))
    lines.append(END)
    return "\n".join(lines)


def readme_block(text: str, source: str = "README.md") -> tuple[int, int]:
    """Start and end offsets of the marked block in the README text."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise ResultsError(f"{source}: no benchmark block (a line {BEGIN!r} ... {END!r})")
    return start, end + len(END)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=RESULTS, help="folder of the benchmarks' JSON")
    parser.add_argument("--readme", type=Path, default=README)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="rewrite the README's block")
    mode.add_argument("--check", action="store_true", help="exit 1 when the README's block is stale")
    args = parser.parse_args(argv)
    try:
        block = render(load_results(args.results))
        if not (args.write or args.check):
            print(block)
            return 0
        text = args.readme.read_text()
        start, end = readme_block(text, str(args.readme))
    except (ResultsError, OSError) as err:
        print(f"render_readme: {err}", file=sys.stderr)
        return 2
    if args.check:
        if text[start:end] != block:
            print(
                f"render_readme: {args.readme} is stale; run benchmarks/render_readme.py --write",
                file=sys.stderr,
            )
            return 1
        return 0
    args.readme.write_text(text[:start] + block + text[end:])
    print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
