"""Renders the before/after tables of docs/results.md from the committed benchmark records.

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

from igv.bench.stats import MIN_PAIRS, mcnemar_exact, paired_bootstrap

HERE = Path(__file__).resolve().parent
RESULTS_MD = HERE.parent / "results.md"
# name -> (before records, after records, methods to show): paths relative to docs/results/.
BLOCKS = {
    "large-dev": (
        "large_dev_before/results.jsonl.gz",
        "large_dev_after/results.jsonl.gz",
        ("igv-rrt", "igm+vlm", "igm+explored", "vlfm"),
    ),
    "large-dev-visibility": (
        "large_dev_after_sector/results.jsonl.gz",
        "large_dev_after/results.jsonl.gz",
        ("igv-rrt",),
    ),
    "dev-visibility": (
        "dev_after_sector/results.jsonl.gz",
        "dev_after/results.jsonl.gz",
        ("igv-rrt",),
    ),
    "dev-before-after": (
        "protocol_tr0/igv_rows_results.jsonl.gz",
        "dev_after/results.jsonl.gz",
        ("igv-rrt",),
    ),
    "large-dev-escape": (
        "large_dev_after/results.jsonl.gz",
        "large_dev_after_escape/results.jsonl.gz",
        ("igv-rrt", "igm+vlm", "igm+explored"),
    ),
    "large-dev-enclosed": (
        "large_dev_after_escape/results.jsonl.gz",
        "large_dev_enclosed/results.jsonl.gz",
        ("igv-rrt", "igm+vlm", "igm+explored"),
    ),
    "large-dev-heldout-enclosed": (
        "large_dev_heldout_escape/results.jsonl.gz",
        "large_dev_heldout_enclosed/results.jsonl.gz",
        ("igv-rrt", "igm+vlm", "igm+explored", "igm-only"),
    ),
    "large-dev-heldout-escape-igv": (
        "large_dev_heldout/results.jsonl.gz",
        "large_dev_heldout_escape/results.jsonl.gz",
        ("igv-rrt", "igm+vlm", "igm+explored", "igm-only"),
    ),
}
# Failure causes before / after (same pairs as the BLOCKS entry of the same name).
CAUSE_BLOCKS = {
    "large-dev-escape-causes": "large-dev-escape",
    "large-dev-heldout-escape-causes": "large-dev-heldout-escape-igv",
}
CAUSES = ("budget", "stuck", "wrong_stop")


def load(path: Path) -> dict[tuple[str, str], dict]:
    """(episode_id, method) -> record of a results file; the last record of a pair wins (resumed runs)."""
    records = {}
    with gzip.open(path, "rt", encoding="utf-8") as f:
        for line in f:
            r = json.loads(line)
            records[(r["episode_id"], r["method"])] = r
    return records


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
    before_path, after_path, methods = BLOCKS[name]
    before, after = load(HERE / before_path), load(HERE / after_path)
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
    for method, stats in entry["methods"].items():
        sr, spl = stats["sr"], stats["spl"]
        cells = [
            method,
            str(stats["n"]),
            f"{100 * sr['mean']:.1f} [{100 * sr['lo']:.1f}, {100 * sr['hi']:.1f}]",
            f"{100 * spl['mean']:.1f} [{100 * spl['lo']:.1f}, {100 * spl['hi']:.1f}]",
        ]
        paired = entry["paired"].get(method)
        if paired is None:
            cells += ["", "", ""]
        else:
            su, sp, mc = paired["success"], paired["spl"], paired["mcnemar"]
            cells += [
                f"{100 * su['mean_diff']:+.1f} ({su['p_value']:.3f})",
                f"{mc['b']} / {mc['c']}, {mc['p_value']:.3f}",
                f"{100 * sp['mean_diff']:+.1f} ({sp['p_value']:.3f})",
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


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
    before_path, after_path, methods = BLOCKS[CAUSE_BLOCKS[name]]
    before, after = load(HERE / before_path), load(HERE / after_path)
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


def markers(name: str) -> tuple[str, str]:
    return (f"<!-- results:{name}:begin (docs/results/render.py) -->", f"<!-- results:{name}:end -->")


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
)
ALL_BLOCKS = tuple(name for blocks, _ in RENDERERS for name in blocks)


def render_any(name: str) -> str:
    return next(render(name) for blocks, render in RENDERERS if name in blocks)


def rewrite(text: str) -> str:
    for name in ALL_BLOCKS:
        begin, end = markers(name)
        if begin not in text or end not in text:
            raise SystemExit(f"{RESULTS_MD}: block {name!r} has no markers {begin!r} ... {end!r}")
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
        for name in ALL_BLOCKS:
            print(f"## {name}\n{render_any(name)}\n")
        return 0
    text = RESULTS_MD.read_text(encoding="utf-8")
    new = rewrite(text)
    if args.check:
        if new != text:
            print(f"{RESULTS_MD} is stale: run docs/results/render.py --write", file=sys.stderr)
            return 1
        return 0
    RESULTS_MD.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
