"""Gibson top-down semantic maps (SemExp/L3MVN format) -> 2.5D box worlds, for development only.

The maps are 5 cm per cell; channel 0 is the navigable floor, channels 1..15 object footprints.
Frame: world (x, y) of cell (row, col) centre = origin + ((col + 0.5), (row + 0.5)) * 0.05 m with
origin = ``origin_cm / 100``; this is the map's own frame (not habitat's). Boxes:

- floor: the floor and object cells, merged into rectangles, as thin ``Floor`` boxes;
- walls: cells that are neither floor nor object and lie within ``WALL_SHELL`` of one (deeper solid
  is never seen), merged into rectangles (runs along rows, identical runs across rows), ``WALL_HEIGHT``
  tall;
- objects: each 8-connected component of an object mask becomes one axis-aligned box over its cells,
  spanning the typical height of its category (``CATEGORY_HEIGHTS``); small objects (book, clock, vase,
  cup, bottle, tv) rest on the tallest furniture box under their centre, else at ``DEFAULT_SURFACE``.

Gibson data is under academic terms of use: it is never bundled with this package.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from igv.sim.geometry import make_box
from igv.sim.world import FLOOR, WALL, Instance, NavigationConfig, World, default_categories

RESOLUTION = 0.05  # metres per map cell
WALL_HEIGHT = 2.5  # metres
WALL_SHELL = 0.3  # metres of non-navigable cells kept around the floor
FLOOR_THICKNESS = 0.05
DEFAULT_SURFACE = 0.75  # metres: a small object with no furniture under it sits at table height

# Channel order of the maps (channel 0 = navigable floor).
CATEGORIES = (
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
# Typical (bottom, top) heights in metres. Furniture stands on the floor (seat/back of a chair 0.9 m,
# sofa back 0.85 m, bed 0.6 m, table 0.76 m, counter-height oven and sink 0.9 m, fridge 1.8 m); small
# objects give their own height (bottom 0) and are stacked onto what is under them.
CATEGORY_HEIGHTS = {
    "chair": (0.0, 0.9),
    "couch": (0.0, 0.85),
    "potted plant": (0.0, 0.8),
    "bed": (0.0, 0.6),
    "toilet": (0.0, 0.75),
    "dining-table": (0.0, 0.76),
    "oven": (0.0, 0.9),
    "sink": (0.0, 0.9),
    "refrigerator": (0.0, 1.8),
    "tv": (0.0, 0.6),
    "book": (0.0, 0.25),
    "clock": (0.0, 0.3),
    "vase": (0.0, 0.35),
    "cup": (0.0, 0.12),
    "bottle": (0.0, 0.3),
}
SMALL = ("tv", "book", "clock", "vase", "cup", "bottle")


def gibson_keys(npz_path: str | Path) -> list[tuple[str, int]]:
    """(scene, floor) pairs available in the file."""
    with np.load(npz_path) as data:
        names = [k for k in data.files if k.endswith("__sem_map")]
    out = []
    for k in names:
        scene, floor, _ = k.split("__")
        out.append((scene, int(floor.removeprefix("floor"))))
    return sorted(out)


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


def load_gibson(
    npz_path: str | Path, scene: str, floor: int = 0, navigation: NavigationConfig | None = None
) -> World:
    """One Gibson floor as a World (see the module docstring for the conversion)."""
    npz_path = Path(npz_path)
    key = f"{scene}__floor{floor}__"
    with np.load(npz_path) as data:
        if key + "sem_map" not in data.files:
            raise KeyError(f"{npz_path}: no map {key}sem_map (available: {gibson_keys(npz_path)})")
        sem = data[key + "sem_map"].astype(bool)
        origin = np.asarray(data[key + "origin_cm"], dtype=np.float64) / 100.0
    if sem.ndim != 3 or sem.shape[0] != 1 + len(CATEGORIES):
        raise ValueError(f"{npz_path}: {key}sem_map must be (16, H, W), got {sem.shape}")
    floor_mask, objects = sem[0], sem[1:]
    any_object = objects.any(axis=0)
    ground = floor_mask | any_object
    shell = ndimage.binary_dilation(ground, iterations=int(round(WALL_SHELL / RESOLUTION))) & ~ground

    def cell_box(r0: int, c0: int, r1: int, c1: int, z0: float, z1: float) -> np.ndarray:
        x0, y0 = origin[0] + c0 * RESOLUTION, origin[1] + r0 * RESOLUTION
        x1, y1 = origin[0] + c1 * RESOLUTION, origin[1] + r1 * RESOLUTION
        return make_box(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1), x1 - x0, y1 - y0, z1 - z0)

    instances = [
        Instance(
            0,
            FLOOR,
            np.array([cell_box(*r, -FLOOR_THICKNESS, 0.0) for r in rectangles(ground)]),
            name="floor",
        ),
        Instance(
            1, WALL, np.array([cell_box(*r, 0.0, WALL_HEIGHT) for r in rectangles(shell)]), name="walls"
        ),
    ]
    furniture: list[tuple[np.ndarray, slice, slice, int]] = []
    small: list[tuple[str, int, tuple[slice, slice], np.ndarray]] = []
    for ch, category in enumerate(CATEGORIES):
        labels, n = ndimage.label(objects[ch], structure=np.ones((3, 3)))
        for k, sl in enumerate(ndimage.find_objects(labels), start=1):
            if sl is None:
                continue
            if category in SMALL:
                small.append((category, k, sl, labels[sl] == k))
                continue
            z0, z1 = CATEGORY_HEIGHTS[category]
            box = cell_box(sl[0].start, sl[1].start, sl[0].stop, sl[1].stop, z0, z1)
            instances.append(Instance(len(instances), category, box[None], name=f"{category}#{k}"))
            furniture.append((box, sl[0], sl[1], len(instances) - 1))
    for category, k, sl, _ in small:
        r_mid, c_mid = 0.5 * (sl[0].start + sl[0].stop), 0.5 * (sl[1].start + sl[1].stop)
        under = [
            (b[2] + 0.5 * b[5], i)
            for b, rs, cs, i in furniture
            if rs.start <= r_mid < rs.stop and cs.start <= c_mid < cs.stop
        ]
        surface, parent = max(under) if under else (DEFAULT_SURFACE, None)
        z0, z1 = CATEGORY_HEIGHTS[category]
        box = cell_box(sl[0].start, sl[1].start, sl[0].stop, sl[1].stop, surface + z0, surface + z1)
        instances.append(Instance(len(instances), category, box[None], parent=parent, name=f"{category}#{k}"))
    return World(
        f"gibson-{scene}-floor{floor}",
        default_categories(CATEGORIES),
        instances,
        [],
        navigation or NavigationConfig(),
        source=str(npz_path),
    )
