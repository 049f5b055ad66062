"""Quality of the prior against the world's ground truth at time T: scene-graph instances and the IGM.

Also the ground-truth diagnostic the instance recall needs (:class:`SeenPixels`: which objects the tour
ever had in view), recorded by ``igv.runs.prior.build_prior`` in ``metadata.diagnostics.seen_pixels``.

Instances (``evaluate_instances``). A predicted anchor matches a ground-truth instance of the *same
category* whose box centre lies within ``match_distance`` (0.5 m) of the anchor's centroid, measured in
2D (x, y): the IGM only uses the ground projection mu_k, and the anchor's height is biased by the robot's
0.88 m viewpoint (it sees tops and fronts). An anchor centroid inside the instance's box footprint also
matches, with ``SURFACE_TOLERANCE`` (0.1 m: voxel centres sit up to half a 0.05 m voxel outside the
surface they sample): the box centre of a large or L-shaped piece (a 3 m corner counter, a fridge seen
only from the front) can lie far from the visible surfaces whose mean the anchor stores. Matching is
one-to-one, minimising the total distance per
category (Hungarian, ``scipy.optimize.linear_sum_assignment``) among the gated pairs. Precision = matched
anchors / anchors, recall = matched instances / instances, centroid error = mean 2D and 3D distance of
the matches. Groups follow the world's own notion: a *small object* rests on a receptacle (its
``parent`` is set), *furniture* stands on the floor; an unmatched anchor takes the group most instances
of its category have in the world (the knowledge vocabulary's furniture list when the category is
absent). ``seen`` recall counts only instances that showed at least ``min_seen_pixels`` pixels in some
frame of the tour (``metadata.diagnostics.seen_pixels``; default 1: ever in view): it separates "never
in view" from "seen but not built".

IGM (``evaluate_igm``). For a target category with instances in the world: P@1m = IGM probability mass
on cells within 1 m (2D, to the box footprint, the success radius) of any instance; the same for a
*uniform* prior (uniform over the house's floor cells) and a *room-only* prior (uniform over the floor
cells of the rooms whose type is most associated with the target, eq. 1 similarity of the names). The
rank of the true location among the IGM's modes: modes are the local maxima of the mass field (3x3
neighbourhood, mass >= ``mode_floor`` of the peak), ordered by the mass within ``mode_radius`` of them;
rank = 1 + the number of modes ranked before the first one within 1 m of a target instance (None when no
mode is). A random ordering of M modes puts a single true mode at expected rank (M + 1) / 2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.optimize import linear_sum_assignment

from igv.knowledge.categories import PROCTHOR_FURNITURE_TYPES, normalise_category
from igv.scene_graph.graph import SceneGraph
from igv.sim.geometry import distance_to_footprint
from igv.sim.observation import SimObservation
from igv.sim.world import Instance, World

GROUPS = ("furniture", "small")
MATCH_DISTANCE = 0.5  # metres, 2D
SURFACE_TOLERANCE = 0.1  # metres: an anchor centroid this close to a box footprint lies on the object
P_RADIUS = 1.0  # metres: P@1m, the ObjectNav success radius


# ---------------------------------------------------------------------------------------------------
# Instances


class SeenPixels:
    """The most pixels each ground-truth instance showed in one frame (evaluation only: instance layer)."""

    def __init__(self) -> None:
        self.counts: dict[int, int] = {}

    def update(self, obs: SimObservation) -> None:
        ids, counts = np.unique(obs.instance[obs.instance >= 0], return_counts=True)
        for iid, count in zip(ids.tolist(), counts.tolist(), strict=True):
            if count > self.counts.get(iid, 0):
                self.counts[iid] = count

    def to_metadata(self) -> dict[str, int]:
        """The ``diagnostics.seen_pixels`` entry: instance id (str) -> pixels, sorted by id."""
        return {str(k): v for k, v in sorted(self.counts.items())}


def instance_group(inst: Instance) -> str:
    """``small`` for an object resting on a receptacle, ``furniture`` for one standing on the floor."""
    return "small" if inst.parent is not None else "furniture"


def category_group(world: World, category: str) -> str:
    """The group most instances of the category have in the world; the vocabulary's otherwise."""
    groups = [instance_group(i) for i in world.instances_of(category)]
    if groups:
        return max(GROUPS, key=lambda g: (groups.count(g), g == "furniture"))
    return "furniture" if category in PROCTHOR_FURNITURE_TYPES else "small"


@dataclass
class GroupScore:
    """Counts and rates for one group of categories."""

    anchors: int = 0
    instances: int = 0
    matched: int = 0
    seen_instances: int = 0
    seen_matched: int = 0
    error_2d: list[float] = field(default_factory=list)
    error_3d: list[float] = field(default_factory=list)

    @property
    def precision(self) -> float:
        return self.matched / self.anchors if self.anchors else float("nan")

    @property
    def recall(self) -> float:
        return self.matched / self.instances if self.instances else float("nan")

    @property
    def seen_recall(self) -> float:
        return self.seen_matched / self.seen_instances if self.seen_instances else float("nan")

    def merge(self, other: GroupScore) -> None:
        for name in ("anchors", "instances", "matched", "seen_instances", "seen_matched"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        self.error_2d += other.error_2d
        self.error_3d += other.error_3d

    def to_dict(self) -> dict[str, Any]:
        def mean(v: list[float]) -> float | None:
            return round(float(np.mean(v)), 4) if v else None

        return {
            "anchors": self.anchors,
            "instances": self.instances,
            "matched": self.matched,
            "precision": _round(self.precision),
            "recall": _round(self.recall),
            "seen_instances": self.seen_instances,
            "seen_recall": _round(self.seen_recall),
            "centroid_error_2d": mean(self.error_2d),
            "centroid_error_3d": mean(self.error_3d),
        }


@dataclass
class InstanceReport:
    """Per-group scores plus the unmatched items (for diagnosis)."""

    house: str
    groups: dict[str, GroupScore]
    missed: list[dict[str, Any]] = field(default_factory=list)  # ground-truth instances without a match
    false_positives: list[dict[str, Any]] = field(default_factory=list)

    def total(self) -> GroupScore:
        out = GroupScore()
        for g in self.groups.values():
            out.merge(g)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "house": self.house,
            **{g: s.to_dict() for g, s in self.groups.items()},
            "all": self.total().to_dict(),
            "missed": self.missed,
            "false_positives": self.false_positives,
        }


def ground_truth_objects(world: World) -> list[Instance]:
    """The object instances an ideal scene graph holds (floors and walls are structure, not anchors)."""
    return [inst for inst in world.instances if not inst.is_structure]


def evaluate_instances(
    graph: SceneGraph, world: World, match_distance: float = MATCH_DISTANCE, min_seen_pixels: int = 1
) -> InstanceReport:
    """Precision / recall / centroid error per group (module docstring)."""
    if not match_distance > 0:
        raise ValueError(f"match_distance must be > 0 m, got {match_distance}")
    if min_seen_pixels < 1:
        raise ValueError(f"min_seen_pixels must be >= 1, got {min_seen_pixels}")
    seen = {int(k): int(v) for k, v in graph.metadata.get("diagnostics", {}).get("seen_pixels", {}).items()}
    truth = ground_truth_objects(world)
    groups = {g: GroupScore() for g in GROUPS}
    report = InstanceReport(world.name, groups)
    categories = sorted({a.category for a in graph.anchors} | {t.category for t in truth})
    for category in categories:
        anchors = [a for a in graph.anchors if a.category == category]
        gts = [t for t in truth if t.category == category]
        pairs = _match(np.array([a.centroid for a in anchors]).reshape(-1, 3), gts, match_distance)
        matched_a = {i for i, _ in pairs}
        matched_t = {j for _, j in pairs}
        for i, j in pairs:
            g = groups[instance_group(gts[j])]
            g.error_2d.append(float(np.linalg.norm(anchors[i].centroid[:2] - gts[j].boxes[0, :2])))
            g.error_3d.append(float(np.linalg.norm(anchors[i].centroid - gts[j].boxes[0, :3])))
        for j, t in enumerate(gts):
            g = groups[instance_group(t)]
            g.instances += 1
            is_seen = seen.get(t.id, 0) >= min_seen_pixels
            g.seen_instances += is_seen
            if j in matched_t:
                g.matched += 1
                g.seen_matched += is_seen
            else:
                report.missed.append(
                    {
                        "id": t.id,
                        "category": category,
                        "group": instance_group(t),
                        "seen_pixels": seen.get(t.id, 0),
                        "position": _xy(t.boxes[0, :3]),
                    }
                )
        for i, a in enumerate(anchors):
            match = next((gts[j] for k, j in pairs if k == i), None)
            group = instance_group(match) if match is not None else category_group(world, category)
            groups[group].anchors += 1
            if i not in matched_a:
                report.false_positives.append(
                    {
                        "anchor": a.id,
                        "category": category,
                        "group": group,
                        "n_obs": a.n_obs,
                        "confidence": round(a.confidence, 3),
                        "position": _xy(a.centroid),
                    }
                )
    return report


def _match(pred: np.ndarray, truth: Sequence[Instance], gate: float) -> list[tuple[int, int]]:
    """One-to-one pairs (pred index, truth index), minimum total 2D centre distance, among the pairs whose
    centroid is within ``gate`` of the box centre or within SURFACE_TOLERANCE of the box footprint."""
    if len(pred) == 0 or len(truth) == 0:
        return []
    centres = np.array([t.boxes[0, :2] for t in truth])
    d = np.linalg.norm(pred[:, None, :2] - centres[None, :, :], axis=-1)
    inside = np.stack(
        [distance_to_footprint(t.boxes[0], pred[:, :2]) <= SURFACE_TOLERANCE for t in truth], axis=1
    )
    ok = (d <= gate) | inside
    rows, cols = linear_sum_assignment(np.where(ok, d, 1e6))
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if ok[r, c]]


def _xy(v: np.ndarray) -> list[float]:
    return [round(float(x), 2) for x in v[:2]]


def _round(x: float) -> float | None:
    return None if not np.isfinite(x) else round(float(x), 4)


# ---------------------------------------------------------------------------------------------------
# IGM


def near_mask(world: World, instances: Sequence[Instance], radius: float = P_RADIUS) -> np.ndarray:
    """(H, W) bool: cell centre within ``radius`` (2D) of the footprint of any of the instances."""
    centres = world.cell_centres().reshape(-1, 2)
    out = np.zeros(len(centres), dtype=bool)
    for inst in instances:
        out |= distance_to_footprint(inst.boxes[0], centres) <= radius
    return out.reshape(world.grid.shape)


def uniform_prior(world: World) -> np.ndarray:
    """Mass uniform over the house's floor cells (the uninformed baseline)."""
    floor = world.floor_mask.astype(np.float64)
    return floor / floor.sum()


def room_only_prior(world: World, target: str, embedder) -> tuple[np.ndarray, str]:
    """Mass uniform over the floor cells of the rooms whose type is most similar to the target (eq. 1)."""
    types = sorted({r.room_type for r in world.rooms})
    if not types:
        return uniform_prior(world), "none"
    sims = (
        embedder.embed([normalise_category(t) for t in types])
        @ embedder.embed([normalise_category(target)])[0]
    )
    best = types[int(np.argmax(sims))]
    centres = world.cell_centres()
    mask = np.zeros(world.grid.shape, dtype=bool)
    for room in world.rooms:
        if room.room_type == best:
            mask |= room.contains(centres.reshape(-1, 2)).reshape(mask.shape)
    mask &= world.floor_mask
    if not mask.any():
        return uniform_prior(world), best
    return mask / mask.sum(), best


def igm_modes(
    mass: np.ndarray, resolution: float, mode_radius: float = 0.5, mode_floor: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Modes of a mass field: (M, 2) (row, col) local maxima and their masses within ``mode_radius``,
    strongest first (module docstring)."""
    if mass.max() <= 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    peaks = (mass == ndimage.maximum_filter(mass, size=3, mode="constant", cval=-1.0)) & (
        mass >= mode_floor * mass.max()
    )
    r = max(1, int(round(mode_radius / resolution)))
    yy, xx = np.ogrid[-r : r + 1, -r : r + 1]
    disc = (yy**2 + xx**2 <= r * r).astype(np.float64)
    around = ndimage.convolve(mass, disc, mode="constant", cval=0.0)
    cells = np.argwhere(peaks)
    # A plateau gives adjacent equal maxima: keep the first of each 3x3-connected group.
    labels, n = ndimage.label(peaks, structure=np.ones((3, 3)))
    firsts = [np.argwhere(labels == k)[0] for k in range(1, n + 1)]
    cells = np.array(firsts, dtype=np.int64).reshape(-1, 2)
    strength = around[cells[:, 0], cells[:, 1]]
    order = np.argsort(-strength, kind="stable")
    return cells[order], strength[order]


def mode_rank(modes: np.ndarray, near: np.ndarray) -> int | None:
    """1-based rank of the first mode lying in ``near`` (None when none does)."""
    hits = np.flatnonzero(near[modes[:, 0], modes[:, 1]]) if len(modes) else np.zeros(0, dtype=int)
    return int(hits[0]) + 1 if len(hits) else None


@dataclass
class IgmScore:
    """One (house, target) evaluation; ``p_*`` are masses within 1 m of the target instances."""

    house: str
    target: str
    instances: int
    p_igm: float
    p_uniform: float
    p_room: float
    room_type: str
    rank: int | None
    modes: int
    p_igm_old: float | None = None  # relocation 1.0: old (time T) locations of the moved instances
    p_igm_new: float | None = None  # ... and their new (time t) locations
    p_uniform_new: float | None = None
    moved: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def evaluate_igm(
    graph: SceneGraph,
    world: World,
    target: str,
    embedder,
    grid=None,
    params=None,
    relocation_seed: int | None = 0,
) -> IgmScore:
    """P@1m and mode rank of the IGM for one target (module docstring); with ``relocation_seed`` set,
    also the masses on the old and new locations after relocation level 1.0 (``sim.change.relocate``)."""
    from igv.scene_graph.igm import build_igm

    instances = world.instances_of(target)
    if not instances:
        raise ValueError(f"target {target!r} has no instance in world {world.name!r}")
    grid = grid if grid is not None else world.grid
    if grid != world.grid:
        raise ValueError("evaluate_igm needs the world's grid (cell masks are computed on it)")
    mass = np.array(build_igm(graph, target, grid, embedder, params).mass())
    near = near_mask(world, instances)
    room_prior, room_type = room_only_prior(world, target, embedder)
    modes, _ = igm_modes(mass, grid.resolution)
    score = IgmScore(
        house=world.name,
        target=target,
        instances=len(instances),
        p_igm=float(mass[near].sum()),
        p_uniform=float(uniform_prior(world)[near].sum()),
        p_room=float(room_prior[near].sum()),
        room_type=room_type,
        rank=mode_rank(modes, near),
        modes=len(modes),
    )
    if relocation_seed is not None:
        from igv.sim.change import relocate

        world_t, moves = relocate(world, target, 1.0, relocation_seed)
        moved = [m for m in moves if not m.distractor]
        if moved:
            old = [world.instance(m.instance_id) for m in moved]
            new = [world_t.instance(m.instance_id) for m in moved]
            near_new = near_mask(world, new)
            score.moved = len(moved)
            score.p_igm_old = float(mass[near_mask(world, old)].sum())
            score.p_igm_new = float(mass[near_new].sum())
            score.p_uniform_new = float(uniform_prior(world)[near_new].sum())
    return score


def small_object_targets(world: World, categories: Sequence[str] | None = None) -> list[str]:
    """The benchmark's small-object target categories that rest on a receptacle in this world."""
    from igv.sim.episodes import TARGET_CATEGORIES

    wanted = categories or TARGET_CATEGORIES
    return [c for c in wanted if any(i.parent is not None for i in world.instances_of(c))]


def summarise_igm(scores: Sequence[IgmScore]) -> dict[str, Any]:
    """Means over (house, target) pairs: P@1m of IGM / uniform / room-only, their ratio, rank stats."""
    if not scores:
        return {}
    p = np.array([[s.p_igm, s.p_uniform, s.p_room] for s in scores])
    ranks = [s.rank for s in scores]
    found = [r for r in ranks if r is not None]
    out: dict[str, Any] = {
        "pairs": len(scores),
        "p_igm": round(float(p[:, 0].mean()), 4),
        "p_uniform": round(float(p[:, 1].mean()), 4),
        "p_room": round(float(p[:, 2].mean()), 4),
        "ratio_igm_uniform": round(float(p[:, 0].mean() / p[:, 1].mean()), 2),
        "ratio_room_uniform": round(float(p[:, 2].mean() / p[:, 1].mean()), 2),
        "median_pair_ratio": round(float(np.median(p[:, 0] / p[:, 1])), 2),
        "rank1": round(sum(r == 1 for r in found) / len(scores), 4),
        "rank_le3": round(sum(r <= 3 for r in found) / len(scores), 4),
        "median_rank": float(np.median(found)) if found else None,
        "mean_modes": round(float(np.mean([s.modes for s in scores])), 1),
    }
    moved = [s for s in scores if s.moved]
    if moved:
        out["relocation_1.0"] = {
            "pairs": len(moved),
            "p_igm_old": round(float(np.mean([s.p_igm_old for s in moved])), 4),
            "p_igm_new": round(float(np.mean([s.p_igm_new for s in moved])), 4),
            "p_uniform_new": round(float(np.mean([s.p_uniform_new for s in moved])), 4),
        }
    return out


__all__ = [
    "GROUPS",
    "GroupScore",
    "IgmScore",
    "InstanceReport",
    "SeenPixels",
    "evaluate_igm",
    "evaluate_instances",
    "igm_modes",
    "mode_rank",
    "near_mask",
    "room_only_prior",
    "small_object_targets",
    "summarise_igm",
    "uniform_prior",
]
