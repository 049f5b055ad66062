"""Renders the before/after tables of docs/results.md (and README.md's search results) from the committed
benchmark records.

    .venv/bin/python docs/results/render.py            # print the blocks
    .venv/bin/python docs/results/render.py --write    # rewrite the marked blocks of docs/results.md
    .venv/bin/python docs/results/render.py --check    # exit 1 when docs/results.md differs from the records

Each block in ``BLOCKS`` pairs two ``results.jsonl.gz`` files (under ``docs/results/``) on the same
(episode, method) and prints, per method, N, SR and SPL before and after, the paired differences
(after - before, points) with the paired bootstrap p, and McNemar's exact test on success (b: only
after succeeds, c: only before). Comparisons of fewer than 30 pairs are flagged, as ``igv report`` does.
The numbers in the tables are therefore never typed by hand.
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

import numpy as np

from igv.bench.methods import parse_methods
from igv.bench.stats import MIN_PAIRS, margin_difference, mcnemar_exact, paired_bootstrap

HERE = Path(__file__).resolve().parent
RESULTS_MD = HERE.parent / "results.md"
RECORDS = "results.jsonl.gz"
IGV_RRT = ("igv-rrt",)
IGV3 = ("igv-rrt", "igm+vlm", "igm+explored")  # the rows the eq. 10 terms separate
IGV4 = (*IGV3, "igm-only")  # every Table II row
TRAIN_ROWS = ("igv-rrt", "igm+explored", "igm-only")  # the mapping ablations on train houses
EVERY_ROW = (*IGV4, "vlfm", "frontier", "oracle")  # a change of the task's success test moves them all


def _pair(
    before: str, after: str, methods: tuple[str, ...], level: float | None = None
) -> tuple[str, str, tuple[str, ...], float | None]:
    """A BLOCKS entry from two run folders under docs/results/ (their results.jsonl.gz), paired at one
    relocation level (``None``: the files hold one level only)."""
    return (f"{before}/{RECORDS}", f"{after}/{RECORDS}", methods, level)


# The run folders docs/results.md's first section quotes as today's defaults, one per scale and draw (their
# config.json must hold RunConfig()'s defaults: test_results_doc checks it).
TODAY = {
    "small": "protocol_stop",
    "large": "large_protocol_stop",
    "large-heldout": "large_heldout_stop",
    "gibson": "gibson_96_stop",
    "gibson-seed1": "gibson_96_seed1_stop",
}


def _today(run: str, file: str = "summary.json") -> str:
    """A file of one of today's runs, relative to docs/results/."""
    return f"{TODAY[run]}/{file}"


# name -> (before records, after records, methods to show): paths relative to docs/results/.
BLOCKS = {
    "large-dev": _pair("large_dev_before", "large_dev_after", ("igv-rrt", "igm+vlm", "igm+explored", "vlfm")),
    "large-dev-visibility": _pair("large_dev_after_sector", "large_dev_after", IGV_RRT),
    "dev-visibility": _pair("dev_after_sector", "dev_after", IGV_RRT),
    "dev-before-after": (
        "protocol_tr0/igv_rows_results.jsonl.gz",
        "dev_after/results.jsonl.gz",
        IGV_RRT,
        None,
    ),
    "large-dev-escape": _pair("large_dev_after", "large_dev_after_escape", IGV3),
    "large-dev-enclosed": _pair("large_dev_after_escape", "large_dev_enclosed", IGV3),
    "large-dev-heldout-enclosed": _pair("large_dev_heldout_escape", "large_dev_heldout_enclosed", IGV4),
    "large-dev-stop": _pair("large_dev_after_escape", "large_dev_stop", IGV3),
    "large-dev-heldout-stop": _pair("large_dev_heldout_escape", "large_dev_heldout_stop", IGV4),
    "gibson-stop": _pair("gibson_final", "gibson_stop", IGV4),
    "gibson-defer": _pair("gibson_final", "gibson_defer", (*IGV4, "vlfm")),
    "large-dev-defer": _pair("large_dev_after_escape", "large_dev_defer", IGV3),
    "train-defer": _pair("train_rays", "train_defer", TRAIN_ROWS),
    # the per-target probe re-checked at the defaults of the deferral and the sight-point success test
    "train-probe-by-target-now": _pair("train_s11_defaults", "train_s11_ptarget", IGV3[:2]),
    "large-dev-probe-by-target-now": _pair("large_dev40_s11_defaults", "large_dev40_s11_ptarget", IGV3[:2]),
    "gibson-dev-probe-by-target-now": _pair(
        "gibson_seed2_s11_defaults", "gibson_seed2_s11_ptarget", IGV3[:2]
    ),
    "large-seed3-probe-by-target-now": _pair("large_seed3_s11_defaults", "large_seed3_s11_ptarget", IGV3),
    # the stop radius (agent.stop_radius 0.95) on the same three development sets
    "train-stop-now": _pair("train_s11_defaults", "train_s12_stop", IGV3[:2]),
    "gibson-dev-stop-now": _pair("gibson_seed2_s11_defaults", "gibson_seed2_s12_stop", IGV3[:2]),
    "large-seed3-stop-now": _pair("large_seed3_s11_defaults", "large_seed3_s12_stop", IGV3),
    # ... and on the reported runs' own episodes, against the same runs at the code's default
    "gibson-96-stop-effect": _pair("gibson_96", TODAY["gibson"], EVERY_ROW),
    "gibson-96-seed1-stop-effect": _pair("gibson_96_seed1", TODAY["gibson-seed1"], EVERY_ROW),
    "large-heldout-stop-effect": _pair("large_heldout_final", TODAY["large-heldout"], EVERY_ROW),
    "protocol-stop-effect": _pair("protocol_sight", TODAY["small"], EVERY_ROW),
    "large-protocol-stop-effect": _pair("large_protocol_sight", TODAY["large"], EVERY_ROW, 1.0),
    "large-protocol-stop-effect-r0": _pair("large_protocol_sight", TODAY["large"], EVERY_ROW, 0.0),
    # the large protocol before / after deferral and the success test, on its own episodes, per level
    "dev-protocol-rerun": _pair("protocol_final", "protocol_sight", EVERY_ROW),
    "large-protocol-rerun": _pair("large_protocol", "large_protocol_sight", EVERY_ROW, 1.0),
    "large-protocol-rerun-r0": _pair("large_protocol", "large_protocol_sight", EVERY_ROW, 0.0),
    # success by sight points instead of two points, on the same 32 Gibson episodes, same code otherwise
    "gibson-sight": _pair("gibson_32_two_points", "gibson_32", EVERY_ROW),
    "large-dev-heldout-escape-igv": _pair("large_dev_heldout", "large_dev_heldout_escape", IGV4),
    # what of the final defaults costs the E-only rows in small houses: mapping ablations on train houses
    "train-visibility": _pair("train_rays", "train_sector", TRAIN_ROWS),
    "train-reach": _pair("train_rays", "train_reach", TRAIN_ROWS),
    "train-visibility-reach": _pair("train_rays", "train_both", TRAIN_ROWS),
    "train-min-valid-30": _pair("train_rays", "train_min_valid_30", TRAIN_ROWS),
    "train-min-gain": _pair("train_rays", "train_min_gain_001", TRAIN_ROWS),
    "train-probe": _pair("train_rays", "train_probe25", TRAIN_ROWS),
    "large-dev-probe": _pair("large_dev_after_escape", "large_dev_probe25", IGV3),
    "train-probe-by-target": _pair("train_rays", "train_ptarget", TRAIN_ROWS),
    "large-dev-probe-by-target": _pair("large_dev_after_escape", "large_dev_ptarget", IGV3),
    "large-dev-escape-sector": _pair(
        "large_dev_after_escape", "large_dev_escape_sector", ("igv-rrt", "igm+explored")
    ),
    # the small-house no-regression check: the protocol's straight-edge IGV rows against the final defaults
    "dev-protocol-final": ("protocol_tr0/igv_rows_results.jsonl.gz", f"protocol_sight/{RECORDS}", IGV4, None),
    "dev-protocol-stop-regression": (
        "protocol_tr0/igv_rows_results.jsonl.gz",
        _today("small", RECORDS),
        IGV4,
        None,
    ),
}
# Failure causes before / after (same pairs as the BLOCKS entry of the same name).
CAUSE_BLOCKS = {
    "large-dev-escape-causes": "large-dev-escape",
    "large-dev-heldout-escape-causes": "large-dev-heldout-escape-igv",
}
CAUSES = ("budget", "stuck", "wrong_stop")


def load(path: Path, level: float | None = None) -> dict[tuple[str, str], dict]:
    """(episode_id, method) -> record of a results file at one relocation level; the last record of a
    pair wins (resumed runs). Episode ids repeat across levels, so a file holding several levels needs
    ``level`` (ValueError otherwise: pairs of two levels must never be mixed)."""
    records: dict[float, dict[tuple[str, str], dict]] = {}
    with gzip.open(path, "rt", encoding="utf-8") as f:
        for line in f:
            r = json.loads(line)
            records.setdefault(float(r["relocation"]), {})[(r["episode_id"], r["method"])] = r
    if level is not None:
        return records.get(float(level), {})
    if len(records) > 1:
        raise ValueError(f"{path}: relocation levels {sorted(records)}; name the level to pair on")
    return next(iter(records.values()), {})


def method_row(before: dict, after: dict, method: str) -> str:
    keys = sorted(k for k in after if k[1] == method and k in before)
    if not keys:
        return f"| {method} | 0 | | | | | |"
    b_sr = np.array([float(before[k]["success"]) for k in keys])
    a_sr = np.array([float(after[k]["success"]) for k in keys])
    b_spl = np.array([float(before[k]["spl"]) for k in keys])
    a_spl = np.array([float(after[k]["spl"]) for k in keys])
    sr_test = paired_bootstrap(a_sr, b_sr)
    spl_test = paired_bootstrap(a_spl, b_spl)
    mc = mcnemar_exact(a_sr, b_sr)
    flag = " (n < 30)" if len(keys) < MIN_PAIRS else ""

    def diff(test) -> str:
        return f"{100 * test.mean_diff:+.1f} (p {test.p_value:.2f})"

    return (
        f"| {method} | {len(keys)}{flag} | {100 * b_sr.mean():.1f} / {100 * b_spl.mean():.1f} | "
        f"{100 * a_sr.mean():.1f} / {100 * a_spl.mean():.1f} | {diff(sr_test)} | "
        f"{mc.b} / {mc.c}, p {mc.p_value:.2f} | {diff(spl_test)} |"
    )


def render_block(name: str) -> str:
    before_path, after_path, methods, level = BLOCKS[name]
    before, after = load(HERE / before_path, level), load(HERE / after_path, level)
    lines = [
        f"Before: `docs/results/{before_path}`; after: `docs/results/{after_path}`; "
        "paired on the same episodes.",
        "",
        "| Method | N | before SR / SPL | after SR / SPL | dSR (p) | McNemar b / c | dSPL (p) |",
        "|---|---:|---|---|---|---|---|",
    ]
    lines += [method_row(before, after, m) for m in methods]
    return "\n".join(lines)


SIZE_BLOCKS = {
    # name -> (records, methods): SR / SPL on the episodes whose target the detector finds from closer
    # than maps.explore_range (the issue-15 diagnosis) and on the others.
    "large-dev-by-size": (
        "large_dev_before/results.jsonl.gz",
        ("igv-rrt", "igm+vlm", "igm+explored", "vlfm"),
    ),
}


def render_size_block(name: str) -> str:
    from igv.core.observation import CameraConfig
    from igv.mapping.state import MapConfig
    from igv.runs.agent import maps_for_target

    path, methods = SIZE_BLOCKS[name]
    records = load(HERE / path)
    cap = MapConfig().explore_range
    reach = {
        c: maps_for_target(MapConfig(), c, CameraConfig()).explore_range for _, c in _categories(records)
    }
    episodes = sorted({e for e, m in records if all((e, x) in records for x in methods)})
    lines = [
        f"Records: `docs/results/{path}` (episodes every method ran). Small: the detector finds the target "
        f"from closer than explore_range = {cap:g} m (`igv.perception.detection_model`).",
        "",
        "| Method | small targets: N, SR / SPL | other targets: N, SR / SPL |",
        "|---|---|---|",
    ]
    for m in methods:
        cells = []
        for small in (True, False):
            sel = [e for e in episodes if (reach[records[(e, m)]["category"]] < cap) == small]
            sr = 100 * np.mean([records[(e, m)]["success"] for e in sel]) if sel else float("nan")
            spl = 100 * np.mean([records[(e, m)]["spl"] for e in sel]) if sel else float("nan")
            cells.append(f"{len(sel)}, {sr:.1f} / {spl:.1f}")
        lines.append(f"| {m} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def _categories(records: dict) -> set[tuple[str, str]]:
    return {(r["episode_id"], r["category"]) for r in records.values()}


SUMMARY_BLOCKS = {
    # name -> (summary.json of `igv report`, level): every method's SR / SPL and the paired tests.
    "large-dev-heldout": ("large_dev_heldout/summary.json", "1"),
    "large-dev-heldout-escape": ("large_dev_heldout_escape/summary.json", "1"),
    "gibson-final": ("gibson_final/summary.json", "1"),
    "gibson-32": ("gibson_32/summary.json", "1"),
    "gibson-96": ("gibson_96/summary.json", "1"),
    "gibson-96-seed1": ("gibson_96_seed1/summary.json", "1"),
    "protocol-final": ("protocol_sight/summary.json", "1"),
    "large-protocol": ("large_protocol_sight/summary.json", "1"),
    "large-protocol-r0": ("large_protocol_sight/summary.json", "0"),
    "large-heldout-final": ("large_heldout_final/summary.json", "1"),
    # the reported runs again with agent.stop_radius 0.95 (today's default), on their own episodes
    "gibson-96-stop": (_today("gibson"), "1"),
    "gibson-96-seed1-stop": (_today("gibson-seed1"), "1"),
    "large-heldout-stop": (_today("large-heldout"), "1"),
    "protocol-stop": (_today("small"), "1"),
    "large-protocol-stop": (_today("large"), "1"),
    "large-protocol-stop-r0": (_today("large"), "0"),
}


def render_summary_block(name: str) -> str:
    path, level = SUMMARY_BLOCKS[name]
    summary = json.loads((HERE / path).read_text(encoding="utf-8"))
    entry = summary["levels"][level]
    ref = summary["reference"]
    lines = [
        f"From `docs/results/{path}` (`igv report`); paired against `{ref}` (difference = {ref} - method).",
        "",
        "| Method | N | SR [95% CI] | SPL [95% CI] | dSR (p) | McNemar b / c, p | dSPL (p) |",
        "|---|---:|---|---|---|---|---|",
    ]
    small = False
    for method, stats in entry["methods"].items():
        sr, spl = stats["sr"], stats["spl"]
        cells = [method, str(stats["n"]), _with_interval(sr), _with_interval(spl)]
        paired = entry["paired"].get(method)
        if paired is None:
            cells += ["", "", ""]
        else:
            su, sp, mc = paired["success"], paired["spl"], paired["mcnemar"]
            cells += [_paired_diff(su), f"{mc['b']} / {mc['c']}, {mc['p_value']:.3f}", _paired_diff(sp)]
        small = small or stats["n"] < MIN_PAIRS
        lines.append("| " + " | ".join(cells) + " |")
    if small:
        lines += [
            "",
            f"(n < {MIN_PAIRS}): too few episodes for a bootstrap interval or p; McNemar's exact p holds.",
        ]
    return "\n".join(lines)


def _with_interval(stat: dict) -> str:
    """Mean with its bootstrap interval, or the small-sample flag in its place (as ``igv report``)."""
    if stat["n"] < MIN_PAIRS:
        return f"{100 * stat['mean']:.1f} (n < {MIN_PAIRS})"
    return f"{100 * stat['mean']:.1f} [{100 * stat['lo']:.1f}, {100 * stat['hi']:.1f}]"


def _paired_diff(stat: dict) -> str:
    if stat["n"] < MIN_PAIRS:
        return f"{100 * stat['mean_diff']:+.1f} (n < {MIN_PAIRS})"
    return f"{100 * stat['mean_diff']:+.1f} ({stat['p_value']:.3f})"


SEQUENCE_BLOCKS = {
    # name -> (summary.json of `igv report` on an `igv bench --sequence` folder, level)
    "lifelong": ("lifelong_20x6/summary.json", "0.5"),
    "lifelong40": ("lifelong_40x6/summary.json", "0.5"),
}


def render_sequence_block(name: str) -> str:
    path, level = SEQUENCE_BLOCKS[name]
    sequence = json.loads((HERE / path).read_text(encoding="utf-8"))["sequence"]
    entry = sequence["levels"][level]
    indices = [str(i) for i in entry["indices"]]
    lines = [
        f"From `docs/results/{path}` (`igv report`): {entry['sequences']} sequences at relocation {level}; "
        "SR / SPL in % at each sequence index.",
        "",
        "| Method | " + " | ".join(f"index {i}" for i in indices) + " |",
        "|---|" + "---|" * len(indices),
    ]
    for method, per_index in entry["methods"].items():
        cells = [
            f"{100 * per_index[i]['sr']['mean']:.1f} / {100 * per_index[i]['spl']['mean']:.1f}"
            if i in per_index
            else ""
            for i in indices
        ]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    lines.append("")
    for target in sequence["targets"]:
        met = {True: "met", False: "**not met**", None: "not tested"}[target["met"]]
        lines.append(f"- {target['target']}: {met} ({target['detail']})")
    return "\n".join(lines)


MOVE_BLOCKS = {
    # name -> episodes of an `igv bench --sequence` folder: when did each search's target move?
    "lifelong-moves": "lifelong_20x6/episodes.json.gz",
    "lifelong40-moves": "lifelong_40x6/episodes.json.gz",
}


def target_move_cases(episodes: list[dict]) -> dict[str, int]:
    """Each search at index >= 2 by where its target instances were: one still where it was at T (the
    prior of T right for it), else one where an earlier change put it and left it (an earlier search may
    have seen it there: only an updated prior can know), else all moved by the change just before it
    (every earlier sighting stale)."""
    sequences: dict[str, list[dict]] = {}
    for e in episodes:
        sequences.setdefault(e["episode_id"].rsplit("-", 1)[0], []).append(e)
    cases = {"searches": 0, "at_T": 0, "earlier": 0, "just_before": 0}
    for steps in sequences.values():
        steps.sort(key=lambda e: int(e["episode_id"].rsplit("-", 1)[1]))
        last_move: dict[int, int] = {}  # instance id -> index of the step that last moved it
        for index, e in enumerate(steps, start=1):
            last_move |= {r["instance_id"]: index for r in e["info"].get("step_relocations", [])}
            if index == 1:
                continue
            moved_at = [last_move.get(i, 0) for i in e["info"]["target_instances"]]
            cases["searches"] += 1
            case = "at_T" if 0 in moved_at else "earlier" if min(moved_at) < index else "just_before"
            cases[case] += 1
    return cases


def render_move_block(name: str) -> str:
    with gzip.open(HERE / MOVE_BLOCKS[name], "rt", encoding="utf-8") as f:
        cases = target_move_cases(json.load(f)["episodes"])
    return (
        f"From `docs/results/{MOVE_BLOCKS[name]}`: of the {cases['searches']} searches at index >= 2, "
        f"{cases['at_T']} had a target instance where it was at T (the prior of T right for it), "
        f"{cases['earlier']} had one only where an earlier change had put it (an earlier search may have "
        f"seen it there) and {cases['just_before']} had every target instance moved by the change just "
        "before them (every earlier sighting stale)."
    )


ROOM_BLOCKS = {
    # name -> rooms.json written by docs/results/rooms.py (room counts come from ../shared's houses files)
    "rooms": "rooms.json",
}


def render_room_block(name: str) -> str:
    summary = json.loads((HERE / ROOM_BLOCKS[name]).read_text(encoding="utf-8"))
    bins = summary["bins"]
    lines = [
        f"From `docs/results/{ROOM_BLOCKS[name]}` (`docs/results/rooms.py`; records: "
        + ", ".join(f"`{s}`" for s in summary["sources"])
        + f"), relocation {summary['relocation']:g}; SR / SPL in %, N per bin.",
        "",
        "| Method | " + " | ".join(f"{b} rooms" for b in bins) + " |",
        "|---|" + "---|" * len(bins),
    ]
    for method, cells in summary["methods"].items():
        row = [
            f"{100 * c['sr']['mean']:.1f} / {100 * c['spl']['mean']:.1f} (N {c['n']})" if c else ""
            for c in (cells.get(b) for b in bins)
        ]
        lines.append(f"| {method} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def render_cause_block(name: str) -> str:
    """Why the episodes failed, before and after, on the pairs both runs have."""
    before_path, after_path, methods, level = BLOCKS[CAUSE_BLOCKS[name]]
    before, after = load(HERE / before_path, level), load(HERE / after_path, level)
    lines = [
        f"Failure causes (`failure_cause`: budget, stuck, wrong stop) in `docs/results/{before_path}` -> "
        f"`docs/results/{after_path}`, same episodes.",
        "",
        "| Method | N | before: budget / stuck / wrong stop | after: budget / stuck / wrong stop |",
        "|---|---:|---|---|",
    ]
    for method in methods:
        keys = [k for k in after if k[1] == method and k in before]
        cells = [
            " / ".join(str(sum(run[k]["failure_cause"] == c for k in keys)) for c in CAUSES)
            for run in (before, after)
        ]
        lines.append(f"| {method} | {len(keys)} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


PRIOR_KNOWLEDGE_BLOCKS = {
    # name -> prior_knowledge.json written by docs/results/lifelong_prior.py from a --sequence run
    "lifelong40-prior": "lifelong_40x6/prior_knowledge.json",
}


def render_prior_knowledge_block(name: str) -> str:
    k = json.loads((HERE / PRIOR_KNOWLEDGE_BLOCKS[name]).read_text(encoding="utf-8"))
    lines = [
        f"From `docs/results/{PRIOR_KNOWLEDGE_BLOCKS[name]}` (`docs/results/lifelong_prior.py`): the "
        f"{k['searches']} searches at index >= 2. A prior *knows* where the target is when at least "
        f"{k['knows']:g} of the target category's belief lies within {k['near_m']:g} m of a true target "
        f"position; on average {100 * k['mean_near_T']:.1f} % of it did in the prior of T and "
        f"{100 * k['mean_near_updated']:.1f} % in the updated prior, which held "
        f"{k['mean_anchors_updated']:.1f} anchors against {k['mean_anchors_T']:.1f}.",
        "",
        "| Searches | N | igv-rrt SR / SPL | igv-rrt-updated SR / SPL |",
        "|---|---:|---|---|",
    ]
    for case, c in k["cases"].items():
        lines.append(
            f"| {case} | {c['n']} | {100 * c['static_success']:.1f} / {100 * c['static_spl']:.1f} | "
            f"{100 * c['updated_success']:.1f} / {100 * c['updated_spl']:.1f} |"
        )
    return "\n".join(lines)


BUDGET_BLOCKS = {
    # name -> JSON written by docs/results/budget.py (reruns of a benchmark folder's pairs, measured)
    "large-dev-budget": "large_dev_budget.json",
    "large-protocol-budget": "large_protocol_budget.json",
    "gibson-budget": "gibson_budget.json",
    "gibson-96-budget": "gibson_96_budget.json",
}
BUDGET_MODES = ("local", "global_fallback", "escape", "goal", "spin")


def render_budget_block(name: str) -> str:
    """Where the step budget goes: per method and outcome, what the reruns' traces and maps show."""
    path = BUDGET_BLOCKS[name]
    data = json.loads((HERE / path).read_text(encoding="utf-8"))
    limit = (
        f" **Limited to {data['limit']} pairs (`--limit`): a check of the script.**" if data["limit"] else ""
    )
    lines = [
        f"From `docs/results/{path}`, written by `{data['command']}` (commit `{data['code']['commit'][:7]}`, "
        f"text vectors {data['embedder']['precision'] or data['embedder']['backend']}): every pair of "
        f"{', '.join(data['methods'])} in `{data['run']}` whose record failed by `{data['cause']}`, and for "
        f"contrast its successes, rerun and measured from the agent's trace and maps and the simulator's "
        f"ground truth; medians over the pairs, other cells count pairs.{limit}",
        "",
    ]
    groups = [(m, o, a) for m, per in data["aggregates"].items() for o, a in per.items()]
    # written before the measure existed: the column is left out
    before_view = all("explored_before_view" in a for _, _, a in groups)
    extra = " target's cell in M_exp (before it was in view) |" if before_view else ""
    lines += [
        "| Method | outcome | N | reproduced | steps | revisit steps | start distance m (min-max) | "
        "entered target room | target in view | detector fired on it | true target rejected "
        "(at verification / no path or progress) |" + extra,
        "|---|---|---:|---:|---:|---:|---|---:|---:|---:|---|" + ("---|" if before_view else ""),
    ]
    for method, outcome, a in groups:
        g = a["geodesic_distance"]
        room = "n/a" if a["entered_target_room"] is None else a["entered_target_room"]
        lines.append(
            f"| {method} | {outcome} | {a['n']} | {a['reproduced']} | {a['median_steps']:.0f} | "
            f"{a['median_revisit_steps']:.0f} | {g['min']:.1f}-{g['max']:.1f} | {room} | "
            f"{a['target_in_view']} | {a['detected_target']} | {a['rejected_target']} "
            f"({a['rejected_at_verification']} / {a['rejected_without_path_or_progress']}) |"
            + (f" {a['target_cell_explored']} ({a['explored_before_view']}) |" if before_view else "")
        )
    lines += [
        "",
        "| Method | outcome | unexplored IGM mass off the floor | ... in visited rooms | best mode off the "
        "floor at the end | its distance to the floor m | best mode still after the spin | tree box / "
        "navigable area | steps " + " / ".join(m.replace("_", " ") for m in BUDGET_MODES) + " % |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for method, outcome, a in groups:
        total = sum(a["mode_steps"].values()) or 1
        shares = " / ".join(f"{100 * a['mode_steps'].get(m, 0) / total:.0f}" for m in BUDGET_MODES)
        lines.append(
            f"| {method} | {outcome} | {_percent(a['median_unexplored_off_floor'])} | "
            f"{_percent(a['median_unexplored_in_visited_rooms'])} | {a['mode_off_floor_at_end']} | "
            f"{_number(a['median_mode_to_floor_m'], 2)} | {a['mode_still_after_spin']} | "
            f"{_number(a['median_tree_box_over_navigable'], 2)} | {shares} |"
        )
    lines += _planner_table(data, groups)
    lines += ["", _budget_terms(data), "", _verification_sentence(data)]
    gating = _gating_sentence(data)
    if gating:
        lines += ["", gating]
    if before_view:
        lines += ["", _before_view_sentence([a for _, _, a in groups])]
    return "\n".join(lines)


def _before_view_sentence(aggregates: list[dict]) -> str:
    """The M_exp-before-view totals over every rerun of a budget block."""
    total = {k: sum(a[k] for a in aggregates) for k in ("n", "reproduced", "explored_before_view")}
    explored = sum(a["target_cell_explored"] for a in aggregates)
    return (
        f"Over all {total['n']} reruns ({total['reproduced']} reproduced their records): a target's cell "
        f"entered M_exp before that target was in view in {total['explored_before_view']}; some target's "
        f"cell was in M_exp by the end in {explored}."
    )


def _planner_table(data: dict, groups: list[tuple]) -> list[str]:
    """How the local planner's sub-goals were decided (eq. 10), per method and outcome."""
    if "planner" not in data:  # written before the planner was measured
        return []
    lag, near = data["thresholds"]["mode_lag_cycles"], data["thresholds"]["near_mode_m"]
    lines = [
        "",
        "| Method | outcome | gating | planning cycles | chosen sub-goal gated | chosen sub-goal in M_exp | "
        "decided by D alone | "
        f"best mode as {lag} cycles earlier | sub-goal within {near:g} m of the mode | sub-goal to mode m | "
        "tree nodes explored |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for method, outcome, a in groups:
        p, settings = a.get("planner"), data["planner"].get(method)
        if p is None or settings is None:
            continue
        # measured since the share was added to budget.py; older JSON files do not have it
        explored = _percent(p["explored_share"]) if "explored_share" in p else "not measured"
        lines.append(
            f"| {method} | {outcome} | {'on' if settings['use_gating'] else 'off'} | "
            f"{p['planning_cycles']:.0f} | {_percent(p['gated_share'])} | {explored} | "
            f"{_percent(p['distance_only_share'])} | {_percent(p['stuck_mode_share'])} | "
            f"{_percent(p['subgoal_near_mode_share'])} | {_number(p['median_subgoal_to_mode_m'], 2)} | "
            f"{_percent(p['median_tree_explored'])} |"
        )
    return lines if len(lines) > 3 else []


def _gating_sentence(data: dict) -> str:
    """Gated against ungated methods, from the medians of ``by_gating`` (empty when one side is absent)."""
    if "by_gating" not in data:
        return ""
    gated, ungated = data["by_gating"]["gated"], data["by_gating"]["ungated"]
    outcomes = [o for o in ("failure", "success") if o in gated and o in ungated]
    if not outcomes:
        names = [", ".join(s["methods"]) or "none" for s in (gated, ungated)]
        return (
            "Gated and ungated planners are not compared here: no outcome has reruns of both (gating on: "
            f"{names[0]}; off: {names[1]})."
        )
    lag = data["thresholds"]["mode_lag_cycles"]

    def side(s: dict, gating: bool) -> str:
        gated = f" (gated {_percent(s['gated_share'])})" if gating else ""
        return (
            f"D alone in {_percent(s['distance_only_share'])} of the planning cycles{gated}, the mode as "
            f"{lag} cycles earlier in {_percent(s['stuck_mode_share'])}, the sub-goal "
            f"{_number(s['median_subgoal_to_mode_m'], 2)} m from it ({s['n']} pair{'s' * (s['n'] != 1)})"
        )

    parts = [
        f"in {o}s, with gating on ({', '.join(gated['methods'])}) {side(gated[o], True)}; with it off "
        f"({', '.join(ungated['methods'])}) {side(ungated[o], False)}"
        for o in outcomes
    ]
    return "Medians over the pairs: " + "; ".join(parts) + "."


def _percent(value: float | None) -> str:
    return "" if value is None else f"{100 * value:.0f} %"


def _number(value: float | None, digits: int) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def _budget_terms(data: dict) -> str:
    t = data["thresholds"]
    return (
        f"A revisit step is one within {t['revisit_radius_m']:g} m of a position the robot held more than "
        f"{t['revisit_gap_steps']} steps earlier; the target is every instance of the category at t, "
        f"detected or rejected when a detection or blacklist entry lies within {t['near_target_m']:g} m of "
        "one; *off the floor* is not navigable in the world at t (ground truth: furniture, walls and the "
        "robot radius around them); the best mode is the IGM's best unexplored mode, the target of D(v) "
        "in eq. 10, read after every step (*still*: it never moved after the initial spin); the tree box "
        "is the bounding box of the planner tree at the end." + _planner_terms(data)
    )


def _planner_terms(data: dict) -> str:
    if "planner" not in data:
        return ""
    t = data["thresholds"]
    return (
        " A planning cycle is a step the planner decided in its local mode (the chosen sub-goal and its "
        "eq. 10 terms are that step's plan); *gated*: the sub-goal lies in M_exp with gating on, so its "
        "utility is the distance term alone; *decided by D alone*: gated, or each gain term the planner "
        "uses (λ_e Ê, λ_s Ŝ) is zero at the sub-goal; the mode columns compare the best unexplored mode "
        f"with the one {t['mode_lag_cycles']} planning cycles earlier (the same cell) and the sub-goal's "
        f"distance to it ({t['near_mode_m']:g} m); *tree nodes explored*: the share of the tree's nodes in "
        "M_exp. Shares are per pair, then the median over the pairs."
    )


def _verification_sentence(data: dict) -> str:
    """The rejections of a true target in failures, by kind, with what the camera saw at verification."""
    failed = [p for p in data["pairs"] if p["outcome"] == "failure"]
    rejected = [(p, j) for p in failed for j in p["rejections"] if j["true_target"]]
    at_verify = [j for _, j in rejected if j["kind"] == "verification"]
    scores = [s for j in at_verify for s in j["target_scores_in_run"]]
    pixels = [j["target_pixels"] for j in at_verify]
    cut = sum(j["target_cut_by_border"] for j in at_verify)
    agent = data["agent"]
    text = (
        f"In the failures, {len(rejected)} blacklist entries lay on a true target, in "
        f"{len({p['key'] for p, _ in rejected})} of {len(failed)} pairs: {len(at_verify)} at verification "
        f"(the robot within approach_radius = {agent['approach_radius']:g} m of it) and "
        f"{len(rejected) - len(at_verify)} farther (no path, or no progress for goal_patience_steps = "
        f"{agent['goal_patience_steps']})."
    )
    if at_verify:
        text += (
            f" At the verifications the target showed {min(pixels)}-{max(pixels)} pixels, cut by the "
            f"image border in {cut}; the detector's scores on it during the approach ranged "
            + (f"{min(scores):.2f}-{max(scores):.2f}" if scores else "nowhere (no detection on it)")
            + f", against verify_score = {agent['verify_score']:g}."
        )
    return text


def markers(name: str) -> tuple[str, str]:
    return (f"<!-- results:{name}:begin (docs/results/render.py) -->", f"<!-- results:{name}:end -->")


# README.md's "Results at a glance" search rows: (label, summary.json of `igv report`, what ran), level 1.
README_MD = HERE.parents[1] / "README.md"
GLANCE_ROWS = (
    (
        "search, the dev protocol (2-3 rooms): 300 episodes at relocation 1.0",
        _today("small"),
        "today's defaults, all 8 methods",
    ),
    (
        "search, large homes (4-10 rooms, houses_large_dev): 200 episodes at relocation 1.0",
        _today("large"),
        "today's defaults, all 8 methods (the houses the large-home work was developed on)",
    ),
    (
        "search, large homes, held-out episodes (seed 2 of the same houses, never tuned on): "
        "200 at relocation 1.0",
        _today("large-heldout"),
        "today's defaults, all 8 methods (episodes no development used)",
    ),
    (
        "search, 96 episodes on the 25 Gibson train floors (real scans) at relocation 1.0",
        _today("gibson"),
        "today's defaults, all 8 methods",
    ),
    (
        "search, 96 more Gibson episodes on the same floors (a second draw, seed 1) at relocation 1.0",
        _today("gibson-seed1"),
        "today's defaults, all 8 methods",
    ),
)


def _glance_cell(path: str, note: str) -> str:
    """The reference's SR (interval) and SPL, vlfm with the paired p, the best other method, the oracle."""
    summary = json.loads((HERE / path).read_text(encoding="utf-8"))
    entry = summary["levels"]["1"]
    methods, paired = entry["methods"], entry["paired"]
    ref = summary["reference"]

    def sr_spl(m: str) -> str:
        return f"{100 * methods[m]['sr']['mean']:.1f} % / {100 * methods[m]['spl']['mean']:.1f} %"

    sr = methods[ref]["sr"]
    interval = (
        ""
        if sr.get("lo") is None or sr["n"] < MIN_PAIRS
        else f" [{100 * sr['lo']:.1f}, {100 * sr['hi']:.1f}]"
    )
    others = [m for m in methods if m not in (ref, "oracle")]
    best = max(others, key=lambda m: (methods[m]["sr"]["mean"], methods[m]["spl"]["mean"]))
    parts = [
        f"{note}: {ref} SR {100 * sr['mean']:.1f} %{interval}, SPL {100 * methods[ref]['spl']['mean']:.1f} %"
    ]
    if "vlfm" in methods:
        p = paired["vlfm"]
        test = (
            f"n = {p['success']['n']} < {MIN_PAIRS}, no p"
            if p["success"]["n"] < MIN_PAIRS
            else f"SR p {_p(p['success']['p_value'])}, SPL p {_p(p['spl']['p_value'])}"
        )
        parts.append(f"vlfm {sr_spl('vlfm')} ({test})")
    if best != "vlfm":
        parts.append(f"best other: {best} {sr_spl(best)}")
    commit = json.loads((HERE / path).parent.joinpath("config.json").read_text(encoding="utf-8"))["code"]
    parts.append(f"oracle {sr_spl('oracle')} (`docs/results/{path}`, commit `{commit['commit'][:7]}`)")
    return "; ".join(parts)


def _p(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


README_BLOCKS = {"glance": GLANCE_ROWS}


def render_glance_block(name: str) -> str:
    lines = ["| what | figure |", "| --- | --- |"]
    lines += [f"| {label} | {_glance_cell(path, note)} |" for label, path, note in README_BLOCKS[name]]
    return "\n".join(lines)


MARGIN_BLOCKS = {
    # name -> rows (label, summary.json of `igv report`, level, role): the full method against vlfm per
    # scale, and issue 15's margin target: each "large" row's SR margin against the "small" row's.
    "scale-margins": (
        ("small houses (dev protocol)", "protocol_sight/summary.json", "1", "small"),
        ("large houses (houses_large_dev)", "large_protocol_sight/summary.json", "1", "large"),
        ("large houses, held-out episodes (seed 2)", "large_heldout_final/summary.json", "1", "large"),
        ("Gibson floors", "gibson_96/summary.json", "1", None),
        ("Gibson floors, a second draw (seed 1)", "gibson_96_seed1/summary.json", "1", None),
    ),
    # the same with agent.stop_radius 0.95 (today's defaults: the reruns of the section on the stop radius)
    "scale-margins-stop": (
        ("small houses (dev protocol)", _today("small"), "1", "small"),
        ("large houses (houses_large_dev)", _today("large"), "1", "large"),
        ("large houses, held-out episodes (seed 2)", _today("large-heldout"), "1", "large"),
        ("Gibson floors", _today("gibson"), "1", None),
        ("Gibson floors, a second draw (seed 1)", _today("gibson-seed1"), "1", None),
    ),
}


def _interval(stat: dict) -> str:
    if stat.get("lo") is None or stat["n"] < MIN_PAIRS:
        return f"{100 * stat['mean_diff']:+.1f} (n < {MIN_PAIRS})"
    return (
        f"{100 * stat['mean_diff']:+.1f} [{100 * stat['lo']:+.1f}, {100 * stat['hi']:+.1f}], "
        f"p {_p(stat['p_value'])}"
    )


def _sr_spl(methods: dict, m: str) -> str:
    return f"{100 * methods[m]['sr']['mean']:.1f} / {100 * methods[m]['spl']['mean']:.1f}"


def render_margin_block(name: str) -> str:
    lines = [
        "igv-rrt against vlfm, paired on the same episodes (points; paired bootstrap 95% interval and p; "
        "McNemar's b / c and exact p), and the best other non-oracle method by SR.",
        "",
        "| scale | N | igv-rrt SR / SPL | vlfm SR / SPL | SR margin | McNemar b / c, p | SPL margin "
        "| best other |",
        "|---|---:|---|---|---|---|---|---|",
    ]
    margins = {}
    for label, path, level, _ in MARGIN_BLOCKS[name]:
        entry = json.loads((HERE / path).read_text(encoding="utf-8"))["levels"][level]
        methods, vs = entry["methods"], entry["paired"]["vlfm"]
        mc = vs["mcnemar"]
        best = max(
            (m for m in methods if m not in ("igv-rrt", "oracle")),
            key=lambda m: (methods[m]["sr"]["mean"], methods[m]["spl"]["mean"]),
        )
        margins[label] = vs["success"]["mean_diff"]
        ours, theirs = _sr_spl(methods, "igv-rrt"), _sr_spl(methods, "vlfm")
        lines.append(
            f"| {label} | {vs['success']['n']} | {ours} | {theirs} | "
            f"{_interval(vs['success'])} | {mc['b']} / {mc['c']}, {_p(mc['p_value'])} | "
            f"{_interval(vs['spl'])} | {best} {_sr_spl(methods, best)} |"
        )
    rows = MARGIN_BLOCKS[name]
    small_row = next(row for row in rows if row[3] == "small")
    for large_row in (row for row in rows if row[3] == "large"):
        small, large = margins[small_row[0]], margins[large_row[0]]
        gap = margin_gap(small_row, large_row)
        verdict = "met" if large >= small else "not met"
        lines += [
            "",
            f"{large_row[0].capitalize()}: SR margin {100 * large:+.1f} against the small-home "
            f"{100 * small:+.1f}, the target (large at least small) **{verdict}** "
            f"by the means; the difference of the two margins is {100 * gap.mean_diff:+.1f} points "
            f"[{100 * gap.lo:+.1f}, {100 * gap.hi:+.1f}], p {gap.p_value:.2f} (bootstrap over each set's "
            f"episodes on their own, {gap.n_first} and {gap.n_second}).",
        ]
    return "\n".join(lines)


def margin_gap(small_row: tuple, large_row: tuple):
    """The large-home SR margin (igv-rrt - vlfm, per episode) minus the small-home one, from the records
    next to each summary (the two sets of episodes are independent: margin_difference)."""

    def per_episode(row: tuple) -> np.ndarray:
        _, summary, level, _ = row
        records = load(HERE / Path(summary).parent / "results.jsonl.gz", float(level))
        episodes = sorted(e for e, m in records if m == "igv-rrt" and (e, "vlfm") in records)
        return np.array(
            [
                float(records[(e, "igv-rrt")]["success"]) - float(records[(e, "vlfm")]["success"])
                for e in episodes
            ]
        )

    return margin_difference(per_episode(small_row), per_episode(large_row))


POOLED_BLOCKS = {
    # name -> (record files of independent draws, level): their episodes pooled, igv-rrt paired with each
    # method on every episode of every draw (an episode id is only unique within its draw)
    "gibson-pooled": (("gibson_96/results.jsonl.gz", "gibson_96_seed1/results.jsonl.gz"), 1.0),
    "gibson-pooled-stop": ((_today("gibson", RECORDS), _today("gibson-seed1", RECORDS)), 1.0),
}


def render_pooled_block(name: str) -> str:
    files, level = POOLED_BLOCKS[name]
    draws = [load(HERE / f, level) for f in files]
    episodes = sorted({(d, e) for d, records in enumerate(draws) for e, m in records if m == "igv-rrt"})
    present = {m for records in draws for _, m in records}
    methods = [m for m in parse_methods("all") if m in present]  # the benchmark's order, as in the reports

    def values(method: str, field: str) -> np.ndarray:
        return np.array([float(draws[d][(e, method)][field]) for d, e in episodes])

    sources = ", ".join(f"`docs/results/{f}`" for f in files)
    lines = [
        f"Records: {sources}, pooled ({len(episodes)} episodes, relocation {level:g}); paired with igv-rrt "
        "on every episode (difference = igv-rrt - method; paired bootstrap p, McNemar's exact p).",
        "",
        "| Method | N | SR / SPL | dSR (p) | McNemar b / c, p | dSPL (p) |",
        "|---|---:|---|---|---|---|",
    ]
    ours_sr, ours_spl = values("igv-rrt", "success"), values("igv-rrt", "spl")
    for method in methods:
        sr, spl = values(method, "success"), values(method, "spl")
        cells = [method, str(len(sr)), f"{100 * sr.mean():.1f} / {100 * spl.mean():.1f}"]
        if method == "igv-rrt":
            cells += ["", "", ""]
        else:
            d_sr, d_spl, mc = (
                paired_bootstrap(ours_sr, sr),
                paired_bootstrap(ours_spl, spl),
                mcnemar_exact(ours_sr, sr),
            )
            cells += [
                f"{100 * d_sr.mean_diff:+.1f} ({_p(d_sr.p_value)})",
                f"{mc.b} / {mc.c}, {_p(mc.p_value)}",
                f"{100 * d_spl.mean_diff:+.1f} ({_p(d_spl.p_value)})",
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


TARGET_BLOCKS = {
    # name -> columns (label, summary.json of `igv report`): the issue-15 targets that `igv report` checks
    # at relocation 1.0 (summary "targets"), one column per run; the unmet ones with their figures below.
    "targets-today": (
        ("small houses", _today("small")),
        ("large, seed 0", _today("large")),
        ("large, held-out", _today("large-heldout")),
        ("Gibson, seed 0", _today("gibson")),
        ("Gibson, seed 1", _today("gibson-seed1")),
    ),
}


def render_target_block(name: str) -> str:
    columns = TARGET_BLOCKS[name]
    checks = {
        label: {t["target"]: t for t in json.loads((HERE / path).read_text(encoding="utf-8"))["targets"]}
        for label, path in columns
    }
    targets = list(dict.fromkeys(t for label, _ in columns for t in checks[label]))
    sources = ", ".join(f"`docs/results/{path}`" for _, path in columns)
    lines = [
        f"The targets as `igv report` checks them, from {sources}.",
        "",
        "| target | " + " | ".join(label for label, _ in columns) + " |",
        "|---|" + "---|" * len(columns),
    ]
    for target in targets:
        cells = [_verdict(checks[label].get(target)) for label, _ in columns]
        lines.append(f"| {target} | " + " | ".join(cells) + " |")
    missed = [
        f"- {label}: {check['target']}: {check['detail']}"
        for label, _ in columns
        for check in checks[label].values()
        if not check["met"]
    ]
    if missed:
        lines += ["", "Not met, with `igv report`'s figures:", "", *missed]
    return "\n".join(lines)


def _verdict(check: dict | None) -> str:
    return "–" if check is None else "met" if check["met"] else "**not met**"


# Each kind of block: its names and the function that renders one of them.
RENDERERS = (
    (BLOCKS, render_block),
    (SIZE_BLOCKS, render_size_block),
    (SUMMARY_BLOCKS, render_summary_block),
    (SEQUENCE_BLOCKS, render_sequence_block),
    (MOVE_BLOCKS, render_move_block),
    (ROOM_BLOCKS, render_room_block),
    (CAUSE_BLOCKS, render_cause_block),
    (PRIOR_KNOWLEDGE_BLOCKS, render_prior_knowledge_block),
    (BUDGET_BLOCKS, render_budget_block),
    (MARGIN_BLOCKS, render_margin_block),
    (POOLED_BLOCKS, render_pooled_block),
    (TARGET_BLOCKS, render_target_block),
)
ALL_BLOCKS = tuple(name for blocks, _ in RENDERERS for name in blocks)


def documents() -> tuple[tuple[Path, tuple[str, ...]], ...]:
    """The documents and the blocks each holds (README's rows are rendered by the same script)."""
    return ((RESULTS_MD, ALL_BLOCKS), (README_MD, tuple(README_BLOCKS)))


def render_any(name: str) -> str:
    if name in README_BLOCKS:
        return render_glance_block(name)
    return next(render(name) for blocks, render in RENDERERS if name in blocks)


def rewrite(text: str, names: tuple[str, ...], document: Path) -> str:
    for name in names:
        begin, end = markers(name)
        if begin not in text or end not in text:
            raise SystemExit(f"{document}: block {name!r} has no markers {begin!r} ... {end!r}")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n{render_any(name)}\n{end}{tail}"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true")
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args(argv)
    if not (args.write or args.check):
        for _, names in documents():
            for name in names:
                print(f"## {name}\n{render_any(name)}\n")
        return 0
    stale = False
    for document, names in documents():
        text = document.read_text(encoding="utf-8")
        new = rewrite(text, names, document)
        if args.check and new != text:
            print(f"{document} is stale: run docs/results/render.py --write", file=sys.stderr)
            stale = True
        elif not args.check:
            document.write_text(new, encoding="utf-8")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
