"""Top-down figure of a scene graph (``igv prior show``): room polygons labelled by type,
anchor boxes coloured by category with labels, support (``on``) edges as arrows."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from igv.scene_graph.graph import SceneGraph


def category_colours(categories: list[str]) -> dict[str, tuple[float, float, float, float]]:
    """A stable colour per category (sorted names over tab20, cycling)."""
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    return {c: cmap(i % 20) for i, c in enumerate(sorted(set(categories)))}


def plot_scene_graph(graph: SceneGraph, out: str | Path, title: str | None = None, dpi: int = 150) -> Path:
    """Write the figure as PNG; returns its path. Works for a graph with no rooms or no anchors."""
    return plot_scene_graphs([graph], out, [title] if title else None, dpi=dpi)


def plot_scene_graphs(
    graphs: list[SceneGraph],
    out: str | Path,
    titles: list[str] | None = None,
    suptitle: str | None = None,
    dpi: int = 150,
) -> Path:
    """Several scene graphs side by side on shared axes limits and category colours (e.g. a prior built
    from a bag beside the one built from the simulator's index); writes a PNG and returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not graphs:
        raise ValueError("plot_scene_graphs needs at least one graph")
    if titles is not None and len(titles) != len(graphs):
        raise ValueError(f"{len(titles)} titles for {len(graphs)} graphs")
    fig, axes = plt.subplots(1, len(graphs), figsize=(9 * len(graphs), 9), squeeze=False)
    colours = category_colours([a.category for g in graphs for a in g.anchors])
    for k, (ax, graph) in enumerate(zip(axes[0], graphs, strict=True)):
        draw_scene_graph(ax, graph, None if titles is None else titles[k], colours)
    if len(graphs) > 1:
        _set_limits_many(axes[0], graphs)
    if suptitle:
        fig.suptitle(suptitle, fontsize=14)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


def draw_scene_graph(ax, graph: SceneGraph, title: str | None = None, colours=None) -> None:
    """Draw one scene graph on a matplotlib axis: rooms by type, anchor boxes by category, support edges."""
    import matplotlib
    from matplotlib.patches import FancyArrowPatch, Polygon, Rectangle

    room_cmap = matplotlib.colormaps["Pastel2"]
    for k, room in enumerate(graph.rooms):
        ax.add_patch(
            Polygon(
                room.polygon,
                closed=True,
                facecolor=room_cmap(k % 8),
                edgecolor="0.3",
                alpha=0.5,
                lw=1.2,
                linestyle="-" if room.privileged else "--",
            )
        )
        cx, cy = room.polygon.mean(axis=0)
        ax.text(
            cx,
            cy,
            f"{room.type} #{room.id}",
            ha="center",
            va="center",
            fontsize=9,
            color="0.25",
            weight="bold",
        )
    colours = colours or category_colours([a.category for a in graph.anchors])
    for a in graph.anchors:
        (x0, y0), (x1, y1) = a.footprint
        ax.add_patch(
            Rectangle(
                (x0, y0),
                max(x1 - x0, 0.02),
                max(y1 - y0, 0.02),
                facecolor=colours[a.category],
                edgecolor="k",
                lw=0.6,
                alpha=0.35 + 0.6 * a.confidence,
            )
        )
        ax.text(*_label_point(a), a.category, fontsize=6, ha="left", va="top")
    # Support edges: from the supported object's centre to its support's label, so that an arrow
    # is visible even when a cup sits at the middle of its table.
    for e in graph.edges_of("on"):
        up, low = graph.anchor(e.source), graph.anchor(e.target)
        ax.add_patch(
            FancyArrowPatch(
                tuple(up.centroid[:2]),
                tuple(_label_point(low)),
                arrowstyle="-|>",
                mutation_scale=8,
                color="crimson",
                lw=0.8,
            )
        )
    _set_limits(ax, graph)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    n_on = len(graph.edges_of("on"))
    ax.set_title(
        title or f"scene graph: {len(graph.rooms)} rooms, {len(graph.anchors)} anchors, {n_on} support edges"
    )


def _label_point(a) -> np.ndarray:
    """Top-left corner of the anchor's footprint: labels of nested boxes do not collide."""
    return np.array([a.box_min[0], a.box_max[1]])


def _set_limits(ax, graph: SceneGraph) -> None:
    pts = [r.polygon for r in graph.rooms] + [np.stack([a.box_min[:2], a.box_max[:2]]) for a in graph.anchors]
    if not pts:
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
        return
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0) - 0.5, allp.max(axis=0) + 0.5
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def _set_limits_many(axes, graphs: list[SceneGraph]) -> None:
    """One x/y range over every graph, so that side-by-side panels compare position for position."""
    pts = [r.polygon for g in graphs for r in g.rooms]
    pts += [np.stack([a.box_min[:2], a.box_max[:2]]) for g in graphs for a in g.anchors]
    if not pts:
        return
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0) - 0.5, allp.max(axis=0) + 0.5
    for ax in axes:
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])


def plot_graph_change(
    before: SceneGraph,
    after: SceneGraph,
    out: str | Path,
    title: str | None = None,
    categories: list[str] | None = None,
    move_threshold: float = 0.1,
    dpi: int = 150,
) -> Path:
    """The graph before and after lifelong updates (``igv prior update --figure``): anchors that moved
    (arrow from the old to the new position), appeared (green star), lost belief (red box, label
    b_old -> b_new) or were confirmed in place (blue box); the rest grey. ``categories`` limits the
    marked anchors to those names (e.g. a sequence's targets). Writes a PNG and returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyArrowPatch, Polygon, Rectangle

    from igv.knowledge.categories import normalise_category
    from igv.scene_graph.update import diff_graphs

    diff = diff_graphs(before, after, move_threshold)
    keep = None if categories is None else {normalise_category(c) for c in categories}
    old = {a.id: a for a in before.anchors}

    def marked(a) -> bool:
        return keep is None or normalise_category(a.category) in keep

    fig, ax = plt.subplots(figsize=(10, 9))
    for room in after.rooms:
        ax.add_patch(Polygon(room.polygon, closed=True, facecolor="0.95", edgecolor="0.5", lw=1.0))
        cx, cy = room.polygon.mean(axis=0)
        ax.text(cx, cy, room.type, ha="center", va="center", fontsize=9, color="0.6")
    colour_of = {i: "crimson" for i in diff.lost_belief} | {i: "royalblue" for i in diff.confirmed}
    colour_of |= {i: "darkorange" for i in diff.moved} | {i: "seagreen" for i in diff.added}
    for a in after.anchors:
        colour = colour_of.get(a.id, "0.7") if marked(a) else "0.7"
        changed = colour != "0.7"
        (x0, y0), (x1, y1) = a.footprint
        ax.add_patch(
            Rectangle(
                (x0, y0),
                max(x1 - x0, 0.03),
                max(y1 - y0, 0.03),
                facecolor=colour,
                edgecolor="k" if changed else "0.6",
                lw=0.5,
                alpha=0.25 + 0.65 * a.belief if changed else 0.35,
            )
        )
        if changed and (a.id in diff.lost_belief or a.id in diff.confirmed):
            ax.text(x0, y1, f"{a.category} b {old[a.id].belief:.2f}->{a.belief:.2f}", fontsize=6, va="bottom")
    for i in diff.moved:
        a = after.anchor(i)
        if not marked(a):
            continue
        start, end = tuple(old[i].centroid[:2]), tuple(a.centroid[:2])
        ax.add_patch(
            FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=10, color="darkorange", lw=1.2)
        )
        ax.text(*end, f"{a.category} moved, b {a.belief:.2f}", fontsize=6, color="darkorange", va="bottom")
    for i in diff.added:
        a = after.anchor(i)
        if not marked(a):
            continue
        ax.plot(*a.centroid[:2], marker="*", color="seagreen", markersize=12, markeredgecolor="k", lw=0)
        ax.text(*a.centroid[:2], f"  {a.category} new, b {a.belief:.2f}", fontsize=6, color="seagreen")
    handles = [
        Line2D(
            [], [], marker="*", color="seagreen", lw=0, markersize=10, label=f"appeared ({len(diff.added)})"
        ),
        Line2D([], [], color="darkorange", lw=1.5, label=f"moved ({len(diff.moved)})"),
        Rectangle((0, 0), 1, 1, color="crimson", alpha=0.6, label=f"lost belief ({len(diff.lost_belief)})"),
        Rectangle((0, 0), 1, 1, color="royalblue", alpha=0.6, label=f"confirmed ({len(diff.confirmed)})"),
        Rectangle((0, 0), 1, 1, color="0.7", alpha=0.5, label="unchanged"),
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    _set_limits_many([ax], [before, after])
    if not before.anchors and not after.anchors and not after.rooms:
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    searches = len(after.history.evidence) - len(before.history.evidence)
    ax.set_title(title or f"scene graph change over {searches} search(es): box opacity = belief")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out
