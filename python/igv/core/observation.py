"""What a robot senses each step, and the camera model that turns depth pixels into rays.

The pinhole convention is the one of ``cpp/igv/mapping/pinhole.hpp``: fx = fy = (W/2) / tan(hfov/2),
principal point at the image centre, depth along the optical axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraConfig:
    """The RGB-D camera: resolution, horizontal field of view, mount height and valid depth range.

    The defaults are the benchmark robot's (DESIGN.md, "Simulator and benchmark"); a real robot's come
    from its ``camera_info``.
    """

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
    """One camera frame with the robot pose: everything a real robot has, no ground truth.

    rgb: (H, W, 3) uint8; depth: (H, W) float32 metres along the optical axis, NaN = no return;
    pose: (3,) float64 robot (x, y, yaw) on the floor in the map frame; camera: (5,) float64 camera
    (x, y, z, yaw, pitch) as in ``cpp/igv/mapping/pinhole.hpp``; step: decision step index; stamp: sensor
    time in seconds (0 when unknown); hfov: the frame's horizontal field of view in radians when it
    differs from the agent's configured camera (None: use the configured one).
    """

    rgb: np.ndarray
    depth: np.ndarray
    pose: np.ndarray
    camera: np.ndarray
    step: int = 0
    stamp: float = 0.0
    hfov: float | None = None
