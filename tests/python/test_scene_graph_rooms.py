"""Room segmentation of an explored free-space mask on hand-built maps."""

from __future__ import annotations

import numpy as np
import pytest

from igv.scene_graph.rooms import rooms_from_labels, segment_rooms

RES = 0.05


def two_rooms(door_width_m: float) -> np.ndarray:
    """Two 4 m x 4 m rooms side by side, a 0.1 m wall at x in [4.0, 4.1), a door centred at y = 2."""
    h, w = round(4.0 / RES), round(8.1 / RES)
    free = np.ones((h, w), bool)
    wall = slice(round(4.0 / RES), round(4.1 / RES))
    free[:, wall] = False
    half = int(round(door_width_m / RES / 2))
    mid = h // 2
    free[mid - half : mid + half, wall] = True
    return free


def test_two_rooms_joined_by_a_door_are_two_rooms():
    free = two_rooms(0.8)
    labels = segment_rooms(free, RES)
    assert labels.dtype == np.int32 and labels.shape == free.shape
    assert sorted(np.unique(labels[free]).tolist()) == [0, 1]
    assert np.all(labels[~free] == -1)
    # Every cell of the left room (x < 4 m) carries the left label, every right cell the right one.
    wall_col = round(4.0 / RES)
    left, right = labels[:, :wall_col], labels[:, wall_col + 2 :]
    assert np.all(left == left[0, 0]) and np.all(right == right[0, 0]) and left[0, 0] != right[0, 0]
    # The door is split between the two rooms.
    door = labels[free[:, wall_col], wall_col]
    assert set(door.tolist()) <= {0, 1}


def test_wide_opening_is_one_room():
    labels = segment_rooms(two_rooms(2.4), RES)
    assert np.unique(labels[labels >= 0]).tolist() == [0]


def test_door_width_parameter_decides():
    free = two_rooms(0.8)
    assert len(np.unique(segment_rooms(free, RES, door_width=0.6)[free])) == 1  # 0.8 m is wider
    assert len(np.unique(segment_rooms(free, RES, door_width=1.0)[free])) == 2


def test_narrow_closet_without_core_is_its_own_room_and_blocked_cells_stay_unassigned():
    free = np.zeros((60, 60), bool)
    free[5:55, 5:55] = True  # a 2.5 m square room
    closet = np.zeros_like(free)
    closet[5:55, 57:59] = True  # a 0.1 m-wide isolated strip, 2.5 m long: area 0.25 m^2
    labels = segment_rooms(free | closet, RES, door_width=1.0, min_core_area=0.2)
    assert len(np.unique(labels[free])) == 1
    assert len(np.unique(labels[closet])) == 1 and labels[closet][0] != labels[free][0]
    # With a larger minimum area the strip is not a room.
    labels = segment_rooms(free | closet, RES, min_core_area=0.5)
    assert np.all(labels[closet] == -1)


def test_polygons_of_segmented_rooms():
    free = two_rooms(0.8)
    labels = segment_rooms(free, RES)
    rooms = rooms_from_labels(labels, origin_x=-1.0, origin_y=2.0, resolution=RES)
    assert len(rooms) == 2
    # Traced along cell edges: each polygon's area is exactly its cells' area, and the two rooms
    # share the 4 m x 4 m halves plus the 0.1 m x 0.8 m door.
    for r in rooms:
        assert r.area == pytest.approx((labels == r.id).sum() * RES**2, abs=1e-9)
    assert sum(r.area for r in rooms) == pytest.approx(32.0 + 0.08, abs=1e-9)
    for r in rooms:
        assert r.source == "segmented" and not r.privileged
        lo, hi = r.polygon.min(axis=0), r.polygon.max(axis=0)
        assert lo[1] == pytest.approx(2.0, abs=RES) and hi[1] == pytest.approx(6.0, abs=RES)
        assert len(r.polygon) <= 8  # a rectangle, possibly with the door's notch: collinear points removed
    left = min(rooms, key=lambda r: r.polygon[:, 0].min())
    assert left.polygon[:, 0].min() == pytest.approx(-1.0, abs=RES)
    assert left.contains(np.array([1.0, 4.0]))[0] and not left.contains(np.array([5.0, 4.0]))[0]


def test_empty_and_bad_masks():
    assert np.all(segment_rooms(np.zeros((10, 10), bool), RES) == -1)
    with pytest.raises(ValueError, match=r"free_mask must be a \(H, W\) bool array, got shape"):
        segment_rooms(np.ones((3, 3, 3), bool), RES)
    with pytest.raises(ValueError, match="dtype"):
        segment_rooms(np.ones((3, 3), np.uint8), RES)
    with pytest.raises(ValueError, match="resolution"):
        segment_rooms(np.ones((3, 3), bool), 0.0)
    with pytest.raises(ValueError, match="door_width"):
        segment_rooms(np.ones((3, 3), bool), RES, door_width=-1)
