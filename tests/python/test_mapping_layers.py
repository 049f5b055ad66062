"""Native ExploredMask / VlmScoreMap / InfoGainMap against the numpy reference and hand-computed cases, and
the agent's MapState, which updates them together, against the same natives fed by hand."""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest

import igv
from igv.core.observation import CameraConfig, Observation
from igv.mapping.state import MapConfig, MapState
from reference import mapping_reference as ref

mapping = igv.native_core().mapping

HFOV = math.radians(79.0)
ROOM = (-3.5, -3.0, 3.5, 3.2, 2.5)
BOXES = np.array(
    [
        [1.0, -0.4, 0.0, 1.6, 0.3, 0.8],  # a low table
        [-2.0, 1.5, 0.0, -1.2, 2.2, 1.9],  # a cabinet
        [0.5, 2.0, 0.0, 0.9, 2.4, 0.05],  # a floor mat, below the obstacle band
    ]
)


def make_grid(width: int = 160, height: int = 150, resolution: float = 0.05):
    return mapping.Grid2D(-4.0, -3.7, resolution, width, height)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    """Camera inside the room at a random heading, height and small pitch."""
    return np.array(
        [rng.uniform(-2.5, 2.5), rng.uniform(-2.0, 2.0), rng.uniform(0.5, 1.2), rng.uniform(-np.pi, np.pi)]
        + [rng.uniform(-0.3, 0.3)]
    )


def random_frame(
    rng: np.random.Generator, width: int = 48, height: int = 36
) -> tuple[np.ndarray, np.ndarray]:
    """A ray-cast depth frame with some pixels dropped to NaN (no return) or perturbed."""
    pose = random_pose(rng)
    depth = ref.ray_cast_boxes(pose, width, height, HFOV, ROOM, BOXES)
    noise = rng.uniform(-0.3, 0.3, depth.shape).astype(np.float32)
    depth = np.where(rng.random(depth.shape) < 0.1, depth + noise, depth)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    return depth.astype(np.float32), pose


def random_anchors(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mu = np.column_stack([rng.uniform(-4.5, 4.5, k), rng.uniform(-4.0, 4.0, k)])
    a = rng.normal(size=(k, 2, 2)) * rng.uniform(0.1, 0.6, (k, 1, 1))
    sigma = a @ a.transpose(0, 2, 1) + 0.01 * np.eye(2)
    phi = rng.uniform(0.0, 2.0, k)
    return mu, sigma, phi


# ---- numpy reference comparisons -------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_explored_mask_matches_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    native = mapping.ExploredMask(grid, explore_range=3.0)
    expected = np.zeros(grid.shape, np.uint8)
    for _ in range(5):
        depth, pose = random_frame(rng)
        native.update(depth, pose, HFOV)
        expected = ref.explored_update(expected, grid, depth, pose, HFOV, 3.0)
    assert expected.sum() > 500  # the frames saw something
    np.testing.assert_array_equal(native.mask(), expected)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_vlm_score_map_matches_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    native = mapping.VlmScoreMap(grid)
    conf = np.zeros(grid.shape, np.float32)
    value = np.zeros(grid.shape, np.float32)
    for _ in range(6):
        depth, pose = random_frame(rng)
        v_obs, max_range = rng.uniform(0, 1), rng.uniform(2.0, 5.0)
        native.update(pose, depth, v_obs, HFOV, max_range)
        conf, value = ref.vlm_update(conf, value, grid, pose, depth, v_obs, HFOV, max_range)
    assert (conf > 0).sum() > 500
    np.testing.assert_allclose(native.confidence(), conf, rtol=0, atol=1e-6)
    np.testing.assert_allclose(native.value(), value, rtol=0, atol=1e-6)


def test_obstacle_band_and_empty_columns_match_reference() -> None:
    rng = np.random.default_rng(11)
    grid = make_grid()
    options = {"obstacle_z_min": -0.2, "obstacle_z_max": 1.0, "empty_column_range": 0.8}
    native = mapping.VlmScoreMap(grid, **options)
    conf = np.zeros(grid.shape, np.float32)
    value = np.zeros(grid.shape, np.float32)
    for _ in range(4):
        depth, pose = random_frame(rng)
        depth[:, :10] = np.nan  # whole columns without a return
        native.update(pose, depth, 0.6, HFOV, 4.0)
        conf, value = ref.vlm_update(conf, value, grid, pose, depth, 0.6, HFOV, 4.0, **options)
    np.testing.assert_allclose(native.confidence(), conf, atol=1e-6)


@pytest.mark.parametrize("seed", [6, 7])
def test_igm_mass_and_entropy_match_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    mu, sigma, phi = random_anchors(rng, 12)
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(mu, sigma, phi)
    mass = ref.igm_mass(grid, mu, sigma, phi, truncation_sigmas=4.0)
    np.testing.assert_allclose(igm.mass(), mass, rtol=0, atol=1e-9)
    np.testing.assert_allclose(igm.entropy(), ref.entropy_field(mass), rtol=0, atol=1e-9)
    assert igm.mass().sum() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(("scale", "truncation"), [(0.01, 4.0), (0.2, 10.0), (3.0, 2.5)])
def test_igm_mass_matches_reference_for_narrow_wide_and_far_truncated_components(
    scale: float, truncation: float
) -> None:
    """Covers both evaluation paths: the per-row product recurrence and direct exp (narrow or > 8 sigma)."""
    rng = np.random.default_rng(int(scale * 100))
    grid = make_grid()
    mu, sigma, phi = random_anchors(rng, 5)
    sigma = sigma / np.sqrt(np.linalg.det(sigma))[:, None, None] * scale**2  # same shapes, det = scale^4
    igm = mapping.InfoGainMap(grid, truncation_sigmas=truncation)
    igm.set_anchors(mu, sigma, phi)
    mass = ref.igm_mass(grid, mu, sigma, phi, truncation_sigmas=truncation)
    np.testing.assert_allclose(igm.mass(), mass, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", [8, 9])
def test_gain_queries_match_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    explored = mapping.ExploredMask(grid)
    vlm = mapping.VlmScoreMap(grid)
    for _ in range(4):
        depth, pose = random_frame(rng)
        explored.update(depth, pose, HFOV)
        vlm.update(pose, depth, rng.uniform(), HFOV, 5.0)
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(*random_anchors(rng, 10))
    igm.refresh(explored, vlm)
    # Points inside, near and beyond the border (the disc is clipped at the grid edge).
    points = np.column_stack([rng.uniform(-5.0, 5.0, 60), rng.uniform(-4.5, 4.5, 60)])
    radius = rng.uniform(0.2, 0.9)
    gain_e, gain_s = igm.query(points, radius)
    exp_e, exp_s = ref.gain_queries(grid, igm.entropy(), explored.mask(), vlm.value(), points, radius)
    np.testing.assert_allclose(gain_e, exp_e, rtol=0, atol=1e-9)
    np.testing.assert_allclose(gain_s, exp_s, rtol=0, atol=1e-6)
    assert (gain_s > 0).any() and (gain_e > 0).any()


@pytest.mark.parametrize("smoothing", [0, 1, 3])
def test_best_unexplored_mode_matches_reference(smoothing: int) -> None:
    rng = np.random.default_rng(20 + smoothing)
    grid = make_grid()
    explored = mapping.ExploredMask(grid)
    for _ in range(3):
        depth, pose = random_frame(rng)
        explored.update(depth, pose, HFOV)
    igm = mapping.InfoGainMap(grid, mode_smoothing_cells=smoothing)
    mu, sigma, phi = random_anchors(rng, 6)
    igm.set_anchors(mu, sigma, phi)
    igm.refresh(explored, mapping.VlmScoreMap(grid))
    mode = igm.best_unexplored_mode()
    expected = ref.best_unexplored_mode(grid, igm.mass(), explored.mask(), smoothing)
    assert mode is not None and expected is not None
    # Compare the achieved windowed mass, not the cell: near-ties may resolve differently at 1 ulp.
    window = ref.windowed_unexplored_mass(igm.mass(), explored.mask(), smoothing)
    (row, col), (erow, ecol) = grid.world_to_cell(np.array([mode, expected]))
    assert explored.mask()[row, col] == 0
    assert window[row, col] == pytest.approx(window[erow, ecol], rel=1e-9)


# ---- hand-computed cases ---------------------------------------------------------------------------


def open_depth(width: int = 64, height: int = 48) -> np.ndarray:
    return np.full((height, width), np.nan, np.float32)


def test_one_observation_on_the_optical_axis_then_a_second_identical_one() -> None:
    grid = make_grid()
    vlm = mapping.VlmScoreMap(grid)
    cx, cy = grid.cell_to_world(np.array([[75, 80]]))[0]
    pose = np.array([cx, cy, 0.88, 0.0])  # looks along +x through the centres of row 75
    vlm.update(pose, open_depth(), 0.7, HFOV, 3.0)
    assert vlm.confidence()[75, 100] == pytest.approx(1.0)  # c_inst = cos^2(0) = 1
    assert vlm.value()[75, 100] == pytest.approx(0.7)
    # Off-axis cell: C = c_inst(theta).
    (x, y), theta = grid.cell_to_world(np.array([[85, 100]]))[0], None
    theta = math.atan2(y - cy, x - cx)
    c_inst = math.cos(theta / (HFOV / 2) * math.pi / 2) ** 2
    assert vlm.confidence()[85, 100] == pytest.approx(c_inst, abs=1e-6)
    vlm.update(pose, open_depth(), 0.7, HFOV, 3.0)
    assert vlm.value()[85, 100] == pytest.approx(0.7, abs=1e-6)  # V unchanged
    assert vlm.confidence()[85, 100] == pytest.approx((2 * c_inst**2) / (2 * c_inst), abs=1e-6)  # eq. (8)
    vlm.update(pose, open_depth(), 0.1, HFOV, 3.0)  # a different score fuses with weights C and c
    assert vlm.value()[85, 100] == pytest.approx((c_inst * 0.7 + c_inst * 0.1) / (2 * c_inst), abs=1e-6)


def test_cells_outside_the_fov_or_behind_a_return_are_unchanged() -> None:
    grid = make_grid()
    vlm = mapping.VlmScoreMap(grid)
    wall = np.full((48, 64), 2.0, np.float32)  # a wall 2 m ahead of a level camera
    vlm.update(np.array([0.0, 0.0, 0.88, 0.0, 0.0]), wall, 0.9, HFOV, 4.0)
    (r_front, c_front), (r_behind, c_behind), (r_side, c_side) = grid.world_to_cell(
        np.array([[1.5, 0.0], [2.4, 0.0], [1.0, 1.5]])
    )
    assert vlm.confidence()[r_front, c_front] > 0
    assert vlm.confidence()[r_behind, c_behind] == 0 and vlm.value()[r_behind, c_behind] == 0
    assert vlm.confidence()[r_side, c_side] == 0 and vlm.value()[r_side, c_side] == 0


def test_gmm_mass_sums_to_one_and_one_sigma_disc_holds_39_percent() -> None:
    grid = make_grid()
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[0.0, 0.0]]), np.array([0.25 * np.eye(2)]), np.array([1.0]))
    mass = igm.mass()
    assert mass.sum() == pytest.approx(1.0, abs=1e-12)
    within = ref.disc_members(grid, 0.0, 0.0, 0.5)
    assert mass[within].sum() == pytest.approx(1 - math.exp(-0.5), abs=0.01)  # 0.393


def test_gain_is_zero_on_explored_cells() -> None:
    grid = make_grid()
    explored = mapping.ExploredMask(grid)
    vlm = mapping.VlmScoreMap(grid)
    pose = np.array([0.0, 0.0, 0.88, 0.0])
    explored.update(open_depth(), pose, HFOV)
    vlm.update(pose, open_depth(), 0.8, HFOV, 5.0)
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[1.5, 0.0]]), np.array([np.eye(2)]), np.array([1.0]))
    igm.refresh(explored, vlm)
    gain_e, gain_s = igm.query(np.array([[1.5, 0.0], [4.0, 0.0], [-2.0, 0.0]]), 0.4)
    assert gain_e[0] == 0.0 and gain_s[0] == 0.0  # inside the explored cone
    assert gain_s[1] > 0.0  # VLM-scored (up to 5 m) but not explored (3 m)
    assert gain_e[2] > 0.0 and gain_s[2] == 0.0  # behind the camera: unseen
    mode = igm.best_unexplored_mode()
    assert mode is not None and not explored.contains(np.array([mode]))[0]


def test_points_outside_the_grid() -> None:
    grid = make_grid()
    explored = mapping.ExploredMask(grid)
    explored.update(open_depth(), np.array([3.5, 0.0, 0.88, 0.0]), HFOV)
    inside_explored = np.array([[3.9, 0.0]])
    outside = np.array([[4.1, 0.0], [1e300, 0.0], [np.nan, 0.0], [-np.inf, 1.0]])
    assert explored.contains(inside_explored).tolist() == [True]
    assert explored.contains(outside).tolist() == [False] * 4
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[3.8, 0.0]]), np.array([np.eye(2)]), np.array([1.0]))
    gain_e, _ = igm.query(np.array([[4.2, 0.0], [9.0, 0.0]]), 0.5)
    assert gain_e[0] > 0.0  # the disc overlaps the grid
    assert gain_e[1] == 0.0  # no overlap
    with pytest.raises(ValueError, match=r"points\[0\] must be finite"):
        igm.query(np.array([[np.nan, 0.0]]), 0.5)


def test_everything_explored_gives_no_mode() -> None:
    grid = mapping.Grid2D(0.0, 0.0, 0.1, 20, 20)
    explored = mapping.ExploredMask(grid)
    for x in np.arange(-1.0, 3.0, 0.5):
        for y in np.arange(-1.0, 3.0, 0.5):
            for yaw in np.arange(0.0, 2 * np.pi, 0.5):
                explored.update(open_depth(16, 12), np.array([x, y, 0.88, yaw]), HFOV)
    assert explored.explored_count() == 400
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[1.0, 1.0]]), np.array([np.eye(2)]), np.array([1.0]))
    assert igm.best_unexplored_mode() is not None
    igm.refresh(explored, mapping.VlmScoreMap(grid))
    assert igm.best_unexplored_mode() is None
    assert igm.unexplored_mass() == 0.0


# ---- views, strides, validation --------------------------------------------------------------------


def test_views_are_zero_copy_read_only_and_keep_their_owner_alive() -> None:
    grid = make_grid()
    vlm = mapping.VlmScoreMap(grid)
    conf = vlm.confidence()
    assert conf.dtype == np.float32 and conf.shape == grid.shape and not conf.flags.writeable
    vlm.update(np.array([0.0, 0.0, 0.88, 0.0]), open_depth(), 0.5, HFOV, 3.0)
    assert conf.max() == pytest.approx(1.0, abs=1e-3)  # the old view sees the update: same memory
    with pytest.raises(ValueError):
        conf[0, 0] = 1.0
    explored = mapping.ExploredMask(grid)
    mask = explored.mask()
    assert mask.dtype == np.uint8
    explored.update(open_depth(), np.array([0.0, 0.0, 0.88, 0.0]), HFOV)
    assert mask.sum() == explored.explored_count() > 0
    igm = mapping.InfoGainMap(grid)
    mass = igm.mass()
    igm.set_anchors(np.array([[0.0, 0.0]]), np.array([np.eye(2)]), np.array([1.0]))
    assert mass.dtype == np.float64 and mass.sum() == pytest.approx(1.0)
    del vlm, explored, igm
    gc.collect()
    assert conf.max() > 0 and mask.sum() > 0 and mass.sum() == pytest.approx(1.0)  # owners kept alive


def test_non_contiguous_and_other_dtype_inputs_give_the_same_result() -> None:
    rng = np.random.default_rng(30)
    grid = make_grid()
    depth, pose = random_frame(rng)
    a, b = mapping.VlmScoreMap(grid), mapping.VlmScoreMap(grid)
    a.update(pose, depth, 0.4, HFOV, 4.0)
    wide = np.zeros((depth.shape[0], 2 * depth.shape[1]), np.float64)
    wide[:, ::2] = depth
    b.update(list(pose), wide[:, ::2], 0.4, HFOV, 4.0)  # strided float64 depth, pose as a list
    np.testing.assert_array_equal(a.confidence(), b.confidence())
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(*random_anchors(rng, 4))
    points = rng.uniform(-3, 3, (20, 2))
    np.testing.assert_array_equal(igm.query(points, 0.5)[0], igm.query(np.asfortranarray(points), 0.5)[0])
    np.testing.assert_array_equal(igm.query(points, 0.5)[0], igm.query(points.T.copy().T, 0.5)[0])


GOOD_POSE = np.array([0.0, 0.0, 0.88, 0.0])


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (lambda g: mapping.ExploredMask(g).update(np.zeros((4, 4, 1), np.float32), GOOD_POSE, HFOV), "depth"),
        (lambda g: mapping.ExploredMask(g).update(np.zeros((0, 4), np.float32), GOOD_POSE, HFOV), "depth"),
        (
            lambda g: mapping.ExploredMask(g).update(np.zeros((4, 4), np.uint16), GOOD_POSE, HFOV),
            "dtype uint16",
        ),
        (lambda g: mapping.ExploredMask(g).update(open_depth(), np.zeros(3), HFOV), r"pose must be \(4,\)"),
        (
            lambda g: mapping.ExploredMask(g).update(open_depth(), [0, 0, np.nan, 0], HFOV),
            "pose must be finite",
        ),
        (
            lambda g: mapping.ExploredMask(g).update(open_depth(), GOOD_POSE, 0.0),
            r"hfov must be in \(0, pi\)",
        ),
        (lambda g: mapping.ExploredMask(g).update(open_depth(), GOOD_POSE, math.pi), "hfov"),
        (lambda g: mapping.ExploredMask(g, explore_range=0.0), "explore_range"),
        (lambda g: mapping.ExploredMask(g, obstacle_z_min=2.0, obstacle_z_max=1.0), "obstacle"),
        (lambda g: mapping.ExploredMask(g).contains(np.zeros((3, 3))), r"points must be \(N, 2\)"),
        (lambda g: mapping.VlmScoreMap(g).update(GOOD_POSE, open_depth(), np.nan, HFOV, 3.0), "v_obs"),
        (lambda g: mapping.VlmScoreMap(g).update(GOOD_POSE, open_depth(), 0.5, HFOV, -1.0), "max_range"),
        (lambda g: mapping.VlmScoreMap(g).update(GOOD_POSE, open_depth(), 0.5, 4.0, 3.0), "hfov"),
        (lambda g: mapping.Grid2D(0.0, 0.0, 0.0, 10, 10), "resolution"),
        (lambda g: mapping.InfoGainMap(g, truncation_sigmas=0.0), "truncation_sigmas"),
        (lambda g: mapping.InfoGainMap(g).query(np.zeros((2, 2)), 0.0), "radius"),
        (lambda g: mapping.InfoGainMap(g).query(np.zeros(2), 0.5), r"points must be \(N, 2\)"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(call, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        call(make_grid())


def _anchor_case(**override):
    args = {"mu": np.zeros((2, 2)), "sigma": np.stack([np.eye(2)] * 2), "phi": np.ones(2)}
    args.update(override)
    return args


@pytest.mark.parametrize(
    ("anchors", "pattern"),
    [
        (_anchor_case(mu=np.array([[0.0, 0.0], [np.nan, 1.0]])), r"mu\[1\] must be finite"),
        (_anchor_case(sigma=np.stack([np.eye(2), -np.eye(2)])), r"sigma\[1\] must be positive definite"),
        (_anchor_case(sigma=np.stack([np.eye(2), [[1.0, 2.0], [2.0, 1.0]]])), "positive definite"),
        (
            _anchor_case(sigma=np.stack([np.eye(2), [[1.0, 0.5], [0.0, 1.0]]])),
            r"sigma\[1\] must be symmetric",
        ),
        (_anchor_case(phi=np.array([1.0, -0.5])), r"phi\[1\] must be finite and >= 0"),
        (_anchor_case(phi=np.zeros(2)), "all-zero"),
        (_anchor_case(phi=np.ones(3)), r"phi must be \(K,\) float64 with K = 2 from mu, got shape \(3,\)"),
        (_anchor_case(sigma=np.stack([np.eye(2)] * 3)), r"sigma must be \(K, 2, 2\)"),
        (_anchor_case(sigma=np.eye(2)), r"sigma must be \(K, 2, 2\)"),
        (_anchor_case(mu=np.zeros((2, 3))), r"mu must be \(K, 2\)"),
        ({"mu": np.zeros((0, 2)), "sigma": np.zeros((0, 2, 2)), "phi": np.zeros(0)}, "non-empty"),
        (_anchor_case(mu=np.full((2, 2), 100.0)), "no probability mass"),
    ],
)
def test_bad_anchors_raise_value_error_naming_the_argument(anchors: dict, pattern: str) -> None:
    igm = mapping.InfoGainMap(make_grid())
    with pytest.raises(ValueError, match=pattern):
        igm.set_anchors(**anchors)
    assert not igm.has_anchors


def test_refresh_rejects_layers_on_another_grid() -> None:
    igm = mapping.InfoGainMap(make_grid())
    other = mapping.Grid2D(0.0, 0.0, 0.05, 10, 10)
    with pytest.raises(ValueError, match="explored_mask grid"):
        igm.refresh(mapping.ExploredMask(other), mapping.VlmScoreMap(make_grid()))
    with pytest.raises(ValueError, match="vlm_map grid"):
        igm.refresh(mapping.ExploredMask(make_grid()), mapping.VlmScoreMap(other))


# ---- the map state ---------------------------------------------------------------------------------


def test_map_state_updates_the_semantic_layers_like_the_natives() -> None:
    """MapState on a prior IGM fuses each frame into M_exp, the VLM-SM and the IGM exactly as the native
    layers do when fed the same frames with its settings (occlusion band, ranges, the camera's blind zone)."""
    rng = np.random.default_rng(40)
    grid = make_grid()
    camera = CameraConfig(width=48, height=36, hfov_deg=79.0)
    config = MapConfig(explore_range=2.5, vlm_range=4.0)
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(*random_anchors(rng, 5))
    maps = MapState(igm, camera, config)
    wedge = {"obstacle_z_min": 0.1, "obstacle_z_max": 2.0, "empty_column_range": camera.min_depth}
    explored = mapping.ExploredMask(grid, explore_range=2.5, **wedge)
    vlm = mapping.VlmScoreMap(grid, **wedge)
    for step in range(3):
        depth, pose = random_frame(rng)
        depth[:, :4] = np.nan  # whole columns without a return: open only up to the blind zone
        rgb = np.zeros((*depth.shape, 3), np.uint8)
        maps.update(Observation(rgb, depth, pose[[0, 1, 3]], pose, step=step), 0.3)
        explored.update(depth, pose, HFOV)
        vlm.update(pose, depth, 0.3, HFOV, 4.0)
    assert explored.explored_count() > 0 and (vlm.confidence() > 0).sum() > 0
    np.testing.assert_array_equal(maps.explored.mask(), explored.mask())
    np.testing.assert_array_equal(maps.vlm.confidence(), vlm.confidence())
    np.testing.assert_array_equal(maps.vlm.value(), vlm.value())
    # The IGM was refreshed with the frame: its gains are the reference disc sums over the new layers.
    points = rng.uniform(-3, 3, (30, 2))
    gain_e, gain_s = maps.igm.query(points, 0.6)
    exp_e, exp_s = ref.gain_queries(grid, maps.igm.entropy(), explored.mask(), vlm.value(), points, 0.6)
    np.testing.assert_allclose(gain_e, exp_e, atol=1e-9)
    np.testing.assert_allclose(gain_s, exp_s, atol=1e-6)
    np.testing.assert_array_equal(maps.explored.contains(points), explored.contains(points))
    mode = maps.igm.best_unexplored_mode()
    assert mode is not None and not explored.contains(np.array([mode]))[0]
    with pytest.raises(ValueError):
        MapConfig(explore_range=0.0)


@pytest.mark.parametrize("radius_cells", [1.0, 2.0, 5.0, 10.0])
def test_disc_boundary_through_cell_centres_matches_reference(radius_cells: float) -> None:
    """A query at a cell centre with a radius of whole cells puts centres exactly on the circle."""
    grid = make_grid()
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[0.0, 0.0]]), np.array([np.eye(2)]), np.array([1.0]))
    centres = grid.cell_to_world(np.array([[75, 80], [0, 0], [149, 159], [10, 3]]))
    radius = radius_cells * grid.resolution
    gain_e, _ = igm.query(centres, radius)
    empty = np.zeros(grid.shape, np.uint8)
    exp_e, _ = ref.gain_queries(grid, igm.entropy(), empty, np.zeros(grid.shape), centres, radius)
    np.testing.assert_allclose(gain_e, exp_e, rtol=1e-12, atol=0)
