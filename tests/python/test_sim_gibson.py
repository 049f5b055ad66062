"""Gibson semantic maps -> box worlds (skipped without the development data)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage
from sim_test_worlds import shared_data

from igv.sim.gibson import CATEGORIES, gibson_keys, load_gibson, rectangles

NPZ = shared_data() / "gibson" / "gibson_train_semmaps.npz"


def test_rectangles_cover_a_mask_exactly():
    rng = np.random.default_rng(0)
    mask = ndimage.binary_opening(rng.random((40, 50)) > 0.4)
    rebuilt = np.zeros_like(mask)
    for r0, c0, r1, c1 in rectangles(mask):
        assert not rebuilt[r0:r1, c0:c1].any()  # disjoint
        rebuilt[r0:r1, c0:c1] = True
    assert np.array_equal(rebuilt, mask)


@pytest.mark.skipif(not NPZ.exists(), reason=f"Gibson semantic maps absent ({NPZ})")
def test_gibson_floor_becomes_walls_objects_and_navigable_cells():
    scene, floor = gibson_keys(NPZ)[0]
    world = load_gibson(NPZ, scene, floor)
    with np.load(NPZ) as data:
        sem = data[f"{scene}__floor{floor}__sem_map"].astype(bool)
        origin = data[f"{scene}__floor{floor}__origin_cm"] / 100.0
    ground = sem[0] | sem[1:].any(axis=0)
    # Map cell (r, c) has its centre at origin + ((c, r) + 0.5) * 5 cm; the floor is exactly the ground.
    rows, cols = np.indices(ground.shape)
    points = np.column_stack(
        [origin[0] + (cols.ravel() + 0.5) * 0.05, origin[1] + (rows.ravel() + 0.5) * 0.05]
    )
    cells = world.world_to_cells(points)
    h, w = world.grid.shape
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
    assert inside[ground.ravel()].all()
    on_floor = np.zeros(len(points), dtype=bool)
    on_floor[inside] = world.floor_mask[cells[inside, 0], cells[inside, 1]]
    assert np.array_equal(on_floor, ground.ravel())
    assert world.navigable.sum() > 0.2 * sem[0].sum()
    # One box per connected component of each object mask.
    for ch, category in enumerate(CATEGORIES, start=1):
        _, n = ndimage.label(sem[ch], structure=np.ones((3, 3)))
        assert len(world.instances_of(category)) == n, category
    walls = world.instances_of("Wall")[0]
    assert 0 < len(walls.boxes) < 0.2 * (~ground).sum()  # merged, not one box per cell
