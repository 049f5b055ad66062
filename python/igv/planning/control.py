"""Unicycle command helpers shared by the agent's goal approach, the IGV-RRT policy and the baselines."""

from __future__ import annotations

import math

import numpy as np

from igv.core.motion import MAX_FORWARD, MAX_TURN, Action


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def steer_towards(pose: np.ndarray, target: np.ndarray, allow_forward: bool = True) -> Action:
    """Unicycle command towards a point: turn first (at most 30 degrees), drive once roughly aligned."""
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    distance = math.hypot(dx, dy)
    error = wrap_angle(math.atan2(dy, dx) - pose[2])
    turn = float(np.clip(error, -MAX_TURN, MAX_TURN))
    residual = abs(error - turn)
    forward = 0.0
    if allow_forward and residual < math.radians(30.0):
        forward = min(MAX_FORWARD, distance) * math.cos(residual)
    return Action(forward=forward, turn=turn)


def lookahead_point(path: np.ndarray, position: np.ndarray, lookahead: float) -> np.ndarray:
    """The first path point at least ``lookahead`` from the robot, else the path's end."""
    far = np.linalg.norm(path - position[None, :], axis=1) >= lookahead
    return path[int(np.argmax(far))] if far.any() else path[-1]
