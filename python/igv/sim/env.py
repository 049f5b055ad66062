"""The ObjectNav environment: a unicycle robot with an RGB-D + semantic camera in the world at time t.

Each step the robot first turns by ``turn`` (clipped to +-30 deg), then drives ``forward`` metres
(clipped to [0, 0.25]) along its new heading. Motion is checked against the ground-truth navigable grid
(robot disc of radius 0.18 m) in sub-steps of half a cell; a collision stops the robot at the last free
sub-step. The episode ends at STOP or after ``max_steps`` (500) steps; ``info["metrics"]`` then holds
success, SPL, SoftSPL, distance to goal, path length and the failure cause (``metrics.py``).
The prior snapshot world_T is kept for the planner's memory; the camera sees world_t.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from igv.core.motion import MAX_FORWARD, MAX_STEPS, MAX_TURN, Action
from igv.core.observation import CameraConfig
from igv.sim.camera import Camera, default_palette
from igv.sim.episodes import Episode, validate_episode
from igv.sim.metrics import (
    EpisodeMetrics,
    failure_cause,
    goal_distance_field,
    soft_spl,
    spl,
    success_mask,
)
from igv.sim.observation import SimObservation
from igv.sim.world import World


class ObjectNavEnv:
    """One episode of object search; build with ``make_env``."""

    def __init__(
        self,
        world_T: World,
        world_t: World,
        episode: Episode,
        camera: CameraConfig | None = None,
        max_steps: int = MAX_STEPS,
    ) -> None:
        self.world_T = world_T
        self.world_t = world_t
        self.episode = episode
        self.camera_config = camera or CameraConfig()
        self.max_steps = max_steps
        self.shortest_path = validate_episode(world_T, world_t, episode, self.camera_config)
        self.camera = Camera(world_t.box_world, self.camera_config)
        self.palette = default_palette(len(world_t.categories))
        self._goal_field = goal_distance_field(
            world_t, episode.object_category, self.camera_config.mount_height
        )
        self._targets = world_t.instances_of(episode.object_category)
        self._sub_step = 0.5 * world_t.grid.resolution
        self.pose = np.zeros(3)
        self.steps = 0
        self.path_length = 0.0
        self.done = True
        self.positions: list[np.ndarray] = []

    # --- episode -----------------------------------------------------------------------------------
    def reset(self) -> SimObservation:
        x, y = self.episode.start_position[:2]
        self.pose = np.array([x, y, self.episode.start_yaw], dtype=np.float64)
        self.steps = 0
        self.path_length = 0.0
        self.done = False
        self.positions = [self.pose[:2].copy()]
        return self.observe()

    def step(
        self, action: Action | str | tuple | list | np.ndarray
    ) -> tuple[SimObservation, bool, dict[str, Any]]:
        if self.done:
            raise RuntimeError("step() after the episode ended: call reset()")
        act = Action.parse(action)
        info: dict[str, Any] = {"collided": False}
        if act.stop:
            self.done = True
        else:
            if not (math.isfinite(act.forward) and math.isfinite(act.turn)):
                raise ValueError(f"action values must be finite, got forward={act.forward}, turn={act.turn}")
            turn = float(np.clip(act.turn, -MAX_TURN, MAX_TURN))
            forward = float(np.clip(act.forward, 0.0, MAX_FORWARD))
            info["clipped"] = turn != act.turn or forward != act.forward
            yaw = math.atan2(math.sin(self.pose[2] + turn), math.cos(self.pose[2] + turn))
            travelled, collided = self._drive(forward, yaw)
            self.pose[2] = yaw
            self.path_length += travelled
            info["collided"] = collided
        self.steps += 1
        self.positions.append(self.pose[:2].copy())
        if self.steps >= self.max_steps:
            self.done = True
        obs = self.observe()
        if self.done:
            info["metrics"] = self.metrics(stopped=act.stop).to_dict()
        return obs, self.done, info

    def _drive(self, forward: float, yaw: float) -> tuple[float, bool]:
        """Advance along yaw in half-cell sub-steps until blocked; returns (distance, collided)."""
        if forward <= 0.0:
            return 0.0, False
        direction = np.array([math.cos(yaw), math.sin(yaw)])
        n = max(1, math.ceil(forward / self._sub_step))
        start = self.pose[:2].copy()
        reached = 0.0
        for k in range(1, n + 1):
            d = forward * k / n
            p = start + d * direction
            if not self.world_t.is_navigable(p):
                self.pose[:2] = start + reached * direction
                return reached, True
            reached = d
        self.pose[:2] = start + reached * direction
        return reached, False

    # --- sensing and scoring -------------------------------------------------------------------------
    def camera_pose(self) -> np.ndarray:
        return self.camera.pose_from_robot(float(self.pose[0]), float(self.pose[1]), float(self.pose[2]))

    def observe(self) -> SimObservation:
        cam = self.camera_pose()
        frame = self.camera.render(cam)
        rgb = self.camera.render_rgb(frame["category"], frame["depth"], self.palette)
        return SimObservation(
            rgb=rgb,
            depth=frame["depth"],
            instance=frame["instance"],
            category=frame["category"],
            pose=self.pose.copy(),
            camera=cam,
            step=self.steps,
        )

    def is_success_pose(self) -> bool:
        return bool(
            success_mask(self.world_t, self._targets, self.pose[None, :2], self.camera_config.mount_height)[0]
        )

    def distance_to_goal(self) -> float:
        row, col = self.world_t.world_to_cells(self.pose[:2])[0]
        return float(self._goal_field[row, col])

    def metrics(self, stopped: bool) -> EpisodeMetrics:
        success = stopped and self.is_success_pose()
        final = 0.0 if success else self.distance_to_goal()
        return EpisodeMetrics(
            success=success,
            spl=spl(success, self.shortest_path, self.path_length),
            soft_spl=soft_spl(self.shortest_path, final, self.path_length),
            distance_to_goal=final,
            path_length=self.path_length,
            shortest_path=self.shortest_path,
            steps=self.steps,
            failure_cause=failure_cause(success, stopped, np.array(self.positions)),
        )


def make_env(
    world_T: World,
    world_t: World,
    episode: Episode,
    camera: CameraConfig | None = None,
    max_steps: int = MAX_STEPS,
) -> ObjectNavEnv:
    """An environment for one episode (raises EpisodeError when the episode cannot run in world_t)."""
    return ObjectNavEnv(world_T, world_t, episode, camera, max_steps)
