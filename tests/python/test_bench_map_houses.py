"""bench_map_houses.py's statistics on hand-made frames (where the answer is known), its house draw, and the
figure drawn from its JSON."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench():
    return _load("bench_map_houses", REPO / "benchmarks" / "bench_map_houses.py")


def test_equal_cost_at_equal_work_gives_one_whatever_each_group_sees(bench) -> None:
    """Both groups cost 0.5 + 0.01 ms per thousand voxel steps; the large one sees three times the work.
    The raw medians differ (that is the frames), the matched ratio is 1 (that is the map)."""
    rng = np.random.default_rng(0)
    small_work = rng.uniform(1e3, 60e3, 400)
    large_work = rng.uniform(20e3, 180e3, 400)
    cost = lambda w: 0.5 + 1e-5 * w  # noqa: E731
    matched = bench.matched_ratio(cost(small_work), small_work, cost(large_work), large_work)
    assert np.median(cost(large_work)) / np.median(cost(small_work)) > 1.5
    # the curve is linear between bin medians of a linear cost: exact up to the medians' sampling
    assert matched["ratio"] == pytest.approx(1.0, abs=0.005)
    # only the large frames within the small group's range of work are compared
    assert matched["large_frames_compared"] == pytest.approx(400 * (60e3 - 20e3) / 160e3, rel=0.25)


def test_a_map_that_costs_twice_as_much_at_equal_work_gives_two(bench) -> None:
    work = np.repeat([1e3, 2e3, 3e3, 4e3], 10).astype(float)
    matched = bench.matched_ratio(work * 1e-3, work, work * 2e-3, work, bins=4)
    assert matched["ratio"] == pytest.approx(2.0)
    assert matched["large_frames_compared"] == 40


def test_large_frames_beyond_the_small_curve_are_left_out(bench) -> None:
    """Small frames at work 10 and 20 (cost 1, 2), large at 15 (cost 3) and 30 (cost 9). The quartiles of
    the 20 frames' work are 10, 13.75, 17.5, 22.5, 30, so the small curve runs through (10, 1) and (20, 2):
    the large frames at 15 compare with 1.5, those at 30 lie beyond it."""
    small_cost, small_work = [1.0] * 5 + [2.0] * 5, [10.0] * 5 + [20.0] * 5
    large_cost, large_work = [3.0] * 5 + [9.0] * 5, [15.0] * 5 + [30.0] * 5
    matched = bench.matched_ratio(small_cost, small_work, large_cost, large_work, bins=4)
    assert [b["work"] for b in matched["bins"]] == [[10.0, 13.75], [13.75, 17.5], [17.5, 22.5], [22.5, 30.0]]
    assert [b["small"]["frames"] for b in matched["bins"]] == [5, 0, 5, 0]
    assert matched["ratio"] == 2.0
    assert matched["large_frames_compared"] == 5


def test_matched_ratio_refuses_frames_it_cannot_compare(bench) -> None:
    with pytest.raises(ValueError, match="more than one work value"):
        bench.matched_ratio([1.0], [5.0], [2.0], [5.0])
    with pytest.raises(ValueError, match="no large frame"):
        bench.matched_ratio([1.0, 2.0], [1.0, 2.0], [2.0, 2.0], [8.0, 9.0])


def test_spearman_by_hand(bench) -> None:
    # ranks of y: 0 1 3 2; rho = 1 - 6 * 2 / (4 * 15)
    assert bench.spearman([1, 2, 3, 4], [10, 20, 40, 30]) == pytest.approx(0.8)
    # tied x ranks 0.5 0.5 2 against 0 1 2: r = 1.5 / sqrt(1.5 * 2)
    assert bench.spearman([1, 1, 2], [1, 2, 3]) == pytest.approx(1.5 / np.sqrt(3.0))


def test_summary_of_hand_made_houses(bench) -> None:
    def house(group: str, area: float, cpu: list[float], work: list[float]) -> dict:
        return {"group": group, "navigable_m2": area, "_cpu": np.asarray(cpu), "_work": np.asarray(work)}

    houses = [
        house("3 rooms", 20.0, [1.0, 1.0], [10.0, 20.0]),
        house("3 rooms", 90.0, [3.0, 3.0], [30.0, 40.0]),
        house("4-10 rooms", 150.0, [2.0, 2.0], [20.0, 30.0]),
    ]
    summary = bench.summarise(houses)
    assert summary["frames"] == {"3 rooms": 4, "4-10 rooms": 2}
    assert summary["raw_ratio"] == 1.0  # 2 over the median of 1 1 3 3
    assert summary["ray_voxels_ratio"] == 1.0  # 25 over 25
    # medians 1, 3, 2 against areas 20, 90, 150 (ranks 0 2 1 / 0 1 2) and work 15, 35, 25 (0 2 1)
    assert summary["rank_correlation"] == {"navigable_m2": 0.5, "ray_voxels": 1.0}


def test_the_large_houses_are_a_seeded_draw(bench) -> None:
    if not bench.bench_agent.LARGE_HOUSES.exists():
        pytest.skip(f"{bench.bench_agent.LARGE_HOUSES} is absent (../shared/data)")
    first, again = bench.house_specs(5, seed=3), bench.house_specs(5, seed=3)
    assert first == again
    bundled = [s for s in first if s[0] == "3 rooms"]
    large = [s[2] for s in first if s[0] == "4-10 rooms"]
    assert [s[2] for s in bundled] == list(range(10))  # every bundled house
    assert len(large) == 5 and len(set(large)) == 5 and large == sorted(large)
    assert large != [s[2] for s in bench.house_specs(5, seed=4) if s[0] == "4-10 rooms"]


def test_the_figure_is_drawn_from_the_json(tmp_path: Path, bench) -> None:
    """The figure script draws a hand-made result (two houses) to a PNG."""
    figure = _load("map_cost_houses", REPO / "docs" / "figures" / "map_cost_houses.py")
    houses = []
    for group, area, cpu, work in (
        ("3 rooms", 25.0, [1.0, 1.5, 2.0], [10e3, 20e3, 30e3]),
        ("4-10 rooms", 160.0, [1.4, 2.1, 2.6], [20e3, 30e3, 40e3]),
    ):
        houses.append(
            {
                "group": group,
                "navigable_m2": area,
                "mapping_cpu_ms": {"median": cpu[1], "p10": cpu[0], "p90": cpu[2]},
                "frames": {"cpu_ms": cpu, "ray_voxels": work},
                "_cpu": np.asarray(cpu),
                "_work": np.asarray(work),
            }
        )
    summary = bench.summarise(houses)
    out = figure.draw({"houses": houses, "summary": summary}, tmp_path / "f.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
