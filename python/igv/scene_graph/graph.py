"""The 3D scene graph G = (V, E) of paper Sec. II-A, its edges and its versioned JSON file.

Nodes are rooms and anchors. An anchor l_k is an object instance built from observations
(``InstanceMerger``): category, observation confidence C_conf^(k) (eq. 2), 3D centroid (whose
ground projection is mu_k in eq. 3), box and room. Edges encode the spatial context that the
IGM's v_space embedding uses:

* ``in_room``  anchor -> room: the room polygon containing the anchor's centroid (x, y);
* ``on``       upper anchor -> lower anchor: support from vertical adjacency (the upper box's
  bottom within ``support_gap`` of the lower box's top, and their footprints overlap);
* ``near``     anchor <-> anchor (stored once, source < target): centroid distance below
  ``near_distance``.

File format (``format_version`` 3, ``docs/scene_graph.md``; the pydantic models and JSON Schema of
``igv.scene_graph.schema``): a JSON object with ``format_version``, ``provenance``, ``rooms``,
``anchors`` (with the lifelong fields ``belief``, ``last_seen``, ``created_by``, ``confirmed_by``),
``edges``, the bounded ``history`` of updates (``igv.scene_graph.history``) and a free-form
``metadata`` object. Loading validates the file against the schema of its version (1, 2 and 3 are
read; 1 and 2 give belief 1, last_seen None and an empty history) and then the references between
fields, and rejects unknown versions and malformed fields with a :class:`SceneGraphFormatError`
naming the file and the field.

Frames: every coordinate is in metres in the map frame of the exploration that built the graph
(``provenance.map_frame``); :meth:`SceneGraph.transformed` moves a graph into another map frame
(``--prior-transform x,y,yaw``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from igv.scene_graph.history import History
from igv.scene_graph.schema import (  # noqa: F401  (re-exported: the format's names live in schema)
    EDGE_KINDS,
    FORMAT_VERSION,
    ROOM_SOURCES,
    SUPPORTED_VERSIONS,
    Provenance,
    SceneGraphFormatError,
    validate_document,
)

EdgeKind = Literal["in_room", "on", "near"]


@dataclass
class Room:
    """A room: polygon (M, 2) in world (x, y). ``source`` is "dataset" for the dataset's own
    room polygons (privileged information, e.g. ProcTHOR) or "segmented" for rooms cut out of
    the explored map by :func:`igv.scene_graph.rooms.segment_rooms` (e.g. Gibson)."""

    id: int
    type: str
    polygon: np.ndarray
    source: Literal["dataset", "segmented"] = "dataset"

    def __post_init__(self) -> None:
        self.polygon = np.asarray(self.polygon, dtype=np.float64)
        if self.polygon.ndim != 2 or self.polygon.shape[1] != 2 or len(self.polygon) < 3:
            raise ValueError(f"room {self.id} polygon must be (M >= 3, 2), got shape {self.polygon.shape}")
        if not np.isfinite(self.polygon).all():
            raise ValueError(f"room {self.id} polygon must be finite")
        if self.source not in ROOM_SOURCES:
            raise ValueError(f"room {self.id} source must be one of {ROOM_SOURCES}, got {self.source!r}")

    @property
    def privileged(self) -> bool:
        """True when the room layout came from the dataset rather than from observations."""
        return self.source == "dataset"

    @property
    def area(self) -> float:
        """Polygon area (shoelace formula), m^2."""
        x, y = self.polygon[:, 0], self.polygon[:, 1]
        return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Boolean per (x, y) row: inside the polygon (even-odd rule; see ``points_in_polygon``)."""
        return points_in_polygon(np.atleast_2d(xy), self.polygon)

    def boundary_distance(self, xy: np.ndarray) -> float:
        """Distance from one point to the polygon's boundary."""
        a = self.polygon
        b = np.roll(a, -1, axis=0)
        ab = b - a
        t = np.clip(
            np.einsum("ij,ij->i", xy - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0, 1
        )
        return float(np.min(np.linalg.norm(a + t[:, None] * ab - xy, axis=1)))


@dataclass
class Anchor:
    """An anchor object instance l_k (a node v_k of the 3DSG)."""

    id: int
    category: str
    confidence: float  # C_conf^(k) in [0, 1] (eq. 2)
    centroid: np.ndarray  # (3,) world
    box_min: np.ndarray  # (3,) axis-aligned box
    box_max: np.ndarray
    num_points: int = 0
    n_obs: int = 1
    room_id: int | None = None
    # Lifelong fields (format version 3, docs/lifelong.md): b_k, the probability that the object is still
    # there (the IGM weighs it in: phi_k ~ b_k S_k); the time of the last search that saw it (None: only
    # the prior's build); which search added it ("prior": the build) and which last confirmed it.
    belief: float = 1.0
    last_seen: float | None = None
    created_by: str = "prior"
    confirmed_by: str | None = None

    def __post_init__(self) -> None:
        self.centroid = np.asarray(self.centroid, dtype=np.float64).reshape(3)
        self.box_min = np.asarray(self.box_min, dtype=np.float64).reshape(3)
        self.box_max = np.asarray(self.box_max, dtype=np.float64).reshape(3)
        if not (
            np.isfinite(self.centroid).all()
            and np.isfinite(self.box_min).all()
            and np.isfinite(self.box_max).all()
        ):
            raise ValueError(f"anchor {self.id} centroid and box must be finite")
        if np.any(self.box_min > self.box_max):
            raise ValueError(f"anchor {self.id} box_min {self.box_min} exceeds box_max {self.box_max}")
        if not 0.0 <= self.confidence <= 1.0:
            raise ValueError(f"anchor {self.id} confidence must lie in [0, 1], got {self.confidence}")
        if not 0.0 <= self.belief <= 1.0:
            raise ValueError(f"anchor {self.id} belief must lie in [0, 1], got {self.belief}")

    @property
    def position_2d(self) -> np.ndarray:
        """mu_k: the centroid projected onto the ground plane (eq. 3)."""
        return self.centroid[:2].copy()

    @property
    def footprint(self) -> tuple[np.ndarray, np.ndarray]:
        """XY box (min, max)."""
        return self.box_min[:2], self.box_max[:2]


@dataclass(frozen=True)
class Edge:
    """A directed relation: in_room (anchor -> room), on (upper -> lower), near (low id -> high id)."""

    kind: EdgeKind
    source: int
    target: int


class EdgeParams(BaseModel):
    """Thresholds of the edge rules (metres)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    # |upper.box_min.z - lower.box_max.z| <= support_gap: 0.08 m covers one 0.05 m voxel of
    # quantisation on each surface plus depth noise.
    support_gap: float = Field(0.08, gt=0)
    # Fraction of the upper box's footprint that must lie over the lower box's footprint.
    min_support_overlap: float = Field(0.3, gt=0, le=1)
    near_distance: float = Field(1.0, gt=0)
    # An anchor whose centroid lies outside every polygon (walls, segmentation gaps) joins the
    # nearest room whose boundary is within this distance.
    room_margin: float = Field(0.3, ge=0)


@dataclass
class SceneGraph:
    """Rooms, anchors and edges, plus where they came from (``provenance``; None: unknown, e.g. a graph
    assembled in code or a version-1 file) and free-form metadata (house, seed, coverage, ...)."""

    rooms: list[Room] = field(default_factory=list)
    anchors: list[Anchor] = field(default_factory=list)
    edges: list[Edge] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)
    provenance: Provenance | None = None
    history: History = field(default_factory=History)

    def room(self, room_id: int) -> Room:
        """The room with this id; KeyError naming it otherwise."""
        for r in self.rooms:
            if r.id == room_id:
                return r
        raise KeyError(f"no room with id {room_id}")

    def anchor(self, anchor_id: int) -> Anchor:
        """The anchor with this id; KeyError naming it otherwise."""
        for a in self.anchors:
            if a.id == anchor_id:
                return a
        raise KeyError(f"no anchor with id {anchor_id}")

    def edges_of(self, kind: EdgeKind) -> list[Edge]:
        return [e for e in self.edges if e.kind == kind]

    def find_support(self, anchor_id: int) -> Anchor | None:
        """The anchor this one stands on, or None."""
        for e in self.edges:
            if e.kind == "on" and e.source == anchor_id:
                return self.anchor(e.target)
        return None

    def to_dict(self) -> dict[str, Any]:
        """The file's document (format version :data:`FORMAT_VERSION`)."""
        provenance = self.provenance or Provenance.unknown()
        return {
            "format_version": FORMAT_VERSION,
            "provenance": provenance.model_dump(mode="json"),
            "rooms": [
                {"id": r.id, "type": r.type, "source": r.source, "polygon": r.polygon.tolist()}
                for r in self.rooms
            ],
            "anchors": [
                {
                    "id": a.id,
                    "category": a.category,
                    "confidence": float(a.confidence),
                    "centroid": a.centroid.tolist(),
                    "box_min": a.box_min.tolist(),
                    "box_max": a.box_max.tolist(),
                    "num_points": int(a.num_points),
                    "n_obs": int(a.n_obs),
                    "room_id": a.room_id,
                    "belief": float(a.belief),
                    "last_seen": None if a.last_seen is None else float(a.last_seen),
                    "created_by": a.created_by,
                    "confirmed_by": a.confirmed_by,
                }
                for a in self.anchors
            ],
            "edges": [{"kind": e.kind, "source": e.source, "target": e.target} for e in self.edges],
            "history": self.history.to_dict(),
            "metadata": self.metadata,
        }

    def save(self, path: str | Path) -> Path:
        """Write the versioned JSON file; returns the path. The file is written next to ``path`` and
        renamed over it, so an interrupted save never leaves a half-written graph (nor clobbers the old)."""
        import os

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(self.to_dict(), indent=1)
        partial = path.with_name(f".{path.name}.partial")
        try:
            partial.write_text(text)
            os.replace(partial, path)
        finally:
            partial.unlink(missing_ok=True)
        return path

    def transformed(self, x: float, y: float, yaw: float) -> SceneGraph:
        """A copy moved by the planar rigid transform T = (x, y, yaw) (radians): p' = R(yaw) p + (x, y).

        T maps the graph's map frame (the exploration's) into the target map frame (the robot's current
        ``map``, ``--prior-transform``). Centroids and room polygons move exactly; heights are kept;
        each axis-aligned box becomes the axis-aligned box of its rotated corners (exact for multiples of
        90 degrees, otherwise larger by up to a factor sqrt(2) per side). Ids, edges and room membership
        are kept (a rigid motion changes no containment, support or distance); the centroids of the change
        log move too; the transform is recorded in ``metadata["prior_transforms"]``."""
        import copy

        values = (float(x), float(y), float(yaw))
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"prior transform must be finite (x, y, yaw), got {values}")
        c, s = math.cos(values[2]), math.sin(values[2])
        rot = np.array([[c, -s], [s, c]])
        shift = np.array(values[:2])
        out = copy.deepcopy(self)
        for room in out.rooms:
            room.polygon = room.polygon @ rot.T + shift
        for a in out.anchors:
            a.centroid[:2] = rot @ a.centroid[:2] + shift
            corners = (
                np.array(
                    [
                        [a.box_min[0], a.box_min[1]],
                        [a.box_min[0], a.box_max[1]],
                        [a.box_max[0], a.box_min[1]],
                        [a.box_max[0], a.box_max[1]],
                    ]
                )
                @ rot.T
                + shift
            )
            a.box_min[:2], a.box_max[:2] = corners.min(axis=0), corners.max(axis=0)
        out.history.changes = [_moved_change(c, rot, shift) for c in out.history.changes]
        out.metadata.setdefault("prior_transforms", []).append(
            {"x": values[0], "y": values[1], "yaw": values[2]}
        )
        return out

    @classmethod
    def load(cls, path: str | Path) -> SceneGraph:
        """Read a file written by :meth:`save`; SceneGraphFormatError names the file and field."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise SceneGraphFormatError(f"{path}: cannot read scene graph ({exc.strerror})") from exc
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SceneGraphFormatError(
                f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})"
            ) from exc
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> SceneGraph:
        """Validate and build; ``source`` names the origin in error messages."""
        return _GraphReader(source).read(data)


def _moved_change(change, rot: np.ndarray, shift: np.ndarray):
    """A change-log entry with its centroids moved by the planar transform (rot, shift)."""
    from dataclasses import replace

    def move(c):
        if c is None:
            return None
        xy = rot @ np.array(c[:2]) + shift
        return (float(xy[0]), float(xy[1]), float(c[2]))

    return replace(change, old_centroid=move(change.old_centroid), new_centroid=move(change.new_centroid))


def points_in_polygon(xy: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Boolean per (x, y) row of ``xy``: inside ``polygon`` ((M, 2), not closed), by the even-odd rule.

    A horizontal ray from each point crosses the edges whose endpoints straddle its y (half-open in y,
    so a vertex is counted once); an odd count is inside. Written in numpy rather than with
    matplotlib's Path so reading a scene graph does not import matplotlib (about 0.5 s of start-up).
    Points exactly on an edge may fall either side, as with any crossing test.
    """
    x, y = xy[:, :1], xy[:, 1:2]  # (N, 1) against the (M,) edges
    ax, ay = polygon[:, 0], polygon[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    straddles = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (y - ay) * (bx - ax) / (by - ay)
    crossings = straddles & (x < x_cross)
    return (np.count_nonzero(crossings, axis=1) % 2).astype(bool)


def parse_transform(text: str, what: str = "--prior-transform") -> tuple[float, float, float]:
    """``"x,y,yaw"`` (metres, metres, radians; ``yaw`` may end in ``deg`` for degrees) as a tuple."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise ValueError(f"{what} {text!r}: expected x,y,yaw (metres, metres, radians or e.g. 90deg)")
    yaw_text = parts[2]
    degrees = yaw_text.lower().endswith("deg")
    if degrees:
        yaw_text = yaw_text[:-3]
    try:
        x, y, yaw = float(parts[0]), float(parts[1]), float(yaw_text)
    except ValueError:
        raise ValueError(f"{what} {text!r}: x, y and yaw must be numbers") from None
    if degrees:
        yaw = math.radians(yaw)
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise ValueError(f"{what} {text!r}: values must be finite")
    return x, y, yaw


# ---------------------------------------------------------------------------------------------
# Edge rules


def assign_rooms(anchors: Sequence[Anchor], rooms: Sequence[Room], margin: float = 0.3) -> list[int | None]:
    """Room id per anchor: the smallest polygon containing its centroid (x, y); else the room
    whose boundary is nearest when within ``margin``; else None."""
    out: list[int | None] = []
    by_area = sorted(rooms, key=lambda r: r.area)
    for a in anchors:
        xy = a.centroid[:2]
        inside = next((r.id for r in by_area if r.contains(xy)[0]), None)
        if inside is None and rooms:
            dists = [r.boundary_distance(xy) for r in rooms]
            k = int(np.argmin(dists))
            inside = rooms[k].id if dists[k] <= margin else None
        out.append(inside)
    return out


def _footprint_overlap_fraction(upper: Anchor, lower: Anchor) -> float:
    """Fraction of the upper footprint over the lower one; a degenerate (zero-area) upper
    footprint counts as fully supported when its centre lies over the lower footprint."""
    (ua, ub), (la, lb) = upper.footprint, lower.footprint
    side = np.clip(np.minimum(ub, lb) - np.maximum(ua, la), 0.0, None)
    area = float(np.prod(ub - ua))
    if area <= 0.0:
        centre = 0.5 * (ua + ub)
        return float(np.all(centre >= la) and np.all(centre <= lb))
    return float(np.prod(side)) / area


def support_edges(
    anchors: Sequence[Anchor], support_gap: float = 0.08, min_overlap: float = 0.3
) -> list[Edge]:
    """``on`` edges: at most one support per anchor, the lower anchor whose top is closest to
    the upper's bottom (then the largest footprint overlap)."""
    edges = []
    for up in anchors:
        best: tuple[float, float, int] | None = None
        for low in anchors:
            if low.id == up.id or low.box_max[2] >= up.box_max[2]:
                continue  # a support must end below the supported object's top
            gap = abs(up.box_min[2] - low.box_max[2])
            if gap > support_gap:
                continue
            overlap = _footprint_overlap_fraction(up, low)
            if overlap < min_overlap:
                continue
            key = (gap, -overlap, low.id)
            if best is None or key < best:
                best = key
        if best is not None:
            edges.append(Edge("on", up.id, best[2]))
    return edges


def near_edges(anchors: Sequence[Anchor], near_distance: float = 1.0) -> list[Edge]:
    """``near`` edges for every pair with 3D centroid distance < near_distance (source < target)."""
    if len(anchors) < 2:
        return []
    c = np.stack([a.centroid for a in anchors])
    ids = np.array([a.id for a in anchors])
    d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=-1)
    i, j = np.nonzero(np.triu(d < near_distance, k=1))
    return [
        Edge("near", int(min(ids[a], ids[b])), int(max(ids[a], ids[b]))) for a, b in zip(i, j, strict=True)
    ]


def compute_edges(
    anchors: Sequence[Anchor], rooms: Sequence[Room], params: EdgeParams | None = None
) -> list[Edge]:
    """All edges; also sets each anchor's ``room_id``."""
    p = params or EdgeParams()
    edges: list[Edge] = []
    for a, room_id in zip(anchors, assign_rooms(anchors, rooms, p.room_margin), strict=True):
        a.room_id = room_id
        if room_id is not None:
            edges.append(Edge("in_room", a.id, room_id))
    edges += support_edges(anchors, p.support_gap, p.min_support_overlap)
    edges += near_edges(anchors, p.near_distance)
    return edges


def build_scene_graph(
    anchors: Iterable[Anchor],
    rooms: Iterable[Room],
    params: EdgeParams | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> SceneGraph:
    """A SceneGraph with rooms assigned and all edges computed."""
    anchors, rooms = list(anchors), list(rooms)
    edges = compute_edges(anchors, rooms, params)
    meta = dict(metadata or {})
    meta.setdefault("edge_params", (params or EdgeParams()).model_dump())
    return SceneGraph(rooms=rooms, anchors=anchors, edges=edges, metadata=meta)


# ---------------------------------------------------------------------------------------------
# Split anchors: one object seen in pieces


class SplitMergeParams(BaseModel):
    """Thresholds of :func:`merge_split_anchors` (metres unless stated; tuned on the train houses)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    # Largest horizontal gap between two pieces' boxes: an occluded stretch of a counter or sofa front.
    max_gap: float = Field(1.0, ge=0)
    # The union's (long, short, height) may exceed the category's size prior by this fraction plus
    # ``size_margin`` (box corners are voxel centres: up to half a voxel inside the true surface).
    size_tolerance: float = Field(0.1, ge=0)
    size_margin: float = Field(0.05, ge=0)
    # A piece whose footprint (long, short) reaches the category's smallest object's footprint minus
    # ``whole_margin`` is a whole object: two such pieces are two objects (two beds side by side).
    whole_margin: float = Field(0.1, ge=0)
    # With free-space evidence: a gap region whose cells were observed free over more than this fraction
    # separates the pieces.
    max_free_fraction: float = Field(0.3, ge=0, le=1)


FreeFraction = Callable[[np.ndarray, np.ndarray, float, float], float]


def _xy_gap(a: Anchor, b: Anchor) -> float:
    """Largest per-axis horizontal separation of two boxes (0 when they overlap or touch)."""
    sep = np.maximum(np.maximum(a.box_min - b.box_max, b.box_min - a.box_max), 0.0)
    return float(sep[:2].max())


def _gap_region(a: Anchor, b: Anchor) -> tuple[np.ndarray, np.ndarray]:
    """XY box between two boxes: per axis the overlap of their intervals, or the gap between them."""
    lo = np.minimum(np.maximum(a.box_min[:2], b.box_min[:2]), np.minimum(a.box_max[:2], b.box_max[:2]))
    hi = np.maximum(np.maximum(a.box_min[:2], b.box_min[:2]), np.minimum(a.box_max[:2], b.box_max[:2]))
    return lo, hi


def union_fits_size(a: Anchor, b: Anchor, size: tuple[float, float, float], params: SplitMergeParams) -> bool:
    """Whether the union box of two anchors fits the category's (long, short, height) size prior."""
    ext = np.maximum(a.box_max, b.box_max) - np.minimum(a.box_min, b.box_min)
    dims = np.array([max(ext[0], ext[1]), min(ext[0], ext[1]), ext[2]])
    return bool(np.all(dims <= np.asarray(size) * (1.0 + params.size_tolerance) + params.size_margin))


def is_whole(a: Anchor, min_size: tuple[float, float, float], params: SplitMergeParams) -> bool:
    """Whether an anchor's footprint is as large as the category's smallest object (minus a margin)."""
    ext = a.box_max[:2] - a.box_min[:2]
    dims = np.array([ext.max(), ext.min()])
    return bool(np.all(dims >= np.asarray(min_size[:2]) - params.whole_margin))


def _separated(
    a: Anchor,
    b: Anchor,
    others: Sequence[Anchor],
    params: SplitMergeParams,
    free_fraction: FreeFraction | None,
) -> bool:
    """Evidence that the space between two pieces is not the object: it was seen free, or another
    object stands in it (a night stand between two beds)."""
    if _xy_gap(a, b) <= 0.0:
        return False  # touching boxes leave no room for anything between them
    lo, hi = _gap_region(a, b)
    z0 = max(a.box_min[2], b.box_min[2])
    z1 = min(a.box_max[2], b.box_max[2])
    for o in others:
        if o.id in (a.id, b.id):
            continue
        stands_in_band = o.box_min[2] < 0.5 * (z0 + z1) and o.box_max[2] > z0
        if stands_in_band and np.all(o.box_max[:2] > lo) and np.all(o.box_min[:2] < hi):
            return True
    return free_fraction is not None and free_fraction(lo, hi, z0, z1) > params.max_free_fraction


def _union(a: Anchor, b: Anchor, new_id: int) -> Anchor:
    """One anchor from two pieces: centroid weighted by voxel count, union box, summed points. C_conf
    and n_obs are the larger of the two (the pieces were mostly seen in the same frames; summing would
    count those frames twice)."""
    wa, wb = max(a.num_points, 1), max(b.num_points, 1)
    return Anchor(
        id=new_id,
        category=a.category,
        confidence=max(a.confidence, b.confidence),
        centroid=(a.centroid * wa + b.centroid * wb) / (wa + wb),
        box_min=np.minimum(a.box_min, b.box_min),
        box_max=np.maximum(a.box_max, b.box_max),
        num_points=a.num_points + b.num_points,
        n_obs=max(a.n_obs, b.n_obs),
        room_id=a.room_id,
    )


def merge_split_anchors(
    anchors: Sequence[Anchor],
    params: SplitMergeParams | None = None,
    size_prior: Mapping[str, tuple[float, float, float]] | None = None,
    free_fraction: FreeFraction | None = None,
    min_size_prior: Mapping[str, tuple[float, float, float]] | None = None,
) -> list[Anchor]:
    """Join anchors that are pieces of one object (a counter whose middle a stool hides, a bed seen as
    its foot face and its far side).

    Rule: two anchors of the same category merge when (1) their boxes are at most ``max_gap`` apart
    horizontally and overlap in height, (2) their union fits the category's largest size
    (``sizes.CATEGORY_SIZES``: two chairs side by side make a box no single chair has), (3) they are
    not both whole objects (each footprint at least the category's smallest footprint,
    ``sizes.CATEGORY_MIN_SIZES``: two twin beds side by side fit a king bed's box, but each is a whole
    bed; a piece of an occluded object is a face or a fragment), and (4) nothing says the space between
    them is empty: no other anchor stands in it (a night stand between two beds) and, when
    ``free_fraction(lo_xy, hi_xy, z0, z1)`` is given, the gap's cells were not observed free over the
    height band (off by default: chairs, TVs and fridges have open space between their visible parts,
    and on the train houses the test blocked more true merges than it prevented; docs/prior.md).
    Pairs are merged closest first, and
    the merged anchor is tested again, so a counter in five pieces becomes one. Categories without a
    size prior are never merged. This extends the box-overlap association of frame-to-frame mergers
    (``InstanceMerger``; Hydra/Kimera-style same-label box overlap) to pieces that an occlusion keeps
    apart, which overlap tests cannot join (docs/prior.md: every furniture false positive was such a
    piece). Returns new anchors with ids 0..M-1 (input order of the surviving pieces).
    """
    from igv.knowledge.sizes import CATEGORY_MIN_SIZES, CATEGORY_SIZES

    p = params or SplitMergeParams()
    prior = CATEGORY_SIZES if size_prior is None else size_prior
    smallest = CATEGORY_MIN_SIZES if min_size_prior is None else min_size_prior
    pool = list(anchors)
    while True:
        best: tuple[float, int, int] | None = None
        for i, a in enumerate(pool):
            size = prior.get(a.category)
            if size is None:
                continue
            for j in range(i + 1, len(pool)):
                b = pool[j]
                if b.category != a.category:
                    continue
                gap = _xy_gap(a, b)
                z_overlap = min(a.box_max[2], b.box_max[2]) - max(a.box_min[2], b.box_min[2])
                if gap > p.max_gap or z_overlap < -p.size_margin or (best is not None and gap >= best[0]):
                    continue
                small = smallest.get(a.category)
                if small is not None and is_whole(a, small, p) and is_whole(b, small, p):
                    continue
                if union_fits_size(a, b, size, p) and not _separated(a, b, pool, p, free_fraction):
                    best = (gap, i, j)
        if best is None:
            break
        _, i, j = best
        merged = _union(pool[i], pool[j], pool[i].id)
        pool = [merged if k == i else x for k, x in enumerate(pool) if k != j]
    for k, a in enumerate(pool):
        a.id = k
    return pool


def anchors_from_merger(
    anchor_arrays: Mapping[str, np.ndarray], category_names: Sequence[str] | Mapping[int, str]
) -> list[Anchor]:
    """Anchors from ``InstanceMerger.anchors()`` arrays; category ids name into ``category_names``."""
    out = []
    for k in range(len(anchor_arrays["id"])):
        cat = int(anchor_arrays["category"][k])
        try:
            name = category_names[cat]
        except (IndexError, KeyError):
            raise KeyError(
                f"anchor {int(anchor_arrays['id'][k])}: category id {cat} has no name "
                f"(category_names has {len(category_names)} entries)"
            ) from None
        out.append(
            Anchor(
                id=int(anchor_arrays["id"][k]),
                category=str(name),
                confidence=float(anchor_arrays["confidence"][k]),
                centroid=anchor_arrays["centroid"][k],
                box_min=anchor_arrays["box_min"][k],
                box_max=anchor_arrays["box_max"][k],
                num_points=int(anchor_arrays["num_points"][k]),
                n_obs=int(anchor_arrays["n_obs"][k]),
            )
        )
    return out


# ---------------------------------------------------------------------------------------------
# Reading with field-level errors


class _GraphReader:
    """Validates a decoded JSON document against the schema of its version (``schema``), then the
    references between fields; every error names the source and the field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, problem: str) -> SceneGraphFormatError:
        return SceneGraphFormatError(f"{self.source}: field '{where}': {problem}")

    def read(self, data: Any) -> SceneGraph:
        doc = validate_document(data, self.source)
        rooms = []
        for i, r in enumerate(doc.rooms):
            try:
                rooms.append(Room(id=r.id, type=r.type, polygon=np.asarray(r.polygon), source=r.source))
            except ValueError as exc:
                raise self.fail(f"rooms[{i}].polygon", str(exc)) from None
        anchors = []
        for i, a in enumerate(doc.anchors):
            box_min, box_max = np.asarray(a.box_min), np.asarray(a.box_max)
            if np.any(box_min > box_max):
                raise self.fail(
                    f"anchors[{i}].box_max", f"box_min {box_min.tolist()} exceeds box_max {box_max.tolist()}"
                )
            anchors.append(
                Anchor(
                    id=a.id,
                    category=a.category,
                    confidence=a.confidence,
                    centroid=np.asarray(a.centroid),
                    box_min=box_min,
                    box_max=box_max,
                    num_points=a.num_points,
                    n_obs=a.n_obs,
                    room_id=a.room_id,
                    # Versions 1 and 2 had no beliefs: every anchor is as the prior's build left it.
                    belief=getattr(a, "belief", 1.0),
                    last_seen=getattr(a, "last_seen", None),
                    created_by=getattr(a, "created_by", "prior"),
                    confirmed_by=getattr(a, "confirmed_by", None),
                )
            )
        self.unique_ids(rooms, "rooms")
        self.unique_ids(anchors, "anchors")
        room_ids = {r.id for r in rooms}
        for i, a in enumerate(anchors):
            if a.room_id is not None and a.room_id not in room_ids:
                raise self.fail(f"anchors[{i}].room_id", f"room {a.room_id} does not exist")
        anchor_ids = {a.id for a in anchors}
        edges = []
        for i, e in enumerate(doc.edges):
            if e.source not in anchor_ids:
                raise self.fail(f"edges[{i}].source", f"anchor {e.source} does not exist")
            if e.target not in (room_ids if e.kind == "in_room" else anchor_ids):
                kind = "room" if e.kind == "in_room" else "anchor"
                raise self.fail(f"edges[{i}].target", f"{kind} {e.target} does not exist")
            edges.append(Edge(e.kind, e.source, e.target))
        provenance = getattr(doc, "provenance", None)
        history = History.from_model(doc.history) if hasattr(doc, "history") else History()
        for i, c in enumerate(history.changes):
            if c.anchor not in anchor_ids:
                raise self.fail(f"history.changes[{i}].anchor", f"anchor {c.anchor} does not exist")
        return SceneGraph(
            rooms=rooms,
            anchors=anchors,
            edges=edges,
            metadata=doc.metadata,
            provenance=provenance,
            history=history,
        )

    def unique_ids(self, items: Sequence[Room] | Sequence[Anchor], name: str) -> None:
        seen: set[int] = set()
        for i, item in enumerate(items):
            if item.id in seen:
                raise self.fail(f"{name}[{i}].id", f"duplicate id {item.id}")
            seen.add(item.id)
