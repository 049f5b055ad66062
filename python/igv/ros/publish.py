"""What the node shows: map layers as ``nav_msgs/OccupancyGrid``, the planner as a ``MarkerArray``.

The layer and marker *contents* are computed here in numpy from the agent (testable without ROS);
``fill_*`` copy them into message objects of any ROS 1 class the caller passes (rospy's), so this module
never imports rospy.

OccupancyGrid encoding (0..100, -1 unknown), on the agent's grid (``Grid2D``: cell (row, col), row = y,
origin at the lower-left corner, which is exactly the OccupancyGrid's row-major layout from info.origin):

* occupancy: the projected octree, free 0 / occupied 100 / unknown -1;
* explored: M_exp, 0 / 100;
* igm: the IGM's probability mass per cell scaled by its maximum (eq. 3), 0..100;
* vlm: V_t of the VLM-SM (eqs. 7-9) scaled by its largest magnitude over cells with confidence, -1 where
  the camera has never looked (C_t = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from igv.ros.convert import quaternion_from_yaw

LAYERS = ("occupancy", "explored", "igm", "vlm")


def _scaled(values: np.ndarray, known: np.ndarray | None = None) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    out = np.full(values.shape, -1, dtype=np.int8)
    known = np.ones(values.shape, dtype=bool) if known is None else known
    known = known & np.isfinite(values)
    if known.any():
        peak = float(np.max(np.abs(values[known])))
        scaled = np.clip(values / peak, 0.0, 1.0) * 100.0 if peak > 0 else np.zeros_like(values)
        out[known] = np.rint(scaled[known]).astype(np.int8)
    return out


def layer_values(maps, layer: str) -> np.ndarray:
    """(H, W) int8 OccupancyGrid values of one map layer of a :class:`igv.planning.agent.MapState`."""
    if layer == "occupancy":
        projection = np.asarray(maps.projection)
        out = np.full(projection.shape, -1, dtype=np.int8)
        out[projection == 0] = 0
        out[projection > 0] = 100
        return out
    if layer == "explored":
        return (np.asarray(maps.explored.mask()) > 0).astype(np.int8) * np.int8(100)
    if layer == "igm":
        return _scaled(np.asarray(maps.igm.mass()))
    if layer == "vlm":
        return _scaled(np.asarray(maps.vlm.value()), np.asarray(maps.vlm.confidence()) > 0)
    raise ValueError(f"unknown map layer {layer!r}; expected one of {LAYERS}")


def fill_occupancy_grid(msg, grid, values: np.ndarray, frame_id: str, stamp) -> Any:
    """Fills a ``nav_msgs/OccupancyGrid`` with (H, W) int8 ``values`` on ``grid``."""
    if values.shape != tuple(grid.shape):
        raise ValueError(f"layer values must be {tuple(grid.shape)} like the grid, got {values.shape}")
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.info.map_load_time = stamp
    msg.info.resolution = float(grid.resolution)
    msg.info.width = int(grid.width)
    msg.info.height = int(grid.height)
    msg.info.origin.position.x = float(grid.origin_x)
    msg.info.origin.position.y = float(grid.origin_y)
    msg.info.origin.orientation.w = 1.0
    msg.data = np.ascontiguousarray(values, dtype=np.int8).reshape(-1).tolist()
    return msg


# --- markers ---------------------------------------------------------------------------------------------
@dataclass
class MarkerSpec:
    """One visualization_msgs/Marker: ``kind`` is LINE_LIST, LINE_STRIP, SPHERE_LIST or CUBE_LIST."""

    namespace: str
    kind: str
    points: np.ndarray  # (N, 3) world
    colour: tuple[float, float, float, float]
    scale: float


MARKER_NAMESPACES = ("tree", "path", "graph_edges", "graph_vertices", "detections", "goal")
_Z = 0.05  # draw slightly above the floor


def _lift(xy: np.ndarray, z: float = _Z) -> np.ndarray:
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([xy, np.full(len(xy), z)])


def marker_specs(agent, detections=()) -> list[MarkerSpec]:
    """The tree, the planned path, the global graph, this frame's detections and the goal of an agent.

    Reads what the IGV-RRT policy exposes (``policy.planner.tree()/graph()``, ``policy.last_plan``);
    a baseline policy without a planner contributes empty tree/graph markers. Every namespace is always
    present (possibly with no points) so that a viewer clears what disappeared."""
    planner = getattr(agent.policy, "planner", None)
    tree_points = np.zeros((0, 3))
    graph_edges = np.zeros((0, 3))
    graph_vertices = np.zeros((0, 3))
    if planner is not None:
        tree = planner.tree()
        pose, parent = np.asarray(tree["pose"]), np.asarray(tree["parent"])
        child = np.flatnonzero(parent >= 0)
        if len(child):
            segments = np.stack([pose[parent[child], :2], pose[child, :2]], axis=1)  # (E, 2, 2)
            tree_points = _lift(segments.reshape(-1, 2))
        graph = planner.graph()
        vertices, edges = (
            np.asarray(graph["vertices"]).reshape(-1, 2),
            np.asarray(graph["edges"]).reshape(-1, 2),
        )
        graph_vertices = _lift(vertices, 0.08)
        if len(edges):
            graph_edges = _lift(vertices[edges.reshape(-1)], 0.08)
    plan = getattr(agent.policy, "last_plan", None)
    path = (
        _lift(np.asarray(plan.path)) if plan is not None and len(np.asarray(plan.path)) else np.zeros((0, 3))
    )
    centres = [d.centroid for d in detections if d.centroid is not None]
    detection_points = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    goal = agent.goals.goal
    goal_points = _lift(goal.position, 0.1) if goal is not None else np.zeros((0, 3))
    return [
        MarkerSpec("tree", "LINE_LIST", tree_points, (0.2, 0.6, 1.0, 0.6), 0.01),
        MarkerSpec("path", "LINE_STRIP", path, (1.0, 0.5, 0.0, 1.0), 0.04),
        MarkerSpec("graph_edges", "LINE_LIST", graph_edges, (0.6, 0.2, 0.8, 0.7), 0.02),
        MarkerSpec("graph_vertices", "SPHERE_LIST", graph_vertices, (0.6, 0.2, 0.8, 1.0), 0.08),
        MarkerSpec("detections", "SPHERE_LIST", detection_points, (1.0, 0.1, 0.1, 1.0), 0.15),
        MarkerSpec("goal", "CUBE_LIST", goal_points, (0.1, 0.9, 0.1, 1.0), 0.25),
    ]


def fill_marker_array(array_msg, marker_cls, point_cls, colour_cls, specs, frame_id: str, stamp) -> Any:
    """Fills a ``visualization_msgs/MarkerArray`` from :func:`marker_specs` (one marker per namespace,
    id 0; an empty namespace is sent as DELETE so stale drawings vanish)."""
    markers = []
    for spec in specs:
        m = marker_cls()
        m.header.frame_id = frame_id
        m.header.stamp = stamp
        m.ns = spec.namespace
        m.id = 0
        m.type = getattr(marker_cls, spec.kind)
        m.action = marker_cls.ADD if len(spec.points) else marker_cls.DELETE
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = spec.scale
        m.color = colour_cls(*spec.colour)
        m.points = [point_cls(float(x), float(y), float(z)) for x, y, z in spec.points]
        markers.append(m)
    array_msg.markers = markers
    return array_msg


def fill_pose_stamped(msg, pose: np.ndarray, frame_id: str, stamp) -> Any:
    """Fills a ``geometry_msgs/PoseStamped`` with a floor pose (x, y, yaw)."""
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(pose[0]), float(pose[1]), 0.0
    qx, qy, qz, qw = quaternion_from_yaw(float(pose[2]))
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = qx, qy, qz, qw
    return msg
