"""Seeded ObjectNav episodes with temporal change, saved as habitat-like JSON.

An episode fixes the house, the target category, the relocations that turn the prior snapshot T into
the world at t, and a start pose: a navigable cell from which the goal region at t (``metrics.py``) is
reachable at a geodesic distance of at least ``MIN_GEODESIC``. Positions are in our z-up world frame;
``start_rotation`` is the habitat-style quaternion [x, y, z, w] of the yaw about +z.
"""

from __future__ import annotations

import gzip
import json
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from igv.core.observation import CameraConfig
from igv.sim.change import ChangeModel, PlacementRules, Relocation, relocate
from igv.sim.geometry import distance_to_footprint
from igv.sim.metrics import goal_distance_field
from igv.sim.world import FLOOR, World

# Small objects the benchmark searches for: the paper's ObjectNav-style targets that ProcTHOR places on
# receptacles (statues, vases, plants, laptops, books, clocks, toys, and a few other common ones). An
# episode only uses those present in its house.
TARGET_CATEGORIES = (
    "AlarmClock",
    "Book",
    "Bowl",
    "Candle",
    "CellPhone",
    "HousePlant",
    "Laptop",
    "Mug",
    "RemoteControl",
    "Statue",
    "TeddyBear",
    "Vase",
)
MIN_GEODESIC = 1.0  # metres from the start to the goal region
EPISODES_FORMAT = "igv-objectnav-episodes"
EPISODES_VERSION = 1


class EpisodeError(ValueError):
    """An episode that cannot be run in its world (the message says why)."""


@dataclass
class Episode:
    episode_id: str
    house: str  # World.name (ProcTHOR house id)
    start_position: list[float]  # [x, y, z] metres, z = 0 (floor)
    start_rotation: list[float]  # quaternion [x, y, z, w] about +z
    object_category: str
    relocation_level: float = 0.0
    seed: int = 0
    relocations: list[dict[str, Any]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)  # geodesic_distance, euclidean_distance, ...

    @property
    def start_yaw(self) -> float:
        x, y, z, w = self.start_rotation
        return 2.0 * math.atan2(z, w)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "episode") -> Episode:
        """The episode of a JSON object; EpisodeError naming ``where`` and the field when one is wrong."""
        if not isinstance(data, dict):
            raise EpisodeError(f"{where}: expected an episode object, got {type(data).__name__}")
        required = ("episode_id", "house", "start_position", "start_rotation", "object_category")
        missing = [k for k in required if k not in data]
        if missing:
            raise EpisodeError(f"{where}: missing field(s) {missing}")
        if "episode_id" in data and isinstance(data["episode_id"], str | int):
            where = f"{where} (id {data['episode_id']!r})"
        for key in ("episode_id", "house", "object_category"):
            if not isinstance(data[key], str) or not data[key]:
                raise EpisodeError(f"{where}: field {key!r} must be a non-empty string, got {data[key]!r}")
        _finite_list(data["start_position"], 3, "start_position", where)
        rotation = _finite_list(data["start_rotation"], 4, "start_rotation", where)
        if not any(rotation):
            raise EpisodeError(f"{where}: field 'start_rotation' is the zero quaternion")
        level = data.get("relocation_level", 0.0)
        if isinstance(level, bool) or not isinstance(level, int | float) or not 0.0 <= level <= 1.0:
            raise EpisodeError(f"{where}: field 'relocation_level' must be a number in [0, 1], got {level!r}")
        seed = data.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise EpisodeError(f"{where}: field 'seed' must be an integer, got {seed!r}")
        relocations = data.get("relocations", [])
        if not isinstance(relocations, list) or not all(isinstance(r, dict) for r in relocations):
            raise EpisodeError(f"{where}: field 'relocations' must be a list of objects")
        if not isinstance(data.get("info", {}), dict):
            raise EpisodeError(f"{where}: field 'info' must be an object")
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in data.items() if k in known})


def _finite_list(value: Any, length: int, key: str, where: str) -> list[float]:
    ok = isinstance(value, list) and len(value) == length
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok or not all(math.isfinite(v) for v in value):
        raise EpisodeError(f"{where}: field {key!r} must be {length} finite numbers, got {value!r}")
    return [float(v) for v in value]


def yaw_quaternion(yaw: float) -> list[float]:
    return [0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)]


def apply_relocations(world_T: World, relocations: Sequence[dict[str, Any]]) -> World:
    """The world at t from the prior snapshot and an episode's recorded moves."""
    moved = []
    for k, data in enumerate(relocations):
        rel = Relocation.from_dict(data) if isinstance(data, dict) else data
        try:
            inst = world_T.instance(rel.instance_id)
        except KeyError as exc:
            raise EpisodeError(f"relocations[{k}]: {exc.args[0]}") from None
        if inst.category != rel.category:
            raise EpisodeError(
                f"relocations[{k}]: instance {rel.instance_id} is a {inst.category}, "
                f"the episode says {rel.category} (episode made for another house?)"
            )
        moved.append(inst.moved_to(np.array(rel.to_box), rel.to_parent, rel.to_room))
    return world_T.with_instances(moved)


def validate_episode(
    world_T: World,
    world_t: World,
    episode: Episode,
    camera: CameraConfig | None = None,
    reachable: bool = True,
) -> float:
    """Check an episode can be run; returns the geodesic distance start -> goal region at t.

    Raises EpisodeError, naming the episode and the field, when the target category is not one of the
    house's or has no instance, the start is not finite, off the map or not on a navigable cell (naming
    the nearest obstacle), or (``reachable``; the costly check) the goal region is unreachable from the
    start. Without ``reachable`` the return value is NaN.
    """
    camera = camera or CameraConfig()
    name = f"episode {episode.episode_id}"
    category = episode.object_category
    if world_T.find_category_id(category) is None:
        raise EpisodeError(
            f"{name}: object_category {category!r} has no instance in house {world_T.name!r}: it is not "
            f"one of its categories (present: {', '.join(world_T.present_categories())})"
        )
    if not world_t.instances_of(category):
        raise EpisodeError(f"{name}: object_category {category!r} has no instance in house {world_t.name!r}")
    xy = np.asarray(episode.start_position[:2], dtype=np.float64)
    if not np.isfinite(xy).all():
        raise EpisodeError(f"{name}: start_position {list(episode.start_position)} is not finite")
    if not world_t.grid.contains_world(float(xy[0]), float(xy[1])):
        raise EpisodeError(
            f"{name}: start_position ({xy[0]:.2f}, {xy[1]:.2f}) is off the map of house {world_t.name!r}"
        )
    if not world_t.is_navigable(xy):
        raise EpisodeError(
            f"{name}: start_position ({xy[0]:.2f}, {xy[1]:.2f}) is not navigable "
            f"({_obstacle_near(world_t, xy)})"
        )
    if not reachable:
        return math.nan
    field_t = goal_distance_field(world_t, episode.object_category, camera.mount_height)
    row, col = world_t.world_to_cells(xy)[0]
    distance = float(field_t[row, col])
    if not math.isfinite(distance):
        raise EpisodeError(
            f"{name}: no {episode.object_category} can be reached and seen "
            f"from the start_position ({xy[0]:.2f}, {xy[1]:.2f})"
        )
    return distance


def check_episodes(
    episodes: Sequence[Episode],
    world_of: Callable[[str], World],
    source: str,
    camera: CameraConfig | None = None,
    reachable: bool = False,
) -> None:
    """Refuse a set of episodes before anything runs: EpisodeError naming ``source`` (the file), the
    episode and the field of the first episode that cannot run in its house.

    ``world_of(house)`` is the house at T (a LookupError or ValueError when there is no such house).
    Each episode's relocations must apply to it and :func:`validate_episode` must pass (the reachability
    check only with ``reachable``: it takes a goal-distance field per episode)."""
    worlds: dict[str, World | BaseException] = {}
    for k, episode in enumerate(episodes):
        where = f"{source}: episodes[{k}] (id {episode.episode_id!r})"
        if episode.house not in worlds:
            try:
                worlds[episode.house] = world_of(episode.house)
            except (LookupError, ValueError) as exc:
                worlds[episode.house] = exc
        world_T = worlds[episode.house]
        if isinstance(world_T, BaseException):
            raise EpisodeError(f"{where}: house {episode.house!r} cannot be loaded: {world_T}")
        try:
            world_t = apply_relocations(world_T, episode.relocations)
        except (EpisodeError, KeyError, TypeError, ValueError) as exc:
            message = exc.args[0] if exc.args else type(exc).__name__
            raise EpisodeError(f"{where}: {message}") from exc
        try:
            validate_episode(world_T, world_t, episode, camera, reachable=reachable)
        except EpisodeError as exc:
            message = str(exc).removeprefix(f"episode {episode.episode_id}: ")
            raise EpisodeError(f"{where}: {message}") from exc


def _obstacle_near(world: World, xy: np.ndarray) -> str:
    best, best_d = None, math.inf
    for inst in world.instances:
        if inst.category == FLOOR:
            continue
        for box in inst.boxes:
            d = float(distance_to_footprint(box, xy[None, :])[0])
            if d < best_d and box[2] - 0.5 * box[5] < world.navigation.robot_height:
                best, best_d = inst, d
    if best is not None and best_d < world.navigation.robot_radius:
        return (
            f"{best_d:.2f} m from {best.category} instance {best.id} ({best.name}), robot radius "
            f"{world.navigation.robot_radius} m"
        )
    if world.room_at(xy) is None:
        return "outside every room"
    return "off the floor"


def generate_episodes(
    worlds: Sequence[World],
    count: int,
    relocation: float,
    seed: int,
    categories: Sequence[str] = TARGET_CATEGORIES,
    camera: CameraConfig | None = None,
    model: ChangeModel | None = None,
    rules: PlacementRules | None = None,
    max_tries: int = 20,
) -> list[Episode]:
    """``count`` episodes spread round-robin over the worlds; episode k draws from seed (seed, k).

    A house that cannot host an episode (no target category, or no start with a reachable target in
    ``max_tries`` draws) is dropped with a warning and its slot goes to the next house in the cycle,
    so one odd house does not stop a 300-episode benchmark. EpisodeError only when no house is usable.
    """
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    if not worlds:
        raise ValueError("generate_episodes: no worlds")
    camera = camera or CameraConfig()
    rules = rules or PlacementRules.load()
    unusable: dict[int, str] = {}
    episodes = []
    for k in range(count):
        episode = None
        for i in (w % len(worlds) for w in range(k, k + len(worlds))):
            if i in unusable:
                continue
            draw = (k, relocation, seed, categories, camera, model, rules, max_tries)
            episode, why = _draw_episode(worlds[i], *draw)
            if episode is not None:
                break
            unusable[i] = why
            warnings.warn(f"{why}; house skipped", stacklevel=2)
        if episode is None:
            raise EpisodeError("no house can host an episode: " + "; ".join(unusable.values()))
        episodes.append(episode)
    return episodes


def _draw_episode(
    world: World,
    k: int,
    relocation: float,
    seed: int,
    categories: Sequence[str],
    camera: CameraConfig,
    model: ChangeModel | None,
    rules: PlacementRules,
    max_tries: int,
) -> tuple[Episode | None, str]:
    """Episode k in this house, or (None, why not)."""
    rng = np.random.default_rng([seed, k])
    present = [c for c in categories if world.instances_of(c)]
    if not present:
        return None, f"house {world.name!r} has none of the target categories {list(categories)}"
    for _ in range(max_tries):
        category = present[int(rng.integers(len(present)))]
        change_seed = int(rng.integers(2**31))
        world_t, moves = relocate(world, category, relocation, change_seed, model, rules)
        field_t = goal_distance_field(world_t, category, camera.mount_height)
        candidates = np.argwhere(np.isfinite(field_t) & (field_t >= MIN_GEODESIC) & world_t.navigable)
        if len(candidates) == 0:
            continue
        row, col = candidates[int(rng.integers(len(candidates)))]
        xy = world_t.grid.cell_to_world(np.array([[row, col]], dtype=np.int32))[0]
        yaw = float(rng.uniform(-math.pi, math.pi))
        targets = world_t.instances_of(category)
        return (
            Episode(
                episode_id=f"{world.name}-{seed}-{k}",
                house=world.name,
                start_position=[float(xy[0]), float(xy[1]), 0.0],
                start_rotation=yaw_quaternion(yaw),
                object_category=category,
                relocation_level=float(relocation),
                seed=change_seed,
                relocations=[m.to_dict() for m in moves],
                info={
                    "geodesic_distance": float(field_t[row, col]),
                    "euclidean_distance": float(
                        min(distance_to_footprint(t.boxes[0], xy[None, :])[0] for t in targets)
                    ),
                    "start_room": world_t.room_at(xy),
                    "target_instances": [t.id for t in targets],
                    "relocated_targets": sum(1 for m in moves if not m.distractor),
                    "distractor_moves": sum(1 for m in moves if m.distractor),
                },
            ),
            "",
        )
    return None, f"house {world.name!r}: no start with a reachable target after {max_tries} tries"


def save_episodes(episodes: Sequence[Episode], path: str | Path, houses: str = "") -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "format": EPISODES_FORMAT,
        "version": EPISODES_VERSION,
        "houses": houses,
        "episodes": [e.to_dict() for e in episodes],
    }
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return path


def load_episodes(path: str | Path) -> list[Episode]:
    """The episodes of an episodes JSON (``save_episodes``); EpisodeError naming the file, the episode
    and the field when it is not one, or holds no episode. Whether the episodes fit their houses is
    :func:`check_episodes`' job. A name ending in ``.gz`` is read through gzip (the committed records
    under docs/results keep their episodes so)."""
    path = Path(path)
    if path.is_dir():
        raise EpisodeError(f"{path}: a folder, not an episodes JSON file")
    try:
        raw = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
        data = json.loads(raw.decode("utf-8"))
    except json.JSONDecodeError as exc:
        raise EpisodeError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
    except UnicodeDecodeError as exc:
        raise EpisodeError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from exc
    except (gzip.BadGzipFile, EOFError) as exc:
        raise EpisodeError(f"{path}: not a gzip file ({exc})") from exc
    if not isinstance(data, dict) or data.get("format") != EPISODES_FORMAT:
        raise EpisodeError(f"{path}: not an {EPISODES_FORMAT} file (field 'format')")
    if data.get("version") != EPISODES_VERSION:
        raise EpisodeError(f"{path}: version {data.get('version')!r}, this code reads {EPISODES_VERSION}")
    if "episodes" not in data:
        raise EpisodeError(f"{path}: missing field 'episodes' (the list of episodes)")
    if not isinstance(data["episodes"], list):
        raise EpisodeError(f"{path}: field 'episodes' must be a list, got {type(data['episodes']).__name__}")
    if not data["episodes"]:
        raise EpisodeError(f"{path}: field 'episodes' is empty (no episode to run)")
    return [Episode.from_dict(e, where=f"{path}: episodes[{i}]") for i, e in enumerate(data["episodes"])]
