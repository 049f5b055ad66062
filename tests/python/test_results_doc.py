"""docs/results.md's rendered tables agree with the committed benchmark records they come from."""

import importlib.util
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs" / "results"


def _render_module():
    spec = importlib.util.spec_from_file_location("results_render", DOCS / "render.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_results_md_tables_are_the_rendered_records():
    assert _render_module().main(["--check"]) == 0


def test_a_stale_table_is_detected(tmp_path, monkeypatch):
    render = _render_module()
    stale = tmp_path / "results.md"
    text = render.RESULTS_MD.read_text(encoding="utf-8")
    begin, _ = render.markers("large-dev")
    stale.write_text(text.replace(begin, begin + "\n| igv-rrt | 40 | 99.9 / 99.9 |", 1), encoding="utf-8")
    monkeypatch.setattr(render, "RESULTS_MD", stale)
    assert render.main(["--check"]) == 1


def _search(seq: str, index: int, targets: list[int], moved: list[int]) -> dict:
    return {
        "episode_id": f"{seq}-{index}",
        "info": {"target_instances": targets, "step_relocations": [{"instance_id": i} for i in moved]},
    }


def test_target_move_cases_by_hand():
    # Sequence a: instance 1 moves before search 1 and stays (search 2: earlier), 2 moves before search 3
    # (just before), search 4 looks for 3, never moved (at T). Sequence b: search 2 looks for 5 and 6; 6
    # moves just before, 5 never moved (at T wins). Search 1 of each is not counted.
    episodes = [
        _search("a", 1, [1], [1]),
        _search("a", 2, [1], []),
        _search("a", 3, [2], [2]),
        _search("a", 4, [3], [1]),
        _search("b", 2, [5, 6], [6]),
        _search("b", 1, [4], []),
    ]
    assert _render_module().target_move_cases(episodes) == {
        "searches": 4,
        "at_T": 2,
        "earlier": 1,
        "just_before": 1,
    }
