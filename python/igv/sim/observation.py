"""What the simulated robot senses each step (shared by the simulator, perception and mapping)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraConfig:
    """RGB-D camera of the benchmark robot (DESIGN.md, "Simulator and benchmark")."""

    width: int = 160
    height: int = 120
    hfov_deg: float = 79.0
    mount_height: float = 0.88  # metres above the floor
    min_depth: float = 0.5  # closer returns are reported as NaN (sensor blind zone)
    max_depth: float = 5.0  # farther returns are reported as NaN

    @property
    def hfov(self) -> float:
        return math.radians(self.hfov_deg)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera width/height must be > 0, got {self.width}x{self.height}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"camera hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if not 0.0 <= self.min_depth < self.max_depth:
            raise ValueError(
                f"camera depth range must satisfy 0 <= min < max, got {self.min_depth}..{self.max_depth}"
            )


@dataclass
class Observation:
    """One camera frame with the robot pose.

    rgb: (H, W, 3) uint8; depth: (H, W) float32 metres along the optical axis, NaN = no return;
    instance: (H, W) int32 world instance id, -1 = none; category: (H, W) int32 index into
    ``World.categories``, -1 = none; pose: (3,) float64 robot (x, y, yaw) on the floor;
    camera: (5,) float64 camera (x, y, z, yaw, pitch) as in ``cpp/igv/mapping/pinhole.hpp``.
    """

    rgb: np.ndarray
    depth: np.ndarray
    instance: np.ndarray
    category: np.ndarray
    pose: np.ndarray
    camera: np.ndarray
    step: int = 0
