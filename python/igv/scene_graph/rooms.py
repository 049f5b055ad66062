"""Rooms from an explored 2D map, for data without room labels (Gibson).

Doors and narrow passages are where free space is thin, so rooms are the "wide" parts of free
space grown back over the thin parts:

1. Euclidean distance transform of the free mask (metres to the nearest non-free cell; the map
   border counts as non-free).
2. Cores = free cells farther than ``door_width / 2`` from any obstacle. A door or passage
   narrower than ``door_width`` has no core cell, so it separates the cores of the rooms it
   joins. Cores smaller than ``min_core_area`` (a wide spot in a corridor, a gap between two
   pieces of furniture) are dropped.
3. Each core component is a room seed; seeds grow back over the free cells in simultaneous
   4-connected wavefronts (a geodesic Voronoi partition, i.e. a watershed of the geodesic
   distance), so a door is split at its middle between the two rooms.
4. Free components that no seed reaches (free space thinner than a door everywhere, e.g. a
   closet) become their own room when at least ``min_core_area`` large.

Limitation: a corridor narrower than ``door_width`` has no core and is shared out among the
rooms it connects instead of being a room of its own.

Cells are (row, col) with row = y index, as everywhere in igv (``cpp/igv/mapping/grid2d.hpp``).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from igv.scene_graph.graph import Room

_CROSS = ndimage.generate_binary_structure(2, 1)


def _check_mask(free_mask: np.ndarray, resolution: float) -> np.ndarray:
    mask = np.asarray(free_mask)
    if mask.ndim != 2:
        raise ValueError(f"free_mask must be a (H, W) bool array, got shape {mask.shape}")
    if mask.dtype != np.bool_:
        raise ValueError(f"free_mask must be a (H, W) bool array, got dtype {mask.dtype}")
    if not (np.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a finite value > 0 (m per cell), got {resolution}")
    return mask


def _grow(labels: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Simultaneous wavefront growth of positive labels into unlabelled free cells; a cell
    reached by two fronts in the same step takes the larger label (deterministic)."""
    labels = labels.copy()
    while True:
        grown = ndimage.grey_dilation(labels, footprint=_CROSS, mode="constant", cval=0)
        frontier = free & (labels == 0) & (grown > 0)
        if not frontier.any():
            return labels
        labels[frontier] = grown[frontier]


def segment_rooms(
    free_mask: np.ndarray, resolution: float, *, door_width: float = 1.0, min_core_area: float = 0.5
) -> np.ndarray:
    """Room label per cell (H, W) int32: 0..R-1 for rooms, -1 for non-free or unassigned cells.

    ``door_width`` (m): passages narrower than this separate rooms (default 1.0 m, wider than
    standard 0.7-0.9 m interior doors). ``min_core_area`` (m^2): smaller wide regions are not
    rooms of their own. Labels are numbered in raster order of their seeds.
    """
    free = _check_mask(free_mask, resolution)
    if not (np.isfinite(door_width) and door_width > 0):
        raise ValueError(f"door_width must be a finite value > 0 (m), got {door_width}")
    if not (np.isfinite(min_core_area) and min_core_area >= 0):
        raise ValueError(f"min_core_area must be a finite value >= 0 (m^2), got {min_core_area}")
    if not free.any():
        return np.full(free.shape, -1, dtype=np.int32)
    # Pad so that the map border acts as an obstacle.
    clearance = ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1] * resolution
    cores, n = ndimage.label(free & (clearance > door_width / 2), structure=_CROSS)
    min_cells = min_core_area / resolution**2
    sizes = ndimage.sum_labels(np.ones_like(cores), cores, index=np.arange(1, n + 1))
    keep = np.zeros(n + 1, dtype=bool)
    keep[1:] = sizes >= min_cells
    cores = np.where(keep[cores], cores, 0)
    labels = _grow(cores, free)
    # Free components with no seed become rooms when large enough.
    orphans, n_orphans = ndimage.label(free & (labels == 0), structure=_CROSS)
    next_label = int(labels.max()) + 1
    for k in range(1, n_orphans + 1):
        region = orphans == k
        if region.sum() >= min_cells:
            labels[region] = next_label
            next_label += 1
    return _renumber(labels)


def _renumber(labels: np.ndarray) -> np.ndarray:
    """Positive labels -> 0..R-1 in order of first appearance (raster order); 0 -> -1."""
    flat = labels.ravel()
    present = flat[flat > 0]
    _, first = np.unique(present, return_index=True)
    order = present[np.sort(first)]
    lut = np.full(int(labels.max()) + 1, -1, dtype=np.int32)
    lut[order] = np.arange(len(order), dtype=np.int32)
    return lut[labels]


def _boundary_edges(region: np.ndarray) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Directed cell-side edges between region and non-region cells, oriented so that the region
    lies on the left (counter-clockwise outer boundary). Vertices are cell corners (row, col)."""
    r = np.pad(region, 1)
    inside = r[1:-1, 1:-1]
    edges = []
    # (neighbour offset (drow, dcol), start corner, end corner) relative to cell (row, col).
    sides = (
        ((-1, 0), (0, 0), (0, 1)),
        ((0, 1), (0, 1), (1, 1)),
        ((1, 0), (1, 1), (1, 0)),
        ((0, -1), (1, 0), (0, 0)),
    )
    for (dr, dc), (sr, sc), (er, ec) in sides:
        neighbour = r[1 + dr : r.shape[0] - 1 + dr, 1 + dc : r.shape[1] - 1 + dc]
        rows, cols = np.nonzero(inside & ~neighbour)
        edges += [
            ((int(i) + sr, int(j) + sc), (int(i) + er, int(j) + ec)) for i, j in zip(rows, cols, strict=True)
        ]
    return edges


def _trace_loops(edges: list[tuple[tuple[int, int], tuple[int, int]]]) -> list[list[tuple[int, int]]]:
    """Chains directed edges into closed loops (each edge used once). At a corner shared by two
    diagonal cells the left-most turn is taken, so touching regions stay separate loops."""
    outgoing: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for a, b in edges:
        outgoing.setdefault(a, []).append(b)
    loops = []
    for start in list(outgoing):
        while outgoing.get(start):
            loop, cur = [start], outgoing[start].pop()
            while cur != start:
                options = outgoing[cur]
                if len(options) > 1:
                    # Incoming direction (drow, dcol); with x = col, y = row its left turn is (dcol, -drow).
                    drow, dcol = cur[0] - loop[-1][0], cur[1] - loop[-1][1]
                    left = (cur[0] + dcol, cur[1] - drow)
                    nxt = left if left in options else options[0]
                    options.remove(nxt)
                else:
                    nxt = options.pop()
                loop.append(cur)
                cur = nxt
            loops.append(loop)
    return loops


def _signed_area(loop: np.ndarray) -> float:
    x, y = loop[:, 1], loop[:, 0]  # (row, col) -> (x = col, y = row)
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _drop_collinear(loop: np.ndarray) -> np.ndarray:
    prev, nxt = np.roll(loop, 1, axis=0), np.roll(loop, -1, axis=0)
    d1, d2 = loop - prev, nxt - loop
    turn = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return loop[turn != 0]


def room_polygon(region: np.ndarray, origin_x: float, origin_y: float, resolution: float) -> np.ndarray:
    """Outer boundary (M, 2) in world (x, y) of a cell mask, traced exactly along cell edges (so
    its area equals the cells' area for a region without holes) with collinear vertices removed.
    For a region in several parts, the part with the largest outer boundary area."""
    loops = [
        np.asarray(loop, dtype=np.float64) for loop in _trace_loops(_boundary_edges(np.asarray(region, bool)))
    ]
    if not loops:
        raise ValueError("room region is empty")
    outer = _drop_collinear(max(loops, key=_signed_area))  # holes are clockwise (negative area)
    # Corner (row, col) of the grid lies at world (origin_x + col * res, origin_y + row * res).
    return np.column_stack([origin_x + outer[:, 1] * resolution, origin_y + outer[:, 0] * resolution])


def rooms_from_labels(
    labels: np.ndarray, origin_x: float, origin_y: float, resolution: float, room_type: str = "room"
) -> list[Room]:
    """One segmented :class:`Room` per label of :func:`segment_rooms` (type ``room_type``:
    segmentation gives no room types)."""
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"labels must be (H, W) int, got shape {labels.shape}")
    rooms = []
    for k in range(int(labels.max()) + 1 if labels.size else 0):
        region = labels == k
        if region.any():
            polygon = room_polygon(region, origin_x, origin_y, resolution)
            rooms.append(Room(id=k, type=room_type, polygon=polygon, source="segmented"))
    return rooms
