"""The detector's error model and the explored-mask reach it gives each target (M_exp, eq. 10)."""

import math

import numpy as np
import pytest

from igv.perception.detection_model import (
    DetectionModel,
    target_explore_range,
    typical_extent,
)


def test_detection_range_of_a_10_cm_cube_by_hand():
    model = DetectionModel(hfov_deg=90.0, aspect=0.75, area50=0.0015, distance50=4.0)
    # Mean projected area of a 0.1 m cube (Cauchy): (3 * 0.01) / 2 = 0.015 m^2. At distance d the image
    # covers (2 d tan 45deg)^2 * 0.75 = 3 d^2 m^2, so the pixel fraction is 0.005 / d^2 = area50 at
    # d = sqrt(0.005 / 0.0015) = 1.8257 m.
    d = model.detection_range((0.1, 0.1, 0.1))
    assert d == pytest.approx(math.sqrt(0.005 / 0.0015), rel=1e-12)
    # There the area factor is exactly 1/2: P = recall_max * 1/2 * sigmoid((4 - d) / 0.4).
    near = 1.0 / (1.0 + math.exp(-(4.0 - d) / 0.4))
    p = model.probability(model.area_fraction(np.array([0.1, 0.1, 0.1]), d), d)
    assert p == pytest.approx(model.recall_max * 0.5 * near, rel=1e-9)


def test_detection_range_stops_at_distance50_for_large_objects():
    model = DetectionModel(distance50=4.0)
    assert model.detection_range((2.0, 1.0, 0.5)) == 4.0
    assert model.detection_range((0.0, 0.0, 0.0)) == 0.0


def test_small_targets_are_explored_closer_than_large_ones():
    model = DetectionModel()
    remote = target_explore_range("RemoteControl", model, cap=3.0)
    mug = target_explore_range("Mug", model, cap=3.0)
    assert remote < mug < 3.0
    # A vase and a laptop are detected beyond the cap: the cap decides.
    assert target_explore_range("Vase", model, cap=3.0) == 3.0
    assert target_explore_range("Laptop", model, cap=3.0) == 3.0
    # An unknown category keeps the configured reach.
    assert typical_extent("Unicorn") is None
    assert target_explore_range("Unicorn", model, cap=2.5) == 2.5


def test_typical_extent_lies_between_the_smallest_and_largest_object():
    from igv.knowledge.sizes import CATEGORY_MIN_SIZES, CATEGORY_SIZES

    extent = typical_extent("Mug")
    assert np.all(np.asarray(CATEGORY_MIN_SIZES["Mug"]) <= extent)
    assert np.all(extent <= np.asarray(CATEGORY_SIZES["Mug"]))


def test_a_search_explores_only_as_far_as_its_target_is_detected():
    from igv.core.observation import CameraConfig
    from igv.mapping.state import MapConfig
    from igv.perception.detection_model import DetectionModel
    from igv.runs.agent import maps_for_target

    camera = CameraConfig()
    model = DetectionModel(
        hfov_deg=camera.hfov_deg, aspect=camera.height / camera.width, camera_height=camera.mount_height
    )
    remote = maps_for_target(MapConfig(), "RemoteControl", camera)
    assert remote.explore_range == pytest.approx(model.detection_range(typical_extent("RemoteControl")))
    assert remote.explore_range < 2.0
    assert maps_for_target(MapConfig(), "Vase", camera).explore_range == 3.0
    fixed = MapConfig(explore_range_by_target=False)
    assert maps_for_target(fixed, "RemoteControl", camera).explore_range == 3.0


def test_a_search_probes_the_explored_mask_at_its_targets_middle():
    from igv.core.observation import CameraConfig
    from igv.mapping.state import MapConfig
    from igv.perception.detection_model import PROBE_FRACTION
    from igv.runs.agent import maps_for_target

    camera = CameraConfig()
    by_target = MapConfig(explore_probe_by_target=True, explore_probe_height=0.2)
    plant = maps_for_target(by_target, "HousePlant", camera)
    # sizes.py: a house plant is 0.61 m tall midway between its smallest and largest, so its middle 0.305 m
    assert plant.explore_probe_height == pytest.approx(PROBE_FRACTION * 0.61)
    assert maps_for_target(by_target, "Book", camera).explore_probe_height == pytest.approx(0.02)
    assert maps_for_target(by_target, "NoSuchThing", camera).explore_probe_height == 0.2  # unknown size
    assert maps_for_target(MapConfig(), "HousePlant", camera).explore_probe_height == 0.0  # off by default
