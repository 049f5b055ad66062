import subprocess
import sys

import numpy as np
import pytest

import igv


def test_version_cli_reports_native_core():
    out = subprocess.run(
        [sys.executable, "-m", "igv", "--version"], capture_output=True, text=True, check=True
    ).stdout
    assert igv.__version__ in out
    assert "native core" in out


def test_grid_world_cell_round_trip_matches_numpy():
    core = igv.native_core()
    g = core.mapping.Grid2D(-3.0, 1.5, 0.05, 200, 120)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-3, 7, 500), rng.uniform(1.5, 7.5, 500)])
    cells = g.world_to_cell(pts)
    expected = np.column_stack(
        [np.floor((pts[:, 1] - 1.5) / 0.05), np.floor((pts[:, 0] + 3.0) / 0.05)]
    ).astype(int)
    np.testing.assert_array_equal(cells, expected)
    centres = g.cell_to_world(cells)
    assert np.all(np.abs(centres - pts) <= 0.025 + 1e-9)
    assert g.shape == (120, 200)


@pytest.mark.parametrize("res", [0.0, -1.0, float("nan")])
def test_grid_rejects_bad_resolution(res):
    core = igv.native_core()
    with pytest.raises(ValueError, match="resolution"):
        core.mapping.Grid2D(0.0, 0.0, res, 10, 10)


def test_grid_rejects_wrong_point_shape():
    g = igv.native_core().mapping.Grid2D(0.0, 0.0, 0.1, 10, 10)
    with pytest.raises(ValueError, match=r"\(N, 2\).*got shape \(5, 3\)"):
        g.world_to_cell(np.zeros((5, 3)))
