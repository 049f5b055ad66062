"""Geodesic distances on the navigable grid: open-space accuracy, a detour through a gap, unreachable."""

from __future__ import annotations

import math

import numpy as np
import pytest

from igv.mapping.geodesic import OPEN_SPACE_ERROR_BOUND, geodesic_distance, geodesic_path

RES = 0.05


def test_open_space_error_against_euclidean_is_below_two_percent() -> None:
    n = 161  # 8 m x 8 m, every direction and distances 1 m .. 5.6 m from the centre
    free = np.ones((n, n), dtype=bool)
    dist = geodesic_distance(free, [[80, 80]], RES)
    rows, cols = np.mgrid[0:n, 0:n]
    euclid = RES * np.hypot(rows - 80, cols - 80)
    far = euclid >= 1.0
    rel = dist[far] / euclid[far] - 1.0
    assert rel.min() >= -1e-6  # never shorter than the straight line
    assert rel.max() < 0.02
    assert rel.max() <= OPEN_SPACE_ERROR_BOUND + 1e-6  # the documented bound (1.31 %) holds ...
    assert rel.max() > 0.9 * OPEN_SPACE_ERROR_BOUND  # ... and is reached, so it is the right bound
    assert OPEN_SPACE_ERROR_BOUND < 0.02


def test_multiple_sources_give_the_nearest() -> None:
    free = np.ones((40, 60), dtype=bool)
    sources = np.array([[5, 5], [30, 50]])
    both = geodesic_distance(free, sources, RES)
    each = [geodesic_distance(free, s[None], RES) for s in sources]
    np.testing.assert_array_equal(both, np.minimum(*each))


def test_wall_with_a_gap_gives_the_detour_length() -> None:
    # Wall in column 60 except the gap rows 80..84. Start and goal lie above the gap's top corner at 45 deg.
    n = 121
    free = np.ones((n, n), dtype=bool)
    free[:80, 60] = False
    free[85:, 60] = False
    start, goal = (40, 20), (40, 100)
    # Hand computed: the taut string runs from the start to the wall's corner (row 79.5, col 59.5), across
    # the wall's 1-cell thickness and on to the goal: 2 * hypot(39.5, 39.5) + 1 cells.
    taut = RES * (2.0 * math.hypot(39.5, 39.5) + 1.0)
    straight = RES * 80.0
    d = geodesic_distance(free, [start], RES)[goal]
    assert d > straight * 1.3  # the wall is not crossed
    assert taut <= d <= taut * 1.02  # cell-centre paths cannot cut the corner; 45 deg legs are exact
    path = geodesic_path(free, start, goal, RES)
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    steps = np.diff(path, axis=0)
    assert np.abs(steps).max() <= 3
    np.testing.assert_allclose(RES * np.hypot(steps[:, 0], steps[:, 1]).sum(), d, rtol=1e-5)
    assert np.all(free[path[:, 0], path[:, 1]])
    assert np.any((path[:, 1] >= 59) & (path[:, 1] <= 61) & (path[:, 0] >= 79))  # through the gap


def test_diagonal_moves_do_not_cut_corners() -> None:
    # Two blocked cells touching at a corner: the diagonal between the free cells is not a move.
    free = np.ones((2, 2), dtype=bool)
    free[0, 1] = free[1, 0] = False
    dist = geodesic_distance(free, [[0, 0]], RES)
    assert np.isinf(dist[1, 1])


def test_unreachable_cells_are_inf() -> None:
    free = np.ones((20, 20), dtype=bool)
    free[:, 10] = False
    dist = geodesic_distance(free, [[3, 3]], RES)
    assert np.all(np.isinf(dist[:, 10:]))
    assert np.all(np.isfinite(dist[:, :10]))
    assert geodesic_path(free, (3, 3), (3, 15), RES).shape == (0, 2)


def test_bad_sources_name_the_index() -> None:
    free = np.ones((10, 10), dtype=bool)
    free[5, 5] = False
    with pytest.raises(ValueError, match=r"sources\[1\].*outside"):
        geodesic_distance(free, [[0, 0], [10, 2]], RES)
    with pytest.raises(ValueError, match=r"sources\[2\].*blocked"):
        geodesic_distance(free, [[0, 0], [1, 1], [5, 5]], RES)
    with pytest.raises(ValueError, match="sources"):
        geodesic_distance(free, [[0, 0, 0]], RES)
    with pytest.raises(ValueError, match="resolution"):
        geodesic_distance(free, [[0, 0]], 0.0)
    with pytest.raises(ValueError, match="free"):
        geodesic_distance(np.ones((3, 3, 3)), [[0, 0]], RES)
    with pytest.raises(ValueError, match="goal"):
        geodesic_path(free, (0, 0), (5, 5), RES)
