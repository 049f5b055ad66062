"""Back-projection agrees with the pinhole model of cpp/igv/mapping/pinhole.hpp, and trust/box helpers."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from igv.perception.base import TrustPolicy, mask_box
from igv.perception.geometry import back_project, focal_length


def test_hand_computed_corner_pixel():
    # 2x2 image, hfov 90 deg -> f = 1; top-left pixel centre is (-0.5, -0.5) in normalised coordinates.
    depth = np.full((2, 2), 2.0, dtype=np.float32)
    mask = np.zeros((2, 2), bool)
    mask[0, 0] = True
    pts = back_project(depth, mask, np.array([1.0, 2.0, 0.5, 0.0, 0.0]), math.pi / 2)
    # Looking along +x: image left is +y, image up is +z; depth 2 along the axis.
    np.testing.assert_allclose(pts, [[3.0, 3.0, 1.5]])


def test_points_reproject_to_their_pixels_with_an_independent_rotation():
    rng = np.random.default_rng(3)
    h, w, hfov = 12, 16, math.radians(79.0)
    camera = np.array([1.5, -2.0, 0.88, 0.7, -0.25])
    depth = rng.uniform(0.6, 4.0, (h, w)).astype(np.float32)
    depth[3, 4] = np.nan
    mask = rng.random((h, w)) < 0.5
    pts = back_project(depth, mask, camera, hfov)
    rows, cols = np.nonzero(mask & np.isfinite(depth))
    assert pts.shape == (len(rows), 3)
    # Independent camera frame: yaw about z, then pitch raising +x toward +z (rotation about y by -pitch).
    rot = Rotation.from_euler("ZY", [camera[3], -camera[4]]).as_matrix()
    forward, right, down = rot @ [1, 0, 0], rot @ [0, -1, 0], rot @ [0, 0, -1]
    rel = pts - camera[:3]
    z = rel @ forward
    f = focal_length(w, hfov)
    np.testing.assert_allclose(z, depth[rows, cols], rtol=1e-6)
    np.testing.assert_allclose((rel @ right) / z * f + w / 2, cols + 0.5, atol=1e-6)
    np.testing.assert_allclose((rel @ down) / z * f + h / 2, rows + 0.5, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mask": np.zeros((3, 3), bool)}, "mask must have"),
        ({"camera": np.zeros(3)}, "camera must be 5"),
        ({"camera": np.array([0, 0, 0, np.nan, 0])}, "camera must be 5"),
        ({"hfov": 3.5}, "hfov must be in"),
    ],
)
def test_back_project_rejects_bad_input(kwargs, message):
    args = {
        "depth": np.ones((2, 2), np.float32),
        "mask": np.ones((2, 2), bool),
        "camera": np.zeros(5),
        "hfov": 1.0,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        back_project(**args)


def test_trust_policy_flags_border_close_and_depthless_detections():
    policy = TrustPolicy(min_distance=1.0, border_px=1)
    depth = np.full((10, 10), 2.0, np.float32)
    inner = np.zeros((10, 10), bool)
    inner[3:6, 3:6] = True
    assert policy.assess(inner, depth[inner])
    touching = inner.copy()
    touching[3:6, 9] = True
    assert not policy.assess(touching, depth[touching])
    assert not policy.assess(inner, np.full(9, 0.8, np.float32))
    assert not policy.assess(inner, np.full(9, np.nan, np.float32))
    np.testing.assert_array_equal(mask_box(inner), [3, 3, 6, 6])
    np.testing.assert_array_equal(mask_box(np.zeros((4, 4), bool)), [0, 0, 0, 0])
