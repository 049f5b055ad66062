"""``maps.explore_enclosed`` (issue 15): the unknown inside of an obstacle whose face was seen counts as
explored (eq. 10's M_exp: a target there would have been seen on its faces or top). Native
``ExploredMask.close_enclosed`` against a numpy reference of the rule; MapState with the flag off as
before, with it on the reference after every frame, the IGM refreshed over the changed cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

import igv
from igv.core.observation import CameraConfig, Observation
from igv.mapping.state import ENCLOSED_MAX_GAP, MapConfig, MapState
from reference import mapping_reference as ref

mapping = igv.native_core().mapping

HFOV = math.radians(79.0)
ROOM = (-3.5, -3.0, 3.5, 3.2, 2.5)
BOXES = np.array(
    [
        [1.0, -0.4, 0.0, 1.6, 0.3, 0.8],  # a low table
        [-2.0, 1.5, 0.0, -1.4, 2.1, 1.9],  # a cabinet 0.6 x 0.6 m, taller than the camera
        [1.8, -2.4, 0.0, 2.3, -1.9, 2.2],  # a wardrobe 0.5 x 0.5 m
    ]
)


def make_grid():
    return mapping.Grid2D(-4.0, -3.7, 0.05, 160, 150)


def close_reference(projection, explored, window, max_gap):
    """The rule by runs: along each row and each column, a maximal run of unknown cells of at most
    max_gap cells whose two neighbours are occupied, one of them explored, is explored inside window."""
    out = explored.astype(bool).copy()
    seen = explored.astype(bool)
    r0, r1, c0, c1 = window
    in_window = np.zeros_like(out)
    in_window[max(r0, 0) : r1 + 1, max(c0, 0) : c1 + 1] = True
    for axis_proj, axis_seen, axis_out, axis_win in (
        (projection, seen, out, in_window),
        (projection.T, seen.T, out.T, in_window.T),
    ):
        for line, line_seen, line_out, line_win in zip(axis_proj, axis_seen, axis_out, axis_win, strict=True):
            known = np.flatnonzero(line != -1)
            for i, j in zip(known[:-1], known[1:], strict=True):
                gap = j - i - 1
                if not 1 <= gap <= max_gap or line[i] != 1 or line[j] != 1:
                    continue
                if line_seen[i] or line_seen[j]:
                    cells = np.arange(i + 1, j)
                    line_out[cells[line_win[cells]]] = True
    return out.astype(np.uint8)


def random_frame(rng):
    pose = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-2.0, 2.0), 0.88, rng.uniform(-np.pi, np.pi), 0.0])
    return ref.ray_cast_boxes(pose, 64, 48, HFOV, ROOM, BOXES).astype(np.float32), pose


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("max_gap", [1, 4, 15])
def test_close_enclosed_matches_the_numpy_reference(seed: int, max_gap: int) -> None:
    rng = np.random.default_rng(seed)
    grid = make_grid()
    projection = rng.choice(np.array([-1, 0, 1], np.int8), size=grid.shape, p=[0.7, 0.1, 0.2])
    mask = mapping.ExploredMask(grid)
    # Some explored cells, from real frames (the mask has no other writer than its rules).
    for _ in range(3):
        depth, pose = random_frame(rng)
        mask.update(depth, pose, HFOV)
    before = np.array(mask.mask())
    window = (int(rng.integers(0, 60)), int(rng.integers(80, 170)), int(rng.integers(-5, 60)), 140)
    expected = close_reference(projection, before, window, max_gap)
    closed = mask.close_enclosed(projection, window, max_gap)
    np.testing.assert_array_equal(mask.mask(), expected)
    assert closed == int(expected.sum() - before.sum()) > 0


def test_flag_off_leaves_the_mask_as_before() -> None:
    """The default (off) gives what an ExploredMask fed the same frames gives, cell for cell."""
    assert MapConfig().explore_enclosed is False
    rng = np.random.default_rng(3)
    grid = make_grid()
    igm = mapping.InfoGainMap(grid)
    igm.set_uniform()
    maps = MapState(igm, CameraConfig(width=64, height=48, hfov_deg=79.0), MapConfig())
    bare = mapping.ExploredMask(grid, 3.0)
    for step in range(8):
        depth, pose = random_frame(rng)
        maps.update(
            Observation(np.zeros((*depth.shape, 3), np.uint8), depth, pose[[0, 1, 3]], pose, step), 0.2
        )
        bare.update(depth, pose, HFOV)
        np.testing.assert_array_equal(maps.explored.mask(), bare.mask())


def test_flag_on_closes_the_reference_cells_after_every_frame_and_refreshes_the_igm() -> None:
    rng = np.random.default_rng(4)
    grid = make_grid()
    camera = CameraConfig(width=64, height=48, hfov_deg=79.0)
    anchors = (np.array([[-1.7, 1.8], [2.05, -2.15]]), np.array([1.0 * np.eye(2)] * 2), np.array([1.0, 1.0]))
    states = {}
    for flag in (False, True):
        igm = mapping.InfoGainMap(grid)
        igm.set_anchors(*anchors)
        states[flag] = MapState(
            igm, camera, MapConfig(explore_enclosed=flag, explore_range=2.0, vlm_range=2.0)
        )
    on = states[True]
    gap = round(ENCLOSED_MAX_GAP / grid.resolution)
    expected = np.zeros(grid.shape, np.uint8)
    rays_before = np.zeros(grid.shape, np.uint8)
    closed_outside_box = 0
    for step in range(40):
        depth, pose = random_frame(rng)
        obs = Observation(np.zeros((*depth.shape, 3), np.uint8), depth, pose[[0, 1, 3]], pose, step)
        for maps in states.values():
            maps.update(obs, 0.2)
        # The reference: this frame's ray-seen cells, then the rule over the wedge's box grown by the gap.
        rays = np.asarray(states[False].explored.mask())
        expected |= rays & ~rays_before
        rays_before = rays.copy()
        wedge = mapping.VisibleWedge(grid, depth, pose, HFOV, 2.0, **on.layer_options())
        r0, r1, c0, c1 = wedge.bounding_box
        window = (r0 - gap, r1 + gap, c0 - gap, c1 + gap) if r1 >= r0 else wedge.bounding_box
        before = expected.copy()
        expected = close_reference(on.projection, expected, window, gap)
        np.testing.assert_array_equal(on.explored.mask(), expected, err_msg=f"frame {step}")
        if r1 >= r0:  # cells closed beyond the wedge's own box: the IGM must be refreshed there too
            outside = (expected > before).copy()
            outside[r0 : r1 + 1, c0 : c1 + 1] = False
            closed_outside_box += int(outside.sum())
            if outside.any():  # the IGM holds them at once, not only once a later box covers them
                at = grid.cell_to_world(np.argwhere(outside))
                gain_e, _ = on.igm.query(at, 0.1)
                exp_e, _ = ref.gain_queries(grid, on.igm.entropy(), expected, on.vlm.value(), at, 0.1)
                np.testing.assert_allclose(gain_e, exp_e, atol=1e-9, err_msg=f"frame {step}")
    closed = np.asarray(on.explored.mask()).astype(bool) & ~rays.astype(bool)
    assert closed.sum() > 20  # the cabinet's and the wardrobe's inside, the walls' cores
    # (Closed cells were unknown when closed; later frames may have mapped them since.)
    assert closed_outside_box > 0
    # The IGM holds the closed cells (refreshed over the grown window): gains equal the reference sums,
    # at random points and at every closed cell.
    points = np.vstack([rng.uniform(-3, 3, (40, 2)), grid.cell_to_world(np.argwhere(closed))])
    gain_e, gain_s = on.igm.query(points, 0.6)
    exp_e, exp_s = ref.gain_queries(grid, on.igm.entropy(), on.explored.mask(), on.vlm.value(), points, 0.6)
    np.testing.assert_allclose(gain_e, exp_e, atol=1e-9)
    np.testing.assert_allclose(gain_s, exp_s, atol=1e-6)
    assert on.igm.unexplored_mass() < states[False].igm.unexplored_mass()


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (lambda m: m.close_enclosed(np.zeros((150, 160), np.int8), (0, 1, 0, 1), 0), "max_gap_cells"),
        (lambda m: m.close_enclosed(np.zeros((10, 10), np.int8), (0, 1, 0, 1), 3), "projection"),
        (lambda m: m.close_enclosed(np.zeros((150, 160), np.int8), (0, 1, 0), 3), "window"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(call, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        call(mapping.ExploredMask(make_grid()))
