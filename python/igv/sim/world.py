"""A benchmark world: oriented boxes with semantics, rooms, and the ground-truth navigable grid.

Every visible thing is a box (``geometry.py``): floors (category ``Floor``), walls (``Wall``), furniture
and the small objects resting on it. The navigable grid and the geodesic distances derived from it are
the evaluator's ground truth (success, SPL); the planner never reads them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from igv.sim.geometry import BOX_FIELDS, box_bottom, box_footprint, distance_to_footprint, points_in_polygon

FLOOR = "Floor"
WALL = "Wall"
STRUCTURE_CATEGORIES = (FLOOR, WALL)


@dataclass(frozen=True)
class NavigationConfig:
    """How the navigable grid is derived from the boxes (DESIGN.md, "Simulator and benchmark")."""

    resolution: float = 0.05  # metres per cell
    robot_radius: float = 0.18  # metres; a cell is free when the robot disc centred there hits no obstacle
    # Boxes whose bottom is below this height block the robot (HM3D ObjectNav agent height 0.88 m); a
    # lintel above a door or a painting high on a wall does not.
    robot_height: float = 0.88
    margin: float = 0.5  # metres of grid added around the floor


@dataclass(frozen=True)
class Room:
    id: str
    room_type: str
    polygon: np.ndarray  # (K, 2) floor polygon in world (x, y)

    def contains(self, points: np.ndarray) -> np.ndarray:
        return points_in_polygon(self.polygon, np.atleast_2d(points))


@dataclass(frozen=True)
class Instance:
    """One object instance. Structure (a room's floor, one wall) may consist of several boxes."""

    id: int
    category: str
    boxes: np.ndarray  # (K, 7) boxes, K >= 1
    room: str | None = None  # id of the room holding it (None: outside every room / not applicable)
    parent: int | None = None  # id of the receptacle it rests on (support relation)
    name: str = ""  # identifier in the source data (ProcTHOR object id, Gibson mask label)

    @property
    def box(self) -> np.ndarray:
        """The instance's single box; structure instances use ``boxes``."""
        if len(self.boxes) != 1:
            raise ValueError(f"instance {self.id} ({self.category}) has {len(self.boxes)} boxes; use .boxes")
        return self.boxes[0]

    @property
    def position(self) -> np.ndarray:
        """(x, y) of the first box centre."""
        return self.boxes[0, :2].copy()

    @property
    def is_structure(self) -> bool:
        return self.category in STRUCTURE_CATEGORIES

    def moved_to(self, box: np.ndarray, parent: int | None, room: str | None) -> Instance:
        return dataclasses.replace(
            self, boxes=np.asarray(box, dtype=np.float64).reshape(1, BOX_FIELDS), parent=parent, room=room
        )


@dataclass(eq=False)
class World:
    """Geometry and semantics of one house at one point in time.

    categories: index = category id used by the camera (``Floor`` and ``Wall`` included); instances: every
    box owner, ids unique; rooms: floor polygons with types. The navigable grid, geodesic distances and
    the native BoxWorld are computed on first use and cached (a World is not mutated after construction:
    ``with_instances`` returns a new one).
    """

    name: str
    categories: list[str]
    instances: list[Instance]
    rooms: list[Room] = field(default_factory=list)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    source: str = ""

    def __post_init__(self) -> None:
        self._by_id = {inst.id: inst for inst in self.instances}
        if len(self._by_id) != len(self.instances):
            raise ValueError(f"world {self.name!r}: instance ids are not unique")
        self._category_index = {name: i for i, name in enumerate(self.categories)}
        for inst in self.instances:
            if inst.category not in self._category_index:
                raise ValueError(
                    f"world {self.name!r}: instance {inst.id} has unknown category {inst.category!r}"
                )
            if inst.boxes.ndim != 2 or inst.boxes.shape[1] != BOX_FIELDS or len(inst.boxes) == 0:
                raise ValueError(f"instance {inst.id}: boxes must be (K>=1, 7), got {inst.boxes.shape}")

    # --- semantics -------------------------------------------------------------------------------------
    def category_id(self, name: str) -> int:
        try:
            return self._category_index[name]
        except KeyError:
            raise KeyError(f"category {name!r} is not in world {self.name!r}") from None

    def find_category_id(self, name: str) -> int | None:
        return self._category_index.get(name)

    def instance(self, instance_id: int) -> Instance:
        try:
            return self._by_id[instance_id]
        except KeyError:
            raise KeyError(f"instance {instance_id} is not in world {self.name!r}") from None

    def instances_of(self, category: str) -> list[Instance]:
        return [inst for inst in self.instances if inst.category == category]

    def children_of(self, instance_id: int) -> list[Instance]:
        return [inst for inst in self.instances if inst.parent == instance_id]

    def present_categories(self) -> list[str]:
        """Object categories with at least one instance (structure excluded), sorted."""
        return sorted({inst.category for inst in self.instances if not inst.is_structure})

    def room(self, room_id: str) -> Room:
        for room in self.rooms:
            if room.id == room_id:
                return room
        raise KeyError(f"room {room_id!r} is not in world {self.name!r}")

    def room_at(self, xy: Sequence[float]) -> str | None:
        """Id of the room whose polygon contains the point, None outside every room."""
        point = np.asarray(xy, dtype=np.float64).reshape(1, 2)
        for room in self.rooms:
            if room.contains(point)[0]:
                return room.id
        return None

    def with_instances(self, updated: Iterable[Instance], name: str | None = None) -> World:
        """A new world where the given instances (matched by id) replace the old ones."""
        replacement = {inst.id: inst for inst in updated}
        unknown = set(replacement) - set(self._by_id)
        if unknown:
            raise KeyError(f"with_instances: ids {sorted(unknown)} are not in world {self.name!r}")
        instances = [replacement.get(inst.id, inst) for inst in self.instances]
        return World(
            name or self.name,
            list(self.categories),
            instances,
            list(self.rooms),
            self.navigation,
            self.source,
        )

    # --- geometry ---------------------------------------------------------------------------------------
    def box_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 7) float64 boxes, (N,) int32 instance ids, (N,) int32 category ids, as BoxWorld takes them."""
        boxes = np.concatenate([inst.boxes for inst in self.instances], axis=0)
        instance_ids = np.concatenate(
            [np.full(len(inst.boxes), inst.id, np.int32) for inst in self.instances]
        )
        category_ids = np.concatenate(
            [
                np.full(len(inst.boxes), self._category_index[inst.category], np.int32)
                for inst in self.instances
            ]
        )
        return boxes, instance_ids, category_ids

    @cached_property
    def box_world(self):  # -> igv._core.sim.BoxWorld
        """The native box world the camera and line-of-sight queries use."""
        from igv import native_core

        return native_core().sim.BoxWorld(*self.box_arrays())

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the floor boxes (of every box when there is no floor)."""
        floors = [inst for inst in self.instances if inst.category == FLOOR] or self.instances
        corners = np.concatenate([_footprint_extent(b) for inst in floors for b in inst.boxes], axis=0)
        return (
            float(corners[:, 0].min()),
            float(corners[:, 1].min()),
            float(corners[:, 0].max()),
            float(corners[:, 1].max()),
        )

    @cached_property
    def grid(self):  # -> igv._core.mapping.Grid2D
        """The 2D grid of the navigable map (Grid2D: the one world <-> cell convention)."""
        from igv import native_core

        x0, y0, x1, y1 = self.bounds()
        m = self.navigation.margin
        return native_core().mapping.Grid2D.covering(
            x0 - m, y0 - m, x1 - x0 + 2 * m, y1 - y0 + 2 * m, self.navigation.resolution
        )

    def cell_centres(self) -> np.ndarray:
        """(H, W, 2) world (x, y) of every grid cell centre."""
        g = self.grid
        xs = g.origin_x + (np.arange(g.width) + 0.5) * g.resolution
        ys = g.origin_y + (np.arange(g.height) + 0.5) * g.resolution
        return np.stack(np.meshgrid(xs, ys), axis=-1)

    @cached_property
    def floor_mask(self) -> np.ndarray:
        """(H, W) bool: cell centre lies on a floor box."""
        mask = np.zeros(self.grid.shape, dtype=bool)
        for inst in self.instances:
            if inst.category == FLOOR:
                for box in inst.boxes:
                    self._stamp(mask, box, 0.0, inside_only=True)
        return mask

    @cached_property
    def navigable(self) -> np.ndarray:
        """(H, W) bool ground-truth navigable cells.

        A cell is navigable when its centre is on the floor and the robot disc (radius ``robot_radius``)
        centred there touches no blocking box, i.e. no non-floor box whose bottom is below
        ``robot_height`` (furniture and walls; a door's lintel is above it, so doorways stay open).
        Distances to the rotated footprints are exact, not rasterised.
        """
        blocked = np.zeros(self.grid.shape, dtype=bool)
        radius = self.navigation.robot_radius
        for inst in self.instances:
            if inst.category == FLOOR:
                continue
            for box in inst.boxes:
                if box_bottom(box) < self.navigation.robot_height:
                    self._stamp(blocked, box, radius, inside_only=False)
        return self.floor_mask & ~blocked

    def _stamp(self, mask: np.ndarray, box: np.ndarray, radius: float, inside_only: bool) -> None:
        """Set cells whose centre lies within ``radius`` of (inside_only: inside) a box footprint."""
        g = self.grid
        corners = _footprint_extent(box)
        pad = radius + g.resolution
        c0 = max(0, int(math.floor((corners[:, 0].min() - pad - g.origin_x) / g.resolution)))
        c1 = min(g.width, int(math.ceil((corners[:, 0].max() + pad - g.origin_x) / g.resolution)) + 1)
        r0 = max(0, int(math.floor((corners[:, 1].min() - pad - g.origin_y) / g.resolution)))
        r1 = min(g.height, int(math.ceil((corners[:, 1].max() + pad - g.origin_y) / g.resolution)) + 1)
        if c0 >= c1 or r0 >= r1:
            return
        xs = g.origin_x + (np.arange(c0, c1) + 0.5) * g.resolution
        ys = g.origin_y + (np.arange(r0, r1) + 0.5) * g.resolution
        pts = np.stack(np.meshgrid(xs, ys), axis=-1)
        dist = distance_to_footprint(box, pts)
        hit = dist <= 0.0 if inside_only else dist < radius
        mask[r0:r1, c0:c1] |= hit

    def world_to_cells(self, points: np.ndarray) -> np.ndarray:
        return self.grid.world_to_cell(np.ascontiguousarray(np.atleast_2d(points), dtype=np.float64))

    def is_navigable(self, xy: Sequence[float]) -> bool:
        row, col = self.world_to_cells(np.asarray(xy, dtype=np.float64))[0]
        return bool(self.grid.contains_world(float(xy[0]), float(xy[1])) and self.navigable[row, col])

    def geodesic_from_cells(self, cells: np.ndarray) -> np.ndarray:
        """(H, W) float32 geodesic distance (metres) on the navigable grid from the nearest source cell."""
        from igv.mapping.geodesic import geodesic_distance

        return geodesic_distance(self.navigable, np.atleast_2d(cells), self.grid.resolution)

    def geodesic_from_points(self, points: np.ndarray) -> np.ndarray:
        return self.geodesic_from_cells(self.world_to_cells(points))

    def line_of_sight(self, a: Sequence[float], b: Sequence[float], ignore_instance: int = -1) -> bool:
        """Whether the 3D segment a-b crosses no box interior (boxes of ``ignore_instance`` excepted)."""
        return bool(
            self.box_world.line_of_sight(
                np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64), ignore_instance
            )
        )


def _footprint_extent(box: np.ndarray) -> np.ndarray:
    return box_footprint(box)


def default_categories(object_categories: Iterable[str]) -> list[str]:
    """``Floor`` and ``Wall`` first (ids 0 and 1), then the object categories sorted."""
    rest = sorted(set(object_categories) - set(STRUCTURE_CATEGORIES))
    return [*STRUCTURE_CATEGORIES, *rest]
