"""The robot's maps on one grid, updated together from each frame: occupancy (OctoMap) and its
navigable projection, the explored mask M_exp, the VLM score map (eqs. 7-9) and the IGM's E/S sums.

:class:`MapState` is the one map state: the agent runs it, the tests and benchmarks exercise it.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from igv import native_core
from igv.core.observation import CameraConfig, Observation

# The longest unknown run (m) between two occupied cells that explore_enclosed closes: under 0.8 m, the
# narrowest passage a room or corridor has (doors and corridors are >= 0.8-1 m wide), so an unseen room or
# corridor whose walls were seen is never closed, while furniture up to 0.75 m deep along one axis
# (wardrobes, fridges, shelves) and walls are. Its cost: an unseen gap narrower than that between two
# obstacles (behind a sofa, between a bed and a wall) is closed too, though a target on its floor could be
# there; the first known cell on each side must be occupied, so a gap open to seen floor is not.
ENCLOSED_MAX_GAP = 0.75


class MapConfig(BaseModel):
    """Map-layer settings (DESIGN.md, "Maps"); part of the run config (``maps:``)."""

    model_config = ConfigDict(extra="forbid")

    map_resolution: float = Field(0.05, gt=0, description="cell size (m) of every 2D layer")
    octree_resolution: float = Field(0.1, ge=0.01, le=1.0, description="OctoMap voxel size (m)")
    map_margin: float = Field(1.0, ge=0, description="metres added around the prior map's bounds")
    robot_radius: float = Field(0.18, gt=0)
    obstacle_band: tuple[float, float] = Field((0.1, 1.5), description="heights (m) that block the robot")
    occlusion_band: tuple[float, float] = Field(
        (0.1, 2.0),
        description="heights (m) of returns standing in a cell (faces, tops: they hide the floor behind them "
        "and reveal their own cell); below: floor returns, above: the ceiling (M_exp, VLM-SM; "
        "cpp/igv/mapping/visible_wedge.hpp)",
    )
    visibility: Literal["rays", "sector"] = Field(
        "rays",
        description="cells a frame has seen: 'rays' = reached by the camera's rays (floor points, surfaces); "
        "'sector' = the previous model, the FOV sector up to each image column's nearest return",
    )
    explore_range: float = Field(3.0, gt=0, description="M_exp reach (m): a target this close would be seen")
    # Issue 15: with one reach for every target, a remote control 2.5 m away counted as seen though the
    # detector finds it from about 1.6 m; the robot left such regions and came back (long paths).
    explore_range_by_target: bool = Field(
        True,
        description="cap explore_range at the detector's range for the target's typical size "
        "(igv.perception.detection_model.target_explore_range), so small targets are explored closer",
    )
    # Issue 15: under 'rays' the inside of furniture and walls is never reached by a ray, so it stayed
    # unexplored for good and the IGM's best unexplored mode (D(v), eq. 10) and E(v) (eq. 11) kept pulling
    # the robot back to furniture it had looked at. Opt-in until the large-house evaluation shows a gain.
    explore_enclosed: bool = Field(
        False,
        description="also count as explored (M_exp, eq. 10) the unknown cells in a run of at most "
        "ENCLOSED_MAX_GAP = 0.75 m along a grid axis between two occupied cells, one of them explored: "
        "the inside of an obstacle whose face was seen, where no target can be "
        "(ExploredMask.close_enclosed)",
    )
    # Issue 15: under 'rays' the floor behind furniture (and under the camera's vertical field of view)
    # is never reached by a floor ray, so its IGM mass stayed unexplored and the E-only rows kept coming
    # back for it (docs/results.md, the train ablations). M_exp's definition asks whether a *target* there
    # would have been seen; a target has a height. Opt-in until the evaluation shows a gain.
    explore_probe_height: float = Field(
        0.0,
        ge=0.0,
        lt=2.0,
        description="'rays' only: a cell also counts as seen when a target this tall (m) standing in it "
        "would have been in view (its point at this height reached by the camera's rays); 0 = the floor "
        "point alone",
    )
    explore_probe_by_target: bool = Field(
        False,
        description="set explore_probe_height from the target: PROBE_FRACTION of its category's typical "
        "height (igv.perception.detection_model.target_probe_height), so a cell counts as seen when the "
        "target's middle would have been in view; categories of unknown size keep explore_probe_height",
    )
    vlm_range: float = Field(5.0, gt=0, description="VLM-SM update reach (m)")
    bump_radius: float = Field(
        0.12, gt=0, description="obstacle disc assumed where a forward move was blocked"
    )


class MapState:
    """Occupancy, navigable mask, M_exp, VLM-SM and the IGM on the IGM's grid.

    Every per-frame update touches only the cells the frame can change (the octree columns it hits, the
    discs around changed cells, the FOV sector's box), so its cost does not grow with the house:
    ``navigable``, ``projection`` and ``bumped`` are views of a native ``NavigableMap`` updated in place,
    and the IGM is refreshed over the sector's box only.
    """

    def __init__(self, igm, camera: CameraConfig, config: MapConfig | None = None) -> None:
        core = native_core().mapping
        self._core = core
        self.grid = igm.grid
        self.camera = camera
        self.config = config = config or MapConfig()
        self.igm = igm
        self.occupancy = core.OccupancyMap(self.grid, config.octree_resolution)
        z_lo, z_hi = config.obstacle_band
        self._navigable = core.NavigableMap(self.grid, config.robot_radius, z_lo, z_hi)
        # Views updated in place: (H, W) uint8 navigable (1 = the robot's centre may go there: free, clear
        # of occupied cells by robot_radius, not bumped, or under the robot), int8 band projection and
        # bool bumped cells (where a forward move was blocked: what the camera missed, grazing views of
        # low furniture tops or the 0.5 m blind zone, still blocks).
        self.navigable = self._navigable.navigable()
        self.projection = self._navigable.projection()
        self.bumped = self._navigable.bumped()
        self._layer = self.layer_options()
        self.explored = core.ExploredMask(self.grid, config.explore_range, **self._layer)
        self.vlm = core.VlmScoreMap(self.grid, **self._layer)
        self._wedge_range = max(config.explore_range, config.vlm_range)
        self._igm_in_sync = False  # the IGM may hold other layers until one whole-map refresh
        self.last_insert = None  # the last frame's OccupancyInsertStats (update)

    def update(self, obs: Observation, v_obs: float) -> None:
        """Fuses one frame; ``v_obs`` is its multi-prompt VLM score (eq. 6)."""
        cam = self.camera
        hfov = cam.hfov if obs.hfov is None else obs.hfov
        # its pixel counts and ray-casting work (OccupancyInsertStats), for diagnostics and benchmarks
        self.last_insert = self.occupancy.insert_depth(obs.depth, obs.camera, hfov, cam.max_depth)
        # Projection, navigable mask, and the robot's own footprint forced traversable.
        self._navigable.update(self.occupancy, float(obs.pose[0]), float(obs.pose[1]))
        wedge = self.fuse_semantic((self.explored, self.vlm), obs, v_obs)
        window = wedge.bounding_box
        if self.config.explore_enclosed:
            window = self._close_enclosed(window)
        if self._igm_in_sync:
            self.igm.refresh(self.explored, self.vlm, window)  # the only cells that changed
        else:
            self.igm.refresh(self.explored, self.vlm)
            self._igm_in_sync = True

    def _close_enclosed(self, box: tuple) -> tuple:
        """Closes the enclosed unknown cells this frame can have made closable (``explore_enclosed``):
        those within the gap of the wedge's box, where its newly explored occupied cells lie (the frame's
        projection changes lie in the same FOV sector); returns the grown box, the cells that changed.
        The survey's own layers are left as they are: only M_exp * C_t of them is used, and C_t is 0
        where no ray reached."""
        gap = max(1, int(math.floor(ENCLOSED_MAX_GAP / self.grid.resolution + 1e-9)))
        r0, r1, c0, c1 = box
        if r1 < r0 or c1 < c0:
            return box
        height, width = self.grid.shape
        grown = (max(r0 - gap, 0), min(r1 + gap, height - 1), max(c0 - gap, 0), min(c1 + gap, width - 1))
        self.explored.close_enclosed(self.projection, grown, gap)
        return grown

    def semantic_layers(self) -> tuple:
        """A fresh (M_exp, VLM-SM) pair with this state's grid, reach and visibility settings: fed the same
        frames through :meth:`fuse_semantic`, it holds what ``explored`` and ``vlm`` hold (the survey keeps
        such a pair for the frames it looks at)."""
        return (
            self._core.ExploredMask(self.grid, self.config.explore_range, **self._layer),
            self._core.VlmScoreMap(self.grid, **self._layer),
        )

    def fuse_semantic(self, layers: tuple, obs: Observation, v_obs: float):
        """Fuses one frame into an (M_exp, VLM-SM) pair with one visibility pass (the cells the camera's
        rays reached) feeding both; returns the pass (its bounding box is what changed)."""
        hfov = self.camera.hfov if obs.hfov is None else obs.hfov
        wedge = self._core.VisibleWedge(
            self.grid, obs.depth, obs.camera, hfov, self._wedge_range, **self._layer
        )
        explored, vlm = layers
        explored.update_from(wedge)
        vlm.update_from(wedge, v_obs, self.config.vlm_range)  # eqs. 7-9
        return wedge

    def layer_options(self) -> dict:
        """The visibility settings of M_exp and the VLM-SM, as keyword arguments of the native
        ``ExploredMask`` / ``VlmScoreMap`` / ``VisibleWedge`` (for layers that must match these)."""
        z_lo, z_hi = self.config.occlusion_band
        options = {"obstacle_z_min": z_lo, "obstacle_z_max": z_hi, "visibility": self.config.visibility}
        if self.config.explore_probe_height > 0.0:
            options["probe_height"] = self.config.explore_probe_height
        if self.config.visibility == "sector":
            # The previous model: an image column without any return is open only up to the blind zone
            # (NaN also means "closer than min_depth", and a wall there must not be looked through).
            options["empty_column_range"] = self.camera.min_depth
        return options

    def frontiers(self) -> np.ndarray:
        """(N, 2) int (row, col) free cells next to unknown ones, in the obstacle band."""
        return self.occupancy.frontiers(*self.config.obstacle_band)

    def record_bump(self, pose: np.ndarray) -> None:
        """A forward move from ``pose`` was blocked: an obstacle touches the robot's front."""
        cfg = self.config
        ahead = pose[:2] + (cfg.robot_radius + 0.5 * cfg.bump_radius) * np.array(
            [math.cos(pose[2]), math.sin(pose[2])]
        )
        # The disc ahead is bumped, never the robot's own disc (it is not walled in where it stands).
        self._navigable.add_bump(
            float(ahead[0]),
            float(ahead[1]),
            cfg.robot_radius + cfg.bump_radius,
            float(pose[0]),
            float(pose[1]),
        )

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        return self.grid.world_to_cell(np.asarray(xy, dtype=np.float64).reshape(1, 2))[0]
