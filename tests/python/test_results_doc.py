"""docs/results.md's rendered tables agree with the committed benchmark records they come from."""

import importlib.util
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np

DOCS = Path(__file__).resolve().parents[2] / "docs" / "results"


def _docs_script(name: str):
    """A script of docs/results/ (not a package) loaded as a module."""
    spec = importlib.util.spec_from_file_location(f"results_{name}", DOCS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _render_module():
    return _docs_script("render")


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


def test_a_stale_readme_result_is_detected_and_rewritten(tmp_path, monkeypatch):
    render = _render_module()
    readme, results = tmp_path / "README.md", tmp_path / "results.md"
    text = render.README_MD.read_text(encoding="utf-8")
    begin, _ = render.markers("glance")
    readme.write_text(text.replace(begin, begin + "\n| search | igv-rrt SR 99.9 % |", 1), encoding="utf-8")
    results.write_text(render.RESULTS_MD.read_text(encoding="utf-8"), encoding="utf-8")
    monkeypatch.setattr(render, "README_MD", readme)
    monkeypatch.setattr(render, "RESULTS_MD", results)
    assert render.main(["--check"]) == 1
    assert render.main(["--write"]) == 0 and readme.read_text(encoding="utf-8") == text
    # The rows carry the summaries' numbers: igv-rrt's SR on the Gibson floors, recomputed here.
    gibson = json.loads((DOCS / "gibson_96" / "summary.json").read_text(encoding="utf-8"))
    sr = 100 * gibson["levels"]["1"]["methods"]["igv-rrt"]["sr"]["mean"]
    assert f"igv-rrt SR {sr:.1f} %" in render.render_any("glance")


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


def _budget_module():
    return _docs_script("budget")


def test_revisit_steps_count_only_returns_more_than_30_steps_later():
    budget = _budget_module()
    still = np.zeros((31, 2))  # steps 0..30 at one spot: step 30 is exactly 30 steps after step 0
    assert budget.revisit_steps(still) == 0
    assert budget.revisit_steps(np.zeros((32, 2))) == 1  # step 31 is 31 steps after step 0
    # Out along x at 0.1 m per step (no revisit: 31 steps apart is 3.1 m), back to x = 0.2 for three
    # steps (each within 0.5 m of step 2), then 0.6 m beside that spot (0.63 m from x = 0: none).
    out = np.stack([0.1 * np.arange(40), np.zeros(40)], axis=1)
    back = np.array([[0.2, 0.0]] * 3 + [[0.2, 0.6]])
    assert budget.revisit_steps(np.concatenate([out, back])) == 3


def test_rejection_kind_is_read_from_the_robot_distance_and_the_goal_run():
    from igv.planning.agent import AgentConfig, AgentTrace
    from igv.sim.world import Instance

    budget = _budget_module()
    config = AgentConfig()  # approach_radius 0.8 m, goal_patience_steps 40
    modes = ["local"] * 5 + ["goal"] * 5 + ["local"] + ["goal"] * 45 + ["local"]
    agent = SimpleNamespace(config=config, trace=AgentTrace(modes=modes))
    log = budget.StepLog([7])
    log.pixels, log.border = [0] * len(modes), [False] * len(modes)
    log.pixels[10], log.border[10] = 25, True
    phone = Instance(7, "CellPhone", np.array([[3.0, 0.0, 0.8, 0.1, 0.1, 0.02, 0.0]]))
    near, far = np.array([3.0, 0.3]), np.array([5.0, 0.0])

    def kind(step, goal, robot):
        entry = {"step": step, "position": goal, "robot": robot}
        return budget.rejection(entry, agent, log, [phone], on_target=[(8, 0.45), (2, 0.9)])

    verified = kind(10, near, near + [0.0, 0.7])
    assert (verified["kind"], verified["true_target"], verified["goal_run_steps"]) == (
        "verification",
        True,
        5,
    )
    assert verified["target_scores_in_run"] == [0.45]  # the detection of step 2 came before the run
    assert (verified["target_pixels"], verified["target_cut_by_border"]) == (25, True)
    assert kind(10, far, far + [0.0, 0.9])["kind"] == "no_path"  # 5 goal steps cannot be a stall
    late = kind(56, far, far + [0.0, 0.9])
    assert (late["kind"], late["true_target"]) == ("no_path_or_no_progress", False)  # 2 m from the phone


def test_budget_block_names_the_rejections_of_failures_only():
    render = _render_module()

    def pair(key, outcome, rejections):
        return {"key": key, "outcome": outcome, "rejections": rejections}

    verify = {"true_target": True, "kind": "verification", "target_pixels": 25}
    verify |= {"target_cut_by_border": True, "target_scores_in_run": [0.39, 0.47]}
    data = {
        "agent": {"approach_radius": 0.8, "goal_patience_steps": 40, "verify_score": 0.6},
        "pairs": [
            pair("a", "failure", [verify, {"true_target": False, "kind": "verification"}]),
            pair("b", "failure", [{"true_target": True, "kind": "no_path"}]),
            pair("c", "failure", []),
            pair("d", "success", [{"true_target": True, "kind": "no_path"}]),
        ],
    }
    text = render._verification_sentence(data)
    assert "2 blacklist entries lay on a true target, in 2 of 3 pairs: 1 at verification" in text
    assert "and 1 farther" in text
    assert "25-25 pixels, cut by the image border in 1" in text
    assert "ranged 0.39-0.47, against verify_score = 0.6." in text


def test_stuck_mode_share_compares_each_cycle_with_the_one_lag_cycles_earlier():
    budget = _budget_module()
    a, b = (1.0, 2.0), (4.0, 2.0)
    # lag 2, cycles 2..6 against 0..4: a=a yes, b≠a, a=a yes, None vs b no, None vs a no -> 2 of 5
    assert budget.same_mode_share([a, a, a, b, a, None, None], lag=2) == 0.4
    assert budget.same_mode_share([None, None, None], lag=1) == 0.0  # no mode is never "the same"
    assert budget.same_mode_share([a, a], lag=2) is None  # no cycle has one 2 cycles earlier
    assert budget.same_mode_share([a, (1.005, 2.0)], lag=1) == 1.0  # within MODE_SAME (0.01 m): one cell
    assert budget.same_mode_share([a, (1.05, 2.0)], lag=1) == 0.0


def _cycle(sub_goal, mode, gated=False, entropy=0.0, semantic=0.0, explored=None):
    explored = gated if explored is None else explored  # a gated sub-goal lies in M_exp
    return {
        "sub_goal": sub_goal,
        "mode": mode,
        "gated": gated,
        "explored": explored,
        "entropy": entropy,
        "semantic": semantic,
    }


def test_distance_only_counts_only_the_gain_terms_the_planner_uses():
    budget = _budget_module()
    full = {"use_entropy": True, "use_semantic": True, "lambda_e": 0.3, "lambda_s": 0.5}
    no_s = full | {"use_semantic": False}  # igm+explored: S^ is computed but not in U
    assert budget.distance_only(_cycle((0, 0), None, gated=True, entropy=0.9), full)
    assert not budget.distance_only(_cycle((0, 0), None, entropy=0.2), full)
    assert not budget.distance_only(_cycle((0, 0), None, semantic=0.2), full)
    assert budget.distance_only(_cycle((0, 0), None, semantic=0.2), no_s)
    assert budget.distance_only(_cycle((0, 0), None, semantic=0.2), full | {"lambda_s": 0.0})
    assert budget.distance_only(_cycle((0, 0), None), full)


def test_planner_cycles_by_hand():
    budget = _budget_module()
    settings = {"use_entropy": True, "use_semantic": True, "lambda_e": 0.3, "lambda_s": 0.5}
    mode = (0.0, 0.0)
    cycles = [
        _cycle((3.0, 4.0), mode, entropy=0.5),  # 5 m from the mode
        _cycle((1.0, 0.0), mode, gated=True),  # 1 m: near, gated
        _cycle((0.0, 1.5), mode),  # 1.5 m: near (<=), no gain: D alone
        _cycle((2.0, 0.0), None, semantic=0.1, explored=True),  # no mode: not near; in M_exp, gating off
    ]
    for c in cycles:
        c |= {"valid_subgoals": 10, "tree_explored": 0.5}
    out = budget.planner_cycles(cycles, settings)
    assert out["planning_cycles"] == 4
    assert out["gated_share"] == 0.25
    assert out["explored_share"] == 0.5  # the gated cycle and the ungated one in M_exp
    assert out["distance_only_share"] == 0.5
    assert out["subgoal_near_mode_share"] == 0.5  # 2 of the 4 cycles, the one without a mode counted
    assert out["median_subgoal_to_mode_m"] == 1.5  # median of 5, 1, 1.5
    assert out["stuck_mode_share"] is None  # 4 cycles < MODE_LAG + 1
    assert budget.planner_cycles(cycles, None) is None  # not an IGV-RRT policy


def test_gating_sentence_compares_only_outcomes_both_sides_have():
    render = _render_module()
    side = {"n": 2, "distance_only_share": 0.5, "gated_share": 0.25, "stuck_mode_share": 0.9}
    side |= {"median_subgoal_to_mode_m": 3.0}
    data = {
        "thresholds": {"mode_lag_cycles": 20},
        "by_gating": {
            "gated": {"methods": ["igv-rrt"], "failure": side, "success": side},
            "ungated": {"methods": ["igm+vlm"], "failure": side | {"n": 1, "distance_only_share": 0.1}},
        },
    }
    text = render._gating_sentence(data)
    assert "in failures, with gating on (igv-rrt) D alone in 50 % of the planning cycles (gated 25 %)" in text
    assert "with it off (igm+vlm) D alone in 10 % of the planning cycles, the mode as 20 cycles" in text
    assert "(1 pair)" in text and "(2 pairs)" in text
    assert "successes" not in text  # no ungated success to compare with
    data["by_gating"]["ungated"] = {"methods": []}
    assert "not compared here" in render._gating_sentence(data)


def test_budget_records_a_target_cell_explored_before_it_was_in_view():
    """Hand-made steps: target 9's cell enters M_exp at step 0, before any pixel of it is in view
    (recorded once, with the robot's distance 3 m); target 7 is in view at step 0 and explored at step 1
    (not recorded); target 8 shows at step 0 and is never explored."""
    budget = _docs_script("budget")
    log = budget.StepLog([7, 9, 8], np.array([[1.0, 0.0], [3.0, 0.0], [0.0, 2.0]]))
    explored_at = {0: [False, True, False], 1: [True, True, False], 2: [True, True, False]}
    shown_at = {0: [7, 8], 1: [9], 2: []}
    for step in range(3):
        log.track_explored(step, np.zeros(3), np.array(shown_at[step]), np.array(explored_at[step]))
    assert log.explored_before_view == [{"step": 0, "instance": 9, "robot_distance": 3.0}]
    assert log.target_seen.tolist() == [True, True, True]
    assert log.target_cell_explored.tolist() == [True, True, False]


def test_pairs_are_taken_at_one_relocation_level(tmp_path):
    """Episode ids repeat across relocation levels: a two-level file pairs only at a named level."""
    import gzip

    import pytest

    rows = [
        {"episode_id": "h-0-0", "method": "igv-rrt", "relocation": 1.0, "success": True},
        {"episode_id": "h-0-0", "method": "igv-rrt", "relocation": 0.0, "success": False},
        {"episode_id": "h-0-1", "method": "igv-rrt", "relocation": 1.0, "success": False},
    ]
    path = tmp_path / "results.jsonl.gz"
    with gzip.open(path, "wt", encoding="utf-8") as f:
        f.writelines(json.dumps(r) + "\n" for r in rows)
    render = _render_module()
    with pytest.raises(ValueError, match=r"relocation levels \[0.0, 1.0\]"):
        render.load(path)
    at_1 = render.load(path, 1.0)
    assert (
        sorted(at_1) == [("h-0-0", "igv-rrt"), ("h-0-1", "igv-rrt")] and at_1[("h-0-0", "igv-rrt")]["success"]
    )
    assert list(render.load(path, 0.0).values())[0]["success"] is False


def test_margin_gap_pairs_each_set_at_its_level_and_subtracts_the_margins(tmp_path, monkeypatch):
    """The large-minus-small margin: igv-rrt - vlfm per episode in each set (only episodes both ran, only
    the named level), then large mean - small mean; by hand 0.5 - 0.25 = +0.25."""
    import gzip

    def write(folder: str, outcomes: dict, level: float = 1.0, extra_level: bool = False) -> tuple:
        rows = []
        for episode, (ours, theirs) in outcomes.items():
            rows.append({"episode_id": episode, "method": "igv-rrt", "relocation": level, "success": ours})
            if theirs is not None:
                rows.append({"episode_id": episode, "method": "vlfm", "relocation": level, "success": theirs})
            if extra_level:  # the same ids at another level, all failures for igv-rrt: must not count
                rows.append({"episode_id": episode, "method": "igv-rrt", "relocation": 0.0, "success": False})
                rows.append({"episode_id": episode, "method": "vlfm", "relocation": 0.0, "success": True})
        (tmp_path / folder).mkdir()
        with gzip.open(tmp_path / folder / "results.jsonl.gz", "wt", encoding="utf-8") as f:
            f.writelines(json.dumps(r) + "\n" for r in rows)
        return (folder, f"{folder}/summary.json", "1", None)

    # small: +1, 0, 0, 0 -> 0.25 (e4 has no vlfm record and is left out)
    small = write(
        "small",
        {
            "e1": (True, False),
            "e2": (True, True),
            "e3": (False, False),
            "e5": (False, False),
            "e4": (True, None),
        },
        extra_level=True,
    )
    # large: +1, +1, -1, +1 -> 0.5
    large = write(
        "large", {"e1": (True, False), "e2": (True, False), "e3": (False, True), "e6": (True, False)}
    )
    render = _render_module()
    monkeypatch.setattr(render, "HERE", tmp_path)
    gap = render.margin_gap(small, large)
    assert (gap.n_first, gap.n_second) == (4, 4)
    assert abs(gap.mean_diff - 0.25) < 1e-12
    assert gap.lo <= 0.25 <= gap.hi


def test_pooled_draws_keep_episodes_with_the_same_id_apart(tmp_path, monkeypatch):
    """Two draws reuse episode ids: pooling pairs within each draw, so N counts both and the means are
    over all of them (by hand: igv-rrt 3 of 4, vlfm 1 of 4; McNemar b = 2, c = 0)."""
    import gzip

    draws = {
        "a": [("e0", True, False), ("e1", True, True)],
        "b": [("e0", False, False), ("e1", True, False)],  # the same ids, other episodes
    }
    for folder, rows in draws.items():
        (tmp_path / folder).mkdir()
        with gzip.open(tmp_path / folder / "results.jsonl.gz", "wt", encoding="utf-8") as f:
            for episode, ours, theirs in rows:
                for method, ok in (("igv-rrt", ours), ("vlfm", theirs)):
                    record = {"episode_id": episode, "method": method, "relocation": 1.0}
                    f.write(json.dumps(record | {"success": ok, "spl": 0.5 if ok else 0.0}) + "\n")
    render = _render_module()
    monkeypatch.setattr(render, "HERE", tmp_path)
    monkeypatch.setitem(render.POOLED_BLOCKS, "test", (("a/results.jsonl.gz", "b/results.jsonl.gz"), 1.0))
    table = render.render_pooled_block("test")
    rows = {line.split(" | ")[0].strip("| "): line for line in table.splitlines() if line.startswith("| ")}
    assert "pooled (4 episodes" in table
    assert rows["vlfm"].startswith("| vlfm | 4 | 25.0 / 12.5 | +50.0 (")
    assert "| 2 / 0, " in rows["vlfm"]
    assert rows["igv-rrt"].startswith("| igv-rrt | 4 | 75.0 / 37.5 |")


def test_rooms_pools_every_record_file_of_a_houses_file(tmp_path, monkeypatch):
    """rooms.py: the records of two files on the same houses land in the bins of their houses' room
    counts; other levels, failed pairs and methods not plotted are left out."""
    import gzip

    rooms = _docs_script("rooms")
    houses = tmp_path / "houses.jsonl.gz"
    with gzip.open(houses, "wt", encoding="utf-8") as f:
        for n in (2, 5):  # house 0 has 2 rooms, house 1 has 5
            f.write(json.dumps({"rooms": [{}] * n}) + "\n")
    rows = {
        "a.jsonl.gz": [
            ("h-0", "igv-rrt", 1.0, "ok"),
            ("h-1", "igv-rrt", 1.0, "ok"),
            ("h-1", "igv-rrt", 0.0, "ok"),
        ],
        "b.jsonl.gz": [
            ("h-1", "igv-rrt", 1.0, "ok"),
            ("h-1", "igv-rrt", 1.0, "error"),
            ("h-1", "random", 1.0, "ok"),
        ],
    }
    for name, records in rows.items():
        with gzip.open(tmp_path / name, "wt", encoding="utf-8") as f:
            for house, method, level, status in records:
                f.write(
                    json.dumps({"house": house, "method": method, "relocation": level, "status": status})
                    + "\n"
                )
    monkeypatch.setattr(rooms, "HERE", tmp_path)
    monkeypatch.setattr(rooms, "SHARED", tmp_path)
    monkeypatch.setattr(rooms, "SOURCES", ((("a.jsonl.gz", "b.jsonl.gz"), "houses.jsonl.gz"),))
    by_rooms, sources = rooms.records_by_rooms()
    assert sources == ["a.jsonl.gz", "b.jsonl.gz"]
    assert {n: len(v) for n, v in by_rooms["igv-rrt"].items()} == {2: 1, 5: 2}
    assert "random" not in by_rooms


def test_target_block_puts_each_run_in_its_column_and_lists_what_it_missed(tmp_path, monkeypatch):
    """Two runs whose reports checked different targets: each verdict lands under its run, a target one
    run did not check is a dash, and only the unmet checks are listed with their figures."""
    reports = {
        "small": [
            {"target": "best SR", "met": True, "detail": "0.6"},
            {"target": "order", "met": False, "detail": "tie"},
        ],
        "large": [{"target": "order", "met": True, "detail": "0.5 vs 0.6"}],
    }
    for folder, targets in reports.items():
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "summary.json").write_text(json.dumps({"targets": targets}), encoding="utf-8")
    render = _render_module()
    monkeypatch.setattr(render, "HERE", tmp_path)
    monkeypatch.setitem(
        render.TARGET_BLOCKS, "test", (("S", "small/summary.json"), ("L", "large/summary.json"))
    )
    lines = render.render_target_block("test").splitlines()
    assert "| target | S | L |" in lines
    assert "| best SR | met | – |" in lines
    assert "| order | **not met** | met |" in lines
    assert [line for line in lines if line.startswith("- ")] == ["- S: order: tie"]


def test_the_runs_called_todays_defaults_ran_with_todays_default_config():
    """docs/results.md's first section quotes these runs as the code's defaults: each one's recorded run
    config must equal RunConfig() field for field (a changed default means rerunning them first)."""
    from igv.config import RunConfig

    defaults = json.loads(RunConfig().model_dump_json())
    render = _render_module()
    for run in render.TODAY.values():
        config = json.loads((DOCS / run / "config.json").read_text(encoding="utf-8"))
        assert config["config"]["run"] == defaults, run
