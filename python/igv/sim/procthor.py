"""ProcTHOR houses -> box worlds.

Frame. ProcTHOR (Unity) is y-up and left-handed with the floor in the (x, z) plane. Our world is z-up and
right-handed: world (x, y, z) = ProcTHOR (x, z, y). Swapping two axes flips handedness, so a Unity rotation
of theta degrees about +y (which turns the object's local +z towards +x, clockwise seen from above)
is a rotation of -theta in our counter-clockwise yaw: ``yaw = -radians(rotation.y)``. The object's local x
axis (boundingBox.x) then points at angle yaw, its local z axis (boundingBox.z) becomes the box's y extent.
``tests/python/test_sim_procthor.py`` checks this on real houses: with this sign the chairs ProcTHOR turns
by odd angles stay inside their rooms and off their tables; with the opposite sign they do not.

Positions. ``position`` is the centre of the object's bounding box (floor objects have position.y equal
to half their height in every house of houses_dev/houses_train), so a box is centred at the position.
Small objects listed in a receptacle's ``children`` rest on it (the support relation). A child whose box
starts inside its parent (a book on a shelf of a ShelvingUnit, an egg in a Fridge) would be hidden in
the parent's solid box, so it is lifted onto the parent's top surface, keeping its (x, y).

Walls. Each room lists its own walls and the exterior repeats the outer ones, so wall segments are
de-duplicated; door and window ``holePolygon`` rectangles (metres along the wall from its first polygon
vertex, and heights) are cut out of every wall panel lying on the same line, so a doorway is open from
the floor to the door top on both rooms' walls. Doors are treated as open; walls are 0.1 m thick boxes
centred on the wall line, so an object placed against a wall plane (a painting, a shelf's back) is pushed
out by up to half that thickness, with its children (``_out_of_walls``).
"""

from __future__ import annotations

import gzip
import json
import math
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from igv.sim.geometry import (
    box_footprint,
    make_box,
    points_in_polygon,
    rectilinear_rectangles,
    wall_panel_boxes,
)
from igv.sim.world import FLOOR, WALL, Instance, NavigationConfig, Room, World, default_categories

WALL_THICKNESS = 0.10  # metres; ProcTHOR walls are planes, a box needs some thickness
FLOOR_THICKNESS = 0.05  # metres, below z = 0
WALL_PLANE_TOLERANCE = 0.01  # an object reaching this far behind a wall plane straddles it (not pushed)
WALL_GAP = 0.005  # metres left between a pushed-out object and the wall face
LIFT_TOLERANCE = 0.02  # a child whose bottom is more than this below its parent's top is lifted onto it


class ProcthorFormatError(ValueError):
    """A house or asset file that does not have the expected structure (message names file/line/field)."""


class HouseIndexError(ProcthorFormatError, IndexError):
    """No house with the asked index or id in the file (the message says how many houses it holds)."""


@dataclass(frozen=True)
class Asset:
    asset_id: str
    object_type: str
    size: tuple[float, float, float]  # boundingBox (x, y, z) full extents in metres, ProcTHOR axes
    receptacle: bool


@dataclass(frozen=True)
class AssetDatabase:
    """ProcTHOR's asset database: assetId -> category and bounding box, plus every object type."""

    assets: dict[str, Asset]
    object_types: tuple[str, ...]
    source: str = ""

    def get(self, asset_id: str, where: str = "asset") -> Asset:
        try:
            return self.assets[asset_id]
        except KeyError:
            raise ProcthorFormatError(
                f"{where}: unknown assetId {asset_id!r} (not in the asset database {self.source})"
            ) from None


def bundled_data_dir() -> Path:
    """Folder of the ProcTHOR sample shipped as package data (see third_party_notes/procthor.md)."""
    return Path(str(resources.files("igv") / "data" / "procthor"))


def bundled_houses_path() -> Path:
    return bundled_data_dir() / "houses.jsonl.gz"


def _open_text(path: Path):
    if not path.exists():
        raise FileNotFoundError(2, "no such file", str(path))
    if path.is_dir():
        raise IsADirectoryError(21, "a folder, not a file", str(path))
    return gzip.open(path, "rt", encoding="utf-8") if path.suffix == ".gz" else open(path, encoding="utf-8")


def _read_error(path: Path, exc: BaseException, lines_read: int) -> ProcthorFormatError:
    """The error of a file that cannot be read to its end: not gzip, truncated, corrupt, not UTF-8."""
    after = f"after {lines_read} lines were read" if lines_read else "before a whole line was read"
    if isinstance(exc, gzip.BadGzipFile):
        why = "not a gzip file (a .gz file must be gzip-compressed)"
    elif isinstance(exc, EOFError):
        why = f"the gzip stream ends early, {after} (truncated file?)"
    elif isinstance(exc, zlib.error):
        why = f"corrupt gzip data {after} ({exc})"
    elif isinstance(exc, UnicodeDecodeError):
        why = f"not UTF-8 text {after} ({exc.reason} at byte {exc.start} of the line)"
    else:
        why = f"cannot be read {after} ({exc})"
    return ProcthorFormatError(f"{path}: {why}")


def load_assets(path: str | Path) -> AssetDatabase:
    """Read ``asset-database.json`` (objectType -> [{assetId, boundingBox, secondaryProperties...}])."""
    path = Path(path)
    with _open_text(path) as f:
        try:
            raw = json.load(f)
        except json.JSONDecodeError as exc:
            raise ProcthorFormatError(f"{path}: not valid JSON ({exc})") from exc
        except (EOFError, OSError, zlib.error, UnicodeDecodeError) as exc:
            raise _read_error(path, exc, 0) from exc
    if not isinstance(raw, dict):
        raise ProcthorFormatError(
            f"{path}: expected an object objectType -> [assets], got {type(raw).__name__}"
        )
    assets: dict[str, Asset] = {}
    for object_type, entries in raw.items():
        for i, entry in enumerate(entries):
            where = f"{path} {object_type}[{i}]"
            bbox = _field(entry, "boundingBox", where)
            size = tuple(float(_field(bbox, k, where + ".boundingBox")) for k in "xyz")
            asset_id = str(_field(entry, "assetId", where))
            receptacle = "Receptacle" in entry.get("secondaryProperties", [])
            assets[asset_id] = Asset(asset_id, object_type, size, receptacle)  # type: ignore[arg-type]
    return AssetDatabase(assets, tuple(sorted(raw)), str(path))


def default_assets_path(houses_path: str | Path) -> Path:
    """``asset-database.json`` beside the houses file, else the bundled asset subset."""
    beside = Path(houses_path).parent / "asset-database.json"
    return beside if beside.exists() else bundled_data_dir() / "asset-database.json.gz"


def iter_house_lines(path: str | Path) -> Iterator[tuple[int, dict[str, Any]]]:
    """(1-based line number, house dict) for each non-empty line; a bad line names file and line."""
    path = Path(path)
    with _open_text(path) as f:
        line_no = 0
        lines = iter(f)
        while True:
            try:
                line = next(lines)
            except StopIteration:
                return
            except (EOFError, OSError, zlib.error, UnicodeDecodeError) as exc:
                raise _read_error(path, exc, line_no) from exc
            line_no += 1
            if not line.strip():
                continue
            try:
                house = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ProcthorFormatError(
                    f"{path}:{line_no}: not valid JSON ({exc.msg} at column {exc.colno})"
                ) from exc
            if not isinstance(house, dict):
                raise ProcthorFormatError(
                    f"{path}:{line_no}: expected a house object, got {type(house).__name__}"
                )
            yield line_no, house


def count_houses(path: str | Path) -> int:
    return sum(1 for _ in iter_house_lines(path))


def load_procthor(
    path: str | Path | None = None,
    index: int | None = None,
    house_id: str | None = None,
    assets: str | Path | AssetDatabase | None = None,
    navigation: NavigationConfig | None = None,
) -> World:
    """Load one ProcTHOR house as a World.

    path: a JSONL(.gz) file, one house per line (default: the bundled sample). Select by ``index``
    (0-based among non-empty lines) or by ``house_id`` (the house's ``id`` field; the bundled sample
    names its houses ``procthor-dev-<line>``); index 0 when neither is given. assets: the asset database
    (default: ``asset-database.json`` beside the houses file, else the bundled subset).
    """
    path = Path(path) if path is not None else bundled_houses_path()
    if index is not None and house_id is not None:
        raise ValueError("load_procthor: give index or house_id, not both")
    database = (
        assets if isinstance(assets, AssetDatabase) else load_assets(assets or default_assets_path(path))
    )
    wanted = 0 if index is None and house_id is None else index
    if wanted is not None and wanted < 0:
        raise ValueError(f"load_procthor: index must be >= 0, got {wanted}")
    count = 0
    for line_no, house in iter_house_lines(path):
        hid = house.get("id", f"{path.name.split('.')[0]}-{count}")
        if (house_id is not None and hid == house_id) or (wanted is not None and count == wanted):
            return house_to_world(
                house, database, name=str(hid), where=f"{path}:{line_no}", navigation=navigation
            )
        count += 1
    key = f"house_id {house_id!r}" if house_id is not None else f"index {wanted}"
    holds = f"holds {count} houses, indices 0 to {count - 1}" if count else "holds no house"
    raise HouseIndexError(f"{path}: no house with {key} (the file {holds})")


def load_houses(
    path: str | Path | None = None, indices: Iterable[int] | None = None, progress: bool = False
) -> list[World]:
    """Several houses of one file (default: the bundled sample; all of them when ``indices`` is None),
    sharing one parse of the asset database."""
    from tqdm import tqdm

    path = Path(path) if path is not None else bundled_houses_path()
    database = load_assets(default_assets_path(path))
    if indices is None:
        indices = range(count_houses(path))
        if not indices:
            raise ProcthorFormatError(f"{path}: no houses (the file holds no non-empty line)")
    indices = list(indices)
    return [
        load_procthor(path, i, assets=database)
        for i in tqdm(indices, desc="houses", disable=not progress or len(indices) < 5)
    ]


def load_houses_by_id(
    path: str | Path | None, house_ids: Iterable[str], navigation: NavigationConfig | None = None
) -> dict[str, World]:
    """The houses of ``path`` whose id (``load_procthor``'s ``house_id``) is in ``house_ids``, in one pass
    over the file; an id the file does not hold is absent from the result."""
    path = Path(path) if path is not None else bundled_houses_path()
    wanted = set(house_ids)
    database: AssetDatabase | None = None
    found: dict[str, World] = {}
    count = 0
    for line_no, house in iter_house_lines(path):
        hid = str(house.get("id", f"{path.name.split('.')[0]}-{count}"))
        count += 1
        if hid in wanted and hid not in found:
            database = database or load_assets(default_assets_path(path))
            found[hid] = house_to_world(
                house, database, name=hid, where=f"{path}:{line_no}", navigation=navigation
            )
    return found


def house_to_world(
    house: dict[str, Any],
    database: AssetDatabase,
    name: str = "house",
    where: str = "house",
    navigation: NavigationConfig | None = None,
) -> World:
    """Convert one parsed ProcTHOR house dict into a World (``where``, e.g. "file:line", starts errors)."""
    rooms = _parse_rooms(house, where)
    instances: list[Instance] = []
    for room in rooms:
        instances.append(_floor_instance(len(instances), room))
    for wall_id, room_id, boxes in _wall_boxes(house, where):
        instances.append(Instance(len(instances), WALL, np.array(boxes), room_id, None, wall_id))
    panels = np.concatenate([i.boxes for i in instances if i.category == WALL] or [np.zeros((0, 7))])
    objects = _field(house, "objects", where)
    for i, obj in enumerate(objects):
        _add_object(obj, f"objects[{i}]", None, rooms, database, instances, where, panels)
    categories = default_categories(database.object_types)
    return World(name, categories, instances, rooms, navigation or NavigationConfig(), source=where)


def _field(obj: Any, key: str, where: str) -> Any:
    if not isinstance(obj, dict):
        raise ProcthorFormatError(
            f"{where}: expected an object holding field {key!r}, got {type(obj).__name__}"
        )
    if key not in obj:
        raise ProcthorFormatError(f"{where}: missing field {key!r}")
    return obj[key]


def _number(obj: Any, key: str, where: str) -> float:
    value = _field(obj, key, where)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProcthorFormatError(f"{where}.{key}: expected a finite number, got {value!r}")
    return float(value)


def _xz_points(points: Any, where: str) -> np.ndarray:
    if not isinstance(points, list) or len(points) < 3:
        raise ProcthorFormatError(f"{where}: expected a list of >= 3 points, got {points!r:.80}")
    return np.array(
        [[_number(p, "x", f"{where}[{i}]"), _number(p, "z", f"{where}[{i}]")] for i, p in enumerate(points)]
    )


def _parse_rooms(house: dict[str, Any], where: str) -> list[Room]:
    rooms = []
    for i, room in enumerate(_field(house, "rooms", where)):
        at = f"{where} rooms[{i}]"
        rooms.append(
            Room(
                str(_field(room, "id", at)),
                str(_field(room, "roomType", at)),
                _xz_points(_field(room, "floorPolygon", at), at + ".floorPolygon"),
            )
        )
    return rooms


def _floor_instance(instance_id: int, room: Room) -> Instance:
    boxes = [
        make_box(0.5 * (x0 + x1), 0.5 * (y0 + y1), -0.5 * FLOOR_THICKNESS, x1 - x0, y1 - y0, FLOOR_THICKNESS)
        for x0, y0, x1, y1 in rectilinear_rectangles(room.polygon)
    ]
    return Instance(instance_id, FLOOR, np.array(boxes), room.id, None, f"floor|{room.id}")


def _wall_geometry(wall: dict[str, Any], where: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(p0, p1, height) of a ProcTHOR wall: its bottom edge in the floor plane and its top."""
    poly = _field(wall, "polygon", where)
    if not isinstance(poly, list) or len(poly) < 2:
        raise ProcthorFormatError(f"{where}.polygon: expected >= 2 points")
    pts = np.array(
        [
            [
                _number(p, "x", f"{where}.polygon[{i}]"),
                _number(p, "y", f"{where}.polygon[{i}]"),
                _number(p, "z", f"{where}.polygon[{i}]"),
            ]
            for i, p in enumerate(poly)
        ]
    )
    bottom = pts[np.abs(pts[:, 1] - pts[:, 1].min()) < 1e-6]
    p0 = bottom[0, [0, 2]]
    far = np.argmax(np.linalg.norm(bottom[:, [0, 2]] - p0, axis=1))
    return p0, bottom[far, [0, 2]], float(pts[:, 1].max())


def _wall_boxes(house: dict[str, Any], where: str) -> list[tuple[str, str | None, list[np.ndarray]]]:
    walls = _field(house, "walls", where)
    geometry: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}
    unique: dict[tuple, tuple[str, str | None]] = {}
    for i, wall in enumerate(walls):
        at = f"{where} walls[{i}]"
        wall_id = str(_field(wall, "id", at))
        geometry[wall_id] = _wall_geometry(wall, at)
        p0, p1, _ = geometry[wall_id]
        key = tuple(sorted([tuple(np.round(p0, 3)), tuple(np.round(p1, 3))]))
        if key not in unique:
            room_id = wall.get("roomId")
            unique[key] = (wall_id, None if room_id is None or "exterior" in str(room_id) else str(room_id))
    holes = _hole_segments(house, geometry, where)
    result = []
    for wall_id, room_id in unique.values():
        p0, p1, height = geometry[wall_id]
        result.append(
            (
                wall_id,
                room_id,
                wall_panel_boxes(p0, p1, height, WALL_THICKNESS, _holes_on_wall(p0, p1, holes)),
            )
        )
    return result


def _hole_segments(
    house: dict[str, Any], geometry: dict[str, tuple[np.ndarray, np.ndarray, float]], where: str
) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """World-space (a, b, z0, z1) of every door and window hole."""
    holes = []
    for kind in ("doors", "windows"):
        for i, item in enumerate(house.get(kind, [])):
            at = f"{where} {kind}[{i}]"
            wall_id = str(_field(item, "wall0", at))
            if wall_id not in geometry:
                raise ProcthorFormatError(f"{at}.wall0: wall {wall_id!r} is not in the house's walls")
            hole = _field(item, "holePolygon", at)
            if not isinstance(hole, list) or len(hole) < 2:
                raise ProcthorFormatError(f"{at}.holePolygon: expected two corner points")
            s = sorted(_number(hole[k], "x", f"{at}.holePolygon[{k}]") for k in (0, 1))
            z = sorted(_number(hole[k], "y", f"{at}.holePolygon[{k}]") for k in (0, 1))
            p0, p1, _ = geometry[wall_id]
            direction = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-9)
            holes.append((p0 + s[0] * direction, p0 + s[1] * direction, z[0], z[1]))
    return holes


def _holes_on_wall(
    p0: np.ndarray,
    p1: np.ndarray,
    holes: list[tuple[np.ndarray, np.ndarray, float, float]],
    tolerance: float = 0.02,
) -> list[tuple[float, float, float, float]]:
    """Holes lying on the wall's line, as (s0, s1, z0, z1) with s measured from p0."""
    length = float(np.linalg.norm(p1 - p0))
    direction = (p1 - p0) / max(length, 1e-9)
    normal = np.array([-direction[1], direction[0]])
    result = []
    for a, b, z0, z1 in holes:
        if abs(np.dot(a - p0, normal)) > tolerance or abs(np.dot(b - p0, normal)) > tolerance:
            continue
        s0, s1 = sorted((float(np.dot(a - p0, direction)), float(np.dot(b - p0, direction))))
        if s1 > 0.0 and s0 < length:
            result.append((s0, s1, z0, z1))
    return result


def _object_box(obj: dict[str, Any], asset: Asset, at: str) -> np.ndarray:
    pos = _field(obj, "position", at)
    rot = _field(obj, "rotation", at)
    x, y, z = (_number(pos, k, at + ".position") for k in "xyz")
    yaw = -math.radians(_number(rot, "y", at + ".rotation"))  # left-handed y-up -> right-handed z-up
    sx, sy, sz = asset.size
    return make_box(x, z, y, sx, sz, sy, math.atan2(math.sin(yaw), math.cos(yaw)))


def _add_object(
    obj: dict[str, Any],
    path: str,
    parent: Instance | None,
    rooms: list[Room],
    database: AssetDatabase,
    instances: list[Instance],
    where: str,
    wall_panels: np.ndarray,
    shift: np.ndarray | None = None,
) -> None:
    """Adds the object and, recursively, its children; ``shift`` is the parent's push out of a wall."""
    at = f"{where} {path}"
    asset = database.get(str(_field(obj, "assetId", at)), where=f"{at}.assetId")
    box = _object_box(obj, asset, at)
    if parent is None:
        pushed = _out_of_walls(box, wall_panels)
        shift, box = pushed[:2] - box[:2], pushed
    else:
        box[:2] += shift
        box = _rest_on(box, parent.box)
    room_id = _room_of(box, rooms)
    inst = Instance(
        len(instances),
        asset.object_type,
        box.reshape(1, 7),
        room_id,
        None if parent is None else parent.id,
        str(obj.get("id", path)),
    )
    instances.append(inst)
    for j, child in enumerate(obj.get("children", []) or []):
        _add_object(
            child, f"{path}.children[{j}]", inst, rooms, database, instances, where, wall_panels, shift
        )


def _rest_on(box: np.ndarray, parent_box: np.ndarray) -> np.ndarray:
    """Lift a child hidden inside its parent's box onto the parent's top surface (see module doc)."""
    parent_top = parent_box[2] + 0.5 * parent_box[5]
    bottom = box[2] - 0.5 * box[5]
    inside = points_in_polygon(box_footprint(parent_box), box[None, :2])[0]
    if inside and bottom < parent_top - LIFT_TOLERANCE:
        box = box.copy()
        box[2] = parent_top + 0.5 * box[5]
    return box


def _half_extent_along(box: np.ndarray, direction: np.ndarray) -> float:
    """Half the width of an oriented box's footprint measured along a unit direction."""
    c, s = math.cos(box[6]), math.sin(box[6])
    return 0.5 * (
        box[3] * abs(c * direction[0] + s * direction[1]) + box[4] * abs(-s * direction[0] + c * direction[1])
    )


def _out_of_walls(box: np.ndarray, wall_panels: np.ndarray) -> np.ndarray:
    """Pushes an object standing in front of a wall out of the wall's box, keeping it on its side.

    ProcTHOR walls are planes and a painting hangs 0.5-4 cm in front of one; our walls are boxes
    WALL_THICKNESS thick centred on the plane, which would swallow it (no pixel of it is ever rendered).
    An object whose box enters a wall panel's band but does not straddle the wall plane is moved along
    the panel's normal until its back touches the panel face. Objects crossing the plane are left as they are.
    """
    box = box.copy()
    for panel in wall_panels:
        along = np.array([math.cos(panel[6]), math.sin(panel[6])])
        normal = np.array([-along[1], along[0]])
        offset = box[:2] - panel[:2]
        overlaps_along = abs(offset @ along) < 0.5 * panel[3] + _half_extent_along(box, along) - 1e-3
        overlaps_up = abs(box[2] - panel[2]) < 0.5 * (panel[5] + box[5])
        if not (overlaps_along and overlaps_up):
            continue
        depth = _half_extent_along(box, normal)
        t = float(offset @ normal)
        clearance = abs(t) - depth - 0.5 * panel[4]
        straddles = abs(t) < depth - WALL_PLANE_TOLERANCE
        if clearance < 0.0 and not straddles:
            box[:2] += math.copysign(-clearance + WALL_GAP, t) * normal
    return box


def _room_of(box: np.ndarray, rooms: list[Room]) -> str | None:
    for room in rooms:
        if room.contains(box[None, :2])[0]:
            return room.id
    return None
