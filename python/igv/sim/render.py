"""Top-down figure of a world (and optionally an episode) with the start view's camera frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from igv.core.observation import CameraConfig
from igv.sim.episodes import Episode
from igv.sim.geometry import box_footprint
from igv.sim.world import FLOOR, WALL, World
from igv.viz import save_figure

ROOM_COLOURS = {"Kitchen": "#f3e3c3", "LivingRoom": "#d9ead3", "Bedroom": "#d0e0f0", "Bathroom": "#ead1dc"}


def render_topdown(
    world_T: World,
    out: str | Path,
    episode: Episode | None = None,
    world_t: World | None = None,
    camera: CameraConfig | None = None,
) -> Path:
    """Write a PNG: rooms (labelled), walls, furniture, small objects, the navigable area; with an episode
    also the start pose, the target instances before (hollow) and after (filled) relocation, and a strip
    of RGB / depth / semantic frames rendered from the start pose in world_t."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from igv.sim.camera import Camera, default_palette

    camera = camera or CameraConfig()
    world_t = world_t or world_T
    fig = plt.figure(figsize=(12, 10))
    grid = fig.add_gridspec(2, 3, height_ratios=[3.2, 1.0])
    draw_house(fig.add_subplot(grid[0, :]), world_T, episode, world_t)
    _camera_strip(fig, grid, world_t, episode, camera, Camera, default_palette)
    fig.tight_layout()
    return save_figure(fig, out)


def draw_house(
    ax, world_T: World, episode: Episode | None = None, world_t: World | None = None, labels: bool = True
) -> None:
    """The floor plan on ``ax``: rooms, walls, furniture, small objects, the navigable area at t; with an
    episode also its start pose and the target instances before (dashed) and after (filled) relocation.
    ``labels=False`` leaves out the room and furniture names (small panels)."""
    from matplotlib.patches import Polygon

    world_t = world_t or world_T
    g = world_T.grid
    extent = (
        g.origin_x,
        g.origin_x + g.width * g.resolution,
        g.origin_y,
        g.origin_y + g.height * g.resolution,
    )
    for room in world_T.rooms:
        ax.add_patch(
            Polygon(
                room.polygon,
                closed=True,
                facecolor=ROOM_COLOURS.get(room.room_type, "#eeeeee"),
                edgecolor="none",
                zorder=0,
            )
        )
        if not labels:
            continue
        c = room.polygon.mean(axis=0)
        ax.text(
            c[0],
            c[1],
            f"{room.room_type}\n{room.id}",
            ha="center",
            va="center",
            fontsize=9,
            color="#555555",
            zorder=1,
        )
    nav = np.ma.masked_where(~world_t.navigable, np.ones(world_t.grid.shape))
    ax.imshow(nav, origin="lower", extent=extent, cmap="Greens", vmin=0, vmax=3, alpha=0.35, zorder=1)
    targets_t = {i.id for i in world_t.instances_of(episode.object_category)} if episode else set()
    for inst in world_T.instances:
        if inst.category == FLOOR:
            continue
        small = inst.parent is not None
        for box in inst.boxes:
            if inst.category == WALL:
                # Lintels above doors and panels above/below windows do not block: drawn light, so the
                # doorways show as gaps.
                blocking = box[2] - 0.5 * box[5] < world_T.navigation.robot_height
                style = dict(
                    facecolor="#333333" if blocking else "#bbbbbb",
                    edgecolor="none",
                    zorder=3 if blocking else 2,
                )
            elif small:
                style = dict(facecolor="#e69138", edgecolor="#7f4f1e", linewidth=0.5, zorder=5)
            else:
                style = dict(facecolor="#b7b7b7", edgecolor="#666666", linewidth=0.6, zorder=2)
            if inst.id in targets_t:
                style = dict(facecolor="none", edgecolor="#cc0000", linewidth=1.5, linestyle="--", zorder=6)
            ax.add_patch(Polygon(box_footprint(box), closed=True, **style))
        if labels and not small and inst.category not in (WALL, "Painting"):
            ax.text(
                inst.boxes[0, 0],
                inst.boxes[0, 1],
                inst.category,
                fontsize=6,
                ha="center",
                va="center",
                zorder=4,
            )
    if episode is not None:
        for inst in world_t.instances_of(episode.object_category):
            ax.add_patch(
                Polygon(
                    box_footprint(inst.boxes[0]),
                    closed=True,
                    facecolor="#cc0000",
                    edgecolor="#660000",
                    zorder=7,
                )
            )
        for rel in episode.relocations:
            if rel["distractor"]:
                continue
            a, b = np.array(rel["from_box"][:2]), np.array(rel["to_box"][:2])
            ax.annotate(
                "", xy=b, xytext=a, arrowprops=dict(arrowstyle="->", color="#cc0000", lw=1.2), zorder=7
            )
        x, y = episode.start_position[:2]
        yaw = episode.start_yaw
        ax.plot([x], [y], marker="o", color="#1155cc", markersize=9, zorder=8)
        ax.annotate(
            "",
            xy=(x + 0.6 * np.cos(yaw), y + 0.6 * np.sin(yaw)),
            xytext=(x, y),
            arrowprops=dict(arrowstyle="->", color="#1155cc", lw=2),
            zorder=8,
        )
        ax.set_title(
            f"{world_T.name}: find {episode.object_category} (dashed: at T, filled: at t, "
            f"relocation {episode.relocation_level}); start geodesic "
            f"{episode.info.get('geodesic_distance', float('nan')):.2f} m"
        )
    else:
        ax.set_title(world_T.name)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _camera_strip(
    fig, grid, world: World, episode: Episode | None, config: CameraConfig, camera_cls, palette_fn
) -> None:
    """RGB, depth and semantic frames from the episode start (or the first navigable cell)."""
    if episode is not None:
        x, y = episode.start_position[:2]
        yaw = episode.start_yaw
    else:
        rows, cols = np.nonzero(world.navigable)
        if len(rows) == 0:
            return
        x, y = world.grid.cell_to_world(np.array([[rows[len(rows) // 2], cols[len(rows) // 2]]], np.int32))[0]
        yaw = 0.0
    cam = camera_cls(world.box_world, config)
    frame = cam.render(cam.pose_from_robot(float(x), float(y), float(yaw)))
    palette = palette_fn(len(world.categories))
    rgb = cam.render_rgb(frame["category"], frame["depth"], palette)
    panels = [
        ("RGB (by category, shaded)", rgb, {}),
        (
            "depth (m)",
            frame["depth"],
            {"cmap": "viridis", "vmin": config.min_depth, "vmax": config.max_depth},
        ),
        (
            "semantics (category id)",
            np.ma.masked_less(frame["category"], 0),
            {"cmap": "tab20", "interpolation": "nearest"},
        ),
    ]
    for k, (title, image, kw) in enumerate(panels):
        ax = fig.add_subplot(grid[1, k])
        ax.imshow(image, **kw)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    cats = sorted({int(c) for c in np.unique(frame["category"]) if c >= 0})
    fig.text(0.5, 0.01, "in view: " + ", ".join(world.categories[c] for c in cats), ha="center", fontsize=8)
