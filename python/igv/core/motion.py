"""The robot's command and motion limits (DESIGN.md, "Simulator and benchmark": a unicycle that turns in
place by at most 30 degrees and drives at most 0.25 m per decision step)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_FORWARD = 0.25  # metres per decision step
MAX_TURN = math.radians(30.0)  # radians per decision step
MAX_STEPS = 500  # the search budget in decision steps


@dataclass(frozen=True)
class Action:
    """Turn (radians, counter-clockwise positive), then forward (metres); ``stop`` ends the search."""

    forward: float = 0.0
    turn: float = 0.0
    stop: bool = False

    @classmethod
    def parse(cls, action: Action | str | tuple | list | np.ndarray) -> Action:
        if isinstance(action, Action):
            return action
        if isinstance(action, str):
            if action.lower() == "stop":
                return cls(stop=True)
            raise ValueError(f"unknown action {action!r}: use 'stop', Action(...) or (forward, turn)")
        values = np.asarray(action, dtype=np.float64).ravel()
        if values.shape != (2,):
            raise ValueError(f"action must be (forward, turn), got shape {values.shape}")
        return cls(float(values[0]), float(values[1]))


STOP = Action(stop=True)
