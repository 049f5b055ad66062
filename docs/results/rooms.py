"""SR and SPL against the number of rooms in the house (issue 15): small-house and large-house records on
one axis, so that a method that holds up in larger homes shows it.

Reads committed benchmark records (docs/results/*) and the room count of each house from the houses files
in ../shared/data (the records name a house by its index in its file); writes ``rooms.json`` (what
``render.py`` turns into the results.md table, so the check does not need ../shared) and
``sr_spl_vs_rooms.png`` here.

    .venv/bin/python docs/results/rooms.py
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[2] / "shared" / "data" / "procthor"
LEVEL = 1.0
METHODS = ("igv-rrt", "igm+vlm", "igm+explored", "igm-only", "vlfm", "frontier")
# Room-count bins (the large houses have few houses per count, so neighbouring counts are pooled).
BINS = ((2, 2), (3, 3), (4, 5), (6, 7), (8, 10))
# (records files, houses file): every record of the files at LEVEL, pooled per room count. The small houses:
# the dev protocol at today's defaults (the stop radius; all 8 methods); the large ones: the seed-0
# protocol and the seed-2 held-out run at the same defaults (independent draws of episodes).
SOURCES = (
    (("protocol_stop/results.jsonl.gz",), "houses_dev.jsonl.gz"),
    (
        ("large_protocol_stop/results.jsonl.gz", "large_heldout_stop/results.jsonl.gz"),
        "houses_large_dev.jsonl.gz",
    ),
)


def room_counts(houses_file: str) -> list[int]:
    with gzip.open(SHARED / houses_file, "rt", encoding="utf-8") as f:
        return [len(json.loads(line)["rooms"]) for line in f]


def records_by_rooms() -> tuple[dict[str, dict[int, list[dict]]], list[str]]:
    """method -> room count -> records at LEVEL; and the record files used."""
    out: dict[str, dict[int, list[dict]]] = {m: {} for m in METHODS}
    for files, houses in SOURCES:
        rooms = room_counts(houses)
        for records in files:
            for line in gzip.open(HERE / records, "rt", encoding="utf-8"):
                r = json.loads(line)
                if r["method"] in METHODS and r["relocation"] == LEVEL and r["status"] == "ok":
                    index = int(r["house"].rsplit("-", 1)[1])
                    out[r["method"]].setdefault(rooms[index], []).append(r)
    return out, [f for files, _ in SOURCES for f in files]


def summarise() -> dict:
    from igv.bench.stats import bootstrap_ci

    by_rooms, sources = records_by_rooms()
    table: dict[str, dict[str, dict]] = {}
    for method, per_count in by_rooms.items():
        table[method] = {}
        for lo, hi in BINS:
            rows = [r for n in range(lo, hi + 1) for r in per_count.get(n, [])]
            if rows:
                sr = bootstrap_ci([float(r["success"]) for r in rows], seed=0)
                spl = bootstrap_ci([float(r["spl"]) for r in rows], seed=0)
                table[method][_label(lo, hi)] = {
                    "n": len(rows),
                    "sr": {"mean": sr.mean, "lo": sr.lo, "hi": sr.hi, "n": sr.n},
                    "spl": {"mean": spl.mean, "lo": spl.lo, "hi": spl.hi, "n": spl.n},
                }
    return {"relocation": LEVEL, "sources": sources, "bins": [_label(*b) for b in BINS], "methods": table}


def _label(lo: int, hi: int) -> str:
    return str(lo) if lo == hi else f"{lo}-{hi}"


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from igv.bench.stats import MIN_PAIRS
    from igv.viz.sequence_figure import plot_percent_with_ci

    bins = summary["bins"]
    x = np.arange(len(bins), dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, metric in zip(axes, ("sr", "spl"), strict=True):
        for k, (method, cells) in enumerate(summary["methods"].items()):
            shift = 0.05 * (k - 0.5 * (len(summary["methods"]) - 1))
            plot_percent_with_ci(
                ax, x + shift, [cells.get(b) for b in bins], metric, label=method, thick=method == "igv-rrt"
            )
        ax.axvline(1.5, color="grey", linestyle=":", linewidth=1)
        ax.set_xticks(x, bins)
        ax.set_xlabel("rooms (2-3: houses_dev | 4-10: houses_large_dev, episode seeds 0 and 2)")
        ax.set_ylabel(f"{metric.upper()} (%)")
        ax.set_ylim(-2, 102)
        ax.set_title(
            f"{metric.upper()} at relocation {summary['relocation']:g} "
            f"(95% bootstrap CI; none for n < {MIN_PAIRS})",
            fontsize=9,
        )
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    missing = [h for _, h in SOURCES if not (SHARED / h).exists()]
    if missing:
        print(f"rooms.py needs the houses files {missing} in {SHARED}", file=sys.stderr)
        return 2
    summary = summarise()
    (HERE / "rooms.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    plot(summary, HERE / "sr_spl_vs_rooms.png")
    print(f"wrote {HERE / 'rooms.json'} and {HERE / 'sr_spl_vs_rooms.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
