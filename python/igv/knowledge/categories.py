"""Category names as natural words, and the vocabulary the offline knowledge stage ranks over.

Datasets name categories in code style ("HousePlant", "TVStand", "dining-table"); text embedders were
trained on natural language, so every category is passed through :func:`normalise_category` before it
meets an embedder (``TextEmbedder.embed_categories`` does this).

The default :class:`Vocabulary` lists the category names of the ProcTHOR asset database
(``procthor/asset-database.json``, its ``objectType`` keys) split by hand into furniture (large
receptacles / anchors that small objects rest on or next to), small movable objects, and structural
parts of the house (doors, windows, switches, wall-mounted holders) that are never prompt material. Only
the *names* are taken from the dataset; the placement statistics (``receptacles.json``,
``placement-annotations.json``) are deliberately not used, because they are the generator's own priors
and using them as the planner's knowledge would be circular. Room types are the four ProcTHOR room types.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType

# Names whose mechanical CamelCase split is wrong or unnatural. Keys are compared case-sensitively on the
# raw name, before any splitting.
CATEGORY_EXCEPTIONS: Mapping[str, str] = MappingProxyType(
    {
        "TVStand": "tv stand",
        "TV": "tv",
        "CD": "cd",
        "ArmChair": "armchair",
        "CounterTop": "countertop",
        "BasketBall": "basketball",
        "KeyChain": "keychain",
        "TableTopDecor": "tabletop decor",
        "Desktop": "desktop computer",  # ProcTHOR's "Desktop" is a desktop computer, not a desk surface
        "LivingRoom": "living room",
    }
)  # read-only: normalise_category caches its results

_ACRONYM_BOUNDARY = re.compile(r"(?<=[A-Z])(?=[A-Z][a-z])")  # "TVStand" -> "TV|Stand"
_LOWER_UPPER_BOUNDARY = re.compile(r"(?<=[a-z])(?=[A-Z])")  # "HousePlant" -> "House|Plant"
_DIGIT_BOUNDARY = re.compile(r"(?<=[A-Za-z])(?=[0-9])|(?<=[0-9])(?=[A-Za-z])")  # "Shelf2" -> "Shelf|2"
_SEPARATORS = re.compile(r"[_\-/.\s]+")


def normalise_category(name: str) -> str:
    """Turn a dataset category name into lower-case natural words.

    ``"HousePlant" -> "house plant"``, ``"TVStand" -> "tv stand"``, ``"dining-table" -> "dining table"``,
    ``"Shelf2" -> "shelf 2"``, ``"potted_plant" -> "potted plant"``. Names in :data:`CATEGORY_EXCEPTIONS`
    map to their table entry. Already-natural names are returned unchanged (lower-cased, single-spaced).
    """
    if not isinstance(name, str):
        raise TypeError(f"category name must be a str, got {type(name).__name__}: {name!r}")
    stripped = name.strip()
    if not stripped:
        raise ValueError(f"category name must be non-empty, got {name!r}")
    return _normalised(stripped)


@lru_cache(maxsize=4096)
def _normalised(stripped: str) -> str:
    # Cached: the simulated perception names every visible instance on every step.
    if stripped in CATEGORY_EXCEPTIONS:
        return CATEGORY_EXCEPTIONS[stripped]
    words = []
    for part in _SEPARATORS.split(stripped):
        if not part:
            continue
        if part in CATEGORY_EXCEPTIONS:
            words.append(CATEGORY_EXCEPTIONS[part])
            continue
        part = _ACRONYM_BOUNDARY.sub(" ", part)
        part = _LOWER_UPPER_BOUNDARY.sub(" ", part)
        part = _DIGIT_BOUNDARY.sub(" ", part)
        words.append(part.lower())
    return " ".join(" ".join(words).split())


PROCTHOR_ROOM_TYPES: tuple[str, ...] = ("Bedroom", "Kitchen", "LivingRoom", "Bathroom")

PROCTHOR_FURNITURE_TYPES: tuple[str, ...] = (
    "ArmChair",
    "Bed",
    "Cart",
    "Chair",
    "ClothesDryer",
    "CoffeeTable",
    "CounterTop",
    "Desk",
    "DiningTable",
    "DogBed",
    "Dresser",
    "Footstool",
    "Fridge",
    "Ottoman",
    "Safe",
    "ShelvingUnit",
    "SideTable",
    "Sink",
    "Sofa",
    "Stool",
    "TVStand",
    "Toilet",
    "WashingMachine",
)

PROCTHOR_OBJECT_TYPES: tuple[str, ...] = (
    "AlarmClock",
    "AluminumFoil",
    "Apple",
    "BaseballBat",
    "BasketBall",
    "Book",
    "Boots",
    "Bottle",
    "Bowl",
    "Box",
    "Bread",
    "ButterKnife",
    "CD",
    "Candle",
    "CellPhone",
    "Cloth",
    "CoffeeMachine",
    "CreditCard",
    "Cup",
    "DeskLamp",
    "Desktop",
    "DishSponge",
    "Dumbbell",
    "Egg",
    "FloorLamp",
    "Fork",
    "GarbageBag",
    "GarbageCan",
    "HandTowel",
    "HousePlant",
    "Kettle",
    "KeyChain",
    "Knife",
    "Ladle",
    "Laptop",
    "LaundryHamper",
    "Lettuce",
    "Microwave",
    "Mug",
    "Newspaper",
    "Painting",
    "Pan",
    "PaperTowelRoll",
    "Pen",
    "Pencil",
    "PepperShaker",
    "Pillow",
    "Plate",
    "Plunger",
    "Pot",
    "Potato",
    "RemoteControl",
    "RoomDecor",
    "SaltShaker",
    "ScrubBrush",
    "SoapBar",
    "SoapBottle",
    "Spatula",
    "Spoon",
    "SprayBottle",
    "Statue",
    "TableTopDecor",
    "TeddyBear",
    "Television",
    "TennisRacket",
    "TissueBox",
    "Toaster",
    "ToiletPaper",
    "Tomato",
    "Towel",
    "VacuumCleaner",
    "Vase",
    "Watch",
    "WateringCan",
    "WineBottle",
)

# Parts of the building, never prompt material (kept so the split provably covers the asset database).
PROCTHOR_STRUCTURAL_TYPES: tuple[str, ...] = (
    "Blinds",
    "Doorframe",
    "Doorway",
    "Faucet",
    "HandTowelHolder",
    "LightSwitch",
    "ShowerCurtain",
    "ShowerHead",
    "ToiletPaperHanger",
    "TowelHolder",
    "Window",
)


@dataclass(frozen=True)
class Vocabulary:
    """Room, furniture and object words (already normalised) that offline knowledge is ranked over."""

    rooms: tuple[str, ...]
    furniture: tuple[str, ...]
    objects: tuple[str, ...]

    def __post_init__(self) -> None:
        for field_name in ("rooms", "furniture", "objects"):
            words = getattr(self, field_name)
            if len(words) == 0:
                raise ValueError(f"vocabulary field {field_name!r} must be non-empty")
            normalised = tuple(dict.fromkeys(normalise_category(w) for w in words))
            object.__setattr__(self, field_name, normalised)

    @classmethod
    def default(cls) -> Vocabulary:
        """The ProcTHOR category names (see the module docstring for provenance)."""
        return cls(
            rooms=PROCTHOR_ROOM_TYPES, furniture=PROCTHOR_FURNITURE_TYPES, objects=PROCTHOR_OBJECT_TYPES
        )

    @classmethod
    def from_json(cls, path: str | Path) -> Vocabulary:
        """Read ``{"rooms": [...], "furniture": [...], "objects": [...]}`` (lists of category names)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from exc
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a JSON object with rooms/furniture/objects")
        fields = {}
        for key in ("rooms", "furniture", "objects"):
            value = data.get(key)
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise ValueError(f"{path}: field {key!r} must be a list of strings, got {value!r}")
            fields[key] = tuple(value)
        try:
            return cls(**fields)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from exc
