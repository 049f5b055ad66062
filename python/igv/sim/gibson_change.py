"""Temporal change for Gibson worlds: small objects relocate onto other supports of a plausible kind.

The Gibson maps are a single snapshot: nothing in them says how objects move. The model is therefore the
ProcTHOR change model (``change.relocate``, the same code) with what the Gibson data can supply and the
ProcTHOR statistics translated to Gibson's label set, stated here rather than invented:

- **What moves.** The movable target categories are the small objects of the label set that people
  carry around: ``Book``, ``Clock``, ``Vase``, ``Cup``, ``Bottle`` (:data:`GIBSON_TARGET_CATEGORIES`). A
  ``Television`` rests on a support but is not moved; furniture and potted plants stand on the floor and
  stay (as floor-standing instances do in the ProcTHOR model).
- **Where it can go.** Supports come from the map (``gibson.py``: vertical/footprint adjacency of a small
  object's mask to a labelled receptacle, else an explicit unlabelled ``Furniture`` support). A relocated
  target goes to another support; the support kinds that may hold an object category, and the weights of
  the random choice among them, are ProcTHOR's generator statistics (``receptacles.json``: P(object type |
  receptacle type)) pooled over a hand-made type correspondence (:data:`RECEPTACLE_TYPES`,
  :data:`OBJECT_TYPES`): a Gibson ``Furniture`` support is one of the ProcTHOR receptacle types that have
  no Gibson label (counter top, shelving unit, side table, dresser, desk, coffee table, TV stand), so
  its weight pools their counts; ``Clock -> AlarmClock``, ``Cup -> Cup + Mug``, ``Bottle -> Bottle +
  WineBottle``. This is plausibility (which kinds of surface hold a vase), the same role these statistics
  play for ProcTHOR, not the planner's knowledge.
- **Rooms.** Gibson maps carry no room labels, so the destination is any plausible support in the house
  (the ProcTHOR model's same-room / other-room coin, ``p_other_room``, is not used: it is not calibrated
  there either). Moves therefore mostly leave the room, in proportion to the supports elsewhere.
- **Distractors.** The ProcTHOR model moves non-target objects per room at the rate of the AI2-THOR
  rearrangement data; without rooms and with 0-20 small objects per Gibson house, no distractor moves.

Every random choice draws from the episode's seed (through ``change.relocate``).
"""

from __future__ import annotations

from functools import lru_cache

from igv.sim.change import ChangeModel, PlacementRules, Relocation, relocate
from igv.sim.gibson import SUPPORT_CATEGORY
from igv.sim.world import World

GIBSON_TARGET_CATEGORIES = ("Book", "Clock", "Vase", "Cup", "Bottle")
# Gibson support category -> the ProcTHOR receptacle types it stands for.
RECEPTACLE_TYPES: dict[str, tuple[str, ...]] = {
    "Chair": ("Chair", "ArmChair"),
    "Sofa": ("Sofa",),
    "Bed": ("Bed",),
    "Toilet": ("Toilet",),
    "DiningTable": ("DiningTable",),
    "Sink": ("Sink",),
    SUPPORT_CATEGORY: (
        "CounterTop",
        "ShelvingUnit",
        "SideTable",
        "Dresser",
        "Desk",
        "CoffeeTable",
        "TVStand",
    ),
}
# Gibson object category -> the ProcTHOR object types it stands for.
OBJECT_TYPES: dict[str, tuple[str, ...]] = {
    "Book": ("Book",),
    "Clock": ("AlarmClock",),
    "Vase": ("Vase",),
    "Cup": ("Cup", "Mug"),
    "Bottle": ("Bottle", "WineBottle"),
    "Television": ("Television",),
}
GIBSON_CHANGE_MODEL = ChangeModel(p_other_room=0.0, distractors=False)


def translate_rules(procthor: PlacementRules) -> PlacementRules:
    """Gibson placement rules from ProcTHOR's: for a Gibson support R and object O, count = the summed
    counts of O's types on R's types, p = that count over all objects placed on R's types."""
    table: dict[str, dict[str, dict[str, float]]] = {}
    for support, r_types in RECEPTACLE_TYPES.items():
        stats = [procthor.receptacles.get(r, {}) for r in r_types]
        total = sum(float(e.get("count", 0)) for s in stats for e in s.values())
        entry = {}
        for obj, o_types in OBJECT_TYPES.items():
            count = sum(float(s[o].get("count", 0)) for s in stats for o in o_types if o in s)
            if count > 0 and total > 0:
                entry[obj] = {"count": count, "p": count / total}
        table[support] = entry
    return PlacementRules(receptacles=table, rooms={})


@lru_cache(maxsize=1)
def gibson_placement_rules() -> PlacementRules:
    """:func:`translate_rules` of the bundled ProcTHOR statistics (cached)."""
    return translate_rules(PlacementRules.load())


def relocate_gibson(
    world: World, target_category: str, level: float, seed: int
) -> tuple[World, list[Relocation]]:
    """The Gibson world at t and the moves (``change.relocate`` with the Gibson rules and model)."""
    return relocate(world, target_category, level, seed, GIBSON_CHANGE_MODEL, gibson_placement_rules())
