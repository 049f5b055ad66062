"""Agent actions <-> ROS motion commands (the node <-> bridge control contract).

The agent emits one ``Action(forward, turn)`` per processed frame: turn (radians) then drive (metres).
The node publishes it as a ``geometry_msgs/Twist`` held for one control period dt: linear.x = forward/dt,
angular.z = turn/dt, clipped to the configured limits; STOP is a zero Twist. The sim bridge inverts this
with the same dt (forward = linear.x * dt, turn = angular.z * dt) into one ``env.step``.

For a robot with its own navigation stack the node can instead publish a sub-goal pose
(``geometry_msgs/PoseStamped``): the planner's sub-goal v* while exploring, a point short of a detected
object while approaching it, and the pose the action leads to otherwise (turning in place, the look-around).
"""

from __future__ import annotations

import math

import numpy as np

from igv.core.motion import Action

# The IGV-RRT modes whose decision has a tree sub-goal (``igv._core.planning.mode_name``).
PLANNER_MODES = ("local", "global_fallback", "escape")


def twist_from_action(
    action: Action, dt: float, max_linear: float, max_angular: float
) -> tuple[float, float]:
    """(linear.x m/s, angular.z rad/s) for an action held for dt, clipped to the limits; STOP -> (0, 0)."""
    if not dt > 0:
        raise ValueError(f"control period dt must be > 0 s, got {dt}")
    if action.stop:
        return 0.0, 0.0
    if not (math.isfinite(action.forward) and math.isfinite(action.turn)):
        raise ValueError(f"action must be finite, got forward={action.forward}, turn={action.turn}")
    linear = float(np.clip(action.forward / dt, -max_linear, max_linear))
    angular = float(np.clip(action.turn / dt, -max_angular, max_angular))
    return linear, angular


def action_from_twist(linear_x: float, angular_z: float, dt: float) -> Action:
    """The action a Twist held for dt performs (the sim bridge's side of the contract)."""
    if not dt > 0:
        raise ValueError(f"control period dt must be > 0 s, got {dt}")
    if not (math.isfinite(linear_x) and math.isfinite(angular_z)):
        raise ValueError(f"twist must be finite, got linear.x={linear_x}, angular.z={angular_z}")
    return Action(forward=float(linear_x) * dt, turn=float(angular_z) * dt)


def action_end_pose(pose: np.ndarray, action: Action) -> np.ndarray:
    """Where an action takes the robot (turn first, then forward), ignoring collisions."""
    yaw = math.atan2(math.sin(pose[2] + action.turn), math.cos(pose[2] + action.turn))
    forward = 0.0 if action.stop else action.forward
    return np.array([pose[0] + forward * math.cos(yaw), pose[1] + forward * math.sin(yaw), yaw])


def subgoal_pose(agent, pose: np.ndarray, action: Action, mode: str) -> np.ndarray:
    """The (x, y, yaw) sub-goal to hand a navigation stack for this decision.

    Exploring (a planner mode): the planner's sub-goal v* (eq. 10's argmax) from this cycle. Approaching a
    detected goal: the point ``approach_radius`` short of it on the line from the robot, facing it. Other
    decisions (the initial look-around, STOP): the pose the action leads to."""
    pose = np.asarray(pose, dtype=np.float64)
    if mode == "goal" and agent.goals.goal is not None and not action.stop:
        goal = agent.goals.goal.position
        offset = goal - pose[:2]
        distance = float(np.linalg.norm(offset))
        yaw = math.atan2(offset[1], offset[0]) if distance > 1e-9 else float(pose[2])
        travel = max(0.0, distance - agent.config.approach_radius)
        return np.array([pose[0] + travel * math.cos(yaw), pose[1] + travel * math.sin(yaw), yaw])
    plan = getattr(agent.policy, "last_plan", None)
    if mode in PLANNER_MODES and plan is not None and len(np.asarray(plan.path)) > 0:
        return np.asarray(plan.sub_goal, dtype=np.float64)
    return action_end_pose(pose, action)
