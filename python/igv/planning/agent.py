"""The closed search loop of IGV-RRT (paper Sec. II-C): map, perceive, plan, act, stop at the target.

Per step, :class:`IGVAgent`
1. fuses the depth frame into the occupancy octree, the explored mask M_exp and the VLM score map
   (eqs. 7-9, with v_obs from the multi-prompt VLM score, eq. 6), and refreshes the IGM's E/S sums;
2. runs the target detector; a detection becomes a goal (:class:`GoalTracker`);
3. without a goal, runs one IGV-RRT planning cycle (eqs. 10-13) and follows the executed prefix;
   with a goal, descends a geodesic field to a cell within the approach radius, turns to face the
   object, re-verifies it at close range and STOPs; a goal that does not hold up is blacklisted;
4. records prior-predicted locations that were explored without seeing the target (absences: the
   IGM gating of eq. 10 then spends their prior mass);
5. with a survey (``igv.planning.survey``, on when the run updates its prior), every k-th frame also
   detects the prior's other anchor categories, as evidence for the update only.

The agent sees only the prior (an IGM built from the scene graph of time T), its own observations
and the perception backends; the simulator's ground truth at time t is for the evaluator only.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from igv.core.motion import MAX_FORWARD, MAX_TURN, STOP, Action
from igv.core.observation import CameraConfig, Observation
from igv.mapping.geodesic import geodesic_distance
from igv.mapping.state import MapConfig, MapState
from igv.planning.control import steer_towards, wrap_angle
from igv.planning.policy import IgvRrtPolicy


class AgentConfig(BaseModel):
    """The search loop's decisions (spin, goals, verification, absences); part of the run config
    (``agent:``). The map layers' settings are :class:`igv.mapping.state.MapConfig`, the planner's
    :class:`igv.planning.planner_config.PlannerConfig`."""

    model_config = ConfigDict(extra="forbid")

    query_radius: float = Field(1.0, gt=0, description="radius of the disc Omega(v) of eqs. 11-12")
    initial_spin_steps: int = Field(12, ge=0, description="30-degree turns before planning (a 360 look)")
    approach_radius: float = Field(0.8, gt=0, description="stop this close to the detected object centre")
    stop_radius: float | None = Field(
        0.95,
        gt=0,
        description="STOP as soon as the goal is seen and confirmed (verify_score) this close to its centre, "
        "facing it, instead of closing in to approach_radius first (None, or less: approach_radius). "
        "Closing in can lose an object on furniture behind the furniture's edge; keep it within the task's "
        "success distance (1.0 m). 0.95 lost no success on the train, Gibson and large-house dev sets "
        "(docs/results.md, 'The stop radius at today's defaults')",
    )
    verify_frames: int = Field(3, ge=1, description="frames facing a goal without seeing it -> blacklist")
    goal_match_radius: float = Field(0.6, gt=0, description="a detection within this of the goal confirms it")
    blacklist_radius: float = Field(0.6, gt=0)
    min_detection_score: float = Field(0.3, ge=0, le=1)
    verify_score: float = Field(
        0.6, ge=0, le=1, description="re-verification at close range needs a detection this confident"
    )
    absence_radius: float = Field(1.0, gt=0)
    lookahead: float = Field(0.35, gt=0)
    approach_replan_steps: int = Field(4, ge=1)
    goal_patience_steps: int = Field(40, ge=1, description="steps without getting 0.1 m closer -> reject")
    defer_unreachable_goals: bool = Field(
        True,
        description="a goal the map knows no path to yet is dropped without blacklisting (a missing path "
        "is not evidence against the detection; the next detection re-creates it). False: such a goal is "
        "blacklisted like a refuted one. On by default since commit c70abab (docs/results.md, 'Deferral is "
        "the default')",
    )
    reopen_rejected: int = Field(
        0,
        ge=0,
        description="times a blacklisted spot may be re-opened by a trustworthy detection scoring at least "
        "verify_score there (0: a blacklisted spot is ignored for the rest of the episode)",
    )


@dataclass
class StepTiming:
    mapping_ms: float = 0.0
    perception_ms: float = 0.0
    planning_ms: float = 0.0
    control_ms: float = 0.0
    survey_ms: float = 0.0  # the survey of the anchor vocabulary (evidence only; 0 without one)


@dataclass
class Goal:
    position: np.ndarray  # (2,) world
    score: float
    trustworthy: bool
    unseen_frames: int = 0
    best_distance: float = math.inf
    stalled_steps: int = 0


@dataclass
class AgentTrace:
    """What happened, for metrics and figures."""

    positions: list[np.ndarray] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    timings: list[StepTiming] = field(default_factory=list)
    goals: list[np.ndarray] = field(default_factory=list)
    blacklist: list[np.ndarray] = field(default_factory=list)
    absences: list[tuple[int, np.ndarray]] = field(default_factory=list)
    v_obs: list[float] = field(default_factory=list)
    # (step, world centroid (3,), score, trustworthy) of every detection: the search's evidence (lifelong.md)
    detections: list[tuple[int, np.ndarray, float, bool]] = field(default_factory=list)
    # The survey (igv.planning.survey): the steps it ran on and its detections, (step, category, world
    # centroid (3,), score, trustworthy); evidence for the prior update only, never goals.
    survey_steps: list[int] = field(default_factory=list)
    survey_detections: list[tuple[int, str, np.ndarray, float, bool]] = field(default_factory=list)


class GoalTracker:
    """Turns detections into a goal, and goals into an approach, a verification and a STOP."""

    def __init__(self, maps: MapState, config: AgentConfig) -> None:
        self.maps = maps
        self.config = config
        self.goal: Goal | None = None
        self.blacklist: list[np.ndarray] = []
        self._reopened: list[np.ndarray] = []  # spots re-opened once each (reopen_rejected)
        self.deferred = 0  # goals dropped for want of a path (defer_unreachable_goals)
        self._field: np.ndarray | None = None
        self._field_age = 0
        self._field_inputs: tuple[np.ndarray, np.ndarray] | None = None  # (free, sources) of a settled field

    def _blacklisted(self, xy: np.ndarray, det=None) -> bool:
        """Whether ``xy`` lies in a rejected spot. A trustworthy detection as confident as close-range
        verification demands re-opens a spot (at most ``reopen_rejected`` times per spot): a rejection at
        close range can be a bad view (a small object cut by the image border), not a refutation."""
        radius = self.config.blacklist_radius
        near = [i for i, b in enumerate(self.blacklist) if np.linalg.norm(xy - b) < radius]
        if not near:
            return False
        strong = det is not None and bool(det.trustworthy) and det.score >= self.config.verify_score
        times = sum(1 for b in self._reopened if np.linalg.norm(xy - b) < radius)
        if not strong or times >= self.config.reopen_rejected:
            return True
        for i in reversed(near):
            self._reopened.append(self.blacklist.pop(i))
        return False

    def observe(self, detections) -> bool:
        """Updates the goal from this frame's detections; True when the current goal was seen again."""
        seen = False
        for det in detections:
            centre = det.centroid
            if centre is None or det.score < self.config.min_detection_score:
                continue
            xy = np.asarray(centre[:2], dtype=np.float64)
            if self._blacklisted(xy, det):
                continue
            if (
                self.goal is not None
                and np.linalg.norm(xy - self.goal.position) < self.config.goal_match_radius
            ):
                # Close up the detector is at its best, so confirming a goal takes a stricter score.
                seen = seen or det.score >= self.config.verify_score
                if det.trustworthy or not self.goal.trustworthy:
                    self.goal.position = xy  # refine with a better view
                    self.goal.trustworthy = det.trustworthy
                continue
            better = self.goal is None or (det.trustworthy and not self.goal.trustworthy)
            better = better or (
                det.trustworthy == self.goal.trustworthy and det.score > self.goal.score + 0.2
            )
            if better:
                self.goal = Goal(position=xy, score=float(det.score), trustworthy=bool(det.trustworthy))
                self._field = None
        return seen

    def reject(self) -> None:
        """The goal did not hold up at close range (or cannot be reached): blacklist it."""
        if self.goal is not None:
            self.blacklist.append(self.goal.position.copy())
        self.goal = None
        self._field = None

    def act(self, pose: np.ndarray, seen_now: bool) -> Action:
        """Approach, face, verify, stop; may reject the goal (then the caller plans instead)."""
        goal = self.goal
        assert goal is not None
        distance = float(np.linalg.norm(goal.position - pose[:2]))
        if distance < goal.best_distance - 0.1:
            goal.best_distance, goal.stalled_steps = distance, 0
        else:
            goal.stalled_steps += 1
        if goal.stalled_steps > self.config.goal_patience_steps:
            self.reject()  # no progress for too long: unreachable from here, or a phantom
            return Action(turn=MAX_TURN)
        facing = abs(wrap_angle(math.atan2(*(goal.position - pose[:2])[::-1]) - pose[2]))
        stop_radius = max(self.config.stop_radius or 0.0, self.config.approach_radius)
        if seen_now and distance <= stop_radius and facing <= math.radians(15.0):
            return STOP  # confirmed in view within reach: closing in further could only lose it
        if distance <= self.config.approach_radius:
            if facing > math.radians(15.0):
                return steer_towards(pose, goal.position, allow_forward=False)
            goal.unseen_frames += 1
            if goal.unseen_frames >= self.config.verify_frames:
                self.reject()
                return Action(turn=MAX_TURN)
            return Action()
        waypoint = self._next_waypoint(pose)
        if waypoint is None:
            if self.config.defer_unreachable_goals:
                # No path in the map yet (the approach region is walled off by unknown or blocked
                # cells): plan instead this step; the detection was not refuted, so it is not blacklisted.
                self.goal = None
                self._field = None
                self.deferred += 1
                return Action(turn=MAX_TURN)
            self.reject()
            return Action(turn=MAX_TURN)
        return steer_towards(pose, waypoint)

    def _next_waypoint(self, pose: np.ndarray) -> np.ndarray | None:
        """Descend a geodesic field from the approach cells (refreshed every few steps)."""
        maps, cfg = self.maps, self.config
        if self._field is None or self._field_age >= cfg.approach_replan_steps:
            self._field = self._approach_field(pose)
            self._field_age = 0
        self._field_age += 1
        if self._field is None:
            return None
        window, r0, c0 = self._window_around(pose)
        if not np.isfinite(window).any() and self._field_inputs is not None:
            # The field was settled around an earlier pose only: settle it everywhere, on the same map.
            self._field = geodesic_distance(*self._field_inputs, maps.grid.resolution)
            self._field_inputs = None
            window, r0, c0 = self._window_around(pose)
        if not np.isfinite(window).any():
            return None
        best = np.unravel_index(int(np.argmin(window)), window.shape)
        cell = np.array([[best[0] + r0, best[1] + c0]], dtype=np.int32)
        return maps.grid.cell_to_world(cell)[0]

    def _window_around(self, pose: np.ndarray) -> tuple[np.ndarray, int, int]:
        """The field within the lookahead of the robot's cell, and the window's first row and column."""
        maps = self.maps
        row, col = maps.cell_of(pose[:2])
        r = max(1, int(round(self.config.lookahead / maps.grid.resolution)))
        r0, r1 = max(0, row - r), min(maps.grid.height, row + r + 1)
        c0, c1 = max(0, col - r), min(maps.grid.width, col + r + 1)
        return self._field[r0:r1, c0:c1], r0, c0

    def _approach_field(self, pose: np.ndarray) -> np.ndarray | None:
        """Geodesic distance to the approach cells, settled as far as the robot's next few steps need.

        Only the window around the robot is read (``_next_waypoint``), and until the next refresh the robot
        moves at most approach_replan_steps * MAX_FORWARD, so the field is settled to the robot cell's
        distance plus that and the window's span: every value read is the whole-map field's, at a cost
        that grows with the distance to the goal rather than the map. ``_field_inputs`` keeps the map the
        field was made on, to settle it everywhere should the robot leave that range (a bump, a slide)."""
        maps, goal, cfg = self.maps, self.goal, self.config
        self._field_inputs = None
        sources = self._approach_cells()
        free = maps.navigable.copy()  # the map the field is made on (the layer is updated in place)
        if len(sources) == 0:
            # The approach region is still unknown: head for the goal itself through known free space.
            row, col = maps.cell_of(goal.position)
            if not (0 <= row < maps.grid.height and 0 <= col < maps.grid.width):
                return None
            free[maps.projection < 0] = 1  # optimistic about unknown cells near the goal
            free[row, col] = 1
            sources = np.array([[row, col]], dtype=np.int32)
        robot = maps.cell_of(pose[:2])
        if 0 <= robot[0] < maps.grid.height and 0 <= robot[1] < maps.grid.width:
            margin = cfg.approach_replan_steps * MAX_FORWARD + 2.0 * math.sqrt(2.0) * cfg.lookahead
            field = geodesic_distance(free, sources, maps.grid.resolution, until=robot, margin=margin)
            self._field_inputs = (free, sources)
        else:  # off the grid: nothing to settle around
            field = geodesic_distance(free, sources, maps.grid.resolution)
        return field if np.isfinite(field).any() else None

    def _approach_cells(self) -> np.ndarray:
        """(K, 2) int32 navigable cells whose centre lies within approach_radius of the goal, row-major.
        Only the disc's bounding box (plus a cell) is tested, not the whole map."""
        maps, radius = self.maps, self.config.approach_radius
        goal = self.goal.position
        lo = maps.cell_of(goal - radius)
        hi = maps.cell_of(goal + radius)
        r0, r1 = max(0, int(lo[0]) - 1), min(maps.grid.height, int(hi[0]) + 2)
        c0, c1 = max(0, int(lo[1]) - 1), min(maps.grid.width, int(hi[1]) + 2)
        if r0 >= r1 or c0 >= c1:
            return np.zeros((0, 2), dtype=np.int32)
        centres = _cell_centres(maps.grid)[r0:r1, c0:c1]
        near = np.linalg.norm(centres - goal[None, None, :], axis=2) <= radius
        cells = np.argwhere(near & (maps.navigable[r0:r1, c0:c1] > 0))
        return (cells + np.array([r0, c0])).astype(np.int32)


_CENTRES_CACHE: dict[tuple, np.ndarray] = {}


def _cell_centres(grid) -> np.ndarray:
    key = (grid.origin_x, grid.origin_y, grid.resolution, grid.width, grid.height)
    if key not in _CENTRES_CACHE:
        xs = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
        ys = grid.origin_y + (np.arange(grid.height) + 0.5) * grid.resolution
        _CENTRES_CACHE[key] = np.stack(np.meshgrid(xs, ys), axis=-1)
    return _CENTRES_CACHE[key]


class IGVAgent:
    """Object search: ``reset()``, then ``act(obs) -> Action`` every step.

    Mapping, perception and the goal logic are shared by every method; ``policy`` is the
    exploration decision (default: IGV-RRT).
    """

    def __init__(
        self,
        target: str,
        igm,
        scorer,
        prompts,
        detector,
        camera: CameraConfig | None = None,
        config: AgentConfig | None = None,
        policy=None,
        prior_locations: np.ndarray | None = None,
        maps: MapConfig | None = None,
        survey=None,
    ) -> None:
        """``survey``: an ``igv.planning.survey.Survey`` whose detections of the anchor vocabulary go to
        the trace as evidence for the prior update (None: no survey)."""
        self.target = target
        self.scorer = scorer
        self.prompts = prompts
        self.detector = detector
        self.camera = camera or CameraConfig()
        self.config = config or AgentConfig()
        self.policy = policy or IgvRrtPolicy(lookahead=self.config.lookahead)
        self.maps = MapState(igm, self.camera, maps)
        self.goals = GoalTracker(self.maps, self.config)
        self.prior_locations = np.zeros((0, 2)) if prior_locations is None else np.asarray(prior_locations)
        self._absent = np.zeros(len(self.prior_locations), dtype=bool)
        self.trace = AgentTrace()
        self.steps = 0
        self._last: tuple[np.ndarray, Action] | None = None
        self.last_detections: list = []
        self.survey = survey
        if survey is not None:
            survey.attach(self.maps)
        prepare = getattr(scorer, "prepare", None)  # optional (VlmScorer.prepare): work no step should pay
        if prepare is not None:
            prepare(list(prompts.prompts))

    def reset(self) -> None:
        self.policy.reset()
        if self.survey is not None:
            self.survey.reset()
        self.trace = AgentTrace()
        self.steps = 0
        self._last = None
        self.last_detections = []

    def forget_last_action(self) -> None:
        """The last command may not have been executed (a camera gap, a pose jump, a skipped frame):
        the next pose must not be read as a blocked move, so no bump is inferred from it."""
        self._last = None

    def _check_bump(self, pose: np.ndarray) -> None:
        """Odometry says a commanded forward move did not happen: remember an obstacle ahead."""
        if self._last is None:
            return
        previous, action = self._last
        if action.forward > 0.05 and np.linalg.norm(pose[:2] - previous[:2]) < 0.3 * action.forward:
            self.maps.record_bump(np.array([previous[0], previous[1], pose[2]]))

    def act(self, obs: Observation) -> Action:
        timing = StepTiming()
        t0 = time.perf_counter()
        v_obs = float(self.prompts.fuse(self.scorer.scores(obs, self.prompts.prompts)))  # eq. 6
        detections = self.detector.detect(obs, self.target)
        self.last_detections = detections  # for loggers and the ROS markers
        t1 = time.perf_counter()
        self.maps.update(obs, v_obs)
        self._check_bump(obs.pose)
        t2 = time.perf_counter()
        seen = self.goals.observe(detections)
        self._record_absences(detections)
        action, mode = self._decide(obs, seen)
        t3 = time.perf_counter()
        timing.perception_ms = (t1 - t0) * 1e3
        timing.mapping_ms = (t2 - t1) * 1e3
        timing.control_ms = (t3 - t2) * 1e3
        if mode not in ("spin", "goal"):
            timing.planning_ms, timing.control_ms = timing.control_ms, 0.0
        self.trace.positions.append(obs.pose[:2].copy())
        self.trace.modes.append(mode)
        self.trace.timings.append(timing)
        self.trace.v_obs.append(v_obs)
        self.trace.detections += [
            (self.steps, d.centroid, float(d.score), bool(d.trustworthy))
            for d in detections
            if d.centroid is not None
        ]
        timing.survey_ms = self._survey(obs, v_obs)
        self.steps += 1
        self._last = (obs.pose.copy(), action)
        return action

    def _survey(self, obs: Observation, v_obs: float) -> float:
        """The survey's detections of this frame into the trace, after the decision: they are evidence for
        the prior update, never goals (the search does the same with or without a survey). Returns ms."""
        if self.survey is None or not self.survey.due(self.steps):
            return 0.0
        t0 = time.perf_counter()
        found = self.survey.observe(obs, v_obs)
        self.trace.survey_steps.append(self.steps)
        self.trace.survey_detections += [
            (self.steps, d.category, d.centroid, float(d.score), bool(d.trustworthy))
            for d in found
            if d.centroid is not None
        ]
        return (time.perf_counter() - t0) * 1e3

    def _decide(self, obs: Observation, seen: bool) -> tuple[Action, str]:
        if self.goals.goal is not None:
            action = self.goals.act(obs.pose, seen)
            if self.goals.goal is not None or action.stop:
                if not self.trace.goals or not np.allclose(self.trace.goals[-1], self.goals.goal.position):
                    self.trace.goals.append(self.goals.goal.position.copy())
                return action, "goal"
            self.trace.blacklist = [b.copy() for b in self.goals.blacklist]
        if self.steps < self.config.initial_spin_steps:
            return Action(turn=MAX_TURN), "spin"
        return self.policy.decide(obs, self.maps)

    def _record_absences(self, detections) -> None:
        """Prior-predicted locations that came into view without the target (paper: stale prior)."""
        pending = np.flatnonzero(~self._absent)
        if len(pending) == 0:
            return
        explored = self.maps.explored.contains(self.prior_locations[pending])
        for i in pending[explored]:
            p = self.prior_locations[i]
            near = [
                d
                for d in detections
                if d.centroid is not None and np.linalg.norm(d.centroid[:2] - p) < self.config.absence_radius
            ]
            if not near:
                self._absent[i] = True
                self.trace.absences.append((self.steps, p.copy()))
