"""The published scene-graph file format: pydantic models, the JSON Schema they export, and validation.

``docs/scene_graph.md`` describes every field; this module is its machine-readable form. The models
below are what :meth:`igv.scene_graph.graph.SceneGraph.load` (and so ``igv prior show/eval``,
``igv search --prior``, ``igv replay`` and the ROS node) validates every file against before reading it:
a wrong version or a missing, misspelt or mistyped field fails with :class:`SceneGraphFormatError`
naming the file and the field (``anchors[3].centroid``). Checks that span fields (unique ids, edges and
rooms that exist, ``box_min <= box_max``) follow in ``graph``.

Versions (the version policy of ``docs/scene_graph.md``): a reader accepts every version in
:data:`SUPPORTED_VERSIONS` and writes :data:`FORMAT_VERSION`. Version 1 had no ``provenance``;
version 2 adds it (required); version 3 adds what the lifelong update (``igv.scene_graph.update``,
``docs/lifelong.md``) keeps: per anchor ``belief``, ``last_seen``, ``created_by`` and ``confirmed_by``, and
the graph's bounded ``history`` (change log and the ids of the searches applied). Reading a version-1 or
-2 file gives every anchor belief 1, last_seen null, created_by "prior" and an empty history. A new
required field, a removed field or a changed meaning or unit is a new version; the free-form
``metadata`` object may grow without one. Unknown fields outside ``metadata`` are errors (a misspelt
key is never silently ignored).

``scene_graph_json_schema()`` exports the JSON Schema (draft 2020-12) of the version written; the
copy in ``docs/scene_graph.schema.json`` is checked against it by the tests.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    ValidationError,
    WithJsonSchema,
)

FORMAT_VERSION = 3
SUPPORTED_VERSIONS = (1, 2, 3)
ROOM_SOURCES = ("dataset", "segmented")
EDGE_KINDS = ("in_room", "on", "near")
PROVENANCE_SOURCES = ("simulator", "bag", "frames", "unknown")
CHANGE_KINDS = ("confirm", "move", "add", "lose_belief")
SCHEMA_ID = f"urn:igv:scene-graph:{FORMAT_VERSION}"


class SceneGraphFormatError(ValueError):
    """A scene-graph file that cannot be read: names the file and the offending field."""


def _finite_vector(n: int):
    def check(value: Any) -> list[float]:
        ok = isinstance(value, (list, tuple)) and len(value) == n
        ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        if not ok:
            raise ValueError(f"expected {n} numbers, got {value!r}")
        if not all(math.isfinite(v) for v in value):
            raise ValueError(f"values must be finite, got {list(value)!r}")
        return [float(v) for v in value]

    schema = {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}
    return Annotated[list[float], PlainValidator(check), WithJsonSchema(schema)]


Vec3 = _finite_vector(3)
Point2 = _finite_vector(2)
NonNegInt = Annotated[int, Field(ge=0)]


def _finite(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"value must be finite, got {value!r}")
    return float(value)


FiniteFloat = Annotated[float, PlainValidator(_finite), WithJsonSchema({"type": "number"})]


class _Strict(BaseModel):
    # strict: no "1" for 1, no true for 1; extra="forbid": a misspelt key is an error.
    model_config = ConfigDict(strict=True, extra="forbid")


class RoomModel(_Strict):
    """A room node: its id, type (e.g. "Kitchen"; "room" when unnamed), where it came from, polygon."""

    id: int = Field(description="unique among rooms")
    type: str = Field(description='room type, e.g. "Bedroom"; "room" for an unnamed segmented room')
    source: Literal["dataset", "segmented"] = Field(
        description="dataset: the dataset's polygon (privileged); segmented: cut out of observed free space"
    )
    polygon: list[Point2] = Field(
        min_length=3, description="outline [[x, y], ...] in metres, map frame, not closed (last != first)"
    )


class AnchorModel(_Strict):
    """An anchor object instance l_k (paper Sec. II-A)."""

    id: int = Field(description="unique among anchors")
    category: str = Field(description='category name of the vocabulary, e.g. "DiningTable"')
    confidence: float = Field(ge=0, le=1, description="C_conf of eq. 2, in [0, 1]")
    centroid: Vec3 = Field(description="[x, y, z] metres, map frame; (x, y) is mu_k of eq. 3")
    box_min: Vec3 = Field(description="axis-aligned box corner [x, y, z], metres, map frame")
    box_max: Vec3 = Field(description="opposite corner, box_min <= box_max per axis")
    num_points: NonNegInt = Field(description="fused voxels (or points) that support the anchor")
    n_obs: NonNegInt = Field(description="frames that observed it")
    room_id: int | None = Field(None, description="id of the room containing it, null when none")


class AnchorModelV3(AnchorModel):
    """An anchor of format version 3: the version-2 fields plus what the lifelong update keeps."""

    belief: float = Field(
        ge=0, le=1, description="b_k: probability that the object is still there (IGM weight phi_k ~ b_k S_k)"
    )
    last_seen: FiniteFloat | None = Field(
        description="time of the last search that detected it (sequence index or seconds); "
        "null: only the prior's build"
    )
    created_by: str = Field(description='"prior" for the graph\'s build, else the search that added it')
    confirmed_by: str | None = Field(description="the last search that detected it again; null when none")


class ChangeValues(_Strict):
    """An anchor's belief and centroid before or after a change."""

    belief: float = Field(ge=0, le=1)
    centroid: Vec3


class ChangeModel(_Strict):
    """One entry of the change log: what a search changed on one anchor."""

    time: FiniteFloat = Field(description="the search's time (SearchEvidence.time)")
    evidence: str = Field(description="id of the search evidence that made the change")
    anchor: int = Field(description="anchor id")
    kind: Literal["confirm", "move", "add", "lose_belief"] = Field(
        description="confirm: detected again in place; move: detected again, centroid refined by >= "
        "move_threshold; add: a detection with no anchor near; lose_belief: well observed, not detected"
    )
    old: ChangeValues | None = Field(description="before (null for add)")
    new: ChangeValues = Field(description="after")


class AppliedEvidence(_Strict):
    """A search whose evidence was applied (applying it again changes nothing)."""

    id: str = Field(description="content hash of the evidence (SearchEvidence.evidence_id)")
    time: FiniteFloat
    source: str = Field(description="where the evidence came from, e.g. the run folder")


class HistoryModel(_Strict):
    """The graph's bounded history; the oldest entries beyond the bound are dropped and counted."""

    changes: list[ChangeModel]
    dropped_changes: NonNegInt = Field(description="oldest change entries dropped by the bound")
    evidence: list[AppliedEvidence]
    dropped_evidence: NonNegInt = Field(description="oldest applied-evidence ids dropped by the bound")


class EdgeModel(_Strict):
    """A directed relation between two nodes."""

    kind: Literal["in_room", "on", "near"] = Field(
        description="in_room: anchor -> room; on: upper anchor -> supporting anchor; near: anchor -> anchor"
    )
    source: int = Field(description="anchor id")
    target: int = Field(description="room id for in_room, anchor id otherwise")


class FrameCounts(_Strict):
    """How many frames the builder saw, labelled and fused, and skipped (bad depth or pose)."""

    seen: NonNegInt = Field(description="frames read from the source (every frame feeds the occupancy)")
    used: NonNegInt = Field(description="frames labelled and fused (every frame_stride-th)")
    skipped: NonNegInt = Field(
        description="frames skipped with a warning (missing / malformed depth or pose)"
    )


class Provenance(_Strict):
    """Where the graph came from (format version 2)."""

    source: Literal["simulator", "bag", "frames", "unknown"] = Field(
        description="simulator: a simulated tour; bag: a ROS bag; frames: a folder of RGB-D frames"
    )
    location: str | None = Field(
        description="the bag path, frames folder or houses file#index the frames were read from"
    )
    map_frame: str = Field(description='the frame every coordinate is in (the exploration\'s "map")')
    frames: FrameCounts
    frame_stride: int = Field(ge=1, description="every k-th frame was labelled")
    labeller: str = Field(description='the labelling backend, e.g. "sim-labeller", "grounded-sam"')
    model_dirs: dict[str, str | None] = Field(
        description="local model directories of the labeller by role (grounding, sam); {} for the simulator"
    )
    vocabulary: list[str] = Field(description="the anchor categories the labeller could name")
    igv_version: str = Field(description="version of igv that wrote the file")

    @classmethod
    def unknown(cls) -> Provenance:
        """The provenance of a graph assembled in code (tests, tools) with no recorded source."""
        from igv import __version__

        return cls(
            source="unknown",
            location=None,
            map_frame="map",
            frames=FrameCounts(seen=0, used=0, skipped=0),
            frame_stride=1,
            labeller="unknown",
            model_dirs={},
            vocabulary=[],
            igv_version=__version__,
        )


class _FileBase(_Strict):
    rooms: list[RoomModel]
    anchors: list[AnchorModel]
    edges: list[EdgeModel]
    metadata: dict[str, Any] = Field(
        default_factory=dict, description="free-form: build settings, house, seed, diagnostics"
    )


class SceneGraphFileV1(_FileBase):
    """Format version 1 (read only): no provenance."""

    format_version: Literal[1]


class SceneGraphFileV2(_FileBase):
    """Format version 2 (read only): provenance, no beliefs or history."""

    format_version: Literal[2]
    provenance: Provenance


class SceneGraphFileV3(_FileBase):
    """A scene-graph file, format version 3 (the version written)."""

    model_config = ConfigDict(title="IGV scene graph", strict=True, extra="forbid")

    format_version: Literal[3] = Field(description="3; readers reject versions they do not know")
    provenance: Provenance
    anchors: list[AnchorModelV3]
    history: HistoryModel


MODELS: dict[int, type[_FileBase]] = {1: SceneGraphFileV1, 2: SceneGraphFileV2, 3: SceneGraphFileV3}


def scene_graph_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the file version written (:data:`FORMAT_VERSION`)."""
    schema = SceneGraphFileV3.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID, **schema}


def _location(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _problem(error: dict[str, Any]) -> str:
    kind, msg = error["type"], error["msg"]
    if kind == "missing":
        return "missing"
    if kind == "extra_forbidden":
        return "unknown field (not part of the format; misspelt?)"
    if kind == "value_error":
        return msg.removeprefix("Value error, ")
    given = error.get("input")
    shown = repr(given)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{msg}, got {shown}"


def validate_document(data: Any, source: str) -> _FileBase:
    """The validated model of a decoded scene-graph document; SceneGraphFormatError names source and field."""
    if not isinstance(data, dict):
        raise SceneGraphFormatError(f"{source}: expected a JSON object, got {type(data).__name__}")
    if "format_version" not in data:
        raise SceneGraphFormatError(f"{source}: field 'format_version': missing")
    version = data["format_version"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise SceneGraphFormatError(
            f"{source}: field 'format_version': expected an integer, got {type(version).__name__}"
        )
    if version not in SUPPORTED_VERSIONS:
        raise SceneGraphFormatError(
            f"{source}: field 'format_version': version {version} is not supported (this igv reads "
            f"{', '.join(map(str, SUPPORTED_VERSIONS))})"
        )
    try:
        return MODELS[version].model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        first = errors[0]
        more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        raise SceneGraphFormatError(
            f"{source}: field '{_location(first['loc'])}': {_problem(first)}{more}"
        ) from None
