"""The LLM client against a real HTTP server on 127.0.0.1 speaking the OpenAI chat-completions format."""

import json
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from typer.testing import CliRunner

from igv.cli import app
from igv.knowledge.llm import (
    ChatCompletionsClient,
    LLMAnswerError,
    LLMConfig,
    LLMConnectionError,
    LLMError,
    LLMHTTPError,
    ask_context_knowledge,
    knowledge_cache_path,
)
from igv.knowledge.prompts import PromptSet

GOOD_ANSWER = {
    "rooms": ["living room", "Dining Room", "bedroom"],
    "furniture": ["side table", "shelf", "dining table"],
    "objects": ["flowers", "candle", "book", "picture frame"],
}


class FakeOpenAI(ThreadingHTTPServer):
    """Local chat-completions server; ``mode`` picks the behaviour of the next requests."""

    daemon_threads = True

    def __init__(self) -> None:
        super().__init__(("127.0.0.1", 0), _Handler)
        self.mode = "good"
        self.answer_late = threading.Event()  # set at teardown: a "timeout" request then answers
        self.requests: list[dict] = []
        self.headers_seen: list[dict] = []

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/v1"


def _chat_response(content: str) -> dict:
    return {
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "created": 0,
        "model": "test-model",
        "choices": [
            {"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}
        ],
        "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2},
    }


class _Handler(BaseHTTPRequestHandler):
    server: FakeOpenAI

    def log_message(self, *args) -> None:  # keep test output clean
        pass

    def do_POST(self) -> None:  # noqa: N802 (http.server naming)
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        self.server.requests.append({"path": self.path, "body": body})
        self.server.headers_seen.append(dict(self.headers))
        mode = self.server.mode
        if mode == "http500":
            self._send(500, b'{"error": {"message": "model crashed"}}')
            return
        if mode == "timeout":
            self.server.answer_late.wait(60.0)  # far beyond the client's timeout
        contents = {
            "good": json.dumps(GOOD_ANSWER),
            "timeout": json.dumps(GOOD_ANSWER),
            "fenced": "```json\n" + json.dumps(GOOD_ANSWER) + "\n```",
            "prose": "A vase is usually found in the living room, on a side table.",
            "missing_key": json.dumps({"rooms": ["living room"], "furniture": ["shelf"]}),
            "wrong_type": json.dumps({**GOOD_ANSWER, "rooms": "living room"}),
            "empty_list": json.dumps({**GOOD_ANSWER, "objects": []}),
        }
        if mode == "not_chat":
            payload = {"result": "ok"}
        else:
            payload = _chat_response(contents[mode])
        self._send(200, json.dumps(payload).encode())

    def _send(self, status: int, data: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        try:
            self.wfile.write(data)
        except (BrokenPipeError, ConnectionResetError):  # the client gave up (timeout test)
            pass


@pytest.fixture
def server():
    srv = FakeOpenAI()
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    thread.start()
    yield srv
    srv.answer_late.set()
    srv.shutdown()
    srv.server_close()
    thread.join(timeout=5)


def _config(srv: FakeOpenAI, **kw) -> LLMConfig:
    return LLMConfig(base_url=srv.base_url, model="test-model", timeout_s=kw.pop("timeout_s", 5.0), **kw)


def test_good_answer_is_parsed_cached_and_truncated(server, tmp_path):
    knowledge = ask_context_knowledge("Vase", _config(server), cache_dir=tmp_path)
    assert knowledge.rooms == ("living room", "dining room")
    assert knowledge.furniture == ("side table", "shelf")
    assert knowledge.objects == ("flowers", "candle", "book")

    request = server.requests[0]
    assert request["path"] == "/v1/chat/completions"
    assert request["body"]["model"] == "test-model"
    assert request["body"]["response_format"] == {"type": "json_object"}
    assert [m["role"] for m in request["body"]["messages"]] == ["system", "user"]
    assert "vase" in request["body"]["messages"][1]["content"]

    cache_file = knowledge_cache_path(tmp_path, "vase", "test-model")
    assert json.loads(cache_file.read_text())["knowledge"]["objects"] == GOOD_ANSWER["objects"]
    server.mode = "http500"  # a second ask must not reach the server at all
    again = ask_context_knowledge("vase", _config(server), cache_dir=tmp_path, top_k={"objects": 4})
    assert len(server.requests) == 1
    assert again.objects == ("flowers", "candle", "book", "picture frame")  # the cache keeps the full answer


def test_cache_is_keyed_by_model(server, tmp_path):
    ask_context_knowledge("vase", _config(server), cache_dir=tmp_path)
    other = LLMConfig(base_url=server.base_url, model="other-model", timeout_s=5.0)
    ask_context_knowledge("vase", other, cache_dir=tmp_path)
    assert len(server.requests) == 2
    assert server.requests[1]["body"]["model"] == "other-model"


def test_fenced_json_is_accepted(server):
    server.mode = "fenced"
    assert ask_context_knowledge("vase", _config(server)).rooms[0] == "living room"


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        ("prose", "not JSON"),
        ("missing_key", r"missing key\(s\) \['objects'\]"),
        ("wrong_type", "'rooms' must be a list"),
        ("empty_list", "'objects' is an empty list"),
        ("not_chat", "not a chat-completions JSON object"),
    ],
)
def test_malformed_answers_are_rejected_and_not_cached(server, tmp_path, mode, message):
    server.mode = mode
    with pytest.raises(LLMAnswerError, match=message):
        ask_context_knowledge("vase", _config(server), cache_dir=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_http_500(server):
    server.mode = "http500"
    with pytest.raises(LLMHTTPError, match="HTTP 500.*model crashed") as info:
        ask_context_knowledge("vase", _config(server))
    assert info.value.status == 500


def test_timeout(server):
    server.mode = "timeout"
    start = time.monotonic()
    with pytest.raises(LLMConnectionError, match=r"did not answer within 0\.3 s"):
        ask_context_knowledge("vase", _config(server, timeout_s=0.3))
    # Gave up at its timeout, not when the server answers (60 s); the bound is loose so load cannot fail it.
    assert time.monotonic() - start < 30.0


def test_connection_refused():
    with socket.socket() as probe:  # a port that nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    config = LLMConfig(base_url=f"http://127.0.0.1:{port}/v1", model="m", timeout_s=2.0)
    with pytest.raises(LLMConnectionError, match="cannot reach LLM endpoint.*is the server running"):
        ask_context_knowledge("vase", config)


def test_api_key_from_named_env_var(server, monkeypatch):
    monkeypatch.setenv("IGV_TEST_LLM_KEY", "sk-test-123")
    ChatCompletionsClient(_config(server, api_key_env="IGV_TEST_LLM_KEY")).complete(
        [{"role": "user", "content": "hi"}]
    )
    assert server.headers_seen[-1]["Authorization"] == "Bearer sk-test-123"
    monkeypatch.delenv("IGV_TEST_LLM_KEY")
    with pytest.raises(LLMError, match="IGV_TEST_LLM_KEY"):
        ask_context_knowledge("vase", _config(server, api_key_env="IGV_TEST_LLM_KEY"))


def test_config_validation():
    with pytest.raises(ValueError, match="http"):
        LLMConfig(base_url="127.0.0.1:8000", model="m")
    with pytest.raises(ValueError, match="timeout"):
        LLMConfig(base_url="http://x", model="m", timeout_s=0)


def test_cli_with_llm(server, tmp_path):
    out = tmp_path / "vase.json"
    args = [
        "prompts",
        "build",
        "--target",
        "vase",
        "--llm-base-url",
        server.base_url,
        "--llm-model",
        "test-model",
        "--cache-dir",
        str(tmp_path / "cache"),
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ps = PromptSet.load(out)
    assert ps.source == "llm:test-model"
    assert ps.prompts == (
        "a photo of a vase",
        "a photo of a vase on a side table or a shelf",
        "a photo of a vase next to flowers, a candle and a book",
        "a photo of a living room or a dining room",
    )


def test_cli_endpoint_down(tmp_path):
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    args = [
        "prompts",
        "build",
        "--target",
        "vase",
        "--llm-base-url",
        f"http://127.0.0.1:{port}/v1",
        "--llm-model",
        "m",
        "--llm-timeout",
        "2",
        "--cache-dir",
        str(tmp_path),
        "--out",
        str(tmp_path / "o.json"),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 1 and "cannot reach LLM endpoint" in result.output
    assert not (tmp_path / "o.json").exists()
