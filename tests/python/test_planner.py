"""IGV-RRT planner through the bindings: tree invariants from the exported arrays, the real InfoGainMap
as gain source, escape, and bad input raising ValueError. The config model: test_planner_config.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from igv import _core
from igv.planning.planner_config import PlannerConfig

RES = 0.05
PlanMode = _core.planning.PlanMode


def make_planner(**settings: object) -> object:
    """A native IGV-RRT planner with these PlannerConfig settings (the rest at their defaults)."""
    return _core.planning.IgvPlanner(PlannerConfig(**settings).to_native())


def random_map(seed: int, size: float = 10.0) -> tuple[object, np.ndarray]:
    """A (H, W) navigable grid with a border wall and random boxes; the start corner kept clear."""
    grid = _core.mapping.Grid2D.covering(0.0, 0.0, size, size, RES)
    h, w = grid.shape
    nav = np.ones((h, w), np.uint8)
    nav[:4, :] = nav[-4:, :] = 0
    nav[:, :4] = nav[:, -4:] = 0
    rng = np.random.default_rng(seed)
    for _ in range(12):
        r, c = rng.integers(10, h - 30, size=2)
        if math.hypot(r - 30, c - 30) < 30:
            continue
        nav[r : r + rng.integers(4, 24), c : c + rng.integers(4, 24)] = 0
    return grid, nav


def edge_cells_free(nav: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Dense straight-line check (straight-edge mode), independent of the C++ traversal."""
    pts = a[None, :] + np.linspace(0.0, 1.0, 400)[:, None] * (b - a)[None, :]
    cells = np.floor(pts / RES).astype(int)
    return bool(np.all(nav[cells[:, 1], cells[:, 0]] == 1))


def check_tree(tree: dict[str, np.ndarray], nav: np.ndarray, max_nodes: int, straight: bool) -> None:
    pose, parent, cost, edge_cost = tree["pose"], tree["parent"], tree["cost"], tree["edge_cost"]
    n = len(parent)
    assert n <= max_nodes
    root = int(tree["root"])
    assert parent[root] == -1 and cost[root] == 0.0
    for i in range(n):
        if i == root:
            continue
        p = parent[i]
        assert p >= 0
        assert cost[i] == pytest.approx(cost[p] + edge_cost[i], rel=1e-9, abs=1e-9)
        if straight:
            seg = np.linalg.norm(pose[i, :2] - pose[p, :2])
            assert edge_cost[i] == pytest.approx(seg, rel=1e-9, abs=1e-12)
            assert edge_cells_free(nav, pose[p, :2], pose[i, :2])
        else:
            # A Dubins edge is never shorter than the straight segment between its ends.
            assert edge_cost[i] >= np.linalg.norm(pose[i, :2] - pose[p, :2]) - 1e-9
        hops, v = 0, i
        while v != root and hops <= n:
            v, hops = parent[v], hops + 1
        assert v == root


def test_bad_native_config_is_rejected_by_the_planner() -> None:
    native = _core.planning.PlannerConfig()
    native.max_nodes = 0
    with pytest.raises(ValueError, match="max_nodes"):
        _core.planning.IgvPlanner(native)


@pytest.mark.parametrize("turning_radius", [0.0, 0.2])
def test_tree_invariants_hold_over_cycles(turning_radius: float) -> None:
    grid, nav = random_map(3)
    max_nodes = 400
    tree_planner = make_planner(
        max_nodes=max_nodes, samples_per_cycle=60, turning_radius=turning_radius, seed=3
    )
    robot = np.array([1.5, 1.5, 0.0])
    for cycle in range(12):
        if cycle == 6:
            nav[60:80, 60:80] = 0  # a map update
        res = tree_planner.plan(grid, nav, robot)
        check_tree(tree_planner.tree(), nav, max_nodes, straight=turning_radius == 0.0)
        assert tree_planner.check_invariants() == ""
        assert res.tree_size == tree_planner.tree_size
        assert res.path.shape[1] == 2 and res.prefix.shape[1] == 2
        cells = np.floor(res.path / RES).astype(int)
        assert np.all(nav[cells[:, 1], cells[:, 0]] == 1)
        if res.mode == PlanMode.LOCAL and len(res.prefix) >= 2:
            nxt, prev = res.prefix[-1], res.prefix[-2]
            robot = np.array([nxt[0], nxt[1], math.atan2(nxt[1] - prev[1], nxt[0] - prev[0])])
        assert res.cycle_ms >= res.upkeep_ms + res.expand_ms - 1e-9


def test_same_seed_gives_the_same_plan() -> None:
    grid, nav = random_map(5)
    a, b = make_planner(seed=9), make_planner(seed=9)
    for _ in range(3):
        ra = a.plan(grid, nav, (1.5, 1.5, 0.0))
        rb = b.plan(grid, nav, (1.5, 1.5, 0.0))
    np.testing.assert_array_equal(ra.path, rb.path)
    np.testing.assert_array_equal(a.tree()["pose"], b.tree()["pose"])


def test_sub_goal_follows_the_real_info_gain_map() -> None:
    """The IGM (eqs. 11-12) pulls the sub-goal to its unexplored anchor; the chosen terms are reported."""
    grid, _ = random_map(0)
    nav = np.ones(grid.shape, np.uint8)
    igm = _core.mapping.InfoGainMap(grid)
    igm.set_anchors(np.array([[8.0, 8.0]]), np.array([np.eye(2) * 0.3]), np.array([1.0]))
    igm_planner = make_planner(local_radius=0.0, hysteresis_margin=0.0, seed=1)
    for _ in range(10):
        res = igm_planner.plan(grid, nav, (2.0, 2.0, 0.0), igm=igm)
    assert res.mode == PlanMode.LOCAL
    assert math.hypot(res.sub_goal[0] - 8.0, res.sub_goal[1] - 8.0) < 1.0
    assert res.terms.raw_entropy > 0.0 and not res.terms.gated
    cfg = PlannerConfig()
    expected = cfg.lambda_d * (1 - res.terms.distance) + cfg.lambda_e * res.terms.entropy
    assert res.terms.utility == pytest.approx(expected + cfg.lambda_s * res.terms.semantic)


def test_escape_from_inside_an_obstacle() -> None:
    grid = _core.mapping.Grid2D.covering(0.0, 0.0, 5.0, 5.0, RES)
    nav = np.ones(grid.shape, np.uint8)
    nav[:21, :] = 0  # y < 1.05 blocked; the robot stands at y = 0.9
    res = make_planner().plan(grid, nav, (2.5, 0.9, 0.0))
    assert res.mode == PlanMode.ESCAPE
    assert res.escape_sector == 2  # +y, eq. (13)
    assert res.sector_counts[2] == res.sector_counts.min()
    end = np.floor(res.path[-1] / RES).astype(int)
    assert nav[end[1], end[0]] == 1


def test_bad_input_raises_value_error_naming_the_argument() -> None:
    grid, nav = random_map(1)
    bare = make_planner()
    with pytest.raises(ValueError, match="robot pose must be finite"):
        bare.plan(grid, nav, (math.nan, 1.0, 0.0))
    with pytest.raises(ValueError, match="outside the grid"):
        bare.plan(grid, nav, (50.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="robot"):
        bare.plan(grid, nav, np.zeros(2))
    with pytest.raises(ValueError, match="navigable"):
        bare.plan(grid, nav[:, :-1], (1.5, 1.5, 0.0))
    with pytest.raises(ValueError, match="navigable"):
        bare.plan(grid, nav[None], (1.5, 1.5, 0.0))
    with pytest.raises(ValueError, match="explored"):
        bare.plan(grid, nav, (1.5, 1.5, 0.0), explored=np.zeros((3, 3), np.uint8))
    with pytest.raises(ValueError, match="frontiers"):
        bare.plan(grid, nav, (1.5, 1.5, 0.0), frontiers=np.array([[10**6, 0]]))
    other = _core.mapping.InfoGainMap(_core.mapping.Grid2D.covering(0.0, 0.0, 3.0, 3.0, RES))
    with pytest.raises(ValueError, match="igm grid"):
        bare.plan(grid, nav, (1.5, 1.5, 0.0), igm=other)
    # Non-contiguous and bool layers are converted, not rejected.
    res = bare.plan(grid, np.asfortranarray(nav).astype(bool), (1.5, 1.5, 0.0))
    assert res.tree_size >= 1


def open_floor_depth(height: int, width: int, hfov: float, z: float, max_depth: float) -> np.ndarray:
    """(H, W) float32 z-depth of a level pinhole camera at height z over an open floor (NaN = no return)."""
    f = 0.5 * width / math.tan(0.5 * hfov)
    down = (np.arange(height) + 0.5 - 0.5 * height) / f
    with np.errstate(divide="ignore"):
        rows = np.where(down > 0, z / down, np.nan)
    rows[rows > max_depth] = np.nan
    return np.repeat(rows[:, None], width, axis=1).astype(np.float32)


def test_incremental_gains_give_the_full_rescoring_and_eq10() -> None:
    """Over an episode with changing maps (frames update M_exp and the VLM-SM, the IGM is refreshed,
    obstacles appear, the prior changes), the planner that keeps E/S across cycles makes the same decisions
    and stores the same utilities as one that re-queries every node, and both match eq. (10) computed in
    numpy from fresh IGM queries."""
    grid, nav = random_map(8)
    m = _core.mapping
    explored, vlm, igm = m.ExploredMask(grid, 3.0), m.VlmScoreMap(grid), m.InfoGainMap(grid)
    igm.set_anchors(np.array([[7.0, 7.0], [2.0, 8.0]]), np.array([np.eye(2) * 0.5] * 2), np.array([1.0, 0.5]))
    hfov = math.radians(79.0)
    depth = open_floor_depth(60, 80, hfov, 0.88, 5.0)
    settings = dict(max_nodes=600, samples_per_cycle=60, local_radius=3.0, seed=4)
    incremental, full = make_planner(**settings), make_planner(**settings)
    full.incremental_gains = False
    assert incremental.incremental_gains and not full.incremental_gains
    cfg = PlannerConfig(**settings)
    rng = np.random.default_rng(8)
    robot = np.array([1.5, 1.5, 0.0])
    queries = {"incremental": 0, "full": 0}
    checked = 0
    for cycle in range(40):
        pose = np.array([robot[0], robot[1], 0.88, robot[2], 0.0])
        explored.update(depth, pose, hfov)
        vlm.update(pose, depth, float(rng.uniform(0.1, 0.9)), hfov, 5.0)
        if cycle == 15:
            igm.set_anchors(np.array([[3.0, 7.0]]), np.array([np.eye(2) * 0.8]), np.array([1.0]))
        igm.refresh(explored, vlm)
        if cycle % 5 == 4:
            r, c = rng.integers(20, nav.shape[0] - 20, size=2)
            if math.hypot(c * RES - robot[0], r * RES - robot[1]) > 1.0:
                nav[r : r + 8, c : c + 8] = 0
        layers = dict(explored=explored.mask(), vlm_value=vlm.value(), igm=igm)
        a = incremental.plan(grid, nav, tuple(robot), **layers)
        b = full.plan(grid, nav, tuple(robot), **layers)
        assert a.mode == b.mode
        np.testing.assert_array_equal(a.path, b.path)
        assert a.terms.utility == b.terms.utility and a.valid_subgoals == b.valid_subgoals
        ta, tb = incremental.tree(), full.tree()
        for key in ("pose", "parent", "cost", "utility"):
            np.testing.assert_array_equal(ta[key], tb[key])
        queries["incremental"] += a.gain_queries
        queries["full"] += b.gain_queries
        if a.mode == PlanMode.LOCAL:
            # eq. (10) in numpy over the local candidates, from fresh IGM queries (eqs. 11-12).
            pts = ta["pose"][:, :2]
            rel = np.abs(pts - robot[:2]).max(axis=1)
            cand = (np.arange(len(pts)) != ta["root"]) & (np.linalg.norm(pts - robot[:2], axis=1) >= 0.3)
            cand &= rel <= cfg.local_radius
            p = pts[cand]
            cells = np.floor(p / RES).astype(int)
            gated = explored.mask()[cells[:, 1], cells[:, 0]] == 1
            e, s = igm.query(p, cfg.gain_radius)
            e, s = np.where(gated, 0.0, e), np.where(gated, 0.0, s)
            mode = np.asarray(igm.best_unexplored_mode())
            dist = np.linalg.norm(p - mode, axis=1)
            u = cfg.lambda_d * (1.0 - dist / dist.max())
            u += np.where(
                gated, 0.0, cfg.lambda_e * e / max(e.max(), 1e-300) + cfg.lambda_s * s / max(s.max(), 1e-300)
            )
            np.testing.assert_allclose(ta["utility"][cand], u, rtol=1e-12, atol=1e-12)
            assert np.all(ta["utility"][~cand] == 0.0)
            checked += 1
        robot = (
            np.array([*a.prefix[-1], math.atan2(*(a.prefix[-1] - a.prefix[0])[::-1])])
            if len(a.prefix) > 1
            else robot + [0, 0, 0.7]
        )
    assert checked > 20
    assert 0 < queries["incremental"] < 0.8 * queries["full"]
