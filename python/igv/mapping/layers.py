"""Typed wrapper over the native semantic map layers: M_exp, the VLM score map and the Information Gain Map.

The three layers share one ``Grid2D`` and change together: every camera frame updates the explored mask and
fuses the frame's VLM score into the VLM-SM (eqs. 7-9); the IGM then takes both (``refresh``) so that the
planner's E(v) and S(v) (eqs. 11-12) and the best unexplored mode (the target of D(v), eq. 10) reflect the
frame. The native objects stay reachable as attributes for zero-copy views (``explored.mask()``,
``vlm.confidence()``, ``vlm.value()``, ``igm.mass()``, ``igm.entropy()``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from igv import native_core
from igv.sim.observation import CameraConfig, Observation


class LayerConfig(BaseModel):
    """Parameters of the semantic layers (defaults as in DESIGN.md, "Maps")."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    explore_range: float = Field(3.0, gt=0, description="M_exp reach (m): a target this close would be seen")
    vlm_max_range: float = Field(5.0, gt=0, description="VLM-SM update reach (m), the sensor's max depth")
    obstacle_z_min: float = Field(
        0.1, description="lowest return height (m) that occludes the floor behind it"
    )
    obstacle_z_max: float = Field(2.0, description="highest return height (m) that occludes")
    empty_column_range: float = Field(
        math.inf,
        ge=0,
        description="range (m) of an image column without any return; min_depth for blind zones",
    )
    truncation_sigmas: float = Field(
        4.0, gt=0, description="IGM Gaussians are cut at this Mahalanobis radius"
    )
    mode_smoothing_cells: int = Field(1, ge=0, description="half-width (cells) of the best-mode window")
    gain_radius: float = Field(0.5, gt=0, description="default radius (m) of the disc Omega(v) of eqs. 11-12")


@dataclass(frozen=True)
class FrameUpdate:
    """What one frame changed: newly explored cells and VLM-SM cells fused."""

    newly_explored: int
    vlm_cells: int


class SemanticLayers:
    """M_exp, VLM-SM and IGM on one grid, updated together from each camera frame."""

    def __init__(self, grid: Any, config: LayerConfig | None = None) -> None:
        mapping = native_core().mapping
        self.config = config or LayerConfig()
        wedge = {
            "obstacle_z_min": self.config.obstacle_z_min,
            "obstacle_z_max": self.config.obstacle_z_max,
            "empty_column_range": self.config.empty_column_range,
        }
        self.grid = grid
        self.explored = mapping.ExploredMask(grid, explore_range=self.config.explore_range, **wedge)
        self.vlm = mapping.VlmScoreMap(grid, **wedge)
        self.igm = mapping.InfoGainMap(
            grid,
            truncation_sigmas=self.config.truncation_sigmas,
            mode_smoothing_cells=self.config.mode_smoothing_cells,
        )

    def set_prior(self, mu: np.ndarray, sigma: np.ndarray, phi: np.ndarray) -> None:
        """Builds the IGM from anchors: mu (K, 2) m, sigma (K, 2, 2) SPD m^2, phi (K,) >= 0 (eqs. 3-5)."""
        self.igm.set_anchors(mu, sigma, phi)
        self.igm.refresh(self.explored, self.vlm)

    def integrate(self, depth: np.ndarray, camera_pose: np.ndarray, hfov: float, v_obs: float) -> FrameUpdate:
        """Adds one frame: depth (H, W) float32 z-buffer metres, camera pose (x, y, z, yaw[, pitch]), hfov in
        radians, and the frame's aggregated VLM score v_obs (eq. 6)."""
        newly_explored = self.explored.update(depth, camera_pose, hfov)
        vlm_cells = self.vlm.update(camera_pose, depth, v_obs, hfov, self.config.vlm_max_range)
        self.igm.refresh(self.explored, self.vlm)
        return FrameUpdate(int(newly_explored), int(vlm_cells))

    def integrate_observation(
        self, observation: Observation, camera: CameraConfig, v_obs: float
    ) -> FrameUpdate:
        """:meth:`integrate` for a simulator observation."""
        return self.integrate(observation.depth, observation.camera, camera.hfov, v_obs)

    def gains(self, points: np.ndarray, radius: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(E, S) of eqs. 11-12 for (N, 2) points over discs of `radius` (default config.gain_radius)."""
        return self.igm.query(points, self.config.gain_radius if radius is None else radius)

    def is_explored(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: the indicator 1[v in M_exp] of eq. 10; points outside the grid are not explored."""
        return self.explored.contains(points)

    def best_unexplored_mode(self) -> tuple[float, float] | None:
        """The IGM's best unexplored mode (x, y), the target of D(v) in eq. 10; None when none remains."""
        return self.igm.best_unexplored_mode()
