"""Which object categories a perception model plausibly mistakes for one another.

Used by the simulated backends: the caption scorer's confusion noise names a visible object as a
confusable category, and the simulated detector's false positives fire on confusable objects. The groups
are hand-made from the ProcTHOR object types by shape and appearance at robot-camera resolution
(documented table, not learned): small vessels, bottles, fruit-sized round things, flat hand-held things,
screens, seating, soft things, tables, storage furniture, cookware, cutlery, lamps.
"""

from __future__ import annotations

from functools import cache

from igv.knowledge.categories import normalise_category

CONFUSION_GROUPS: tuple[tuple[str, ...], ...] = (
    ("Vase", "Bottle", "Statue", "TableTopDecor", "HousePlant"),  # upright decorative objects on surfaces
    ("Bottle", "WineBottle", "SoapBottle", "SprayBottle", "Vase"),  # bottles
    ("Cup", "Mug", "Bowl"),  # small open vessels
    ("Bowl", "Plate"),
    ("Apple", "Tomato", "Potato", "Egg"),  # small round food
    ("CellPhone", "RemoteControl", "CreditCard", "KeyChain"),  # flat hand-held things
    ("AlarmClock", "Watch"),
    ("Book", "Newspaper", "Laptop"),  # flat rectangles lying on surfaces
    ("Television", "Laptop", "Painting", "Desktop"),  # dark rectangles / screens
    ("Sofa", "ArmChair"),
    ("ArmChair", "Chair", "Stool"),
    ("Pillow", "TeddyBear", "Cloth"),  # soft things
    ("Towel", "HandTowel", "Cloth"),
    ("SideTable", "CoffeeTable", "Desk", "DiningTable"),  # tables
    ("Dresser", "ShelvingUnit", "TVStand"),  # storage furniture
    ("Pan", "Pot", "Kettle"),  # cookware
    ("Knife", "ButterKnife", "Fork", "Spoon", "Spatula", "Ladle"),  # cutlery
    ("Pen", "Pencil"),
    ("FloorLamp", "DeskLamp"),
    ("GarbageCan", "LaundryHamper"),
    ("Microwave", "Toaster", "CoffeeMachine"),
)


@cache
def _table() -> dict[str, tuple[str, ...]]:
    table: dict[str, set[str]] = {}
    for group in CONFUSION_GROUPS:
        names = [normalise_category(c) for c in group]
        for name in names:
            table.setdefault(name, set()).update(n for n in names if n != name)
    return {name: tuple(sorted(others)) for name, others in table.items()}


def confusable_with(category: str) -> tuple[str, ...]:
    """Normalised names confusable with ``category`` (any naming style), sorted; () if none."""
    return _table().get(normalise_category(category), ())


def are_confusable(a: str, b: str) -> bool:
    """Whether two categories (any naming style) share a confusion group."""
    return normalise_category(b) in confusable_with(a)
