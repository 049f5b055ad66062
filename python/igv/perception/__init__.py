"""Perception: VLM scorers (sim(I_t, Q_k) of eq. 6) and target detectors, real and simulated.

The interfaces import cheaply. The simulator backends (:class:`CaptionEmbeddingScorer`,
:class:`OracleScorer`, :class:`SimDetector`) and the transformers-backed real models
(:class:`Blip2ItmScorer`, :class:`GroundingDinoSamDetector`) are imported on first use, so that a
simulation run never pays for importing transformers.
"""

from __future__ import annotations

import importlib
from typing import Any

from igv.perception.base import Detection, Detector, TrustPolicy, VlmScorer, observation_value
from igv.perception.geometry import back_project

_LAZY = {
    "Blip2ItmScorer": "igv.perception.blip2",
    "GroundingDinoSamDetector": "igv.perception.grounded_sam",
    "CaptionEmbeddingScorer": "igv.perception.caption",
    "CaptionNoise": "igv.perception.caption",
    "OracleScorer": "igv.perception.oracle",
    "OracleParams": "igv.perception.oracle",
    "SimDetector": "igv.perception.sim_detector",
    "SimDetectorParams": "igv.perception.sim_detector",
    "CONFUSION_GROUPS": "igv.perception.confusion",
    "confusable_with": "igv.perception.confusion",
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
