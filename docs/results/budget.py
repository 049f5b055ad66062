"""Where the step budget goes (issue 15): reruns a finished ``igv bench`` folder's failed pairs of a
given cause, and the successes of the same methods for contrast, and measures each search from its
agent (trace, final maps, planner tree) and the simulator's ground truth.

    .venv/bin/python docs/results/budget.py --run RUN_DIR --methods igv-rrt,igm+explored,igm+vlm \\
        --cause budget --out docs/results/large_dev_budget.json [--limit N] [--minilm-precision fp32]

RUN_DIR (config.json, episodes.json, priors/, results.jsonl) is only read: pairs are rerun with the
installed code and the run's settings and priors, one after another in this process, through
``igv.bench.pairs.run_search_body`` (the agent comes back with the record's fields; its public
``on_step`` hook reads the per-step quantities below, no monkeypatching), without the run's embedding
cache (as ``igv compare``). Each local-mode planning cycle of an IGV-RRT policy is read from its
``last_plan`` (the chosen sub-goal and its eq. 10 terms) against the IGM's best unexplored mode, so that
methods with the M_exp gating (igv-rrt, igm+explored) and without it (igm+vlm, igm-only) can be compared
(DEFINITIONS: gated, distance_only, stuck_mode, subgoal_near_mode). Whether a rerun reproduced its
record (success and steps equal) is reported per pair, never hidden. The text vectors depend on the
MiniLM precision (``$IGV_MINILM_PRECISION``): records made before int8 became the default need
``--minilm-precision fp32`` to be reproduced. ``--limit N`` keeps N pairs, taken in turn from each
(method, outcome) group.
OUT is what ``render.py`` turns into the results.md block ``large-dev-budget``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from igv.bench.store import _code_version
from igv.planning.agent import _cell_centres

HERE = Path(__file__).resolve().parent
CAUSES = ("budget", "stuck", "wrong_stop")
REVISIT_RADIUS = 0.5  # m: the robot is back at a position ...
REVISIT_GAP = 30  # ... it occupied more than this many steps earlier
NEAR_TARGET = 1.0  # m (2D) from a target instance's footprint: a detection or rejection "on" the target
REJECTION_KINDS = ("verification", "no_path", "no_path_or_no_progress")
MODE_LAG = (
    20  # planning cycles: the best unexplored mode "stuck" when it is the one of this many cycles earlier
)
MODE_SAME = 0.01  # m: two modes are the same cell (a mode is a cell centre of the IGM grid)
NEAR_MODE = 1.5  # m (2D): a chosen sub-goal "at" the best unexplored mode
PLANNER_FIELDS = ("use_distance", "use_entropy", "use_semantic", "use_gating", "lambda_d", "lambda_e")
PLANNER_FIELDS += ("lambda_s", "lambda_c")
DEFINITIONS = {
    "revisit_steps": f"steps at which the robot is within {REVISIT_RADIUS:g} m of a position it occupied "
    f"more than {REVISIT_GAP} steps earlier",
    "target": "every instance of the episode's category in the world at t (what the success test uses)",
    "entered_target_room": "a trajectory position lies in the room polygon of a target instance "
    "(null: the world has no rooms)",
    "target_in_view": "some step's ground-truth instance layer has a pixel of a target instance",
    "target_cell_explored": "some target instance's cell (its box centre) is in M_exp by the end",
    "explored_before_view": "a target instance's cell (its box centre) entered M_exp at a step before "
    "any pixel of that instance had been in view: eq. 10's gate suppresses a place whose object the "
    "camera never showed (the issue's first candidate)",
    "detected_target": f"a trace detection's centroid within {NEAR_TARGET:g} m of a target footprint",
    "rejected_target": f"a blacklist entry within {NEAR_TARGET:g} m of a target footprint",
    "rejection_kind": "the robot's distance to the rejected position at the step the blacklist grew: "
    "<= agent.approach_radius -> verification (GoalTracker verifies only there; a stall there is not "
    "reached before verify_frames); farther -> no_path when the goal-mode run before it was at most "
    "agent.goal_patience_steps long (a stall needs more), else no_path_or_no_progress",
    "off_floor": "cells that are not navigable in the world at t (ground truth: furniture, walls, the "
    "robot radius around them, outside the floor)",
    "unexplored_mass": "IGM mass on cells outside M_exp at the end (InfoGainMap.mass, ExploredMask.mask)",
    "best_unexplored_mode": "InfoGainMap.best_unexplored_mode, the target of D(v) in eq. 10, read after "
    "every step",
    "tree_box_area": "area of the bounding box of the planner tree's nodes at the end (IGV-RRT policies)",
    "navigable_area": "ground-truth navigable area of the world at t",
    "planning_cycles": "steps decided by the planner in its local mode (trace mode 'local'); the "
    "chosen sub-goal and its eq. 10 terms are the policy's last_plan of that step",
    "gated": "the chosen sub-goal lies in M_exp with gating on: its utility is the distance term alone",
    "explored": "the chosen sub-goal lies in M_exp, gating on or off: with gating off (igm+vlm) these are "
    "the cycles where eq. 10's indicator would have zeroed the winner's gain terms",
    "distance_only": "the chosen sub-goal's gain terms add nothing to U (gated, or every term the "
    "planner uses among lambda_e E^ and lambda_s S^ is zero): D(v) alone decided among the candidates "
    "(with lambda_c = 0)",
    "stuck_mode": f"a planning cycle whose best unexplored mode is the cell (within {MODE_SAME:g} m) of "
    f"the planning cycle {MODE_LAG} cycles earlier; the share is over the cycles that have one",
    "subgoal_near_mode": f"the chosen sub-goal within {NEAR_MODE:g} m (2D) of the best unexplored mode",
    "tree_explored": "share of the planner tree's nodes on cells of M_exp at the cycle",
}


# --- what a rerun is measured from ---------------------------------------------------------------------
class StepLog:
    """``run_episode``'s ``on_step`` hook: per step, the target's pixels in the ground-truth instance
    layer, the IGM's best unexplored mode and the blacklist entries added (with the robot's pose); per
    target instance, whether its cell entered M_exp before the instance was in view."""

    def __init__(self, target_ids: list[int], target_xy: np.ndarray | None = None) -> None:
        self.target_ids = np.asarray(target_ids, dtype=np.int64)
        self.target_xy = None if target_xy is None else np.ascontiguousarray(target_xy, dtype=np.float64)
        self.target_seen = np.zeros(len(self.target_ids), dtype=bool)
        self.explored_before_view: list[dict] = []  # one entry per such target instance
        self.target_cell_explored = np.zeros(len(self.target_ids), dtype=bool)  # by the step logged last
        self.pixels: list[int] = []
        self.border: list[bool] = []  # a target pixel on the image border (the object is cut)
        self.modes: list[tuple[float, float] | None] = []
        self.rejections: list[dict] = []
        self.cycles: list[dict] = []  # one per planning cycle in local mode (plan_cycle)
        self._blacklist = 0

    def __call__(self, step: int, obs, agent, action) -> None:
        hit = np.isin(obs.instance, self.target_ids)
        self.pixels.append(int(hit.sum()))
        edge = hit[0].any() or hit[-1].any() or hit[:, 0].any() or hit[:, -1].any()
        self.border.append(bool(edge))
        if self.target_xy is not None and len(self.target_ids):
            explored = np.asarray(agent.maps.explored.contains(self.target_xy), dtype=bool)
            self.track_explored(step, obs.pose, obs.instance[hit], explored)
        mode = agent.maps.igm.best_unexplored_mode()
        self.modes.append(None if mode is None else (float(mode[0]), float(mode[1])))
        blacklist = agent.goals.blacklist
        for entry in blacklist[self._blacklist :]:
            self.rejections.append({"step": step, "position": entry.copy(), "robot": obs.pose[:2].copy()})
        self._blacklist = len(blacklist)
        # last_plan is this step's only when the policy decided it (not in goal or spin mode).
        plan = getattr(agent.policy, "last_plan", None)
        if plan is not None and agent.trace.modes and agent.trace.modes[-1] == "local":
            self.cycles.append(plan_cycle(step, plan, agent, self.modes[-1]))

    def track_explored(self, step: int, pose, shown_ids: np.ndarray, explored: np.ndarray) -> None:
        """Marks the targets whose ids the frame shows, then records each target whose cell is newly in
        M_exp (``explored``, per target) while it has never been in view (with the robot's distance)."""
        self.target_seen |= np.isin(self.target_ids, shown_ids)
        for i in np.flatnonzero(explored & ~self.target_cell_explored & ~self.target_seen):
            distance = float(np.linalg.norm(self.target_xy[i] - np.asarray(pose)[:2]))
            self.explored_before_view.append(
                {"step": step, "instance": int(self.target_ids[i]), "robot_distance": round(distance, 3)}
            )
        self.target_cell_explored |= explored


def plan_cycle(step: int, plan, agent, mode) -> dict:
    """One local-mode planning cycle: the chosen sub-goal, its eq. 10 terms, the IGM mode it was scored
    against (read after the step: the maps do not change between the decision and the hook)."""
    terms = plan.terms
    pose = np.asarray(agent.policy.tree()["pose"])
    on_explored = agent.maps.explored.contains(pose[:, :2]) if len(pose) else np.zeros(0, dtype=bool)
    return {
        "step": step,
        "sub_goal": (float(plan.sub_goal[0]), float(plan.sub_goal[1])),
        "mode": mode,
        "gated": bool(terms.gated),
        "explored": bool(terms.explored),
        "entropy": float(terms.entropy),
        "semantic": float(terms.semantic),
        "valid_subgoals": int(plan.valid_subgoals),
        "tree_explored": float(np.mean(on_explored)) if len(on_explored) else None,
    }


def rerun(task, world_t) -> tuple[dict, object, StepLog, float]:
    """One pair rerun with the run's prior: the record's outcome fields, the agent, the step log, seconds."""
    from igv.bench.pairs import run_search_body
    from igv.runs.episode import load_prior

    targets = world_t.instances_of(task.episode["object_category"])
    log = StepLog([t.id for t in targets], np.array([t.position for t in targets]).reshape(-1, 2))
    start = time.perf_counter()
    body, agent = run_search_body(task, load_prior(Path(task.prior_path)), start, on_step=log)
    return body, agent, log, time.perf_counter() - start


def world_at_t(task):
    from igv.bench.worker import get_world
    from igv.sim.episodes import Episode, apply_relocations

    episode = Episode.from_dict(task.episode, where=task.key)
    return apply_relocations(get_world(task.houses, episode.house, task.dataset), episode.relocations)


# --- measures ------------------------------------------------------------------------------------------
def revisit_steps(positions: np.ndarray) -> int:
    """Steps t with some s < t - REVISIT_GAP and |p_t - p_s| < REVISIT_RADIUS."""
    count = 0
    for t in range(REVISIT_GAP + 1, len(positions)):
        earlier = positions[: t - REVISIT_GAP]
        count += bool((np.linalg.norm(earlier - positions[t], axis=1) < REVISIT_RADIUS).any())
    return count


def target_distance(targets, points: np.ndarray) -> np.ndarray:
    """(N,) 2D distance from points to the nearest target footprint."""
    from igv.sim.geometry import distance_to_footprint

    points = np.atleast_2d(np.asarray(points, dtype=np.float64))[:, :2]
    return np.min([distance_to_footprint(b, points) for t in targets for b in t.boxes], axis=0)


def target_rooms(world_t, targets) -> list[str]:
    rooms = {t.room or world_t.room_at(t.position) for t in targets}
    return sorted(r for r in rooms if r is not None)


def visited_rooms(world_t, positions: np.ndarray) -> list[str]:
    return sorted(room.id for room in world_t.rooms if room.contains(positions).any())


def cell_centres(grid) -> np.ndarray:
    """(H*W, 2) world centres of a Grid2D's cells, row-major (the agent's own table of them)."""
    return _cell_centres(grid).reshape(-1, 2)


def world_layer_on(grid, world, layer: np.ndarray) -> np.ndarray:
    """A (world grid) bool layer resampled on ``grid``'s cell centres (False outside the world grid)."""
    rc = world.grid.world_to_cell(cell_centres(grid))
    h, w = layer.shape
    inside = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
    out = np.zeros(len(rc), dtype=bool)
    out[inside] = layer[rc[inside, 0], rc[inside, 1]]
    return out.reshape(grid.shape)


def contact(agent, log: StepLog, world_t, targets) -> dict:
    """Did the search reach, see, detect and reject a true target?"""
    positions = np.asarray(agent.trace.positions)
    rooms = target_rooms(world_t, targets) if world_t.rooms else None
    visited = visited_rooms(world_t, positions) if world_t.rooms else None
    seen = [i for i, p in enumerate(log.pixels) if p > 0]
    on_target = [
        (int(step), float(score))
        for step, centre, score, _ in agent.trace.detections
        if target_distance(targets, centre)[0] <= NEAR_TARGET
    ]
    return {
        "target_rooms": rooms,
        "entered_target_room": None if rooms is None else bool(set(rooms) & set(visited)),
        "target_in_view": bool(seen),
        "explored_before_view": log.explored_before_view,
        "target_cell_explored": bool(log.target_cell_explored.any()),
        "first_view_step": seen[0] if seen else None,
        "max_target_pixels": max(log.pixels, default=0),
        "detected_target": bool(on_target),
        "target_detections": len(on_target),
        "first_detection_step": min((s for s, _ in on_target), default=None),
        "best_target_score": max((s for _, s in on_target), default=None),
        "rejections": [rejection(r, agent, log, targets, on_target) for r in log.rejections],
    }


def rejection(entry: dict, agent, log: StepLog, targets, on_target: list) -> dict:
    """One blacklist entry: on a true target?, and the kind inferred from the trace (DEFINITIONS)."""
    cfg = agent.config
    step = entry["step"]
    distance = float(np.linalg.norm(entry["position"] - entry["robot"]))
    run = 0  # goal-mode steps right before the rejection step
    while step - 1 - run >= 0 and agent.trace.modes[step - 1 - run] == "goal":
        run += 1
    if distance <= cfg.approach_radius:
        kind = "verification"
    else:
        kind = "no_path" if run <= cfg.goal_patience_steps else "no_path_or_no_progress"
    scores = [s for t, s in on_target if step - run <= t <= step]
    return {
        "step": step,
        "true_target": bool(target_distance(targets, entry["position"])[0] <= NEAR_TARGET),
        "kind": kind,
        "robot_distance": round(distance, 3),
        "goal_run_steps": run,
        "target_pixels": log.pixels[step],
        "target_cut_by_border": log.border[step],
        "target_scores_in_run": [round(s, 3) for s in scores],
    }


def igm_at_end(agent, world_t, log: StepLog, visited: list[str] | None) -> dict:
    """Where the IGM mass still unexplored at the end lies, and where its best mode was."""
    maps = agent.maps
    grid = maps.grid
    unexplored = np.asarray(maps.igm.mass()) * (np.asarray(maps.explored.mask()) == 0)
    total = float(unexplored.sum())
    floor = world_layer_on(grid, world_t, world_t.navigable)
    in_visited = None
    if visited is not None:
        centres = cell_centres(grid)
        inside = np.zeros(len(centres), dtype=bool)
        for room in world_t.rooms:
            if room.id in visited:
                inside |= room.contains(centres)
        in_visited = _share(unexplored[inside.reshape(grid.shape)].sum(), total)
    spin = agent.config.initial_spin_steps
    moves = [i for i in range(1, len(log.modes)) if log.modes[i] != log.modes[i - 1]]
    on_floor = [m is not None and world_t.is_navigable(m) for m in log.modes]
    final = log.modes[-1] if log.modes else None
    off = final is not None and not world_t.is_navigable(final)
    return {
        "unexplored_mass": round(total, 6),
        "unexplored_off_floor": _share(unexplored[~floor].sum(), total),
        "unexplored_off_agent_navigable": _share(unexplored[np.asarray(maps.navigable) == 0].sum(), total),
        "unexplored_in_visited_rooms": in_visited,
        "mode_at_end": None if final is None else [round(final[0], 3), round(final[1], 3)],
        "mode_on_floor_at_end": None if final is None else not off,
        "mode_to_floor_m": None if final is None else (distance_to_floor(world_t, final) if off else 0.0),
        "mode_on_floor_steps": int(sum(on_floor)),
        "mode_moves": len(moves),
        "mode_moves_after_spin": sum(1 for i in moves if i > spin),
        "mode_last_move_step": moves[-1] if moves else None,
    }


def distance_to_floor(world_t, xy) -> float:
    """Straight-line distance (m) from a point to the nearest navigable cell centre of the world at t."""
    from scipy import ndimage

    row, col = world_t.world_to_cells(np.asarray(xy, dtype=np.float64))[0]
    edt = ndimage.distance_transform_edt(~world_t.navigable)
    h, w = edt.shape
    if not (0 <= row < h and 0 <= col < w):
        return float("nan")
    return round(float(edt[row, col]) * world_t.grid.resolution, 3)


def _share(part: float, total: float) -> float | None:
    return round(float(part) / total, 4) if total > 0 else None


def planner_settings(agent) -> dict | None:
    """The eq. 10 switches and weights of an IGV-RRT policy's planner (None for other policies)."""
    planner = getattr(agent.policy, "planner", None)
    if planner is None:
        return None
    return {k: getattr(planner.config, k) for k in PLANNER_FIELDS}


def distance_only(cycle: dict, settings: dict) -> bool:
    """The chosen sub-goal's gain part of eq. 10 is zero: gated, or each used gain term is zero."""
    if cycle["gated"]:
        return True
    entropy = settings["use_entropy"] and settings["lambda_e"] * cycle["entropy"] != 0
    semantic = settings["use_semantic"] and settings["lambda_s"] * cycle["semantic"] != 0
    return not (entropy or semantic)


def same_mode_share(modes: list, lag: int = MODE_LAG) -> float | None:
    """Share of the cycles i >= lag whose mode is the one of cycle i - lag (None: no mode, never the
    same); None when no cycle has one ``lag`` cycles earlier."""
    if len(modes) <= lag:
        return None
    same = sum(
        a is not None and b is not None and float(np.hypot(a[0] - b[0], a[1] - b[1])) <= MODE_SAME
        for a, b in zip(modes[lag:], modes[:-lag], strict=True)
    )
    return round(same / (len(modes) - lag), 4)


def planner_cycles(cycles: list[dict], settings: dict | None) -> dict | None:
    """Per pair: how the local planner's sub-goals were decided (DEFINITIONS)."""
    if settings is None:
        return None
    n = len(cycles)
    with_mode = [c for c in cycles if c["mode"] is not None]
    to_mode = [
        float(np.hypot(c["sub_goal"][0] - c["mode"][0], c["sub_goal"][1] - c["mode"][1])) for c in with_mode
    ]
    return {
        "planning_cycles": n,
        "gated_share": _share(sum(c["gated"] for c in cycles), n),
        "explored_share": _share(sum(c["explored"] for c in cycles), n),
        "distance_only_share": _share(sum(distance_only(c, settings) for c in cycles), n),
        "stuck_mode_share": same_mode_share([c["mode"] for c in cycles]),
        "subgoal_near_mode_share": _share(sum(d <= NEAR_MODE for d in to_mode), n),
        "median_subgoal_to_mode_m": _median(to_mode),
        "median_valid_subgoals": _median([c["valid_subgoals"] for c in cycles]),
        "median_tree_explored": _median([c["tree_explored"] for c in cycles]),
    }


def extent(agent, world_t) -> dict:
    """The planner tree's bounding box at the end against the navigable area; steps per agent mode."""
    res = world_t.grid.resolution
    out = {
        "navigable_area_m2": round(float(world_t.navigable.sum()) * res * res, 2),
        "tree_nodes": None,
        "tree_box_area_m2": None,
        "mode_steps": dict(sorted(Counter(agent.trace.modes).items())),
    }
    tree = getattr(agent.policy, "tree", None)
    if tree is not None:
        pose = np.asarray(tree()["pose"])
        out["tree_nodes"] = len(pose)
        if len(pose):
            span = pose[:, :2].max(axis=0) - pose[:, :2].min(axis=0)
            out["tree_box_area_m2"] = round(float(span[0] * span[1]), 2)
    return out


def pair_row(task, stored: dict, body: dict, agent, log: StepLog, world_t, seconds: float) -> dict:
    targets = world_t.instances_of(task.episode["object_category"])
    positions = np.asarray(agent.trace.positions)
    found = contact(agent, log, world_t, targets)
    visited = visited_rooms(world_t, positions) if world_t.rooms else None
    return {
        "key": task.key,
        "episode": task.episode["episode_id"],
        "method": task.method,
        "category": task.episode["object_category"],
        "outcome": "success" if stored["success"] else "failure",
        "recorded": {k: stored[k] for k in ("success", "steps", "spl", "failure_cause")},
        "rerun": {k: body[k] for k in ("success", "steps", "spl", "failure_cause")},
        "reproduced": body["success"] == stored["success"] and body["steps"] == stored["steps"],
        "seconds": round(seconds, 1),
        "steps": body["steps"],
        "geodesic_distance": round(float(stored["geodesic_distance"]), 3),
        "revisit_steps": revisit_steps(positions),
        "visited_rooms": visited,
        **found,
        "igm": igm_at_end(agent, world_t, log, visited),
        "extent": extent(agent, world_t),
        "planner": planner_cycles(log.cycles, planner_settings(agent)),
    }


# --- selection and aggregates --------------------------------------------------------------------------
def select(run: Path, methods: list[str], cause: str, limit: int | None) -> list[tuple]:
    """(task, stored record) of each method's pairs that failed by ``cause`` and of its successes, in
    episode order; with ``limit``, taken in turn from each (method, outcome) group."""
    from igv.bench.store import latest_records, load_results, load_run
    from igv.bench.tasks import make_tasks

    config, episodes = load_run(run)
    unknown = [m for m in methods if m not in config.methods]
    if unknown:
        raise ValueError(f"--methods: {', '.join(unknown)} not in {run} ({', '.join(config.methods)})")
    if config.sequence is not None:
        raise ValueError(f"--run: {run} is a --sequence run; its searches are rerun with igv compare")
    stored = {r["key"]: r for r in latest_records(load_results(run)) if r.get("status") == "ok"}
    groups: dict[tuple[str, str], list[tuple]] = {}
    for task in make_tasks(config, run, episodes):
        record = stored.get(task.key)
        if task.method not in methods or record is None:
            continue
        outcome = "success" if record["success"] else record["failure_cause"]
        if outcome in ("success", cause):
            if not Path(task.prior_path).exists():
                raise FileNotFoundError(f"prior {task.prior_path} missing: the run never built it")
            # No embedding cache: the run's folder is only read (its caches would be written to).
            task = dataclasses.replace(task, embed_cache=None)
            groups.setdefault((task.method, outcome), []).append((task, record))
    ordered = [groups.get((m, o), []) for m in methods for o in (cause, "success")]
    for m in methods:
        if (m, cause) not in groups:
            print(f"budget.py: no pair of {m} in {run} failed by {cause!r}", file=sys.stderr)
    if limit is None:
        return [pair for group in ordered for pair in group]
    picked, depth = [], 0
    while len(picked) < limit and any(depth < len(g) for g in ordered):
        picked += [g[depth] for g in ordered if depth < len(g)][: limit - len(picked)]
        depth += 1
    return picked


def aggregate(rows: list[dict]) -> dict:
    """Per method and outcome: counts and medians (reproduced or not: every rerun is measured)."""
    out: dict[str, dict[str, dict]] = {}
    for method in dict.fromkeys(r["method"] for r in rows):
        out[method] = {}
        for outcome in ("failure", "success"):
            sel = [r for r in rows if r["method"] == method and r["outcome"] == outcome]
            if sel:
                out[method][outcome] = summary(sel)
    return out


def summary(rows: list[dict]) -> dict:
    def count(key: str) -> int | None:
        values = [r[key] for r in rows if r[key] is not None]
        return sum(map(bool, values)) if values else None

    def rejected(kinds: tuple[str, ...]) -> int:
        """Pairs with a rejection of a true target of one of ``kinds``."""
        return sum(any(j["true_target"] and j["kind"] in kinds for j in r["rejections"]) for r in rows)

    modes = Counter()
    for r in rows:
        modes.update(r["extent"]["mode_steps"])
    tree = [r["extent"]["tree_box_area_m2"] for r in rows]
    ratio = [t / r["extent"]["navigable_area_m2"] for t, r in zip(tree, rows, strict=True) if t is not None]
    return {
        "n": len(rows),
        "reproduced": sum(r["reproduced"] for r in rows),
        "median_steps": _median([r["steps"] for r in rows]),
        "median_revisit_steps": _median([r["revisit_steps"] for r in rows]),
        "geodesic_distance": _range([r["geodesic_distance"] for r in rows]),
        "entered_target_room": count("entered_target_room"),
        "target_in_view": count("target_in_view"),
        "explored_before_view": sum(bool(r.get("explored_before_view")) for r in rows),
        "target_cell_explored": sum(bool(r.get("target_cell_explored")) for r in rows),
        "detected_target": count("detected_target"),
        "rejected_target": rejected(REJECTION_KINDS),
        "rejected_at_verification": rejected(("verification",)),
        "rejected_without_path_or_progress": rejected(REJECTION_KINDS[1:]),
        "median_unexplored_off_floor": _median([r["igm"]["unexplored_off_floor"] for r in rows]),
        "median_unexplored_in_visited_rooms": _median(
            [r["igm"]["unexplored_in_visited_rooms"] for r in rows]
        ),
        "mode_off_floor_at_end": sum(r["igm"]["mode_on_floor_at_end"] is False for r in rows),
        "mode_still_after_spin": sum(r["igm"]["mode_moves_after_spin"] == 0 for r in rows),
        "median_mode_to_floor_m": _median([r["igm"]["mode_to_floor_m"] for r in rows]),
        "median_tree_box_over_navigable": _median(ratio),
        "median_tree_box_area_m2": _median([t for t in tree if t is not None]),
        "median_navigable_area_m2": _median([r["extent"]["navigable_area_m2"] for r in rows]),
        "mode_steps": dict(sorted(modes.items())),
        "pairs_with_global_fallback": sum(
            r["extent"]["mode_steps"].get("global_fallback", 0) > 0 for r in rows
        ),
        "planner": planner_summary(rows),
    }


PLANNER_SHARES = (
    "gated_share",
    "explored_share",
    "distance_only_share",
    "stuck_mode_share",
    "subgoal_near_mode_share",
)


def planner_summary(rows: list[dict]) -> dict | None:
    """Medians over the pairs of the per-pair planner measures (None: no IGV-RRT policy among them)."""
    planned = [r["planner"] for r in rows if r["planner"] is not None]
    if not planned:
        return None
    keys = ("planning_cycles", *PLANNER_SHARES, "median_subgoal_to_mode_m", "median_tree_explored")
    return {"n": len(planned), **{k: _median([p[k] for p in planned]) for k in keys}}


def by_gating(rows: list[dict], settings: dict[str, dict | None]) -> dict:
    """The planner measures of the methods with gating on against those with it off, per outcome."""
    out = {}
    for name, on in (("gated", True), ("ungated", False)):
        methods = [m for m, s in settings.items() if s is not None and s["use_gating"] is on]
        per = {}
        for outcome in ("failure", "success"):
            summary_ = planner_summary(
                [r for r in rows if r["method"] in methods and r["outcome"] == outcome]
            )
            if summary_ is not None:
                per[outcome] = summary_
        out[name] = {"methods": methods, **per}
    return out


def _median(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return round(float(np.median(values)), 4) if values else None


def _range(values: list[float]) -> dict:
    return {"min": min(values), "median": _median(values), "max": max(values)}


# --- provenance and the command line -------------------------------------------------------------------
def embedder_info(task) -> dict:
    """The text embedder the pairs ran with (this process's, ``igv.bench.worker``)."""
    from igv.bench.worker import get_embedder
    from igv.config import RunConfig

    embedder = get_embedder(None, RunConfig.model_validate(task.run).perception.embedder)
    return {
        "name": embedder.name,
        "backend": getattr(embedder, "backend", None),
        "precision": getattr(embedder, "precision", None),
    }


def agent_settings(task) -> dict:
    """The run config's goal-logic settings the rejection kinds are read against."""
    from igv.config import RunConfig

    agent = RunConfig.model_validate(task.run).agent
    keys = ("approach_radius", "verify_score", "goal_patience_steps", "initial_spin_steps")
    return {k: getattr(agent, k) for k in keys}


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a finished igv bench folder (only read)")
    parser.add_argument("--methods", required=True, help="comma-separated methods of the run")
    parser.add_argument("--cause", choices=CAUSES, default="budget", help="failure_cause of the failures")
    parser.add_argument("--out", type=Path, required=True, help="the JSON to write")
    parser.add_argument("--limit", type=int, default=None, help="rerun at most N pairs (a quick check)")
    parser.add_argument("--minilm-precision", choices=("int8", "fp32"), default=None)
    args = parser.parse_args(argv)
    if args.limit is not None and args.limit < 1:
        parser.error(f"--limit must be >= 1, got {args.limit}")
    if not args.out.parent.is_dir():
        parser.error(f"--out: folder {args.out.parent} does not exist")
    if args.out.resolve().is_relative_to(args.run.resolve()):
        parser.error(f"--out {args.out} lies inside --run {args.run}, which is only read")
    return args


def main(argv: list[str]) -> int:
    args = parse(argv)
    if args.minilm_precision is not None:
        from igv.knowledge.embeddings import PRECISION_ENV

        os.environ[PRECISION_ENV] = args.minilm_precision  # before the embedder is made (first pair)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    try:
        pairs = select(args.run, methods, args.cause, args.limit)
    except (FileNotFoundError, ValueError) as exc:  # BenchError is a ValueError too
        print(f"budget.py: {exc}", file=sys.stderr)
        return 2
    if not pairs:
        print(f"budget.py: no pair of {', '.join(methods)} in {args.run} to rerun", file=sys.stderr)
        return 2
    rows, embedder, start, settings = [], None, time.perf_counter(), {}
    for i, (task, stored) in enumerate(pairs, start=1):
        world_t = world_at_t(task)
        body, agent, log, seconds = rerun(task, world_t)
        rows.append(pair_row(task, stored, body, agent, log, world_t, seconds))
        settings.setdefault(task.method, planner_settings(agent))
        embedder = embedder or embedder_info(task)
        flag = "" if rows[-1]["reproduced"] else "  DIFFERS from the record"
        print(
            f"[{i}/{len(pairs)}] {task.key}: success {body['success']} in {body['steps']} steps "
            f"(recorded {stored['success']} in {stored['steps']}){flag}, {seconds:.0f} s",
            file=sys.stderr,
            flush=True,
        )
    result = {
        "command": shlex.join([".venv/bin/python", "docs/results/budget.py", *argv]),
        "code": _code_version(),
        "embedder": embedder,
        "run": str(args.run),
        "methods": methods,
        "cause": args.cause,
        "limit": args.limit,
        "seconds": round(time.perf_counter() - start, 1),
        "definitions": DEFINITIONS,
        "thresholds": {
            "revisit_radius_m": REVISIT_RADIUS,
            "revisit_gap_steps": REVISIT_GAP,
            "near_target_m": NEAR_TARGET,
            "mode_lag_cycles": MODE_LAG,
            "mode_same_m": MODE_SAME,
            "near_mode_m": NEAR_MODE,
        },
        "agent": agent_settings(pairs[0][0]),
        "planner": settings,
        "aggregates": aggregate(rows),
        "by_gating": by_gating(rows, settings),
        "pairs": rows,
    }
    args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {args.out} ({len(rows)} pairs, {result['seconds']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
