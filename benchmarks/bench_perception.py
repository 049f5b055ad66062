"""Speed of the simulator's default VLM scorer (CaptionEmbeddingScorer) per frame, on the CPU.

Goal (issue 5): <= 5 ms per frame amortised with caching, so a 500-step episode's scoring stays within
seconds. Frames come from seeded random walks through ProcTHOR houses (rendering is done beforehand and
not timed). Two timings over the same frames and the same 4-prompt set:

* cached: ``CaptionEmbeddingScorer.scores`` as the simulator calls it (caption + cached embeddings), once
  as an episode meets the frames (amortised: includes the model forward of every new caption) and once
  more with every caption cached (the scorer's own cost per frame);
* reference: the same caption views, but their embeddings computed by the model every frame (what the
  scorer would cost without the string cache), i.e. ``views`` + a MiniLM forward + the dot products,
  over the first ``--reference-frames`` frames of each walk.

The amortised figure is hit cost + miss rate x model forward, so on a machine whose cores are shared with
other jobs the forward (and the figure) grows; the JSON records the load average.

Usage: ``.venv/bin/python benchmarks/bench_perception.py --json OUT [--houses N --steps N]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from _emit import emit

REPO = Path(__file__).resolve().parents[1]


def houses_path() -> Path:
    """The dev houses of the shared data, else the sample bundled with the package."""
    shared = Path(os.environ.get("IGV_SHARED_DATA", REPO.parent / "shared" / "data"))
    candidate = shared / "procthor" / "houses_dev.jsonl.gz"
    if candidate.exists():
        return candidate
    from igv.sim.procthor import bundled_houses_path

    bundled = bundled_houses_path()
    if not bundled.exists():
        sys.exit(f"no ProcTHOR houses: neither {candidate} nor {bundled} exists")
    return bundled


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--houses", type=int, default=2)
    parser.add_argument("--steps", type=int, default=500, help="frames per house (one episode's worth)")
    parser.add_argument("--target", default="Vase")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--reference-frames", type=int, default=100, help="frames per house for the reference"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads for the text embedder")
    args = parser.parse_args()
    import torch

    from igv.knowledge.embeddings import MiniLMEmbedder
    from igv.knowledge.prompts import build_prompt_set, derive_offline_knowledge
    from igv.sim.perception.caption import CaptionEmbeddingScorer
    from igv.sim.perception.frame_sampler import random_walk_frames
    from igv.sim.procthor import load_procthor

    torch.set_num_threads(args.threads)
    path = houses_path()
    embedder = MiniLMEmbedder()
    prompt_set = build_prompt_set(
        args.target, derive_offline_knowledge(args.target, embedder), "offline:minilm"
    )
    prompts = list(prompt_set.prompts)
    cold_s = warm_s = reference_s = 0.0
    frames_total = reference_frames = 0
    computed_before = embedder.stats.computed
    for h in range(args.houses):
        world = load_procthor(path, index=h)
        frames = list(random_walk_frames(world, args.steps, seed=args.seed + h))
        scorer = CaptionEmbeddingScorer(world, embedder)
        scorer.prompt_embeddings(prompts)  # once per episode; the per-frame cost is what is measured
        t0 = time.perf_counter()
        cold = np.stack([scorer.scores(f, prompts) for f in frames])  # as an episode meets them
        cold_s += time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = np.stack([scorer.scores(f, prompts) for f in frames])  # every caption already cached
        warm_s += time.perf_counter() - t0
        np.testing.assert_array_equal(cold, warm)
        rows = scorer.prompt_embeddings(prompts)
        subset = frames[: args.reference_frames]
        t0 = time.perf_counter()
        reference = []
        for f in subset:
            vecs = np.asarray(embedder._embed_uncached(scorer.views(f)))  # the model forward the cache saves
            vecs /= np.linalg.norm(vecs, axis=1, keepdims=True)
            reference.append((rows @ vecs.T).max(axis=1))
        reference_s += time.perf_counter() - t0
        np.testing.assert_allclose(np.stack(reference), cold[: len(subset)], atol=1e-5)  # same numbers
        frames_total += len(frames)
        reference_frames += len(subset)
    cold_ms = 1000.0 * cold_s / frames_total
    warm_ms = 1000.0 * warm_s / frames_total
    reference_ms = 1000.0 * reference_s / reference_frames
    misses = embedder.stats.computed - computed_before
    result = {
        "benchmark": "caption_embedding_scorer_per_frame",
        "houses": str(path),
        "n_houses": args.houses,
        "frames": frames_total,
        "prompts": len(prompts),
        "torch_threads": args.threads,
        "caption_cache_misses": misses,
        "miss_rate": round(misses / frames_total, 4),
        "cached_ms_per_frame_amortised": round(cold_ms, 4),
        "cached_ms_per_frame_all_hits": round(warm_ms, 4),
        "uncached_reference_ms_per_frame": round(reference_ms, 4),
        "reference_frames": reference_frames,
        "speedup_vs_uncached": round(reference_ms / cold_ms, 2),
        "goal_ms_per_frame": 5.0,
        "meets_goal": cold_ms <= 5.0,
        "machine": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    emit(result, args.json)


if __name__ == "__main__":
    main()
