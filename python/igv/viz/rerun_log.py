"""Rerun logs of a search (``igv search --rerun``), a bag replay (``igv replay --rerun``) or the ROS node.

A :class:`RerunLogger` writes one ``.rrd`` file with a ``step`` timeline (and a ``stamp`` timeline when
the frames carry ROS stamps), for people who would rather scrub a timeline than read numbers. Entities:

- ``camera/rgb`` (Image), ``camera/depth`` (DepthImage, metres), ``camera/rgb/detections`` (Boxes2D);
- ``map/occupancy`` and ``map/explored`` (SegmentationImage: unknown / free / occupied, explored),
  ``map/vlm`` (V_t, eqs. 7-9) and ``map/igm`` (P(x|o_t), eq. 3) as colour-mapped DepthImages, quantised to
  0..255 relative to the layer's maximum at that step;
- ``map/trajectory``, ``map/tree``, ``map/path``, ``map/graph/edges`` (LineStrips2D), ``map/graph/vertices``,
  ``map/detections``, ``map/goal`` (Points2D), ``map/robot`` (Arrows2D: position and heading);
- ``status`` (TextLog: searching / approaching / found and the planner mode), ``metrics/v_obs`` (Scalars,
  the per-frame VLM score of eq. 6).

Everything under ``map/`` is in map pixel coordinates, the layers flipped so that +y (north) is up:
u = (x - origin_x) / resolution, v = height - (y - origin_y) / resolution. One 2D view then overlays the
layers, the tree and the trajectory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from igv.core.observation import Observation

OCCUPANCY_CLASSES = (
    (0, "unknown", (128, 128, 128)),
    (1, "free", (235, 235, 235)),
    (2, "occupied", (25, 25, 25)),
)
EXPLORED_CLASSES = ((0, "not explored", (0, 0, 0, 0)), (1, "explored", (60, 120, 230, 110)))


def _quantise(layer: np.ndarray) -> np.ndarray:
    """0..255 relative to the layer's maximum (an all-zero layer stays zero); flipped north-up."""
    values = np.nan_to_num(np.asarray(layer, dtype=np.float64), nan=0.0)
    peak = float(values.max()) if values.size else 0.0
    scaled = values / peak * 255.0 if peak > 0 else np.zeros_like(values)
    return np.ascontiguousarray(np.clip(np.rint(scaled), 0, 255).astype(np.uint8)[::-1])


class RerunLogger:
    """Writes a rerun recording to ``path`` (``.rrd``); one ``log_*`` call set per step.

    map_every: log the (large) map layers every this many steps (the camera, poses, tree and detections
    are logged every step). Use as a context manager or call :meth:`close`."""

    def __init__(self, path: Path, application_id: str = "igv", map_every: int = 1) -> None:
        import rerun as rr

        if map_every < 1:
            raise ValueError(f"map_every must be >= 1, got {map_every}")
        self.rr = rr
        self.path = Path(path)
        if self.path.suffix != ".rrd":
            raise ValueError(f"rerun recording path must end in .rrd, got {self.path}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.map_every = int(map_every)
        self.rec = rr.RecordingStream(application_id)
        self.rec.save(str(self.path))
        self.steps_logged = 0
        self._log_static()

    # --- lifecycle --------------------------------------------------------------------------------------
    def _log_static(self) -> None:
        rr = self.rr
        occupancy = [
            rr.AnnotationInfo(id=i, label=label, color=color) for i, label, color in OCCUPANCY_CLASSES
        ]
        explored = [rr.AnnotationInfo(id=i, label=label, color=color) for i, label, color in EXPLORED_CLASSES]
        self.rec.log("map/occupancy", rr.AnnotationContext(occupancy), static=True)
        self.rec.log("map/explored", rr.AnnotationContext(explored), static=True)

    def close(self) -> None:
        """Flushes and closes the file (the recording is complete on disk after this)."""
        self.rec.flush()
        self.rec.disconnect()

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- per step ------------------------------------------------------------------------------------------
    def set_step(self, step: int, stamp_ns: int | None = None) -> None:
        """Moves the ``step`` timeline (and ``stamp``, when the frame has a ROS stamp) to this frame."""
        self.rec.set_time("step", sequence=int(step))
        if stamp_ns is not None:
            self.rec.set_time("stamp", timestamp=np.datetime64(int(stamp_ns), "ns"))
        self.steps_logged += 1

    def log_step(self, step: int, obs: Observation, agent, action=None) -> None:
        """Everything about one step of an :class:`~igv.planning.agent.IGVAgent` (after ``act(obs)``)."""
        self.set_step(step)
        maps = agent.maps
        self.log_camera(obs)
        if step % self.map_every == 0 or (action is not None and action.stop):
            self.log_maps(maps)
        self.log_trajectory(maps.grid, np.asarray(agent.trace.positions), obs.pose)
        mode = agent.trace.modes[-1] if agent.trace.modes else "idle"
        policy = getattr(agent, "policy", None)
        planner = getattr(policy, "planner", None)
        plan = getattr(policy, "last_plan", None)
        if planner is not None and plan is not None and mode not in ("spin", "goal"):
            self.log_planner(maps.grid, planner, plan)
        self.log_detections(maps.grid, agent.last_detections)
        goal = agent.goals.goal.position if agent.goals.goal is not None else None
        self.log_goal(maps.grid, goal)
        if action is not None and action.stop:
            status = "found"
        else:
            status = "approaching" if mode == "goal" else "searching"
        self.log_status(f"{status} ({mode})")
        if agent.trace.v_obs:
            self.log_scalar("metrics/v_obs", agent.trace.v_obs[-1])

    def log_camera(self, obs: Observation) -> None:
        rr = self.rr
        self.rec.log("camera/rgb", rr.Image(obs.rgb))
        depth = np.nan_to_num(np.asarray(obs.depth, dtype=np.float32), nan=0.0)  # 0 = no return
        self.rec.log("camera/depth", rr.DepthImage(depth, meter=1.0, colormap="turbo"))

    def log_maps(self, maps) -> None:
        """Occupancy, M_exp, VLM-SM value and IGM mass of a :class:`~igv.planning.agent.MapState`."""
        rr = self.rr
        occupancy = (np.asarray(maps.projection, dtype=np.int16) + 1).astype(np.uint8)[::-1]
        self.rec.log("map/occupancy", rr.SegmentationImage(np.ascontiguousarray(occupancy), draw_order=-3))
        explored = np.asarray(maps.explored.mask(), dtype=np.uint8)[::-1]
        self.rec.log("map/explored", rr.SegmentationImage(np.ascontiguousarray(explored), draw_order=-2))
        self.rec.log("map/vlm", rr.DepthImage(_quantise(maps.vlm.value()), meter=1.0, colormap="viridis"))
        self.rec.log("map/igm", rr.DepthImage(_quantise(maps.igm.mass()), meter=1.0, colormap="magma"))

    def log_trajectory(self, grid, positions: np.ndarray, pose: np.ndarray) -> None:
        rr = self.rr
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        if len(positions) >= 2:
            self.rec.log(
                "map/trajectory", rr.LineStrips2D([to_pixels(grid, positions)], colors=[(230, 40, 40)])
            )
        heading = np.array([[np.cos(pose[2]), -np.sin(pose[2])]]) * (0.4 / grid.resolution)  # v points down
        self.rec.log(
            "map/robot",
            rr.Arrows2D(
                origins=to_pixels(grid, np.asarray(pose[:2])[None, :]), vectors=heading, colors=[(0, 170, 0)]
            ),
        )

    def log_planner(self, grid, planner, plan) -> None:
        """The IGV-RRT tree, the chosen path and the global graph after one planning cycle."""
        rr = self.rr
        tree = planner.tree()
        nodes, parents = np.asarray(tree["pose"])[:, :2], np.asarray(tree["parent"])
        child = np.flatnonzero(parents >= 0)
        edges = np.stack([nodes[child], nodes[parents[child]]], axis=1) if len(child) else np.zeros((0, 2, 2))
        self.rec.log("map/tree", rr.LineStrips2D(_strips(grid, edges), colors=[(0, 190, 210)], radii=0.3))
        path = np.asarray(plan.path).reshape(-1, 2)
        strips = [to_pixels(grid, path)] if len(path) >= 2 else []
        self.rec.log("map/path", rr.LineStrips2D(strips, colors=[(255, 140, 0)], radii=1.0))
        graph = planner.graph()
        vertices = np.asarray(graph["vertices"]).reshape(-1, 2)
        graph_edges = np.asarray(graph["edges"]).reshape(-1, 2)
        self.rec.log(
            "map/graph/edges", rr.LineStrips2D(_strips(grid, vertices[graph_edges]), colors=[(40, 80, 200)])
        )
        self.rec.log(
            "map/graph/vertices", rr.Points2D(to_pixels(grid, vertices), colors=[(40, 80, 200)], radii=1.5)
        )

    def log_detections(self, grid, detections: list) -> None:
        """Boxes on the colour image and the detections' 3D centroids on the map (empty clears them)."""
        rr = self.rr
        boxes = np.array([d.box for d in detections], dtype=np.float64).reshape(-1, 4)
        labels = [f"{d.category} {d.score:.2f}{'' if d.trustworthy else ' (untrusted)'}" for d in detections]
        self.rec.log(
            "camera/rgb/detections", rr.Boxes2D(array=boxes, array_format=rr.Box2DFormat.XYXY, labels=labels)
        )
        centres = np.array([d.centroid[:2] for d in detections if d.centroid is not None]).reshape(-1, 2)
        self.rec.log(
            "map/detections", rr.Points2D(to_pixels(grid, centres), colors=[(255, 215, 0)], radii=3.0)
        )

    def log_goal(self, grid, goal: np.ndarray | None) -> None:
        points = np.zeros((0, 2)) if goal is None else to_pixels(grid, np.asarray(goal)[None, :2])
        self.rec.log("map/goal", self.rr.Points2D(points, colors=[(255, 0, 255)], radii=4.0))

    def log_status(self, text: str) -> None:
        self.rec.log("status", self.rr.TextLog(text))

    def log_scalar(self, entity: str, value: float) -> None:
        self.rec.log(entity, self.rr.Scalars(float(value)))


def to_pixels(grid, xy: np.ndarray) -> np.ndarray:
    """World (x, y) -> map pixel (u, v) of the north-up layer images (see the module docstring)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    u = (xy[:, 0] - grid.origin_x) / grid.resolution
    v = grid.height - (xy[:, 1] - grid.origin_y) / grid.resolution
    return np.column_stack([u, v])


def _strips(grid, segments: np.ndarray) -> np.ndarray:
    """(S, 2, 2) world segments -> (S, 2, 2) pixel strips (one array: rerun's fast path for many strips)."""
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    return to_pixels(grid, segments.reshape(-1, 2)).reshape(-1, 2, 2)
