"""What the simulated robot senses: the robot's observation plus the simulator's ground-truth layers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from igv.core.observation import Observation

__all__ = ["GROUND_TRUTH_LAYERS", "SimObservation"]


@dataclass(kw_only=True)
class SimObservation(Observation):
    """A rendered frame: :class:`~igv.core.observation.Observation` + ground truth for the simulated backends.

    instance: (H, W) int32 world instance id, -1 = none; category: (H, W) int32 index into
    ``World.categories``, -1 = none. Only the simulator's perception backends and evaluators read them.
    """

    instance: np.ndarray
    category: np.ndarray


# The layers a simulated backend validates before reading them (igv.perception.base.check_observation).
GROUND_TRUTH_LAYERS = ("depth", "instance", "category")
