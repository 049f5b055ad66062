"""The projective-insert study (benchmarks/study_projective_insert.py) on a hand case: a camera at 1 m
facing a flat wall 2.55 m ahead along +x (a voxel centre of the 0.1 m octree lies 2.55 m out)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np

from igv import native_core

REPO = Path(__file__).resolve().parents[2]


def _study():
    spec = importlib.util.spec_from_file_location(
        "study_projective_insert", REPO / "benchmarks" / "study_projective_insert.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_wall_ahead_is_occupied_free_in_front_and_unknown_behind() -> None:
    study = _study()
    grid = native_core().mapping.Grid2D(-1.0, -2.0, 0.05, 100, 80)  # x -1..4, y -2..2
    voxels = study.ProjectiveVoxels(grid, 0.1)
    depth = np.full((40, 60), 2.52, dtype=np.float32)  # the wall's face at x = 2.52 (voxel 25)
    tested = voxels.insert(depth, np.array([0.0, 0.0, 1.0, 0.0, 0.0]), math.radians(60.0), 5.0)
    band = voxels.project(grid, 0.1, 1.5)

    def cell(x: float, y: float) -> int:
        return int(band[int((y + 2.0) / 0.05), int((x + 1.0) / 0.05)])

    assert cell(2.55, 0.0) == 1  # the wall's voxel column
    assert cell(1.0, 0.0) == 0 and cell(2.35, 0.0) == 0  # in front of it
    assert cell(3.05, 0.0) == -1  # behind it: never seen
    assert cell(1.0, 1.5) == -1  # outside the 60 degree field of view
    # the work: the voxels within range whose centres project into the image (or just past its border),
    # fewer than the voxels of the box
    assert 0 < tested < voxels.log_odds.size
