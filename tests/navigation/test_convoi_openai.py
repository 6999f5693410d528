"""The CoNVOI-style path choice through the real openai SDK against a real local HTTP server."""

from __future__ import annotations

import base64

import cv2
import numpy as np
import pytest

from zestnav.config import ZestConfig
from zestnav.errors import ConfigError
from zestnav.navigation.bench import run_benchmark
from zestnav.navigation.convoi import (
    OpenAIPathChoiceOracle,
    PathChoiceRequest,
    SimulatedPathChoiceOracle,
    make_path_choice_oracle,
)
from zestnav.navigation.episode import run_episode
from zestnav.oracle import OracleConfig, OracleNotConfiguredError
from zestnav.oracle.fake_server import FakeChatServer, Reply

SECRET = "sk-test-SECRET-path-9d3e"


def _ocfg(base_url, **kw):
    base = dict(base_url=base_url, timeout_s=2.0, max_retries=1, backoff_s=0.01, backoff_factor=1.0,
                backoff_max_s=0.02, model="gpt-4o")
    base.update(kw)
    return OracleConfig(**base)


def _request(n_paths=5, goal_text="8.0 m away, 20 degrees to the left"):
    image = np.zeros((48, 64, 3), np.uint8)
    image[:, :32] = (200, 30, 30)  # a red left half: the decoded image must keep the colours (RGB, not BGR)
    return PathChoiceRequest(image, np.zeros((n_paths, 48, 64), bool), np.zeros(n_paths), goal_text=goal_text,
                             request_id="img-1")


@pytest.fixture
def server():
    with FakeChatServer(default_text="Path 4 stays on the gravel.") as srv:
        yield srv


def test_path_choice_parses_the_reply_and_sends_the_prompt_and_the_drawn_image(server, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    oracle = OpenAIPathChoiceOracle(_ocfg(server.base_url, image={"format": "png"}), robot_name="Husky")
    ans = oracle.choose(_request())
    assert ans.choice == 3 and ans.error is None  # "Path 4" -> index 3
    assert ans.raw_text == "Path 4 stays on the gravel." and ans.model == "fake-vlm-1"
    assert ans.prompt_tokens == 321 and ans.completion_tokens == 7 and ans.latency_s > 0
    assert oracle.name == "openai-path-choice:gpt-4o"
    (got,) = server.requests
    assert got["path"] == "/v1/chat/completions" and got["body"]["model"] == "gpt-4o"
    assert server.headers[0]["authorization"] == f"Bearer {SECRET}"
    text_part, image_part = got["body"]["messages"][-1]["content"]
    assert "Husky" in text_part["text"] and "5 numbered candidate paths" in text_part["text"]
    assert "8.0 m away, 20 degrees to the left" in text_part["text"]
    url = image_part["image_url"]["url"]
    assert url.startswith("data:image/png;base64,")
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (48, 64, 3)
    np.testing.assert_array_equal(decoded[10, 5], (30, 30, 200))  # BGR of the red half, losslessly
    np.testing.assert_array_equal(decoded[10, 50], (0, 0, 0))


@pytest.mark.parametrize("reply, error", [
    (Reply(texts=["I would rather not say."]), "no path number in 1..5"),
    (Reply(texts=["Path 9, or maybe 0."]), "no path number in 1..5"),  # out of range is not a choice
    (Reply(texts=["__import__('os').system('echo pwned')"]), "no path number in 1..5"),  # never evaluated
    (Reply(texts=["   "]), "returned no text"),
])
def test_a_reply_without_a_valid_path_number_is_an_answer_with_an_error(server, monkeypatch, reply, error):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(reply)
    ans = OpenAIPathChoiceOracle(_ocfg(server.base_url)).choose(_request())
    assert ans.choice is None and error in ans.error


def test_server_errors_are_retried_then_become_a_failed_answer_without_the_key(server, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    server.script(Reply(status=503), Reply(texts=["2"]))
    ok = OpenAIPathChoiceOracle(_ocfg(server.base_url)).choose(_request())
    assert ok.choice == 1 and len(server.requests) == 2  # the 503 was retried
    server.script(Reply(status=500), Reply(status=500))
    failed = OpenAIPathChoiceOracle(_ocfg(server.base_url)).choose(_request())
    assert failed.choice is None and "failed after 2 attempt(s)" in failed.error and "HTTP 500" in failed.error
    assert SECRET not in failed.error and server.base_url in failed.error
    server.script(Reply(status=401))
    denied = OpenAIPathChoiceOracle(_ocfg(server.base_url)).choose(_request())
    assert denied.choice is None and "HTTP 401" in denied.error and "OPENAI_API_KEY" in denied.error
    assert SECRET not in denied.error


def test_not_configured_and_the_backend_choice(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    with pytest.raises(OracleNotConfiguredError, match="OPENAI_API_KEY"):
        OpenAIPathChoiceOracle(OracleConfig())
    cfg = ZestConfig()
    lut = {0: (0.9, 0.05), 1: (0.1, 0.05)}
    assert isinstance(make_path_choice_oracle(cfg, lut, seed=0), SimulatedPathChoiceOracle)  # the default, 'sim'
    with pytest.raises(OracleNotConfiguredError):
        make_path_choice_oracle(cfg, lut, seed=0, backend="openai")
    with pytest.raises(ConfigError, match="no recorded path choices"):
        make_path_choice_oracle(cfg, lut, seed=0, backend="replay")
    # the benchmark refuses before running any episode (no worker starts, nothing is written)
    with pytest.raises(ConfigError, match="'convoi'"):
        run_benchmark(["easy"], ["zest", "convoi"], 1, oracle_backend="replay", progress=False)


def _convoi_episode(server, answer):
    server.default_text = answer
    cfg = ZestConfig()
    cfg = cfg.replace(sim=cfg.sim.replace(episode_timeout_s=12.0),
                      oracle=cfg.oracle.replace(timeout_s=5.0, max_retries=0))
    n0 = len(server.requests)
    res, rec = run_episode("easy", "convoi", seed=0, episode=0, config=cfg, oracle_backend="openai", record=True)
    return res, rec, server.requests[n0:], server.headers[n0:]


def test_convoi_episode_asks_the_server_and_follows_its_choices(server, monkeypatch):
    """The whole CoNVOI-style loop with ``--backend openai``: every image goes to the HTTP server."""
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.setenv("OPENAI_BASE_URL", server.base_url)  # a local server needs no key
    res, rec, requests, headers = _convoi_episode(server, "4")  # the middle one of the 7 arcs, aimed at the goal
    assert res.outcome == "success", res.message
    assert res.n_queries >= 2 and res.n_queries == len(requests)
    assert res.n_answers >= 1
    assert res.tokens == 328 * res.n_answers  # the server's reported usage, not the loop's estimate
    assert "numbered candidate paths" in requests[0]["body"]["messages"][-1]["content"][0]["text"]
    assert headers[0]["authorization"] == "Bearer no-key-required"
    # the answers drive it: always the first arc (the rightmost) ends the episode elsewhere, short of the goal
    res1, rec1, _, _ = _convoi_episode(server, "1")
    assert res1.outcome != "success"
    assert rec1.trajectory[-1, 1] < rec.trajectory[-1, 1] - 1.0
