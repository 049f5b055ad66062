"""Occupancy layer: a typed wrapper over the native ``igv._core.mapping.OccupancyMap``.

The C++ class (``cpp/igv/mapping/occupancy_map.hpp``) keeps an OctoMap octree fed with depth frames and
projects a height band onto the shared ``Grid2D``: -1 unknown, 0 free, 1 occupied. This wrapper adds
typed signatures, the benchmark camera's conventions (``insert_observation``) and the robot radius
default from DESIGN.md; all work happens in C++ with the GIL released.

Insertion is OctoMap's discretised update (one ray per distinct endpoint voxel), applied in a batch
(``occupancy_map.hpp``); ``method="octomap"`` calls the library instead, for the same octree.

Depth rules (see the C++ header): a finite return within ``max_range`` is a hit; a farther one clears
free space up to ``max_range`` without a hit; NaN ("no return") inserts nothing unless
``clear_no_return`` is set, because the simulator also reports returns inside its 0.5 m blind zone as
NaN and clearing those rays would erase a close obstacle; +-inf, 0, negative or < ``min_range`` are
ignored.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from igv import native_core
from igv.core.observation import CameraConfig, Observation

_native = native_core().mapping

UNKNOWN, FREE, OCCUPIED = -1, 0, 1
BAND_Z_MIN, BAND_Z_MAX = _native.OccupancyMap.DEFAULT_BAND
ROBOT_RADIUS = 0.18  # metres (DESIGN.md, "Maps": navigable = free and clear of the robot radius)

InsertStats = _native.OccupancyInsertStats


class OccupancyMap:
    """3D occupancy (OctoMap, ``octree_resolution`` m voxels) with 2D products on ``grid``.

    ``project`` is incremental: after the first call for a band, only the octree columns changed by
    later inserts are re-evaluated, so calling it every frame is cheap. Not thread-safe.
    """

    def __init__(self, grid, octree_resolution: float = 0.1) -> None:
        self.native = _native.OccupancyMap(grid, octree_resolution)

    @property
    def grid(self):
        """The ``igv._core.mapping.Grid2D`` of every 2D product."""
        return self.native.grid

    @property
    def octree_resolution(self) -> float:
        return self.native.octree_resolution

    def insert_depth(
        self,
        depth: np.ndarray,
        pose: Sequence[float] | np.ndarray,
        hfov: float,
        max_range: float,
        *,
        min_range: float = 0.0,
        clear_no_return: bool = False,
        method: str = "batched",
    ) -> InsertStats:
        """Inserts an (H, W) float depth frame (z-buffer metres) seen from (x, y, z, yaw[, pitch]).

        ``method``: ``"batched"`` (default) or ``"octomap"``, the library's ``insertPointCloud``
        (discretised): the same octree, several times slower; kept as the reference.
        """
        return self.native.insert_depth(depth, pose, hfov, max_range, min_range, clear_no_return, method)

    def insert_observation(self, observation: Observation, camera: CameraConfig) -> InsertStats:
        """Inserts a simulator frame with the camera's HFOV and depth range (NaN = no return, not cleared)."""
        return self.insert_depth(
            observation.depth,
            observation.camera,
            camera.hfov,
            camera.max_depth,
            min_range=camera.min_depth,
        )

    def project(self, z_min: float = BAND_Z_MIN, z_max: float = BAND_Z_MAX) -> np.ndarray:
        """(H, W) int8 copy of the band's projection (UNKNOWN / FREE / OCCUPIED)."""
        return self.native.project(z_min, z_max)

    def navigable(
        self, robot_radius: float = ROBOT_RADIUS, z_min: float = BAND_Z_MIN, z_max: float = BAND_Z_MAX
    ) -> np.ndarray:
        """(H, W) uint8: free cells farther than ``robot_radius`` m from every occupied cell (exact EDT).

        Unknown cells are never navigable, but only occupied cells repel: the robot may plan next to the
        unknown, which is where exploration happens.
        """
        return self.native.navigable(robot_radius, z_min, z_max)

    def frontiers(self, z_min: float = BAND_Z_MIN, z_max: float = BAND_Z_MAX) -> np.ndarray:
        """(N, 2) int32 (row, col) of free cells with an unknown 4-neighbour, in row-major order."""
        return self.native.frontiers(z_min, z_max)

    def frontier_mask(self, z_min: float = BAND_Z_MIN, z_max: float = BAND_Z_MAX) -> np.ndarray:
        """(H, W) uint8 mask of the cells returned by ``frontiers``."""
        return self.native.frontier_mask(z_min, z_max)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the octree as an OctoMap ``.bt`` file (maximum-likelihood states)."""
        self.native.save(os.fspath(path))

    def load(self, path: str | os.PathLike[str]) -> None:
        """Replaces the octree by a ``.bt`` file's; raises RuntimeError naming the path when it cannot."""
        self.native.load(os.fspath(path))
