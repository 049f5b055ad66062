"""Native VisibleWedge / ExploredMask / VlmScoreMap / InfoGainMap against the numpy reference and
hand-computed geometry, windowed updates against whole-map passes, and the agent's MapState, which updates
the layers together, against the same natives fed by hand and the whole-map navigable rule."""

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


@pytest.mark.parametrize("visibility", ["rays", "sector"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_explored_mask_matches_reference(seed: int, visibility: str) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    native = mapping.ExploredMask(grid, explore_range=3.0, visibility=visibility)
    expected = np.zeros(grid.shape, np.uint8)
    for _ in range(5):
        depth, pose = random_frame(rng)
        native.update(depth, pose, HFOV)
        expected = ref.explored_update(expected, grid, depth, pose, HFOV, 3.0, visibility=visibility)
    assert expected.sum() > 500  # the frames saw something
    np.testing.assert_array_equal(native.mask(), expected)


@pytest.mark.parametrize("visibility", ["rays", "sector"])
@pytest.mark.parametrize("seed", [3, 4, 5])
def test_vlm_score_map_matches_reference(seed: int, visibility: str) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    native = mapping.VlmScoreMap(grid, visibility=visibility)
    conf = np.zeros(grid.shape, np.float32)
    value = np.zeros(grid.shape, np.float32)
    for _ in range(6):
        depth, pose = random_frame(rng)
        v_obs, max_range = rng.uniform(0, 1), rng.uniform(2.0, 5.0)
        native.update(pose, depth, v_obs, HFOV, max_range)
        conf, value = ref.vlm_update(
            conf, value, grid, pose, depth, v_obs, HFOV, max_range, visibility=visibility
        )
    assert (conf > 0).sum() > 500
    np.testing.assert_allclose(native.confidence(), conf, rtol=0, atol=1e-6)
    np.testing.assert_allclose(native.value(), value, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "options",
    [
        {"obstacle_z_min": -0.2, "obstacle_z_max": 1.0},
        {"obstacle_z_max": 2.6},
        {"visibility": "sector", "obstacle_z_min": -0.2, "obstacle_z_max": 1.0, "empty_column_range": 0.8},
    ],
)
def test_obstacle_band_matches_reference(options: dict) -> None:
    """A band below the floor (no floor returns: only the cells returns land in) or up to the ceiling."""
    rng = np.random.default_rng(11)
    grid = make_grid()
    native = mapping.VlmScoreMap(grid, **options)
    conf = np.zeros(grid.shape, np.float32)
    value = np.zeros(grid.shape, np.float32)
    for _ in range(4):
        depth, pose = random_frame(rng)
        depth[:, :10] = np.nan  # whole columns without a return
        native.update(pose, depth, 0.6, HFOV, 4.0)
        conf, value = ref.vlm_update(conf, value, grid, pose, depth, 0.6, HFOV, 4.0, **options)
    assert (conf > 0).sum() > 50
    np.testing.assert_allclose(native.confidence(), conf, atol=1e-6)


@pytest.mark.parametrize("probe", [0.0, 0.3])
@pytest.mark.parametrize("seed", [12, 13, 14])
def test_visible_wedge_matches_reference(seed: int, probe: float) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    added = 0
    for _ in range(4):
        depth, pose = random_frame(rng, 96, 72)
        wedge = mapping.VisibleWedge(grid, depth, pose, HFOV, 4.0, probe_height=probe)
        expected, _ = ref.visible_wedge(grid, depth, pose, HFOV, 4.0, probe_height=probe)
        floor_only, _ = ref.visible_wedge(grid, depth, pose, HFOV, 4.0)
        assert not (floor_only & ~expected).any()  # the probe only adds cells
        added += int((expected & ~floor_only).sum())
        np.testing.assert_array_equal(wedge.mask(), expected.astype(np.uint8))
        r0, r1, c0, c1 = wedge.bounding_box
        outside = np.ones(grid.shape, bool)
        outside[r0 : r1 + 1, c0 : c1 + 1] = False
        assert not expected[outside].any()  # the box holds every cell the frame can change
    assert (added > 0) == (probe > 0.0)  # the probe's cells are compared, not only the floor test's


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

OPEN_ROOM = (-60.0, -60.0, 60.0, 60.0, 2.6)  # walls beyond the 5 m range: the floor and the ceiling


def open_depth(width: int = 64, height: int = 48) -> np.ndarray:
    """No return in any pixel (NaN): such a frame reaches nothing."""
    return np.full((height, width), np.nan, np.float32)


def floor_depth(
    pose, width: int = 64, height: int = 48, boxes=np.zeros((0, 6)), hfov: float = HFOV
) -> np.ndarray:
    """The floor (and a 2.6 m ceiling, and boxes) seen from pose, NaN beyond 5 m or nearer than 0.5 m."""
    return ref.ray_cast_boxes(pose, width, height, hfov, OPEN_ROOM, boxes)


def test_low_box_hides_the_floor_only_as_far_as_the_ray_over_its_top() -> None:
    """A 0.5 m box 1.8 m ahead of the benchmark camera (160 x 120, 79 deg, 0.88 m): the ray over its far top
    edge meets the floor at x1 * 0.88 / (0.88 - 0.5), 4.2 m; the floor behind it is hidden up to there and
    seen again beyond. Resolved to one pixel row, whose floor span there is (d^2 + h^2) / (h f)."""
    camera = CameraConfig()
    grid = mapping.Grid2D(-1.0, -3.0, 0.05, 140, 120)
    x0 = 0.012  # off the 5 cm cell borders
    pose = np.array([x0, 0.025, camera.mount_height, 0.0, 0.0])
    box = np.array([[x0 + 1.8, -1.0, 0.0, x0 + 1.82, 1.0, 0.5]])
    depth = floor_depth(pose, camera.width, camera.height, box, camera.hfov)
    h, f = camera.mount_height, ref.focal_length(camera.width, camera.hfov)
    shadow_end = x0 + 1.82 * h / (h - 0.5)
    pixel = (shadow_end**2 + h**2) / h / f
    assert shadow_end - x0 == pytest.approx(4.21, abs=0.01)
    wedge = mapping.VisibleWedge(grid, depth, pose, camera.hfov, 5.0)
    seen = wedge.mask()
    row = grid.world_to_cell(np.array([[0.0, 0.025]]))[0, 0]
    centres_x = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    hidden = (centres_x > 1.9) & (centres_x < shadow_end - 1.2 * pixel)
    again = (centres_x > shadow_end + 1.2 * pixel) & (centres_x < 4.95)
    assert hidden.sum() > 30 and again.sum() > 5
    assert not seen[row, hidden].any()
    assert seen[row, again].all()
    # Without the box the same cells are all seen; and the reference agrees cell for cell.
    assert (
        mapping.VisibleWedge(grid, floor_depth(pose, 160, 120, hfov=camera.hfov), pose, camera.hfov, 5.0)
        .mask()[row, hidden]
        .all()
    )
    np.testing.assert_array_equal(seen, ref.visible_wedge(grid, depth, pose, camera.hfov, 5.0)[0])


def test_probe_height_sees_where_a_target_that_tall_would_have_been_in_view() -> None:
    """explore_probe_height h: a cell counts as seen when its point h above the floor is reached. Behind the
    0.5 m box 1.8 m ahead the shadow then ends where the ray over the box's top edge comes down to h,
    x1 (H - h) / (H - 0.5), and near the camera the view starts where the lowest image row reaches h,
    (H - h) f / (H_img / 2); both within a pixel row's span of that height. The floor test still counts
    too; h = 0 is the floor test alone."""
    camera = CameraConfig()
    grid = mapping.Grid2D(-1.0, -3.0, 0.05, 140, 120)
    x0 = 0.012
    pose = np.array([x0, 0.025, camera.mount_height, 0.0, 0.0])
    box = np.array([[x0 + 1.8, -1.0, 0.0, x0 + 1.82, 1.0, 0.5]])
    depth = floor_depth(pose, camera.width, camera.height, box, camera.hfov)
    cam_h, f = camera.mount_height, ref.focal_length(camera.width, camera.hfov)
    probe = 0.3
    shadow_end = x0 + 1.82 * (cam_h - probe) / (cam_h - 0.5)
    nearest = x0 + (cam_h - probe) * f / (camera.height / 2)
    pixel = (shadow_end**2 + (cam_h - probe) ** 2) / (cam_h - probe) / f  # the row's span at height h
    row = grid.world_to_cell(np.array([[0.0, 0.025]]))[0, 0]
    centres_x = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    seen = mapping.VisibleWedge(grid, depth, pose, camera.hfov, 5.0, probe_height=probe).mask()
    floor_seen = mapping.VisibleWedge(grid, depth, pose, camera.hfov, 5.0).mask()
    assert not seen[row, (centres_x > 1.9) & (centres_x < shadow_end - 1.2 * pixel)].any()
    # A ray without a return proves nothing, so the probe reaches as far as the floor behind it lies within
    # the 5 m range: x0 + 5 (H - h) / H; the floor test keeps seeing the floor beyond the floor's shadow.
    probe_reach = x0 + 5.0 * (cam_h - probe) / cam_h
    beyond = (centres_x > shadow_end + 1.2 * pixel) & (centres_x < probe_reach - 0.1)
    assert seen[row, beyond].all()
    assert not floor_seen[row, beyond].any()  # the floor there is still hidden
    assert (seen >= floor_seen).all()  # the probe only adds cells
    assert not seen[row, (centres_x > 0.0) & (centres_x < nearest - 0.05)].any()
    assert seen[row, (centres_x > nearest + 0.05) & (centres_x < 1.75)].all()
    np.testing.assert_array_equal(
        mapping.VisibleWedge(grid, depth, pose, camera.hfov, 5.0, probe_height=0.0).mask(), floor_seen
    )
    with pytest.raises(ValueError, match="probe_height applies to visibility 'rays' only"):
        mapping.VisibleWedge(grid, depth, pose, camera.hfov, 5.0, visibility="sector", probe_height=0.3)
    with pytest.raises(ValueError, match="probe_height must be finite"):
        mapping.VisibleWedge(grid, depth, pose, camera.hfov, 5.0, probe_height=2.5)


def test_map_state_passes_the_probe_height_to_its_layers() -> None:
    options = MapState.__new__(MapState)
    options.config, options.camera = MapConfig(explore_probe_height=0.25), CameraConfig()
    assert MapState.layer_options(options)["probe_height"] == 0.25
    options.config = MapConfig()
    assert "probe_height" not in MapState.layer_options(options)  # the default keeps the floor test


def test_the_floor_below_the_image_is_not_seen() -> None:
    """A level camera at 0.88 m sees the floor from where its lowest image row meets it, 0.88 f / (H / 2)."""
    camera = CameraConfig()
    grid = mapping.Grid2D(-1.0, -3.0, 0.05, 140, 120)
    pose = np.array([0.012, 0.025, camera.mount_height, 0.0, 0.0])
    seen = mapping.VisibleWedge(
        grid, floor_depth(pose, 160, 120, hfov=camera.hfov), pose, camera.hfov, 3.0
    ).mask()
    nearest = 0.012 + camera.mount_height * ref.focal_length(160, camera.hfov) / 60.0
    row = grid.world_to_cell(np.array([[0.0, 0.025]]))[0, 0]
    centres_x = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    assert not seen[row, (centres_x > 0.0) & (centres_x < nearest - 0.05)].any()
    assert seen[row, (centres_x > nearest) & (centres_x < 2.95)].all()
    assert not mapping.VisibleWedge(grid, open_depth(160, 120), pose, camera.hfov, 3.0).mask().any()


def test_one_observation_on_the_optical_axis_then_a_second_identical_one() -> None:
    grid = make_grid()
    vlm = mapping.VlmScoreMap(grid)
    cx, cy = grid.cell_to_world(np.array([[75, 80]]))[0]
    pose = np.array([cx, cy, 0.88, 0.0])  # looks along +x through the centres of row 75
    floor = floor_depth(pose)
    vlm.update(pose, floor, 0.7, HFOV, 3.0)
    assert vlm.confidence()[75, 120] == pytest.approx(1.0)  # 2 m ahead: c_inst = cos^2(0) = 1
    assert vlm.value()[75, 120] == pytest.approx(0.7)
    assert vlm.confidence()[75, 100] == 0.0  # 1 m ahead: below the image
    # Off-axis cell: C = c_inst(theta).
    x, y = grid.cell_to_world(np.array([[85, 120]]))[0]
    theta = math.atan2(y - cy, x - cx)
    c_inst = math.cos(theta / (HFOV / 2) * math.pi / 2) ** 2
    assert vlm.confidence()[85, 120] == pytest.approx(c_inst, abs=1e-6)
    vlm.update(pose, floor, 0.7, HFOV, 3.0)
    assert vlm.value()[85, 120] == pytest.approx(0.7, abs=1e-6)  # V unchanged
    assert vlm.confidence()[85, 120] == pytest.approx((2 * c_inst**2) / (2 * c_inst), abs=1e-6)  # eq. (8)
    vlm.update(pose, floor, 0.1, HFOV, 3.0)  # a different score fuses with weights C and c
    assert vlm.value()[85, 120] == pytest.approx((c_inst * 0.7 + c_inst * 0.1) / (2 * c_inst), abs=1e-6)


def test_cells_outside_the_fov_or_behind_a_return_are_unchanged() -> None:
    grid = make_grid()
    vlm = mapping.VlmScoreMap(grid)
    pose = np.array([0.0, 0.0, 0.88, 0.0, 0.0])
    wall = floor_depth(pose, boxes=np.array([[2.0, -3.0, 0.0, 2.2, 3.0, 2.5]]))  # a wall 2 m ahead
    vlm.update(pose, wall, 0.9, HFOV, 4.0)
    (r_front, c_front), (r_behind, c_behind), (r_side, c_side) = grid.world_to_cell(
        np.array([[1.7, 0.0], [2.6, 0.0], [1.0, 1.5]])
    )
    assert vlm.confidence()[r_front, c_front] > 0
    assert vlm.confidence()[r_behind, c_behind] == 0 and vlm.value()[r_behind, c_behind] == 0
    assert vlm.confidence()[r_side, c_side] == 0 and vlm.value()[r_side, c_side] == 0


def test_one_shared_wedge_gives_each_layer_its_own_cells() -> None:
    rng = np.random.default_rng(41)
    grid = make_grid()
    own_e, own_v = mapping.ExploredMask(grid, 2.5), mapping.VlmScoreMap(grid)
    shared_e, shared_v = mapping.ExploredMask(grid, 2.5), mapping.VlmScoreMap(grid)
    for _ in range(5):
        depth, pose = random_frame(rng)
        own_e.update(depth, pose, HFOV)
        own_v.update(pose, depth, 0.4, HFOV, 4.0)
        wedge = mapping.VisibleWedge(grid, depth, pose, HFOV, 4.0)
        shared_e.update_from(wedge)
        shared_v.update_from(wedge, 0.4, 4.0)
    assert own_e.explored_count() > 100
    np.testing.assert_array_equal(own_e.mask(), shared_e.mask())
    np.testing.assert_array_equal(own_v.confidence(), shared_v.confidence())
    np.testing.assert_array_equal(own_v.value(), shared_v.value())
    with pytest.raises(ValueError, match="range"):
        mapping.ExploredMask(grid, 4.5).update_from(wedge)  # the wedge reaches 4 m only
    with pytest.raises(ValueError, match="grid"):
        mapping.VlmScoreMap(mapping.Grid2D(0.0, 0.0, 0.05, 10, 10)).update_from(wedge, 0.4, 4.0)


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
    explored.update(floor_depth(pose), pose, HFOV)
    vlm.update(pose, floor_depth(pose), 0.8, HFOV, 5.0)
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[2.2, 0.0]]), np.array([np.eye(2)]), np.array([1.0]))
    igm.refresh(explored, vlm)
    gain_e, gain_s = igm.query(np.array([[2.2, 0.0], [3.8, 0.0], [-2.0, 0.0]]), 0.4)
    assert gain_e[0] == 0.0 and gain_s[0] == 0.0  # inside the explored cone
    assert gain_s[1] > 0.0  # VLM-scored (up to 5 m) but not explored (3 m)
    assert gain_e[2] > 0.0 and gain_s[2] == 0.0  # behind the camera: unseen
    mode = igm.best_unexplored_mode()
    assert mode is not None and not explored.contains(np.array([mode]))[0]


def test_points_outside_the_grid() -> None:
    grid = make_grid()
    explored = mapping.ExploredMask(grid)
    pose = np.array([2.0, 0.0, 0.88, 0.0])
    explored.update(floor_depth(pose), pose, HFOV)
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
                pose = np.array([x, y, 0.88, yaw])
                explored.update(floor_depth(pose, 32, 24), pose, HFOV)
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
    pose = np.array([0.0, 0.0, 0.88, 0.0])
    vlm.update(pose, floor_depth(pose), 0.5, HFOV, 3.0)
    assert conf.max() == pytest.approx(1.0, abs=1e-3)  # the old view sees the update: same memory
    with pytest.raises(ValueError):
        conf[0, 0] = 1.0
    explored = mapping.ExploredMask(grid)
    mask = explored.mask()
    assert mask.dtype == np.uint8
    explored.update(floor_depth(pose), pose, HFOV)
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
        (lambda g: mapping.ExploredMask(g, visibility="cone"), "visibility must be 'rays' or 'sector'"),
        (lambda g: mapping.ExploredMask(g, empty_column_range=0.5), "applies to visibility 'sector' only"),
        (
            lambda g: mapping.VlmScoreMap(g, visibility="sector", empty_column_range=-1.0),
            "empty_column_range",
        ),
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


@pytest.mark.parametrize("visibility", ["rays", "sector"])
def test_map_state_updates_the_semantic_layers_like_the_natives(visibility: str) -> None:
    """MapState on a prior IGM fuses each frame into M_exp, the VLM-SM and the IGM exactly as the native
    layers do when fed the same frames with its settings (occlusion band, ranges, visibility model; for
    the previous model, image columns without returns open to the camera's blind zone only)."""
    rng = np.random.default_rng(40)
    grid = make_grid()
    camera = CameraConfig(width=48, height=36, hfov_deg=79.0)
    config = MapConfig(explore_range=2.5, vlm_range=4.0, visibility=visibility)
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(*random_anchors(rng, 5))
    maps = MapState(igm, camera, config)
    wedge = {"obstacle_z_min": 0.1, "obstacle_z_max": 2.0, "visibility": visibility}
    if visibility == "sector":
        wedge["empty_column_range"] = camera.min_depth
    explored = mapping.ExploredMask(grid, explore_range=2.5, **wedge)
    vlm = mapping.VlmScoreMap(grid, **wedge)
    for step in range(3):
        depth, pose = random_frame(rng)
        depth[:, :4] = np.nan  # whole columns without a return: they reach nothing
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


@pytest.mark.parametrize("smoothing", [1, 3])
def test_igm_refreshed_over_each_frames_box_equals_a_whole_map_refresh(smoothing: int) -> None:
    """The windowed refresh (the VisibleWedge's box) leaves the IGM exactly as a whole-map refresh: the same
    E/S sums bit for bit and the same best unexplored mode, frame after frame."""
    rng = np.random.default_rng(50 + smoothing)
    grid = make_grid()
    anchors = random_anchors(rng, 8)
    windowed, full = mapping.InfoGainMap(grid, 4.0, smoothing), mapping.InfoGainMap(grid, 4.0, smoothing)
    windowed.set_anchors(*anchors)
    full.set_anchors(*anchors)
    explored, vlm = mapping.ExploredMask(grid, 3.0), mapping.VlmScoreMap(grid)
    points = np.column_stack([rng.uniform(-4.5, 4.5, 400), rng.uniform(-4.0, 4.0, 400)])
    for _ in range(8):
        depth, pose = random_frame(rng)
        wedge = mapping.VisibleWedge(grid, depth, pose, HFOV, 5.0)
        explored.update_from(wedge)
        vlm.update_from(wedge, rng.uniform(), 5.0)
        windowed.refresh(explored, vlm, wedge.bounding_box)
        full.refresh(explored, vlm)
        for radius in (0.3, 1.0, 2.5):  # chords within one running-sum block and across several
            for got, expected in zip(windowed.query(points, radius), full.query(points, radius), strict=True):
                np.testing.assert_array_equal(got, expected)
        assert windowed.best_unexplored_mode() == full.best_unexplored_mode()
    assert explored.explored_count() > 1000
    with pytest.raises(ValueError, match="window"):
        windowed.refresh(explored, vlm, (0, 1, 2))


def _disc_offsets(radius: float, resolution: float) -> np.ndarray:
    """(N, 2) (row, col) offsets of the cells within radius of a cell's centre (the former MapState's)."""
    r = int(math.ceil(radius / resolution))
    rows, cols = np.mgrid[-r : r + 1, -r : r + 1]
    keep = np.hypot(rows, cols) * resolution <= radius
    return np.column_stack([rows[keep], cols[keep]])


class WholeMapNavigable:
    """The navigable mask as whole-map passes give it (the former MapState's numpy code): the occupancy
    map's exact-EDT mask, bumped cells removed, the robot's footprint forced navigable."""

    def __init__(self, grid, config: MapConfig) -> None:
        self.grid, self.config = grid, config
        self.bumped = np.zeros(grid.shape, bool)
        self.navigable = np.zeros(grid.shape, np.uint8)
        self._robot = _disc_offsets(config.robot_radius, grid.resolution)
        self._bump = _disc_offsets(config.robot_radius + config.bump_radius, grid.resolution)

    def _cells(self, xy, offsets):
        cells = offsets + self.grid.world_to_cell(np.asarray(xy, np.float64).reshape(1, 2))[0]
        inside = (cells >= 0).all(axis=1) & (cells[:, 0] < self.grid.height) & (cells[:, 1] < self.grid.width)
        return cells[inside]

    def update(self, occupancy, pose) -> None:
        self.navigable = occupancy.navigable(self.config.robot_radius, *self.config.obstacle_band)
        self.navigable[self.bumped] = 0
        cells = self._cells(pose[:2], self._robot)
        self.navigable[cells[:, 0], cells[:, 1]] = 1

    def record_bump(self, pose) -> None:
        cfg = self.config
        ahead = pose[:2] + (cfg.robot_radius + 0.5 * cfg.bump_radius) * np.array(
            [math.cos(pose[2]), math.sin(pose[2])]
        )
        cells = self._cells(ahead, self._bump)
        self.bumped[cells[:, 0], cells[:, 1]] = True
        mine = self._cells(pose[:2], self._robot)
        self.bumped[mine[:, 0], mine[:, 1]] = False
        self.navigable[self.bumped] = 0


def test_map_state_navigable_is_the_whole_map_rule_after_every_frame_and_bump() -> None:
    """The incrementally kept projection and navigable mask (cells a frame changed, discs around them,
    bumps, footprint) equal the whole-map passes exactly (uint8 layers: bit for bit on any CPU)."""
    rng = np.random.default_rng(60)
    grid = make_grid()
    camera = CameraConfig(width=64, height=48, hfov_deg=79.0)
    config = MapConfig()
    igm = mapping.InfoGainMap(grid)
    igm.set_uniform()
    maps = MapState(igm, camera, config)
    reference = WholeMapNavigable(grid, config)
    for step in range(14):
        depth, pose = random_frame(rng, 64, 48)
        robot = pose[[0, 1, 3]]
        maps.update(Observation(np.zeros((*depth.shape, 3), np.uint8), depth, robot, pose, step=step), 0.5)
        reference.update(maps.occupancy, robot)
        np.testing.assert_array_equal(maps.projection, maps.occupancy.project_full(*config.obstacle_band))
        np.testing.assert_array_equal(maps.navigable, reference.navigable)
        if step % 3 == 1:  # a blocked forward move
            maps.record_bump(robot)
            reference.record_bump(robot)
            np.testing.assert_array_equal(maps.bumped, reference.bumped)
            np.testing.assert_array_equal(maps.navigable, reference.navigable)
    assert reference.bumped.any() and reference.navigable.sum() > 500
    assert (maps.projection == 1).sum() > 100  # the frames saw obstacles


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
