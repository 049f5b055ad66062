"""The robot's maps on one grid, updated together from each frame: occupancy (OctoMap) and its
navigable projection, the explored mask M_exp, the VLM score map (eqs. 7-9) and the IGM's E/S sums.

:class:`MapState` is the one map state: the agent runs it, the tests and benchmarks exercise it.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from igv import native_core
from igv.core.observation import CameraConfig, Observation


class MapConfig(BaseModel):
    """Map-layer settings (DESIGN.md, "Maps"); part of the run config (``maps:``)."""

    model_config = ConfigDict(extra="forbid")

    map_resolution: float = Field(0.05, gt=0, description="cell size (m) of every 2D layer")
    octree_resolution: float = Field(0.1, ge=0.01, le=1.0, description="OctoMap voxel size (m)")
    map_margin: float = Field(1.0, ge=0, description="metres added around the prior map's bounds")
    robot_radius: float = Field(0.18, gt=0)
    obstacle_band: tuple[float, float] = Field((0.1, 1.5), description="heights (m) that block the robot")
    occlusion_band: tuple[float, float] = Field(
        (0.1, 2.0), description="heights (m) of returns that hide the floor behind them (M_exp, VLM-SM)"
    )
    explore_range: float = Field(3.0, gt=0, description="M_exp reach (m): a target this close would be seen")
    vlm_range: float = Field(5.0, gt=0, description="VLM-SM update reach (m)")
    bump_radius: float = Field(
        0.12, gt=0, description="obstacle disc assumed where a forward move was blocked"
    )


def disc_offsets(radius: float, resolution: float) -> np.ndarray:
    """(N, 2) (row, col) offsets of the cells whose centres lie within ``radius`` of a cell's centre."""
    r = int(math.ceil(radius / resolution))
    rows, cols = np.mgrid[-r : r + 1, -r : r + 1]
    keep = np.hypot(rows, cols) * resolution <= radius
    return np.column_stack([rows[keep], cols[keep]])


class MapState:
    """Occupancy, navigable mask, M_exp, VLM-SM and the IGM on the IGM's grid."""

    def __init__(self, igm, camera: CameraConfig, config: MapConfig | None = None) -> None:
        core = native_core().mapping
        self.grid = igm.grid
        self.camera = camera
        self.config = config = config or MapConfig()
        self.igm = igm
        self.occupancy = core.OccupancyMap(self.grid, config.octree_resolution)
        # A column without any return is open only up to the sensor's blind zone: NaN means "beyond
        # range" but also "closer than min_depth", and a wall in the blind zone must not let the
        # explored mask (or the VLM-SM) see through it.
        z_lo, z_hi = config.occlusion_band
        blind = camera.min_depth
        self.explored = core.ExploredMask(self.grid, config.explore_range, z_lo, z_hi, blind)
        self.vlm = core.VlmScoreMap(self.grid, z_lo, z_hi, blind)
        self.navigable = np.zeros(self.grid.shape, dtype=np.uint8)
        self.projection = np.full(self.grid.shape, -1, dtype=np.int8)
        self._robot_disc = disc_offsets(config.robot_radius, self.grid.resolution)
        # Cells where the robot's centre cannot go because a forward move was blocked there: what
        # the camera missed (grazing views of low furniture tops, the 0.5 m blind zone) still blocks.
        self.bumped = np.zeros(self.grid.shape, dtype=bool)
        self._bump_disc = disc_offsets(config.robot_radius + config.bump_radius, self.grid.resolution)

    def update(self, obs: Observation, v_obs: float) -> None:
        """Fuses one frame; ``v_obs`` is its multi-prompt VLM score (eq. 6)."""
        cfg, cam = self.config, self.camera
        hfov = cam.hfov if obs.hfov is None else obs.hfov
        self.occupancy.insert_depth(obs.depth, obs.camera, hfov, cam.max_depth)
        z_lo, z_hi = cfg.obstacle_band
        self.projection = self.occupancy.project(z_lo, z_hi)
        self.navigable = self.occupancy.navigable(cfg.robot_radius, z_lo, z_hi)
        self.navigable[self.bumped] = 0
        self._mark_footprint_free(obs.pose)  # last: the robot's own cells are free whatever was bumped
        self.explored.update(obs.depth, obs.camera, hfov)
        self.vlm.update(obs.camera, obs.depth, v_obs, hfov, cfg.vlm_range)  # eqs. 7-9
        self.igm.refresh(self.explored, self.vlm)

    def frontiers(self) -> np.ndarray:
        """(N, 2) int (row, col) free cells next to unknown ones, in the obstacle band."""
        return self.occupancy.frontiers(*self.config.obstacle_band)

    def _disc_cells(self, xy: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        cells = offsets + self.cell_of(xy)
        inside = (cells[:, 0] >= 0) & (cells[:, 1] >= 0)
        inside &= (cells[:, 0] < self.grid.height) & (cells[:, 1] < self.grid.width)
        return cells[inside]

    def _mark_footprint_free(self, pose: np.ndarray) -> None:
        """The robot stands here, so its own footprint is traversable even where the camera is blind."""
        cells = self._disc_cells(pose[:2], self._robot_disc)
        self.navigable[cells[:, 0], cells[:, 1]] = 1

    def record_bump(self, pose: np.ndarray) -> None:
        """A forward move from ``pose`` was blocked: an obstacle touches the robot's front."""
        ahead = pose[:2] + (self.config.robot_radius + 0.5 * self.config.bump_radius) * np.array(
            [math.cos(pose[2]), math.sin(pose[2])]
        )
        cells = self._disc_cells(ahead, self._bump_disc)
        self.bumped[cells[:, 0], cells[:, 1]] = True
        mine = self._disc_cells(pose[:2], self._robot_disc)  # never wall the robot in where it stands
        self.bumped[mine[:, 0], mine[:, 1]] = False
        self.navigable[self.bumped] = 0

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        return self.grid.world_to_cell(np.asarray(xy, dtype=np.float64).reshape(1, 2))[0]
