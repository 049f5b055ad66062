"""Fuzz every binding of ``igv._core`` (mapping, sim, planning, scene_graph) with wrong shapes, dtypes,
strides and values.

The bindings are discovered from the module (classes, their constructors, methods and static methods, with
arguments read from pybind11's signatures), so a binding added later is fuzzed too. Property: a call either
succeeds or raises ValueError/TypeError (OSError for file paths); it never crashes the interpreter and never
raises anything else (e.g. RuntimeError from an unchecked C++ exception).

The second half pins *value* cases that used to pass validation and corrupt state quietly (issue 18): each
must now be a ValueError naming the argument (and the value or limit), leaving the object unchanged, while
the same data in an accepted form gives exactly the old result.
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
        ("igv._core.mapping", "geodesic_distance_until"),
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


# ---- value cases: finite but out of range, silently coerced dtypes ------------------------------------

GRID = dict(origin_x=-0.5, origin_y=-0.5, resolution=0.05, width=20, height=20)
POSE = np.array([0.0, 0.0, 0.88, 0.0, 0.0])
HFOV = 1.4


def open_depth() -> np.ndarray:
    return np.full((24, 32), 0.4, np.float32)  # a surface 0.4 m ahead: its returns land in the grid


def test_vlm_score_beyond_the_documented_bound_is_rejected_and_the_map_stays_finite() -> None:
    grid = mapping.Grid2D(**GRID)
    vlm = mapping.VlmScoreMap(grid)
    for v_obs in (1e39, -1e39, 1.0000001e6, np.float64(3e38)):
        with pytest.raises(ValueError, match=r"v_obs must be finite with \|v_obs\| <= 1e\+06"):
            vlm.update(POSE, open_depth(), v_obs, HFOV, 3.0)
    assert not vlm.value().any() and not vlm.confidence().any()  # nothing was fused
    # The bound itself fuses, and V_t, and the IGM's S over it, stay finite.
    assert vlm.update(POSE, open_depth(), 1e6, HFOV, 3.0) > 0
    vlm.update(POSE, open_depth(), -1e6, HFOV, 3.0)
    assert np.isfinite(vlm.value()).all() and np.abs(vlm.value()).max() <= 1e6
    igm = mapping.InfoGainMap(grid)
    igm.set_uniform()
    igm.refresh(mapping.ExploredMask(grid), vlm)
    _, semantic = igm.query(np.array([[0.3, 0.0], [-0.3, 0.2]]), 0.3)
    assert np.isfinite(semantic).all()


def test_scene_graph_voxel_size_and_outliers_are_guarded() -> None:
    sg = CORE.scene_graph
    rng = np.random.default_rng(0)
    points = rng.uniform(0.0, 0.3, (400, 3)).astype(np.float32)
    labels, scores = np.full(400, 2, np.int32), np.full(400, 0.8, np.float32)
    before = sg.cluster_frame(points, labels, scores)
    assert before["num_points"].tolist() and before["num_points"][0] > 50
    with pytest.raises(ValueError, match=r"voxel_size must be a finite value >= 0\.0001 m .*got 1e-20"):
        sg.ClusterParams(voxel_size=1e-20)
    params = sg.ClusterParams()
    params.voxel_size = 1e-20  # the readwrite field bypasses the constructor: cluster_frame checks again
    with pytest.raises(ValueError, match="voxel_size"):
        sg.cluster_frame(points, labels, scores, params)
    with pytest.raises(ValueError, match="voxel_size"):
        sg.voxel_downsample(points, scores, 1e-20)
    with pytest.raises(ValueError, match="voxel_size"):
        sg.InstanceMerger(cluster=params)
    for outlier in (3e38, -3e38, 2e5):
        bad = np.vstack([points, [[0.0, outlier, 0.0]]]).astype(np.float32)
        with pytest.raises(ValueError, match=r"points must have \|x\|, \|y\|, \|z\| <= 100000 m.*at row 400"):
            sg.cluster_frame(bad, np.r_[labels, 2], np.r_[scores, 0.5].astype(np.float32))
        merger = sg.InstanceMerger()
        with pytest.raises(ValueError, match="at row 400"):
            merger.add_frame(bad, np.r_[labels, 2], np.r_[scores, 0.5].astype(np.float32))
        assert len(merger) == 0
    # float64 points beyond float32 would become inf: refused naming the element.
    wide = points.astype(np.float64)
    wide[7, 1] = 1e39
    with pytest.raises(
        ValueError, match=r"points must hold values that fit in float32 .*got 1e\+39 at \[7, 1\]"
    ):
        sg.cluster_frame(wide, labels, scores)
    # The same cloud in float64 (in range) clusters exactly as in float32.
    again = sg.cluster_frame(points.astype(np.float64), labels.astype(np.int64), scores.astype(np.float64))
    for key, value in before.items():
        np.testing.assert_array_equal(again[key], value)


def test_occupancy_resolution_and_sensor_key_range(capfd: pytest.CaptureFixture[str]) -> None:
    grid = mapping.Grid2D(**GRID)
    for resolution in (1e300, 10.0, 1.01, 0.0099, 1e-300):
        with pytest.raises(ValueError, match=r"octree_resolution must be in \[0\.01, 1\] m"):
            mapping.OccupancyMap(grid, resolution)
    occ = mapping.OccupancyMap(grid, 0.1)
    depth = np.full((24, 32), 2.0, np.float32)
    for x in (4000.0, -3300.0, 1e300):
        with pytest.raises(
            ValueError, match=r"sensor origin .* reaches outside the octree key range \[-3276\.8"
        ):
            occ.insert_depth(depth, np.array([x, 0.0, 0.9, 0.0, 0.0]), HFOV, 5.0)
    with pytest.raises(ValueError, match="key range"):
        occ.insert_depth(depth, POSE, HFOV, 1e300)  # a valid origin with an absurd reach
    assert occ.num_nodes == 0
    assert (occ.project() == -1).all()
    # A return 1e30 m away (finite float32) is a truncated ray, like 100 m: free up to max_range, no hit.
    stats = occ.insert_depth(np.full((24, 32), 1e30, np.float32), POSE, HFOV, 3.0)
    assert (stats.hits, stats.truncated) == (0, 24 * 32)
    assert occ.num_nodes > 0 and not (occ.project() == 1).any()
    assert capfd.readouterr().err == ""  # OctoMap printed nothing (it used to print one line per ray)


def test_observation_confidence_is_validated_and_matches_its_formula() -> None:
    conf = CORE.scene_graph.observation_confidence
    # Hand-computed: 0.8 * (1 - e^-1.5) = 0.8 * (1 - 0.22313016014842982) = 0.6214958718812561.
    assert conf(0.8, 3, 2.0) == pytest.approx(0.6214958718812561, abs=1e-15)
    assert conf(0.8, 0, 2.0) == 0.0
    assert 0.0 <= conf(1.0, 10_000, 2.0) <= 1.0
    for mean in (np.nan, 1.5, -0.01):
        with pytest.raises(ValueError, match="mean_score must lie in"):
            conf(mean, 3, 2.0)
    with pytest.raises(ValueError, match="n_obs must be >= 0"):
        conf(0.5, -1, 2.0)
    for n0 in (0.0, -2.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="n0 must be a finite value > 0"):
            conf(0.5, 3, n0)


def _planner_call(**layers: Any) -> Callable[[], Any]:
    grid = mapping.Grid2D(**GRID)
    arrays = {"navigable": np.ones((20, 20), np.uint8), "robot": np.zeros(3), **layers}
    planner = CORE.planning.IgvPlanner(CORE.planning.PlannerConfig())
    navigable, robot = arrays.pop("navigable"), arrays.pop("robot")
    return lambda: planner.plan(grid, navigable, robot, **arrays)


def _coercion_cases() -> list[tuple[str, Callable[[], Any], str]]:
    """(id, call, message regex) for inputs pybind11's forcecast used to coerce silently."""
    grid = mapping.Grid2D(**GRID)
    free = np.ones((20, 20), np.uint8)
    huge_mask = np.ones((20, 20), np.int64)
    huge_mask[3, 4] = 2**40  # used to wrap to uint8 0: a blocked cell
    box = np.array([[0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]])
    world = CORE.sim.BoxWorld(box, np.array([1]), np.array([1]))
    depth = open_depth().astype(np.float64)
    depth[2, 3] = 1e39
    return [
        (
            "geodesic-free-2^40",
            lambda: mapping.geodesic_distance(huge_mask, [[0, 0]], 0.05),
            r"free must hold integers in \[0, 255\] \(uint8\), got 1099511627776 at \[3, 4\]",
        ),
        (
            "geodesic-free-complex",
            lambda: mapping.geodesic_distance(free + 1j, [[0, 0]], 0.05),
            "free must be an integer .* got dtype complex128",
        ),
        (
            "geodesic-free-0.5",
            lambda: mapping.geodesic_distance(free * 0.5, [[0, 0]], 0.05),
            r"free must hold integers .* got 0\.5 at \[0, 0\]",
        ),
        (
            "geodesic-free-negative",
            lambda: mapping.geodesic_distance(-free.astype(np.int8), [[0, 0]], 0.05),
            r"free must hold integers in \[0, 255\].*got -1",
        ),
        (
            "geodesic-sources-1.7",
            lambda: mapping.geodesic_distance(free, [[0, 1.7]], 0.05),
            r"sources must hold integers .*\(int32\), got 1\.7 at \[0, 1\]",
        ),
        (
            "geodesic-sources-2^40",
            lambda: mapping.geodesic_distance(free, [[0, 2**40]], 0.05),
            r"sources must hold integers .* got 1099511627776",
        ),
        (
            "geodesic-sources-nan",
            lambda: mapping.geodesic_distance(free, [[0, np.nan]], 0.05),
            "sources must hold integers .* got nan",
        ),
        (
            "geodesic-path-start-complex",
            lambda: mapping.geodesic_path(free, np.array([0, 1j]), [1, 1], 0.05),
            "start must be an integer",
        ),
        ("planner-navigable-2^40", _planner_call(navigable=huge_mask), "navigable must hold integers in"),
        (
            "planner-explored-256",
            _planner_call(explored=np.full((20, 20), 256)),
            r"explored must hold .*got 256",
        ),
        (
            "planner-occupancy-200",
            _planner_call(occupancy=np.full((20, 20), 200)),
            r"occupancy must hold integers in \[-128, 127\] \(int8\)",
        ),
        (
            "planner-vlm-1e39",
            _planner_call(vlm_value=np.full((20, 20), 1e39)),
            "vlm_value must hold values that fit in float32",
        ),
        (
            "planner-frontiers-1.5",
            _planner_call(frontiers=np.array([[1.5, 2.0]])),
            "frontiers must hold integers",
        ),
        ("planner-robot-complex", _planner_call(robot=np.zeros(3, complex)), "robot must be a real"),
        (
            "grid-world-to-cell-complex",
            lambda: grid.world_to_cell(np.array([[1 + 2j, 0.0]])),
            "points must be a real",
        ),
        (
            "grid-cell-to-world-1.7",
            lambda: grid.cell_to_world(np.array([[1.7, 0.0]])),
            r"cells must hold integers .* got 1\.7",
        ),
        (
            "grid-cell-to-world-string",
            lambda: grid.cell_to_world("1,2"),
            "cells must be an integer",
        ),
        (
            "explored-pose-complex",
            lambda: mapping.ExploredMask(grid).update(open_depth(), POSE + 1j, HFOV),
            "pose must be a real",
        ),
        (
            "vlm-depth-1e39",
            lambda: mapping.VlmScoreMap(grid).update(POSE, depth, 0.5, HFOV, 3.0),
            r"depth must hold values that fit in float32 .*got 1e\+39 at \[2, 3\]",
        ),
        (
            "igm-mu-complex",
            lambda: mapping.InfoGainMap(grid).set_anchors(
                np.zeros((1, 2), complex), np.eye(2)[None], np.ones(1)
            ),
            "mu must be a real",
        ),
        (
            "igm-query-bool",
            lambda: mapping.InfoGainMap(grid).query(np.zeros((2, 2), bool), 0.3),
            "points must be a real",
        ),
        (
            "boxworld-ids-2^40",
            lambda: CORE.sim.BoxWorld(box, np.array([2**40]), np.array([1])),
            r"instance_ids must hold integers .*\(int32\), got 1099511627776",
        ),
        (
            "boxworld-ids-1.5",
            lambda: CORE.sim.BoxWorld(box, np.array([1.5]), np.array([1])),
            r"instance_ids must hold integers .* got 1\.5",
        ),
        (
            "boxworld-boxes-complex",
            lambda: CORE.sim.BoxWorld(box + 0j, np.array([1]), np.array([1])),
            "boxes must be a real",
        ),
        (
            "render-pose-complex",
            lambda: world.render(POSE + 0j, 8, 6, HFOV, 0.1, 5.0),
            "camera_pose must be a real",
        ),
        (
            "los-many-ignore-2^40",
            lambda: world.line_of_sight_many(np.zeros((1, 3)), np.ones((1, 3)), np.array([2**40])),
            "ignore_instances must hold integers",
        ),
        (
            "los-point-object",
            lambda: world.line_of_sight(np.array([object()] * 3), np.ones(3)),
            "a must be a real",
        ),
        (
            "labels-float",
            lambda: CORE.scene_graph.cluster_frame(
                np.zeros((2, 3), np.float32), np.array([1.7, 1.0]), np.zeros(2, np.float32)
            ),
            "labels must be",
        ),
    ]


COERCION_CASES = _coercion_cases()


@pytest.mark.parametrize(
    ("call", "message"), [c[1:] for c in COERCION_CASES], ids=[c[0] for c in COERCION_CASES]
)
def test_lossy_dtype_conversion_is_a_value_error_naming_the_argument(
    call: Callable[[], Any], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        call()


def test_accepted_dtypes_convert_exactly_as_before() -> None:
    """Masks as bool/uint8/int64/float 0-1, cells as int64 or integral floats, ids as lists: one result."""
    rng = np.random.default_rng(3)
    free = rng.uniform(size=(30, 40)) > 0.2
    free[5, 5] = True
    expected = mapping.geodesic_distance(free.astype(np.uint8), np.array([[5, 5]], np.int32), 0.05)
    assert np.isfinite(expected).sum() > 100
    for mask in (free, free.astype(np.int64), free.astype(np.float32), free.astype(np.uint16) * 7):
        for sources in ([[5, 5]], np.array([[5.0, 5.0]]), np.array([[5, 5]], np.uint64)):
            np.testing.assert_array_equal(mapping.geodesic_distance(mask, sources, 0.05), expected)
    grid = mapping.Grid2D(**GRID)
    np.testing.assert_array_equal(
        grid.cell_to_world(np.array([[3.0, 4.0]])), grid.cell_to_world(np.array([[3, 4]], np.int32))
    )
    boxes = np.array([[0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0], [3.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]])
    a = CORE.sim.BoxWorld(boxes, [4, 5], [1, 2])
    b = CORE.sim.BoxWorld(boxes.astype(np.float32), np.array([4, 5], np.uint8), np.array([1.0, 2.0]))
    assert a.instance_ids.tolist() == b.instance_ids.tolist() == [4, 5]
    np.testing.assert_array_equal(a.boxes, b.boxes)


def test_a_box_at_an_absurd_coordinate_is_rejected_naming_box_and_field() -> None:
    ok = [0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]
    ids = np.array([1, 2])
    for field, value in (("cx", -1e300), ("cy", 2e5), ("sz", 1e300), ("yaw", 1e30)):
        bad = dict(zip(("cx", "cy", "cz", "sx", "sy", "sz", "yaw"), ok, strict=True)) | {field: value}
        with pytest.raises(ValueError, match=rf"boxes\[1\]\.{field}"):
            CORE.sim.BoxWorld(np.array([ok, list(bad.values())]), ids, ids)
    # At the limit the accelerated renderer still sees every box the brute-force one sees.
    far = [-1e5, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]
    near = [[2.0, y, 0.5, 0.4, 0.4, 1.0, 0.3] for y in (-1.0, 0.0, 1.0)]
    world = CORE.sim.BoxWorld(np.array([far, *near]), np.arange(4), np.arange(4))
    pose = np.array([0.0, 0.0, 0.5, 0.0, 0.0])
    fast, slow = (world.render(pose, 64, 48, HFOV, 0.1, 10.0, accelerated=acc)[1] for acc in (True, False))
    np.testing.assert_array_equal(fast, slow)
    assert set(np.unique(slow)) == {-1, 1, 2, 3}


def test_geodesic_grid_size_is_bounded_without_allocating_it() -> None:
    huge = np.broadcast_to(np.uint8(1), (20_000, 20_000))  # a zero-copy view: nothing is converted
    with pytest.raises(
        ValueError, match=r"free has 20000x20000 cells, more than the geodesic limit of 16777216"
    ):
        mapping.geodesic_distance(huge, [[0, 0]], 0.05)
    with pytest.raises(ValueError, match="geodesic limit"):
        mapping.geodesic_path(huge, [0, 0], [1, 1], 0.05)
    with pytest.raises(ValueError, match="geodesic limit"):
        mapping.geodesic_distance(np.ones((1, 2**24 + 1), np.uint8), [[0, 0]], 0.05)
