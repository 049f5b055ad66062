"""Hand-built box worlds for the simulator tests (rooms from rectangles, walls on their outline)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from igv.sim.geometry import make_box, wall_panel_boxes
from igv.sim.world import FLOOR, WALL, Instance, Room, World

CATEGORIES = [FLOOR, WALL, "Table", "Vase", "Book"]


def shared_data() -> Path:
    root = Path(__file__).resolve().parents[2]
    return Path(os.environ.get("IGV_SHARED_DATA", root.parent / "shared" / "data"))


def build_world(
    floors: list[tuple[float, float, float, float]],
    walls: list[tuple[tuple, tuple]],
    objects: list[tuple[str, np.ndarray, int | None]],
    name: str = "test",
    polygon: list[tuple[float, float]] | None = None,
) -> World:
    """floors: (x0, y0, x1, y1) rectangles of one room; walls: (p0, p1) 2.5 m high, 0.1 m thick;
    objects: (category, box, parent index into objects or None)."""
    x0, y0, x1, y1 = floors[0]
    polygon = np.array(
        polygon if polygon is not None else [(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=float
    )
    instances = [
        Instance(
            0,
            FLOOR,
            np.array(
                [make_box(0.5 * (a + c), 0.5 * (b + d), -0.025, c - a, d - b, 0.05) for a, b, c, d in floors]
            ),
            "room|0",
        )
    ]
    for p0, p1 in walls:
        instances.append(
            Instance(len(instances), WALL, np.array(wall_panel_boxes(p0, p1, 2.5, 0.1, [])), "room|0")
        )
    first = len(instances)
    for category, box, parent in objects:
        instances.append(
            Instance(
                len(instances),
                category,
                np.asarray(box, dtype=np.float64)[None],
                "room|0",
                None if parent is None else first + parent,
                f"{category}-{len(instances)}",
            )
        )
    return World(name, list(CATEGORIES), instances, [Room("room|0", "LivingRoom", polygon)])


def outline(points: list[tuple[float, float]]) -> list[tuple[tuple, tuple]]:
    return [(points[i], points[(i + 1) % len(points)]) for i in range(len(points))]


def corridor(blocked: bool = False) -> World:
    """10 m x 1.2 m corridor along +x with a vase on a table at the far end (a full wall at x = 5 when
    blocked)."""
    walls = outline([(0, 0), (10, 0), (10, 1.2), (0, 1.2)])
    if blocked:
        walls.append(((5.0, 0.0), (5.0, 1.2)))
    table = make_box(9.5, 0.6, 0.35, 0.6, 0.6, 0.7)
    vase = make_box(9.5, 0.6, 0.85, 0.2, 0.2, 0.3)
    return build_world([(0, 0, 10, 1.2)], walls, [("Table", table, None), ("Vase", vase, 0)], "corridor")


def l_room() -> World:
    """An L: x in [0, 4] x y in [0, 1.5] plus x in [2.5, 4] x y in [1.5, 5]; a vase on a table in the top."""
    corners = [(0, 0), (4, 0), (4, 5), (2.5, 5), (2.5, 1.5), (0, 1.5)]
    walls = outline(corners)
    table = make_box(3.25, 4.6, 0.35, 0.6, 0.5, 0.7)
    vase = make_box(3.25, 4.6, 0.85, 0.2, 0.2, 0.3)
    return build_world(
        [(0, 0, 4, 1.5), (2.5, 1.5, 4, 5)],
        walls,
        [("Table", table, None), ("Vase", vase, 0)],
        "L",
        polygon=corners,
    )
