"""The figure of the README's map-cost paragraph: per-step mapping CPU against what
each frame asks of ray casting, and against the house's size.

Drawn from benchmarks/bench_map_houses.py's JSON only (run from the repository root)::

    .venv/bin/python docs/figures/map_cost_houses.py [--results benchmarks/results/bench_map_houses.json]

Left: every replayed frame, its mapping CPU over its rays' voxel steps, with each group's medians in the
benchmark's work bins (the 3-room houses' line is the curve the matched ratio compares with). Right:
each house's median per step (bar: 10th to 90th percentile) over its navigable floor.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from igv.viz import save_figure  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parents[1] / "benchmarks" / "results" / "bench_map_houses.json"
OUT = HERE / "map_cost_houses.png"
COLOURS = {"3 rooms": "tab:blue", "4-10 rooms": "tab:red"}


def binned_medians(bins: list[dict], side: str) -> tuple[np.ndarray, np.ndarray]:
    """(median work, median cost) of the group's frames in each of the benchmark's bins that has some."""
    points = [(b[side]["work"], b[side]["cost"]) for b in bins if b[side]["frames"]]
    return np.array([w for w, _ in points]), np.array([c for _, c in points])


def draw(result: dict, out: Path = OUT) -> Path:
    houses, summary = result["houses"], result["summary"]
    fig, (frames_ax, houses_ax) = plt.subplots(1, 2, figsize=(11, 4.2))
    for group, colour in COLOURS.items():
        rows = [h for h in houses if h["group"] == group]
        if not rows:
            continue
        work = np.concatenate([h["frames"]["ray_voxels"] for h in rows]) / 1e3
        cpu = np.concatenate([h["frames"]["cpu_ms"] for h in rows])
        frames_ax.scatter(work, cpu, s=4, alpha=0.25, color=colour, label=f"{group}: {len(rows)} houses")
        medians = [h["mapping_cpu_ms"] for h in rows]
        houses_ax.errorbar(
            [h["navigable_m2"] for h in rows],
            [m["median"] for m in medians],
            yerr=[[m["median"] - m["p10"] for m in medians], [m["p90"] - m["median"] for m in medians]],
            fmt="o",
            color=colour,
            capsize=3,
            label=group,
        )
    if "matched" in summary:
        for side, group in (("small", "3 rooms"), ("large", "4-10 rooms")):
            x, y = binned_medians(summary["matched"]["bins"], side)
            frames_ax.plot(x / 1e3, y, "-", color=COLOURS[group], lw=2, label=f"{group}: median per bin")
        frames_ax.set_title(
            f"at equal ray work, 4-10 rooms cost {summary['matched']['ratio']:.2f}x the 3-room houses",
            fontsize=10,
        )
    frames_ax.set_xlabel("voxel steps of the frame's rays (thousands)")
    frames_ax.set_ylabel("mapping CPU per step (ms)")
    frames_ax.legend(fontsize=8, markerscale=3)
    rho = summary["rank_correlation"]
    houses_ax.set_title(
        f"rank correlation with area {rho['navigable_m2']:.2f}, with ray work {rho['ray_voxels']:.2f}",
        fontsize=10,
    )
    houses_ax.set_xlabel("navigable floor of the house (m2)")
    houses_ax.set_ylabel("mapping CPU per step, median (ms)")
    houses_ax.set_ylim(bottom=0)
    houses_ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=RESULTS)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    if not args.results.exists():
        raise SystemExit(f"{args.results}: no such file (run benchmarks/bench_map_houses.py --json first)")
    print(draw(json.loads(args.results.read_text()), args.out))


if __name__ == "__main__":
    main()
