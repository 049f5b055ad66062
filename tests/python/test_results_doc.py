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
