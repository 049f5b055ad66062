"""Commonsense knowledge: text embedders (eqs. 1-2), category names, and multi-prompt sets (eq. 6).

Names are resolved lazily so that importing ``igv.knowledge`` (e.g. by the CLI) does not load numpy-heavy
or torch-heavy modules until they are used.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "normalise_category": "categories",
    "Vocabulary": "categories",
    "TextEmbedder": "embeddings",
    "MiniLMEmbedder": "embeddings",
    "NumberbatchEmbedder": "embeddings",
    "make_embedder": "embeddings",
    "ContextKnowledge": "prompts",
    "PromptSet": "prompts",
    "build_prompt_set": "prompts",
    "derive_offline_knowledge": "prompts",
    "DEFAULT_WEIGHTS": "prompts",
    "DEFAULT_TEMPLATES": "prompts",
    "LLMConfig": "llm",
    "ask_context_knowledge": "llm",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'igv.knowledge' has no attribute {name!r}")
    return getattr(importlib.import_module(f"igv.knowledge.{module}"), name)
