"""Speed of the IGM for one target from a 200-anchor scene graph (goal: <= 50 ms with cached embeddings).

A synthetic graph (seeded): 200 anchors of ProcTHOR categories in four rooms of a 16 m x 16 m house,
small objects standing on furniture (so half the anchors carry a "<support> in a <room>" context), on
the shared 0.05 m grid (320 x 320 cells). Timed: ``build_igm`` = eq. 2 scores (embedding look-ups),
phi, Sigma_k and the native rasterisation into ``InfoGainMap``.

Reference measured in the same run: the first call on a fresh embedder (every category, context and
the target go through MiniLM). Reported: the cached median, the first call, and their ratio; also the
share of the cached time spent in the native rasterisation (``set_anchors`` alone).

    python benchmarks/bench_prior.py --json benchmarks/results/bench_prior.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from igv import native_core
from igv.knowledge.categories import PROCTHOR_FURNITURE_TYPES, PROCTHOR_OBJECT_TYPES, PROCTHOR_ROOM_TYPES
from igv.knowledge.embeddings import MiniLMEmbedder
from igv.scene_graph.graph import Anchor, Room, build_scene_graph
from igv.scene_graph.igm import IgmParams, build_igm, prior_components

GOAL_MS = 50.0


def synthetic_graph(num_anchors: int = 200, seed: int = 0, size: float = 16.0):
    """Half furniture on the floor, half small objects on top of a random furniture anchor."""
    rng = np.random.default_rng(seed)
    half = size / 2
    rooms = [
        Room(i, PROCTHOR_ROOM_TYPES[i], [(x, y), (x + half, y), (x + half, y + half), (x, y + half)])
        for i, (x, y) in enumerate([(0, 0), (half, 0), (0, half), (half, half)])
    ]
    anchors: list[Anchor] = []
    furniture = num_anchors // 2
    for k in range(furniture):
        c = rng.uniform(0.5, size - 0.5, 2)
        ext = rng.uniform(0.4, 2.0, 2)
        height = rng.uniform(0.4, 1.0)
        lo, hi = np.r_[c - ext / 2, 0.0], np.r_[c + ext / 2, height]
        anchors.append(
            Anchor(
                k,
                str(rng.choice(PROCTHOR_FURNITURE_TYPES)),
                float(rng.uniform(0.5, 1.0)),
                0.5 * (lo + hi),
                lo,
                hi,
            )
        )
    for k in range(furniture, num_anchors):
        base = anchors[int(rng.integers(furniture))]
        c = rng.uniform(base.box_min[:2] + 0.05, np.maximum(base.box_max[:2] - 0.05, base.box_min[:2] + 0.06))
        lo = np.r_[c - 0.05, base.box_max[2]]
        hi = np.r_[c + 0.05, base.box_max[2] + rng.uniform(0.05, 0.3)]
        anchors.append(
            Anchor(
                k,
                str(rng.choice(PROCTHOR_OBJECT_TYPES)),
                float(rng.uniform(0.3, 1.0)),
                0.5 * (lo + hi),
                lo,
                hi,
            )
        )
    return build_scene_graph(anchors, rooms)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--anchors", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--target", default="Vase")
    args = parser.parse_args()

    graph = synthetic_graph(args.anchors)
    grid = native_core().mapping.Grid2D.covering(-0.5, -0.5, 17.0, 17.0, 0.05)
    embedder = MiniLMEmbedder()  # model load is not part of either timing

    t0 = time.perf_counter()
    build_igm(graph, args.target, grid, embedder)
    first_ms = 1e3 * (time.perf_counter() - t0)

    cached = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        build_igm(graph, args.target, grid, embedder)
        cached.append(1e3 * (time.perf_counter() - t0))

    comps = prior_components(graph, args.target, embedder, IgmParams())
    igm = native_core().mapping.InfoGainMap(grid)
    raster = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        igm.set_anchors(comps.mu, comps.sigma, comps.phi)
        raster.append(1e3 * (time.perf_counter() - t0))

    median = statistics.median(cached)
    result = {
        "anchors": len(graph.anchors),
        "grid_cells": grid.height * grid.width,
        "target": args.target,
        "cached_median_ms": round(median, 3),
        "cached_p90_ms": round(float(np.percentile(cached, 90)), 3),
        "first_call_ms": round(first_ms, 3),
        "speedup_cached_vs_first": round(first_ms / median, 1),
        "rasterisation_median_ms": round(statistics.median(raster), 3),
        "goal_ms": GOAL_MS,
        "meets_goal": median <= GOAL_MS,
    }
    print(json.dumps(result, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
