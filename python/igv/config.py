"""The run config: one pydantic model for everything a search decides with, loadable from YAML.

Every command that runs the agent (``igv search``, ``bench``, ``demo``, ``replay``, ``ros run``) takes
``--config FILE`` and saves the effective config whole in its outputs (``config.json``); ``igv compare``
reads it back. Sections::

    agent:       goal logic, spin, verification, absences   (igv.planning.agent.AgentConfig)
    maps:        grid, octree, bands, ranges                (igv.mapping.state.MapConfig)
    planner:     IGV-RRT parameters, eqs. 10-13             (igv.planning.planner_config.PlannerConfig)
    perception:  the backends by name and their local model directories, and the survey of the anchor
                 vocabulary that feeds the lifelong prior update (``perception.survey``)

Backends (one spelling everywhere): scorers ``caption`` / ``oracle`` (the simulator's, they read its
ground truth), ``blip2`` (local weights), ``none``; detectors ``sim``, ``grounded-sam``, ``none``; text
embedder ``minilm`` (bundled) or ``numberbatch``. Unknown keys are errors naming the key and the file; a
model directory that does not exist fails at load, naming the key and the path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from igv.mapping.state import MapConfig
from igv.planning.agent import AgentConfig
from igv.planning.planner_config import PlannerConfig

SCORERS = ("caption", "oracle", "blip2", "none")
DETECTORS = ("sim", "grounded-sam", "none")
SIMULATED_SCORERS = ("caption", "oracle")
SIMULATED_DETECTORS = ("sim",)


class ConfigError(ValueError):
    """A config that cannot be used: names the file and the offending key."""


class StrictModel(BaseModel):
    """A config section whose unknown keys are errors (a misspelt key must not be ignored)."""

    model_config = ConfigDict(extra="forbid")


def _spelling(value: Any, known: tuple[str, ...], what: str) -> Any:
    """``grounded_sam`` and other near-misses get the one spelling in the message, not a silent alias."""
    if isinstance(value, str) and value not in known:
        close = [k for k in known if k.replace("-", "_") == value.replace("-", "_").lower()]
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"{what} must be one of {', '.join(known)}; got {value!r}{hint}")
    return value


def _existing_dir(value: Path | None) -> Path | None:
    if value is not None and not Path(value).is_dir():
        raise ValueError(f"model directory {str(value)!r} does not exist")
    return value


class ScorerConfig(StrictModel):
    """The VLM scorer of eq. 6."""

    kind: Literal["caption", "oracle", "blip2", "none"] = "caption"
    weights: Path | None = Field(None, description="BLIP-2 directory written by save_pretrained")
    mode: Literal["itc", "itm"] = "itc"
    device: str = "auto"

    @field_validator("kind", mode="before")
    @classmethod
    def _one_spelling(cls, value: Any) -> Any:
        return _spelling(value, SCORERS, "scorer kind")

    @field_validator("weights")
    @classmethod
    def _exists(cls, value: Path | None) -> Path | None:
        return _existing_dir(value)

    @model_validator(mode="after")
    def _needs_weights(self) -> ScorerConfig:
        if self.kind == "blip2" and self.weights is None:
            raise ValueError("scorer kind 'blip2' needs weights: a local BLIP-2 directory")
        return self

    @property
    def simulated(self) -> bool:
        return self.kind in SIMULATED_SCORERS


class DetectorConfig(StrictModel):
    """The target detector."""

    kind: Literal["sim", "grounded-sam", "none"] = "sim"
    grounding_weights: Path | None = Field(None, description="GroundingDINO directory")
    sam_weights: Path | None = Field(None, description="SAM / MobileSAM directory")
    box_threshold: float = Field(0.35, ge=0, le=1)
    text_threshold: float = Field(0.25, ge=0, le=1)
    device: str = "auto"

    @field_validator("kind", mode="before")
    @classmethod
    def _one_spelling(cls, value: Any) -> Any:
        return _spelling(value, DETECTORS, "detector kind")

    @field_validator("grounding_weights", "sam_weights")
    @classmethod
    def _exists(cls, value: Path | None) -> Path | None:
        return _existing_dir(value)

    @model_validator(mode="after")
    def _needs_weights(self) -> DetectorConfig:
        if self.kind == "grounded-sam" and (self.grounding_weights is None or self.sam_weights is None):
            raise ValueError(
                "detector kind 'grounded-sam' needs grounding_weights and sam_weights (local dirs)"
            )
        return self

    @property
    def simulated(self) -> bool:
        return self.kind in SIMULATED_DETECTORS


class EmbedderConfig(StrictModel):
    """The text embedder of the IGM (eq. 1) and the prompts: the bundled MiniLM or Numberbatch."""

    kind: Literal["minilm", "numberbatch"] = "minilm"
    model_dir: Path | None = None
    numberbatch_path: Path | None = None
    backend: Literal["auto", "onnx", "torch"] = Field(
        "auto",
        description="MiniLM's runtime: onnx (ONNX Runtime, default when installed) or torch; the vectors "
        "agree to ~2e-7, not bit for bit, so a stored run is rerun with the backend it used",
    )

    @field_validator("model_dir")
    @classmethod
    def _exists(cls, value: Path | None) -> Path | None:
        return _existing_dir(value)

    @model_validator(mode="after")
    def _needs_file(self) -> EmbedderConfig:
        if self.kind == "numberbatch" and self.numberbatch_path is None:
            raise ValueError("embedder kind 'numberbatch' needs numberbatch_path")
        return self


class SurveyConfig(StrictModel):
    """The survey of the anchor vocabulary during a search (``igv.planning.survey``, docs/lifelong.md):
    the detector also looks for the prior's other categories, so the prior update sees where they are now
    and where they no longer are. Its detections are evidence only; the goal logic never sees them."""

    enabled: bool | Literal["auto"] = Field(
        "auto",
        description="auto: only when the run updates the prior (igv search --update-prior, the node's "
        "update_prior, the benchmark's igv-rrt-updated); true: always (its detections go to evidence.npz); "
        "false: never",
    )
    every: int = Field(
        2,
        ge=1,
        description="survey every k-th step (steps 0, k, 2k, ...); a miss then counts only where the "
        "surveyed frames looked",
    )
    vocabulary: list[str] | Literal["prior", "anchors"] = Field(
        "prior",
        description="prior: the prior graph's provenance vocabulary (its anchor categories when it records "
        "none); anchors: its anchor categories; or a list of category names. The target is never surveyed "
        "(the search's own detector looks for it every step)",
    )
    seed: int = Field(
        0, description="the simulated detector's survey stream (its own, apart from the search's)"
    )

    @field_validator("enabled", mode="before")
    @classmethod
    def _tristate(cls, value: Any) -> Any:
        if isinstance(value, bool) or value == "auto":
            return value
        raise ValueError(f"expected true, false or 'auto', got {value!r}")

    @field_validator("vocabulary", mode="before")
    @classmethod
    def _names(cls, value: Any) -> Any:
        if value in ("prior", "anchors"):
            return value
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"expected 'prior', 'anchors' or a list of category names, got {value!r}")
        if not value:
            raise ValueError("an empty list surveys nothing (use enabled: false, or 'prior' / 'anchors')")
        for i, v in enumerate(value):
            if not isinstance(v, str) or not v.strip():
                raise ValueError(f"entry {i} must be a category name, got {v!r}")
        names = [v.strip() for v in value]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"names a category twice: {repeated}")
        return names

    def active(self, updates_prior: bool) -> bool:
        """Whether a run surveys: ``enabled`` true / false, or (auto) when it updates the prior."""
        return updates_prior if self.enabled == "auto" else bool(self.enabled)


class PerceptionConfig(StrictModel):
    """Which backends perceive, by name (``igv.runs.backends`` builds them)."""

    scorer: ScorerConfig = ScorerConfig()
    detector: DetectorConfig = DetectorConfig()
    embedder: EmbedderConfig = EmbedderConfig()
    survey: SurveyConfig = SurveyConfig()

    @property
    def simulated(self) -> bool:
        """True when a backend reads the simulator's world / ground truth (privileged stand-ins)."""
        return self.scorer.simulated or self.detector.simulated


class SimConfig(StrictModel):
    """The world the simulated backends read: ``make_setup(houses, index, target, relocation, seed)``."""

    houses: str | None = Field(None, description="ProcTHOR houses file; null = the bundled houses")
    index: int = Field(0, ge=0)
    target: str | None = Field(None, description="null: the node's target")
    relocation: float = Field(1.0, ge=0, le=1)
    seed: int = 0


# Keys that lived in the agent section before the map layers got their own (stored runs carry them).
_LEGACY_MAP_KEYS = tuple(MapConfig.model_fields)


def split_legacy_agent(agent: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """An agent dict of a stored run -> (agent, maps): the map-layer keys moved to ``maps``."""
    agent = dict(agent)
    maps = {k: agent.pop(k) for k in _LEGACY_MAP_KEYS if k in agent}
    return agent, maps


class RunConfig(StrictModel):
    """Everything the agent decides with (saved whole next to every result)."""

    agent: AgentConfig = AgentConfig()
    maps: MapConfig = MapConfig()
    planner: PlannerConfig = Field(default_factory=PlannerConfig)
    perception: PerceptionConfig = PerceptionConfig()

    @model_validator(mode="before")
    @classmethod
    def _migrate(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("agent"), dict):
            agent, maps = split_legacy_agent(data["agent"])
            if maps:
                data = {**data, "agent": agent, "maps": {**maps, **(data.get("maps") or {})}}
        return data


def _location(loc: tuple) -> str:
    return ".".join(str(p) for p in loc) or "<root>"


def describe_validation_error(exc: ValidationError, where: str) -> str:
    """One line per problem, each naming its key: ``unknown key 'planner.max_nodez'``."""
    problems = []
    for err in exc.errors():
        key = _location(err["loc"])
        if err["type"] == "extra_forbidden":
            problems.append(f"unknown key {key!r}")
        else:
            problems.append(f"{key}: {err['msg'].removeprefix('Value error, ')}")
    return f"{where}: " + "; ".join(problems)


def read_yaml_mapping(path: str | Path, what: str = "config") -> dict[str, Any]:
    """The YAML file as a dict; ConfigError naming the file when it is unreadable or not a mapping."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{what} {path} is not valid YAML{where}: {problem}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{what} {path} must be a mapping of keys, got {type(data).__name__}")
    return data


def resolve_relative_paths(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """Model paths relative to the config file resolve against its folder, as a user reading it expects."""
    perception = data.get("perception")
    if not isinstance(perception, dict):
        return data
    keys = {"scorer": ("weights",), "detector": ("grounding_weights", "sam_weights")}
    keys["embedder"] = ("model_dir", "numberbatch_path")
    out = {**perception}
    for section, names in keys.items():
        block = perception.get(section)
        if isinstance(block, dict):
            out[section] = {
                k: (str(folder / v) if k in names and isinstance(v, str) and not Path(v).is_absolute() else v)
                for k, v in block.items()
            }
    return {**data, "perception": out}


def load_run_config(path: str | Path | None) -> RunConfig:
    """The run config of a YAML file (None: the defaults); ConfigError naming the file and the key."""
    if path is None:
        return RunConfig()
    path = Path(path)
    data = resolve_relative_paths(read_yaml_mapping(path, "run config"), path.parent)
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(exc, f"run config {path}")) from exc
