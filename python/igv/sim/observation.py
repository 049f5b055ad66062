"""What the simulated robot senses: the robot's observation plus the simulator's ground-truth layers."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from igv import native_core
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

    @cached_property
    def instance_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(ids ascending, category at each id's first pixel, pixel counts, median finite depth or NaN) of
        the instances in the frame, computed once per frame: the simulated detector and captioner both
        read it every step. The layers are not to be changed after it is first read."""
        return native_core().sim.instance_stats(self.instance, self.category, self.depth)


# The layers a simulated backend validates before reading them (igv.perception.base.check_observation).
GROUND_TRUTH_LAYERS = ("depth", "instance", "category")
