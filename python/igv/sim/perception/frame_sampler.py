"""Seeded camera frames along random walks through a world, for perception benchmarks and measurements.

A walk starts on a random navigable cell and moves like the benchmark robot (0.25 m forward or a 30 deg
turn per step, forward moves only onto navigable cells), so consecutive frames overlap the way an
episode's do; that matters for anything cached by caption. The episode runner has its own agent loop;
this sampler exists so perception can be measured without it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from igv.core.observation import CameraConfig
from igv.sim.camera import Camera, default_palette
from igv.sim.observation import SimObservation
from igv.sim.world import World

STEP_M = 0.25
TURN_RAD = math.radians(30.0)


def random_walk_frames(
    world: World, steps: int, seed: int, camera: CameraConfig | None = None, forward_prob: float = 0.6
) -> Iterator[SimObservation]:
    """Yield ``steps`` Observations (step = 0..steps-1) of one seeded random walk in ``world``."""
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    rng = np.random.default_rng(seed)
    cam = Camera(world.box_world, camera or CameraConfig())
    palette = default_palette(len(world.categories))
    cells = np.argwhere(world.navigable)
    if len(cells) == 0:
        raise ValueError(f"world {world.name!r} has no navigable cell to start a walk on")
    g = world.grid
    row, col = cells[rng.integers(len(cells))]
    x = g.origin_x + (col + 0.5) * g.resolution
    y = g.origin_y + (row + 0.5) * g.resolution
    yaw = rng.uniform(-math.pi, math.pi)
    for step in range(steps):
        yield cam.observe(x, y, yaw, step, palette)
        if rng.random() < forward_prob:
            nx, ny = x + STEP_M * math.cos(yaw), y + STEP_M * math.sin(yaw)
            if world.is_navigable((nx, ny)):
                x, y = nx, ny
            else:
                yaw += TURN_RAD * rng.choice([-1.0, 1.0])
        else:
            yaw += TURN_RAD * rng.choice([-1.0, 1.0])
        yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
