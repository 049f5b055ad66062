"""Per-step mapping cost against house size: what a frame costs the maps in houses of 3 rooms and of 4-10.

Issue 17 asks for a map cost independent of house size. ``bench_agent.py`` compares two houses (26 and
168 m2 of navigable floor), each on its own episode, and a house's frames differ from another's in more
than the house's size: bigger rooms mean longer rays and more voxels seen per frame, and the occupancy
insert, exact ray casting, pays per voxel step. This benchmark separates the two over many houses:

* one seeded IGV-RRT episode (``bench_agent.run``, up to ``--steps`` steps) in each bundled house (3 rooms)
  and in ``--large`` houses drawn (seeded) from houses_large_dev (4-10 rooms);
* every episode's frames replayed through a fresh ``MapState`` (``bench_agent.replay_tracks``: all houses
  in the order A B ... B A, each frame's thread CPU the mean of its two replays), with each frame's ray
  work (voxel steps of its rays, ``OccupancyInsertStats.ray_voxels``);
* per house: floor and navigable area, rooms, the mapping CPU per step and the ray work per frame;
* ``raw_ratio``: the median frame of the 4-10-room houses over that of the 3-room houses;
* ``matched``: the same at equal ray work: the 3-room houses' cost curve (their median cost against their
  median voxel steps in bins at the quantiles of all frames, interpolated), and the median over the
  4-10-room frames within its range of each frame's cost over the curve at its voxel steps. A map whose
  cost grows with the house gives a ratio above 1 at equal work; one whose cost follows the frame gives 1;
* ``rank_correlation``: Spearman's rho of the houses' median mapping CPU with their navigable area and
  with their median ray work.

docs/figures/map_cost_houses.py draws the figure from the JSON.

    .venv/bin/python benchmarks/bench_map_houses.py --json benchmarks/results/bench_map_houses.json
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.stats
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_agent  # noqa: E402
from _emit import command_line, emit, machine, readme_row, spread  # noqa: E402
from igv.config import RunConfig  # noqa: E402
from igv.sim.geometry import polygon_area  # noqa: E402
from igv.sim.procthor import bundled_houses_path, count_houses, load_procthor  # noqa: E402

# The episode's target in each house: the first of these it holds.
TARGETS = ("Book", "HousePlant", "Laptop", "Vase", "Bowl", "Apple")
BINS = 10


def house_specs(large: int, seed: int) -> list[tuple[str, str | None, int]]:
    """(group, houses file, index) of every bundled house and of ``large`` houses of houses_large_dev,
    drawn without replacement with ``seed`` (none when the file is absent)."""
    specs = [("3 rooms", None, i) for i in range(count_houses(bundled_houses_path()))]  # None: bundled
    if large > 0 and bench_agent.LARGE_HOUSES.exists():
        n = count_houses(bench_agent.LARGE_HOUSES)
        if large > n:
            raise SystemExit(f"--large {large}: {bench_agent.LARGE_HOUSES} holds {n} houses")
        drawn = sorted(np.random.default_rng(seed).choice(n, size=large, replace=False).tolist())
        specs += [("4-10 rooms", str(bench_agent.LARGE_HOUSES), i) for i in drawn]
    return specs


def target_in(world) -> str:
    present = {c.lower() for c in world.present_categories()}
    for target in TARGETS:
        if target.lower() in present:
            return target
    raise RuntimeError(f"house {world.name!r} holds none of {TARGETS}")


def house_facts(world) -> dict:
    res = world.grid.resolution
    return {
        "house": world.name,
        "rooms": len(world.rooms),
        "floor_m2": round(sum(polygon_area(r.polygon) for r in world.rooms), 1),
        "navigable_m2": round(float(world.navigable.sum()) * res * res, 1),
    }


def spearman(x, y) -> float:
    """Spearman's rank correlation (ties share their mean rank)."""
    return float(scipy.stats.spearmanr(x, y).statistic)


def matched_ratio(small_cost, small_work, large_cost, large_work, bins: int = BINS) -> dict:
    """The large group's cost over what the small group pays for the same work. The small group's cost
    curve: its median cost against its median work in each bin (bins at the quantiles of both groups'
    work), linearly interpolated; each large frame within the curve's range of work is divided by the
    curve at its work, and the median of those ratios is the figure. Returns it with the bins (each
    group's frame count and medians of work and cost; None where a group has no frame)."""
    small_cost, small_work = np.asarray(small_cost, float), np.asarray(small_work, float)
    large_cost, large_work = np.asarray(large_cost, float), np.asarray(large_work, float)
    edges = np.unique(np.quantile(np.concatenate([small_work, large_work]), np.linspace(0, 1, bins + 1)))
    if len(edges) < 2:
        raise ValueError("matched_ratio needs frames of more than one work value")

    def bin_of(work: np.ndarray) -> np.ndarray:  # bin k holds edges[k] <= work < edges[k+1] (last: <=)
        return np.clip(np.searchsorted(edges, work, side="right") - 1, 0, len(edges) - 2)

    def medians(cost: np.ndarray, work: np.ndarray) -> dict:
        if len(cost) == 0:
            return {"frames": 0, "work": None, "cost": None}
        return {"frames": int(len(cost)), "work": float(np.median(work)), "cost": float(np.median(cost))}

    in_small, in_large = bin_of(small_work), bin_of(large_work)
    rows = []
    for k in range(len(edges) - 1):
        rows.append(
            {
                "work": [float(edges[k]), float(edges[k + 1])],
                "small": medians(small_cost[in_small == k], small_work[in_small == k]),
                "large": medians(large_cost[in_large == k], large_work[in_large == k]),
            }
        )
    curve = [(r["small"]["work"], r["small"]["cost"]) for r in rows if r["small"]["frames"]]
    curve_work, curve_cost = np.array([w for w, _ in curve]), np.array([c for _, c in curve])
    inside = (large_work >= curve_work[0]) & (large_work <= curve_work[-1])
    if not inside.any():
        raise ValueError("matched_ratio: no large frame lies within the small group's range of work")
    ratios = large_cost[inside] / np.interp(large_work[inside], curve_work, curve_cost)
    return {
        "ratio": round(float(np.median(ratios)), 3),
        "large_frames_compared": int(inside.sum()),
        "large_cost_median": float(np.median(large_cost[inside])),
        "bins": rows,
    }


def summarise(houses: list[dict]) -> dict:
    """The group ratios and rank correlations over the houses' rows (each with ``_cpu`` and ``_work``
    per frame)."""
    groups = {}
    for name in ("3 rooms", "4-10 rooms"):
        rows = [h for h in houses if h["group"] == name]
        groups[name] = (
            np.concatenate([h["_cpu"] for h in rows]) if rows else np.zeros(0),
            np.concatenate([h["_work"] for h in rows]) if rows else np.zeros(0),
        )
    (small_cpu, small_work), (large_cpu, large_work) = groups["3 rooms"], groups["4-10 rooms"]
    medians = [float(np.median(h["_cpu"])) for h in houses]
    out = {
        "frames": {"3 rooms": int(len(small_cpu)), "4-10 rooms": int(len(large_cpu))},
        "rank_correlation": {
            "navigable_m2": round(spearman([h["navigable_m2"] for h in houses], medians), 3),
            "ray_voxels": round(spearman([np.median(h["_work"]) for h in houses], medians), 3),
        },
    }
    if len(small_cpu) and len(large_cpu):
        out["raw_ratio"] = round(float(np.median(large_cpu) / np.median(small_cpu)), 3)
        out["ray_voxels_ratio"] = round(float(np.median(large_work) / np.median(small_work)), 3)
        out["matched"] = matched_ratio(small_cpu, small_work, large_cpu, large_work)
    return out


def readme_rows(summary: dict, houses: list[dict]) -> list[dict]:
    """Two rows: the 4-10-room houses' median step over the 3-room houses' (each house on its own episode),
    and the same at equal ray work (:func:`matched_ratio`), both against issue 17's scaling target."""
    if "matched" not in summary:
        return []

    def group(name: str) -> tuple[int, str, np.ndarray]:
        rows = [h for h in houses if h["group"] == name]
        areas = [h["navigable_m2"] for h in rows]
        return len(rows), f"{min(areas):.0f}-{max(areas):.0f} m2", np.concatenate([h["_cpu"] for h in rows])

    n_small, small_area, _ = group("3 rooms")
    n_large, large_area, large = group("4-10 rooms")
    matched, raw = summary["matched"], summary["raw_ratio"]
    target = f"<= {bench_agent.TARGET_SCALING:g}x (house size alone)"
    return [
        readme_row(
            f"mapping per step in {n_large} houses of 4-10 rooms ({large_area} navigable), each its own "
            "episode",
            float(np.median(large)),
            "ms",
            low=float(np.percentile(large, 10)),
            high=float(np.percentile(large, 90)),
            cpu=float(np.median(large)),
            reference=f"the median step of {n_small} houses of 3 rooms ({small_area}), each its own episode",
            ratio=raw,
            target=f"<= {bench_agent.TARGET_SCALING:g}x the 3-room houses",
            met=raw <= bench_agent.TARGET_SCALING,
        ),
        readme_row(
            "the same at equal ray work: each of their frames over the 3-room houses' cost at its voxel "
            f"steps ({matched['large_frames_compared']:,} frames; overall their frames ask "
            f"{summary['ray_voxels_ratio']:.2f}x the voxel steps)",
            matched["large_cost_median"],
            "ms",
            cpu=matched["large_cost_median"],
            reference="what the 3-room houses' frames of the same voxel steps cost",
            ratio=matched["ratio"],
            target=target,
            met=matched["ratio"] <= bench_agent.TARGET_SCALING,
        ),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--steps", type=int, default=200, help="most steps of each episode")
    parser.add_argument("--large", type=int, default=10, help="houses drawn from houses_large_dev")
    parser.add_argument("--seed", type=int, default=0, help="the draw of the large houses and the episodes")
    args = parser.parse_args()
    if args.steps < 1 or args.large < 0:
        parser.error("--steps must be >= 1 and --large >= 0")
    specs = house_specs(args.large, args.seed)
    houses, tracks = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for group, path, index in tqdm(specs, desc="episodes", unit="house"):
            world = load_procthor(path, index=index)
            target = target_in(world)
            r = bench_agent.run(path, index, target, args.seed, args.steps, Path(tmp))
            houses.append({"group": group, **house_facts(world), "episode": r["episode"], "grid": r["grid"]})
            houses[-1]["_work"] = np.asarray(r["_ray_voxels"], float)
            tracks.append((r["_setup"], r["_frames"], r["_v_obs"], r["_frames"][0][2]))
        print("replaying every episode's frames twice (A B ... B A)", flush=True)
        timed = bench_agent.replay_tracks(tracks, RunConfig())
    for house, cpu in zip(houses, timed, strict=True):
        house["_cpu"] = np.asarray(cpu, float)
        house["steps"] = len(cpu)
        house["mapping_cpu_ms"] = spread(cpu)
        house["ray_voxels_per_frame"] = spread(house["_work"].tolist())
        # per frame, for the figure
        house["frames"] = {
            "cpu_ms": np.round(cpu, 4).tolist(),
            "ray_voxels": house["_work"].astype(int).tolist(),
        }
    summary = summarise(houses)
    print(
        f"{'house':28s} {'group':10s} {'rooms':>5s} {'nav m2':>7s} {'steps':>5s} {'map ms':>7s} "
        f"{'ray vox':>8s}"
    )
    for h in houses:
        print(
            f"{h['house']:28s} {h['group']:10s} {h['rooms']:5d} {h['navigable_m2']:7.1f} {h['steps']:5d} "
            f"{h['mapping_cpu_ms']['median']:7.3f} {h['ray_voxels_per_frame']['median']:8.0f}"
        )
    if "matched" in summary:
        rho = summary["rank_correlation"]
        print(
            f"4-10 rooms over 3 rooms: {summary['raw_ratio']:.2f}x raw, {summary['matched']['ratio']:.2f}x "
            f"at equal ray work ({summary['ray_voxels_ratio']:.2f}x the voxel steps); rank correlation of a "
            f"house's mapping cost with its navigable area {rho['navigable_m2']:.2f}, with its ray work "
            f"{rho['ray_voxels']:.2f}"
        )
    result = {
        "houses": [{k: v for k, v in h.items() if not k.startswith("_")} for h in houses],
        "summary": summary,
        "machine": machine(),
        "command": command_line(sys.argv),
        "readme": readme_rows(summary, houses),
    }
    emit(result, args.json, quiet=True)


if __name__ == "__main__":
    main()
