"""Gibson semantic maps -> box worlds: a hand-made map (always) and the real maps (skipped without them)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from gibson_test_maps import CUP, ORIGIN_CM, SOFA, VASE, write_map
from igv.sim.geometry import box_bottom, box_top
from igv.sim.gibson import (
    CATEGORIES,
    CATEGORY_HEIGHTS,
    DEFAULT_SURFACE,
    FLOOR_DILATION,
    RESOLUTION,
    SMALL,
    SUPPORT_CATEGORY,
    disk_structure,
    gibson_keys,
    grow_rectangle,
    is_gibson_file,
    load_gibson,
    load_gibson_world,
    parse_world_name,
    rectangles,
    world_name,
)
from sim_test_worlds import shared_data

NPZ = shared_data() / "gibson" / "gibson_train_semmaps.npz"


def _cells_box(rect: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
    """World (x0, y0, x1, y1) of a half-open cell rectangle of the test map."""
    r0, c0, r1, c1 = rect
    ox, oy = ORIGIN_CM[0] / 100, ORIGIN_CM[1] / 100
    return ox + c0 * RESOLUTION, oy + r0 * RESOLUTION, ox + c1 * RESOLUTION, oy + r1 * RESOLUTION


def _extent(box: np.ndarray) -> tuple[float, float, float, float]:
    return box[0] - box[3] / 2, box[1] - box[4] / 2, box[0] + box[3] / 2, box[1] + box[4] / 2


@pytest.fixture()
def test_world(tmp_path):
    path = write_map(tmp_path / "maps.npz")
    return path, load_gibson(path, "Testhouse", 0)


def test_rectangles_cover_a_mask_exactly():
    rng = np.random.default_rng(0)
    mask = ndimage.binary_opening(rng.random((40, 50)) > 0.4)
    rebuilt = np.zeros_like(mask)
    for r0, c0, r1, c1 in rectangles(mask):
        assert not rebuilt[r0:r1, c0:c1].any()  # disjoint
        rebuilt[r0:r1, c0:c1] = True
    assert np.array_equal(rebuilt, mask)


def test_grow_rectangle_stops_at_disallowed_cells_and_the_reach():
    allowed = np.ones((20, 20), dtype=bool)
    allowed[:, 12] = False  # a column it may not cross
    assert grow_rectangle(allowed, (8, 8, 10, 10), 3) == (5, 5, 13, 12)
    assert grow_rectangle(allowed, (1, 8, 2, 10), 3) == (0, 5, 5, 12)  # the map edge stops it too


def test_world_names_round_trip_and_the_file_is_detected(tmp_path):
    assert parse_world_name(world_name("Allensville", 2)) == ("Allensville", 2)
    with pytest.raises(ValueError, match="not a Gibson world name"):
        parse_world_name("house-12")
    path = write_map(tmp_path / "maps.npz")
    assert is_gibson_file(path) and gibson_keys(path) == [("Testhouse", 0)]
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    assert not is_gibson_file(tmp_path / "other.npz")
    assert load_gibson_world(path, "gibson-Testhouse-floor0").name == "gibson-Testhouse-floor0"


def test_categories_use_the_project_names(test_world):
    _, world = test_world
    assert {"Sofa", "HousePlant", "Vase", "Cup", "Book", "Chair", SUPPORT_CATEGORY} <= set(world.categories)
    assert not {"couch", "potted plant", "tv", "refrigerator"} & set(world.categories)


def test_small_objects_rest_on_the_receptacle_under_them(test_world):
    _, world = test_world
    (sofa,) = world.instances_of("Sofa")
    (vase,) = world.instances_of("Vase")
    assert vase.parent == sofa.id
    sofa_top = CATEGORY_HEIGHTS["Sofa"][1]
    assert box_bottom(vase.box) == pytest.approx(box_top(sofa.box)) == pytest.approx(sofa_top)
    assert np.allclose(_extent(vase.box), _cells_box(VASE))
    assert np.allclose(_extent(sofa.box), _cells_box(SOFA))
    (plant,) = world.instances_of("HousePlant")
    assert plant.parent is None and box_bottom(plant.box) == pytest.approx(0.0)


def test_objects_off_the_labelled_furniture_get_an_unlabelled_support(test_world):
    _, world = test_world
    (cup,) = world.instances_of("Cup")
    support = world.instance(cup.parent)
    assert support.category == SUPPORT_CATEGORY
    # Grown up to 6 cells (0.3 m) each way over non-floor cells: sideways by 6, downward to the map edge
    # (row 64 = 58 + 6), upward only to row 54: the floor (rows < 50) dilated by 4 cells ends at row 53.
    r0, c0, r1, c1 = CUP
    assert (r0, r1) == (56, 58) and 50 + FLOOR_DILATION == 54
    assert np.allclose(_extent(support.box), _cells_box((54, c0 - 6, 64, c1 + 6)))
    assert box_top(support.box) == pytest.approx(DEFAULT_SURFACE) == pytest.approx(box_bottom(cup.box))
    (book,) = world.instances_of("Book")
    assert book.parent not in (None, cup.parent)
    assert world.instance(book.parent).category == SUPPORT_CATEGORY
    # The supports are not walls: no wall box overlaps the cup's support.
    x0, y0, x1, y1 = _extent(support.box)
    for wall in world.instances_of("Wall")[0].boxes:
        wx0, wy0, wx1, wy1 = _extent(wall)
        assert wx1 <= x0 + 1e-9 or wx0 >= x1 - 1e-9 or wy1 <= y0 + 1e-9 or wy0 >= y1 - 1e-9


def test_the_floor_is_navigable_between_the_objects(test_world):
    _, world = test_world
    # 2 m x 4 m of floor minus furniture and the robot-radius margins: well over half of it is free.
    assert world.navigable.sum() * RESOLUTION**2 > 3.0


@pytest.mark.skipif(not NPZ.exists(), reason=f"Gibson semantic maps absent ({NPZ})")
def test_real_gibson_floor_becomes_floor_walls_objects_and_supports():
    scene, floor = gibson_keys(NPZ)[0]
    world = load_gibson(NPZ, scene, floor)
    with np.load(NPZ) as data:
        sem = data[f"{scene}__floor{floor}__sem_map"].astype(bool)
    grown = ndimage.binary_dilation(sem[0], structure=disk_structure(FLOOR_DILATION))
    ground = grown | sem[1:].any(axis=0)
    floor_area = sum(b[3] * b[4] for b in world.instances_of("Floor")[0].boxes)
    assert floor_area == pytest.approx(ground.sum() * RESOLUTION**2)
    assert world.navigable.sum() > 0.4 * sem[0].sum()
    # One box per connected component of each object mask; every small object on a support top.
    for ch, category in enumerate(CATEGORIES, start=1):
        _, n = ndimage.label(sem[ch], structure=np.ones((3, 3)))
        assert len(world.instances_of(category)) == n, category
        for inst in world.instances_of(category):
            if category in SMALL:
                assert box_bottom(inst.box) == pytest.approx(box_top(world.instance(inst.parent).box))
            else:
                assert inst.parent is None
    walls = world.instances_of("Wall")[0]
    assert 0 < len(walls.boxes) < 0.2 * (~ground).sum()  # merged, not one box per cell


@pytest.mark.skipif(not NPZ.exists(), reason=f"Gibson semantic maps absent ({NPZ})")
def test_real_gibson_doorways_stay_open():
    """Merom's dilated raw floor is one part; its navigable grid must not split at the doorways (with
    the 2-cell dilation the largest part held 39 % of the cells)."""
    world = load_gibson(NPZ, "Merom", 0)
    parts, _ = ndimage.label(world.navigable, structure=np.ones((3, 3)))
    assert np.bincount(parts.ravel())[1:].max() > 0.95 * world.navigable.sum()
