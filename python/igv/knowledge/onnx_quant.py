"""The int8 flavour of the MiniLM ONNX export: the caption scorer's embedder (eq. 6) at ~0.65x the CPU time
of the fp32 export per new caption, with every vector within cosine 0.999 of the fp32 (and torch) one.

Why plain dynamic quantisation is not enough (measured on the captions of 20 search episodes, see
``benchmarks/bench_embeddings.py --int8``): onnxruntime quantises each MatMul's activations with one
scale per tensor, and MiniLM's activations have outliers in a few hidden channels (e.g. channel 99 of
every layer-norm output, ~28 against a median channel maximum of ~1) and on the [CLS] token (the
feed-forward output input); those outliers set the scale and crush every other value to a few levels,
so the min cosine against fp32 was 0.989. Per-channel int8 weights on an AVX2 CPU without VNNI also
saturate the u8 x s8 pair sums of ``vpmaddubsw`` (the attention output alone fell to 0.9925).

The recipe below keeps the graph's function exact in real arithmetic and only changes what the
quantiser sees:

* smoothing (SmoothQuant): a MatMul ``x @ W`` becomes ``(x / s) @ (diag(s) W)`` with a per-input-channel
  ``s_j = max|x_j|^a / max|W_j|^(1-a)``, the activation maxima measured on caption-like calibration
  strings (generated from the vocabulary here, seeded; never the evaluation captions). It moves the
  channel outliers into the weights, which are quantised per output channel.
* per-row normalisation: ``x @ W = ((x / r) @ W) * r`` with ``r`` the max |x| of each token's row, so
  the per-tensor activation scale acts per token ([CLS] no longer sets everyone's scale).
* weights uint8 per output channel (the u8 x u8 kernel widens to 16 bits: no saturation).

Strings outside the token window ``INT8_RECIPE["int8_tokens"]`` (single category names, very long
texts) go through the fp32 graph (:class:`Int8MiniLM`); the choice depends only on the string.
A string is still embedded alone on one thread, so a vector depends on nothing but the string. The
export is checked at export time on held-out probe strings against the fp32 export and refused (the
caller falls back to fp32) when the smallest cosine is below :data:`INT8_MIN_COSINE`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import random
import shutil
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

INT8_MIN_COSINE = 0.999  # issue 17: int8 only where cosine agreement stays >= 0.999

# The recipe; its hash is part of the export's folder name, so changing anything here re-exports.
INT8_RECIPE = {
    "format": 1,
    # smoothing exponent a per MatMul group (chosen per group on the study's captions: the attention
    # projections gain most from a strong migration, the feed-forward pair from a balanced one)
    "smooth_alpha": {"qkv": 0.8, "up": 0.5, "down": 0.5},
    "row_normalised": ["up", "down"],  # plain MatMuls whose input has token outliers
    "quantised": ["qkv", "attn_out", "up", "down"],
    "weights": "uint8 per output channel",
    "activations": "dynamic uint8 per tensor",
    # token counts (with [CLS] and [SEP]) the int8 graph serves; other strings go through fp32. Below 6
    # tokens ([CLS] name [SEP]: the IGM's category names) the [CLS] outliers dominate the mean pooling and
    # the cosine fell to 0.998 ("safe"); from ~40 tokens (two captions joined) to 0.9987. Those
    # strings are embedded once and cached, so fp32 costs them nothing that matters.
    "int8_tokens": [6, 32],
    "calibration": {"strings": 256, "seed": 0},
    "probes": {"strings": 128, "seed": 1},
}

# MatMul groups of the fused BERT graph (``_fuse_bert_graph``), recognised by op type and the node names
# the TorchScript exporter gives the sentence-transformers modules.
_GROUP_OF_NAME = (
    ("/attention/output/dense/", "attn_out"),
    ("/intermediate/dense/", "up"),
    ("/output/dense/", "down"),
)


class QuantisationRefused(RuntimeError):
    """The int8 graph does not agree with fp32 well enough (or cannot be built from this graph)."""


def int8_export_name(fp32_folder: Path) -> str:
    """Folder name of the int8 export made from ``fp32_folder``: its name plus the recipe's hash."""
    recipe = hashlib.sha256(json.dumps(INT8_RECIPE, sort_keys=True).encode()).hexdigest()[:10]
    return f"{Path(fp32_folder).name}-int8-{recipe}"


def caption_like_strings(n: int, seed: int) -> list[str]:
    """``n`` distinct strings shaped like the caption scorer's views (eq. 6), from the default vocabulary:
    "a photo of a kitchen with a mug, a pan and a fridge", "a photo of a sofa", "a photo of a bedroom".
    Seeded, so the calibration (and so the export) is reproducible."""
    from igv.knowledge.categories import Vocabulary
    from igv.knowledge.prompts import join_together, with_article

    vocab = Vocabulary.default()
    things = [*vocab.furniture, *vocab.objects]
    rng = random.Random(seed)
    out: dict[str, None] = {}
    while len(out) < n:
        kind = rng.random()
        if kind < 0.6:
            room = rng.choice(vocab.rooms)
            objects = rng.sample(things, rng.randint(1, 4))
            text = f"a photo of {with_article(room)} with {join_together(objects)}"
        elif kind < 0.75:
            text = f"a photo of {join_together(rng.sample(things, rng.randint(2, 4)))}"
        elif kind < 0.95:
            text = f"a photo of {with_article(rng.choice(things))}"
        else:
            text = f"a photo of {with_article(rng.choice(vocab.rooms))}"
        out[text] = None
    return list(out)


def probe_strings() -> list[str]:
    """The export check's strings, none of them a calibration string: the fp32 export's probes, the
    vocabulary's names (short, served by fp32), held-out caption-like strings and pairs of them (up to
    ~50 tokens, across the top of the int8 window)."""
    from igv.knowledge.categories import Vocabulary
    from igv.knowledge.embeddings import _EXPORT_PROBES

    vocab = Vocabulary.default()
    held_out = caption_like_strings(INT8_RECIPE["probes"]["strings"], INT8_RECIPE["probes"]["seed"])
    pairs = [f"{a}, {b}" for a, b in zip(held_out[::2], held_out[1::2], strict=False)][:32]
    probes = [*_EXPORT_PROBES, *vocab.rooms, *vocab.furniture, *vocab.objects, *held_out, *pairs]
    calibration = set(
        caption_like_strings(INT8_RECIPE["calibration"]["strings"], INT8_RECIPE["calibration"]["seed"])
    )
    return [p for p in dict.fromkeys(probes) if p not in calibration]


class Int8MiniLM:
    """The int8 graph for strings of ``lo..hi`` tokens, the fp32 graph for the others; one string per
    run, one thread (both sessions), the same tokenizer (the int8 export's is a copy of the fp32 one)."""

    def __init__(self, int8, fp32, token_range: Sequence[int]) -> None:
        self.int8, self.fp32 = int8, fp32
        self.folder = int8.folder
        self.dim = fp32.dim
        self._tokenizer = fp32._tokenizer
        self.lo, self.hi = int(token_range[0]), int(token_range[1])

    def token_ids(self, text: str) -> list[int]:
        return self.fp32.token_ids(text)

    def uses_int8(self, text: str) -> bool:
        return self.lo <= len(self.token_ids(text)) <= self.hi

    def embed_one(self, text: str) -> np.ndarray:
        ids = self._tokenizer.encode(text).ids
        runtime = self.int8 if self.lo <= len(ids) <= self.hi else self.fp32
        return runtime.embed_ids(ids)


def load_int8_export(folder: Path, fp32, load_runtime: Callable[[Path, dict], object]) -> Int8MiniLM:
    """The runtime of an int8 export folder, falling back to the runtime ``fp32`` outside its window."""
    index = folder / "export.json"
    try:
        manifest = json.loads(index.read_text(encoding="utf-8"))
        window = manifest["recipe"]["int8_tokens"]
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"int8 export manifest {index} is unreadable ({exc}); delete {folder}") from exc
    return Int8MiniLM(load_runtime(folder, manifest), fp32, window)


def min_cosine(reference: np.ndarray, rows: np.ndarray) -> float:
    """Smallest row-wise cosine between two (N, d) matrices (rows of any norm)."""
    a = np.asarray(reference, dtype=np.float64)
    b = np.asarray(rows, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"min_cosine needs two equal (N, d) matrices with N >= 1, got {a.shape}, {b.shape}")
    cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return float(np.min(np.where(np.isfinite(cos), cos, -1.0)))


def check_agreement(
    reference: Callable[[str], np.ndarray],
    candidate: Callable[[str], np.ndarray],
    probes: Sequence[str],
    threshold: float = INT8_MIN_COSINE,
) -> float:
    """The min cosine between ``candidate`` and ``reference`` vectors over ``probes``; raises
    :class:`QuantisationRefused` naming the worst probe when it is below ``threshold``."""
    ref = np.stack([reference(p) for p in probes])
    got = np.stack([candidate(p) for p in probes])
    worst = min_cosine(ref, got)
    if not worst >= threshold:
        cos = np.sum(ref * got, axis=1) / (np.linalg.norm(ref, axis=1) * np.linalg.norm(got, axis=1))
        text = probes[int(np.nanargmin(np.where(np.isfinite(cos), cos, -1.0)))]
        raise QuantisationRefused(
            f"min cosine {worst:.5f} against fp32 < {threshold} (worst probe {text[:60]!r})"
        )
    return worst


# -- graph rewriting ---------------------------------------------------------------------------------
def _group(node) -> str | None:
    if node.op_type == "Attention":
        return "qkv"
    if node.op_type == "MatMul":
        for fragment, group in _GROUP_OF_NAME:
            if fragment in node.name:
                return group
    return None


def target_nodes(model, groups: Sequence[str]) -> list:
    """The graph's MatMul / Attention nodes of ``groups`` (with a constant weight), in graph order."""
    weights = {init.name for init in model.graph.initializer}
    return [n for n in model.graph.node if _group(n) in groups and n.input[1] in weights]


def channel_absmax(model, tensors: Sequence[str], tokenizer, texts: Sequence[str]) -> dict[str, np.ndarray]:
    """Per-channel (last axis) max |value| of each named tensor over the forwards of ``texts``."""
    import onnx
    import onnxruntime as ort

    probe = onnx.ModelProto()
    probe.CopyFrom(model)
    for name in tensors:
        probe.graph.output.append(onnx.helper.make_tensor_value_info(name, onnx.TensorProto.FLOAT, None))
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.log_severity_level = 3
    session = ort.InferenceSession(probe.SerializeToString(), options, providers=["CPUExecutionProvider"])
    wanted = list(tensors)
    maxima: dict[str, np.ndarray] = {}
    for text in texts:
        ids = np.asarray([tokenizer.encode(text).ids], dtype=np.int64)
        for name, value in zip(wanted, session.run(wanted, {"input_ids": ids}), strict=True):
            m = np.abs(value).reshape(-1, value.shape[-1]).max(axis=0)
            maxima[name] = m if name not in maxima else np.maximum(maxima[name], m)
    return maxima


def smooth_inputs(model, nodes: Sequence, absmax: dict[str, np.ndarray], alpha: float) -> None:
    """SmoothQuant, in place: ``x @ W -> (x * (1/s)) @ (diag(s) W)``, exact in real arithmetic; a Mul node
    in front of each node (its input may feed other nodes too, e.g. the residual, which stay unscaled)."""
    from onnx import helper, numpy_helper

    initializers = {init.name: init for init in model.graph.initializer}
    for node in nodes:
        weight = numpy_helper.to_array(initializers[node.input[1]]).astype(np.float32)  # (K, N)
        w_max = np.maximum(np.abs(weight).max(axis=1), 1e-5)
        x_max = np.maximum(absmax[node.input[0]], 1e-5)
        s = (x_max**alpha / w_max ** (1.0 - alpha)).astype(np.float32)
        initializers[node.input[1]].CopyFrom(numpy_helper.from_array(weight * s[:, None], node.input[1]))
        inverse = numpy_helper.from_array((1.0 / s).astype(np.float32), f"{node.name}_smooth_inv")
        model.graph.initializer.append(inverse)
        scaled = f"{node.name}_smoothed_input"
        mul = helper.make_node("Mul", [node.input[0], inverse.name], [scaled], name=f"{node.name}_smooth")
        node.input[0] = scaled
        _insert_before(model, node, [mul])


def normalise_rows(model, nodes: Sequence) -> None:
    """In place: ``y = x @ W -> y = ((x / r) @ W) * r``, ``r`` = max |x| per row (token), floored at 1e-12;
    exact in real arithmetic, and makes the quantiser's per-tensor activation scale a per-token one."""
    from onnx import helper, numpy_helper

    floor = numpy_helper.from_array(np.array(1e-12, dtype=np.float32), "row_norm_floor")
    model.graph.initializer.append(floor)
    for node in nodes:
        if node.op_type != "MatMul":
            raise ValueError(f"normalise_rows: {node.name} is a {node.op_type}, not a MatMul (bias inside)")
        b, x, y = node.name, node.input[0], node.output[0]
        before = [
            helper.make_node("Abs", [x], [f"{b}_abs"], name=f"{b}_abs"),
            helper.make_node(
                "ReduceMax", [f"{b}_abs"], [f"{b}_rmax"], name=f"{b}_rmax", axes=[-1], keepdims=1
            ),
            helper.make_node("Max", [f"{b}_rmax", floor.name], [f"{b}_r"], name=f"{b}_rfloor"),
            helper.make_node("Div", [x, f"{b}_r"], [f"{b}_xn"], name=f"{b}_div"),
        ]
        node.input[0], node.output[0] = f"{b}_xn", f"{b}_yn"
        _insert_before(model, node, before)
        after = helper.make_node("Mul", [f"{b}_yn", f"{b}_r"], [y], name=f"{b}_rescale")
        nodes_now = list(model.graph.node)
        model.graph.node.insert(nodes_now.index(node) + 1, after)


def _insert_before(model, node, new_nodes: Sequence) -> None:
    index = list(model.graph.node).index(node)
    for offset, new in enumerate(new_nodes):
        model.graph.node.insert(index + offset, new)


def build_int8_graph(fp32_model_path: Path, out_path: Path, tokenizer, recipe: dict = INT8_RECIPE) -> int:
    """Writes the int8 graph of ``recipe`` for the fp32 graph at ``fp32_model_path``; returns how many
    nodes were quantised. Raises :class:`QuantisationRefused` when the graph has none of the groups."""
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    model = onnx.load(str(fp32_model_path))
    groups = recipe["quantised"]
    if {_group(n) for n in target_nodes(model, groups)} != set(groups):
        raise QuantisationRefused(f"{fp32_model_path} is not the fused BERT graph the recipe expects")
    calibration = caption_like_strings(recipe["calibration"]["strings"], recipe["calibration"]["seed"])
    smoothed = {g: target_nodes(model, [g]) for g in recipe["smooth_alpha"]}
    inputs = sorted({n.input[0] for nodes in smoothed.values() for n in nodes})
    absmax = channel_absmax(model, inputs, tokenizer, calibration)
    for group, alpha in recipe["smooth_alpha"].items():
        smooth_inputs(model, smoothed[group], absmax, alpha)
    normalise_rows(model, target_nodes(model, recipe["row_normalised"]))
    names = [n.name for n in target_nodes(model, groups)]
    with tempfile.TemporaryDirectory(dir=out_path.parent) as tmp:
        rewritten = Path(tmp) / "rewritten.onnx"
        onnx.save(model, str(rewritten))
        quiet = logging.getLogger()  # the quantiser logs advice on pre-processing at WARNING
        previous = quiet.level
        quiet.setLevel(logging.ERROR)
        try:
            quantize_dynamic(
                str(rewritten),
                str(out_path),
                per_channel=True,
                weight_type=QuantType.QUInt8,
                nodes_to_quantize=names,
                # the fused graph's contrib ops (Attention, SkipLayerNorm) carry no type information
                extra_options={"DefaultTensorType": 1},
            )
        finally:
            quiet.setLevel(previous)
    return len(names)


def export_int8(fp32_folder: Path, dest: Path, load_runtime: Callable[[Path, dict], object]) -> dict:
    """Builds, checks and writes the int8 export of ``fp32_folder`` into ``dest`` (atomically); returns its
    manifest. ``load_runtime(folder, manifest)`` makes an object with ``embed_one``/``token_ids`` (the
    embedder's ONNX runtime class). Raises :class:`QuantisationRefused` when the check fails."""
    fp32_manifest = json.loads((fp32_folder / "export.json").read_text(encoding="utf-8"))
    fp32 = load_runtime(fp32_folder, fp32_manifest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    try:
        shutil.copyfile(fp32_folder / "tokenizer.json", tmp / "tokenizer.json")  # identical token ids
        quantised = build_int8_graph(fp32_folder / "model.onnx", tmp / "model.onnx", fp32._tokenizer)
        manifest = {**fp32_manifest, "precision": "int8", "fp32_export": fp32_folder.name}
        int8 = load_runtime(tmp, manifest)
        mixed = Int8MiniLM(int8, fp32, INT8_RECIPE["int8_tokens"])
        probes = probe_strings()
        in_window = sum(mixed.uses_int8(p) for p in probes)
        worst = check_agreement(fp32.embed_one, mixed.embed_one, probes)
        manifest.update(
            recipe=INT8_RECIPE,
            quantised_nodes=quantised,
            probe_strings=len(probes),
            probe_strings_int8=in_window,
            probe_min_cosine=worst,
        )
        (tmp / "export.json").write_text(json.dumps(manifest, indent=2), encoding="utf-8")
        try:
            os.replace(tmp, dest)
        except OSError as exc:
            if not (dest / "export.json").is_file():
                raise OSError(f"cannot move the int8 export into {dest} ({exc}); delete {dest}") from exc
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return manifest


def ensure_int8_export(fp32_folder: Path, load_runtime: Callable[[Path, dict], object], lock) -> Path | None:
    """The int8 export next to ``fp32_folder`` (made at first use, under ``lock(path)``), or None -- with
    one line on stderr -- when the recipe is refused for this model or the quantisation tools are
    missing; a refusal is remembered (``<name>.refused``) so later starts go straight to fp32."""
    dest = fp32_folder.parent / int8_export_name(fp32_folder)
    refused = dest.with_name(dest.name + ".refused")
    if (dest / "export.json").is_file():
        return dest
    if refused.is_file():
        print(
            f"MiniLM: int8 export refused earlier ({refused.read_text().strip()}); using fp32",
            file=sys.stderr,
        )
        return None
    with lock(dest.with_name(dest.name + ".lock")):
        if (dest / "export.json").is_file():
            return dest
        print(
            f"MiniLM: quantising the ONNX export to int8 once, into {dest} ...", file=sys.stderr, flush=True
        )
        try:
            export_int8(fp32_folder, dest, load_runtime)
        except (QuantisationRefused, ImportError) as exc:
            reason = f"{type(exc).__name__}: {exc}"
            if isinstance(exc, QuantisationRefused):
                refused.write_text(reason + "\n", encoding="utf-8")
            print(f"MiniLM: int8 export refused ({reason}); using fp32", file=sys.stderr)
            return None
    return dest
