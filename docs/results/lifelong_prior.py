"""What the updated prior knew (issue 16): for every search at index >= 2 of an ``igv bench --sequence``
run, the share of the target category's belief that lies within 1 m of a true target position, in the
prior of time T (``graphs/<sequence>/0.json``) and in the updated prior the search used
(``graphs/<sequence>/<i-1>.json``), beside the static and updated methods' outcomes.

    .venv/bin/python docs/results/lifelong_prior.py RUN_DIR HOUSES.jsonl.gz OUT.json

RUN_DIR is the benchmark folder (its graphs/ folder is not committed: 35 MB for 40 sequences); OUT.json
is what ``render.py`` turns into the results.md table.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

NEAR = 1.0  # metres (2D) from an anchor's centroid to a true target position: the success radius
KNOWS = 0.5  # a prior "knows" where the target is when at least this share of its belief lies NEAR it
STATIC, UPDATED = "igv-rrt", "igv-rrt-updated"


def belief_near(graph: dict, category: str, truths: list[tuple[float, float]]) -> float:
    """Share of the category's anchor belief within NEAR of a true position (0 without such anchors)."""
    anchors = [a for a in graph["anchors"] if a["category"] == category]
    total = sum(a.get("belief", 1.0) for a in anchors)
    near = sum(
        a.get("belief", 1.0)
        for a in anchors
        if min(np.hypot(a["centroid"][0] - x, a["centroid"][1] - y) for x, y in truths) <= NEAR
    )
    return near / total if total > 0 else 0.0


def searches(run: Path, houses: str) -> list[dict]:
    from igv.sim.procthor import load_procthor

    episodes = json.loads((run / "episodes.json").read_text(encoding="utf-8"))["episodes"]
    records = {}
    for line in (run / "results.jsonl").read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        if r.get("status") == "ok":
            records[(r["episode_id"], r["method"])] = r
    worlds: dict = {}
    rows = []
    for e in episodes:
        index, folder = e["info"]["sequence_index"], run / "graphs" / e["info"]["sequence_id"]
        static, updated = records.get((e["episode_id"], STATIC)), records.get((e["episode_id"], UPDATED))
        if index < 2 or static is None or updated is None:
            continue
        world = worlds.setdefault(e["house"], load_procthor(houses, house_id=e["house"]))
        moved = {m["instance_id"]: m["to_box"] for m in e["relocations"]}
        truths = [tuple(moved.get(i, world.instance(i).boxes[0])[:2]) for i in e["info"]["target_instances"]]
        prior_T = json.loads((folder / "0.json").read_text(encoding="utf-8"))
        prior_i = json.loads((folder / f"{index - 1}.json").read_text(encoding="utf-8"))
        rows.append(
            {
                "episode": e["episode_id"],
                "index": index,
                "near_T": belief_near(prior_T, e["object_category"], truths),
                "near_updated": belief_near(prior_i, e["object_category"], truths),
                "anchors_T": len(prior_T["anchors"]),
                "anchors_updated": len(prior_i["anchors"]),
                "static": {"success": bool(static["success"]), "spl": float(static["spl"])},
                "updated": {"success": bool(updated["success"]), "spl": float(updated["spl"])},
            }
        )
    return rows


def cases(rows: list[dict]) -> dict[str, dict]:
    def outcome(sel: list[dict]) -> dict:
        return {
            "n": len(sel),
            **{
                f"{m}_{k}": float(np.mean([r[m][k] for r in sel])) if sel else float("nan")
                for m in ("static", "updated")
                for k in ("success", "spl")
            },
        }

    knows_T = [r["near_T"] >= KNOWS for r in rows]
    knows_u = [r["near_updated"] >= KNOWS for r in rows]
    pick = lambda a, b: [r for r, t, u in zip(rows, knows_T, knows_u, strict=True) if t == a and u == b]  # noqa: E731
    return {
        "all": outcome(rows),
        "only the updated prior knows": outcome(pick(False, True)),
        "both know": outcome(pick(True, True)),
        "only the prior of T knows": outcome(pick(True, False)),
        "neither knows": outcome(pick(False, False)),
    }


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    run, houses, out = Path(argv[0]), argv[1], Path(argv[2])
    rows = searches(run, houses)
    summary = {
        "near_m": NEAR,
        "knows": KNOWS,
        "searches": len(rows),
        "mean_near_T": float(np.mean([r["near_T"] for r in rows])),
        "mean_near_updated": float(np.mean([r["near_updated"] for r in rows])),
        "mean_anchors_T": float(np.mean([r["anchors_T"] for r in rows])),
        "mean_anchors_updated": float(np.mean([r["anchors_updated"] for r in rows])),
        "cases": cases(rows),
    }
    out.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {out} ({len(rows)} searches)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
