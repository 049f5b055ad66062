"""The mapping figure: occupancy, explored mask, VLM score map and IGM side by side (``igv demo --mapping``).

Every panel is drawn in world metres (x right, y up; grid row = y index, so ``origin="lower"``) with the
robot's trajectory on top, so the layers can be compared cell for cell. The figure takes plain arrays
(:class:`MappingLayers`), whoever produced them: the demo sweep (``igv.runs.demo``) fills one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from igv.viz import save_figure

UNKNOWN_GREY = 0.6


@dataclass
class MappingLayers:
    """Copies of the map layers after a run (arrays are (H, W) on ``grid``), with the robot's path."""

    grid: Any  # igv._core.mapping.Grid2D (origin_x, origin_y, resolution, width, height, cell_to_world)
    occupancy: np.ndarray  # int8: -1 unknown, 0 free, 1 occupied
    frontiers: np.ndarray  # (N, 2) int32 (row, col)
    explored: np.ndarray  # uint8 M_exp
    vlm_confidence: np.ndarray  # float32 C_t
    vlm_value: np.ndarray  # float32 V_t
    igm_mass: np.ndarray  # float64 P(x), sums to 1
    igm_entropy: np.ndarray  # float64 h(x) = -P log2 P
    best_mode: tuple[float, float] | None  # the IGM's best unexplored mode
    trajectory: np.ndarray  # (N, 3) robot (x, y, yaw)
    v_obs: np.ndarray  # (N,) per-frame VLM observation score (eq. 6)
    last_rgb: np.ndarray  # (H, W, 3) uint8, the final camera frame


def _extent(grid) -> tuple[float, float, float, float]:
    x0, y0 = grid.origin_x, grid.origin_y
    return (x0, x0 + grid.width * grid.resolution, y0, y0 + grid.height * grid.resolution)


def occupancy_rgb(occupancy: np.ndarray) -> np.ndarray:
    """(H, W, 3) float: unknown grey, free white, occupied black."""
    rgb = np.full(occupancy.shape + (3,), UNKNOWN_GREY)
    rgb[occupancy == 0] = 1.0
    rgb[occupancy == 1] = 0.0
    return rgb


def save_mapping_figure(layers: MappingLayers, path: Path, title: str = "") -> Path:
    """Writes the four-panel PNG (plus the last camera frame) to ``path`` and returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    extent = _extent(layers.grid)
    fig, axes = plt.subplots(1, 5, figsize=(24, 4.6), gridspec_kw={"width_ratios": [1, 1, 1, 1, 0.75]})
    traj = layers.trajectory

    def finish(ax, name: str) -> None:
        ax.plot(traj[:, 0], traj[:, 1], "-", color="tab:orange", lw=1.2)
        ax.plot(traj[-1, 0], traj[-1, 1], "o", color="tab:orange", ms=5)
        ax.set_title(name)
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal")

    ax = axes[0]
    ax.imshow(occupancy_rgb(layers.occupancy), origin="lower", extent=extent, interpolation="nearest")
    if len(layers.frontiers):
        centres = layers.grid.cell_to_world(np.ascontiguousarray(layers.frontiers, dtype=np.int32))
        ax.plot(centres[:, 0], centres[:, 1], ".", color="tab:blue", ms=1.5, label="frontier")
        ax.legend(loc="upper right", fontsize=7)
    finish(ax, "Occupancy (OctoMap, 0.1-1.5 m band)")
    ax.set_ylabel("y (m)")

    ax = axes[1]
    ax.imshow(layers.explored, origin="lower", extent=extent, cmap="Greens", vmin=0, vmax=1.4)
    finish(ax, "Explored mask M_exp")

    ax = axes[2]
    value = np.ma.masked_where(layers.vlm_confidence <= 0, layers.vlm_value)
    ax.set_facecolor((UNKNOWN_GREY,) * 3)
    im = ax.imshow(
        value, origin="lower", extent=extent, cmap="viridis", vmin=0.0, vmax=max(1e-6, value.max())
    )
    fig.colorbar(im, ax=ax, fraction=0.04, label="V_t")
    finish(ax, "VLM score map V_t (eqs. 7-9)")

    ax = axes[3]
    unexplored_entropy = np.where(layers.explored > 0, 0.0, layers.igm_entropy)  # eq. 11 summand
    im = ax.imshow(unexplored_entropy, origin="lower", extent=extent, cmap="magma")
    fig.colorbar(im, ax=ax, fraction=0.04, label="1[x not in M_exp] h(x)")
    if layers.best_mode is not None:
        ax.plot(*layers.best_mode, "*", color="cyan", ms=12, label="best unexplored mode")
        ax.legend(loc="upper right", fontsize=7)
    finish(ax, "IGM entropy, unexplored (eqs. 3, 11)")

    ax = axes[4]
    ax.imshow(layers.last_rgb)
    ax.set_title("last camera frame")
    ax.axis("off")

    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
