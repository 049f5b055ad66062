"""ROS message <-> numpy conversions: every image encoding, depth units and no-return values, byte order,
padded rows, bad messages, poses, CameraInfo intrinsics and the rectification onto the project's pinhole."""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from igv.core.observation import CameraConfig
from igv.perception.geometry import focal_length
from igv.ros.convert import (
    Intrinsics,
    PinholeRectifier,
    camera_config_from_info,
    image_to_numpy,
    numpy_to_image_fields,
    observation_from_frame,
    pose_from_odometry,
    pose_from_transform,
    quaternion_from_yaw,
    yaw_from_quaternion,
)


def _msg(**fields) -> SimpleNamespace:
    return SimpleNamespace(**fields)


def _image_msg(array: np.ndarray, encoding: str) -> SimpleNamespace:
    return _msg(**numpy_to_image_fields(array, encoding))


def _rospy_msgs():
    """sensor_msgs / nav_msgs classes from Debian's ROS, or a skip with the reason."""
    from igv.ros.system import ensure_ros_modules

    try:
        sensor, nav = ensure_ros_modules(["sensor_msgs.msg", "nav_msgs.msg"])
    except RuntimeError as exc:
        pytest.skip(f"ROS message packages not importable: {exc}")
    return sensor, nav


RNG = np.random.default_rng(0)
RGB = RNG.integers(0, 256, size=(5, 7, 3), dtype=np.uint8)


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "rgba8", "bgra8"])
def test_colour_round_trip_is_exact(encoding):
    np.testing.assert_array_equal(image_to_numpy(_image_msg(RGB, encoding)), RGB)


def test_bgr8_bytes_are_swapped_to_rgb():
    msg = _msg(height=1, width=2, encoding="bgr8", is_bigendian=0, step=6, data=bytes([1, 2, 3, 4, 5, 6]))
    np.testing.assert_array_equal(image_to_numpy(msg), [[[3, 2, 1], [6, 5, 4]]])
    rgba = _msg(height=1, width=1, encoding="bgra8", is_bigendian=0, step=4, data=bytes([10, 20, 30, 99]))
    np.testing.assert_array_equal(image_to_numpy(rgba), [[[30, 20, 10]]])


def test_mono8_round_trip_replicates_the_grey_channel():
    grey = RGB[:, :, 0]
    out = image_to_numpy(_image_msg(grey, "mono8"))
    assert out.shape == (5, 7, 3)
    for c in range(3):
        np.testing.assert_array_equal(out[:, :, c], grey)
    # Colour input to mono8 is reduced to BT.601 luma.
    luma = image_to_numpy(_image_msg(np.array([[[255, 0, 0]]], np.uint8), "mono8"))
    assert luma[0, 0, 0] == round(0.299 * 255)


def test_16uc1_millimetres_become_metres_and_zero_is_no_return():
    mm = np.array([[1000, 0, 65535], [1, 2500, 0]], dtype="<u2")
    msg = _msg(height=2, width=3, encoding="16UC1", is_bigendian=0, step=6, data=mm.tobytes())
    depth = image_to_numpy(msg)
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth, [[1.0, np.nan, 65.535], [0.001, 2.5, np.nan]], rtol=1e-6)


def test_16uc1_round_trip_within_half_a_millimetre_and_no_return_encodes_as_zero():
    metres = np.array([[0.5004, 1.23456, np.nan], [np.inf, -1.0, 70.0]], dtype=np.float32)
    fields = numpy_to_image_fields(metres, "16UC1")
    np.testing.assert_array_equal(np.frombuffer(fields["data"], "<u2"), [500, 1235, 0, 0, 0, 0])
    back = image_to_numpy(_msg(**fields))
    np.testing.assert_allclose(back[0, :2], metres[0, :2], atol=5e-4)
    assert np.isnan(back[0, 2]) and np.isnan(back[1]).all()


def test_32fc1_zero_inf_and_negative_are_no_return_and_valid_values_are_exact():
    values = np.array([[1.5, 0.0, np.inf], [-np.inf, -2.0, np.nan], [3.25, 4.0, 0.001]], dtype="<f4")
    msg = _msg(height=3, width=3, encoding="32FC1", is_bigendian=0, step=12, data=values.tobytes())
    depth = image_to_numpy(msg)
    expected = np.array([[1.5, np.nan, np.nan], [np.nan, np.nan, np.nan], [3.25, 4.0, 0.001]], np.float32)
    np.testing.assert_array_equal(depth, expected)  # NaN == NaN for assert_array_equal
    np.testing.assert_array_equal(image_to_numpy(_image_msg(expected, "32FC1")), expected)


def test_32sc1_ids_round_trip():
    ids = RNG.integers(-1, 40, size=(4, 6)).astype(np.int32)
    out = image_to_numpy(_image_msg(ids, "32SC1"))
    assert out.dtype == np.int32
    np.testing.assert_array_equal(out, ids)


@pytest.mark.parametrize(("encoding", "dtype"), [("16UC1", ">u2"), ("32FC1", ">f4"), ("32SC1", ">i4")])
def test_big_endian_data_is_read_in_its_byte_order(encoding, dtype):
    values = np.array([[1, 2000], [300, 4]], dtype=dtype)
    msg = _msg(
        height=2, width=2, encoding=encoding, is_bigendian=1, step=2 * values.itemsize, data=values.tobytes()
    )
    out = image_to_numpy(msg)
    scale = 1e-3 if encoding == "16UC1" else 1.0
    np.testing.assert_allclose(out, values.astype(np.float64) * scale, rtol=1e-6)


def test_padded_rows_are_cut_to_their_pixels():
    rows = [bytes([1, 2, 3, 4, 5, 6]) + b"\xff\xee", bytes([7, 8, 9, 10, 11, 12]) + b"\xdd\xcc"]
    msg = _msg(height=2, width=2, encoding="rgb8", is_bigendian=0, step=8, data=b"".join(rows))
    np.testing.assert_array_equal(image_to_numpy(msg), [[[1, 2, 3], [4, 5, 6]], [[7, 8, 9], [10, 11, 12]]])
    # rosbags hands data over as a uint8 array: the same bytes, the same image.
    as_array = _msg(**{**vars(msg), "data": np.frombuffer(msg.data, np.uint8)})
    np.testing.assert_array_equal(image_to_numpy(as_array), image_to_numpy(msg))


def test_bad_encoding_size_and_step_are_value_errors_naming_them():
    good = numpy_to_image_fields(RGB, "rgb8")
    with pytest.raises(ValueError, match="'yuv422'"):
        image_to_numpy(_msg(**{**good, "encoding": "yuv422"}))
    with pytest.raises(ValueError, match=r"step 20 is smaller than .* = 21"):
        image_to_numpy(_msg(**{**good, "step": 20}))
    with pytest.raises(ValueError, match=r"has 104 bytes, expected step\*height = 21\*5 = 105"):
        image_to_numpy(_msg(**{**good, "data": good["data"][:-1]}))
    with pytest.raises(ValueError, match="height=0"):
        image_to_numpy(_msg(**{**good, "height": 0}))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        numpy_to_image_fields(RGB[:, :, 0], "rgb8")
    with pytest.raises(ValueError, match="'jpeg'"):
        numpy_to_image_fields(RGB, "jpeg")


def test_real_rospy_image_serialises_and_reads_back():
    from io import BytesIO

    sensor, _ = _rospy_msgs()
    depth = np.array([[1.25, np.nan, 3.0]], dtype=np.float32)
    msg = sensor.Image(**numpy_to_image_fields(depth, "32FC1"))
    buffer = BytesIO()
    msg.serialize(buffer)
    received = sensor.Image()
    received.deserialize(buffer.getvalue())  # what a subscriber gets: data as bytes
    np.testing.assert_array_equal(image_to_numpy(received), depth)
    colour = sensor.Image(**numpy_to_image_fields(RGB, "bgr8"))
    np.testing.assert_array_equal(image_to_numpy(colour), RGB)


def test_yaw_quaternion_round_trip_and_a_known_rotation():
    for yaw in np.linspace(-math.pi + 1e-6, math.pi - 1e-6, 13):
        assert yaw_from_quaternion(*quaternion_from_yaw(yaw)) == pytest.approx(yaw, abs=1e-12)
    h = math.sqrt(0.5)
    assert yaw_from_quaternion(0.0, 0.0, h, h) == pytest.approx(math.pi / 2)


def test_pose_from_odometry_with_rospy_and_duck_typed_messages():
    _, nav = _rospy_msgs()
    odom = nav.Odometry()
    odom.pose.pose.position.x, odom.pose.pose.position.y = 1.5, -2.0
    q = quaternion_from_yaw(0.7)
    o = odom.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    np.testing.assert_allclose(pose_from_odometry(odom), [1.5, -2.0, 0.7])
    bare = _msg(
        pose=_msg(pose=_msg(position=_msg(x=0.0, y=1.0, z=0.0), orientation=_msg(x=0, y=0, z=0, w=1)))
    )
    np.testing.assert_allclose(pose_from_odometry(bare), [0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        o.w = float("nan")
        pose_from_odometry(odom)


def test_pose_from_a_tf2_lookup_of_the_camera_frame():
    from igv.ros.system import ensure_ros_modules

    try:
        rospy, tf2_ros, geometry = ensure_ros_modules(["rospy", "tf2_ros", "geometry_msgs.msg"])
    except RuntimeError as exc:
        pytest.skip(f"tf2_ros not importable: {exc}")
    buffer = tf2_ros.Buffer(debug=False)  # debug=True would advertise a service on a master

    def transform(parent, child, x, y, z, yaw):
        t = geometry.TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.header.stamp = rospy.Time(1)
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = x, y, z
        r = t.transform.rotation
        r.x, r.y, r.z, r.w = quaternion_from_yaw(yaw)
        return t

    buffer.set_transform(transform("map", "base_link", 2.0, 1.0, 0.0, 0.5), "test")
    buffer.set_transform(transform("base_link", "camera_link", 0.0, 0.0, 0.88, 0.0), "test")
    looked_up = buffer.lookup_transform("map", "camera_link", rospy.Time(1))
    np.testing.assert_allclose(pose_from_transform(looked_up), [2.0, 1.0, 0.5], atol=1e-12)


def _info(width, height, fx, fy, cx, cy, d=()):
    return _msg(width=width, height=height, K=[fx, 0, cx, 0, fy, cy, 0, 0, 1], D=list(d))


def test_camera_info_gives_the_hfov_of_fx_and_keeps_mount_and_range():
    base = CameraConfig(mount_height=0.5, min_depth=0.3, max_depth=4.0)
    f = focal_length(640, math.radians(60.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a centred square K must not warn, for either centre convention
        for cx, cy in ((319.5, 239.5), (320.0, 240.0)):
            cam = camera_config_from_info(_info(640, 480, f, f, cx, cy), base)
            assert (cam.width, cam.height) == (640, 480)
            assert cam.hfov_deg == pytest.approx(60.0)
            assert 2 * math.atan(640 / (2 * f)) == pytest.approx(cam.hfov)
            assert (cam.mount_height, cam.min_depth, cam.max_depth) == (0.5, 0.3, 4.0)
    with pytest.warns(UserWarning, match="rectify"):
        camera_config_from_info(_info(640, 480, f, 1.2 * f, 319.5, 239.5), base)
    with pytest.warns(UserWarning, match="rectify"):
        camera_config_from_info(_info(640, 480, f, f, 330.0, 239.5), base)
    with pytest.warns(UserWarning, match="distortion"):
        camera_config_from_info(_info(640, 480, f, f, 319.5, 239.5, d=[0.1, 0, 0, 0, 0]), base)
    with pytest.raises(ValueError, match="focal"):
        camera_config_from_info(_info(640, 480, 0.0, f, 319.5, 239.5), base)


def test_rectifier_shifts_an_off_centre_principal_point_by_hand():
    # 4x2 camera, fx = fy = 2, principal point one pixel right of the centre (ROS centre is 1.5).
    k = Intrinsics(width=4, height=2, fx=2.0, fy=2.0, cx=2.5, cy=0.5)
    rect = PinholeRectifier(k, CameraConfig())
    assert not rect.identity and rect.config.hfov_deg == pytest.approx(90.0)  # 2 atan(4 / 4)
    src = np.arange(8, dtype=np.float32).reshape(2, 4)
    # Target column u looks along x = (u + 0.5 - 2) / 2, seen at source column 2x + 2.5 = u + 1.
    expected = np.array([[1, 2, 3, np.nan], [5, 6, 7, np.nan]], dtype=np.float32)
    np.testing.assert_array_equal(rect.apply(src), expected)
    ids = rect.apply(np.arange(8, dtype=np.int32).reshape(2, 4))
    np.testing.assert_array_equal(ids, [[1, 2, 3, -1], [5, 6, 7, -1]])
    colour = rect.apply(np.full((2, 4, 3), 9, np.uint8))
    assert (colour[:, 3] == 0).all() and (colour[:, :3] == 9).all()


def test_rectifier_squares_non_square_pixels_by_hand():
    # fy = fx / 2: the source sees twice the vertical angle per pixel. Target row v looks along
    # y = (v + 0.5 - 2) / 2, seen at source row y + 1.5 = v/2 + 0.75 -> nearest rows 1, 1, 2, 2.
    k = Intrinsics(width=4, height=4, fx=2.0, fy=1.0, cx=1.5, cy=1.5)
    src = np.arange(16, dtype=np.int32).reshape(4, 4)
    np.testing.assert_array_equal(PinholeRectifier(k, CameraConfig()).apply(src), src[[1, 1, 2, 2]])


def test_rectifier_resamples_to_a_processing_size_and_is_identity_for_the_pinhole():
    k = Intrinsics(width=8, height=4, fx=4.0, fy=4.0, cx=3.5, cy=1.5)
    src = np.arange(32, dtype=np.int32).reshape(4, 8)
    half = PinholeRectifier(k, CameraConfig(), size=(4, 2))
    assert (half.config.width, half.config.height) == (4, 2)
    assert half.config.hfov_deg == pytest.approx(math.degrees(2 * math.atan(1.0)))
    # Target column u: source 4 (u + 0.5 - 2) / 2 + 3.5 = 2u + 0.5 -> nearest 2u + 1 (half rounds up).
    np.testing.assert_array_equal(half.apply(src), src[1::2, 1::2])
    same = PinholeRectifier(k, CameraConfig())
    assert same.identity and same.apply(src) is src
    with pytest.raises(ValueError, match="CameraInfo says 8x4"):
        same.apply(src[:, :4])


def test_rectified_pixels_see_the_same_world_direction():
    # An off-centre, non-square camera: every target pixel's ray and its source pixel's ray agree
    # to within the source's pixel footprint (nearest neighbour).
    k = Intrinsics(width=64, height=48, fx=50.0, fy=45.0, cx=35.0, cy=21.0)
    rect = PinholeRectifier(k, CameraConfig())
    cam = rect.config
    f = focal_length(cam.width, cam.hfov)
    u = np.arange(cam.width)
    x_target = (u + 0.5 - 0.5 * cam.width) / f
    x_source = (rect._cols - k.cx) / k.fx
    ok = rect._col_ok
    assert np.max(np.abs(x_target[ok] - x_source[ok])) <= 0.5 / k.fx + 1e-12


def test_observation_from_frame_lifts_the_pose_to_the_camera():
    cam = CameraConfig(width=7, height=5, mount_height=0.6)
    depth = np.full((5, 7), 2.0, np.float32)
    obs = observation_from_frame(RGB, depth, np.array([1.0, 2.0, 0.3]), cam, step=4)
    np.testing.assert_allclose(obs.camera, [1.0, 2.0, 0.6, 0.3, 0.0])
    assert obs.step == 4 and obs.stamp == 0.0 and not hasattr(obs, "instance")  # a real camera: no truth
    labels = np.arange(35, dtype=np.int64).reshape(5, 7)
    semantic = observation_from_frame(
        RGB, depth, np.zeros(3), cam, instance=labels, category=labels, stamp=2.5
    )
    assert semantic.stamp == 2.5 and semantic.instance.dtype == np.int32 and semantic.category[4, 6] == 34
    with pytest.raises(ValueError, match="category must be"):
        observation_from_frame(RGB, depth, np.zeros(3), cam, instance=labels)
    with pytest.raises(ValueError, match="depth must be"):
        observation_from_frame(RGB, depth[:4], np.zeros(3), cam)
    with pytest.raises(ValueError, match="rgb must be"):
        observation_from_frame(RGB, depth, np.zeros(3), CameraConfig())
    with pytest.raises(ValueError, match="pose must be"):
        observation_from_frame(RGB, depth, np.array([0.0, np.nan, 0.0]), cam)
