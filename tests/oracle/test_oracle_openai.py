"""OpenAIOracle through the real openai SDK against a real local HTTP server."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from zestnav.oracle import (
    OpenAIOracle,
    OracleBackendError,
    OracleConfig,
    OracleNotConfiguredError,
    OracleRequest,
    default_profile,
)
from zestnav.oracle.openai_backend import OLLAMA_BASE_URL, resolve_endpoint

from zestnav.oracle.fake_server import FakeChatServer, Reply

SECRET = "sk-test-SECRET-4f9c2b7e1d"


def _cfg(base_url, **kw):
    base = dict(base_url=base_url, timeout_s=2.0, max_retries=2, backoff_s=0.01, backoff_factor=1.0,
                backoff_max_s=0.05, model="gpt-4o")
    base.update(kw)
    return OracleConfig(**base)


@pytest.fixture
def req(scene):
    image, labels, _ = scene
    return OracleRequest(image=image, labels=labels, n_regions=4, request_id="img-1")


@pytest.fixture
def server():
    with FakeChatServer(default_text="```python\n[0.9, 0.6, 0.2, 0.0]\n```") as srv:
        yield srv


def test_valid_answer_and_request_contents(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    oracle = OpenAIOracle(_cfg(server.base_url, temperature=0.3, max_tokens=77))
    (ans,) = oracle.query(req)
    np.testing.assert_allclose(ans.values, [0.9, 0.6, 0.2, 0.0])
    assert ans.error is None and ans.model == "fake-vlm-1"
    assert ans.prompt_tokens == 321 and ans.completion_tokens == 7
    assert ans.latency_s > 0 and ans.attempts == 1
    (got,) = server.requests
    assert got["path"] == "/v1/chat/completions"
    body = got["body"]
    assert body["model"] == "gpt-4o" and body["temperature"] == 0.3 and body["max_tokens"] == 77
    assert "n" not in body  # n is only sent for several samples
    assert server.headers[0]["authorization"] == f"Bearer {SECRET}"
    user = body["messages"][-1]
    assert body["messages"][0]["role"] == "system"
    text = user["content"][0]["text"]
    assert "TerraSentia" in text and "exactly 4 numbers" in text
    url = user["content"][1]["image_url"]["url"]
    assert url.startswith("data:image/jpeg;base64,")
    assert base64.b64decode(url.split(",", 1)[1])[:2] == b"\xff\xd8"  # a JPEG


def test_png_and_longest_side(server, req, monkeypatch):
    import cv2

    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    cfg = _cfg(server.base_url).replace(image={"format": "png", "longest_side_px": 20, "detail": "omit"})
    OpenAIOracle(cfg).query(req)
    part = server.requests[0]["body"]["messages"][-1]["content"][1]["image_url"]
    assert "detail" not in part
    raw = base64.b64decode(part["url"].split(",", 1)[1])
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    decoded = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    assert max(decoded.shape[:2]) == 20  # 30x40 scaled to longest side 20


def test_malformed_answer_is_an_answer_with_error(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(texts=["I'm sorry, I can't help with that."]))
    (ans,) = OpenAIOracle(_cfg(server.base_url)).query(req)
    assert np.isnan(ans.values).all() and "refused" in ans.error
    server.script(Reply(texts=["[0.9, 0.6]"]))
    (ans,) = OpenAIOracle(_cfg(server.base_url)).query(req)
    np.testing.assert_allclose(ans.values, [0.9, 0.6, np.nan, np.nan], equal_nan=True)
    assert ans.error.startswith("partial")
    server.script(Reply(texts=["[0.9, 0.6]"]))
    (ans,) = OpenAIOracle(_cfg(server.base_url, parse_policy="strict")).query(req)
    assert np.isnan(ans.values).all() and ans.error.startswith("strict")


def test_429_then_success_retries(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    waits = []
    server.script(Reply(status=429, headers={"retry-after": "0.02"}), Reply(status=503))
    (ans,) = OpenAIOracle(_cfg(server.base_url), sleep=waits.append).query(req)
    np.testing.assert_allclose(ans.values, [0.9, 0.6, 0.2, 0.0])
    assert ans.attempts == 3 and len(server.requests) == 3
    assert waits[0] == pytest.approx(0.02) and waits[1] == pytest.approx(0.01)


def test_500_exhausts_retries(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(*[Reply(status=500)] * 3)
    with pytest.raises(OracleBackendError, match=r"3 attempt.*HTTP 500"):
        OpenAIOracle(_cfg(server.base_url), sleep=lambda s: None).query(req)
    assert len(server.requests) == 3


def test_non_retryable_error_fails_at_once(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(status=401))
    with pytest.raises(OracleBackendError, match=r"HTTP 401.*OPENAI_API_KEY") as info:
        OpenAIOracle(_cfg(server.base_url)).query(req)
    assert SECRET not in str(info.value)
    assert len(server.requests) == 1


def test_answer_slower_than_timeout(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(delay_s=1.0), Reply(delay_s=1.0))
    oracle = OpenAIOracle(_cfg(server.base_url, timeout_s=0.25, max_retries=1), sleep=lambda s: None)
    with pytest.raises(OracleBackendError, match="timeout"):
        oracle.query(req)
    # a slow first attempt followed by a fast one succeeds
    server.script(Reply(delay_s=1.0))
    (ans,) = OpenAIOracle(_cfg(server.base_url, timeout_s=0.25, max_retries=1), sleep=lambda s: None).query(req)
    assert ans.attempts == 2 and ans.error is None


def test_n_greater_than_one_native(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(texts=["[0.1, 0.1, 0.1, 0.1]", "[0.2, 0.2, 0.2, 0.2]", "[0.3, 0.3, 0.3, 0.3]"]))
    answers = OpenAIOracle(_cfg(server.base_url, samples_per_query=3)).query(req)
    assert [a.sample_index for a in answers] == [0, 1, 2]
    np.testing.assert_allclose([a.values[0] for a in answers], [0.1, 0.2, 0.3])
    assert len(server.requests) == 1 and server.requests[0]["body"]["n"] == 3
    # usage is attributed to the first answer of the request
    assert answers[0].completion_tokens == 21 and answers[1].completion_tokens is None


def test_n_ignored_by_server_is_topped_up(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(*[Reply(honour_n=False)] * 3)
    answers = OpenAIOracle(_cfg(server.base_url, samples_per_query=3)).query(req)
    assert len(answers) == 3 and len(server.requests) == 3
    assert "n" not in server.requests[1]["body"]
    native = OpenAIOracle(_cfg(server.base_url, samples_per_query=3, n_strategy="native"))
    server.script(Reply(honour_n=False))
    assert len(native.query(req)) == 1


def test_repeat_strategy(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    answers = OpenAIOracle(_cfg(server.base_url, samples_per_query=2, n_strategy="repeat")).query(req)
    assert len(answers) == 2 and len(server.requests) == 2
    assert all("n" not in r["body"] for r in server.requests)


def test_no_choices_and_empty_content(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(texts=[""]))
    (ans,) = OpenAIOracle(_cfg(server.base_url)).query(req)
    assert np.isnan(ans.values).all() and "no text" in ans.error
    server.script(Reply(body={"id": "x", "object": "chat.completion", "created": 0, "model": "m"}))
    with pytest.raises(OracleBackendError, match="choices"):
        OpenAIOracle(_cfg(server.base_url)).query(req)


def test_connection_refused(req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    with FakeChatServer() as srv:
        url = srv.base_url
    with pytest.raises(OracleBackendError, match="connection failed|timeout"):
        OpenAIOracle(_cfg(url, max_retries=1), sleep=lambda s: None).query(req)


def test_missing_key_and_base_url(req, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    oracle = OpenAIOracle(OracleConfig())
    with pytest.raises(OracleNotConfiguredError) as info:
        oracle.query(req)
    msg = str(info.value)
    assert "OPENAI_API_KEY" in msg and "OPENAI_BASE_URL" in msg and OLLAMA_BASE_URL in msg


def test_base_url_from_environment_without_key(server, req, monkeypatch):
    """A local server (Ollama-style) needs no key: OPENAI_BASE_URL alone is enough."""
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.setenv("OPENAI_BASE_URL", server.base_url)
    (ans,) = OpenAIOracle(OracleConfig(model="llava", max_retries=0)).query(req)
    assert ans.error is None
    assert server.requests[0]["body"]["model"] == "llava"


def test_resolve_endpoint_precedence():
    cfg = OracleConfig(base_url="http://a:1/v1", api_key_env="MY_KEY")
    assert resolve_endpoint(cfg, {"OPENAI_BASE_URL": "http://b:2/v1", "MY_KEY": "k"}) == ("http://a:1/v1", "k")
    assert resolve_endpoint(OracleConfig(), {"OPENAI_BASE_URL": "http://b:2/v1/"}) == ("http://b:2/v1", None)
    assert resolve_endpoint(OracleConfig(), {})[0] == "https://api.openai.com/v1"


@pytest.mark.parametrize("url", ["localhost:11434/v1", "not a url", "ftp://host/v1", "http://", "http://h:port/v1"])
def test_malformed_base_url_is_a_config_error_before_any_request(url, req, monkeypatch):
    from pydantic import ValidationError

    from zestnav.errors import ConfigError

    with pytest.raises(ValidationError, match="http\\(s\\) URL"):
        OracleConfig(base_url=url)
    monkeypatch.setenv("OPENAI_BASE_URL", url)
    with pytest.raises(ConfigError, match=r"\$OPENAI_BASE_URL: expected an http\(s\) URL"):
        resolve_endpoint(OracleConfig())
    with pytest.raises(ConfigError, match="OPENAI_BASE_URL"):
        OpenAIOracle(OracleConfig(), sleep=lambda s: pytest.fail("no retry for a bad URL")).query(req)
    monkeypatch.setenv("OPENAI_BASE_URL", "http://user:sk-URL-SECRET-1@[::1/v1")
    with pytest.raises(ConfigError) as info:
        resolve_endpoint(OracleConfig())
    assert "URL-SECRET" not in str(info.value)


def test_prompt_contains_profile_and_n():
    oracle = OpenAIOracle(OracleConfig(), default_profile())
    text = oracle.prompt(17)
    prof = default_profile()
    assert prof.name in text and "skid-steer" in text
    assert f"{prof.ground_clearance_m:g} m" in text and f"{prof.mobility.max_step_m:g} m" in text
    for t in prof.reference_terrains:
        assert t.name in text
    assert "17 numbered regions" in text and "exactly 17 numbers" in text and "region i+1" in text


def test_max_completion_tokens_param(server, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    OpenAIOracle(_cfg(server.base_url, token_limit_param="max_completion_tokens", max_tokens=55)).query(req)
    body = server.requests[0]["body"]
    assert body["max_completion_tokens"] == 55 and "max_tokens" not in body


def test_key_absent_from_debug_logs(server, req, monkeypatch, caplog):
    """Even with every logger at DEBUG (ours, the SDK's, the HTTP client's) the key never shows."""
    import logging

    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(status=429), Reply(status=401))
    import contextlib

    import openai  # noqa: F401 - imported before DEBUG is switched on (keeps the test fast)

    with contextlib.ExitStack() as stack:
        for name in ("openai", "httpx", "httpx2", "httpcore", "zestnav"):
            stack.enter_context(caplog.at_level(logging.DEBUG, logger=name))
        with pytest.raises(OracleBackendError) as info:
            OpenAIOracle(_cfg(server.base_url), sleep=lambda s: None).query(req)
    assert caplog.records  # the SDK did log at DEBUG
    for rec in caplog.records:
        assert SECRET not in rec.getMessage()
        assert SECRET not in str(rec.args)
    assert SECRET not in str(info.value) and SECRET not in repr(info.value)


def test_async_wall_clock_with_http_backend(server, req, monkeypatch):
    import time as _time

    from zestnav.oracle import AsyncOracle

    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(delay_s=0.2))
    with AsyncOracle(OpenAIOracle(_cfg(server.base_url)), clock="wall") as ao:
        t0 = _time.monotonic()
        assert ao.submit(req, 10.0, context={"pose": (1.0, 2.0, 0.3)})
        assert ao.poll(10.0) == []  # not blocking, not there yet
        (d,) = ao.drain(timeout_s=10)
    assert d.context == {"pose": (1.0, 2.0, 0.3)} and d.capture_time_s == 10.0
    assert d.answer.latency_s >= 0.2 and d.arrival_time_s >= 10.0 + 0.2 - 0.02
    assert _time.monotonic() - t0 >= 0.2
