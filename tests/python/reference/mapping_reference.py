"""Readable full-map numpy references for the native map layers (the C++ in ``cpp/igv/mapping``).

Each function evaluates its definition on every grid cell, the obvious way, so that tests can compare the
native implementation against it (exactly for masks, to 1e-6 for values) and benchmarks can time a
VLFM-style full-map update against the native wedge-only update. Definitions follow ``visible_wedge.hpp``,
``explored_mask.hpp``, ``vlm_score_map.hpp`` and ``info_gain_map.hpp``; equations are the paper's (eqs. 3, 5,
7-9, 11, 12).

Grids are duck-typed: any object with ``origin_x``, ``origin_y``, ``resolution``, ``width`` and ``height``
(``igv._core.mapping.Grid2D`` or :class:`GridSpec`). Arrays are (height, width), indexed ``[row, col]`` with
row = y. Poses are ``(x, y, z, yaw[, pitch])``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

DEFAULT_OBSTACLE_Z_MIN = 0.1
DEFAULT_OBSTACLE_Z_MAX = 2.0


class GridLike(Protocol):
    origin_x: float
    origin_y: float
    resolution: float
    width: int
    height: int


@dataclass(frozen=True)
class GridSpec:
    """A plain-Python grid with the same geometry as ``Grid2D``."""

    origin_x: float
    origin_y: float
    resolution: float
    width: int
    height: int


def cell_centres(grid: GridLike) -> tuple[np.ndarray, np.ndarray]:
    """World x and y of every cell centre, each (height, width)."""
    cols = np.arange(grid.width, dtype=np.float64)
    rows = np.arange(grid.height, dtype=np.float64)
    xs = grid.origin_x + (cols + 0.5) * grid.resolution
    ys = grid.origin_y + (rows + 0.5) * grid.resolution
    return np.broadcast_to(xs[None, :], (grid.height, grid.width)), np.broadcast_to(
        ys[:, None], (grid.height, grid.width)
    )


def _pose5(pose: np.ndarray | tuple[float, ...]) -> tuple[float, float, float, float, float]:
    p = [float(v) for v in pose]
    if len(p) == 4:
        p.append(0.0)
    x, y, z, yaw, pitch = p
    return x, y, z, yaw, pitch


def focal_length(width: int, hfov: float) -> float:
    """Pinhole focal length in pixels (pinhole.hpp): (W / 2) / tan(hfov / 2)."""
    return 0.5 * width / math.tan(0.5 * hfov)


def back_project(depth: np.ndarray, pose: np.ndarray | tuple[float, ...], hfov: float) -> np.ndarray:
    """World points (H, W, 3) of a z-buffer depth image; NaN where the pixel has no valid return."""
    height, width = depth.shape
    x, y, z, yaw, pitch = _pose5(pose)
    f = focal_length(width, hfov)
    u = np.arange(width, dtype=np.float64)
    v = np.arange(height, dtype=np.float64)
    ray_right = np.broadcast_to(((u + 0.5 - 0.5 * width) / f)[None, :], depth.shape)
    ray_down = np.broadcast_to(((v + 0.5 - 0.5 * height) / f)[:, None], depth.shape)
    forward = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    down = np.cross(forward, right)
    d = depth.astype(np.float64)
    valid = np.isfinite(d) & (d > 0)
    d = np.where(valid, d, np.nan)
    rays = ray_right[..., None] * right + ray_down[..., None] * down + forward
    return np.array([x, y, z]) + d[..., None] * rays


def camera_axes(pose: np.ndarray | tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World (forward, right, down) of the camera (pinhole.hpp's camera_axes)."""
    _, _, _, yaw, pitch = _pose5(pose)
    forward = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    return forward, right, np.cross(forward, right)


def floor_depth_span(height: int, pose: np.ndarray | tuple[float, ...], hfov_focal: float) -> np.ndarray:
    """Per image row, the z-buffer depth span of the floor it covers (inf when its upper edge does not
    point below the horizon): the floor depth along a ray of row coordinate r is
    -z / (((r - H/2) / f) down_z + forward_z)."""
    _, _, z, _, _ = _pose5(pose)
    forward, _, down = camera_axes(pose)
    edges = np.arange(height + 1, dtype=np.float64)
    ray_z = (edges - 0.5 * height) / hfov_focal * down[2] + forward[2]
    with np.errstate(divide="ignore"):
        depth = np.where(ray_z < 0.0, -z / ray_z, np.inf)
    finite = np.isfinite(depth[:-1]) & np.isfinite(depth[1:])
    return np.where(finite, np.where(finite, depth[:-1], 0.0) - np.where(finite, depth[1:], 0.0), np.inf)


def visible_wedge(
    grid: GridLike,
    depth: np.ndarray,
    pose: np.ndarray | tuple[float, ...],
    hfov: float,
    range_limit: float,
    obstacle_z_min: float = DEFAULT_OBSTACLE_Z_MIN,
    obstacle_z_max: float = DEFAULT_OBSTACLE_Z_MAX,
    probe_height: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(seen (H, W) bool, theta_rel (H, W) radians) over the whole map (visible_wedge.hpp).

    A cell is seen when its centre is in the FOV sector (horizontal distance <= range_limit, |left| <=
    forward tan(hfov/2), or the camera's own cell) and either (a) its floor point projects into a pixel whose
    return is a floor return (z < obstacle_z_min) no nearer than the floor point's depth minus the pixel
    row's floor span and one cell, or (a') with ``probe_height`` h > 0, its point h above the floor
    projects into a pixel with a return no nearer than where that row's centre ray crosses z = h minus one
    cell, or (b) a return with z <= obstacle_z_max lands in it.
    """
    x, y, z, yaw, _ = _pose5(pose)
    height, width = depth.shape
    f = focal_length(width, hfov)
    xs, ys = cell_centres(grid)
    dx, dy = xs - x, ys - y
    forward = dx * math.cos(yaw) + dy * math.sin(yaw)
    left = -dx * math.sin(yaw) + dy * math.cos(yaw)
    in_sector = (dx * dx + dy * dy <= range_limit**2) & (
        ~(np.abs(left) > forward * math.tan(0.5 * hfov)) | ((forward == 0.0) & (left == 0.0))
    )
    # (a) the floor point below each cell centre, in camera coordinates.
    axis_f, axis_r, axis_d = camera_axes(pose)

    def project(point_height: float):
        dz = point_height - z
        zc = dx * axis_f[0] + dy * axis_f[1] + dz * axis_f[2]
        xc = dx * axis_r[0] + dy * axis_r[1] + dz * axis_r[2]
        yc = dx * axis_d[0] + dy * axis_d[1] + dz * axis_d[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = 0.5 * width + f * xc / zc
            v = 0.5 * height + f * yc / zc
        in_image = (zc > 0.0) & (u >= 0.0) & (u < width) & (v >= 0.0) & (v < height)
        return zc, in_image, np.where(in_image, v, 0).astype(int), np.where(in_image, u, 0).astype(int)

    zc, in_image, vi, ui = project(0.0)
    points = back_project(depth, pose, hfov)
    with np.errstate(invalid="ignore"):
        floor_pixel = points[..., 2] < obstacle_z_min
    tolerance = floor_depth_span(height, pose, f)
    pixel_depth = depth.astype(np.float64)[vi, ui]
    with np.errstate(invalid="ignore"):
        reached = in_image & floor_pixel[vi, ui] & (pixel_depth >= zc - tolerance[vi] - grid.resolution)
    if probe_height > 0.0:
        # (a') the row's centre ray (unit forward component) crosses z = h at t; the return must lie beyond.
        ray_z = (np.arange(height) + 0.5 - 0.5 * height) / f * axis_d[2] + axis_f[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (probe_height - z) / ray_z
        crossing = np.where((t > 0.0) & np.isfinite(t), t, np.inf)
        _, in_image_h, vh, uh = project(probe_height)
        d = depth.astype(np.float64)[vh, uh]
        with np.errstate(invalid="ignore"):
            reached |= (
                in_image_h
                & (d > 0.0)
                & np.isfinite(d)
                & np.isfinite(crossing[vh])
                & (d >= crossing[vh] - grid.resolution)
            )
    # (b) the cells returns land in.
    landed = np.zeros((grid.height, grid.width), dtype=bool)
    with np.errstate(invalid="ignore"):
        keep = np.isfinite(points[..., 0]) & (points[..., 2] <= obstacle_z_max)
    cols = np.floor((points[..., 0][keep] - grid.origin_x) / grid.resolution)
    rows = np.floor((points[..., 1][keep] - grid.origin_y) / grid.resolution)
    inside = (cols >= 0) & (cols < grid.width) & (rows >= 0) & (rows < grid.height)
    landed[rows[inside].astype(int), cols[inside].astype(int)] = True
    return in_sector & (reached | landed), np.arctan2(left, forward)


def column_ranges(
    depth: np.ndarray,
    pose: np.ndarray | tuple[float, ...],
    hfov: float,
    obstacle_z_min: float = DEFAULT_OBSTACLE_Z_MIN,
    obstacle_z_max: float = DEFAULT_OBSTACLE_Z_MAX,
    empty_column_range: float = math.inf,
) -> np.ndarray:
    """Per horizontal bin (one per image column): nearest obstacle return's horizontal distance, inf = open.

    Obstacle returns are valid points with world z in [obstacle_z_min, obstacle_z_max]; each goes to the bin
    of its horizontal direction, u = floor(W/2 - f * left / forward). An image column without any valid return
    gets ``empty_column_range``.
    """
    height, width = depth.shape
    x, y, _, yaw, _ = _pose5(pose)
    f = focal_length(width, hfov)
    points = back_project(depth, pose, hfov)
    dx, dy = points[..., 0] - x, points[..., 1] - y
    forward = dx * math.cos(yaw) + dy * math.sin(yaw)
    left = -dx * math.sin(yaw) + dy * math.cos(yaw)
    with np.errstate(invalid="ignore", divide="ignore"):
        bins = np.floor(0.5 * width - f * left / forward)
        is_obstacle = (points[..., 2] >= obstacle_z_min) & (points[..., 2] <= obstacle_z_max) & (forward > 0)
        is_obstacle &= (bins >= 0) & (bins < width)
    ranges = np.full(width, np.inf)
    distance = np.sqrt(dx * dx + dy * dy)
    np.minimum.at(ranges, bins[is_obstacle].astype(int), distance[is_obstacle])
    has_return = np.isfinite(points[..., 0]).any(axis=0)
    ranges[~has_return] = np.minimum(ranges[~has_return], empty_column_range)
    return ranges


def visible_sector(
    grid: GridLike,
    depth: np.ndarray,
    pose: np.ndarray | tuple[float, ...],
    hfov: float,
    range_limit: float,
    obstacle_z_min: float = DEFAULT_OBSTACLE_Z_MIN,
    obstacle_z_max: float = DEFAULT_OBSTACLE_Z_MAX,
    empty_column_range: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """The previous model (visibility "sector"): (visible (H, W) bool, theta_rel (H, W) radians).

    A cell is visible when |theta_rel| <= hfov/2 and its centre's horizontal distance d satisfies
    d <= min(column range of its bin, range_limit); theta_rel = atan2(left, forward) from the heading.
    """
    x, y, _, yaw, _ = _pose5(pose)
    width = depth.shape[1]
    f = focal_length(width, hfov)
    ranges = column_ranges(depth, pose, hfov, obstacle_z_min, obstacle_z_max, empty_column_range)
    xs, ys = cell_centres(grid)
    dx, dy = xs - x, ys - y
    forward = dx * math.cos(yaw) + dy * math.sin(yaw)
    left = -dx * math.sin(yaw) + dy * math.cos(yaw)
    theta = np.arctan2(left, forward)
    with np.errstate(invalid="ignore", divide="ignore"):
        tan_theta = np.where(forward > 0, left / forward, 0.0)
    bins = np.clip(np.floor(0.5 * width - f * tan_theta), 0, width - 1).astype(int)
    dist2 = dx * dx + dy * dy
    visible = (np.abs(theta) <= 0.5 * hfov) & (dist2 <= range_limit**2) & (dist2 <= ranges[bins] ** 2)
    return visible, theta


def _wedge(grid, depth, pose, hfov, range_limit, visibility: str = "rays", **options):
    if visibility == "sector":
        return visible_sector(grid, depth, pose, hfov, range_limit, **options)
    return visible_wedge(grid, depth, pose, hfov, range_limit, **options)


def explored_update(
    mask: np.ndarray,
    grid: GridLike,
    depth: np.ndarray,
    pose: np.ndarray | tuple[float, ...],
    hfov: float,
    explore_range: float = 3.0,
    **wedge_options: float,
) -> np.ndarray:
    """M_exp after one frame: the old mask OR the visible wedge up to explore_range (uint8)."""
    visible, _ = _wedge(grid, depth, pose, hfov, explore_range, **wedge_options)
    return (mask.astype(bool) | visible).astype(np.uint8)


def instantaneous_confidence(theta_rel: np.ndarray, hfov: float) -> np.ndarray:
    """eq. (7): cos^2((theta_rel / (hfov / 2)) * pi / 2) inside the FOV, 0 outside."""
    half = 0.5 * hfov
    return np.where(np.abs(theta_rel) <= half, np.cos(theta_rel / half * 0.5 * np.pi) ** 2, 0.0)


def vlm_update(
    confidence: np.ndarray,
    value: np.ndarray,
    grid: GridLike,
    pose: np.ndarray | tuple[float, ...],
    depth: np.ndarray,
    v_obs: float,
    hfov: float,
    max_range: float,
    **wedge_options: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A VLFM-style full-map VLM-SM update (eqs. 7-9); returns the new (C, V) as float32.

    Only visible cells change, and a cell with C + c == 0 keeps its state.
    """
    visible, theta = _wedge(grid, depth, pose, hfov, max_range, **wedge_options)
    c = np.where(visible, instantaneous_confidence(theta, hfov), 0.0)
    old_c = confidence.astype(np.float64)
    old_v = value.astype(np.float64)
    weight = old_c + c
    update = visible & (weight != 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        new_c = (old_c**2 + c**2) / weight  # eq. (8)
        new_v = (old_c * old_v + c * v_obs) / weight  # eq. (9)
    return (
        np.where(update, new_c, old_c).astype(np.float32),
        np.where(update, new_v, old_v).astype(np.float32),
    )


def igm_mass(
    grid: GridLike, mu: np.ndarray, sigma: np.ndarray, phi: np.ndarray, truncation_sigmas: float = 4.0
) -> np.ndarray:
    """eq. (3) at the cell centres times the cell area, each component truncated at truncation_sigmas
    Mahalanobis radii, renormalised to sum 1 over the grid (H, W) float64."""
    xs, ys = cell_centres(grid)
    density = np.zeros((grid.height, grid.width))
    for mean, cov, weight in zip(np.asarray(mu), np.asarray(sigma), np.asarray(phi), strict=True):
        det = cov[0, 0] * cov[1, 1] - cov[0, 1] * cov[1, 0]
        off = 0.5 * (cov[0, 1] + cov[1, 0])
        ia, ib, ic = cov[1, 1] / det, -off / det, cov[0, 0] / det
        dx, dy = xs - mean[0], ys - mean[1]
        q = ia * dx * dx + 2.0 * ib * dx * dy + ic * dy * dy  # squared Mahalanobis distance
        scale = weight / (2.0 * np.pi * np.sqrt(det)) * grid.resolution**2  # eq. (5) x cell area
        density += np.where(q <= truncation_sigmas**2, scale * np.exp(-0.5 * q), 0.0)
    return density / density.sum()


def entropy_field(mass: np.ndarray) -> np.ndarray:
    """The eq. (11) summand -P log2 P, 0 where P = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(mass > 0, -mass * np.log2(mass), 0.0)


def disc_members(grid: GridLike, x: float, y: float, radius: float) -> np.ndarray:
    """(H, W) bool: cells whose centre lies within radius of (x, y)."""
    xs, ys = cell_centres(grid)
    return (xs - x) ** 2 + (ys - y) ** 2 <= radius**2


def gain_queries(
    grid: GridLike,
    entropy: np.ndarray,
    explored: np.ndarray,
    value: np.ndarray,
    points: np.ndarray,
    radius: float,
) -> tuple[np.ndarray, np.ndarray]:
    """E (eq. 11) and S (eq. 12) for each (x, y): sums over the disc of 1[x not in M_exp] h(x) and V(x)."""
    unexplored = explored == 0
    gains_e = np.empty(len(points))
    gains_s = np.empty(len(points))
    for i, (x, y) in enumerate(np.asarray(points, dtype=np.float64)):
        cells = disc_members(grid, x, y, radius) & unexplored
        gains_e[i] = entropy[cells].sum()
        gains_s[i] = value.astype(np.float64)[cells].sum()
    return gains_e, gains_s


def windowed_unexplored_mass(mass: np.ndarray, explored: np.ndarray, smoothing_cells: int = 1) -> np.ndarray:
    """Unexplored mass summed over each cell's (2s+1)^2 window, clipped at the border."""
    s = smoothing_cells
    unexplored_mass = np.where(explored == 0, mass, 0.0)
    padded = np.pad(unexplored_mass, s)
    window = np.zeros_like(unexplored_mass)
    for dr in range(2 * s + 1):
        for dc in range(2 * s + 1):
            window += padded[dr : dr + mass.shape[0], dc : dc + mass.shape[1]]
    return window


def best_unexplored_mode(
    grid: GridLike, mass: np.ndarray, explored: np.ndarray, smoothing_cells: int = 1
) -> tuple[float, float] | None:
    """Centre of the unexplored cell with the largest windowed unexplored mass; None when that is 0."""
    window = np.where(explored == 0, windowed_unexplored_mass(mass, explored, smoothing_cells), 0.0)
    if not window.max() > 0:
        return None
    row, col = np.unravel_index(int(np.argmax(window)), window.shape)
    return (grid.origin_x + (col + 0.5) * grid.resolution, grid.origin_y + (row + 0.5) * grid.resolution)


def ray_cast_boxes(
    pose: np.ndarray | tuple[float, ...],
    width: int,
    height: int,
    hfov: float,
    room: tuple[float, float, float, float, float],
    boxes: np.ndarray,
    min_depth: float = 0.5,
    max_depth: float = 5.0,
) -> np.ndarray:
    """Synthetic z-buffer depth (H, W) float32 of a box room, for tests and benchmarks.

    ``room`` = (x_min, y_min, x_max, y_max, ceiling_z): the camera sits inside it (floor z = 0).
    ``boxes``: (B, 6) solid axis-aligned boxes (x_min, y_min, z_min, x_max, y_max, z_max). Rays have a unit
    component along the optical axis, so the ray parameter of the first hit is the z-buffer depth. Depths
    outside [min_depth, max_depth] are NaN, as the simulator reports them.
    """
    origin = np.array(_pose5(pose)[:3])
    rays = back_project(np.ones((height, width), np.float32), pose, hfov) - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / rays
        lower = np.array(room[:2] + (0.0,))
        upper = np.array(room[2:4] + (room[4],))
        exits = np.where(rays > 0, (upper - origin) * inv, (lower - origin) * inv)
        depth = np.nanmin(np.where(np.isfinite(exits) & (exits > 0), exits, np.inf), axis=-1)
        for box in np.asarray(boxes, dtype=np.float64).reshape(-1, 6):
            t1, t2 = (box[:3] - origin) * inv, (box[3:] - origin) * inv
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (near <= far) & (near > 0)
            depth = np.where(hit & (near < depth), near, depth)
    depth = np.where((depth >= min_depth) & (depth <= max_depth), depth, np.nan)
    return depth.astype(np.float32)
