"""The benchmark's methods: a registry of named exploration policies for the shared agent loop.

Every method runs inside the same :class:`igv.planning.agent.IGVAgent` (same mapping, perception, goal
logic and step budget); a method only builds the exploration policy. The four ``igm-*``/``igv-rrt``
entries are the rows of paper Table II, obtained by switching terms of the IGV-RRT planner:

==============  =====================================================================================
igm-only        (a) utility from the IGM only: no VLM-SM term, no M_exp gating, no VLM-biased samples
igm+explored    (b) (a) + explored-region gating (eq. 10's indicator); still no VLM-SM
igm+vlm         (c) (a) + the VLM-SM term and VLM-biased sampling; no gating
igv-rrt         (d) the full method
==============  =====================================================================================

The multi-day protocol (``igv bench --sequence K``, ``igv.bench.sequence``) adds ``igv-rrt-updated``: the
full method whose prior before search i of a sequence is the scene graph updated with the evidence of its
own searches 1..i-1 (``igv.scene_graph.update``; each of its searches surveys the prior's anchor
vocabulary, ``igv.planning.survey``, so that its evidence covers more than its target); ``igv-rrt`` there
keeps the static prior of time T.
Without a sequence it would be ``igv-rrt`` again, so ``all`` leaves it out of the pair protocol.

Use :func:`available_methods` / ``igv bench --list-methods`` to list them; :func:`register_method` adds
one (e.g. a tuned variant) under a new name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

REFERENCE_METHOD = "igv-rrt"
UPDATED_METHOD = "igv-rrt-updated"
# ``--methods all`` of a sequence run: the four (static prior, updated prior, no prior, privileged).
SEQUENCE_METHODS = (REFERENCE_METHOD, UPDATED_METHOD, "vlfm", "oracle")


@dataclass(frozen=True)
class MethodContext:
    """What a method may use to build its policy. ``world_t`` is privileged (oracle only)."""

    seed: int
    lookahead: float
    planner: Any  # igv.planning.planner_config.PlannerConfig of the run; the method's overrides go on top
    world_t: Any
    category: str
    eye_height: float


@dataclass(frozen=True)
class Method:
    name: str
    description: str
    build: Callable[[MethodContext], Any]
    uses_prior: bool
    privileged: bool = False
    uses_detector: bool = True  # False: the agent gets no detections (the oracle STOPs by the success test)
    planner_overrides: dict[str, Any] = field(default_factory=dict)
    # True: before search i of a sequence the prior is the graph updated by searches 1..i-1 (sequences only)
    updates_prior: bool = False


_REGISTRY: dict[str, Method] = {}


def register_method(method: Method, replace: bool = False) -> Method:
    """Add a method to the registry; ValueError when the name is taken (unless ``replace``)."""
    if method.name in _REGISTRY and not replace:
        raise ValueError(f"method {method.name!r} is already registered")
    _REGISTRY[method.name] = method
    return method


def available_methods() -> list[Method]:
    """Registered methods in registration order (baselines first, then Table II rows)."""
    return list(_REGISTRY.values())


def get_method(name: str) -> Method:
    """The registered method ``name``; KeyError listing the known names otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown method {name!r}; known: {', '.join(_REGISTRY)}") from None


def parse_methods(text: str, sequence: bool = False) -> list[str]:
    """``"all"`` or a comma-separated list -> validated method names (order kept, duplicates removed).

    ``all``: every method that runs on pairs (an updating method needs a sequence); with ``sequence``:
    :data:`SEQUENCE_METHODS`."""
    if text.strip().lower() == "all":
        if sequence:
            return list(SEQUENCE_METHODS)
        return [m.name for m in available_methods() if not m.updates_prior]
    names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise ValueError("no method given (use 'all' or a comma-separated list)")
    for n in names:
        get_method(n)
    return names


def _igv_rrt(overrides: dict[str, Any]) -> Callable[[MethodContext], Any]:
    def build(ctx: MethodContext):
        from igv.planning.planner_config import PlannerConfig
        from igv.planning.policy import IgvRrtPolicy

        settings = {**ctx.planner.model_dump(), **overrides, "seed": ctx.seed % (2**31)}
        return IgvRrtPolicy(PlannerConfig(**settings), lookahead=ctx.lookahead)

    return build


def _random(ctx: MethodContext):
    from igv.planning.baselines import RandomWalkPolicy

    return RandomWalkPolicy(seed=ctx.seed)


def _oracle(ctx: MethodContext):
    from igv.sim.oracle_policy import OraclePolicy

    return OraclePolicy(ctx.world_t, ctx.category, ctx.eye_height)


def _frontier(ctx: MethodContext):
    from igv.planning.baselines import NearestFrontierPolicy

    return NearestFrontierPolicy(seed=ctx.seed)


def _vlfm(ctx: MethodContext):
    from igv.planning.baselines import ValueFrontierPolicy

    return ValueFrontierPolicy(seed=ctx.seed)


def _register_defaults() -> None:
    register_method(
        Method(
            "random",
            "seeded random walk with collision-aware turning (lower bound)",
            _random,
            uses_prior=False,
        )
    )
    register_method(
        Method(
            "oracle",
            "shortest path to the true target at t, STOP in the success region "
            "(privileged: world_t; the SPL ceiling)",
            _oracle,
            uses_prior=False,
            privileged=True,
            uses_detector=False,
        )
    )
    register_method(
        Method(
            "frontier",
            "nearest frontier by geodesic distance on the agent's map (CoW)",
            _frontier,
            uses_prior=False,
        )
    )
    register_method(
        Method(
            "vlfm",
            "VLFM value frontiers: median VLM-SM value within 0.5 m, hysteresis, no prior",
            _vlfm,
            uses_prior=False,
        )
    )
    table2 = {
        "igm-only": ("Table II (a): IGM only", {"use_semantic": False, "use_gating": False, "w_vlm": 0.0}),
        "igm+explored": (
            "Table II (b): IGM + explored-region suppression",
            {"use_semantic": False, "use_gating": True, "w_vlm": 0.0},
        ),
        "igm+vlm": ("Table II (c): IGM + VLM-SM", {"use_gating": False}),
        REFERENCE_METHOD: ("Table II (d): the full IGV-RRT", {}),
    }
    for name, (description, overrides) in table2.items():
        register_method(
            Method(name, description, _igv_rrt(overrides), uses_prior=True, planner_overrides=overrides)
        )
    register_method(
        Method(
            UPDATED_METHOD,
            "the full IGV-RRT with the prior updated by its own earlier searches of the sequence (each "
            "also surveys the anchor vocabulary: perception.survey)",
            _igv_rrt({}),
            uses_prior=True,
            updates_prior=True,
        )
    )


_register_defaults()
