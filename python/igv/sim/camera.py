"""The benchmark robot's RGB-D + semantic camera over a box world (thin wrapper of ``igv._core.sim``).

Depth is the z-buffer distance along the optical axis (``cpp/igv/mapping/pinhole.hpp``), NaN outside
``[min_depth, max_depth]``; instance / category ids are -1 wherever depth is NaN. The ray casting runs in
C++ with the GIL released; ``render_rgb`` colours a frame by category for figures.
"""

from __future__ import annotations

import colorsys
from collections.abc import Sequence

import numpy as np

from igv import native_core
from igv.core.observation import CameraConfig
from igv.sim.observation import SimObservation

BACKGROUND_RGB = (24, 24, 28)  # pixels with no return (sky through a door, beyond max depth)


class Camera:
    """Renders frames of one box world with one camera configuration.

    ``world`` is an ``igv._core.sim.BoxWorld``; ``config`` fixes resolution, HFOV and depth range. The
    camera pose is (x, y, z, yaw, pitch): z is the lens height, yaw CCW from +x, pitch positive up.
    """

    def __init__(self, world, config: CameraConfig | None = None) -> None:
        self.world = world
        self.config = config if config is not None else CameraConfig()

    def pose_from_robot(self, x: float, y: float, yaw: float, pitch: float = 0.0) -> np.ndarray:
        """The (5,) camera pose of a robot at (x, y, yaw) with the camera at the configured mount height."""
        return np.array([x, y, self.config.mount_height, yaw, pitch], dtype=np.float64)

    def new_frame(self) -> dict[str, np.ndarray]:
        """Preallocated buffers for ``render_into`` (depth float32, instance / category int32, (H, W))."""
        shape = (self.config.height, self.config.width)
        return {
            "depth": np.empty(shape, dtype=np.float32),
            "instance": np.empty(shape, dtype=np.int32),
            "category": np.empty(shape, dtype=np.int32),
        }

    def render(self, camera_pose: Sequence[float] | np.ndarray) -> dict[str, np.ndarray]:
        """A fresh frame: dict(depth (H, W) float32 m, instance (H, W) int32, category (H, W) int32)."""
        c = self.config
        depth, instance, category = self.world.render(
            np.asarray(camera_pose, dtype=np.float64), c.width, c.height, c.hfov, c.min_depth, c.max_depth
        )
        return {"depth": depth, "instance": instance, "category": category}

    def render_into(self, camera_pose: Sequence[float] | np.ndarray, frame: dict[str, np.ndarray]) -> None:
        """Renders into the buffers of ``frame`` (from ``new_frame``) without allocating."""
        c = self.config
        self.world.render_into(
            np.asarray(camera_pose, dtype=np.float64),
            c.hfov,
            c.min_depth,
            c.max_depth,
            frame["depth"],
            frame["instance"],
            frame["category"],
        )

    def observe(
        self, x: float, y: float, yaw: float, step: int = 0, palette: np.ndarray | None = None
    ) -> SimObservation:
        """The frame of a robot at (x, y, yaw) as the simulated robot senses it: RGB coloured with
        ``palette`` (black without one), depth, the camera pose and the ground-truth layers."""
        pose = self.pose_from_robot(x, y, yaw)
        frame = self.render(pose)
        if palette is None:
            rgb = np.zeros((*frame["depth"].shape, 3), dtype=np.uint8)
        else:
            rgb = self.render_rgb(frame["category"], frame["depth"], palette)
        return SimObservation(
            rgb=rgb,
            depth=frame["depth"],
            pose=np.array([x, y, yaw], dtype=np.float64),
            camera=pose,
            step=step,
            instance=frame["instance"],
            category=frame["category"],
        )

    def render_rgb(self, category: np.ndarray, depth: np.ndarray, palette: np.ndarray) -> np.ndarray:
        """See the module-level ``render_rgb``; shading uses this camera's maximum depth."""
        return render_rgb(category, depth, palette, max_depth=self.config.max_depth)


def default_palette(num_categories: int, seed: int = 0) -> np.ndarray:
    """(K, 3) uint8 distinct colours: hues spaced by the golden ratio from a seeded start hue."""
    if num_categories < 0:
        raise ValueError(f"num_categories must be >= 0, got {num_categories}")
    start = np.random.default_rng(seed).random()
    hues = (start + 0.618033988749895 * np.arange(num_categories)) % 1.0
    rgb = [colorsys.hsv_to_rgb(h, 0.55 + 0.35 * (i % 2), 0.95) for i, h in enumerate(hues)]
    return (np.asarray(rgb, dtype=np.float64).reshape(-1, 3) * 255.0).round().astype(np.uint8)


def render_rgb(
    category: np.ndarray, depth: np.ndarray, palette: np.ndarray, max_depth: float = 5.0
) -> np.ndarray:
    """(H, W, 3) uint8 picture for figures: each pixel gets its category's palette colour, darkened
    linearly with distance (to 40 % at ``max_depth``) so that surfaces of one category stay readable;
    pixels without a return (category -1 or NaN depth) get ``BACKGROUND_RGB``."""
    category = np.asarray(category)
    depth = np.asarray(depth, dtype=np.float32)
    palette = np.asarray(palette)
    if category.ndim != 2 or depth.shape != category.shape:
        raise ValueError(f"category and depth must be one (H, W) shape, got {category.shape}, {depth.shape}")
    if palette.ndim != 2 or palette.shape[1] != 3:
        raise ValueError(f"palette must be (K, 3) RGB, got shape {palette.shape}")
    if not max_depth > 0.0:
        raise ValueError(f"max_depth must be > 0, got {max_depth}")
    # One native pass (this runs every simulator step); it names any category id without a colour.
    table = np.vstack([palette, np.asarray(BACKGROUND_RGB)[None, :]]).astype(np.float32)
    return native_core().sim.shade_by_category(category.astype(np.int32, copy=False), depth, table, max_depth)
