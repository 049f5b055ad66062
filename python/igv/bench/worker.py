"""The process that runs pairs: its setup, and what it keeps between pairs (the embedder, a few houses).

Each process (the driver itself, a pool worker, a Ray worker) holds one embedder and a handful of
loaded houses, so that consecutive pairs of one episode load neither twice.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

_STATE: dict[str, Any] = {"embedder": None, "worlds": {}, "slot": "main"}
_MAX_WORLDS = 4  # pairs arrive grouped by episode, so a few houses cover the ones in flight


def init_worker(torch_threads: int = 1, slots=None) -> None:
    """Per-process setup: torch threads (on a small shared machine one thread per worker is ~10x faster
    than the default pool of threads fighting for the cores) and this worker's embedding-cache slot."""
    if torch_threads > 0:
        os.environ.setdefault("OMP_NUM_THREADS", str(torch_threads))
        # Only when torch is already loaded: the ONNX embedder never imports it (seconds per worker),
        # and the torch embedder pins its own threads when it loads.
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(torch_threads)
    if slots is not None:
        _STATE["slot"] = f"slot{slots.get()}"


def init_pool_worker(torch_threads: int = 1, slots=None) -> None:
    """``init_worker`` for a pool process that also dies with the driver: a driver killed without the
    chance to shut its pool down (``kill``, OOM) would otherwise leave workers computing for nobody."""
    exit_with_parent()
    init_worker(torch_threads, slots)


def exit_with_parent() -> None:
    """Linux: ask the kernel to SIGTERM this process when its parent dies (prctl PR_SET_PDEATHSIG)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM))


def get_embedder(cache_root: str | None, config=None):
    """This process's text embedder for the run config's ``perception.embedder`` (default: MiniLM, auto
    backend), made on first use; its cache lives in this worker's slot of ``cache_root`` (None: none)."""
    from igv.config import EmbedderConfig

    config = config or EmbedderConfig()
    key = config.model_dump_json()
    if _STATE["embedder"] is None or _STATE.get("embedder_key") != key:
        from igv.runs.backends import make_embedder

        cache = None if cache_root is None else Path(cache_root) / _STATE["slot"]
        _STATE["embedder"] = make_embedder(config, cache_dir=cache)
        _STATE["embedder_key"] = key
    return _STATE["embedder"]


def flush_embedder() -> None:
    """Writes the embedder's new cache rows, if an embedder was made (OSError: e.g. a full disk)."""
    if _STATE["embedder"] is not None:
        _STATE["embedder"].flush()


def get_world(houses: str | None, name: str, dataset: str = "procthor"):
    """The house at T by name, cached per worker (the oldest of a few is dropped)."""
    from igv.bench.datasets import load_world

    worlds: dict = _STATE["worlds"]
    key = (dataset, houses, name)
    if key not in worlds:
        if len(worlds) >= _MAX_WORLDS:
            worlds.pop(next(iter(worlds)))
        worlds[key] = load_world(dataset, houses, name)
    return worlds[key]
