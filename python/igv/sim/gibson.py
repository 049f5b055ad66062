"""Gibson top-down semantic maps (SemExp/L3MVN format) -> 2.5D box worlds, for development only.

The maps are 5 cm per cell; channel 0 is the navigable floor, channels 1..15 object footprints (COCO
names, :data:`RAW_CATEGORIES`). Frame: world (x, y) of cell (row, col) centre = origin + ((col + 0.5),
(row + 0.5)) * 0.05 m with origin = ``origin_cm / 100``; this is the map's own frame (not habitat's).

Category names are mapped to the project's one naming style (the ProcTHOR object types, CamelCase:
``couch -> Sofa``, ``potted plant -> HousePlant``, ``tv -> Television``, ``refrigerator -> Fridge``,
:data:`CATEGORY_NAMES`), so that ``normalise_category``, the confusion groups of the simulated perception,
the offline vocabulary and the placement statistics see the same word for the same thing in both datasets.

Boxes:

- floor: channel 0 dilated by a disk of radius ``FLOOR_DILATION`` cells (0.2 m), plus the object cells,
  merged into rectangles, as thin ``Floor`` boxes. The stored channel is habitat's navmesh, i.e. the free
  floor already eroded by the data's agent radius and sampled with pinholes; the world's navigable grid
  erodes the floor again by our robot radius (0.18 m), so the floor is grown back by about that much
  first. With the community's 2-cell dilation (SemExp/L3MVN use it for their navigability check, not to
  rebuild free space) doorways close and the navigable grid of e.g. Merom splits into parts whose
  largest holds 39 % of the cells; with 0.2 m the largest part holds >= 92 % of the navigable cells
  in 23 of the 25 houses (80 % and 89 % in the other two);
- furniture (chair, sofa, bed, ...): each 8-connected component of its mask -> one axis-aligned box over
  its cells, from the floor to the category's typical height (:data:`CATEGORY_HEIGHTS`);
- supports of small objects (book, clock, vase, cup, bottle, tv), derived from footprint adjacency in
  the map (the maps have no support relation): a small object whose footprint overlaps a labelled
  receptacle (:data:`RECEPTACLES`) by at least ``SUPPORT_OVERLAP`` of its cells rests on the one it
  overlaps most (vertical adjacency: it is on top of it). Otherwise it stands in unlabelled non-navigable
  cells -- in these maps that is nearly always furniture outside the 15-class label set (shelves,
  counters, cabinets, side tables; the data have no dining-table at all). That support becomes an
  explicit ``Furniture`` instance: the object's cell rectangle grown by up to ``SURFACE_REACH`` on each
  side over cells that are neither floor nor labelled furniture, ``DEFAULT_SURFACE`` tall; small objects
  whose grown rectangles overlap share one support (regrown from their joint rectangle);
- small objects: one box per mask component, of the category's typical height, on top of its support;
- walls: the remaining non-floor, non-object cells within ``WALL_SHELL`` of the floor, ``WALL_HEIGHT``.

Limitations: an object on a wall (a clock) gets a counter-height support cut out of the wall; objects
and supports are axis-aligned boxes over mask cells; heights are typical values, not measurements. The
world has no rooms (the data carry no room labels); the prior segments rooms from its own explored map.

Gibson data is under academic terms of use: it is never bundled with this package.
"""

from __future__ import annotations

import contextlib
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from igv.sim.geometry import make_box
from igv.sim.world import FLOOR, WALL, Instance, NavigationConfig, World, default_categories

RESOLUTION = 0.05  # metres per map cell
WALL_HEIGHT = 2.5  # metres
WALL_SHELL = 0.3  # metres of non-navigable cells kept around the floor
FLOOR_THICKNESS = 0.05
FLOOR_DILATION = 4  # cells (0.2 m, about the robot radius): see the module docstring
DEFAULT_SURFACE = 0.75  # metres: height of an unlabelled support (table / counter / shelf top)
SURFACE_REACH = 0.3  # metres an unlabelled support extends beyond the footprint of what stands on it
SUPPORT_OVERLAP = 0.3  # fraction of a small object's cells over a receptacle for it to rest there
SUPPORT_CATEGORY = "Furniture"  # unlabelled furniture under a small object (not one of the 15 classes)
WORLD_PREFIX = "gibson-"

# Channel order of the maps (channel 0 = navigable floor), as the data's README names them.
RAW_CATEGORIES = (
    "chair",
    "couch",
    "potted plant",
    "bed",
    "toilet",
    "tv",
    "dining-table",
    "oven",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "cup",
    "bottle",
)
CATEGORY_NAMES = {
    "chair": "Chair",
    "couch": "Sofa",
    "potted plant": "HousePlant",
    "bed": "Bed",
    "toilet": "Toilet",
    "tv": "Television",
    "dining-table": "DiningTable",
    "oven": "Oven",
    "sink": "Sink",
    "refrigerator": "Fridge",
    "book": "Book",
    "clock": "Clock",
    "vase": "Vase",
    "cup": "Cup",
    "bottle": "Bottle",
}
CATEGORIES = tuple(CATEGORY_NAMES[c] for c in RAW_CATEGORIES)  # world category per channel 1..15
# Typical (bottom, top) heights in metres. Furniture stands on the floor (seat/back of a chair 0.9 m,
# sofa back 0.85 m, bed 0.6 m, table 0.76 m, counter-height oven and sink 0.9 m, fridge 1.8 m); small
# objects give their own height (bottom 0) and are stacked onto their support.
CATEGORY_HEIGHTS = {
    "Chair": (0.0, 0.9),
    "Sofa": (0.0, 0.85),
    "HousePlant": (0.0, 0.8),
    "Bed": (0.0, 0.6),
    "Toilet": (0.0, 0.75),
    "DiningTable": (0.0, 0.76),
    "Oven": (0.0, 0.9),
    "Sink": (0.0, 0.9),
    "Fridge": (0.0, 1.8),
    "Television": (0.0, 0.6),
    "Book": (0.0, 0.25),
    "Clock": (0.0, 0.3),
    "Vase": (0.0, 0.35),
    "Cup": (0.0, 0.12),
    "Bottle": (0.0, 0.3),
}
SMALL = ("Television", "Book", "Clock", "Vase", "Cup", "Bottle")
# Labelled furniture with a top that holds small objects (a potted plant, an oven or a fridge front
# does not; objects over them stand on unlabelled furniture).
RECEPTACLES = ("Chair", "Sofa", "Bed", "Toilet", "DiningTable", "Sink")


def disk_structure(radius: int) -> np.ndarray:
    """(2r+1, 2r+1) bool disk: the cells whose centre is within ``radius`` cells of the middle one."""
    yy, xx = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    return xx**2 + yy**2 <= radius**2


class GibsonFormatError(ValueError):
    """A semantic-map file that cannot be read or lacks the expected arrays (the message names it)."""


@contextlib.contextmanager
def _open_npz(npz_path: str | Path) -> Iterator[Any]:
    """``np.load`` of an .npz archive; GibsonFormatError naming the file when it is not one."""
    path = Path(npz_path)
    if not path.exists():
        raise FileNotFoundError(2, "no such file", str(path))
    if path.is_dir():
        raise IsADirectoryError(21, "a folder, not an .npz file", str(path))
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise GibsonFormatError(f"{path}: not an .npz archive of semantic maps ({exc})") from exc
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise GibsonFormatError(f"{path}: a single .npy array, not an .npz archive of semantic maps")
    with data:
        yield data


def _array(data: Any, key: str, path: Path) -> np.ndarray:
    """One member of an open archive; GibsonFormatError when it is corrupt or truncated."""
    try:
        return data[key]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise GibsonFormatError(f"{path}: array {key!r} cannot be read ({exc})") from exc


def gibson_keys(npz_path: str | Path) -> list[tuple[str, int]]:
    """(scene, floor) pairs available in the file, sorted."""
    with _open_npz(npz_path) as data:
        names = [k for k in data.files if k.endswith("__sem_map")]
    out = []
    for k in names:
        parts = k.split("__")
        if len(parts) != 3 or not parts[1].removeprefix("floor").isdigit():
            raise GibsonFormatError(f"{npz_path}: array {k!r} is not named <Scene>__floor<N>__sem_map")
        out.append((parts[0], int(parts[1].removeprefix("floor"))))
    return sorted(out)


def world_name(scene: str, floor: int) -> str:
    return f"{WORLD_PREFIX}{scene}-floor{floor}"


def parse_world_name(name: str) -> tuple[str, int]:
    """(scene, floor) of a :func:`world_name`; ValueError for another name."""
    head, sep, floor = name.rpartition("-floor")
    if not name.startswith(WORLD_PREFIX) or not sep or not floor.isdigit():
        raise ValueError(f"{name!r} is not a Gibson world name ('{WORLD_PREFIX}<Scene>-floor<N>')")
    return head.removeprefix(WORLD_PREFIX), int(floor)


def is_gibson_file(path: str | Path) -> bool:
    """Whether ``path`` is a Gibson semantic-map archive (an .npz holding ``*__sem_map`` arrays)."""
    path = Path(path)
    if path.suffix != ".npz" or not path.is_file():
        return False
    with _open_npz(path) as data:
        return any(k.endswith("__sem_map") for k in data.files)


def rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover a boolean (H, W) mask exactly with axis-aligned cell rectangles (r0, c0, r1, c1), half-open:
    runs of True along each row, merged with identical runs in the rows below."""
    rects: list[list[int]] = []
    open_runs: dict[tuple[int, int], int] = {}
    for r in range(mask.shape[0]):
        row = np.concatenate([[False], mask[r], [False]])
        edges = np.flatnonzero(row[1:] != row[:-1])
        runs = list(zip(edges[::2], edges[1::2], strict=True))
        next_open = {}
        for c0, c1 in runs:
            key = (int(c0), int(c1))
            if key in open_runs:
                rects[open_runs[key]][2] = r + 1
                next_open[key] = open_runs[key]
            else:
                rects.append([r, key[0], r + 1, key[1]])
                next_open[key] = len(rects) - 1
        open_runs = next_open
    return [tuple(x) for x in rects]  # type: ignore[misc]


def grow_rectangle(
    allowed: np.ndarray, rect: tuple[int, int, int, int], reach: int
) -> tuple[int, int, int, int]:
    """Grow a half-open cell rectangle (r0, c0, r1, c1) outward, one row/column per side at a time and up
    to ``reach`` cells per side, as long as every cell added is ``allowed`` (and inside the map)."""
    r0, c0, r1, c1 = rect
    h, w = allowed.shape
    for _ in range(reach):
        grown = False
        if r0 > 0 and allowed[r0 - 1, c0:c1].all():
            r0, grown = r0 - 1, True
        if r1 < h and allowed[r1, c0:c1].all():
            r1, grown = r1 + 1, True
        if c0 > 0 and allowed[r0:r1, c0 - 1].all():
            c0, grown = c0 - 1, True
        if c1 < w and allowed[r0:r1, c1].all():
            c1, grown = c1 + 1, True
        if not grown:
            break
    return r0, c0, r1, c1


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _group_supports(
    rects: list[tuple[int, int, int, int]], allowed: np.ndarray, reach: int
) -> tuple[list[tuple[int, int, int, int]], list[int]]:
    """Unlabelled supports for object rectangles: (support rectangles, support index per object).

    Each object's rectangle is grown over ``allowed`` cells; objects whose grown rectangles overlap are
    grouped and their support regrown from the group's joint rectangle, until no two supports overlap."""
    groups = [[i] for i in range(len(rects))]

    def joint(members: list[int]) -> tuple[int, int, int, int]:
        rs = [rects[i] for i in members]
        return min(r[0] for r in rs), min(r[1] for r in rs), max(r[2] for r in rs), max(r[3] for r in rs)

    while True:
        supports = [grow_rectangle(allowed, joint(g), reach) for g in groups]
        pair = next(
            (
                (a, b)
                for a in range(len(groups))
                for b in range(a + 1, len(groups))
                if _overlap(supports[a], supports[b])
            ),
            None,
        )
        if pair is None:
            break
        a, b = pair
        groups[a] = groups[a] + groups[b]
        del groups[b]
    index = [0] * len(rects)
    for g, members in enumerate(groups):
        for i in members:
            index[i] = g
    return supports, index


def load_gibson(
    npz_path: str | Path, scene: str, floor: int = 0, navigation: NavigationConfig | None = None
) -> World:
    """One Gibson floor as a World (see the module docstring for the conversion)."""
    npz_path = Path(npz_path)
    key = f"{scene}__floor{floor}__"
    with _open_npz(npz_path) as data:
        if key + "sem_map" not in data.files:
            raise KeyError(f"{npz_path}: no map {key}sem_map (available: {gibson_keys(npz_path)})")
        sem = _array(data, key + "sem_map", npz_path).astype(bool)
        if key + "origin_cm" not in data.files:
            raise KeyError(f"{npz_path}: no {key}origin_cm for map {key}sem_map")
        origin = np.asarray(_array(data, key + "origin_cm", npz_path), dtype=np.float64).reshape(-1) / 100.0
    if sem.ndim != 3 or sem.shape[0] != 1 + len(CATEGORIES):
        raise GibsonFormatError(f"{npz_path}: {key}sem_map must be (16, H, W), got {sem.shape}")
    if origin.shape != (2,) or not np.isfinite(origin).all():
        raise GibsonFormatError(f"{npz_path}: {key}origin_cm must be 2 finite values, got {origin * 100}")
    if not sem.any():
        raise GibsonFormatError(f"{npz_path}: {key}sem_map has no floor or object cell (an empty map)")
    floor_mask = ndimage.binary_dilation(sem[0], structure=disk_structure(FLOOR_DILATION))
    objects = sem[1:]
    any_object = objects.any(axis=0)
    ground = floor_mask | any_object

    def cell_box(r0: int, c0: int, r1: int, c1: int, z0: float, z1: float) -> np.ndarray:
        x0, y0 = origin[0] + c0 * RESOLUTION, origin[1] + r0 * RESOLUTION
        x1, y1 = origin[0] + c1 * RESOLUTION, origin[1] + r1 * RESOLUTION
        return make_box(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1), x1 - x0, y1 - y0, z1 - z0)

    instances: list[Instance] = []
    furniture_cells = np.zeros_like(floor_mask)
    receptacles: list[tuple[int, np.ndarray]] = []  # (instance id, cell mask of its component)
    small: list[tuple[str, int, tuple[slice, slice], np.ndarray]] = []
    for ch, category in enumerate(CATEGORIES):
        labels, _ = ndimage.label(objects[ch], structure=np.ones((3, 3)))
        for k, sl in enumerate(ndimage.find_objects(labels), start=1):
            if sl is None:
                continue
            cells = labels == k
            if category in SMALL:
                small.append((category, k, sl, cells))
                continue
            z0, z1 = CATEGORY_HEIGHTS[category]
            box = cell_box(sl[0].start, sl[1].start, sl[0].stop, sl[1].stop, z0, z1)
            iid = 2 + len(instances)
            instances.append(Instance(iid, category, box[None], name=f"{category}#{k}"))
            furniture_cells[sl] = True  # the box covers its whole rectangle
            if category in RECEPTACLES:
                receptacles.append((iid, cells))

    # Supports: the labelled receptacle the object overlaps most, else an unlabelled surface.
    parents: list[int | None] = []
    unsupported: list[int] = []
    for i, (_, _, _, cells) in enumerate(small):
        area = cells.sum()
        best = max(((int((cells & rc).sum()), iid) for iid, rc in receptacles), default=(0, None))
        if best[1] is not None and best[0] >= SUPPORT_OVERLAP * area:
            parents.append(best[1])
        else:
            parents.append(None)
            unsupported.append(i)
    allowed = ~floor_mask & ~furniture_cells
    rects = [
        (small[i][2][0].start, small[i][2][1].start, small[i][2][0].stop, small[i][2][1].stop)
        for i in unsupported
    ]
    support_rects, support_of = _group_supports(rects, allowed, int(round(SURFACE_REACH / RESOLUTION)))
    support_cells = np.zeros_like(floor_mask)
    support_ids = []
    for j, rect in enumerate(support_rects):
        iid = 2 + len(instances)
        box = cell_box(*rect, 0.0, DEFAULT_SURFACE)
        instances.append(Instance(iid, SUPPORT_CATEGORY, box[None], name=f"{SUPPORT_CATEGORY}#{j + 1}"))
        support_ids.append(iid)
        support_cells[rect[0] : rect[2], rect[1] : rect[3]] = True
    for j, i in enumerate(unsupported):
        parents[i] = support_ids[support_of[j]]
    tops = {inst.id: float(inst.boxes[0][2] + 0.5 * inst.boxes[0][5]) for inst in instances}
    for (category, k, sl, _), parent in zip(small, parents, strict=True):
        z0, z1 = CATEGORY_HEIGHTS[category]
        surface = tops[parent]
        box = cell_box(sl[0].start, sl[1].start, sl[0].stop, sl[1].stop, surface + z0, surface + z1)
        instances.append(
            Instance(2 + len(instances), category, box[None], parent=parent, name=f"{category}#{k}")
        )

    shell = ndimage.binary_dilation(ground, iterations=int(round(WALL_SHELL / RESOLUTION)))
    walls = shell & ~ground & ~support_cells & ~furniture_cells
    structure = [
        Instance(
            0,
            FLOOR,
            np.array([cell_box(*r, -FLOOR_THICKNESS, 0.0) for r in rectangles(ground)]),
            name="floor",
        ),
        Instance(
            1, WALL, np.array([cell_box(*r, 0.0, WALL_HEIGHT) for r in rectangles(walls)]), name="walls"
        ),
    ]
    present = set(CATEGORIES) | ({SUPPORT_CATEGORY} if support_ids else set())
    return World(
        world_name(scene, floor),
        default_categories(present),
        structure + instances,
        [],
        navigation or NavigationConfig(),
        source=str(npz_path),
    )


def load_gibson_world(npz_path: str | Path, name: str, navigation: NavigationConfig | None = None) -> World:
    """The floor named ``name`` (:func:`world_name`, e.g. ``gibson-Allensville-floor0``) as a World."""
    scene, floor = parse_world_name(name)
    return load_gibson(npz_path, scene, floor, navigation)
