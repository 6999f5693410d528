"""CachedOracle / ReplayOracle: hits, misses, replay errors, no network, the key never stored."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from zestnav.oracle import (
    CachedOracle,
    OpenAIOracle,
    OracleConfig,
    OracleRequest,
    ReplayMissError,
    ReplayOracle,
    SimulatedOracle,
    cache_key,
)

from .conftest import CLASS_TABLE
from zestnav.oracle.fake_server import FakeChatServer, Reply

SECRET = "sk-test-CACHE-SECRET-77aa31"


def _cfg(base_url, **kw):
    return OracleConfig(base_url=base_url, timeout_s=2.0, max_retries=0, **kw)


@pytest.fixture
def req(scene):
    image, labels, _ = scene
    return OracleRequest(image=image, labels=labels, n_regions=4, request_id="img-1")


def test_hit_and_miss_against_server(tmp_path, req, monkeypatch, scene):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    with FakeChatServer(default_text="[0.9, 0.6, 0.2, 0.0]") as srv:
        cached = CachedOracle(OpenAIOracle(_cfg(srv.base_url, samples_per_query=2)), tmp_path / "cache")
        first = cached.query(req)
        assert len(srv.requests) == 1 and cached.misses == 2 and not first[0].cached
        second = cached.query(req)
        assert len(srv.requests) == 1 and cached.hits == 2  # no new HTTP request
        assert all(a.cached for a in second)
        for a, b in zip(first, second):
            np.testing.assert_allclose(a.values, b.values)
            assert a.raw_text == b.raw_text and a.model == b.model
        # another image misses
        image, labels, _ = scene
        other = OracleRequest(image=255 - image, labels=labels, n_regions=4)
        cached.query(other)
        assert len(srv.requests) == 2
        # another temperature misses too
        cached_t = CachedOracle(OpenAIOracle(_cfg(srv.base_url, samples_per_query=2, temperature=0.9)),
                                tmp_path / "cache")
        cached_t.query(req)
        assert len(srv.requests) == 3
    # replay reproduces without any server
    replay = ReplayOracle(tmp_path / "cache", config=_cfg(srv.base_url, samples_per_query=2))
    again = replay.query(req)
    np.testing.assert_allclose(again[0].values, first[0].values)
    # grep every file written for the key
    for path in (tmp_path / "cache").rglob("*"):
        if path.is_file():
            assert SECRET not in path.read_text(encoding="utf-8", errors="replace")
            assert "CACHE-SECRET" not in path.read_text(encoding="utf-8", errors="replace")


def test_replay_miss_is_a_clear_error(tmp_path, req, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    replay = ReplayOracle(tmp_path / "empty")
    with pytest.raises(ReplayMissError, match=r"no recorded answer for request 'img-1'.*cache"):
        replay.query(req)
    assert isinstance(ReplayMissError("x"), LookupError)


def test_replay_never_calls_network(tmp_path, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    with FakeChatServer() as srv:
        replay = ReplayOracle(tmp_path / "c", config=_cfg(srv.base_url))
        with pytest.raises(ReplayMissError):
            replay.query(req)
        assert srv.requests == []


def test_corrupt_entry(tmp_path, request_factory):
    inner = SimulatedOracle(CLASS_TABLE, seed=0)
    cached = CachedOracle(inner, tmp_path)
    req = request_factory("c1")
    cached.query(req)
    (entry,) = [p for p in tmp_path.rglob("*.json")]
    entry.write_text("{not json", encoding="utf-8")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cached.query(req)  # a corrupt entry is a miss (with a warning) ...
    assert any("corrupt" in str(w.message) for w in caught)
    entry.write_text("{not json", encoding="utf-8")
    replay = ReplayOracle(tmp_path, keyer=inner)
    with pytest.raises(ReplayMissError, match="unreadable"):  # ... and a clear error on replay
        replay.query(req)


def test_cache_with_simulated_oracle_round_trip(tmp_path, request_factory):
    inner = SimulatedOracle(CLASS_TABLE, OracleConfig(samples_per_query=3), seed=4)
    cached = CachedOracle(inner, tmp_path)
    a = cached.query(request_factory("s"))
    b = ReplayOracle(tmp_path, keyer=inner).query(request_factory("s"))
    assert [x.raw_text for x in a] == [x.raw_text for x in b]
    assert [x.latency_s for x in a] == pytest.approx([x.latency_s for x in b])
    # files are valid JSON with the documented layout
    for path in tmp_path.rglob("*.json"):
        data = json.loads(path.read_text())
        assert data["version"] == 1 and path.stem == data["key"]
        assert set(data["answer"]) >= {"raw_text", "model", "latency_s"}


def test_cache_key_depends_on_sample_and_fingerprint():
    fp = {"model": "m", "prompt": "p"}
    assert cache_key(fp, 0) != cache_key(fp, 1)
    assert cache_key(fp, 0) != cache_key({"model": "m2", "prompt": "p"}, 0)
    assert cache_key(dict(reversed(list(fp.items()))), 0) == cache_key(fp, 0)


def test_uncacheable_backend_rejected(tmp_path):
    class Plain:
        name = "plain"

        def query(self, request):
            return []

    with pytest.raises(Exception, match="cache_fingerprint"):
        CachedOracle(Plain(), tmp_path)


def test_retry_then_cache_stores_only_success(tmp_path, req, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    with FakeChatServer(default_text="[0.5, 0.5, 0.5, 0.5]") as srv:
        srv.script(Reply(status=500))
        oracle = OpenAIOracle(_cfg(srv.base_url).replace(max_retries=1, backoff_s=0.0), sleep=lambda s: None)
        CachedOracle(oracle, tmp_path).query(req)
    files = list(tmp_path.rglob("*.json"))
    assert len(files) == 1 and "0.5" in json.loads(files[0].read_text())["answer"]["raw_text"]


def test_make_oracle_factory(tmp_path, monkeypatch):
    from zestnav.errors import ConfigError
    from zestnav.oracle import OracleNotConfiguredError, make_oracle

    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    assert isinstance(make_oracle(OracleConfig(backend="sim"), class_traversability=CLASS_TABLE), SimulatedOracle)
    cached = make_oracle(OracleConfig(backend="sim", cache_dir=str(tmp_path)), class_traversability=CLASS_TABLE)
    assert isinstance(cached, CachedOracle)
    assert isinstance(make_oracle(OracleConfig(backend="replay", cache_dir=str(tmp_path))), ReplayOracle)
    with pytest.raises(ConfigError):
        make_oracle(OracleConfig(backend="sim"))
    with pytest.raises(ConfigError):
        make_oracle(OracleConfig(backend="replay"))
    with pytest.raises(OracleNotConfiguredError):
        make_oracle(OracleConfig(backend="openai"))
    assert isinstance(make_oracle(OracleConfig(backend="openai", base_url="http://127.0.0.1:9/v1")), OpenAIOracle)


def test_sim_config_ranges_fail_at_load():
    from pydantic import ValidationError

    from zestnav.oracle.config import SimOracleConfig

    with pytest.raises(ValidationError, match="latency_outlier_range_s"):
        SimOracleConfig(latency_outlier_range_s=(5.0, 2.0))
    with pytest.raises(ValidationError, match="latency_max_s"):
        SimOracleConfig(latency_min_s=3.0, latency_max_s=2.0)
    with pytest.raises(ValidationError, match="class_bias"):
        SimOracleConfig(class_bias={1: 3.0})
