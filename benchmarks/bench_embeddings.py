"""Speed of the text embedders' cache (the IGM and the caption scorer re-embed the same strings constantly).

Measures, for 200 distinct category phrases (the size of a large scene graph):
  * cold: first ``embed`` through MiniLM on CPU (the model forward, one string at a time), against
    cold_batched, the same with batches of 64 (faster, but not bit-reproducible),
  * cached: the same call again (dictionary hits only),
  * reference: the least work any cache could do, ``np.stack`` of 200 precomputed rows from a dict,
and prints the cached/reference ratio (overhead of validation and bookkeeping) and cold/cached speed-up.

Then the on-disk cache as a benchmark worker uses it: a cache already holding ``--disk-rows`` strings
(a long benchmark reaches ~50,000 captions per worker), ``--new`` captions embedded one call at a time
as the agent does, written either after every call (``autosave_rows=1``, the old policy and the
reference) or once at the end (``flush()``, what the runner does after each pair).

    .venv/bin/python benchmarks/bench_embeddings.py --json outputs/bench_embeddings.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from _emit import emit
from igv.knowledge.categories import Vocabulary
from igv.knowledge.embeddings import MiniLMEmbedder, _atomic_write_npy, _atomic_write_text


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _seed_disk_cache(folder: Path, dim: int, rows: int) -> None:
    """A cache file as a long run leaves it: ``rows`` strings of unit vectors (seeded)."""
    probe = MiniLMEmbedder(cache_dir=folder)
    npy, index = probe._cache_files()
    vectors = np.random.default_rng(0).normal(size=(rows, dim)).astype(np.float32)
    _atomic_write_npy(npy, vectors / np.linalg.norm(vectors, axis=1, keepdims=True))
    strings = [f"a photo of a bed, a lamp and {i} other things" for i in range(rows)]
    _atomic_write_text(index, json.dumps({"embedder": probe.name, "dim": dim, "strings": strings}))


def _disk_cache_costs(dim: int, rows: int, new: int) -> dict[str, float]:
    import tempfile

    captions = [f"a photo of a sofa next to caption number {i}" for i in range(new)]
    seconds = {}
    for policy, autosave in (("every_call", 1), ("flush_once", 10**9)):
        with tempfile.TemporaryDirectory() as tmp:
            _seed_disk_cache(Path(tmp), dim, rows)
            embedder = MiniLMEmbedder(cache_dir=tmp)
            embedder._autosave_rows = autosave
            embedder.embed(["warm-up"])  # loads the disk cache and the model outside the timing
            start = time.perf_counter()
            for caption in captions:
                embedder.embed([caption])
            embedder.flush()
            seconds[policy] = time.perf_counter() - start
    return {
        "disk_rows": rows,
        "new_captions": new,
        "disk_every_call_ms_per_caption": 1e3 * seconds["every_call"] / new,
        "disk_flush_once_ms_per_caption": 1e3 * seconds["flush_once"] / new,
        "disk_every_call_over_flush_once": seconds["every_call"] / seconds["flush_once"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--n", type=int, default=200, help="number of distinct phrases")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--disk-rows", type=int, default=30000, help="strings already in the disk cache")
    parser.add_argument("--new", type=int, default=30, help="new captions per simulated pair")
    args = parser.parse_args()

    vocab = Vocabulary.default()
    words = [*vocab.rooms, *vocab.furniture, *vocab.objects]
    phrases = [f"{words[i % len(words)]} {i // len(words)}" for i in range(args.n)]

    batched = MiniLMEmbedder(batch_size=64)
    start = time.perf_counter()
    batched.embed(phrases)
    cold_batched = time.perf_counter() - start
    embedder = MiniLMEmbedder()  # one string per forward: reproducible vectors (see the class docstring)
    start = time.perf_counter()
    table = embedder.embed(phrases)
    cold = time.perf_counter() - start
    cached = _best_of(lambda: embedder.embed(phrases), args.repeats)
    rows = {p: table[i] for i, p in enumerate(phrases)}
    reference = _best_of(lambda: np.stack([rows[p] for p in phrases]), args.repeats)

    disk = _disk_cache_costs(embedder.dim, args.disk_rows, args.new)
    result = {
        "n_phrases": args.n,
        "cold_s": cold,
        "cold_batched_s": cold_batched,
        "cold_over_cold_batched": cold / cold_batched,
        "cached_s": cached,
        "reference_dict_stack_s": reference,
        "cached_over_reference": cached / reference,
        "cold_over_cached": cold / cached,
        "cached_us_per_string": cached / args.n * 1e6,
        **disk,
    }
    emit(result, args.json)


if __name__ == "__main__":
    main()
