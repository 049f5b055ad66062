"""``igv report DIR``: statistics, tables and plots from a benchmark folder's results.jsonl.

Per relocation level and method: SR and SPL (mean with a seeded 95% bootstrap interval), SoftSPL, mean
path length, failure causes, planner latency and step cost; paired comparisons of every method against
the reference (the full IGV-RRT) on the episodes both ran (paired bootstrap of dSR and dSPL, and McNemar's
exact test of the success pairs, ``stats.py``; a comparison or a method on fewer than 30 episodes is
flagged and shown without a bootstrap interval or p, which say little at that size); the issue's
targets checked against the data; where each paired SPL difference comes from (``spl_sources``); plots
(SR/SPL bars with intervals, success vs geodesic distance, SR/SPL against the relocation level).

A pair recorded as an error counts as a failed episode (success 0, SPL 0, cause "error"): dropping it
would flatter the method that crashed.

A folder written by ``igv bench --sequence K`` (records with ``sequence_index``) gets the tables above over
all its searches, and ``summary["sequence"]`` (:func:`summarise_sequences`): SR and SPL of every method at
each sequence index with bootstrap intervals, the paired tests of the updated prior against the static
one at each index and pooled over indices >= 2, and the plot ``sr_spl_vs_index.png`` next to report.md.
"""

from __future__ import annotations

import json
import math
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from igv.bench.methods import REFERENCE_METHOD, UPDATED_METHOD, available_methods
from igv.bench.stats import (
    MIN_PAIRS,
    bootstrap_ci,
    cluster_paired_bootstrap,
    error_bar_end,
    mcnemar_exact,
    paired_bootstrap,
)
from igv.bench.store import CONFIG_FILE, RESULTS_FILE, latest_records, load_results
from igv.bench.tasks import BenchError

FAILURE_CAUSES = ("budget", "stuck", "wrong_stop", "error")
DISTANCE_BINS = (0.0, 3.0, 6.0, 9.0, math.inf)  # metres of geodesic start -> goal region
TABLE2 = ("igm-only", "igm+explored", "igm+vlm", "igv-rrt")


def _method_order(names: set[str]) -> list[str]:
    known = [m.name for m in available_methods() if m.name in names]
    return known + sorted(names - set(known))


def _level_key(level: float) -> str:
    return f"{float(level):g}"


def summarise(
    records: list[dict[str, Any]], reference: str = REFERENCE_METHOD, resamples: int = 10000, seed: int = 0
) -> dict[str, Any]:
    """The summary.json content (see the module docstring) from result records."""
    records = latest_records(records)
    if not records:
        raise BenchError("no results to report")
    by_level: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        by_level[_level_key(r["relocation"])][r["method"]].append(r)
    summary: dict[str, Any] = {
        "reference": reference,
        "bootstrap": {"resamples": resamples, "seed": seed, "level": 0.95},
        "pairs": len(records),
        "errors": sum(1 for r in records if r.get("status") != "ok"),
        "levels": {},
    }
    for level in sorted(by_level, key=float, reverse=True):
        methods = by_level[level]
        order = _method_order(set(methods))
        entry = {"methods": {}, "paired": {}, "spl_sources": {}, "distance_bins": {}}
        for name in order:
            entry["methods"][name] = _method_stats(methods[name], resamples, seed)
            entry["distance_bins"][name] = _distance_bins(methods[name])
        if reference in methods:
            ref = {r["episode_id"]: r for r in methods[reference]}
            for name in order:
                if name == reference:
                    continue
                other = {r["episode_id"]: r for r in methods[name]}
                common = sorted(set(ref) & set(other))
                entry["paired"][name] = {
                    metric: paired_bootstrap(
                        [_value(ref[e], metric) for e in common],
                        [_value(other[e], metric) for e in common],
                        resamples,
                        seed,
                    ).to_dict()
                    for metric in ("success", "spl")
                }
                entry["paired"][name]["mcnemar"] = mcnemar_exact(
                    [_value(ref[e], "success") for e in common], [_value(other[e], "success") for e in common]
                ).to_dict()
                entry["spl_sources"][name] = spl_sources([ref[e] for e in common], [other[e] for e in common])
        summary["levels"][level] = entry
    summary["targets"] = check_targets(summary, reference)
    if any("sequence_index" in r for r in records):
        summary["sequence"] = summarise_sequences(records, resamples=resamples, seed=seed)
    return summary


POOLED_FROM = 2  # the pooled comparison: indices from 2 on (at 1 both methods have the prior of T)


def summarise_sequences(
    records: list[dict[str, Any]],
    static: str = REFERENCE_METHOD,
    updated: str = UPDATED_METHOD,
    resamples: int = 10000,
    seed: int = 0,
) -> dict[str, Any]:
    """The multi-day section of summary.json, per relocation level: ``methods[name][index]`` = SR and SPL
    (mean, 95% bootstrap interval, n) over the sequences; ``paired[index]`` and ``pooled`` = the tests of
    ``updated`` against ``static`` on the searches both ran (same sequence and index): difference
    updated - static (positive: the updated prior helps), paired bootstrap of success and SPL, McNemar's
    exact test (b: only the updated method succeeds, c: only the static one), and for the pooled
    searches also the bootstrap that resamples whole sequences (``cluster``: searches of one sequence
    are not independent); ``targets`` = the issue's acceptance test."""
    records = [r for r in latest_records(records) if "sequence_index" in r]
    by_level: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        by_level[_level_key(r["relocation"])].append(r)
    levels = {}
    for level in sorted(by_level, key=float, reverse=True):
        rows = by_level[level]
        indices = sorted({int(r["sequence_index"]) for r in rows})
        cells: dict[str, dict[str, dict]] = defaultdict(dict)
        for name in _method_order({r["method"] for r in rows}):
            for i in indices:
                chosen = [r for r in rows if r["method"] == name and r["sequence_index"] == i]
                cells[name][str(i)] = {
                    m: bootstrap_ci([_value(r, key) for r in chosen], resamples, seed).to_dict()
                    for m, key in (("sr", "success"), ("spl", "spl"))
                }
        entry = {
            "indices": indices,
            "sequences": len({r["sequence_id"] for r in rows}),
            "methods": dict(cells),
            "update_errors": sum(1 for r in rows if (r.get("update") or {}).get("error")),
            "updates": sum(1 for r in rows if r.get("update")),
            "update_seconds": float(sum((r.get("update") or {}).get("seconds", 0.0) for r in rows)),
            "paired": {},
            "pooled": None,
        }
        pairs = _sequence_pairs(rows, static, updated)
        if pairs:
            for i in indices:
                entry["paired"][str(i)] = _paired_tests([p for p in pairs if p[0] == i], resamples, seed)
            pooled = [p for p in pairs if p[0] >= POOLED_FROM]
            entry["pooled"] = _paired_tests(pooled, resamples, seed, clustered=True) | {
                "from_index": POOLED_FROM
            }
        levels[level] = entry
    return {
        "static": static,
        "updated": updated,
        "levels": levels,
        "targets": sequence_targets(levels, static, updated),
    }


def _sequence_pairs(rows, static: str, updated: str) -> list[tuple[int, str, dict, dict]]:
    """(index, sequence id, updated record, static record) of every search both methods ran."""
    of = {
        m: {(r["sequence_id"], int(r["sequence_index"])): r for r in rows if r["method"] == m}
        for m in (static, updated)
    }
    common = sorted(set(of[static]) & set(of[updated]), key=lambda k: (k[1], k[0]))
    return [(i, seq, of[updated][(seq, i)], of[static][(seq, i)]) for seq, i in common]


def _paired_tests(pairs, resamples: int, seed: int, clustered: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for metric in ("success", "spl"):
        new = [_value(p[2], metric) for p in pairs]
        old = [_value(p[3], metric) for p in pairs]
        out[metric] = paired_bootstrap(new, old, resamples, seed).to_dict()
        if clustered:
            clusters = [p[1] for p in pairs]
            out[f"cluster_{metric}"] = cluster_paired_bootstrap(new, old, clusters, resamples, seed).to_dict()
    out["mcnemar"] = mcnemar_exact(
        [_value(p[2], "success") for p in pairs], [_value(p[3], "success") for p in pairs]
    ).to_dict()
    return out


def sequence_targets(levels: dict[str, Any], static: str, updated: str) -> list[dict[str, Any]]:
    """Issue 16's acceptance on the multi-day protocol, per level: the updated prior ahead of the static
    one in SR pooled over indices >= 2 with McNemar's exact p < 0.05, and not behind it at index 1
    (dSR >= 0); None (not tested) without the two methods or on fewer than MIN_PAIRS pairs."""
    targets = []
    for level, entry in levels.items():
        pooled, first = entry["pooled"], entry["paired"].get("1")
        if pooled is None:
            targets.append({"target": f"{updated} vs {static} (r={level})", "met": None, "detail": "missing"})
            continue
        test, mc = pooled["success"], pooled["mcnemar"]
        detail = (
            f"dSR {100 * test['mean_diff']:+.1f} points over {test['n']} searches; McNemar b / c = "
            f"{mc['b']} / {mc['c']}, p = {mc['p_value']:.3f}"
        )
        met = bool(test["mean_diff"] > 0 and mc["p_value"] < 0.05)
        if test["n"] < MIN_PAIRS:
            met, detail = None, f"n = {test['n']} < {MIN_PAIRS} pairs: not tested; " + detail
        targets.append(
            {
                "target": f"{updated} ahead of {static} in SR pooled over indices >= {POOLED_FROM}, "
                f"McNemar p < 0.05 (r={level})",
                "met": met,
                "detail": detail,
            }
        )
        if first is not None:
            d = first["success"]
            detail = f"dSR {100 * d['mean_diff']:+.1f} points over {d['n']} searches"
            detail += f"; McNemar p = {first['mcnemar']['p_value']:.3f}"
            met = bool(d["mean_diff"] >= 0)
            if d["n"] < MIN_PAIRS:
                met, detail = None, f"n = {d['n']} < {MIN_PAIRS} pairs: not tested; " + detail
            targets.append(
                {
                    "target": f"{updated} not behind {static} at index 1 (r={level})",
                    "met": met,
                    "detail": detail,
                }
            )
    return targets


def _value(record: dict[str, Any], metric: str) -> float:
    if record.get("status") != "ok":
        return 0.0
    return float(record[metric])


def spl_sources(reference: list[dict[str, Any]], other: list[dict[str, Any]]) -> dict[str, Any]:
    """Splits the mean paired SPL difference (reference - other) into where it comes from.

    SPL is 0 on a failure, so over N paired episodes
    N * dSPL = sum(SPL_ref, solved by ref only) - sum(SPL_other, solved by other only)
             + sum(SPL_ref - SPL_other, solved by both);
    the three terms divided by N (``ref_only``, ``other_only`` with its sign, ``both``) add up to the
    paired mean difference exactly. ``efficiency_*`` is the mean SPL of each side on the episodes both
    solve: the path quality when the search succeeds, free of the success rate.
    """
    n = len(reference)
    counts = Counter()
    terms = {"ref_only": 0.0, "other_only": 0.0, "both": 0.0}
    both_ref: list[float] = []
    both_other: list[float] = []
    for r, o in zip(reference, other, strict=True):
        ok_r, ok_o = _value(r, "success") > 0, _value(o, "success") > 0
        spl_r, spl_o = _value(r, "spl"), _value(o, "spl")
        if ok_r and ok_o:
            counts["both"] += 1
            terms["both"] += spl_r - spl_o
            both_ref.append(spl_r)
            both_other.append(spl_o)
        elif ok_r:
            counts["ref_only"] += 1
            terms["ref_only"] += spl_r
        elif ok_o:
            counts["other_only"] += 1
            terms["other_only"] -= spl_o
        else:
            counts["neither"] += 1
    scale = 1.0 / n if n else math.nan
    return {
        "n": n,
        "solved": {k: int(counts.get(k, 0)) for k in ("both", "ref_only", "other_only", "neither")},
        "terms": {k: v * scale for k, v in terms.items()},
        "efficiency_ref": float(np.mean(both_ref)) if both_ref else math.nan,
        "efficiency_other": float(np.mean(both_other)) if both_other else math.nan,
    }


STAGES = ("perception", "mapping", "planning", "control")  # every record's stages_s
OPTIONAL_STAGES = ("survey",)  # only in some records (the sequence benchmark's: pairs.run_pair)


def _stages(timing: list[dict[str, Any]]) -> tuple[str, ...]:
    """The stages to total: the four of every record, plus an optional one where any record carries it
    (``env_s`` excludes every stage a record times, so a stage left out would be time in no column)."""
    present = {k for t in timing for k in t.get("stages_s", {})}
    return STAGES + tuple(s for s in OPTIONAL_STAGES if s in present)


def _method_stats(records: list[dict[str, Any]], resamples: int, seed: int) -> dict[str, Any]:
    ok = [r for r in records if r.get("status") == "ok"]
    causes = Counter(r.get("failure_cause", "error") for r in records)
    latency_p50 = [r["metrics"]["planner_latency_ms"]["p50"] for r in ok if "metrics" in r]
    latency_p90 = [r["metrics"]["planner_latency_ms"]["p90"] for r in ok if "metrics" in r]
    timing = [r.get("timing", {}) for r in ok]
    return {
        "n": len(records),
        "errors": len(records) - len(ok),
        "sr": bootstrap_ci([_value(r, "success") for r in records], resamples, seed).to_dict(),
        "spl": bootstrap_ci([_value(r, "spl") for r in records], resamples, seed).to_dict(),
        "soft_spl": float(np.mean([_value(r, "soft_spl") for r in records])),
        "path_length": float(np.mean([r["path_length"] for r in ok])) if ok else math.nan,
        "steps": float(np.mean([r["steps"] for r in ok])) if ok else math.nan,
        "failure_causes": {c: int(causes.get(c, 0)) for c in FAILURE_CAUSES},
        "planner_latency_ms": {
            "p50": float(np.median(latency_p50)) if latency_p50 else math.nan,
            "p90": float(np.median(latency_p90)) if latency_p90 else math.nan,
        },
        "ms_per_step": float(np.mean([t["ms_per_step"] for t in timing if "ms_per_step" in t]))
        if timing
        else math.nan,
        "pair_seconds": float(np.sum([t.get("total_s", 0.0) for t in timing])),
        "stage_seconds": {
            s: float(np.sum([t.get("stages_s", {}).get(s, 0.0) for t in timing])) for s in _stages(timing)
        }
        | {
            "env": float(np.sum([t.get("env_s", 0.0) for t in timing])),
            "setup": float(np.sum([t.get("setup_s", 0.0) for t in timing])),
        },
    }


def _distance_bins(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    bins = []
    for lo, hi in zip(DISTANCE_BINS[:-1], DISTANCE_BINS[1:], strict=True):
        inside = [r for r in records if lo <= r.get("geodesic_distance", math.nan) < hi]
        sr = float(np.mean([_value(r, "success") for r in inside])) if inside else math.nan
        bins.append({"lo": lo, "hi": hi, "n": len(inside), "sr": sr})
    return bins


def check_targets(summary: dict[str, Any], reference: str = REFERENCE_METHOD) -> list[dict[str, Any]]:
    """The issue's result targets, each with pass/fail and the numbers behind it (None: not measurable)."""
    targets: list[dict[str, Any]] = []
    level = summary["levels"].get("1")
    if level is None:
        return [{"target": "relocation 1.0 results", "met": None, "detail": "no episodes at relocation 1.0"}]
    stats = level["methods"]

    def mean(name: str, metric: str) -> float | None:
        return stats[name][metric]["mean"] if name in stats else None

    for metric in ("sr", "spl"):
        rivals = {n: mean(n, metric) for n in stats if n not in (reference, "oracle")}
        ref = mean(reference, metric)
        if ref is None or not rivals:
            targets.append({"target": f"{reference} best {metric} (r=1.0)", "met": None, "detail": "missing"})
            continue
        best_rival = max(rivals, key=lambda n: rivals[n])
        targets.append(
            {
                "target": f"{reference} has the best {metric.upper()} of the non-oracle methods (r=1.0)",
                "met": bool(ref > rivals[best_rival]),
                "detail": f"{reference} {ref:.3f}; best other: {best_rival} {rivals[best_rival]:.3f}",
            }
        )
    if "vlfm" in level["paired"]:
        mcnemar = level["paired"]["vlfm"]["mcnemar"]
        for metric in ("success", "spl"):
            test = level["paired"]["vlfm"][metric]
            detail = f"diff {test['mean_diff']:+.3f}, p = {test['p_value']:.3f}, n = {test['n']}"
            if metric == "success":
                detail += (
                    f"; McNemar exact p = {mcnemar['p_value']:.3f} (b = {mcnemar['b']}, c = {mcnemar['c']})"
                )
            met = bool(test["mean_diff"] > 0 and test["p_value"] < 0.05)
            if test["n"] < MIN_PAIRS:
                met, detail = None, f"n = {test['n']} < {MIN_PAIRS} pairs: not tested; " + detail
            targets.append(
                {
                    "target": f"{reference} ahead of vlfm in {metric}, paired bootstrap p < 0.05 (r=1.0)",
                    "met": met,
                    "detail": detail,
                }
            )
    for lo, hi in (("igm-only", "igm+explored"), ("igm-only", "igm+vlm"), ("igm+vlm", "igv-rrt")):
        for metric in ("sr", "spl"):
            a, b = mean(lo, metric), mean(hi, metric)
            if a is None or b is None:
                continue
            targets.append(
                {
                    "target": f"Table II order: {lo} < {hi} in {metric.upper()} (r=1.0)",
                    "met": bool(a < b),
                    "detail": f"{lo} {a:.3f} vs {hi} {b:.3f}",
                }
            )
    zero = summary["levels"].get("0")
    if zero is not None:
        z = zero["methods"]
        igm = [n for n in TABLE2 if n in z]
        others = [n for n in z if n not in TABLE2 and n != "oracle"]
        if igm and others:
            worst_igm = min(igm, key=lambda n: z[n]["sr"]["mean"])
            best_other = max(others, key=lambda n: z[n]["sr"]["mean"])
            targets.append(
                {
                    "target": "relocation 0: every IGM-based method beats every non-prior baseline in SR",
                    "met": bool(z[worst_igm]["sr"]["mean"] > z[best_other]["sr"]["mean"]),
                    "detail": f"worst IGM-based {worst_igm} {z[worst_igm]['sr']['mean']:.3f}; "
                    f"best baseline {best_other} {z[best_other]['sr']['mean']:.3f}",
                }
            )
    return targets


# ---------------------------------------------------------------------------------------------------
# Markdown and plots
# ---------------------------------------------------------------------------------------------------
SMALL = f"n < {MIN_PAIRS}"


def _ci(entry: dict[str, float], scale: float = 100.0) -> str:
    """``mean [lo, hi]``; a mean over fewer than MIN_PAIRS episodes gets the flag instead of an interval."""
    if entry["n"] == 0 or math.isnan(entry["mean"]):
        return "-"
    if entry["n"] < MIN_PAIRS:
        return f"{scale * entry['mean']:.1f} ({SMALL})"
    return f"{scale * entry['mean']:.1f} [{scale * entry['lo']:.1f}, {scale * entry['hi']:.1f}]"


def _paired_cells(test: dict[str, Any]) -> str:
    """``diff [lo, hi] | p`` in points; flagged, without interval or p, on fewer than MIN_PAIRS pairs."""
    if test["n"] == 0:
        return "- | -"
    if test["n"] < MIN_PAIRS:
        return f"{100 * test['mean_diff']:+.1f} ({SMALL}) | -"
    return (
        f"{100 * test['mean_diff']:+.1f} [{100 * test['lo']:+.1f}, {100 * test['hi']:+.1f}] | "
        f"{test['p_value']:.3f}"
    )


def _mcnemar_cell(test: dict[str, Any]) -> str:
    if test["n"] == 0:
        return "-"
    return f"{test['b']} / {test['c']}, {test['p_value']:.3f}"


def render_markdown(summary: dict[str, Any], config: dict[str, Any] | None) -> str:
    ref = summary["reference"]
    boot = summary["bootstrap"]
    lines = ["# Benchmark report", ""]
    if config is not None:
        c = config.get("config", {})
        lines += [
            f"Houses: `{c.get('houses')}`; episodes: {config.get('episodes')}; relocation levels "
            f"{c.get('relocation')}; step budget {c.get('max_steps')}; prior tour "
            f"{c.get('prior_tour_steps')} steps (seed {c.get('prior_seed')}); "
            f"episode seed {c.get('episode_seed')}.",
            "",
        ]
    lines += [
        f"{summary['pairs']} pairs ({summary['errors']} errors, counted as failures). "
        f"SR, SPL and SoftSPL in %; [95% percentile bootstrap interval, {boot['resamples']} resamples, "
        f"seed {boot['seed']}]; ({SMALL}): fewer than {MIN_PAIRS} episodes, too few for a bootstrap "
        "interval (with all-equal values it has zero width), so none is shown. Planner "
        "latency: median over episodes of each episode's p50 / p90 decision time.",
        "",
    ]
    for level, entry in summary["levels"].items():
        lines += [f"## Relocation {level}", ""]
        lines += [
            "| Method | N | SR | SPL | SoftSPL | Path (m) | Steps | budget/stuck/wrong/err | "
            "Planner p50/p90 (ms) | ms/step |",
            "|---|---:|---|---|---:|---:|---:|---|---|---:|",
        ]
        for name, s in entry["methods"].items():
            fc = s["failure_causes"]
            lat = s["planner_latency_ms"]
            lines.append(
                f"| {name} | {s['n']} | {_ci(s['sr'])} | {_ci(s['spl'])} | {100 * s['soft_spl']:.1f} | "
                f"{s['path_length']:.1f} | {s['steps']:.0f} | "
                f"{fc['budget']}/{fc['stuck']}/{fc['wrong_stop']}/{fc['error']} | "
                f"{lat['p50']:.2f} / {lat['p90']:.2f} | {s['ms_per_step']:.1f} |"
            )
        if entry["paired"]:
            lines += [
                "",
                f"Paired against `{ref}` on the same episodes (difference = {ref} - method, in points; "
                "two-sided paired bootstrap p; McNemar: the discordant episodes b (only "
                f"{ref} succeeds) / c (only the method succeeds) and the exact two-sided p of b ~ "
                f"Binomial(b + c, 1/2), valid at any N; ({SMALL}): fewer than {MIN_PAIRS} pairs, no "
                "bootstrap interval or p):",
                "",
                "| Method | N | dSR [95% CI] | p | McNemar b / c, p | dSPL [95% CI] | p |",
                "|---|---:|---|---:|---|---|---:|",
            ]
            for name, tests in entry["paired"].items():
                lines.append(
                    f"| {name} | {tests['success']['n']} | {_paired_cells(tests['success'])} | "
                    f"{_mcnemar_cell(tests['mcnemar'])} | {_paired_cells(tests['spl'])} |"
                )
            lines += _spl_sources_table(ref, entry["spl_sources"])
        lines.append("")
    lines += ["## Targets of the benchmark issue", "", "| Target | Met | Numbers |", "|---|---|---|"]
    for t in summary["targets"]:
        met = "n/a" if t["met"] is None else ("yes" if t["met"] else "**no**")
        lines.append(f"| {t['target']} | {met} | {t['detail']} |")
    lines += ["", "## Where the time goes", ""]
    totals: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    counts: Counter = Counter()
    for entry in summary["levels"].values():
        for name, s in entry["methods"].items():
            counts[name] += s["n"]
            totals[name]["total"] += s["pair_seconds"]
            for k, v in s["stage_seconds"].items():
                totals[name][k] += v
    # The optional stages get a column when any method's records timed them ("-" for those that did not).
    stages = STAGES + tuple(s for s in OPTIONAL_STAGES if any(s in t for t in totals.values()))
    lines += ["| Method | pairs | total s | setup | " + " | ".join(stages) + " | env |"]
    lines += ["|---|---:|---:|---:|" + "---:|" * len(stages) + "---:|"]
    for name, t in totals.items():
        cells = [f"{t[k]:.0f}" if k in t else "-" for k in stages]
        lines.append(
            f"| {name} | {counts[name]} | {t['total']:.0f} | {t['setup']:.0f} | "
            + " | ".join(cells)
            + f" | {t['env']:.0f} |"
        )
    lines += [
        "",
        "Seconds of worker time summed over pairs (env = rendering and stepping the simulator; "
        "setup = world, IGM, prompts and policy construction). "
        "Plots: `plots/sr_spl.png`, `plots/success_vs_distance.png`"
        + (", `plots/relocation_trend.png`." if len(summary["levels"]) > 1 else "."),
        "",
    ]
    if "prior_builds" in summary:
        pb = summary["prior_builds"]
        lines += [f"Prior scene graphs: {pb['houses']} houses built in {pb['seconds']:.0f} s of worker time."]
        lines.append("")
    if "sequence" in summary:
        lines += sequence_markdown(summary["sequence"], config)
    return "\n".join(lines)


def sequence_markdown(seq: dict[str, Any], config: dict[str, Any] | None = None) -> list[str]:
    """The multi-day section of report.md (``summarise_sequences``)."""
    static, updated = seq["static"], seq["updated"]
    start = ((config or {}).get("config") or {}).get("sequence_start", "seeded")
    lines = [
        "## Multi-day sequences",
        "",
        f"Each sequence: K searches in one house, objects moved between consecutive searches (the changes "
        f"accumulate); searches start at their {start} start. `{static}` keeps the prior of time T; "
        f"`{updated}` searches with the graph updated by its own earlier searches of the sequence. SR and "
        f"SPL in % [95% bootstrap interval] at each index; ({SMALL}): no interval.",
        "",
    ]
    for level, entry in seq["levels"].items():
        indices = [str(i) for i in entry["indices"]]
        lines += [f"### Relocation {level}: {entry['sequences']} sequences", ""]
        for metric in ("sr", "spl"):
            lines += [
                f"| {metric.upper()} | " + " | ".join(f"index {i}" for i in indices) + " |",
                "|---|" + "---|" * len(indices),
            ]
            for name, by_index in entry["methods"].items():
                row = [_ci(by_index[i][metric]) if i in by_index else "-" for i in indices]
                lines.append(f"| {name} | " + " | ".join(row) + " |")
            lines.append("")
        if entry["updates"]:
            lines += [f"Graph updates: {entry['updates']}, {entry['update_seconds']:.1f} s in all.", ""]
        if entry["update_errors"]:
            lines += [
                f"**{entry['update_errors']} graph updates failed** (see `update.error` in the records).",
                "",
            ]
        if not entry["paired"]:
            lines += [f"No paired comparison: the run lacks `{static}` or `{updated}`.", ""]
            continue
        lines += [
            f"Paired on the same searches: difference = {updated} - {static} in points (positive: the "
            f"updated prior helps); two-sided paired bootstrap p; McNemar b (only {updated} succeeds) / "
            f"c (only {static} succeeds) and its exact p; pooled: indices >= "
            f"{entry['pooled']['from_index']}, with the bootstrap that resamples whole sequences "
            "(cluster) next to the one over searches.",
            "",
            "| Index | N | dSR [95% CI] | p | McNemar b / c, p | dSPL [95% CI] | p |",
            "|---|---:|---|---:|---|---|---:|",
        ]
        rows = [(i, entry["paired"][i]) for i in indices if i in entry["paired"]]
        rows.append((f">= {entry['pooled']['from_index']}", entry["pooled"]))
        for label, t in rows:
            lines.append(
                f"| {label} | {t['success']['n']} | {_paired_cells(t['success'])} | "
                f"{_mcnemar_cell(t['mcnemar'])} | {_paired_cells(t['spl'])} |"
            )
        pooled = entry["pooled"]
        lines.append(
            f"| >= {pooled['from_index']} (cluster) | {pooled['cluster_success']['n']} | "
            f"{_paired_cells(pooled['cluster_success'])} | - | {_paired_cells(pooled['cluster_spl'])} |"
        )
        lines.append("")
    lines += ["| Target | Met | Numbers |", "|---|---|---|"]
    for t in seq["targets"]:
        met = "n/a" if t["met"] is None else ("yes" if t["met"] else "**no**")
        lines.append(f"| {t['target']} | {met} | {t['detail']} |")
    lines += ["", "Plot: `sr_spl_vs_index.png`.", ""]
    return lines


def _spl_sources_table(ref: str, sources: dict[str, dict[str, Any]]) -> list[str]:
    lines = [
        "",
        f"Where each dSPL comes from (points; the three terms add up to dSPL): episodes only {ref} solves, "
        f"episodes only the other method solves, and the SPL difference on episodes both solve; "
        "SPL|both is each side's mean SPL on those episodes (path quality given success).",
        "",
        f"| Method | both / {ref} only / other only / neither | {ref} only | other only | both | "
        f"SPL\\|both {ref} vs other |",
        "|---|---|---:|---:|---:|---|",
    ]
    for name, s in sources.items():
        c, t = s["solved"], s["terms"]
        lines.append(
            f"| {name} | {c['both']} / {c['ref_only']} / {c['other_only']} / {c['neither']} | "
            f"{100 * t['ref_only']:+.1f} | {100 * t['other_only']:+.1f} | {100 * t['both']:+.1f} | "
            f"{100 * s['efficiency_ref']:.1f} vs {100 * s['efficiency_other']:.1f} |"
        )
    return lines


def plot_summary(summary: dict[str, Any], folder: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    levels = list(summary["levels"])
    fig, axes = plt.subplots(2, len(levels), figsize=(5.5 * len(levels), 7), squeeze=False)
    for j, level in enumerate(levels):
        methods = summary["levels"][level]["methods"]
        names = list(methods)
        x = np.arange(len(names))
        for i, metric in enumerate(("sr", "spl")):
            ax = axes[i, j]
            means = np.array([100 * methods[n][metric]["mean"] for n in names])
            lo = np.array([100 * error_bar_end(methods[n][metric], "lo") for n in names])
            hi = np.array([100 * error_bar_end(methods[n][metric], "hi") for n in names])
            colors = ["tab:red" if n == summary["reference"] else "tab:blue" for n in names]
            ax.bar(x, means, color=colors, yerr=[means - lo, hi - means], capsize=3)
            ax.set_xticks(x, names, rotation=45, ha="right", fontsize=8)
            ax.set_ylabel(f"{metric.upper()} (%)")
            ax.set_ylim(0, 100)
            ax.set_title(f"relocation {level}: {metric.upper()} (95% CI; none for {SMALL})")
    fig.tight_layout()
    bars = folder / "sr_spl.png"
    fig.savefig(bars, dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(levels), figsize=(5.5 * len(levels), 4), squeeze=False)
    for j, level in enumerate(levels):
        ax = axes[0, j]
        for name, bins in summary["levels"][level]["distance_bins"].items():
            centres = [0.5 * (b["lo"] + min(b["hi"], b["lo"] + 3.0)) for b in bins]
            ax.plot(
                centres,
                [100 * b["sr"] for b in bins],
                marker="o",
                label=name,
                linewidth=2.5 if name == summary["reference"] else 1.2,
            )
        edges = [b["lo"] for b in next(iter(summary["levels"][level]["distance_bins"].values()))]
        ax.set_xticks([e + 1.5 for e in edges], [f"{e:g}-{e + 3:g}" if e < 9 else ">9" for e in edges])
        ax.set_xlabel("geodesic distance start -> goal (m)")
        ax.set_ylabel("SR (%)")
        ax.set_ylim(-2, 102)
        ax.set_title(f"relocation {level}: success vs distance")
        ax.legend(fontsize=7)
    fig.tight_layout()
    curve = folder / "success_vs_distance.png"
    fig.savefig(curve, dpi=120)
    plt.close(fig)
    plots = [bars, curve]
    if len(levels) > 1:
        plots.append(_plot_relocation_trend(summary, folder / "relocation_trend.png", plt))
    return plots


def _plot_relocation_trend(summary: dict[str, Any], path: Path, plt) -> Path:
    """SR and SPL of every method against how much of the house changed (0: the prior is exact)."""
    from igv.viz.sequence_figure import plot_percent_with_ci

    levels = sorted(summary["levels"], key=float)
    names = _method_order({n for lv in summary["levels"].values() for n in lv["methods"]})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    x = np.array([float(level) for level in levels])
    for ax, metric in zip(axes, ("sr", "spl"), strict=True):
        for k, name in enumerate(names):
            stats = [summary["levels"][level]["methods"].get(name) for level in levels]
            shift = 0.01 * (k - 0.5 * (len(names) - 1))  # side by side, so the intervals stay readable
            thick = name == summary["reference"]
            plot_percent_with_ci(ax, x + shift, stats, metric, label=name, thick=thick)
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.set_xlabel("relocation level (share of target instances moved since the prior)")
        ax.set_ylabel(f"{metric.upper()} (%)")
        ax.set_ylim(0, 102)
        ax.set_title(f"{metric.upper()} vs relocation (95% CI; none for {SMALL})")
    axes[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _strict_json(value: Any) -> Any:
    """NaN/inf (a method without runs in a bin, an empty bin) -> null, so summary.json is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict_json(v) for v in value]
    return value


def write_report(
    out: str | Path, reference: str = REFERENCE_METHOD, resamples: int = 10000, seed: int = 0
) -> list[Path]:
    """Writes DIR/summary.json, DIR/report.md and DIR/plots/*.png; returns their paths."""
    out = Path(out)
    if not (out / RESULTS_FILE).exists():
        raise FileNotFoundError(f"{out / RESULTS_FILE} does not exist (run igv bench --out {out} first)")
    summary = summarise(load_results(out), reference, resamples, seed)
    builds = out / "priors" / "builds.jsonl"
    if builds.exists():
        rows = [json.loads(line) for line in builds.read_text(encoding="utf-8").splitlines() if line.strip()]
        summary["prior_builds"] = {"houses": len(rows), "seconds": round(sum(r["seconds"] for r in rows), 1)}
    cfg_path = out / CONFIG_FILE
    config = json.loads(cfg_path.read_text(encoding="utf-8")) if cfg_path.exists() else None
    plots = plot_summary(summary, out / "plots")
    if "sequence" in summary:
        from igv.viz.sequence_figure import plot_sequence_index

        plots.append(plot_sequence_index(summary["sequence"], out / "sr_spl_vs_index.png"))
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(_strict_json(summary), indent=2, allow_nan=False), encoding="utf-8")
    report_path = out / "report.md"
    report_path.write_text(render_markdown(summary, config), encoding="utf-8")
    return [report_path, summary_path, *plots]
