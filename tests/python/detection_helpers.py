"""A detection at a map point, for the goal-tracking tests (the agent reads only score, trust and points)."""

from __future__ import annotations

import numpy as np

from igv.perception.base import Detection


def detection_at(xy, score=0.9, trustworthy=True) -> Detection:
    return Detection(
        box=np.array([10.0, 10.0, 20.0, 20.0]),
        mask=np.zeros((120, 160), dtype=bool),
        score=score,
        category="vase",
        points3d=np.array([[xy[0], xy[1], 0.8]]),
        trustworthy=trustworthy,
    )
