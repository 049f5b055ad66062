"""Speed of the text embedders' cache (the IGM and the caption scorer re-embed the same strings constantly).

Measures, for 200 distinct category phrases (the size of a large scene graph):
  * cold: first ``embed`` through MiniLM on CPU (the model forward),
  * cached: the same call again (dictionary hits only),
  * reference: the least work any cache could do, ``np.stack`` of 200 precomputed rows from a dict,
and prints the cached/reference ratio (overhead of validation and bookkeeping) and cold/cached speed-up.

    .venv/bin/python benchmarks/bench_embeddings.py --json outputs/bench_embeddings.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from igv.knowledge.categories import Vocabulary
from igv.knowledge.embeddings import MiniLMEmbedder


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--n", type=int, default=200, help="number of distinct phrases")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()

    vocab = Vocabulary.default()
    words = [*vocab.rooms, *vocab.furniture, *vocab.objects]
    phrases = [f"{words[i % len(words)]} {i // len(words)}" for i in range(args.n)]

    embedder = MiniLMEmbedder()
    start = time.perf_counter()
    table = embedder.embed(phrases)
    cold = time.perf_counter() - start
    cached = _best_of(lambda: embedder.embed(phrases), args.repeats)
    rows = {p: table[i] for i, p in enumerate(phrases)}
    reference = _best_of(lambda: np.stack([rows[p] for p in phrases]), args.repeats)

    result = {
        "n_phrases": args.n,
        "cold_s": cold,
        "cached_s": cached,
        "reference_dict_stack_s": reference,
        "cached_over_reference": cached / reference,
        "cold_over_cached": cold / cached,
        "cached_us_per_string": cached / args.n * 1e6,
    }
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
