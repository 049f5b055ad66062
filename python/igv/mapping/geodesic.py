"""Geodesic distances and shortest paths on a 2D navigable grid (thin wrapper of ``igv._core.mapping``).

Dijkstra over a 32-connected neighbourhood (moves (dr, dc) with |dr|, |dc| <= 3, gcd 1) whose long moves
are checked cell by cell so they never cut an obstacle corner. In open space the result exceeds the
Euclidean distance by at most ``OPEN_SPACE_ERROR_BOUND`` (1.31 %) at every distance: the widest gap
between move directions is atan(1/3) = 18.4 deg and consecutive directions are Farey neighbours.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from igv import native_core

OPEN_SPACE_ERROR_BOUND = 1.0 / math.cos(0.5 * math.atan(1.0 / 3.0)) - 1.0


def geodesic_distance(
    free: np.ndarray,
    sources: np.ndarray | Sequence[Sequence[int]],
    resolution: float,
    *,
    until: Sequence[int] | None = None,
    margin: float = 0.0,
) -> np.ndarray:
    """(H, W) float32 metres from the nearest of ``sources`` ((N, 2) int (row, col)) over the cells where
    ``free`` (H, W) is true; +inf where unreachable or blocked. ValueError names a source that is off the
    grid or on a blocked cell.

    ``until`` (row, col): settle only the cells within d(until) + ``margin`` metres of the sources, each
    exactly as without ``until``, and leave +inf elsewhere (the whole reachable region when ``until`` is
    unreachable): enough for a caller that reads the field around that cell, for a fraction of the cost."""
    free_u8 = _as_mask(free)
    src = np.asarray(sources, dtype=np.int32)
    if src.size == 0:
        src = np.zeros((0, 2), dtype=np.int32)
    mapping = native_core().mapping
    if until is None:
        return mapping.geodesic_distance(free_u8, src, float(resolution))
    cell = np.asarray(until, dtype=np.int32)
    return mapping.geodesic_distance_until(free_u8, src, float(resolution), cell, float(margin))


def geodesic_path(
    free: np.ndarray, start: Sequence[int], goal: Sequence[int], resolution: float
) -> np.ndarray:
    """(M, 2) int32 waypoint cells of a shortest path from ``start`` to ``goal`` (row, col), both included;
    consecutive waypoints are at most 3 cells apart with a free straight segment between them. (0, 2)
    when the goal is unreachable."""
    return native_core().mapping.geodesic_path(
        _as_mask(free), np.asarray(start, dtype=np.int32), np.asarray(goal, dtype=np.int32), float(resolution)
    )


def _as_mask(free: np.ndarray) -> np.ndarray:
    free = np.asarray(free)
    if free.ndim != 2:
        raise ValueError(f"free must be an (H, W) navigability mask, got shape {free.shape}")
    return np.ascontiguousarray(free != 0, dtype=np.uint8)
