"""Temporal change: the world at execution time t, derived from the prior snapshot T (the house as loaded).

Target-category small objects are moved to other receptacles that can hold them, in the same room or
another one, at a relocation level (fraction of the movable target instances moved: 0, 0.5, 1.0).
Optionally, other small objects (distractors) move too, as often as objects move in the AI2-THOR
rearrangement data. Calibration (``change_calibration.json``, recomputed by ``igv sim calibrate``):

- distractor moves per room ~ the rearrangement histogram of moved objects per (single-room) episode
  (0..5 objects: 9.5 %, 20 %, 20 %, 20 %, 20 %, 10.4 %; mean 2.52 of ~12 listed);
- which distractors move: weighted by the per-category move rate in the data (pooled 0.208 when absent);
- a distractor changes receptacle with the data's fraction of moves that change height by > 0.1 m
  (0.565), otherwise it is re-placed on the same receptacle;
- a target always changes receptacle (that is what a relocation is); it leaves its room with probability
  ``p_other_room`` (default 0.5): iTHOR scenes are single rooms, so the data cannot calibrate this.

Plausibility of a destination (not the planner's prior): a receptacle category R may hold object
category C when ProcTHOR's generator placed C on R at least once (``receptacles.json``), and a room
may hold C unless the generator's placement annotations exclude C from that room type (value 0).
Only small objects (those resting on a receptacle) move; floor-standing instances of a target
category (a potted plant on the floor) stay in place. Every random choice draws from ``seed``.
"""

from __future__ import annotations

import gzip
import json
import math
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from igv.sim.geometry import box_footprint, footprints_overlap, make_box, points_in_polygon
from igv.sim.world import Instance, World

ROOM_PLACEMENT_KEY = {
    "Kitchen": "inKitchens",
    "LivingRoom": "inLivingRooms",
    "Bedroom": "inBedrooms",
    "Bathroom": "inBathrooms",
}
PLACEMENT_TRIES = 30  # random spots tried on one receptacle before trying the next
RELOCATION_LEVELS = (0.0, 0.5, 1.0)


@lru_cache(maxsize=1)
def load_calibration() -> dict[str, Any]:
    """The rearrangement statistics the change model uses (package data)."""
    return json.loads((resources.files("igv.sim") / "change_calibration.json").read_text(encoding="utf-8"))


def _load_json(path: Path) -> Any:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8") as f:
        return json.load(f)


@dataclass(frozen=True)
class PlacementRules:
    """Which receptacle categories and room types may hold an object category (ProcTHOR generator stats)."""

    receptacles: dict[str, dict[str, Any]]  # receptacle type -> object type -> {count, p}
    rooms: dict[str, dict[str, Any]]  # inKitchens/... -> object type -> 0/1/2 (or None)

    @classmethod
    def load(cls, folder: str | Path | None = None) -> PlacementRules:
        """From ``receptacles.json`` / ``placement-annotations.json`` in folder (the shared ProcTHOR data
        folder), or the bundled copies when folder is None."""
        if folder is None:
            base = Path(str(resources.files("igv") / "data" / "procthor"))
            return cls(_load_json(base / "receptacles.json.gz"), _load_json(base / "placement.json.gz"))
        folder = Path(folder)
        placement = _load_json(folder / "placement-annotations.json")
        return cls(
            _load_json(folder / "receptacles.json"), {k: placement[k] for k in ROOM_PLACEMENT_KEY.values()}
        )

    def receptacle_weight(self, receptacle: str, obj: str) -> float:
        entry = self.receptacles.get(receptacle, {}).get(obj)
        return float(entry["p"]) if entry and entry.get("count", 0) > 0 else 0.0

    def room_allows(self, room_type: str, obj: str) -> bool:
        key = ROOM_PLACEMENT_KEY.get(room_type)
        if key is None:
            return True
        value = self.rooms.get(key, {}).get(obj)
        return value is None or value > 0


@dataclass(frozen=True)
class ChangeModel:
    p_other_room: float = 0.5  # a relocated target leaves its room (not identifiable from the data)
    distractors: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.p_other_room <= 1.0:
            raise ValueError(f"p_other_room must be in [0, 1], got {self.p_other_room}")


@dataclass(frozen=True)
class Relocation:
    """One object moved between T and t (JSON-friendly via ``to_dict``)."""

    instance_id: int
    category: str
    name: str
    from_parent: int | None
    to_parent: int | None
    from_room: str | None
    to_room: str | None
    from_box: list[float] = field(default_factory=list)
    to_box: list[float] = field(default_factory=list)
    distractor: bool = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Relocation:
        return cls(**data)


def movable_instances(world: World, category: str) -> list[Instance]:
    """Small objects of a category: they rest on a receptacle and can be carried elsewhere."""
    return [inst for inst in world.instances if inst.category == category and inst.parent is not None]


def relocation_count(level: float, movable: int) -> int:
    """How many of ``movable`` instances a level moves (half rounds up, so level 0.5 of 1 moves it)."""
    if not 0.0 <= level <= 1.0:
        raise ValueError(f"relocation level must be in [0, 1], got {level}")
    return min(movable, int(math.floor(level * movable + 0.5)))


class _Placer:
    """Finds free spots on receptacle tops, tracking what has been placed so far."""

    def __init__(self, world: World, rules: PlacementRules, rng: np.random.Generator) -> None:
        self.world = world
        self.rules = rules
        self.rng = rng
        self.boxes = {inst.id: inst.boxes[0].copy() for inst in world.instances if not inst.is_structure}
        self.parent = {inst.id: inst.parent for inst in world.instances}
        self.room = {inst.id: inst.room for inst in world.instances}
        self.receptacles = [
            inst
            for inst in world.instances
            if not inst.is_structure and inst.parent is None and inst.category in rules.receptacles
        ]

    def candidates(
        self, inst: Instance, rooms: set[str | None] | None, exclude: int | None
    ) -> list[Instance]:
        out = []
        for rec in self.receptacles:
            if rec.id == exclude or (rooms is not None and rec.room not in rooms):
                continue
            if self.rules.receptacle_weight(rec.category, inst.category) <= 0:
                continue
            if rec.room is not None and not self.rules.room_allows(
                self.world.room(rec.room).room_type, inst.category
            ):
                continue
            out.append(rec)
        return out

    def place(self, inst: Instance, candidates: list[Instance]) -> tuple[Instance, np.ndarray] | None:
        """Try receptacles in a random order weighted by the generator's p; first free spot wins."""
        if not candidates:
            return None
        weights = np.array([self.rules.receptacle_weight(r.category, inst.category) for r in candidates])
        # Re-placing on the current receptacle (a distractor's slide) may lack a generator statistic.
        p = weights / weights.sum() if weights.sum() > 0 else None
        order = self.rng.choice(len(candidates), size=len(candidates), replace=False, p=p)
        for k in order:
            box = self._free_spot(inst, candidates[k])
            if box is not None:
                return candidates[k], box
        return None

    def _free_spot(self, inst: Instance, rec: Instance) -> np.ndarray | None:
        size = inst.boxes[0][3:6]
        rbox = self.boxes[rec.id]
        top = rbox[2] + 0.5 * rbox[5]
        siblings = [self.boxes[i] for i, p in self.parent.items() if p == rec.id and i != inst.id]
        half = 0.5 * rbox[3:5]
        c, s = math.cos(rbox[6]), math.sin(rbox[6])
        for _ in range(PLACEMENT_TRIES):
            yaw = rbox[6] + 0.5 * math.pi * int(self.rng.integers(4))
            local = self.rng.uniform(-half, half)
            centre = rbox[:2] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
            box = make_box(
                centre[0],
                centre[1],
                top + 0.5 * size[2],
                size[0],
                size[1],
                size[2],
                math.atan2(math.sin(yaw), math.cos(yaw)),
            )
            # The whole footprint on the receptacle, touching no other object resting there.
            if not points_in_polygon(box_footprint(rbox), box_footprint(box)).all():
                continue
            if any(footprints_overlap(box, other) for other in siblings):
                continue
            return box
        return None

    def commit(self, inst: Instance, rec: Instance, box: np.ndarray) -> None:
        self.boxes[inst.id] = box
        self.parent[inst.id] = rec.id
        self.room[inst.id] = rec.room


def relocate(
    world: World,
    target_category: str,
    level: float,
    seed: int,
    model: ChangeModel | None = None,
    rules: PlacementRules | None = None,
) -> tuple[World, list[Relocation]]:
    """The world at time t and the list of moves (targets first, then distractors).

    Raises ValueError when the level is outside [0, 1]. A target instance for which no receptacle in
    the house has a free spot stays put (it is then absent from the returned list).
    """
    model = model or ChangeModel()
    rules = rules or PlacementRules.load()
    rng = np.random.default_rng(seed)
    placer = _Placer(world, rules, rng)
    movable = movable_instances(world, target_category)
    count = relocation_count(level, len(movable))
    chosen = (
        [movable[i] for i in sorted(rng.choice(len(movable), size=count, replace=False))] if count else []
    )
    return _relocated(world, placer, chosen, {target_category}, model, rng)


def relocate_house(
    world: World,
    categories,
    level: float,
    seed: int,
    model: ChangeModel | None = None,
    rules: PlacementRules | None = None,
) -> tuple[World, list[Relocation]]:
    """One day of change in a lived-in home: every movable instance of ``categories`` (the categories the
    robot may be asked for) moves independently with probability ``level``, then distractors move as in
    ``relocate``. Unlike ``relocate`` (which moves the round(level * n) instances of *one* category that
    the next search looks for, so a single vase always moves at level 0.5), what the robot saw in an
    earlier search is still in place with probability 1 - level, and an object is still where it was at
    T after d such days with probability (1 - level)^d. Moves are ordered as chosen (by instance id)."""
    if not 0.0 <= level <= 1.0:
        raise ValueError(f"relocation level must be in [0, 1], got {level}")
    model = model or ChangeModel()
    rules = rules or PlacementRules.load()
    rng = np.random.default_rng(seed)
    placer = _Placer(world, rules, rng)
    wanted = set(categories)
    movable = [inst for inst in world.instances if inst.category in wanted and inst.parent is not None]
    chosen = [inst for inst, u in zip(movable, rng.random(len(movable)), strict=True) if u < level]
    return _relocated(world, placer, chosen, wanted, model, rng)


def _relocated(world, placer, chosen, targets: set[str], model, rng) -> tuple[World, list[Relocation]]:
    """Move ``chosen`` to other receptacles (another room with ``p_other_room``), then distractors of the
    categories outside ``targets``; the new world and the moves."""
    moves: list[Relocation] = []
    all_rooms = {room.id for room in world.rooms}
    for inst in chosen:
        other = rng.random() < model.p_other_room
        same, others = {inst.room}, all_rooms - {inst.room}
        first, second = (others, same) if other else (same, others)
        placed = placer.place(inst, placer.candidates(inst, first, exclude=inst.parent)) or placer.place(
            inst, placer.candidates(inst, second, exclude=inst.parent)
        )
        if placed is not None:
            moves.append(_move(placer, inst, *placed, distractor=False))
    if model.distractors:
        moves.extend(_move_distractors(world, placer, targets, rng))
    moved = {m.instance_id: m for m in moves}
    updated = [
        world.instance(i).moved_to(np.array(m.to_box), m.to_parent, m.to_room) for i, m in moved.items()
    ]
    return world.with_instances(updated, name=world.name), moves


def _move(placer: _Placer, inst: Instance, rec: Instance, box: np.ndarray, distractor: bool) -> Relocation:
    rel = Relocation(
        inst.id,
        inst.category,
        inst.name,
        placer.parent[inst.id],
        rec.id,
        placer.room[inst.id],
        rec.room,
        [float(v) for v in placer.boxes[inst.id]],
        [float(v) for v in box],
        distractor,
    )
    placer.commit(inst, rec, box)
    return rel


def _move_distractors(
    world: World, placer: _Placer, targets: set[str], rng: np.random.Generator
) -> list[Relocation]:
    calibration = load_calibration()
    hist = np.array(calibration["moved_per_episode_histogram"], dtype=np.float64)
    rates = calibration["category_move_rate"]
    pooled = calibration["moved_fraction_of_listed"]
    change_receptacle = calibration["changes_receptacle_fraction"]
    moves = []
    for room in world.rooms:
        pool = [
            inst
            for inst in world.instances
            if inst.parent is not None and inst.room == room.id and inst.category not in targets
        ]
        k = min(len(pool), int(rng.choice(len(hist), p=hist / hist.sum())))
        if k == 0:
            continue
        weights = np.array([rates.get(inst.category, pooled) for inst in pool])
        for i in rng.choice(len(pool), size=k, replace=False, p=weights / weights.sum()):
            inst = pool[int(i)]
            if rng.random() < change_receptacle:
                cands = placer.candidates(inst, {room.id}, exclude=placer.parent[inst.id])
            else:
                cands = [world.instance(placer.parent[inst.id])]
            placed = placer.place(inst, cands)
            if placed is not None:
                moves.append(_move(placer, inst, *placed, distractor=True))
    return moves
