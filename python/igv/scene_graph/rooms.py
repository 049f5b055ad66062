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

import contourpy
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


def _simplify(poly: np.ndarray, tolerance: float) -> np.ndarray:
    """Ramer-Douglas-Peucker on an open polyline (the closing vertex is handled by the caller)."""
    if len(poly) < 3:
        return poly
    a, b = poly[0], poly[-1]
    ab = b - a
    norm = np.hypot(*ab)
    rel = poly - a
    if norm > 0:
        dist = np.abs(ab[0] * rel[:, 1] - ab[1] * rel[:, 0]) / norm
    else:
        dist = np.hypot(rel[:, 0], rel[:, 1])
    k = int(np.argmax(dist))
    if dist[k] <= tolerance:
        return np.stack([a, b])
    return np.vstack([_simplify(poly[: k + 1], tolerance)[:-1], _simplify(poly[k:], tolerance)])


def room_polygon(region: np.ndarray, origin_x: float, origin_y: float, resolution: float) -> np.ndarray:
    """Outer boundary (M, 2) in world (x, y) of the largest connected part of a cell mask,
    traced at the cell edges (iso-line 0.5 between cell centres) and simplified to 1 cell."""
    padded = np.pad(region.astype(np.float64), 1)
    lines = contourpy.contour_generator(z=padded).lines(0.5)
    if not lines:
        raise ValueError("room region is empty")
    ring = max(lines, key=len)  # the outer boundary encloses the most cells, so it is the longest
    ring = ring[:-1] if np.allclose(ring[0], ring[-1]) else ring
    # Split the closed ring at its farthest vertex from the start so RDP keeps both halves.
    far = int(np.argmax(np.hypot(*(ring - ring[0]).T)))
    closed = np.vstack([ring, ring[:1]])
    simple = np.vstack([_simplify(closed[: far + 1], 1.0)[:-1], _simplify(closed[far:], 1.0)[:-1]])
    # contour coordinates are (col, row) in the padded array; cell centre = origin + (idx + 0.5) * res.
    x = origin_x + (simple[:, 0] - 1 + 0.5) * resolution
    y = origin_y + (simple[:, 1] - 1 + 0.5) * resolution
    return np.column_stack([x, y])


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
