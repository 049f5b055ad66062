"""The robot-side core types: what a robot senses (:class:`Observation`), its camera model
(:class:`CameraConfig`) and what it does (:class:`Action`, the motion limits).

Nothing here knows about the simulator; the simulator's observation extends :class:`Observation` with its
ground-truth layers (``igv.sim.observation.SimObservation``).
"""

from igv.core.motion import MAX_FORWARD, MAX_STEPS, MAX_TURN, STOP, Action
from igv.core.observation import CameraConfig, Observation

__all__ = ["MAX_FORWARD", "MAX_STEPS", "MAX_TURN", "STOP", "Action", "CameraConfig", "Observation"]
