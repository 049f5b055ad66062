"""The lifelong scene-graph update: revise the prior of time T from the evidence of each search.

The paper's IGM is built once from the scene graph of time T (Sec. II-A). A robot that lives in a home
searches again and again; every search shows where objects are now and where they no longer are. This
module turns one search's evidence (:class:`SearchEvidence`: its detections and the per-cell observation
confidence of its map) into a revised graph (:func:`update_graph`, a pure function):

* **confirm / move**: a detection cluster of an anchor's category within ``match_radius`` of its
  footprint box (xy of box_min / box_max, distance 0 inside: a detection is the centre of the *visible*
  surface, which for a bed or a sofa lies far from the box centre): the belief rises by Bayes with the
  detector's likelihood ratio; the ground position of a small anchor moves a fraction ``position_gain``
  towards the detection, a large one's only when the detection lies outside its footprint
  (:func:`refinement_shift`; logged as ``move`` when it moved >= ``move_threshold``); ``last_seen``
  becomes the search's time;
* **add**: a trusted detection cluster with no anchor of its category within ``match_radius`` of the
  cluster (footprint distance): a new anchor in the room that contains it, its belief the Bayes
  posterior of ``new_anchor_prior``;
* **lose_belief**: an anchor of a *searched* category (the target, and the vocabulary of the search's
  survey when it had one: ``igv.planning.survey``) whose
  footprint was well observed (``observed >= min_observed``) with no detection of its category within
  ``match_radius`` of its footprint:
  the belief falls by Bayes with the miss probability of the detection model,
  b' = b (1 - P_d) / (b (1 - P_d) + (1 - b)(1 - f)), P_d = o * P(detect | present, d, a) (``DetectionModel``).

Beliefs never reach 0: an anchor at ``belief_floor`` stays in the graph (and its file) and contributes
~nothing to the IGM (phi_k ~ b_k S_k, ``igv.scene_graph.igm``), and can be confirmed back. Every change
goes to the graph's bounded change log (``igv.scene_graph.history``); the evidence's content hash goes to
its list of applied searches, so applying the same evidence twice changes nothing. ``docs/lifelong.md``
states the model and its constants.

Robot-side: imports nothing from ``igv.sim``. The detection model's defaults are the simulated
detector's error model (``igv.sim.perception.sim_detector.SimDetectorParams``); for a real detector
the user sets the curve (``DetectionModel``), e.g. fitted to its recall against distance.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from igv.knowledge.categories import normalise_category
from igv.perception.detection_model import DetectionModel
from igv.scene_graph.graph import (
    Anchor,
    Edge,
    EdgeParams,
    SceneGraph,
    assign_rooms,
    near_edges,
    support_edges,
)
from igv.scene_graph.history import AppliedSearch, Change, centroid_tuple

EVIDENCE_FORMAT = "igv-search-evidence"
EVIDENCE_VERSION = 1
EVIDENCE_FILE = "evidence.npz"  # RUN_DIR/evidence.npz, written by every `igv search`


class EvidenceFormatError(ValueError):
    """A search-evidence file or object that cannot be used: names the file (or object) and the field."""


class EvidenceMismatchError(ValueError):
    """Evidence that does not belong to the graph: another house, or a map grid that covers none of it."""


# ---------------------------------------------------------------------------------------------
# Evidence


@dataclass(frozen=True, eq=False)
class Detection3D:
    """One detection of a search, map frame: position (3,) metres, category, detector score in [0, 1],
    the agent's trust flag (line of sight, not cut by the border, not a goal it rejected) and the step."""

    position: np.ndarray
    category: str
    score: float
    trusted: bool
    step: int

    def __post_init__(self) -> None:
        pos = np.asarray(self.position, dtype=np.float64)
        if pos.shape != (3,) or not np.isfinite(pos).all():
            raise EvidenceFormatError(f"detection position must be 3 finite numbers, got {self.position!r}")
        object.__setattr__(self, "position", pos)
        if not isinstance(self.category, str) or not self.category.strip():
            raise EvidenceFormatError(f"detection category must be a non-empty name, got {self.category!r}")
        if not (math.isfinite(self.score) and 0.0 <= self.score <= 1.0):
            raise EvidenceFormatError(f"detection score must lie in [0, 1], got {self.score!r}")
        object.__setattr__(self, "score", float(self.score))
        object.__setattr__(self, "trusted", bool(self.trusted))
        object.__setattr__(self, "step", int(self.step))


@dataclass
class SearchEvidence:
    """What one search saw: its detections and how well it observed each cell of its map grid.

    ``observed`` (H, W) float32 in [0, 1] per cell, 0 = never seen (``evidence_from_agent``: M_exp times
    the VLM-SM confidence C_t of eq. 8); cell (row, col) covers x in origin_x + [col, col + 1) * res,
    y in origin_y + [row, row + 1) * res. ``nearest_view`` (H, W) metres: how close the camera came to
    each cell (None: ``UpdateParams.default_view_distance`` everywhere). A miss only counts for
    ``searched_categories`` (the detector looked for nothing else)."""

    time: float
    searched_categories: tuple[str, ...]
    detections: list[Detection3D]
    observed: np.ndarray
    grid_origin: tuple[float, float]
    grid_resolution: float
    nearest_view: np.ndarray | None = None
    source: str = "search"
    house: str | None = None  # the house / home the search ran in; checked against metadata["house"]

    def __post_init__(self) -> None:
        self.validate("SearchEvidence")

    def validate(self, where: str) -> None:
        """Raise EvidenceFormatError naming ``where`` and the field when a field is malformed."""

        def bad(name: str, problem: str) -> EvidenceFormatError:
            return EvidenceFormatError(f"{where}: field '{name}': {problem}")

        if (
            isinstance(self.time, bool)
            or not isinstance(self.time, (int, float))
            or not math.isfinite(self.time)
        ):
            raise bad("time", f"expected a finite number, got {self.time!r}")
        self.time = float(self.time)
        if isinstance(self.searched_categories, str):
            raise bad("searched_categories", "expected a list of names, got one string")
        self.searched_categories = tuple(self.searched_categories)
        if not all(isinstance(c, str) and c.strip() for c in self.searched_categories):
            raise bad("searched_categories", f"expected non-empty names, got {self.searched_categories!r}")
        obs = np.asarray(self.observed)
        if obs.ndim != 2 or obs.size == 0:
            raise bad("observed", f"expected a non-empty (H, W) grid, got shape {obs.shape}")
        obs = obs.astype(np.float32)
        if not np.isfinite(obs).all() or obs.min() < 0.0 or obs.max() > 1.0:
            raise bad("observed", "values must be finite and lie in [0, 1]")
        self.observed = obs
        if self.nearest_view is not None:
            near = np.asarray(self.nearest_view, dtype=np.float32)
            if near.shape != obs.shape:
                raise bad("nearest_view", f"grid {near.shape} does not match observed {obs.shape}")
            if np.isnan(near).any() or (near < 0).any():
                raise bad("nearest_view", "distances must be >= 0 (inf for cells never approached)")
            self.nearest_view = near
        origin = tuple(float(v) for v in self.grid_origin)
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise bad("grid_origin", f"expected (x, y) finite metres, got {self.grid_origin!r}")
        self.grid_origin = origin
        if not (math.isfinite(self.grid_resolution) and self.grid_resolution > 0):
            raise bad("grid_resolution", f"expected > 0 metres, got {self.grid_resolution!r}")
        self.grid_resolution = float(self.grid_resolution)
        for i, d in enumerate(self.detections):
            if not isinstance(d, Detection3D):
                raise bad(f"detections[{i}]", f"expected a Detection3D, got {type(d).__name__}")

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the grid, metres."""
        h, w = self.observed.shape
        x0, y0 = self.grid_origin
        return x0, y0, x0 + w * self.grid_resolution, y0 + h * self.grid_resolution

    def _meta(self) -> dict[str, Any]:
        return {
            "format": EVIDENCE_FORMAT,
            "format_version": EVIDENCE_VERSION,
            "time": self.time,
            "searched_categories": list(self.searched_categories),
            "detection_categories": [d.category for d in self.detections],
            "grid_origin": list(self.grid_origin),
            "grid_resolution": self.grid_resolution,
            "source": self.source,
            "house": self.house,
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        n = len(self.detections)
        return {
            "observed": self.observed,
            "nearest_view": np.zeros((0, 0), np.float32) if self.nearest_view is None else self.nearest_view,
            "det_position": np.array([d.position for d in self.detections], dtype=np.float64).reshape(n, 3),
            "det_score": np.array([d.score for d in self.detections], dtype=np.float64),
            "det_trusted": np.array([d.trusted for d in self.detections], dtype=bool),
            "det_step": np.array([d.step for d in self.detections], dtype=np.int64),
        }

    @property
    def evidence_id(self) -> str:
        """Content hash (16 hex digits) of everything the update reads: equal evidence, equal id, also after
        a save/load round trip. The graph's history remembers it (idempotence)."""
        h = hashlib.sha256(json.dumps(self._meta(), sort_keys=True).encode())
        for name, arr in sorted(self._arrays().items()):
            h.update(name.encode())
            h.update(str(arr.shape).encode())
            h.update(np.ascontiguousarray(arr).tobytes())
        return h.hexdigest()[:16]

    def save(self, path: str | Path) -> Path:
        """Write one compressed .npz (the arrays plus a ``meta`` JSON string); atomic like SceneGraph.save."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f".{path.name}.partial")
        try:
            with open(partial, "wb") as f:
                np.savez_compressed(f, meta=np.array(json.dumps(self._meta())), **self._arrays())
            os.replace(partial, path)
        finally:
            partial.unlink(missing_ok=True)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SearchEvidence:
        """Read a file written by :meth:`save`; EvidenceFormatError names the file and the field."""
        path = Path(path)
        if not path.is_file():
            raise EvidenceFormatError(f"{path}: no search evidence file (igv search writes {EVIDENCE_FILE})")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise EvidenceFormatError(f"{path}: not a search-evidence .npz file ({exc})") from None
        return cls._from_arrays(data, str(path))

    @classmethod
    def _from_arrays(cls, data: dict[str, np.ndarray], where: str) -> SearchEvidence:
        def need(name: str) -> np.ndarray:
            if name not in data:
                raise EvidenceFormatError(f"{where}: field '{name}': missing")
            return data[name]

        try:
            meta = json.loads(str(need("meta")))
        except json.JSONDecodeError as exc:
            raise EvidenceFormatError(f"{where}: field 'meta': not valid JSON ({exc.msg})") from None
        if not isinstance(meta, dict) or meta.get("format") != EVIDENCE_FORMAT:
            raise EvidenceFormatError(f"{where}: field 'meta.format': not {EVIDENCE_FORMAT!r}")
        if meta.get("format_version") != EVIDENCE_VERSION:
            raise EvidenceFormatError(
                f"{where}: field 'meta.format_version': version {meta.get('format_version')!r} is not "
                f"supported (this igv reads {EVIDENCE_VERSION})"
            )
        for key in ("time", "searched_categories", "detection_categories", "grid_origin", "grid_resolution"):
            if key not in meta:
                raise EvidenceFormatError(f"{where}: field 'meta.{key}': missing")
        pos, score = need("det_position"), need("det_score")
        trusted, step = need("det_trusted"), need("det_step")
        cats = meta["detection_categories"]
        n = len(cats)
        if pos.shape != (n, 3) or score.shape != (n,) or trusted.shape != (n,) or step.shape != (n,):
            raise EvidenceFormatError(
                f"{where}: field 'det_position': {n} detection categories but arrays of shapes "
                f"{pos.shape}, {score.shape}, {trusted.shape}, {step.shape}"
            )
        try:
            detections = [
                Detection3D(pos[i], cats[i], float(score[i]), bool(trusted[i]), int(step[i]))
                for i in range(n)
            ]
        except EvidenceFormatError as exc:
            raise EvidenceFormatError(f"{where}: field 'detections': {exc}") from None
        near = need("nearest_view")
        return cls(
            time=meta["time"],
            searched_categories=tuple(meta["searched_categories"]),
            detections=detections,
            observed=need("observed"),
            grid_origin=tuple(meta["grid_origin"]),
            grid_resolution=meta["grid_resolution"],
            nearest_view=None if near.size == 0 else near,
            source=str(meta.get("source", "search")),
            house=meta.get("house"),
        )


def evidence_from_agent(
    agent, time: float, source: str = "search", house: str | None = None
) -> SearchEvidence:
    """The evidence of an :class:`igv.planning.agent.IGVAgent` after its episode (``run_episode``).

    Detections: every detector output the agent recorded (``agent.trace.detections``), category the
    agent's target; a detection is trusted when the detector flagged it trustworthy and it is not within
    ``blacklist_radius`` of a goal the agent rejected at close range. With a survey (``agent.survey``,
    ``igv.planning.survey``) also its detections of the anchor vocabulary (``trace.survey_detections``,
    each with its category and the detector's trust flag), and the searched categories are the target
    plus the surveyed vocabulary: a miss counts for every category the detector looked for.
    Observed: M_exp (in view, unoccluded, within explore_range: a target there would have been seen) times
    the VLM-SM confidence C_t (eq. 8: how close to the optical axis the views were; at the image edge
    objects are cut off or missed). Nearest view: distance from each cell to the closest robot position
    of the trajectory (a lower bound of the best viewing distance). A survey of every k-th frame (k > 1)
    looked from fewer frames than the target detector: both then come from the surveyed frames alone
    (``Survey.observed``), so a miss is never counted where a surveyed category was not looked for (the
    target's misses are then conservative: a subset of its frames)."""
    maps = agent.maps
    grid = maps.grid
    blacklist = [np.asarray(b, dtype=np.float64) for b in agent.goals.blacklist]
    radius = agent.config.blacklist_radius
    detections = []
    for step, centroid, score, trusted in agent.trace.detections:
        xy = np.asarray(centroid[:2], dtype=np.float64)
        rejected = any(np.linalg.norm(xy - b) < radius for b in blacklist)
        detections.append(
            Detection3D(centroid, agent.target, float(score), bool(trusted) and not rejected, step)
        )
    survey = getattr(agent, "survey", None)
    searched: tuple[str, ...] = (agent.target,)
    positions = np.asarray(agent.trace.positions, dtype=np.float64).reshape(-1, 2)
    observed = None
    if survey is not None:
        # A rejected goal says the *target* is not there; it says nothing about other categories.
        for step, category, centroid, score, trusted in agent.trace.survey_detections:
            detections.append(Detection3D(centroid, category, float(score), bool(trusted), step))
        searched = tuple(dict.fromkeys((agent.target, *survey.categories)))
        observed = survey.observed()
        if observed is not None:
            positions = positions[np.asarray(agent.trace.survey_steps, dtype=np.int64)]
    if observed is None:
        explored = np.asarray(maps.explored.mask(), dtype=np.float32)
        observed = explored * np.clip(np.asarray(maps.vlm.confidence(), dtype=np.float32), 0.0, 1.0)
    return SearchEvidence(
        time=time,
        searched_categories=searched,
        detections=detections,
        observed=observed,
        grid_origin=(grid.origin_x, grid.origin_y),
        grid_resolution=grid.resolution,
        nearest_view=trajectory_distance(
            positions, (grid.origin_x, grid.origin_y), grid.resolution, grid.shape
        ),
        source=source,
        house=house,
    )


def trajectory_distance(
    positions: np.ndarray, origin: tuple[float, float], resolution: float, shape: tuple[int, int]
) -> np.ndarray:
    """(H, W) float32 metres from each cell centre to the nearest trajectory cell (inf without positions)."""
    from scipy.ndimage import distance_transform_edt

    h, w = shape
    cells = np.floor((positions - np.asarray(origin)) / resolution).astype(np.int64)[:, ::-1]  # (row, col)
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
    if not inside.any():
        return np.full(shape, np.inf, dtype=np.float32)
    free = np.ones(shape, dtype=bool)
    free[cells[inside, 0], cells[inside, 1]] = False
    return (distance_transform_edt(free) * resolution).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# Parameters: the detection model and the update's constants


@dataclass(frozen=True)
class UpdateParams:
    """Constants of :func:`update_graph` (``docs/lifelong.md``; metres unless stated)."""

    detector: DetectionModel = field(default_factory=DetectionModel)
    # P(a detection of the category near the anchor | the object is absent): the detector's false-positive
    # rate (SimDetectorParams.false_positive_rate); untrusted detections (border-cut, too close, a goal the
    # agent rejected) are weaker evidence.
    false_positive_rate: float = 0.05
    untrusted_false_positive_rate: float = 0.2
    min_score: float = 0.3  # detections below this are ignored (AgentConfig.min_detection_score)
    cluster_radius: float = 0.5  # detections of one category this close (ground plane) are one object
    # A cluster this close to the footprint box of an anchor of its category (0 inside) is that anchor
    # (goal_match_radius); the box, not the centroid: a detection is the centre of the visible surface.
    match_radius: float = 0.6
    min_observed: float = 0.5  # an anchor's footprint observed at least this well can lose belief
    min_view_distance: float = 1.0  # views closer than this do not count as better (TrustPolicy.min_distance)
    default_view_distance: float = 2.0  # viewing distance when the evidence has no nearest_view
    belief_max: float = 0.9  # the prior of any update is min(b, belief_max): nothing stays put with certainty
    belief_floor: float = 0.02  # beliefs never fall below this: the anchor stays, contributes ~nothing
    new_anchor_prior: float = 0.5  # P(a new detection cluster is a real object) before its likelihood
    position_gain: float = 0.5  # a confirmed anchor moves this fraction of the way to the detection
    # An anchor whose footprint's longer side is at most this is "small": the visible-surface centre of any
    # view lies within half of it (0.25 m) of the box centre, so every matching detection refines its
    # centroid. A larger anchor moves only for a detection outside its footprint (refinement_shift).
    small_anchor_size: float = 0.5
    move_threshold: float = 0.1  # a confirmation that moves the anchor this far is logged as "move"
    new_anchor_size: float = 0.2  # box side of an added anchor (the detection has no extent)
    room_margin: float = 0.3  # EdgeParams.room_margin for added and moved anchors
    max_changes: int = 2000  # bound of the change log (oldest dropped and counted)
    max_evidence: int = 1000  # bound of the applied-evidence list (idempotence holds within it)

    def __post_init__(self) -> None:
        for name in (
            "false_positive_rate",
            "untrusted_false_positive_rate",
            "min_score",
            "min_observed",
            "belief_max",
            "new_anchor_prior",
            "position_gain",
        ):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0.0 < self.belief_floor < self.belief_max:
            raise ValueError(
                f"need 0 < belief_floor < belief_max, got {self.belief_floor}, {self.belief_max}"
            )
        for name in (
            "cluster_radius",
            "match_radius",
            "new_anchor_size",
            "default_view_distance",
            "small_anchor_size",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("max_changes", "max_evidence"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "detector"}
        out["detector"] = {f.name: getattr(self.detector, f.name) for f in fields(self.detector)}
        return out


# ---------------------------------------------------------------------------------------------
# Bayes updates of the existence belief


def belief_after_detection(belief: float, params: UpdateParams, trusted: bool) -> float:
    """b' = b r / (b r + (1 - b) f): r = recall_max, f the (untrusted) false-positive rate; the prior b is
    capped at belief_max."""
    b = min(belief, params.belief_max)
    r = params.detector.recall_max
    f = params.false_positive_rate if trusted else params.untrusted_false_positive_rate
    den = b * r + (1.0 - b) * f
    return max(params.belief_floor, b * r / den) if den > 0 else b


def belief_after_miss(belief: float, p_detect: float, params: UpdateParams) -> float:
    """b' = b (1 - P_d) / (b (1 - P_d) + (1 - b)(1 - f)), never below belief_floor; the prior b is capped
    at belief_max."""
    b = min(belief, params.belief_max)
    f = params.false_positive_rate
    num = b * (1.0 - p_detect)
    den = num + (1.0 - b) * (1.0 - f)
    return max(params.belief_floor, num / den) if den > 0 else params.belief_floor


# ---------------------------------------------------------------------------------------------
# The update


@dataclass
class _Cluster:
    """Detections of one category that are one object: score-weighted mean position."""

    category: str
    detections: list[Detection3D]

    @property
    def trusted(self) -> bool:
        return any(d.trusted for d in self.detections)

    @property
    def position(self) -> np.ndarray:
        # Trusted detections localise better (untrusted ones are border-cut or too close): use them if any.
        use = [d for d in self.detections if d.trusted] or self.detections
        w = np.array([max(d.score, 1e-6) for d in use])
        return (np.array([d.position for d in use]) * w[:, None]).sum(axis=0) / w.sum()

    @property
    def mean_score(self) -> float:
        return float(np.mean([d.score for d in self.detections]))

    @property
    def views(self) -> int:
        return len({d.step for d in self.detections})


def cluster_detections(detections: list[Detection3D], params: UpdateParams) -> list[_Cluster]:
    """Greedy clustering, best score first: a detection joins the first cluster of its category whose
    position lies within cluster_radius on the ground plane, else starts one (deterministic)."""
    order = sorted((d for d in detections if d.score >= params.min_score), key=lambda d: (-d.score, d.step))
    clusters: list[_Cluster] = []
    for d in order:
        cat = normalise_category(d.category)
        for c in clusters:
            if c.category == cat and np.linalg.norm(c.position[:2] - d.position[:2]) <= params.cluster_radius:
                c.detections.append(d)
                break
        else:
            clusters.append(_Cluster(cat, [d]))
    return clusters


def check_evidence_fits(graph: SceneGraph, evidence: SearchEvidence) -> None:
    """EvidenceMismatchError when the evidence is of another house, or its grid covers no anchor."""
    house = graph.metadata.get("house")
    if house is not None and evidence.house is not None and house != evidence.house:
        raise EvidenceMismatchError(
            f"evidence {evidence.source!r} is of house {evidence.house!r}, the scene graph of {house!r}"
        )
    if not graph.anchors:
        return
    x0, y0, x1, y1 = evidence.bounds
    xy = np.array([a.centroid[:2] for a in graph.anchors])
    inside = (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)
    if not inside.any():
        raise EvidenceMismatchError(
            f"evidence {evidence.source!r}: its map grid x [{x0:.2f}, {x1:.2f}], y [{y0:.2f}, {y1:.2f}] "
            f"covers none of the graph's {len(graph.anchors)} anchors (another house, or another map frame?)"
        )


def _footprint_view(anchor: Anchor, evidence: SearchEvidence, params: UpdateParams) -> tuple[float, float]:
    """(o, d): the best observation confidence over the anchor's footprint cells and the nearest viewing
    distance among the observed ones (0, inf when the footprint is outside the grid)."""
    res = evidence.grid_resolution
    h, w = evidence.observed.shape
    x0, y0 = evidence.grid_origin
    lo, hi = anchor.footprint
    c0, c1 = int(math.floor((lo[0] - x0) / res)), int(math.floor((hi[0] - x0) / res))
    r0, r1 = int(math.floor((lo[1] - y0) / res)), int(math.floor((hi[1] - y0) / res))
    c0, r0 = max(c0, 0), max(r0, 0)
    c1, r1 = min(c1, w - 1), min(r1, h - 1)
    if c0 > c1 or r0 > r1:
        return 0.0, math.inf
    obs = evidence.observed[r0 : r1 + 1, c0 : c1 + 1]
    o = float(obs.max())
    if o <= 0.0:
        return 0.0, math.inf
    if evidence.nearest_view is None:
        return o, params.default_view_distance
    near = evidence.nearest_view[r0 : r1 + 1, c0 : c1 + 1][obs > 0]
    return o, float(near.min())


def detection_probability(
    anchor: Anchor, evidence: SearchEvidence, params: UpdateParams
) -> tuple[float, float]:
    """(o, P_d): P_d = o * P(detect | present, d, a(d)), d = max(nearest view, min_view_distance, the closest
    distance at which the anchor's centroid height is in the frame), a the anchor box's pixel fraction at d
    (``DetectionModel``)."""
    o, d = _footprint_view(anchor, evidence, params)
    if o <= 0.0:
        return 0.0, 0.0
    model = params.detector
    d = max(d, params.min_view_distance, model.distance_in_view(float(anchor.centroid[2])))
    return o, o * model.probability(model.area_fraction(anchor.box_max - anchor.box_min, d), d)


def footprint_distance(anchor: Anchor, xy: np.ndarray) -> float:
    """Ground-plane distance (m) from ``xy`` to the anchor's footprint box (xy of box_min / box_max), 0
    inside or on its edge. Detections are matched by it, not by the centroid distance: a detection's
    position is the centre of the object's *visible* surface, which for a 2 m bed seen from its foot lies
    ~1 m from the box centre but inside the box."""
    lo, hi = anchor.footprint
    p = np.asarray(xy, dtype=np.float64)[:2]
    gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    return float(np.hypot(gap[0], gap[1]))


def _near_anchor(anchor: Anchor, clusters: list[_Cluster], radius: float) -> bool:
    """A cluster of the anchor's category within ``radius`` of its footprint."""
    cat = normalise_category(anchor.category)
    return any(c.category == cat and footprint_distance(anchor, c.position) <= radius for c in clusters)


def _match(graph: SceneGraph, clusters: list[_Cluster], radius: float) -> list[tuple[int, int]]:
    """One-to-one (anchor index, cluster index) pairs of one category whose footprint distance is within
    ``radius``, closest first; ties (several footprints containing the cluster) go to the closer centroid."""
    pairs = []
    for ci, c in enumerate(clusters):
        pos = c.position[:2]
        for ai, a in enumerate(graph.anchors):
            if normalise_category(a.category) == c.category:
                dist = footprint_distance(a, pos)
                if dist <= radius:
                    pairs.append((dist, float(np.linalg.norm(a.centroid[:2] - pos)), ai, ci))
    used_a, used_c, out = set(), set(), []
    for _, _, ai, ci in sorted(pairs):
        if ai not in used_a and ci not in used_c:
            used_a.add(ai)
            used_c.add(ci)
            out.append((ai, ci))
    return out


def update_graph(
    graph: SceneGraph, evidence: SearchEvidence, params: UpdateParams | None = None
) -> SceneGraph:
    """The graph revised by one search (module docstring); ``graph`` is not modified.

    Evidence already applied (its id is in ``graph.history``) returns an unchanged copy."""
    p = params or UpdateParams()
    check_evidence_fits(graph, evidence)
    out = copy.deepcopy(graph)
    eid = evidence.evidence_id
    if out.history.applied(eid):
        return out
    clusters = cluster_detections(evidence.detections, p)
    matches = _match(out, clusters, p.match_radius)
    changes = [_confirm(out.anchors[ai], clusters[ci], evidence, eid, p) for ai, ci in matches]
    changes += _lose_belief(out, {ai for ai, _ in matches}, clusters, evidence, eid, p)
    matched = {ci for _, ci in matches}
    changes += _add(out, [c for ci, c in enumerate(clusters) if ci not in matched], evidence, eid, p)
    moved = {c.anchor for c in changes if c.kind in ("move", "add")}
    if moved:
        _refresh_edges(out, moved, p)
    out.history.record(
        AppliedSearch(eid, evidence.time, evidence.source), changes, p.max_changes, p.max_evidence
    )
    return out


def _confirm(a: Anchor, c: _Cluster, evidence: SearchEvidence, eid: str, p: UpdateParams) -> Change:
    """Anchor ``a`` seen again as cluster ``c``: belief by Bayes, ground position (mu_k of eq. 3) refined
    by :func:`refinement_shift`."""
    old_b, old_c = a.belief, centroid_tuple(a.centroid)
    shift = refinement_shift(a, c.position, p)
    a.centroid[:2] += shift
    a.box_min[:2] += shift
    a.box_max[:2] += shift
    a.belief = belief_after_detection(a.belief, p, c.trusted)
    a.n_obs += c.views
    a.last_seen = evidence.time if a.last_seen is None else max(a.last_seen, evidence.time)
    a.confirmed_by = evidence.source
    kind = "move" if float(np.linalg.norm(shift)) >= p.move_threshold else "confirm"
    return Change(evidence.time, eid, a.id, kind, old_b, old_c, a.belief, centroid_tuple(a.centroid))


def refinement_shift(a: Anchor, position: np.ndarray, p: UpdateParams) -> np.ndarray:
    """The ground shift (2,) of anchor ``a`` confirmed by a detection at ``position``.

    * small anchor (longer footprint side <= ``small_anchor_size``): its centroid is a good estimate of
      where a detection lands, so it moves ``position_gain`` of the way to the detection,
      shift = g (x - mu_k);
    * large anchor: a detection is the centre of one view's visible surface, a point *of* the object, not
      its centre. Inside the footprint it says nothing about where the centre is: no shift. Outside it
      the object moved: the box moves ``position_gain`` of the way to containing the detection,
      shift = g (x - q), q the footprint point closest to x (the smallest move the evidence asks for)."""
    xy = np.asarray(position, dtype=np.float64)[:2]
    lo, hi = a.footprint
    if float(np.max(hi - lo)) <= p.small_anchor_size:
        return p.position_gain * (xy - a.centroid[:2])
    return p.position_gain * (xy - np.clip(xy, lo, hi))


def _lose_belief(
    graph: SceneGraph,
    matched: set[int],
    clusters: list[_Cluster],
    evidence: SearchEvidence,
    eid: str,
    p: UpdateParams,
) -> list[Change]:
    """Anchors of a searched category, well observed, with no detection of their category near: a miss."""
    searched = {normalise_category(c) for c in evidence.searched_categories}
    changes = []
    for ai, a in enumerate(graph.anchors):
        cat = normalise_category(a.category)
        if ai in matched or cat not in searched:
            continue
        # A detection of its category within match_radius of its footprint explains it (two objects seen
        # as one cluster, or the cluster went to another anchor): no miss.
        if _near_anchor(a, clusters, p.match_radius):
            continue
        o, p_detect = detection_probability(a, evidence, p)
        if o < p.min_observed:
            continue
        new_b = belief_after_miss(a.belief, p_detect, p)
        if abs(new_b - a.belief) > 1e-12:
            where = centroid_tuple(a.centroid)
            changes.append(Change(evidence.time, eid, a.id, "lose_belief", a.belief, where, new_b, where))
            a.belief = new_b
    return changes


def _add(
    graph: SceneGraph, clusters: list[_Cluster], evidence: SearchEvidence, eid: str, p: UpdateParams
) -> list[Change]:
    """New anchors for trusted clusters with no anchor of their category within match_radius (of its
    footprint)."""
    changes = []
    next_id = max((a.id for a in graph.anchors), default=-1) + 1
    for c in clusters:
        if not c.trusted:
            continue  # untrusted clusters only confirm: a border-cut view or a rejected goal adds nothing
        pos = c.position
        if any(_near_anchor(a, [c], p.match_radius) for a in graph.anchors):
            continue  # a second cluster of an anchor already confirmed (e.g. both ends of a sofa)
        half = 0.5 * p.new_anchor_size
        anchor = Anchor(
            id=next_id,
            category=c.detections[0].category,
            confidence=c.mean_score,
            centroid=pos,
            box_min=pos - half,
            box_max=pos + half,
            num_points=0,
            n_obs=c.views,
            belief=belief_after_detection(p.new_anchor_prior, p, True),
            last_seen=evidence.time,
            created_by=evidence.source,
        )
        next_id += 1
        graph.anchors.append(anchor)
        changes.append(
            Change(evidence.time, eid, anchor.id, "add", None, None, anchor.belief, centroid_tuple(pos))
        )
    return changes


def _edge_params(graph: SceneGraph, params: UpdateParams) -> EdgeParams:
    stored = graph.metadata.get("edge_params")
    if isinstance(stored, dict):
        try:
            return EdgeParams.model_validate(stored)
        except ValueError:
            pass
    return EdgeParams(room_margin=params.room_margin)


def _refresh_edges(graph: SceneGraph, moved: set[int], params: UpdateParams) -> None:
    """Rooms of the moved / added anchors, then every edge from the anchors (edges are derived data: the
    rules of ``graph.compute_edges`` with the graph's own edge params, ``metadata.edge_params``)."""
    ep = _edge_params(graph, params)
    movers = [a for a in graph.anchors if a.id in moved]
    for a, room_id in zip(movers, assign_rooms(movers, graph.rooms, ep.room_margin), strict=True):
        a.room_id = room_id
    edges = [Edge("in_room", a.id, a.room_id) for a in graph.anchors if a.room_id is not None]
    edges += support_edges(graph.anchors, ep.support_gap, ep.min_support_overlap)
    edges += near_edges(graph.anchors, ep.near_distance)
    graph.edges = edges


def changes_of(graph: SceneGraph, evidence_id: str) -> list[Change]:
    """The change-log entries one evidence made (what ``igv prior update`` reports)."""
    return [c for c in graph.history.changes if c.evidence == evidence_id]


def next_search_time(graph: SceneGraph) -> float:
    """The time of the next search as a sequence index: 1 + the latest time the graph knows (applied
    searches, anchors' last_seen), 1 for a graph never updated."""
    times = [e.time for e in graph.history.evidence] + [
        a.last_seen for a in graph.anchors if a.last_seen is not None
    ]
    return 1.0 + max(times, default=0.0)


@dataclass(frozen=True)
class GraphDiff:
    """Anchor ids by what happened between two versions of a graph (e.g. before and after a sequence)."""

    added: tuple[int, ...]  # in ``after`` only
    moved: tuple[int, ...]  # ground position moved by >= move_threshold
    lost_belief: tuple[int, ...]  # belief fell (and did not move)
    confirmed: tuple[int, ...]  # seen again in place (belief rose or last_seen advanced)
    removed: tuple[int, ...]  # in ``before`` only (never made by update_graph, which deletes nothing)


def diff_graphs(
    before: SceneGraph, after: SceneGraph, move_threshold: float = 0.1, belief_max: float | None = None
) -> GraphDiff:
    """What changed per anchor id between ``before`` and ``after`` (beliefs compared to 1e-9).

    An anchor seen again (``last_seen`` advanced) whose belief is still at least ``belief_max`` (default
    ``UpdateParams().belief_max``) is confirmed, although a prior anchor of belief 1 ends at ~0.99 after a
    confirmation: every update starts from min(b, belief_max), and any later miss would have pushed it
    below belief_max."""
    cap = UpdateParams().belief_max if belief_max is None else belief_max
    old = {a.id: a for a in before.anchors}
    new = {a.id: a for a in after.anchors}
    added, moved, lost, confirmed = [], [], [], []
    for i, a in new.items():
        b = old.get(i)
        seen_again = a.last_seen is not None and a.last_seen != b.last_seen if b is not None else False
        if b is None:
            added.append(i)
        elif np.linalg.norm(a.centroid[:2] - b.centroid[:2]) >= move_threshold:
            moved.append(i)
        elif a.belief > b.belief + 1e-9 or (seen_again and a.belief >= cap - 1e-9):
            confirmed.append(i)
        elif a.belief < b.belief - 1e-9:
            lost.append(i)
        elif seen_again:
            confirmed.append(i)
    removed = [i for i in old if i not in new]
    return GraphDiff(tuple(added), tuple(moved), tuple(lost), tuple(confirmed), tuple(removed))
