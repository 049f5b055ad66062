"""Perception on the robot: VLM scorers (sim(I_t, Q_k) of eq. 6) and target detectors.

The interfaces import cheaply; the transformers-backed models (:class:`Blip2ItmScorer`,
:class:`GroundingDinoSamDetector`) are imported on first use, so that a run with other backends never pays
for importing transformers. The simulator's backends, which read ground truth, are in
``igv.sim.perception``; ``igv.runs.backends`` builds any of them by name.
"""

from __future__ import annotations

import importlib
from typing import Any

from igv.perception.base import Detection, Detector, TrustPolicy, VlmScorer, observation_value
from igv.perception.geometry import back_project

_LAZY = {
    "Blip2ItmScorer": "igv.perception.blip2",
    "GroundingDinoSamDetector": "igv.perception.grounded_sam",
}

__all__ = [
    "Detection",
    "Detector",
    "TrustPolicy",
    "VlmScorer",
    "back_project",
    "observation_value",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'igv.perception' has no attribute {name!r}")
