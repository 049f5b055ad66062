"""Speed of the text embedders: the MiniLM backends on real captions, and the string cache.

First the two MiniLM backends on the captions the simulator's caption scorer writes (its caption,
per-object and room views) along ``--episodes`` search episodes of the bundled houses (20 by default,
``--steps`` steps each): the smallest cosine between the ONNX Runtime and the torch
(sentence-transformers) vector over every distinct caption, and the cost of one new caption on one
thread (``embed([caption])`` on an empty cache: tokenizer, forward, bookkeeping), CPU time and wall
time, both backends interleaved caption by caption in the same run, and their ratio.

Then int8 (``--int8``), the route issue 17 suggests to reach 5 ms per caption (int8 must keep cosine
>= 0.999): plain dynamic quantisation of the fp32 export (s8 / u8 weights, per channel or per tensor,
reduce_range; every MatMul group, then one group at a time: QKV, attention output, feed-forward up and
down) and the landed recipe (``igv.knowledge.onnx_quant``: smoothing, per-token rows, u8 weights), each
against the fp32 export on the same captions (less the recipe's calibration strings): min and
1st-percentile cosine, CPU ms per caption median / p90, and the ratio to fp32 timed in the same loop.
``--int8-recipe-only`` measures the recipe alone; ``--study-only --no-backends`` stops after the study.

Then, for 200 distinct category phrases (the size of a large scene graph), on the default backend:
  * cold: first ``embed`` through MiniLM on CPU (the model forward, one string at a time), against
    cold_batched, the same with batches of 64 (torch: faster, but not bit-reproducible),
  * cached: the same call again (dictionary hits only),
  * reference: the least work any cache could do, ``np.stack`` of 200 precomputed rows from a dict,
and prints the cached/reference ratio (overhead of validation and bookkeeping) and cold/cached speed-up.

Then the on-disk cache as a benchmark worker uses it: a cache already holding ``--disk-rows`` strings
(a long benchmark reaches ~50,000 captions per worker), ``--new`` captions embedded one call at a time
as the agent does, written either after every call (``autosave_rows=1``, the old policy and the
reference) or once at the end (``flush()``, what the runner does after each pair).

    .venv/bin/python benchmarks/bench_embeddings.py --json outputs/bench_embeddings.json
    .venv/bin/python benchmarks/bench_embeddings.py --episodes 2 --steps 50   # a quick look
    .venv/bin/python benchmarks/bench_embeddings.py --int8 --no-backends --study-only --steps 60  # the study
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _emit import command_line, emit, machine, readme_row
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


TARGET_CAPTION_MS = 5.0  # issue 17: CPU ms per new caption on one core
TARGETS = ("Vase", "HousePlant", "Laptop", "Book", "Bowl", "Apple", "AlarmClock", "CellPhone")


@contextlib.contextmanager
def _recording_captions(seen: dict[str, None]):
    """Records every text the caption scorer matches a frame through (``CaptionEmbeddingScorer.views``)."""
    from igv.sim.perception.caption import CaptionEmbeddingScorer

    original = CaptionEmbeddingScorer.views

    def views(self, obs):
        texts = original(self, obs)
        seen.update(dict.fromkeys(texts))
        return texts

    CaptionEmbeddingScorer.views = views
    try:
        yield
    finally:
        CaptionEmbeddingScorer.views = original


def episode_captions(n_episodes: int, steps: int, embedder, first: int = 0) -> tuple[list[str], list[str]]:
    """Distinct caption-scorer texts, in order of first appearance, over ``n_episodes`` search episodes
    of the bundled houses (episode i = first, first + 1, ...: house i % 10, seed i // 10, a target
    present in the house)."""
    from igv.config import RunConfig
    from igv.runs.episode import build_agent, load_or_build_prior, make_setup, run_episode
    from igv.sim.procthor import bundled_houses_path, load_houses

    worlds = load_houses(bundled_houses_path())
    seen: dict[str, None] = {}
    names = []
    with tempfile.TemporaryDirectory() as tmp, _recording_captions(seen):
        for i in range(first, first + n_episodes):
            index, seed = i % len(worlds), i // len(worlds)
            present = set(worlds[index].present_categories())
            candidates = [t for t in TARGETS if t in present]
            target = candidates[seed % len(candidates)]
            setup = make_setup(None, index, target, 1.0, seed)
            graph = load_or_build_prior(setup, Path(tmp) / f"prior_{index}_{seed}.json", seed)
            agent = build_agent(setup, graph, RunConfig(), embedder=embedder)
            run_episode(setup, agent, max_steps=steps)
            names.append(f"{setup.world_T.name}/{target}/seed{seed}")
    return list(seen), names


def _summary(ms: list[float]) -> dict[str, float]:
    v = np.asarray(ms)
    return {
        "median": float(np.median(v)),
        "p10": float(np.percentile(v, 10)),
        "p90": float(np.percentile(v, 90)),
    }


def backend_comparison(captions: list[str], timed: int) -> dict:
    """Min cosine ONNX vs torch over ``captions``; ms per new caption of both on the first ``timed``."""
    fast, reference = MiniLMEmbedder(backend="onnx"), MiniLMEmbedder(backend="torch")
    # The agreement over every caption, one string per forward on both sides.
    fast_rows, reference_rows = fast.embed(captions), reference.embed(captions)
    cosines = np.sum(fast_rows * reference_rows, axis=1)
    worst = int(np.argmin(cosines))
    # The cost of a new caption: fresh embedders (empty caches), the two backends interleaved caption by
    # caption so that the load of a shared machine falls on both alike.
    fast, reference = MiniLMEmbedder(backend="onnx"), MiniLMEmbedder(backend="torch")
    fast.embed(["warm-up"]), reference.embed(["warm-up"])
    cpu = {"onnx": [], "torch": []}
    wall = {"onnx": [], "torch": []}
    for caption in captions[:timed]:
        for name, embedder in (("onnx", fast), ("torch", reference)):
            c0, w0 = time.thread_time(), time.perf_counter()
            embedder.embed([caption])
            cpu[name].append(1e3 * (time.thread_time() - c0))
            wall[name].append(1e3 * (time.perf_counter() - w0))
    tokens = [len(fast._onnx.token_ids(c)) for c in captions[:timed]]
    result = {
        "captions": len(captions),
        "onnx_precision": fast.precision,
        "min_cosine_onnx_vs_torch": float(cosines.min()),
        "min_cosine_caption": captions[worst],
        "max_abs_diff_onnx_vs_torch": float(np.abs(fast_rows - reference_rows).max()),
        "timed_captions": len(tokens),
        "tokens_per_caption_median": float(np.median(tokens)),
        "threads": 1,
        "onnx_cpu_ms_per_caption": _summary(cpu["onnx"]),
        "torch_cpu_ms_per_caption": _summary(cpu["torch"]),
        "onnx_wall_ms_per_caption": _summary(wall["onnx"]),
        "torch_wall_ms_per_caption": _summary(wall["torch"]),
    }
    result["torch_over_onnx_cpu"] = (
        result["torch_cpu_ms_per_caption"]["median"] / result["onnx_cpu_ms_per_caption"]["median"]
    )
    result["torch_over_onnx_wall"] = (
        result["torch_wall_ms_per_caption"]["median"] / result["onnx_wall_ms_per_caption"]["median"]
    )
    return result


def _nodes_of(groups):
    """Node selector for quantize_dynamic: the fused graph's MatMul / Attention nodes of ``groups``."""
    from igv.knowledge.onnx_quant import target_nodes

    return lambda model: {"nodes_to_quantize": [n.name for n in target_nodes(model, groups)]}


ALL_GROUPS = ("qkv", "attn_out", "up", "down")
# Plain dynamic quantisation of the fp32 export (the study behind igv.knowledge.onnx_quant): weight type,
# per-channel weights, reduce_range (7-bit weights: no u8 x s8 saturation on AVX2 without VNNI), and
# which MatMul groups are quantised. The landed recipe is measured after these.
INT8_VARIANTS = {
    "all, s8 per-channel": ({"weight_type": "QInt8"}, ALL_GROUPS),
    "all, s8 per-channel reduce_range": ({"weight_type": "QInt8", "reduce_range": True}, ALL_GROUPS),
    "all, u8 per-channel": ({"weight_type": "QUInt8"}, ALL_GROUPS),
    "all, s8 per-tensor": ({"weight_type": "QInt8", "per_channel": False}, ALL_GROUPS),
    **{f"{g} only, s8 per-channel": ({"weight_type": "QInt8"}, (g,)) for g in ALL_GROUPS},
    **{f"{g} only, u8 per-channel": ({"weight_type": "QUInt8"}, (g,)) for g in ALL_GROUPS},
}


def _plain_int8(fp32_folder: Path, folder: Path, options: dict, groups) -> None:
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    folder.mkdir()
    (folder / "tokenizer.json").write_bytes((fp32_folder / "tokenizer.json").read_bytes())
    model = onnx.load(str(fp32_folder / "model.onnx"))
    options = {"per_channel": True, **options, "weight_type": QuantType[options["weight_type"]]}
    quantize_dynamic(
        str(fp32_folder / "model.onnx"),
        str(folder / "model.onnx"),
        # DefaultTensorType: the fused graph's contrib ops (Attention, SkipLayerNorm) have no type info.
        extra_options={"DefaultTensorType": 1},
        **options,
        **_nodes_of(groups)(model),
    )


def _agreement_and_cost(runtime, fp32, captions, reference, timed) -> dict:
    """Cosines against fp32 over ``captions``; CPU ms per caption of ``runtime`` and of fp32 on the first
    ``timed``, interleaved caption by caption (the load of a shared machine falls on both alike)."""
    rows = np.stack([_unit(runtime.embed_one(c)) for c in captions])
    cos = np.sum(rows * reference, axis=1)
    runtime.embed_one("warm-up")
    mine, base = [], []
    for caption in captions[:timed]:
        for ms, who in ((mine, runtime), (base, fp32)):
            c0 = time.thread_time()
            who.embed_one(caption)
            ms.append(1e3 * (time.thread_time() - c0))
    return {
        "min_cosine_vs_fp32": float(cos.min()),
        "p1_cosine_vs_fp32": float(np.percentile(cos, 1)),
        "worst_caption": captions[int(np.argmin(cos))],
        "cpu_ms_per_caption": _summary(mine),
        "fp32_cpu_ms_same_run": _summary(base),
        "cpu_over_fp32": float(np.median(mine) / np.median(base)),
    }


def int8_study(captions: list[str], timed: int, plain: bool = True) -> dict:
    """Min / 1st-percentile cosine against the fp32 export and CPU ms per caption (ratio to fp32 timed in
    the same loop) of plain dynamic int8 variants and of the landed recipe (igv.knowledge.onnx_quant:
    smoothing + per-token rows + u8 weights; strings outside its token window on fp32). The evaluation
    captions exclude the recipe's calibration strings."""
    from igv.knowledge.embeddings import _OnnxMiniLM
    from igv.knowledge.onnx_quant import INT8_MIN_COSINE, INT8_RECIPE, caption_like_strings

    fp32 = MiniLMEmbedder(backend="onnx", onnx_precision="fp32")._onnx
    calibration = set(caption_like_strings(**_calibration_args(INT8_RECIPE)))
    captions = [c for c in captions if c not in calibration]
    manifest = json.loads((fp32.folder / "export.json").read_text(encoding="utf-8"))
    reference = np.stack([_unit(fp32.embed_one(c)) for c in captions])
    out = {"evaluated_captions": len(captions), "threshold": INT8_MIN_COSINE, "variants": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, (options, groups)) in enumerate(INT8_VARIANTS.items() if plain else ()):
            folder = Path(tmp) / f"v{i}"
            _plain_int8(fp32.folder, folder, options, groups)
            runtime = _OnnxMiniLM(folder, manifest)
            out["variants"][name] = _agreement_and_cost(runtime, fp32, captions, reference, timed)
            _print_row(name, out["variants"][name])
    landed = MiniLMEmbedder(backend="onnx")  # the default: the int8 export where its check passed
    if landed.precision == "int8":
        row = _agreement_and_cost(landed._onnx, fp32, captions, reference, timed)
        row["export"] = landed._onnx.folder.name
        out["variants"]["recipe (landed default)"] = row
        _print_row("recipe (landed default)", row)
    return out


def _calibration_args(recipe: dict) -> dict:
    return {"n": recipe["calibration"]["strings"], "seed": recipe["calibration"]["seed"]}


def _print_row(name: str, v: dict) -> None:
    ms, ref = v["cpu_ms_per_caption"], v["fp32_cpu_ms_same_run"]
    print(
        f"  {name:34s} min cos {v['min_cosine_vs_fp32']:.5f}  p1 {v['p1_cosine_vs_fp32']:.5f}  "
        f"CPU ms {ms['median']:.2f} / p90 {ms['p90']:.2f}  "
        f"(fp32 {ref['median']:.2f}: {v['cpu_over_fp32']:.2f}x)",
        flush=True,
    )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--n", type=int, default=200, help="number of distinct phrases")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--disk-rows", type=int, default=30000, help="strings already in the disk cache")
    parser.add_argument("--new", type=int, default=30, help="new captions per simulated pair")
    parser.add_argument("--episodes", type=int, default=20, help="episodes whose captions are compared")
    parser.add_argument("--steps", type=int, default=200, help="step budget of each of those episodes")
    parser.add_argument("--timed", type=int, default=200, help="captions timed on both backends")
    parser.add_argument("--int8", action="store_true", help="also measure int8-quantised exports")
    parser.add_argument("--int8-recipe-only", action="store_true", help="--int8 without the plain variants")
    parser.add_argument("--no-backends", action="store_true", help="skip the onnx vs torch comparison")
    parser.add_argument("--study-only", action="store_true", help="stop after the backend / int8 part")
    args = parser.parse_args()

    captions, episodes = episode_captions(args.episodes, args.steps, MiniLMEmbedder())
    backends = {} if args.no_backends else backend_comparison(captions, args.timed)
    if backends:
        _print_backends(captions, episodes, backends)
    # The landed default (int8 recipe) is always measured against fp32: it is the README's row.
    print("int8 against the fp32 export (1 thread, one string per run, thread_time):")
    backends["int8"] = int8_study(captions, args.timed, plain=args.int8 and not args.int8_recipe_only)
    readme = readme_rows(backends["int8"], len(episodes))
    if args.study_only:
        emit({"episodes": episodes, **backends, "readme": readme}, args.json)
        return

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
        "episodes": episodes,
        **backends,
        "default_backend": embedder.backend,
        "batched_backend": batched.backend,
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
        "machine": machine(),
        "command": command_line(sys.argv),
        "readme": readme,
    }
    emit(result, args.json)


def readme_rows(study: dict, episodes: int) -> list[dict]:
    """The README row: CPU ms per new caption of the default (int8) export, its ratio to fp32 timed in the
    same loop, and its agreement with fp32 (issue 17: <= 5 ms on one core at cosine >= 0.999)."""
    row = study["variants"].get("recipe (landed default)")
    if row is None:  # the int8 export was refused on this machine: fp32 is the default
        return []
    ms = row["cpu_ms_per_caption"]
    return [
        readme_row(
            f"MiniLM embedding of a new caption, int8 default, 1 thread ({study['evaluated_captions']} "
            f"captions of {episodes} episodes: min cosine with fp32 {row['min_cosine_vs_fp32']:.4f})",
            ms["median"],
            "ms",
            low=ms["p10"],
            high=ms["p90"],
            cpu=ms["median"],
            reference=f"the fp32 export's CPU time ({row['fp32_cpu_ms_same_run']['median']:.2f} ms)",
            ratio=row["cpu_over_fp32"],
            target=f"<= {TARGET_CAPTION_MS:g} ms (CPU), cosine >= {study['threshold']:g}",
            met=ms["median"] <= TARGET_CAPTION_MS and row["min_cosine_vs_fp32"] >= study["threshold"],
        )
    ]


def _print_backends(captions: list[str], episodes: list[str], backends: dict) -> None:
    onnx_ms, torch_ms = backends["onnx_cpu_ms_per_caption"], backends["torch_cpu_ms_per_caption"]
    print(
        f"{len(captions)} distinct captions of {len(episodes)} episodes: min cosine "
        f"onnx ({backends['onnx_precision']}) vs torch "
        f"{backends['min_cosine_onnx_vs_torch']:.7f}; per new caption (1 thread, CPU ms, median [p10, p90]) "
        f"onnx {onnx_ms['median']:.2f} [{onnx_ms['p10']:.2f}, {onnx_ms['p90']:.2f}], torch "
        f"{torch_ms['median']:.2f} [{torch_ms['p10']:.2f}, {torch_ms['p90']:.2f}]: "
        f"{backends['torch_over_onnx_cpu']:.1f}x (wall {backends['torch_over_onnx_wall']:.1f}x)"
    )


if __name__ == "__main__":
    main()
