"""Small 2D/3D geometry helpers for the box worlds (boxes, polygons, wall panels).

A box is ``(cx, cy, cz, sx, sy, sz, yaw)``: centre, full extents and a yaw (radians, counter-clockwise
about +z) that turns the box's x extent away from the world +x axis, the layout ``igv._core.sim.BoxWorld``
takes. Everything stands upright in the z-up world with the floor at z = 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.path import Path as MplPath

BOX_FIELDS = 7


def make_box(
    cx: float, cy: float, cz: float, sx: float, sy: float, sz: float, yaw: float = 0.0
) -> np.ndarray:
    """One box as a (7,) float64 array."""
    return np.array([cx, cy, cz, sx, sy, sz, yaw], dtype=np.float64)


def box_bottom(box: np.ndarray) -> float:
    return float(box[2] - 0.5 * box[5])


def box_top(box: np.ndarray) -> float:
    return float(box[2] + 0.5 * box[5])


def box_to_world(box: np.ndarray, local: np.ndarray) -> np.ndarray:
    """(N, 2) world xy of (N, 2) points given in a box's own frame as fractions of its half extents
    (+-1 on the footprint's edges)."""
    cx, cy, _, sx, sy, _, yaw = box
    c, s = np.cos(yaw), np.sin(yaw)
    scaled = np.asarray(local, dtype=np.float64) * 0.5 * np.array([sx, sy])
    return scaled @ np.array([[c, -s], [s, c]]).T + np.array([cx, cy])


def box_footprint(box: np.ndarray) -> np.ndarray:
    """The (4, 2) corners of a box's floor footprint, counter-clockwise."""
    return box_to_world(box, np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]))


def distance_to_footprint(box: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Exact 2D distance from (..., 2) points to a box's footprint rectangle (0 inside)."""
    cx, cy, _, sx, sy, _, yaw = box
    c, s = np.cos(yaw), np.sin(yaw)
    dx = points[..., 0] - cx
    dy = points[..., 1] - cy
    # Rotate into the box frame (inverse yaw), then the distance to an axis-aligned rectangle.
    lx = np.abs(c * dx + s * dy) - 0.5 * sx
    ly = np.abs(-s * dx + c * dy) - 0.5 * sy
    return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))


def footprints_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two boxes' footprint rectangles intersect (separating axis test on both frames)."""
    pa, pb = box_footprint(a), box_footprint(b)
    for poly in (pa, pb):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            proj_a, proj_b = pa @ axis, pb @ axis
            if proj_a.max() <= proj_b.min() or proj_b.max() <= proj_a.min():
                return False
    return True


def points_in_polygon(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Boolean mask of (N, 2) points strictly inside a (K, 2) polygon."""
    return MplPath(np.asarray(polygon, dtype=np.float64)).contains_points(
        np.asarray(points, dtype=np.float64)
    )


def polygon_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def rectilinear_rectangles(polygon: np.ndarray) -> list[tuple[float, float, float, float]]:
    """Cover a rectilinear polygon (ProcTHOR floors) with axis-aligned rectangles (x0, y0, x1, y1).

    The polygon's distinct x and y coordinates cut the plane into cells; a cell is kept when its centre
    lies inside the polygon, and runs of kept cells along x are merged, then identical runs in adjacent
    rows, so an L-shaped room becomes two rectangles rather than many.
    """
    xs = np.unique(np.round(polygon[:, 0], 6))
    ys = np.unique(np.round(polygon[:, 1], 6))
    centres = np.array(
        [
            [(xs[i] + xs[i + 1]) / 2, (ys[j] + ys[j + 1]) / 2]
            for j in range(len(ys) - 1)
            for i in range(len(xs) - 1)
        ]
    )
    if len(centres) == 0:
        return []
    inside = points_in_polygon(polygon, centres).reshape(len(ys) - 1, len(xs) - 1)
    runs_per_row = [_runs(row) for row in inside]
    rects: list[tuple[float, float, float, float]] = []
    open_rects: dict[tuple[int, int], int] = {}  # run -> index in rects of the rectangle it extends
    for j, runs in enumerate(runs_per_row):
        next_open: dict[tuple[int, int], int] = {}
        for run in runs:
            if run in open_rects:
                k = open_rects[run]
                x0, y0, x1, _ = rects[k]
                rects[k] = (x0, y0, x1, float(ys[j + 1]))
                next_open[run] = k
            else:
                rects.append((float(xs[run[0]]), float(ys[j]), float(xs[run[1]]), float(ys[j + 1])))
                next_open[run] = len(rects) - 1
        open_rects = next_open
    return rects


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index runs [i0, i1) of True values in a 1D mask."""
    runs, start = [], None
    for i, value in enumerate(mask):
        if value and start is None:
            start = i
        elif not value and start is not None:
            runs.append((start, i))
            start = None
    if start is not None:
        runs.append((start, len(mask)))
    return runs


def wall_panel_boxes(
    p0: Sequence[float],
    p1: Sequence[float],
    height: float,
    thickness: float,
    holes: Sequence[tuple[float, float, float, float]],
) -> list[np.ndarray]:
    """Boxes of a vertical wall from p0 to p1 (floor plane) with rectangular holes cut out.

    holes are (s0, s1, z0, z1): an interval along the wall (metres from p0) and a height interval. The
    wall is split into columns at every hole edge; each column keeps the height intervals no hole covers,
    and neighbouring columns with the same intervals are merged, so a door becomes two side panels and a
    lintel (the gap below the door top is what makes the doorway passable).
    """
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    if length <= 1e-9 or height <= 0:
        return []
    direction = (p1 - p0) / length
    yaw = float(np.arctan2(direction[1], direction[0]))
    clipped = [(max(0.0, s0), min(length, s1), max(0.0, z0), min(height, z1)) for s0, s1, z0, z1 in holes]
    clipped = [h for h in clipped if h[1] - h[0] > 1e-6 and h[3] - h[2] > 1e-6]
    cuts = sorted({0.0, length, *[h[0] for h in clipped], *[h[1] for h in clipped]})
    columns: list[tuple[float, float, tuple[tuple[float, float], ...]]] = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b - a <= 1e-9:
            continue
        mid = 0.5 * (a + b)
        covered = sorted((h[2], h[3]) for h in clipped if h[0] <= mid <= h[1])
        solid = _complement(covered, height)
        if columns and columns[-1][2] == solid and abs(columns[-1][1] - a) < 1e-9:
            columns[-1] = (columns[-1][0], b, solid)
        else:
            columns.append((a, b, solid))
    boxes = []
    for a, b, solid in columns:
        centre = p0 + direction * 0.5 * (a + b)
        for z0, z1 in solid:
            boxes.append(make_box(centre[0], centre[1], 0.5 * (z0 + z1), b - a, thickness, z1 - z0, yaw))
    return boxes


def _complement(intervals: list[tuple[float, float]], height: float) -> tuple[tuple[float, float], ...]:
    """The parts of [0, height] not covered by the sorted intervals."""
    solid, z = [], 0.0
    for z0, z1 in intervals:
        if z0 - z > 1e-6:
            solid.append((z, z0))
        z = max(z, z1)
    if height - z > 1e-6:
        solid.append((z, height))
    return tuple(solid)
