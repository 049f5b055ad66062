"""OccupancyMap through the Python API: geometry of a known wall, NaN rules, .bt round trip, the
navigable mask against scipy's exact EDT, frontier invariants, incremental == full projection, the batched
insertion against the library's on a simulated episode, and input validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

import igv
from igv.core.observation import CameraConfig, Observation
from igv.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap

mapping = igv.native_core().mapping

W, H = 160, 120
HFOV = math.pi / 2
# Camera looking along +y (yaw = pi/2) at an infinite wall y = 2.55 (the middle of a 0.1 m voxel row).
CAMERA = (0.03, 0.02, 0.9, math.pi / 2, 0.0)
WALL_Y = 2.55


def wall_depth() -> np.ndarray:
    return np.full((H, W), WALL_Y - CAMERA[1], dtype=np.float32)


def make_map(resolution: float = 0.05) -> OccupancyMap:
    grid = mapping.Grid2D(-4.0, -2.0, resolution, round(8.0 / resolution), round(7.0 / resolution))
    return OccupancyMap(grid)


def cell_centres(grid) -> tuple[np.ndarray, np.ndarray]:
    cols = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    rows = grid.origin_y + (np.arange(grid.height) + 0.5) * grid.resolution
    return np.meshgrid(cols, rows)  # x[row, col], y[row, col]


def random_frames(seed: int, count: int, shape: tuple[int, int] = (36, 48)):
    """Random poses and depths (10% NaN): any input must keep incremental == full projection."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        depth = rng.uniform(0.3, 4.0, size=shape).astype(np.float32)
        depth[rng.random(shape) < 0.1] = np.nan
        pose = (rng.uniform(-3, 3), rng.uniform(-1.5, 4.5), rng.uniform(0.3, 1.4), rng.uniform(-np.pi, np.pi))
        yield depth, pose + (rng.uniform(-0.4, 0.2),)


@pytest.mark.parametrize("resolution", [0.05, 0.1])
def test_flat_wall_occupied_at_its_row_free_in_front_unknown_behind(resolution: float) -> None:
    occ = make_map(resolution)
    stats = occ.insert_depth(wall_depth(), CAMERA, HFOV, 6.0)
    assert stats.hits == W * H
    p = occ.project(0.1, 1.5)
    x, y = cell_centres(occ.grid)
    # Hits span x = x0 -+ d * tan(45 deg) * 79.5 / 80 (outermost pixel centres); a cell is occupied when
    # its 0.1 m voxel holds a hit.
    half_span = (WALL_Y - CAMERA[1]) * 79.5 / 80.0
    voxel_x0 = np.floor(x / 0.1) * 0.1
    hit_cols = (voxel_x0 + 0.1 > CAMERA[0] - half_span) & (voxel_x0 < CAMERA[0] + half_span)
    wall_row = (y > 2.5) & (y < 2.6)
    np.testing.assert_array_equal(p == OCCUPIED, wall_row & hit_cols)
    assert np.all(p[y > 2.6] == UNKNOWN), "behind the wall"
    assert np.all(p[y < -0.2] == UNKNOWN), "behind the camera"
    in_front = (y > 0.3) & (y < 2.4) & (np.abs(x - CAMERA[0]) < (y - CAMERA[1]) - 0.3)
    assert in_front.sum() > 100
    assert np.all(p[in_front] == FREE)
    np.testing.assert_array_equal(occ.native.project_full(0.1, 1.5), p)


def test_nan_inserts_nothing_by_default_and_clears_to_max_range_on_request() -> None:
    nan = np.full((H, W), np.nan, dtype=np.float32)
    occ = make_map()
    assert occ.insert_depth(nan, CAMERA, HFOV, 2.0).no_return == W * H
    assert np.all(occ.project() == UNKNOWN)

    occ.insert_depth(nan, CAMERA, HFOV, 2.0, clear_no_return=True)
    p = occ.project()
    x, y = cell_centres(occ.grid)
    on_axis = np.abs(x - CAMERA[0]) < 0.05
    assert np.all(p[on_axis & (y > 0.2) & (y < 1.9)] == FREE)
    assert np.all(p[y > 2.0 + 0.2] == UNKNOWN), "nothing beyond max_range"
    assert not np.any(p == OCCUPIED)


def test_invalid_and_out_of_range_pixels() -> None:
    occ = make_map()
    bad = np.array([0.0, -1.0, np.inf, -np.inf, 0.3], dtype=np.float32)[np.arange(W * H) % 5].reshape(H, W)
    stats = occ.insert_depth(bad, CAMERA, HFOV, 5.0, min_range=0.5)
    assert stats.invalid == W * H
    assert occ.native.num_nodes == 0

    far = np.full((H, W), 4.0, dtype=np.float32)  # beyond max_range = 2 m: free ray, no hit
    assert occ.insert_depth(far, CAMERA, HFOV, 2.0).truncated == W * H
    p = occ.project()
    assert not np.any(p == OCCUPIED)
    assert np.any(p == FREE)


def test_insert_observation_uses_the_camera_config() -> None:
    camera = CameraConfig(width=W, height=H, hfov_deg=90.0, min_depth=0.5, max_depth=5.0)
    depth = wall_depth()
    obs = Observation(
        rgb=np.zeros((H, W, 3), np.uint8),
        depth=depth,
        pose=np.array(CAMERA)[[0, 1, 3]],
        camera=np.array(CAMERA),
    )
    via_observation, direct = make_map(), make_map()
    assert via_observation.insert_observation(obs, camera).hits == W * H
    direct.insert_depth(depth, CAMERA, HFOV, 5.0, min_range=0.5)
    np.testing.assert_array_equal(via_observation.project(), direct.project())


def test_bt_round_trip_gives_equal_projections(tmp_path) -> None:
    occ = make_map()
    for depth, pose in random_frames(seed=1, count=4):
        occ.insert_depth(depth, pose, 1.4, 3.5)
    path = tmp_path / "map.bt"
    occ.save(path)
    loaded = make_map()
    loaded.load(path)
    for band in [(0.1, 1.5), (0.5, 0.9)]:
        np.testing.assert_array_equal(loaded.project(*band), occ.project(*band))
    with pytest.raises(OSError, match="missing.bt"):
        loaded.load(tmp_path / "missing.bt")
    with pytest.raises(OSError, match="no_such_dir"):
        occ.save(tmp_path / "no_such_dir" / "x.bt")
    garbage = tmp_path / "garbage.bt"
    garbage.write_text("not an octree\n")
    with pytest.raises(ValueError, match="garbage.bt"):
        loaded.load(garbage)


def test_incremental_projection_equals_full_recompute() -> None:
    for resolution in (0.05, 0.2):
        occ = make_map(resolution)
        for i, (depth, pose) in enumerate(random_frames(seed=2, count=10)):
            occ.insert_depth(depth, pose, 1.4, 3.5, clear_no_return=i % 2 == 0)
            np.testing.assert_array_equal(occ.project(0.25, 1.15), occ.native.project_full(0.25, 1.15))
            if i == 5:
                occ.project(0.0, 0.6)  # a band switch forces a full recompute; switching back must agree


@pytest.mark.parametrize("radius", [0.0, 0.07, 0.18, 0.5])
def test_navigable_matches_scipy_edt(radius: float) -> None:
    occ = make_map()
    rng = np.random.default_rng(3)
    for yaw in np.linspace(0.0, 2 * np.pi, 5)[:-1]:  # four noisy walls about 2 m around the camera
        depth = rng.uniform(1.8, 2.2, size=(H, W)).astype(np.float32)
        occ.insert_depth(depth, (0.0, 1.0, 0.9, yaw, 0.0), HFOV, 5.0)
    p = occ.project()
    distance = ndimage.distance_transform_edt(p != OCCUPIED) * occ.grid.resolution
    expected = (p == FREE) & (distance > radius)
    assert np.any(p == OCCUPIED) and expected.sum() > 100
    np.testing.assert_array_equal(occ.navigable(radius), expected.astype(np.uint8))


def test_frontiers_are_free_cells_touching_unknown() -> None:
    occ = make_map()
    occ.insert_depth(wall_depth(), CAMERA, HFOV, 6.0)
    p = occ.project()
    frontiers = occ.frontiers()
    assert frontiers.ndim == 2 and frontiers.shape[1] == 2 and len(frontiers) > 0
    rows, cols = frontiers[:, 0], frontiers[:, 1]
    assert np.all(p[rows, cols] == FREE)
    padded = np.pad(p, 1, constant_values=FREE)  # beyond the grid edge is not unknown
    neighbours_unknown = np.zeros_like(p, dtype=bool)
    for dr, dc in [(1, 0), (-1, 0), (0, 1), (0, -1)]:
        neighbours_unknown |= padded[1 + dr : 1 + dr + p.shape[0], 1 + dc : 1 + dc + p.shape[1]] == UNKNOWN
    assert np.all(neighbours_unknown[rows, cols])
    expected = (p == FREE) & neighbours_unknown
    np.testing.assert_array_equal(occ.frontier_mask(), expected.astype(np.uint8))
    assert len(frontiers) == expected.sum()


def test_non_contiguous_and_float64_depth_match_contiguous_float32() -> None:
    depth = wall_depth()
    wide = np.repeat(depth.astype(np.float64), 2, axis=1)[:, ::2]  # strided float64 view
    a, b = make_map(), make_map()
    a.insert_depth(depth, CAMERA, HFOV, 6.0)
    b.insert_depth(wide, list(CAMERA), HFOV, 6.0)
    np.testing.assert_array_equal(a.project(), b.project())


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"depth": np.zeros((H, W, 1), np.float32)}, "depth"),
        ({"depth": np.zeros((0, W), np.float32)}, "depth"),
        ({"depth": np.full((H, W), 2000, np.uint16)}, "depth"),
        ({"pose": (0.0, 0.0, 1.0)}, "pose"),
        ({"pose": (0.0, np.nan, 1.0, 0.0)}, "pose"),
        ({"pose": (0.0, 0.0, 1.0, np.inf, 0.0)}, "pose"),
        ({"hfov": 0.0}, "hfov"),
        ({"hfov": math.pi}, "hfov"),
        ({"max_range": 0.0}, "max_range"),
        ({"max_range": np.nan}, "max_range"),
        ({"min_range": 6.0}, "min_range"),
    ],
)
def test_insert_depth_rejects_bad_input_naming_the_argument(kwargs: dict, name: str) -> None:
    args = {"depth": wall_depth(), "pose": CAMERA, "hfov": HFOV, "max_range": 5.0, **kwargs}
    occ = make_map()
    min_range = args.pop("min_range", 0.0)
    with pytest.raises(ValueError, match=name):
        occ.insert_depth(args["depth"], args["pose"], args["hfov"], args["max_range"], min_range=min_range)


def test_other_bad_input_raises_value_error() -> None:
    grid = mapping.Grid2D(-4.0, -2.0, 0.05, 160, 140)
    with pytest.raises(ValueError, match="octree_resolution"):
        OccupancyMap(grid, 0.0)
    with pytest.raises(ValueError, match="octree_resolution"):
        OccupancyMap(grid, -0.1)
    occ = OccupancyMap(grid)
    with pytest.raises(ValueError, match="z_min"):
        occ.project(1.0, 0.5)
    with pytest.raises(ValueError, match="z_min"):
        occ.project(np.nan, 0.5)
    with pytest.raises(ValueError, match="robot_radius"):
        occ.navigable(-0.1)


# ---- the batched insertion against OctoMap's own, on a simulated episode -------------------------------

AGREEMENT = 0.99  # the threshold for the cells of the projected grid (the batched update is exact)


def simulated_episode_frames(steps: int = 70):
    """The frames of a scripted episode in the bundled house 0 (a 360 look, then drives and turns; the
    simulator stops moves into walls): the camera's own observations, as the agent would receive them."""
    from igv.core.motion import Action
    from igv.runs.episode import make_setup
    from igv.sim.env import make_env

    setup = make_setup(None, 0, "Book", 1.0, 0)
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=steps + 1)
    obs = env.reset()
    script = [Action(turn=math.radians(30))] * 12 + ([Action(forward=0.25)] * 8 + [Action(turn=0.6)] * 3) * 6
    frames = [obs]
    for action in script[: steps - 1]:
        obs, done, _ = env.step(action)
        frames.append(obs)
        if done:
            break
    return setup, frames


def test_batched_insertion_agrees_with_octomaps_on_a_simulated_episode() -> None:
    setup, frames = simulated_episode_frames()
    camera = setup.camera
    grid = setup.world_T.grid  # the house's 5 cm grid
    batched, reference = OccupancyMap(grid, 0.1), OccupancyMap(grid, 0.1)
    bands = [(0.1, 1.5), (0.3, 0.9)]
    for k, obs in enumerate(frames):
        a = batched.insert_depth(obs.depth, obs.camera, camera.hfov, camera.max_depth)
        b = reference.insert_depth(obs.depth, obs.camera, camera.hfov, camera.max_depth, method="octomap")
        assert (a.hits, a.truncated, a.no_return, a.invalid) == (b.hits, b.truncated, b.no_return, b.invalid)
        if k % 10 == 9 or k == len(frames) - 1:
            for band in bands:
                ours, theirs = batched.project(*band), reference.project(*band)
                known = (ours != UNKNOWN) | (theirs != UNKNOWN)
                assert known.sum() > 2000
                assert (ours == theirs)[known].mean() >= AGREEMENT, f"frame {k}, band {band}"
                np.testing.assert_array_equal(ours, batched.native.project_full(*band))
            assert (batched.frontier_mask() == reference.frontier_mask()).mean() >= AGREEMENT
    assert len(frames) >= 60 and batched.native.num_nodes > 10_000


def test_insert_method_is_checked() -> None:
    occ = make_map()
    with pytest.raises(ValueError, match="method must be 'batched' or 'octomap', got 'fast'"):
        occ.insert_depth(wall_depth(), CAMERA, HFOV, 6.0, method="fast")
