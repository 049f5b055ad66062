"""The picture of one search episode: prior, live evidence, coverage, and the planner's tree."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from igv.viz import save_figure


def _extent(grid) -> list[float]:
    return [
        grid.origin_x,
        grid.origin_x + grid.width * grid.resolution,
        grid.origin_y,
        grid.origin_y + grid.height * grid.resolution,
    ]


def _targets(world, category: str) -> np.ndarray:
    return np.array([i.position[:2] for i in world.instances_of(category)]).reshape(-1, 2)


def _overlay(ax, setup, metrics) -> None:
    """Trajectory, start, and the target's location at T (the prior's belief) and at t (the truth)."""
    traj = np.asarray(metrics["trajectory"])
    category = setup.episode.object_category
    ax.plot(traj[:, 0], traj[:, 1], "-", color="white", lw=2.2, zorder=3)
    ax.plot(traj[:, 0], traj[:, 1], "-", color="tab:red", lw=1.2, zorder=4, label="trajectory")
    ax.plot(*traj[0], "o", color="tab:green", ms=7, zorder=5, label="start")
    old, new = _targets(setup.world_T, category), _targets(setup.world_t, category)
    ax.scatter(old[:, 0], old[:, 1], marker="x", s=70, color="tab:orange", zorder=6, label=f"{category} at T")
    ax.scatter(
        new[:, 0],
        new[:, 1],
        marker="*",
        s=150,
        color="gold",
        edgecolor="k",
        zorder=7,
        label=f"{category} at t",
    )


def episode_figure(setup, agent, metrics: dict, path: Path) -> Path:
    """Four panels: IGM, VLM-SM, M_exp over occupancy, tree + global graph over occupancy."""
    maps = agent.maps
    extent = _extent(maps.grid)
    fig, axes = plt.subplots(2, 2, figsize=(12, 11), constrained_layout=True)
    occupancy = maps.projection.astype(float)
    occ_rgb = np.where(occupancy[..., None] > 0, 0.15, np.where(occupancy[..., None] == 0, 0.95, 0.7))
    occ_rgb = np.repeat(occ_rgb, 3, axis=2)

    panels = [
        ("Information Gain Map P(x|o_t) (eq. 3)", np.asarray(maps.igm.mass()), "magma"),
        ("VLM score map V_t (eqs. 7-9)", np.asarray(maps.vlm.value()), "viridis"),
    ]
    for ax, (title, layer, cmap) in zip(axes[0], panels, strict=True):
        im = ax.imshow(layer, origin="lower", extent=extent, cmap=cmap)
        fig.colorbar(im, ax=ax, shrink=0.8)
        ax.set_title(title)
        _overlay(ax, setup, metrics)

    ax = axes[1, 0]
    ax.imshow(occ_rgb, origin="lower", extent=extent)
    explored = np.ma.masked_where(np.asarray(maps.explored.mask()) == 0, np.ones(maps.grid.shape))
    ax.imshow(explored, origin="lower", extent=extent, cmap="Blues", alpha=0.35, vmin=0, vmax=1.5)
    for _step, p in agent.trace.absences:
        ax.plot(*p, "s", mfc="none", mec="tab:purple", ms=10, mew=2)
    if agent.trace.absences:
        ax.plot([], [], "s", mfc="none", mec="tab:purple", label="prior location seen empty")
    ax.set_title("explored mask M_exp over the occupancy map")
    _overlay(ax, setup, metrics)

    ax = axes[1, 1]
    ax.imshow(occ_rgb, origin="lower", extent=extent)
    planner = getattr(agent.policy, "planner", None)
    if planner is None:  # a baseline without a tree: show coverage and trajectory only
        ax.set_title(f"{type(agent.policy).__name__}: trajectory")
        _overlay(ax, setup, metrics)
        return _finish(fig, setup, metrics, path)
    tree = planner.tree()
    nodes, parents = np.asarray(tree["pose"])[:, :2], np.asarray(tree["parent"])
    child = np.flatnonzero(parents >= 0)
    # One artist per layer, not one per edge: a 2,000-node tree draws in milliseconds.
    ax.add_collection(
        LineCollection(np.stack([nodes[child], nodes[parents[child]]], axis=1), colors="tab:cyan", lw=0.5)
    )
    graph = planner.graph()
    vertices, edges = np.asarray(graph["vertices"]), np.asarray(graph["edges"]).reshape(-1, 2)
    if len(edges):
        ax.add_collection(LineCollection(vertices[edges], colors="tab:blue", lw=1.0))
    if len(vertices):
        ax.plot(vertices[:, 0], vertices[:, 1], ".", color="tab:blue", ms=4, label="global graph")
    ax.plot([], [], "-", color="tab:cyan", label="RRT tree")
    ax.set_title(f"IGV-RRT tree ({len(nodes)} nodes) and global graph")
    _overlay(ax, setup, metrics)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.85)
    return _finish(fig, setup, metrics, path)


def _finish(fig, setup, metrics: dict, path: Path) -> Path:
    outcome = "success" if metrics.get("success") else f"failure ({metrics.get('failure_cause', '?')})"
    fig.suptitle(
        f"{setup.world_T.name}: find {setup.episode.object_category} — {outcome}, "
        f"SPL {metrics.get('spl', 0):.2f}, {metrics.get('steps', 0)} steps, "
        f"path {metrics.get('path_length', 0):.1f} m",
        fontsize=13,
    )
    return save_figure(fig, path)
