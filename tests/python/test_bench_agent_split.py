"""bench_agent.py splits the agent step by whether it ran the text model; the split is checked on a
hand-made step list (which steps embedded a string is known, so are the medians)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _bench_agent():
    spec = importlib.util.spec_from_file_location("bench_agent", REPO / "benchmarks" / "bench_agent.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_steps_are_split_by_whether_a_string_was_embedded() -> None:
    bench = _bench_agent()
    cpu = [9.0, 2.0, 8.0, 3.0, 4.0]
    wall = [9.5, 2.5, 8.5, 3.5, 4.5]
    split = bench.caption_split(wall, cpu, [1, 0, 2, 0, 0])
    assert split["steps_with_forward"] == 2
    assert split["share_with_forward"] == 0.4
    assert split["strings_embedded"] == 3
    assert split["cpu_ms_with_forward"]["median"] == 8.5
    assert split["cpu_ms_without_forward"]["median"] == 3.0
    assert split["wall_ms_without_forward"]["median"] == 3.5


def test_the_summary_pools_steps_and_takes_the_median_of_the_episodes() -> None:
    bench = _bench_agent()
    episodes = [
        ([5.0, 1.0, 1.0], [1, 0, 0]),  # no-forward median 1.0
        ([6.0, 6.0, 2.0, 4.0], [1, 1, 0, 0]),  # 3.0
        ([7.0, 5.0], [1, 0]),  # 5.0
    ]
    rows = [
        {"steps": len(cpu), "caption_forwards": bench.caption_split(cpu, cpu, new)} for cpu, new in episodes
    ]
    summary = bench.caption_summary(rows)
    assert summary["share_steps_with_text_forward"] == round(4 / 9, 3)
    assert summary["agent_step_cpu_without_forward_median_ms"] == 3.0
    assert summary["agent_step_wall_without_forward_median_ms"] == 3.0


def test_an_episode_where_every_step_embeds_has_no_cached_part() -> None:
    bench = _bench_agent()
    split = bench.caption_split([4.0], [4.0], [1])
    assert split["cpu_ms_without_forward"] is None
    rows = [{"steps": 1, "caption_forwards": split}]
    assert bench.caption_summary(rows)["agent_step_cpu_without_forward_median_ms"] is None
