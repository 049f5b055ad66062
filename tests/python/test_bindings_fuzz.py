"""Fuzz every binding of ``igv._core`` (mapping, sim, planning, scene_graph) with wrong shapes, dtypes,
strides and values.

The bindings are discovered from the module (classes, their constructors, methods and static methods, with
arguments read from pybind11's signatures), so a binding added later is fuzzed too. Property: a call either
succeeds or raises ValueError/TypeError (OSError for file paths); it never crashes the interpreter and never
raises anything else (e.g. RuntimeError from an unchecked C++ exception).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import igv

CORE = igv.native_core()
mapping = CORE.mapping
MODULES = [CORE.mapping, CORE.sim, CORE.planning, CORE.scene_graph]

ALLOWED = (ValueError, TypeError)
SETTINGS = settings(
    max_examples=50, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


# ---- discovery -------------------------------------------------------------------------------------


def _split_params(text: str) -> list[str]:
    """Split a pybind11 parameter list at top-level commas (types contain bracketed commas)."""
    params, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        depth += ch in "[("
        depth -= ch in "])"
        if ch == "," and depth == 0:
            params.append(text[start:i].strip())
            start = i + 1
    if text[start:].strip():
        params.append(text[start:].strip())
    return params


def _parameters(func: Any) -> list[tuple[str, str, bool]] | None:
    """(name, type, has_default) per parameter after ``self`` from the first pybind11 signature line."""
    doc = (func.__doc__ or "").strip()
    if doc.startswith("Overloaded function."):
        doc = doc.split("1. ", 1)[1]
    match = re.match(r"^\w+\((.*?)\) ->", doc.splitlines()[0] if doc else "")
    if match is None:
        return None
    out = []
    for param in _split_params(match.group(1)):
        name, _, rest = param.partition(":")
        kind, _, default = rest.partition(" = ")
        out.append((name.strip(), kind.strip(), bool(default)))
    return out


def _bindings() -> list[tuple[Any, str, bool]]:
    """(owner, name, is_static) for every public callable of every class of every submodule, plus the
    submodules' free functions (owner = the module, is_static = True)."""
    found = []
    for module in MODULES:
        for attr_name in dir(module):
            cls = getattr(module, attr_name)
            if attr_name.startswith("_"):
                continue
            if not isinstance(cls, type):
                if callable(cls):
                    found.append((module, attr_name, True))
                continue
            for name, attr in vars(cls).items():
                if name.startswith("_") and name not in ("__init__", "__eq__", "__repr__"):
                    continue
                if isinstance(attr, staticmethod) or callable(attr):
                    found.append((cls, name, isinstance(attr, staticmethod)))
    return found


BINDINGS = _bindings()


# ---- argument strategies ---------------------------------------------------------------------------

DTYPES = [np.float32, np.float64, np.float16, np.int32, np.int64, np.uint8, np.uint16, np.bool_, np.complex64]
SHAPES = [(), (0,), (3,), (4,), (5,), (0, 2), (7, 2), (3, 3), (2, 2, 2), (3, 2, 2), (6, 8), (1, 1), (2, 3, 4)]


@st.composite
def arrays(draw: st.DrawFn) -> Any:
    """Arrays of assorted shapes/dtypes/layouts (C, Fortran, strided, transposed), plus non-array junk."""
    kind = draw(st.sampled_from(["array", "array", "array", "list", "none", "object", "string"]))
    if kind == "none":
        return None
    if kind == "string":
        return draw(st.sampled_from(["abc", "", "1,2"]))
    shape = draw(st.sampled_from(SHAPES))
    if kind == "list":
        return np.zeros(shape).tolist()
    if kind == "object":
        return np.array([object()] * 3, dtype=object)
    dtype = draw(st.sampled_from(DTYPES))
    fill = draw(st.sampled_from([0.0, 1.0, -2.5, np.nan, np.inf, 1e30]))
    with np.errstate(invalid="ignore", over="ignore"):
        base = np.full(tuple(2 * s for s in shape), fill).astype(dtype)
    layout = draw(st.sampled_from(["c", "fortran", "strided", "transposed"]))
    if layout == "strided":
        return base[tuple(slice(None, None, 2) for _ in shape)]
    small = np.ascontiguousarray(base[tuple(slice(0, s) for s in shape)])
    if layout == "fortran":
        return np.asfortranarray(small)
    if layout == "transposed":
        return small.T
    return small


FLOATS = st.sampled_from([0.0, -1.0, 0.05, 0.5, 1.38, 3.0, 3.2, np.nan, np.inf, -np.inf, 1e300, 1e-300])
INTS = st.sampled_from([-3, -1, 0, 1, 2, 7, 20])


def small_grid() -> Any:
    return mapping.Grid2D(-0.5, -0.5, 0.05, 20, 20)


def _factories() -> dict[type, Callable[[], Any]]:
    """Valid instances of the classes that are not built from a grid."""
    box = np.array([[0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]])
    ids = np.array([1], dtype=np.int32)
    return {
        mapping.Grid2D: small_grid,
        CORE.sim.BoxWorld: lambda: CORE.sim.BoxWorld(box, ids, ids),
        CORE.planning.PlannerConfig: CORE.planning.PlannerConfig,
        CORE.planning.IgvPlanner: lambda: CORE.planning.IgvPlanner(CORE.planning.PlannerConfig()),
        CORE.scene_graph.ClusterParams: CORE.scene_graph.ClusterParams,
        CORE.scene_graph.MergeParams: CORE.scene_graph.MergeParams,
        CORE.scene_graph.InstanceMerger: CORE.scene_graph.InstanceMerger,
    }


def instance_of(cls: type) -> Any | None:
    """A valid instance (on a small grid where it needs one), or None when the class cannot be built."""
    factory = _factories().get(cls)
    if factory is not None:
        return factory()
    try:
        return cls(small_grid())
    except TypeError:
        return None


def strategy_for(kind: str, tmp_dir: Path) -> st.SearchStrategy:
    if "ndarray" in kind or "ArrayLike" in kind:
        return arrays()
    if "PathLike" in kind:
        return st.sampled_from([tmp_dir / "missing.bt", tmp_dir / "garbage.bt", tmp_dir])
    if "SupportsFloat" in kind:
        return st.one_of(FLOATS, arrays())
    if "SupportsInt" in kind:
        return st.one_of(INTS, FLOATS)
    if kind == "bool":
        return st.one_of(st.booleans(), INTS)
    match = re.search(r"igv\._core\.(\w+)\.(\w+)", kind)
    if match:
        other = getattr(getattr(CORE, match.group(1)), match.group(2))
        return st.one_of(
            st.builds(lambda: instance_of(other)),
            st.builds(lambda: mapping.Grid2D(0.0, 0.0, 0.1, 5, 7)),  # wrong class or a different grid
            st.none(),
        )
    return st.one_of(FLOATS, arrays(), st.none())


@pytest.fixture(scope="module")
def tmp_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("fuzz")
    (path / "garbage.bt").write_bytes(b"not an octree\x00\xff" * 10)
    return path


def test_every_layer_is_discovered() -> None:
    names = {(cls.__name__, name) for cls, name, _ in BINDINGS}
    for expected in [
        ("Grid2D", "world_to_cell"),
        ("ExploredMask", "update"),
        ("ExploredMask", "contains"),
        ("VlmScoreMap", "update"),
        ("InfoGainMap", "set_anchors"),
        ("InfoGainMap", "query"),
        ("InfoGainMap", "refresh"),
        ("BoxWorld", "render"),
        ("igv._core.mapping", "geodesic_distance"),
        ("igv._core.mapping", "geodesic_path"),
        ("IgvPlanner", "plan"),
        ("InstanceMerger", "add_frame"),
        ("igv._core.scene_graph", "cluster_frame"),
    ]:
        assert expected in names


@pytest.mark.filterwarnings("ignore::numpy.exceptions.ComplexWarning", "ignore::RuntimeWarning")
@pytest.mark.parametrize(
    ("cls", "name", "is_static"), BINDINGS, ids=[f"{c.__name__}.{n}" for c, n, _ in BINDINGS]
)
def test_binding_survives_bad_arguments(cls: Any, name: str, is_static: bool, tmp_dir: Path) -> None:
    func = getattr(cls, name)
    params = _parameters(func)
    if params is None:
        pytest.skip(f"{cls.__name__}.{name} has no pybind11 signature (a Python default)")
    if not is_static:
        params = params[1:]  # self
    path_method = any("PathLike" in kind for _, kind, _ in params)
    allowed = (*ALLOWED, OSError) if path_method else ALLOWED
    if name != "__init__" and not is_static and instance_of(cls) is None:
        pytest.skip(f"{cls.__name__} has no valid instance to call methods on (not constructible here)")
    strategies = [strategy_for(kind, tmp_dir) for _, kind, _ in params]
    n_required = sum(not has_default for _, _, has_default in params)

    @SETTINGS
    @given(args=st.tuples(*strategies), n_args=st.integers(n_required, len(params)))
    def run(args: tuple, n_args: int) -> None:
        call: Callable[..., Any]
        if name == "__init__":
            call = cls
        elif is_static:
            call = func
        else:
            call = getattr(instance_of(cls), name)
        try:
            call(*args[:n_args])
        except allowed:
            pass

    run()
