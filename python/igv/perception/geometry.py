"""Back-projection of depth pixels to world points with the project's one pinhole model.

This mirrors ``cpp/igv/mapping/pinhole.hpp`` exactly so that detections land where the renderer and the map
layers put them: fx = fy = (W/2) / tan(hfov/2), cx = W/2, cy = H/2, pixel centres at (u + 0.5, v + 0.5),
camera frame x right / y down / z forward, depth = z-buffer (distance along the optical axis), world z up,
yaw counter-clockwise from +x, positive pitch looks up.
"""

from __future__ import annotations

import math

import numpy as np


def camera_axes(yaw: float, pitch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame forward, right and down unit vectors of a camera (``camera_axes`` in pinhole.cpp)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    forward = np.array([cp * cy, cp * sy, sp])
    right = np.array([sy, -cy, 0.0])
    down = np.cross(forward, right)
    return forward, right, down


def focal_length(width: int, hfov: float) -> float:
    """Pinhole focal length in pixels for an image width and horizontal field of view (radians)."""
    if width <= 0:
        raise ValueError(f"image width must be > 0, got {width}")
    if not 0.0 < hfov < math.pi:
        raise ValueError(f"hfov must be in (0, pi) radians, got {hfov}")
    return 0.5 * width / math.tan(0.5 * hfov)


def back_project(depth: np.ndarray, mask: np.ndarray, camera: np.ndarray, hfov: float) -> np.ndarray:
    """World points (M, 3) of the masked pixels that have a finite depth return.

    depth: (H, W) z-buffer metres (NaN = no return); mask: (H, W) bool; camera: (x, y, z, yaw, pitch);
    hfov: horizontal field of view in radians. Points are ordered row-major over the image.
    """
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {depth.shape}")
    if mask.shape != depth.shape:
        raise ValueError(f"mask must have the depth's shape {depth.shape}, got {mask.shape}")
    cam = np.asarray(camera, dtype=np.float64)
    if cam.shape != (5,) or not np.all(np.isfinite(cam)):
        raise ValueError(f"camera must be 5 finite values (x, y, z, yaw, pitch), got {camera!r}")
    h, w = depth.shape
    f = focal_length(w, hfov)
    rows, cols = np.nonzero(mask & np.isfinite(depth))
    z = depth[rows, cols].astype(np.float64)
    # Camera-frame ray with unit forward component, so point = origin + depth * ray (pinhole.hpp).
    rx = (cols + 0.5 - 0.5 * w) / f
    ry = (rows + 0.5 - 0.5 * h) / f
    forward, right, down = camera_axes(cam[3], cam[4])
    rays = rx[:, None] * right + ry[:, None] * down + forward
    return cam[None, :3] + z[:, None] * rays
