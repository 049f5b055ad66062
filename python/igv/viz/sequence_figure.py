"""The multi-day plot: SR and SPL of every method against the index of the search in its sequence.

Input: ``summary["sequence"]`` of ``igv report`` (``bench.report.summarise_sequences``). One row of two
panels (SR, SPL) per relocation level; error bars are the 95% bootstrap intervals, none for a point over
fewer than ``MIN_PAIRS`` sequences (as in the other report plots). The static and the updated IGV-RRT
are drawn thick, so the gap that the issue's target is about stands out.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from igv.bench.stats import MIN_PAIRS, error_bar_end


def plot_sequence_index(seq: dict[str, Any], path: str | Path) -> Path:
    """Writes the PNG at ``path``; returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    levels = list(seq["levels"])
    fig, axes = plt.subplots(len(levels), 2, figsize=(11, 4.2 * len(levels)), squeeze=False)
    thick = {seq["static"], seq["updated"]}
    for row, level in enumerate(levels):
        entry = seq["levels"][level]
        x = np.array(entry["indices"], dtype=float)
        names = list(entry["methods"])
        for ax, metric in zip(axes[row], ("sr", "spl"), strict=True):
            for k, name in enumerate(names):
                cells = [entry["methods"][name].get(str(i)) for i in entry["indices"]]
                shift = 0.04 * (k - 0.5 * (len(names) - 1))  # side by side: the bars stay readable
                plot_percent_with_ci(ax, x + shift, cells, metric, label=name, thick=name in thick)
            ax.set_xticks(x, [f"{int(v)}" for v in x])
            ax.set_xlabel("search index in the sequence (changes accumulate)")
            ax.set_ylabel(f"{metric.upper()} (%)")
            ax.set_ylim(-2, 102)
            ax.set_title(
                f"relocation {level}, {entry['sequences']} sequences: {metric.upper()} "
                f"(95% CI; none for n < {MIN_PAIRS})",
                fontsize=9,
            )
        axes[row][1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_percent_with_ci(ax, x, cells: list[dict[str, Any] | None], metric: str, label: str, thick: bool):
    """One method's line on ``ax``: ``100 * mean`` of ``metric`` at each ``x`` with its 95% interval as
    error bars (none where ``error_bar_end`` gives none); a ``None`` cell (no runs there) is a gap."""
    mean = np.array([100 * c[metric]["mean"] if c else np.nan for c in cells])
    lo = np.array([100 * error_bar_end(c[metric], "lo") if c else np.nan for c in cells])
    hi = np.array([100 * error_bar_end(c[metric], "hi") if c else np.nan for c in cells])
    ax.errorbar(
        x,
        mean,
        yerr=[mean - lo, hi - mean],
        marker="o",
        capsize=2,
        label=label,
        linewidth=2.5 if thick else 1.2,
    )
