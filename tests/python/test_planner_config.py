"""The pydantic PlannerConfig generated from the C++ field list: every field reaches the native struct
and the planner, unknown keys and bad values are rejected naming them, and no native field is missing."""

from __future__ import annotations

import math
import re

import pytest
from pydantic import ValidationError

from igv import _core
from igv.planning.planner_config import FIELDS, PlannerConfig
from igv.planning.policy import IgvRrtPolicy

NAMES = [name for name, _, _, _ in FIELDS]


def changed(value: object) -> object:
    """A valid value different from the default `value` (every constraint allows growing a field)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    return value * 1.5 + 0.05


def native_values(native: object) -> dict[str, object]:
    return {name: getattr(native, name) for name in NAMES}


def test_the_model_has_exactly_the_native_attributes_in_declaration_order() -> None:
    native = _core.planning.PlannerConfig()
    attributes = {a for a in dir(native) if not a.startswith("_") and not callable(getattr(native, a))}
    assert set(PlannerConfig.model_fields) == attributes
    assert list(PlannerConfig.model_fields) == NAMES
    assert NAMES[:3] == ["max_nodes", "samples_per_cycle", "step_size"]
    assert all(info.description for info in PlannerConfig.model_fields.values())


def test_types_follow_the_cpp_fields() -> None:
    fields = PlannerConfig.model_fields
    assert fields["max_nodes"].annotation is int and fields["seed"].annotation is int
    assert fields["step_size"].annotation is float and fields["use_gating"].annotation is bool
    assert PlannerConfig(max_nodes="300").max_nodes == 300
    with pytest.raises(ValidationError, match="max_nodes"):
        PlannerConfig(max_nodes=2.5)


def test_defaults_are_the_documented_ones() -> None:
    cfg = PlannerConfig()
    assert cfg.turning_radius == 0.0 and cfg.lambda_c == 0.0  # see planner_config.hpp for why
    assert cfg.lambda_s > cfg.lambda_e > cfg.lambda_d  # paper Sec. II-C: online evidence over the prior


@pytest.mark.parametrize("name", NAMES)
def test_a_changed_value_reaches_the_native_struct_and_the_planner(name: str) -> None:
    default = getattr(PlannerConfig(), name)
    value = changed(default)
    assert value != default
    expected = native_values(_core.planning.PlannerConfig()) | {name: value}

    assert native_values(PlannerConfig(**{name: value}).to_native()) == pytest.approx(expected)
    assigned = PlannerConfig()
    setattr(assigned, name, value)
    assert native_values(assigned.to_native()) == pytest.approx(expected)
    assert native_values(IgvRrtPolicy(assigned).planner.config) == pytest.approx(expected)


def test_all_fields_changed_at_once_round_trip() -> None:
    values = {name: changed(default) for name, _, default, _ in FIELDS}
    native = PlannerConfig(**values).to_native()
    assert native_values(native) == pytest.approx(values)
    back = PlannerConfig.from_native(native)
    assert back.model_dump() == pytest.approx(values)
    assert PlannerConfig.model_validate_json(back.model_dump_json()) == back
    assert PlannerConfig.from_native(_core.planning.PlannerConfig()) == PlannerConfig()


def test_an_unknown_key_is_rejected_naming_it() -> None:
    with pytest.raises(ValidationError, match="max_node\n"):
        PlannerConfig(max_node=400)
    with pytest.raises(ValidationError, match="rewire_radus"):
        PlannerConfig.model_validate({"step_size": 0.4, "rewire_radus": 0.8})
    cfg = PlannerConfig()
    with pytest.raises(ValidationError, match="seeds"):
        cfg.seeds = 3


INVALID = {
    "max_nodes": 1,
    "samples_per_cycle": -1,
    "step_size": 0.0,
    "rewire_radius": 0.4,  # below step_size (0.5)
    "max_neighbors": 0,
    "turning_radius": -0.1,
    "local_radius": -1.0,
    "repair_budget": -1,
    "root_rewire_budget": -1,
    "prune_fraction": 1.0,
    "w_igm": -0.1,
    "w_vlm": math.nan,
    "w_frontier": math.inf,
    "w_uniform": -1.0,
    "seed": -1,  # the C++ field is unsigned
    "lambda_d": -1.0,
    "lambda_e": math.nan,
    "lambda_s": -0.5,
    "lambda_c": -0.1,
    "gain_radius": 0.0,
    "hysteresis_margin": -0.01,
    "min_subgoal_distance": -1.0,
    "prefix_length": 0.0,
    "waypoint_spacing": 0.0,
    "min_valid_subgoals": -1,
    "min_subgoal_gain": -1.0,
    "graph_spacing": 0.0,
    "region_size": 0.0,
    "stuck_window": 1,
    "stuck_displacement": -1.0,
    "escape_radius": 0.0,
    "escape_distance": 0.0,
    "escape_cycles": 0,
}


@pytest.mark.parametrize(("name", "value"), INVALID.items())
def test_an_invalid_value_is_rejected_naming_the_field(name: str, value: object) -> None:
    field = re.compile(rf"PlannerConfig\.{name}\b")
    with pytest.raises(ValidationError, match=field):
        PlannerConfig(**{name: value})
    cfg = PlannerConfig()
    before = cfg.model_dump()
    with pytest.raises(ValidationError, match=field):
        setattr(cfg, name, value)
    assert cfg.model_dump() == before  # a rejected assignment leaves the model as it was


def test_cross_field_constraints() -> None:
    with pytest.raises(ValidationError, match="rewire_radius"):
        PlannerConfig(step_size=2.0, rewire_radius=1.0)
    assert PlannerConfig(step_size=2.0, rewire_radius=2.0).rewire_radius == 2.0
    with pytest.raises(ValidationError, match="w_igm \\+ w_vlm"):
        PlannerConfig(w_igm=0.0, w_vlm=0.0, w_frontier=0.0, w_uniform=0.0)
    with pytest.raises(ValidationError, match="max_nodes"):
        PlannerConfig(max_nodes=2**40)  # does not fit the C++ int
    native = _core.planning.PlannerConfig()
    native.stuck_window = 0
    with pytest.raises(ValidationError, match="stuck_window"):
        PlannerConfig.from_native(native)
