"""The mapping demo end to end: real simulator frames into the four real map layers, then the figure."""

from __future__ import annotations

import numpy as np
import pytest

from igv.runs.demo import DIVIDER_X, run_demo, run_sweep


@pytest.fixture(scope="module")
def layers():
    return run_sweep()


def cell_of(layers, x: float, y: float) -> tuple[int, int]:
    rc = layers.grid.world_to_cell(np.array([[x, y]]))[0]
    return int(rc[0]), int(rc[1])


def test_run_demo_writes_the_png(tmp_path) -> None:
    path = run_demo(tmp_path / "demo")
    assert path == tmp_path / "demo" / "mapping.png"
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_occupancy_layer_sees_walls_free_floor_and_frontiers(layers) -> None:
    occ = layers.occupancy
    assert {-1, 0, 1} <= set(np.unique(occ).tolist())
    assert occ[cell_of(layers, DIVIDER_X, 1.0)] == 1, "the divider wall seen from the living room"
    assert occ[cell_of(layers, 3.0, 1.0)] == 0, "open living-room floor"
    assert occ[cell_of(layers, 2.0, 2.5)] == 1, "the table"
    rows, cols = layers.frontiers[:, 0], layers.frontiers[:, 1]
    assert len(rows) > 0 and np.all(occ[rows, cols] == 0)


def test_explored_vlm_and_igm_layers_are_informative(layers) -> None:
    explored = layers.explored.astype(bool)
    assert 0.1 < explored.mean() < 0.95
    seen = layers.vlm_confidence > 0
    assert seen.sum() > 1000
    x = layers.grid.origin_x + (np.arange(layers.grid.width) + 0.5) * layers.grid.resolution
    kitchen = np.broadcast_to(x > DIVIDER_X + 0.2, seen.shape)
    living = np.broadcast_to(x < DIVIDER_X - 0.2, seen.shape)
    # The prompts name the kitchen, so kitchen frames score higher (oracle VLM, eq. 6) and V_t follows.
    assert layers.vlm_value[seen & kitchen].mean() > layers.vlm_value[seen & living].mean() + 0.015
    assert layers.igm_mass.sum() == pytest.approx(1.0, abs=1e-9)
    assert layers.best_mode is not None
    assert not explored[cell_of(layers, *layers.best_mode)], "the best mode lies outside M_exp"
