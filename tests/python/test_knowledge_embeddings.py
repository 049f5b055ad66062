"""Text embedders: MiniLM (bundled, offline; ONNX Runtime and torch backends) and ConceptNet Numberbatch
(generated official-format files)."""

import gzip
import json
import os
import random
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from igv.knowledge import embeddings as emb
from igv.knowledge.embeddings import (
    MiniLMEmbedder,
    NumberbatchEmbedder,
    TextEmbedder,
    bundled_minilm_dir,
    ensure_onnx_export,
    make_embedder,
    onnx_export_key,
)


def _captions(n: int, seed: int = 0) -> list[str]:
    """Captions as the simulator's caption scorer writes them (its ``describe``) over the real vocabulary,
    plus its per-object and room-only views."""
    from igv.knowledge.categories import Vocabulary, normalise_category
    from igv.sim.perception.caption import describe

    vocab = Vocabulary.default()
    rooms = [None, *vocab.rooms]
    things = [normalise_category(c) for c in (*vocab.furniture, *vocab.objects)]
    rng = random.Random(seed)
    texts = []
    for _ in range(n):
        named = rng.sample(things, rng.randint(0, 4))
        room = rng.choice(rooms)
        texts += [describe(room, named), describe(None, named[:1]), describe(room, [])]
    return list(dict.fromkeys(texts))[:n]


# ---------------------------------------------------------------------------------------------------------
# MiniLM
# ---------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def minilm():
    pytest.importorskip("sentence_transformers", reason="MiniLM needs sentence-transformers (igv[models])")
    return MiniLMEmbedder()


@pytest.fixture(scope="module")
def torch_minilm():
    pytest.importorskip("sentence_transformers", reason="MiniLM needs sentence-transformers (igv[models])")
    return MiniLMEmbedder(backend="torch")


@pytest.fixture(scope="module")
def onnx_dir(tmp_path_factory):
    """A fresh export (the first-use path, checked against the torch forward) in a temporary folder."""
    pytest.importorskip("onnxruntime", reason="the ONNX backend needs onnxruntime (igv[models])")
    pytest.importorskip("sentence_transformers", reason="the ONNX export needs sentence-transformers")
    root = tmp_path_factory.mktemp("onnx")
    ensure_onnx_export(bundled_minilm_dir(), root)
    return root


@pytest.fixture(scope="module")
def onnx_minilm(onnx_dir):
    """The fp32 export (the int8 flavour, the default, is tested against it below)."""
    return MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir, onnx_precision="fp32")


@pytest.fixture(params=["onnx", "torch"])
def any_minilm(request):
    return request.getfixturevalue(f"{request.param}_minilm")


def test_minilm_rows_are_unit_float32(any_minilm):
    vectors = any_minilm.embed(["vase", "a photo of a kitchen", "tv stand"])
    assert vectors.dtype == np.float32 and vectors.shape == (3, any_minilm.dim) and any_minilm.dim == 384
    np.testing.assert_allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=1e-5)


def test_minilm_matches_manual_mean_pooling(any_minilm):
    # Independent reference: raw transformers forward + attention-masked mean pooling + L2 norm.
    import torch
    from transformers import AutoModel, AutoTokenizer

    model_dir = bundled_minilm_dir()
    tokenizer = AutoTokenizer.from_pretrained(model_dir, local_files_only=True)
    model = AutoModel.from_pretrained(model_dir, local_files_only=True).eval()
    texts = ["vase", "a flower pot on a shelf"]
    batch = tokenizer(texts, padding=True, return_tensors="pt")
    with torch.no_grad():
        tokens = model(**batch).last_hidden_state
    mask = batch["attention_mask"].unsqueeze(-1).float()
    pooled = (tokens * mask).sum(1) / mask.sum(1)
    expected = torch.nn.functional.normalize(pooled, dim=1).numpy()
    np.testing.assert_allclose(any_minilm.embed(texts), expected, atol=1e-5)


def test_minilm_related_words_are_closer(minilm):
    sims = minilm.similarity(["vase"], ["flower pot", "refrigerator"])[0]
    assert sims[0] > sims[1] + 0.1
    sims = minilm.similarity(["toilet paper"], ["bathroom", "kitchen"])[0]
    assert sims[0] > sims[1]


def test_minilm_is_deterministic_and_cache_hits_do_not_recompute(minilm):
    fresh = MiniLMEmbedder()  # a second model instance computes the same vectors
    first = fresh.embed(["teddy bear", "dog bed", "teddy bear"])
    assert fresh.stats.computed == 2 and fresh.stats.hits == 0  # the duplicate is computed once
    again = fresh.embed(["dog bed", "teddy bear"])
    assert fresh.stats.computed == 2 and fresh.stats.hits == 2
    np.testing.assert_array_equal(again, first[[1, 0]])
    np.testing.assert_allclose(minilm.embed(["teddy bear"])[0], first[0], atol=1e-6)


def test_embed_edge_cases(minilm):
    empty = minilm.embed([])
    assert empty.shape == (0, 384) and empty.dtype == np.float32
    with pytest.raises(TypeError, match=r"texts\[1\]"):
        minilm.embed(["vase", 3, "cup"])
    with pytest.raises(TypeError, match="single str"):
        minilm.embed("vase")


@pytest.mark.parametrize("backend", ["onnx", "torch"])
def test_minilm_vector_does_not_depend_on_the_strings_embedded_with_it(backend, request):
    kwargs = {"backend": backend}
    if backend == "onnx":
        kwargs["onnx_dir"] = request.getfixturevalue("onnx_dir")
    else:
        pytest.importorskip("sentence_transformers", reason="MiniLM needs sentence-transformers")
    caption = "a photo of a vase on a table"
    others = ["a bed", "a photo of a sofa, a television and a house plant next to a large window"]
    alone = MiniLMEmbedder(**kwargs).embed([caption])[0]
    together = MiniLMEmbedder(**kwargs).embed([*others, caption])[2]  # padded with the longer string
    np.testing.assert_array_equal(alone, together)  # bit for bit: benchmark pairs are reproducible


def test_onnx_backend_agrees_with_torch_on_captions(onnx_minilm, torch_minilm):
    texts = _captions(120) + ["", "vase", "  Ünïcödé Café: TV-stand!  ", "a photo of a kitchen " * 60]
    fast, reference = onnx_minilm.embed(texts), torch_minilm.embed(texts)
    cosines = np.sum(fast * reference, axis=1)
    assert cosines.min() >= 0.99999, texts[int(np.argmin(cosines))]
    assert np.abs(fast - reference).max() <= 1e-5
    # and it is not the same computation by accident: the two backends differ in the last bits
    assert onnx_minilm.backend == "onnx" and torch_minilm.backend == "torch"


def test_onnx_tokenizer_gives_sentence_transformers_token_ids(onnx_minilm, torch_minilm):
    model = torch_minilm._model
    tokenize = getattr(model, "preprocess", None) or model.tokenize
    for text in [*_captions(30, seed=1), "", "  Leading and TRAILING  ", "naïve façade " * 200]:
        expected = [int(i) for i in tokenize([text])["input_ids"][0]]
        assert onnx_minilm._onnx.token_ids(text) == expected, text
    assert len(onnx_minilm._onnx.token_ids("naïve façade " * 200)) == 256  # max_seq_length truncation


def test_onnx_backend_is_deterministic_and_single_threaded(onnx_minilm, onnx_dir):
    texts = _captions(20, seed=2)
    runs = [np.stack([onnx_minilm._onnx.embed_one(t) for t in texts]) for _ in range(3)]  # past the cache
    for run in runs[1:]:
        np.testing.assert_array_equal(run, runs[0])
    again = MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir, onnx_precision="fp32")
    reversed_order = again.embed(texts[::-1])[::-1]
    np.testing.assert_array_equal(reversed_order, onnx_minilm.embed(texts))
    options = onnx_minilm._onnx._session.get_session_options()
    assert options.intra_op_num_threads == 1 and options.inter_op_num_threads == 1


def test_onnx_export_is_reused_and_keyed_by_the_model_files(onnx_dir, tmp_path, monkeypatch):
    model_dir = bundled_minilm_dir()
    (folder,) = [p for p in onnx_dir.iterdir() if p.is_dir() and "-int8-" not in p.name]
    assert folder.name == onnx_export_key(model_dir)
    manifest = json.loads((folder / "export.json").read_text())
    assert manifest["dim"] == 384 and manifest["max_seq_length"] == 256
    assert manifest["model_files_sha256"].startswith(folder.name.split("-")[1])

    def no_export(*args):
        raise AssertionError("exported again")

    monkeypatch.setattr(emb, "export_minilm_onnx", no_export)
    assert ensure_onnx_export(model_dir, onnx_dir) == folder  # found, not exported again

    # A copy of the model (links to the same files) has the same key; changing any file changes it.
    copy = tmp_path / "model"
    for path in model_dir.rglob("*"):
        target = copy / path.relative_to(model_dir)
        if path.is_dir():
            target.mkdir(parents=True, exist_ok=True)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.symlink_to(path)
    assert onnx_export_key(copy) == folder.name
    (copy / "1_Pooling" / "config.json").unlink()
    pooling = json.loads((model_dir / "1_Pooling" / "config.json").read_text())
    (copy / "1_Pooling" / "config.json").write_text(json.dumps(pooling | {"pooling_mode_max_tokens": True}))
    assert onnx_export_key(copy) != folder.name
    with pytest.raises(AssertionError, match="exported again"):
        ensure_onnx_export(copy, onnx_dir)


def test_onnx_backend_does_not_import_torch(onnx_dir):
    code = textwrap.dedent(
        f"""
        import sys
        from igv.knowledge.embeddings import MiniLMEmbedder, require_models_extra
        require_models_extra()
        embedder = MiniLMEmbedder(onnx_dir={str(onnx_dir)!r})
        embedder.embed(["a photo of a vase"])
        loaded = {{m.split(".")[0] for m in sys.modules}}
        heavy = sorted(loaded & {{"torch", "sentence_transformers", "transformers"}})
        print(embedder.backend, heavy)
        """
    )
    env = {k: v for k, v in os.environ.items() if k != emb.BACKEND_ENV}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split("\n")[0] == "onnx []"


def test_minilm_backend_choice(onnx_dir, monkeypatch):
    monkeypatch.delenv(emb.BACKEND_ENV, raising=False)
    assert MiniLMEmbedder(onnx_dir=onnx_dir).backend == "onnx"  # the default where onnxruntime is installed
    assert MiniLMEmbedder(backend="torch", onnx_dir=onnx_dir).backend == "torch"
    assert MiniLMEmbedder(batch_size=8, onnx_dir=onnx_dir).backend == "torch"  # the graph takes one string
    monkeypatch.setenv(emb.BACKEND_ENV, "torch")
    assert MiniLMEmbedder(onnx_dir=onnx_dir).backend == "torch"
    assert MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir).backend == "onnx"  # the argument wins
    monkeypatch.setenv(emb.BACKEND_ENV, "tensorrt")
    with pytest.raises(ValueError, match=r"\$IGV_MINILM_BACKEND must be one of .*'tensorrt'"):
        MiniLMEmbedder(onnx_dir=onnx_dir)
    with pytest.raises(ValueError, match=r"backend must be one of .*'jax'"):
        MiniLMEmbedder(backend="jax")
    with pytest.raises(ValueError, match="batch_size=8"):
        MiniLMEmbedder(backend="onnx", batch_size=8, onnx_dir=onnx_dir)
    with pytest.raises(ValueError, match="device='cuda'"):
        MiniLMEmbedder(backend="onnx", device="cuda", onnx_dir=onnx_dir)


def test_minilm_falls_back_to_torch_without_onnxruntime(onnx_dir, monkeypatch):
    pytest.importorskip("sentence_transformers", reason="the fallback is sentence-transformers")
    monkeypatch.delenv(emb.BACKEND_ENV, raising=False)
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # as if not installed
    with pytest.warns(UserWarning, match="onnxruntime"):
        embedder = MiniLMEmbedder(onnx_dir=onnx_dir)
    assert embedder.backend == "torch" and embedder.embed(["vase"]).shape == (1, 384)
    with pytest.raises(ImportError, match="onnxruntime.*pip install"):
        MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir)


def test_minilm_falls_back_to_torch_when_the_export_fails(tmp_path, monkeypatch):
    pytest.importorskip("onnxruntime", reason="the ONNX backend needs onnxruntime")
    pytest.importorskip("sentence_transformers", reason="the fallback is sentence-transformers")
    monkeypatch.delenv(emb.BACKEND_ENV, raising=False)

    def broken_export(model_dir, dest):
        raise RuntimeError("exporter crashed")

    monkeypatch.setattr(emb, "export_minilm_onnx", broken_export)
    with pytest.warns(UserWarning, match="ONNX backend failed.*exporter crashed"):
        assert MiniLMEmbedder(onnx_dir=tmp_path).backend == "torch"
    with pytest.raises(RuntimeError, match="ONNX backend for .*exporter crashed"):
        MiniLMEmbedder(backend="onnx", onnx_dir=tmp_path)
    assert not [p for p in tmp_path.iterdir() if p.is_dir()]  # nothing half-written is left


def test_embed_categories_normalises_names(minilm):
    np.testing.assert_array_equal(minilm.embed_categories(["HousePlant"]), minilm.embed(["house plant"]))


def test_minilm_disk_cache_round_trip(any_minilm, tmp_path, request):
    kwargs = {"backend": any_minilm.backend}
    if any_minilm.backend == "onnx":
        kwargs["onnx_dir"] = request.getfixturevalue("onnx_dir")
    writer = MiniLMEmbedder(cache_dir=tmp_path, **kwargs)
    vectors = writer.embed(["sofa", "armchair"])
    assert not list(tmp_path.iterdir())  # two rows do not justify rewriting the cache file
    writer.flush()
    assert len(list(tmp_path.glob("*.npy"))) == 1 and len(list(tmp_path.glob("*.json"))) == 1
    reader = MiniLMEmbedder(cache_dir=tmp_path, **kwargs)
    np.testing.assert_array_equal(reader.embed(["armchair", "sofa"]), vectors[[1, 0]])
    assert reader.stats.computed == 0 and reader.stats.hits == 2


def test_minilm_disk_cache_is_kept_per_backend(onnx_dir, tmp_path):
    onnx_writer = MiniLMEmbedder(cache_dir=tmp_path, backend="onnx", onnx_dir=onnx_dir)
    onnx_rows = onnx_writer.embed(["sofa", "armchair"])
    onnx_writer.flush()
    torch_reader = MiniLMEmbedder(cache_dir=tmp_path, backend="torch")
    torch_rows = torch_reader.embed(["sofa", "armchair"])
    assert torch_reader.stats.computed == 2 and torch_reader.stats.hits == 0  # onnx rows not served
    assert not np.array_equal(torch_rows, onnx_rows)  # they differ in the last bits
    np.testing.assert_allclose(torch_rows, onnx_rows, atol=1e-5)
    torch_reader.flush()
    assert len(list(tmp_path.glob("*.npy"))) == 2  # one cache file per backend
    again = MiniLMEmbedder(cache_dir=tmp_path, backend="onnx", onnx_dir=onnx_dir)
    np.testing.assert_array_equal(again.embed(["sofa", "armchair"]), onnx_rows)
    assert again.stats.computed == 0


def test_require_models_extra_does_not_import_the_models():
    code = (
        "import sys; from igv.knowledge.embeddings import require_models_extra; require_models_extra(); "
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'torch', 'sentence_transformers'}))"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"


class _CountingEmbedder(TextEmbedder):
    """A tiny deterministic backend: the cache policy under test is TextEmbedder's, not the model's."""

    dim = 3
    name = "counting"

    def _embed_uncached(self, texts):
        return np.array([[1.0, len(t), 2.0] for t in texts])


def test_disk_cache_autosaves_after_enough_new_rows_and_flush_writes_the_rest(tmp_path, monkeypatch):
    writes = []
    embedder = _CountingEmbedder(cache_dir=tmp_path, autosave_rows=3)
    monkeypatch.setattr(embedder, "_save_disk_cache", lambda: writes.append(len(embedder._rows)))
    embedder.embed(["a", "bb"])
    embedder.embed(["a"])  # a hit adds nothing to save
    assert writes == []
    embedder.embed(["ccc", "dddd"])  # 4 unsaved >= 3
    assert writes == [4]
    embedder.flush()  # nothing new since the autosave
    assert writes == [4]
    embedder.embed(["e"])
    embedder.flush()
    assert writes == [4, 5]


def test_flushed_cache_round_trips_every_row(tmp_path):
    writer = _CountingEmbedder(cache_dir=tmp_path, autosave_rows=2)
    vectors = writer.embed(["a", "bb", "ccc"])  # autosave after the first call, which computed 3
    writer.embed(["dddd"])
    writer.flush()
    reader = _CountingEmbedder(cache_dir=tmp_path)
    np.testing.assert_array_equal(reader.embed(["ccc", "a", "dddd"])[:2], vectors[[2, 0]])
    assert reader.stats.computed == 0 and reader.stats.hits == 3


def test_autosave_rows_must_be_positive():
    with pytest.raises(ValueError, match="autosave_rows"):
        _CountingEmbedder(autosave_rows=0)


def test_minilm_model_dir_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        MiniLMEmbedder(model_dir=tmp_path / "nope")
    (tmp_path / "modules.json").write_text("[]")
    with pytest.raises(FileNotFoundError, match="config.json"):
        MiniLMEmbedder(model_dir=tmp_path)


def test_minilm_cuda_requested_without_gpu(minilm):
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU is present; the no-CUDA error path cannot be exercised")
    with pytest.raises(RuntimeError, match="CUDA is not available"):
        MiniLMEmbedder(device="cuda")


# ---------------------------------------------------------------------------------------------------------
# Numberbatch
# ---------------------------------------------------------------------------------------------------------
DIM = 6
_rng = np.random.default_rng(7)
VECTORS = {
    term: _rng.normal(size=DIM).round(4)
    for term in (
        "vase",
        "flower_pot",
        "flower",
        "pot",
        "blue",
        "kitchen",
        "tv_stand",
        "dining_table",
        "table",
    )
}
GERMAN_VASE = _rng.normal(size=DIM).round(4)  # /c/de/vase must never be read as English "vase"


def _write_numberbatch(path, uri_prefix: bool, gz: bool) -> None:
    lines = []
    if uri_prefix:
        lines.append("/c/de/vase " + " ".join(f"{v:.4f}" for v in GERMAN_VASE))
    for term, vec in VECTORS.items():
        key = f"/c/en/{term}" if uri_prefix else term
        lines.append(key + " " + " ".join(f"{v:.4f}" for v in vec))
    text = f"{len(lines)} {DIM}\n" + "\n".join(lines) + "\n"
    if gz:
        with gzip.open(path, "wt", encoding="utf-8") as f:
            f.write(text)
    else:
        path.write_text(text, encoding="utf-8")


def _unit(v):
    return v / np.linalg.norm(v)


@pytest.fixture(
    params=[(False, False), (False, True), (True, False), (True, True)],
    ids=["bare-plain", "bare-gz", "uri-plain", "uri-gz"],
)
def numberbatch_file(request, tmp_path):
    uri_prefix, gz = request.param
    path = tmp_path / ("numberbatch.txt.gz" if gz else "numberbatch.txt")
    _write_numberbatch(path, uri_prefix, gz)
    return path


def test_numberbatch_reads_rows_in_both_formats(numberbatch_file):
    nb = NumberbatchEmbedder(numberbatch_file, terms=["vase", "flower pot", "tv stand"])
    assert nb.dim == DIM
    out = nb.embed(["vase", "flower pot", "tv stand", "TV Stand"])
    expected = np.stack([_unit(VECTORS[t]) for t in ("vase", "flower_pot", "tv_stand", "tv_stand")])
    np.testing.assert_allclose(out, expected, atol=1e-6)
    assert out.dtype == np.float32


def test_numberbatch_oov_back_off_averages_word_vectors(numberbatch_file):
    nb = NumberbatchEmbedder(numberbatch_file)
    blue_vase = nb.embed(["blue vase"])[0]  # no "blue_vase" row: mean of unit word vectors, renormalised
    np.testing.assert_allclose(blue_vase, _unit(_unit(VECTORS["blue"]) + _unit(VECTORS["vase"])), atol=1e-6)
    purple_vase = nb.embed(["purple vase"])[0]  # unknown words are skipped, known ones averaged
    np.testing.assert_allclose(purple_vase, _unit(VECTORS["vase"]), atol=1e-6)
    with pytest.raises(KeyError, match="zebra"):
        nb.embed(["zebra"])
    with pytest.raises(KeyError, match="purple zebra"):
        nb.embed(["purple zebra"])


def test_numberbatch_row_cache_keeps_only_needed_rows(tmp_path):
    source = tmp_path / "nb.txt.gz"
    _write_numberbatch(source, uri_prefix=True, gz=True)
    cache = tmp_path / "cache"
    first = NumberbatchEmbedder(source, terms=["dining table", "kitchen"], cache_dir=cache)
    assert first.scans == 1
    index = json.loads(next(cache.glob("*.json")).read_text())
    # the phrase's own row plus its words (for back-off) and nothing else
    assert index["terms"] == ["dining_table", "kitchen", "table"]
    assert index["absent"] == ["dining"]
    matrix = np.load(next(cache.glob("*.npy")))
    assert matrix.shape == (3, DIM)

    second = NumberbatchEmbedder(source, terms=["dining table", "kitchen"], cache_dir=cache)
    assert second.scans == 0  # served from the .npy cache without reading the source
    np.testing.assert_array_equal(second.embed(["kitchen"]), first.embed(["kitchen"]))
    second.embed(["vase"])  # not scanned for before: one more scan, for the new term only
    assert second.scans == 1 and "vase" in second.known_terms and "flower" not in second.known_terms
    with pytest.raises(KeyError):
        second.embed(["dining"])
    assert second.scans == 1  # known-absent terms are not searched for again


def test_numberbatch_bad_files(tmp_path):
    no_header = tmp_path / "a.txt"
    no_header.write_text("vase 0.1 0.2\n")
    with pytest.raises(ValueError, match="header"):
        NumberbatchEmbedder(no_header)
    short_row = tmp_path / "b.txt"
    short_row.write_text("2 3\nvase 0.1 0.2 0.3\ncup 0.1 0.2\n")
    with pytest.raises(ValueError, match=r"b\.txt:3.*'cup' has 2 values"):
        NumberbatchEmbedder(short_row, terms=["cup"])
    with pytest.raises(FileNotFoundError):
        NumberbatchEmbedder(tmp_path / "missing.txt")


def test_make_embedder_names(tmp_path):
    path = tmp_path / "nb.txt"
    _write_numberbatch(path, uri_prefix=False, gz=False)
    assert make_embedder("numberbatch", numberbatch_path=path).name == "numberbatch:nb.txt"
    with pytest.raises(ValueError, match="numberbatch_path"):
        make_embedder("numberbatch")
    with pytest.raises(ValueError, match="unknown embedder"):
        make_embedder("glove")


# ---------------------------------------------------------------------------------------------------------
# The int8 flavour of the ONNX export (igv.knowledge.onnx_quant)
# ---------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def int8_minilm(onnx_dir):
    """The default embedder, int8 where this CPU's export passed its agreement check. Where the check
    refused the export (another CPU's int8 kernels can round differently), the contract is the fp32
    fallback with the refusal recorded, which is asserted before the int8 tests skip."""
    from igv.knowledge.onnx_quant import int8_export_name

    embedder = MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir)  # int8 is the default precision
    if embedder.precision != "int8":
        assert embedder.precision == "fp32"
        (fp32_folder,) = [p for p in onnx_dir.iterdir() if p.is_dir() and "-int8-" not in p.name]
        marker = onnx_dir / (int8_export_name(fp32_folder) + ".refused")
        assert marker.is_file(), f"int8 fell back to fp32 without a recorded refusal in {onnx_dir}"
        pytest.skip(f"int8 export refused by its agreement check on this CPU: {marker.read_text().strip()}")
    return embedder


def test_int8_is_the_default_and_agrees_with_fp32_on_held_out_captions(int8_minilm, onnx_minilm):
    from igv.knowledge.onnx_quant import INT8_RECIPE, caption_like_strings

    assert int8_minilm.precision == "int8" and onnx_minilm.precision == "fp32"
    calibration = set(caption_like_strings(INT8_RECIPE["calibration"]["strings"], 0))
    texts = [t for t in _captions(400, seed=7) if t not in calibration]  # the simulator's own captions
    assert len(texts) >= 300 and all(int8_minilm._onnx.uses_int8(t) for t in texts if len(t.split()) > 3)
    cosines = np.sum(int8_minilm.embed(texts) * onnx_minilm.embed(texts), axis=1)
    assert cosines.min() >= 0.999, texts[int(np.argmin(cosines))]
    assert cosines.max() < 1.0 - 1e-7  # a different computation indeed, not the fp32 graph again
    manifest = json.loads((int8_minilm._onnx.folder / "export.json").read_text())
    assert manifest["precision"] == "int8" and manifest["probe_min_cosine"] >= 0.999
    assert manifest["recipe"] == INT8_RECIPE and manifest["fp32_export"] == onnx_minilm._onnx.folder.name
    assert int8_minilm._cache_key() != onnx_minilm._cache_key()  # never mix the two on disk


def test_int8_keeps_the_token_ids_and_serves_short_and_long_strings_by_fp32(int8_minilm, onnx_minilm):
    for text in ["", "vase", "house plant", *_captions(10, seed=8), "a photo of a kitchen " * 30]:
        assert int8_minilm._onnx.token_ids(text) == onnx_minilm._onnx.token_ids(text)
    outside = ["", "vase", "house plant", "a photo of a kitchen " * 30]  # 2, 3, 4 and 152 tokens
    assert not any(int8_minilm._onnx.uses_int8(t) for t in outside)
    fresh = MiniLMEmbedder(backend="onnx", onnx_dir=int8_minilm._onnx.fp32.folder.parent)
    np.testing.assert_array_equal(fresh.embed(outside), onnx_minilm.embed(outside))


def test_int8_vector_does_not_depend_on_what_was_embedded_before(int8_minilm, onnx_dir):
    texts = _captions(12, seed=9)
    first = MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir)
    second = MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir)
    assert first.precision == second.precision == "int8"
    alone = np.stack([first.embed([t])[0] for t in texts])
    second.embed(["a photo of a very long caption with a sofa, a bed, a lamp and a dresser", "vase"])
    after_others = second.embed(texts[::-1])[::-1]
    np.testing.assert_array_equal(alone, after_others)


def test_int8_rewrites_are_exact_before_quantisation(onnx_minilm):
    """Smoothing and per-row normalisation change what the quantiser sees, not what the graph computes."""
    import onnx

    from igv.knowledge import onnx_quant as q

    folder = onnx_minilm._onnx.folder
    model = onnx.load(str(folder / "model.onnx"))
    smoothed = q.target_nodes(model, ["qkv", "up", "down"])
    absmax = q.channel_absmax(
        model, sorted({n.input[0] for n in smoothed}), onnx_minilm._onnx._tokenizer, _captions(8, seed=3)
    )
    q.smooth_inputs(model, smoothed, absmax, 0.8)
    q.normalise_rows(model, q.target_nodes(model, ["attn_out", "up", "down"]))
    rewritten = folder.parent / "rewritten-test.onnx"
    onnx.save(model, str(rewritten))
    try:
        import onnxruntime as ort

        session = ort.InferenceSession(str(rewritten), providers=["CPUExecutionProvider"])
        for text in _captions(20, seed=4):
            ids = np.asarray([onnx_minilm._onnx.token_ids(text)], dtype=np.int64)
            got = session.run(None, {"input_ids": ids})[0][0]
            np.testing.assert_allclose(got, onnx_minilm._onnx.embed_one(text), atol=2e-5)
    finally:
        rewritten.unlink()


def test_min_cosine_and_the_agreement_check():
    from igv.knowledge.onnx_quant import QuantisationRefused, check_agreement, min_cosine

    a = np.array([[1.0, 0.0], [0.0, 2.0]])
    b = np.array([[1.0, 1.0], [0.0, 5.0]])
    assert min_cosine(a, b) == pytest.approx(1 / np.sqrt(2))  # hand-computed: 45 degrees, then parallel
    with pytest.raises(ValueError, match="equal"):
        min_cosine(a, b[:1])
    vectors = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0])}
    bad = {"x": np.array([1.0, 0.05, 0.0]), "y": np.array([0.0, 1.0, 0.0])}  # cos 0.99875 on "x"
    assert check_agreement(vectors.get, vectors.get, ["x", "y"]) == pytest.approx(1.0)
    assert check_agreement(vectors.get, bad.get, ["x", "y"], threshold=0.998) == pytest.approx(
        0.998752, abs=1e-6
    )
    with pytest.raises(QuantisationRefused, match="0.99875.*'x'"):
        check_agreement(vectors.get, bad.get, ["x", "y"])


def test_int8_export_refuses_a_recipe_that_fails_the_check(onnx_dir, tmp_path, monkeypatch, capsys):
    """Plain dynamic quantisation (per-tensor activations, s8 per-channel weights) is the known-bad
    recipe (min cosine ~0.99 on captions): the export must refuse it and the embedder fall back to fp32."""
    from onnxruntime.quantization import QuantType, quantize_dynamic

    from igv.knowledge import onnx_quant as q

    (fp32_folder,) = [p for p in onnx_dir.iterdir() if p.is_dir() and "-int8-" not in p.name]
    root = tmp_path / "onnx"
    (root / fp32_folder.name).mkdir(parents=True)
    for name in ("model.onnx", "tokenizer.json", "export.json"):
        (root / fp32_folder.name / name).symlink_to(fp32_folder / name)

    def plain_dynamic(src, out, tokenizer, recipe=None):
        quantize_dynamic(
            str(src),
            str(out),
            per_channel=True,
            weight_type=QuantType.QInt8,
            op_types_to_quantize=["MatMul", "Attention"],
            extra_options={"DefaultTensorType": 1},
        )
        return 1

    monkeypatch.setattr(q, "build_int8_graph", plain_dynamic)
    embedder = MiniLMEmbedder(backend="onnx", onnx_dir=root)
    assert embedder.precision == "fp32"
    err = capsys.readouterr().err
    assert "int8 export refused (QuantisationRefused: min cosine" in err and "using fp32" in err
    assert not (root / q.int8_export_name(fp32_folder)).exists()
    assert (root / (q.int8_export_name(fp32_folder) + ".refused")).is_file()  # not retried at every start
    assert MiniLMEmbedder(backend="onnx", onnx_dir=root).precision == "fp32"
    assert "refused earlier" in capsys.readouterr().err


def test_onnx_precision_choice(int8_minilm, onnx_dir, monkeypatch):
    monkeypatch.delenv(emb.PRECISION_ENV, raising=False)
    assert MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir).precision == "int8"
    monkeypatch.setenv(emb.PRECISION_ENV, "fp32")
    assert MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir).precision == "fp32"
    assert MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir, onnx_precision="int8").precision == "int8"
    monkeypatch.setenv(emb.PRECISION_ENV, "int4")
    with pytest.raises(ValueError, match=r"\$IGV_MINILM_PRECISION must be one of .*'int4'"):
        MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir)
    with pytest.raises(ValueError, match="onnx_precision must be one of"):
        MiniLMEmbedder(backend="onnx", onnx_dir=onnx_dir, onnx_precision="fp16")
