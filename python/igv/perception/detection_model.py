"""The detector's error model: how likely one view detects an object of a given size at a given distance.

    P(detect | present, d, a) = recall_max * sigmoid((a - area50) / area_width)
                                * sigmoid((distance50 - d) / distance_width)

with a the object's pixel fraction and d its distance. The defaults are the simulated detector's own
curve (``igv.sim.perception.sim_detector.SimDetectorParams``); for a real detector set them to its
measured recall. Two consumers share it so the method and its memory agree on what "would have been
seen" means:

* the explored mask M_exp (paper eq. 10): a cell counts as explored only within the distance at which the
  target, at its category's typical size, would be detected (:meth:`DetectionModel.detection_range`);
* the lifelong scene-graph update (``igv.scene_graph.update``): the miss model that lowers an anchor's
  belief when it was in view and not detected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


def _sigmoid(x: float) -> float:
    # Stable for large |x| (a far-away or huge object): no overflow in exp.
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


@dataclass(frozen=True)
class DetectionModel:
    """P(detect | present, d, a) = recall_max * sigmoid((a - area50) / area_width)
    * sigmoid((distance50 - d) / distance_width): the simulated detector's error model
    (``SimDetectorParams``, whose defaults these are), a the visible pixel fraction, d the distance (m).

    For a real detector set the curve to its measured recall: ``recall_max`` at close range, the
    distance ``distance50`` and pixel fraction ``area50`` where recall halves (``docs/lifelong.md``).
    ``hfov_deg`` and ``aspect`` (H / W) are the camera's, to turn an object's size into a pixel fraction;
    ``camera_height`` (m) its mount height, to know from how far a high or low object is in the frame."""

    recall_max: float = 0.95
    area50: float = 0.0015
    area_width: float = 0.0005
    distance50: float = 4.0
    distance_width: float = 0.4
    hfov_deg: float = 79.0
    aspect: float = 0.75
    camera_height: float = 0.88

    def __post_init__(self) -> None:
        if not 0.0 <= self.recall_max <= 1.0:
            raise ValueError(f"recall_max must be in [0, 1], got {self.recall_max}")
        for name in ("area_width", "distance_width", "aspect"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"hfov_deg must be in (0, 180), got {self.hfov_deg}")

    @classmethod
    def like(cls, detector_params: Any, camera: Any = None) -> DetectionModel:
        """The model of any object with the same field names (e.g. ``SimDetectorParams``) and a camera
        with ``hfov_deg``, ``width`` and ``height`` (e.g. ``CameraConfig``)."""
        names = ("recall_max", "area50", "area_width", "distance50", "distance_width")
        values = {n: float(getattr(detector_params, n)) for n in names}
        if camera is not None:
            values["hfov_deg"] = float(camera.hfov_deg)
            values["aspect"] = float(camera.height) / float(camera.width)
            values["camera_height"] = float(camera.mount_height)
        return cls(**values)

    def probability(self, area_fraction: float, distance: float) -> float:
        """P(detect | present) in one view of pixel fraction ``area_fraction`` at ``distance`` metres."""
        if not math.isfinite(distance):
            return 0.0
        area = _sigmoid((area_fraction - self.area50) / self.area_width)
        near = _sigmoid((self.distance50 - distance) / self.distance_width)
        return self.recall_max * area * near

    def distance_in_view(self, height: float) -> float:
        """The closest ground distance at which a point at ``height`` is inside the vertical field of view of
        a level camera: |height - camera_height| / tan(vfov / 2), tan(vfov / 2) = tan(hfov / 2) * aspect."""
        tan_half_v = math.tan(math.radians(self.hfov_deg) / 2.0) * self.aspect
        return abs(height - self.camera_height) / tan_half_v

    def area_fraction(self, extent: np.ndarray, distance: float) -> float:
        """Pixel fraction of a box of ``extent`` (dx, dy, dz) at ``distance``: its mean projected area
        (Cauchy: a quarter of the surface, (dx dy + dx dz + dy dz) / 2) over the image's footprint at that
        distance, (2 d tan(hfov / 2))^2 * aspect."""
        dx, dy, dz = (float(v) for v in extent)
        mean_area = 0.5 * (dx * dy + dx * dz + dy * dz)
        half = math.tan(math.radians(self.hfov_deg) / 2.0)
        image = (2.0 * distance * half) ** 2 * self.aspect
        return mean_area / image if image > 0 else 1.0

    def detection_range(self, extent: Any) -> float:
        """The distance (m) at which a box of ``extent`` (dx, dy, dz) fills ``area50`` of the image, the
        pixel fraction where the area factor is 1/2, capped at ``distance50`` where the distance factor is
        1/2: beyond it one view more likely misses the object than detects it. ``area_fraction`` falls
        as 1 / d^2, so the distance solves area_fraction(extent, d) = area50 in closed form."""
        at_one_metre = self.area_fraction(np.asarray(extent, dtype=float), 1.0)
        if not at_one_metre > 0:
            return 0.0
        return min(self.distance50, math.sqrt(at_one_metre / self.area50))


def typical_extent(category: str) -> np.ndarray | None:
    """(long, short, height) in metres midway between the smallest and the largest object of the
    category (``igv.knowledge.sizes``, category-level commonsense); None for a category not listed."""
    from igv.knowledge.sizes import CATEGORY_MIN_SIZES, CATEGORY_SIZES

    if category not in CATEGORY_SIZES or category not in CATEGORY_MIN_SIZES:
        return None
    return 0.5 * (np.asarray(CATEGORY_SIZES[category]) + np.asarray(CATEGORY_MIN_SIZES[category]))


def target_explore_range(category: str, model: DetectionModel, cap: float) -> float:
    """How far a cell counts as explored for ``category`` (M_exp of eq. 10: "a target there would have been
    seen"): the detector's range for the category's typical size, at most ``cap``; ``cap`` for a category
    of unknown size. A remote control (about 1.6 m) is explored closer to the robot than a vase (3.6 m)."""
    extent = typical_extent(category)
    if extent is None:
        return cap
    return min(cap, model.detection_range(extent))


# The share of a target's height whose point must be in view (M_exp's probe, MapConfig.explore_probe_height):
# its middle, so that at least about half of it shows above whatever stands in front of it.
PROBE_FRACTION = 0.5


def target_probe_height(category: str, default: float) -> float:
    """The probe height (m) of M_exp for ``category``: ``PROBE_FRACTION`` of its typical height, so a
    cell counts as seen when a target standing there would have shown its middle (a vase ~0.09 m, a
    house plant ~0.3 m, a book ~0.02 m); ``default`` for a category of unknown size."""
    extent = typical_extent(category)
    if extent is None:
        return default
    return PROBE_FRACTION * float(extent[2])
