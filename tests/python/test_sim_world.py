"""World geometry: box helpers, floor decomposition, wall holes, the navigable grid, geodesics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from igv.sim.geometry import (
    box_footprint,
    distance_to_footprint,
    make_box,
    points_in_polygon,
    polygon_area,
    rectilinear_rectangles,
    wall_panel_boxes,
)
from igv.sim.world import FLOOR, Instance, World
from sim_test_worlds import CATEGORIES, build_world


def test_distance_to_rotated_footprint_matches_dense_sampling():
    rng = np.random.default_rng(3)
    box = make_box(1.0, -0.5, 0.3, 1.2, 0.4, 0.6, 0.7)
    # Dense samples of the footprint rectangle, rotated by hand.
    u, v = np.meshgrid(np.linspace(-0.6, 0.6, 241), np.linspace(-0.2, 0.2, 81))
    c, s = math.cos(0.7), math.sin(0.7)
    samples = np.column_stack([1.0 + c * u.ravel() - s * v.ravel(), -0.5 + s * u.ravel() + c * v.ravel()])
    points = rng.uniform(-1.5, 3.0, size=(50, 2))
    brute = np.min(np.linalg.norm(points[:, None] - samples[None], axis=2), axis=1)
    inside = points_in_polygon(box_footprint(box), points)
    assert np.allclose(distance_to_footprint(box, points)[~inside], brute[~inside], atol=3e-3)
    assert np.all(distance_to_footprint(box, points)[inside] == 0.0)


def test_rectilinear_floor_decomposition_covers_an_l_exactly():
    poly = np.array([[0, 0], [4, 0], [4, 5], [2.5, 5], [2.5, 1.5], [0, 1.5]], dtype=float)
    rects = rectilinear_rectangles(poly)
    assert len(rects) == 2
    assert sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in rects) == pytest.approx(polygon_area(poly))


def test_wall_with_a_door_becomes_two_panels_and_a_lintel():
    boxes = wall_panel_boxes((0, 0), (4, 0), 2.5, 0.1, [(1.0, 2.0, 0.0, 2.1)])
    assert len(boxes) == 3
    below = sorted((b for b in boxes if b[2] - 0.5 * b[5] < 1e-9), key=lambda b: b[0])
    lintel = [b for b in boxes if b[2] - 0.5 * b[5] > 1e-9]
    assert [b[3] for b in below] == pytest.approx([1.0, 2.0])
    assert lintel[0][0] == pytest.approx(1.5) and lintel[0][5] == pytest.approx(0.4)
    # Volume conserved: wall minus hole.
    assert sum(b[3] * b[5] for b in boxes) == pytest.approx(4 * 2.5 - 1.0 * 2.1)
    # A window in the middle of a panel: below, above and two sides.
    assert len(wall_panel_boxes((0, 0), (0, 3), 2.5, 0.1, [(1.0, 2.0, 1.0, 1.8)])) == 4


def _open_floor(objects: list[Instance]) -> World:
    floor = Instance(0, FLOOR, make_box(0, 0, -0.025, 6, 6, 0.05)[None], "r")
    return World("open", list(CATEGORIES), [floor, *objects])


def test_navigable_grid_is_the_free_disc_test_and_ignores_high_boxes():
    table = Instance(1, "Table", make_box(0.3, -0.2, 0.35, 1.0, 0.6, 0.7, 0.4)[None])
    shelf_high = Instance(2, "Book", make_box(-1.5, 1.5, 1.5, 0.8, 0.8, 0.2)[None])  # bottom 1.4 m
    world = _open_floor([table, shelf_high])
    centres = world.cell_centres()
    expected = distance_to_footprint(table.box, centres) >= 0.18
    floor_cells = points_in_polygon(box_footprint(world.instances[0].box), centres.reshape(-1, 2))
    expected &= floor_cells.reshape(expected.shape)
    assert np.array_equal(world.navigable, expected)
    assert world.is_navigable((-1.5, 1.5))  # under the high box
    assert not world.is_navigable((0.3, -0.2))


def test_geodesic_in_open_space_is_within_two_percent_of_euclidean():
    world = _open_floor([])
    source = np.array([[-2.5, -2.5]])
    field = world.geodesic_from_points(source)
    centres = world.cell_centres()
    src_centre = world.grid.cell_to_world(world.world_to_cells(source).astype(np.int32))[0]
    euclid = np.linalg.norm(centres - src_centre, axis=-1)
    ok = world.navigable & (euclid > 0.5)
    ratio = field[ok] / euclid[ok]
    assert ratio.min() >= 1.0 - 1e-5 and ratio.max() < 1.02


def test_world_rejects_unknown_categories_and_duplicate_ids():
    floor = Instance(0, FLOOR, make_box(0, 0, -0.025, 6, 6, 0.05)[None])
    with pytest.raises(ValueError, match="not unique"):
        World("w", list(CATEGORIES), [floor, floor])
    with pytest.raises(ValueError, match="unknown category 'Sofa'"):
        World("w", list(CATEGORIES), [floor, Instance(1, "Sofa", make_box(0, 0, 0.4, 1, 1, 0.8)[None])])
    world = build_world([(0, 0, 2, 2)], [], [])
    with pytest.raises(KeyError, match="category 'Sofa'"):
        world.category_id("Sofa")
    with pytest.raises(KeyError, match="instance 99"):
        world.instance(99)
