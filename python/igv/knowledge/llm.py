"""The LLM offline stage of Sec. II-B: ask an OpenAI-compatible chat-completions endpoint for a target's
context knowledge (rooms, supporting furniture, co-occurring objects).

Plain ``urllib`` (no extra dependency). Every request has a timeout. Failures map to three exception
types so callers can tell them apart: :class:`LLMConnectionError` (refused, unreachable, timed out),
:class:`LLMHTTPError` (a non-2xx answer) and :class:`LLMAnswerError` (a 2xx answer that is not the JSON
we asked for). A malformed answer is rejected as a whole, never partly used. Validated answers are
cached on disk keyed by (target, model, question version), so a benchmark sweep asks each question once.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import urllib.error
import urllib.request
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from igv.knowledge.categories import normalise_category
from igv.knowledge.prompts import DEFAULT_TOP_K, ContextKnowledge

# Bump when the question changes, so cached answers to the old question are not reused.
QUESTION_VERSION = 1

SYSTEM_PROMPT = (
    "You are a household commonsense assistant for a home robot. Answer only with a JSON object, "
    "no prose, no markdown."
)
QUESTION_TEMPLATE = (
    "Where in a typical home is a {target} found? Reply with a JSON object with exactly these keys:\n"
    '  "rooms": room types the {target} is usually in,\n'
    '  "furniture": furniture or surfaces the {target} usually rests on,\n'
    '  "objects": small objects usually seen next to the {target}.\n'
    "Each value is a list of 1 to 5 short lower-case English nouns, most likely first. "
    'Example for "toothbrush": {{"rooms": ["bathroom"], "furniture": ["sink", "shelf"], '
    '"objects": ["toothpaste", "soap", "towel"]}}'
)

_FENCED_JSON = re.compile(r"^```(?:json)?\s*(.*?)\s*```$", re.DOTALL)


class LLMError(RuntimeError):
    """Base class of the LLM client's errors."""


class LLMConnectionError(LLMError):
    """The endpoint could not be reached, refused the connection or did not answer in time."""


class LLMHTTPError(LLMError):
    """The endpoint answered with a non-success HTTP status."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


class LLMAnswerError(LLMError):
    """The endpoint answered, but not with the JSON we asked for."""


@dataclass(frozen=True)
class LLMConfig:
    """How to reach the endpoint. ``base_url`` is the API root, e.g. ``http://127.0.0.1:8000/v1``."""

    base_url: str
    model: str
    api_key_env: str | None = None
    timeout_s: float = 30.0
    temperature: float = 0.0
    json_mode: bool = True  # sends response_format={"type": "json_object"}

    def __post_init__(self) -> None:
        if not self.base_url.startswith(("http://", "https://")):
            raise ValueError(f"llm base_url must start with http:// or https://, got {self.base_url!r}")
        if not self.model.strip():
            raise ValueError("llm model must be non-empty")
        if not (self.timeout_s > 0):
            raise ValueError(f"llm timeout_s must be > 0, got {self.timeout_s}")

    @property
    def endpoint(self) -> str:
        return self.base_url.rstrip("/") + "/chat/completions"

    def api_key(self) -> str | None:
        """The key from ``api_key_env``; a named variable that is unset is an error, not silently skipped."""
        if self.api_key_env is None:
            return None
        key = os.environ.get(self.api_key_env)
        if not key:
            raise LLMError(f"environment variable {self.api_key_env!r} (the LLM API key) is not set")
        return key


class ChatCompletionsClient:
    """Minimal client for ``POST {base_url}/chat/completions`` (OpenAI wire format)."""

    def __init__(self, config: LLMConfig) -> None:
        self.config = config

    def complete(self, messages: list[dict[str, str]]) -> str:
        """Send ``messages``; return the first choice's message content (a string)."""
        cfg = self.config
        body: dict = {"model": cfg.model, "messages": messages, "temperature": cfg.temperature}
        if cfg.json_mode:
            body["response_format"] = {"type": "json_object"}
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        key = cfg.api_key()
        if key:
            headers["Authorization"] = f"Bearer {key}"
        request = urllib.request.Request(
            cfg.endpoint, data=json.dumps(body).encode(), headers=headers, method="POST"
        )
        raw = self._send(request)
        return _content_of(raw, cfg.endpoint)

    def _send(self, request: urllib.request.Request) -> bytes:
        url, timeout = self.config.endpoint, self.config.timeout_s
        try:
            with urllib.request.urlopen(request, timeout=timeout) as response:
                return response.read()
        except urllib.error.HTTPError as exc:
            detail = exc.read()[:300].decode("utf-8", "replace") if exc.fp is not None else ""
            raise LLMHTTPError(
                f"LLM endpoint {url} answered HTTP {exc.code} {exc.reason}: {detail}", exc.code
            ) from exc
        except urllib.error.URLError as exc:
            if isinstance(exc.reason, TimeoutError):
                raise LLMConnectionError(f"LLM endpoint {url} did not answer within {timeout} s") from exc
            raise LLMConnectionError(
                f"cannot reach LLM endpoint {url}: {exc.reason}; "
                "is the server running and the base URL right?"
            ) from exc
        except TimeoutError as exc:  # timeout while reading the body (socket.timeout is an alias)
            raise LLMConnectionError(f"LLM endpoint {url} did not answer within {timeout} s") from exc
        except (ConnectionError, OSError) as exc:
            raise LLMConnectionError(f"connection to LLM endpoint {url} failed: {exc}") from exc


def _content_of(raw: bytes, url: str) -> str:
    try:
        payload = json.loads(raw)
        content = payload["choices"][0]["message"]["content"]
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        raise LLMAnswerError(
            f"{url}: response is not a chat-completions JSON object ({exc!r}): {raw[:200]!r}"
        ) from exc
    if not isinstance(content, str):
        raise LLMAnswerError(f"{url}: message content is {type(content).__name__}, expected a string")
    return content


def parse_knowledge_answer(content: str, target: str) -> ContextKnowledge:
    """Parse the model's message content into :class:`ContextKnowledge`, or raise LLMAnswerError.

    Accepts a bare JSON object or one wrapped in a single markdown code fence (a common habit of chat
    models); anything else (prose, missing keys, wrong types, empty lists) is rejected.
    """
    text = content.strip()
    fenced = _FENCED_JSON.match(text)
    if fenced:
        text = fenced.group(1)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise LLMAnswerError(f"LLM answer for {target!r} is not JSON ({exc}): {content[:200]!r}") from exc
    try:
        return ContextKnowledge.from_dict(data, target, where=f"LLM answer for {target!r}")
    except ValueError as exc:
        raise LLMAnswerError(str(exc)) from exc


def knowledge_cache_path(cache_dir: Path, target: str, model: str) -> Path:
    """Cache file for (target, model, question version)."""
    words = normalise_category(target)
    digest = hashlib.sha256(json.dumps([words, model, QUESTION_VERSION]).encode()).hexdigest()[:16]
    slug = re.sub(r"[^a-z0-9]+", "-", words).strip("-")
    return cache_dir / f"llm-knowledge-{slug}-{digest}.json"


def ask_context_knowledge(
    target: str,
    config: LLMConfig,
    cache_dir: str | Path | None = None,
    top_k: Mapping[str, int] = DEFAULT_TOP_K,
) -> ContextKnowledge:
    """The target's context knowledge from the LLM (cached), truncated to ``top_k`` entries per list.

    A cache file that no longer validates is ignored with a warning and the question is asked again.
    """
    words = normalise_category(target)
    cache_file = knowledge_cache_path(Path(cache_dir), words, config.model) if cache_dir is not None else None
    if cache_file is not None and cache_file.exists():
        try:
            cached = json.loads(cache_file.read_text(encoding="utf-8"))
            return parse_knowledge_answer(cached["answer"], words).truncated(top_k)
        except (ValueError, KeyError, TypeError, LLMAnswerError) as exc:
            warnings.warn(f"ignoring unusable LLM cache file {cache_file}: {exc}", stacklevel=2)
    messages = [
        {"role": "system", "content": SYSTEM_PROMPT},
        {"role": "user", "content": QUESTION_TEMPLATE.format(target=words)},
    ]
    content = ChatCompletionsClient(config).complete(messages)
    knowledge = parse_knowledge_answer(content, words)  # raises before anything is cached
    if cache_file is not None:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        record = {
            "target": words,
            "model": config.model,
            "base_url": config.base_url,
            "question_version": QUESTION_VERSION,
            "answer": content,
            "knowledge": knowledge.to_dict(),
        }
        cache_file.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return knowledge.truncated(top_k)
