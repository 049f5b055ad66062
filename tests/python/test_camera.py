"""The C++ box-world camera against a brute-force Python ray caster, plus validation and RGB shading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from igv import native_core
from igv.core.observation import CameraConfig
from igv.sim.camera import BACKGROUND_RGB, Camera, default_palette, render_rgb

sim = native_core().sim


# ---------------------------------------------------------------------------------------------------
# Reference: for every pixel, test every box with a slab test (written for reading, not speed).
# ---------------------------------------------------------------------------------------------------
def pixel_rays(pose: np.ndarray, width: int, height: int, hfov: float) -> np.ndarray:
    """(H, W, 3) world rays with a unit component along the optical axis (pinhole.hpp, re-derived)."""
    _, _, _, yaw, pitch = pose
    focal = 0.5 * width / math.tan(0.5 * hfov)
    forward = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    down = np.cross(forward, right)
    u = (np.arange(width) + 0.5 - 0.5 * width) / focal
    v = (np.arange(height) + 0.5 - 0.5 * height) / focal
    return u[None, :, None] * right + v[:, None, None] * down + forward


def box_entry(box: np.ndarray, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Ray parameter where each ray (..., 3) first meets the closed box (0 when inside), inf on a miss."""
    cx, cy, cz, sx, sy, sz, yaw = box
    c, s = math.cos(yaw), math.sin(yaw)
    rel = origin - np.array([cx, cy, cz])
    # Into the box frame: rotate by -yaw about z.
    p = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], rel[2]])
    d = np.stack(
        [c * dirs[..., 0] + s * dirs[..., 1], -s * dirs[..., 0] + c * dirs[..., 1], dirs[..., 2]], -1
    )
    half = 0.5 * np.array([sx, sy, sz])
    t_near = np.full(dirs.shape[:-1], -np.inf)
    t_far = np.full(dirs.shape[:-1], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            parallel = d[..., k] == 0.0
            a = (-half[k] - p[k]) / d[..., k]
            b = (half[k] - p[k]) / d[..., k]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            outside_slab = parallel & (abs(p[k]) > half[k])
            t_near = np.where(parallel, t_near, np.maximum(t_near, lo))
            t_far = np.where(parallel, t_far, np.minimum(t_far, hi))
            t_far = np.where(outside_slab, -np.inf, t_far)
    hit = (t_near <= t_far) & (t_far >= 0.0)
    return np.where(hit, np.maximum(t_near, 0.0), np.inf)


def brute_force_render(boxes, instance_ids, category_ids, pose, width, height, hfov, min_depth, max_depth):
    """Returns depth, instance, category and a mask of pixels whose two nearest surfaces are within 1e-6."""
    rays = pixel_rays(pose, width, height, hfov)
    t_all = np.stack([box_entry(b, np.asarray(pose[:3]), rays) for b in boxes])  # (N, H, W)
    order = np.argsort(t_all, axis=0, kind="stable")
    nearest = order[0]
    t1 = np.take_along_axis(t_all, order[:1], 0)[0]
    t2 = np.take_along_axis(t_all, order[1:2], 0)[0] if len(boxes) > 1 else np.full_like(t1, np.inf)
    seen = (t1 < max_depth) & (t1 >= min_depth)
    depth = np.where(seen, t1, np.nan).astype(np.float32)
    instance = np.where(seen, instance_ids[nearest], -1)
    category = np.where(seen, category_ids[nearest], -1)
    with np.errstate(invalid="ignore"):  # inf - inf where neither box is hit: not a tie
        ambiguous = (
            (np.abs(t2 - t1) < 1e-6) | (np.abs(t1 - max_depth) < 1e-6) | (np.abs(t1 - min_depth) < 1e-6)
        )
    return depth, instance, category, ambiguous


def random_world(rng: np.random.Generator, count: int):
    """A floor plus random boxes (some tall like walls, some small) in a 8 m x 8 m area."""
    floor = [4.0, 4.0, -0.05, 8.0, 8.0, 0.1, 0.0]
    boxes = [floor]
    for _ in range(count):
        sx, sy = rng.uniform(0.05, 2.5, size=2)
        sz = rng.uniform(0.05, 2.6)
        boxes.append(
            [
                *rng.uniform(0.0, 8.0, size=2),
                rng.uniform(0.0, 1.5) + 0.5 * sz,
                sx,
                sy,
                sz,
                rng.uniform(-math.pi, math.pi),
            ]
        )
    boxes = np.array(boxes, dtype=np.float64)
    instance_ids = np.arange(len(boxes), dtype=np.int32) + 100
    category_ids = rng.integers(0, 9, size=len(boxes)).astype(np.int32)
    return boxes, instance_ids, category_ids


def free_poses(rng: np.random.Generator, boxes: np.ndarray, count: int) -> list[np.ndarray]:
    """Random camera poses outside every box; every other one is level (pitch 0, the renderer's
    column fast path), the others pitched up or down (the general path)."""
    poses: list[np.ndarray] = []
    while len(poses) < count:
        pose = np.array(
            [
                *rng.uniform(0.5, 7.5, size=2),
                rng.uniform(0.3, 1.5),
                rng.uniform(-math.pi, math.pi),
                rng.uniform(-0.7, 0.7) * (len(poses) % 2),
            ]
        )
        inside = np.isfinite(np.stack([box_entry(b, pose[:3], np.zeros((1, 3))) for b in boxes]))
        if not inside.any():
            poses.append(pose)
    return poses


@pytest.mark.parametrize("seed", range(6))
def test_render_matches_brute_force_ray_caster(seed: int) -> None:
    rng = np.random.default_rng(seed)
    boxes, inst, cat = random_world(rng, count=25)
    world = sim.BoxWorld(boxes, inst, cat)
    width, height, hfov, min_depth, max_depth = 48, 36, math.radians(79.0), 0.5, 5.0
    compared = 0
    for pose in free_poses(rng, boxes, count=4):
        depth, instance, category = world.render(pose, width, height, hfov, min_depth, max_depth)
        ref_depth, ref_inst, ref_cat, ambiguous = brute_force_render(
            boxes, inst, cat, pose, width, height, hfov, min_depth, max_depth
        )
        keep = ~ambiguous
        np.testing.assert_array_equal(instance[keep], ref_inst[keep])
        np.testing.assert_array_equal(category[keep], ref_cat[keep])
        np.testing.assert_array_equal(np.isnan(depth[keep]), np.isnan(ref_depth[keep]))
        np.testing.assert_allclose(depth[keep], ref_depth[keep], atol=1e-4, rtol=0.0, equal_nan=True)
        assert np.all(instance[np.isnan(depth)] == -1)
        compared += int(keep.sum())
        # The brute-force path of the C++ renderer agrees as well (the benchmark's reference).
        slow = world.render(pose, width, height, hfov, min_depth, max_depth, accelerated=False)
        np.testing.assert_array_equal(slow[1][keep], instance[keep])
    assert compared > 0.95 * 4 * width * height


def test_render_into_fills_the_given_buffers() -> None:
    rng = np.random.default_rng(7)
    boxes, inst, cat = random_world(rng, count=10)
    camera = Camera(sim.BoxWorld(boxes, inst, cat), CameraConfig(width=32, height=24))
    pose = camera.pose_from_robot(4.0, 4.0, 0.3, pitch=-0.2)
    frame = camera.new_frame()
    buffers = {k: id(v) for k, v in frame.items()}
    camera.render_into(pose, frame)
    fresh = camera.render(pose)
    assert {k: id(v) for k, v in frame.items()} == buffers
    for key in ("depth", "instance", "category"):
        np.testing.assert_array_equal(frame[key], fresh[key])
    assert fresh["depth"].shape == (24, 32) and fresh["depth"].dtype == np.float32
    with pytest.raises(ValueError, match="instance"):
        camera.render_into(pose, {**frame, "instance": np.zeros((24, 32), dtype=np.int64)})
    with pytest.raises(ValueError, match="category"):
        camera.render_into(pose, {**frame, "category": np.zeros((24, 31), dtype=np.int32)})


def test_camera_applies_the_configured_depth_range() -> None:
    wall = np.array([[3.5, 0.0, 1.0, 1.0, 20.0, 4.0, 0.0]])  # face at x = 3
    world = sim.BoxWorld(wall, np.array([5], np.int32), np.array([2], np.int32))
    near = Camera(world, CameraConfig(width=16, height=12, max_depth=5.0)).render([0, 0, 0.88, 0, 0])
    far = Camera(world, CameraConfig(width=16, height=12, max_depth=2.5)).render([0, 0, 0.88, 0, 0])
    np.testing.assert_allclose(near["depth"], 3.0, atol=1e-6)  # a fronto-parallel wall: constant z-buffer
    assert np.all(near["instance"] == 5) and np.all(near["category"] == 2)
    assert np.all(np.isnan(far["depth"])) and np.all(far["instance"] == -1) and np.all(far["category"] == -1)


def brute_force_line_of_sight(boxes, instance_ids, a, b, ignore) -> bool:
    d = b - a
    length = float(np.linalg.norm(d))
    for box, inst in zip(boxes, instance_ids, strict=True):
        if inst == ignore:
            continue
        cx, cy, cz, sx, sy, sz, yaw = box
        c, s = math.cos(yaw), math.sin(yaw)
        rel = a - box[:3]
        p = [c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], rel[2]]
        q = [c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]]
        lo, hi = 0.0, 1.0
        for k, half in enumerate((0.5 * sx, 0.5 * sy, 0.5 * sz)):
            if q[k] == 0.0:
                if abs(p[k]) > half:
                    lo, hi = 1.0, 0.0
                continue
            t0, t1 = sorted(((-half - p[k]) / q[k], (half - p[k]) / q[k]))
            lo, hi = max(lo, t0), min(hi, t1)
        if (hi - lo) * length > 1e-9:
            return False
    return True


def test_line_of_sight_matches_brute_force() -> None:
    rng = np.random.default_rng(11)
    boxes, inst, cat = random_world(rng, count=30)
    world = sim.BoxWorld(boxes, inst, cat)
    a = np.column_stack([rng.uniform(0, 8, (300, 2)), rng.uniform(0.1, 2.0, 300)])
    b = np.column_stack([rng.uniform(0, 8, (300, 2)), rng.uniform(0.1, 2.0, 300)])
    ignore = rng.choice(inst, size=300).astype(np.int32)
    expected = [brute_force_line_of_sight(boxes, inst, a[i], b[i], ignore[i]) for i in range(300)]
    got = [world.line_of_sight(a[i], b[i], int(ignore[i])) for i in range(300)]
    assert got == expected
    np.testing.assert_array_equal(world.line_of_sight_many(a, b, ignore), expected)
    assert 0 < sum(expected) < 300  # both outcomes occur


def test_line_of_sight_ignores_the_target_box() -> None:
    boxes = np.array([[2.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]])
    world = sim.BoxWorld(boxes, np.array([9], np.int32), np.array([0], np.int32))
    eye, centre = np.array([0.0, 0.0, 0.88]), np.array([2.0, 0.0, 0.5])
    assert not world.line_of_sight(eye, centre)
    assert world.line_of_sight(eye, centre, ignore_instance=9)


@pytest.mark.parametrize(
    ("boxes", "inst", "cat", "match"),
    [
        (np.zeros((2, 6)), np.zeros(2, np.int32), np.zeros(2, np.int32), "boxes"),
        (
            np.array([[0, 0, np.nan, 1, 1, 1, 0]]),
            np.zeros(1, np.int32),
            np.zeros(1, np.int32),
            r"boxes\[0\].cz",
        ),
        (np.array([[0, 0, 0, 1, 0, 1, 0]]), np.zeros(1, np.int32), np.zeros(1, np.int32), r"boxes\[0\].sy"),
        (np.array([[0, 0, 0, 1, 1, 1, 0]]), np.zeros(2, np.int32), np.zeros(1, np.int32), "instance_ids"),
        (np.array([[0, 0, 0, 1, 1, 1, 0]]), np.zeros(1, np.int32), np.zeros(3, np.int32), "category_ids"),
    ],
)
def test_box_world_rejects_bad_boxes(boxes, inst, cat, match) -> None:
    with pytest.raises(ValueError, match=match):
        sim.BoxWorld(boxes, inst, cat)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"camera_pose": [0, 0, 1, 0]}, "camera_pose"),
        ({"camera_pose": [0, 0, np.inf, 0, 0]}, "camera pose"),
        ({"hfov": 0.0}, "hfov"),
        ({"hfov": math.pi}, "hfov"),
        ({"width": 0}, "width"),
        ({"height": -3}, "height"),
        ({"min_depth": 5.0, "max_depth": 5.0}, "max_depth"),
        ({"min_depth": -1.0}, "min_depth"),
    ],
)
def test_render_rejects_bad_arguments(kwargs, match) -> None:
    world = sim.BoxWorld(np.array([[2.0, 0, 0.5, 1, 1, 1, 0]]), np.zeros(1, np.int32), np.zeros(1, np.int32))
    args = {
        "camera_pose": [0, 0, 1, 0, 0],
        "width": 8,
        "height": 6,
        "hfov": 1.0,
        "min_depth": 0.5,
        "max_depth": 5.0,
        **kwargs,
    }
    with pytest.raises(ValueError, match=match):
        world.render(**args)


def test_render_rgb_colours_by_category_and_darkens_with_distance() -> None:
    palette = np.array([[200, 100, 50], [10, 220, 30]], dtype=np.uint8)
    category = np.array([[0, 0, 1, -1]], dtype=np.int32)
    depth = np.array([[1.0, 4.0, 1.0, np.nan]], dtype=np.float32)
    rgb = render_rgb(category, depth, palette, max_depth=5.0)
    assert rgb.shape == (1, 4, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[0, 0], np.round(palette[0] * (1 - 0.6 * 0.2)))
    assert np.all(rgb[0, 1] < rgb[0, 0])  # farther is darker
    assert rgb[0, 2, 1] > rgb[0, 2, 0]  # category 1 is green
    np.testing.assert_array_equal(rgb[0, 3], BACKGROUND_RGB)
    with pytest.raises(ValueError, match="palette"):
        render_rgb(np.array([[2]], np.int32), np.array([[1.0]], np.float32), palette)


def _numpy_render_rgb(category, depth, palette, max_depth):
    """The reference, in numpy float32: colour gather, linear shade, + 0.5, truncation to uint8."""
    valid = (category >= 0) & np.isfinite(depth)
    table = np.vstack([palette, np.asarray(BACKGROUND_RGB)[None, :]]).astype(np.float32)
    shade = np.where(valid, 1.0 - (0.6 / max_depth) * np.clip(depth, 0.0, max_depth), 1.0).astype(np.float32)
    rgb = table[np.where(valid, category, len(palette))] * shade[..., None]
    return (rgb + np.float32(0.5)).astype(np.uint8)


@pytest.mark.parametrize("max_depth", [5.0, 4.7, 0.3])
def test_render_rgb_matches_numpy_reference(max_depth) -> None:
    rng = np.random.default_rng(7)
    palette = default_palette(30, seed=2)
    category = rng.integers(-1, 30, (37, 53)).astype(np.int32)
    depth = rng.uniform(-0.5, 6.0, category.shape).astype(np.float32)
    depth[rng.random(category.shape) < 0.1] = np.nan
    got = render_rgb(category, depth, palette, max_depth=max_depth)
    # float32 arithmetic on both sides; a last-bit difference can move one channel by 1 at a .5 boundary
    want = _numpy_render_rgb(category, depth, palette, max_depth).astype(np.int16)
    assert np.abs(got.astype(np.int16) - want).max() <= 1
    assert np.mean(got == want) > 0.999
    # an id beyond the palette is refused only where it would be drawn (no return there: background)
    category[0, 0], depth[0, 0] = 99, np.nan
    render_rgb(category, depth, palette, max_depth=max_depth)


def test_default_palette_is_seeded_and_distinct() -> None:
    a, b = default_palette(12, seed=3), default_palette(12, seed=3)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (12, 3) and len({tuple(c) for c in a}) == 12
