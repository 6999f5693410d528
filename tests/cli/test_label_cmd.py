"""``zest label``: outputs, backends, configuration errors, and the API key in no output."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from zestnav.cli.main import app
from zestnav.oracle.fake_server import FakeChatServer

SECRET = "sk-test-LABEL-SECRET-9d8c7b6a"
runner = CliRunner()


def _write_image(path: Path, h: int = 90, w: int = 120, channels: int = 3) -> Path:
    rng = np.random.default_rng(0)
    img = np.zeros((h, w, 3), np.uint8)
    img[:, : w // 2] = (40, 160, 40)  # grass-ish
    img[:, w // 2 :] = (120, 120, 120)  # pavement-ish
    img[: h // 3] = (200, 220, 250)  # sky
    img = np.clip(img + rng.integers(-8, 8, img.shape), 0, 255).astype(np.uint8)
    if channels == 4:
        img = np.dstack([img, np.full((h, w), 255, np.uint8)])
        cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGBA2BGRA))
    else:
        cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return path


def _clean_env(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    monkeypatch.delenv("ZEST_ORACLE_MODEL", raising=False)


def _answer(n: int) -> str:
    return "Sure:\n```python\n[" + ", ".join(f"{(i % 10) / 10:.1f}" for i in range(n)) + "]\n```"


def test_label_openai_writes_outputs_and_never_the_key(tmp_path, monkeypatch):
    _clean_env(monkeypatch)
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    img = _write_image(tmp_path / "photo.png")
    out, cache = tmp_path / "out", tmp_path / "cache"
    with FakeChatServer(default_text=_answer(12)) as srv:
        res = runner.invoke(app, ["label", str(img), "--out", str(out), "--base-url", srv.base_url,
                                  "--max-regions", "12", "--cache-dir", str(cache), "--samples", "2"])
        assert res.exit_code == 0, res.output
        assert srv.headers[0]["authorization"] == f"Bearer {SECRET}"  # the key was used ...
    data = json.loads((out / "result.json").read_text())
    n = data["n_regions"]
    assert 1 <= n <= 12 and len(data["values"]) == n and len(data["regions"]) == n
    assert {"model", "latency_s", "raw_answer", "prompt_tokens", "completion_tokens", "samples"} <= set(data)
    assert data["model"] == "fake-vlm-1" and data["latency_s"] > 0 and len(data["samples"]) == 2
    expected = [(i % 10) / 10 for i in range(n)]
    if n == 12:
        assert data["values"] == pytest.approx(expected) and data["error"] is None
    else:  # fewer regions than the scripted list: extra values ignored, flagged
        assert data["values"] == pytest.approx(expected) and "partial" in data["error"]
    assert sum(r["pixels"] for r in data["regions"]) == 90 * 120
    for name in ("marked.png", "overlay.png", "labels.png"):
        arr = cv2.imread(str(out / name), cv2.IMREAD_UNCHANGED)
        assert arr is not None and arr.shape[:2][1] == 120
    labels = cv2.imread(str(out / "labels.png"), cv2.IMREAD_UNCHANGED)
    assert labels.max() == n and labels.min() == 1
    # ... but it is in no output file, cache entry or printed line
    files = [p for p in list(out.rglob("*")) + list(cache.rglob("*")) if p.is_file()]
    assert len(files) >= 5
    for p in files:
        blob = p.read_bytes()
        assert SECRET.encode() not in blob and b"LABEL-SECRET" not in blob, p
    assert SECRET not in res.output


def test_label_openai_via_environment_base_url(tmp_path, monkeypatch):
    """OPENAI_BASE_URL and OPENAI_API_KEY from the environment, as the SDK reads them."""
    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png", 61, 97, 4)
    out = tmp_path / "out"
    with FakeChatServer(default_text=_answer(6)) as srv:
        monkeypatch.setenv("OPENAI_BASE_URL", srv.base_url)
        monkeypatch.setenv("OPENAI_API_KEY", SECRET)
        monkeypatch.setenv("ZEST_ORACLE_MODEL", "llava:13b")
        res = runner.invoke(app, ["label", str(img), "--backend", "openai", "--out", str(out), "--max-regions", "6"])
        assert res.exit_code == 0, res.output
        assert len(srv.requests) == 1 and srv.requests[0]["path"] == "/v1/chat/completions"
        assert srv.requests[0]["body"]["model"] == "llava:13b"  # the model from the environment
        assert srv.headers[0]["authorization"] == f"Bearer {SECRET}"
    data = json.loads((out / "result.json").read_text())
    assert data["endpoint"] == srv.base_url and data["model"] == "fake-vlm-1"
    assert len(data["values"]) == data["n_regions"] and data["latency_s"] > 0
    assert data["raw_answer"] == _answer(6)
    assert data["tokens"] == {"prompt": 321, "completion": 7, "total": 328}
    for p in out.iterdir():
        assert b"LABEL-SECRET" not in p.read_bytes(), p
    assert "LABEL-SECRET" not in res.output


def test_label_null_for_missing_values(tmp_path, monkeypatch):
    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png")
    out = tmp_path / "out"
    with FakeChatServer(default_text="[0.25, None, 0.75, 'N/A']") as srv:
        res = runner.invoke(app, ["label", str(img), "--out", str(out), "--base-url", srv.base_url,
                                  "--max-regions", "6"])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "result.json").read_text())
    n = data["n_regions"]
    assert n >= 4
    assert data["values"] == [0.25, None, 0.75] + [None] * (n - 3)
    assert "partial" in data["error"]


def test_label_replay_after_recording_and_miss(tmp_path, monkeypatch):
    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png")
    cache = tmp_path / "cache"
    with FakeChatServer(default_text=_answer(8)) as srv:
        url = srv.base_url
        res = runner.invoke(app, ["label", str(img), "--out", str(tmp_path / "a"), "--base-url", url,
                                  "--max-regions", "8", "--cache-dir", str(cache)])
        assert res.exit_code == 0, res.output  # a local server needs no key
    res = runner.invoke(app, ["label", str(img), "--out", str(tmp_path / "b"), "--backend", "replay",
                              "--base-url", url, "--max-regions", "8", "--cache-dir", str(cache)])
    assert res.exit_code == 0, res.output
    a = json.loads((tmp_path / "a" / "result.json").read_text())
    b = json.loads((tmp_path / "b" / "result.json").read_text())
    assert a["values"] == b["values"] and b["cached"] is True
    # a different model misses: exit code 1 and a clear message
    res = runner.invoke(app, ["label", str(img), "--out", str(tmp_path / "c"), "--backend", "replay",
                              "--base-url", url, "--model", "other", "--max-regions", "8", "--cache-dir", str(cache)])
    assert res.exit_code == 1
    assert "no recorded answer" in res.output and f"endpoint {url}" in res.output
    res = runner.invoke(app, ["label", str(img), "--backend", "replay", "--out", str(tmp_path / "d")])
    assert res.exit_code == 2 and "--cache-dir" in res.output


def test_label_without_backend_says_what_to_set(tmp_path, monkeypatch):
    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png")
    res = runner.invoke(app, ["label", str(img), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    for needle in ("OPENAI_API_KEY", "OPENAI_BASE_URL", "http://localhost:11434/v1"):
        assert needle in res.output
    assert not (tmp_path / "o" / "result.json").exists()


def test_label_sim_needs_class_image(tmp_path, monkeypatch):
    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png")
    res = runner.invoke(app, ["label", str(img), "--backend", "sim", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--class-image" in res.output and "cannot rate a real photo" in res.output
    classes = np.zeros((90, 120), np.uint8)
    classes[:, 60:] = 2
    cv2.imwrite(str(tmp_path / "classes.png"), classes)
    (tmp_path / "table.yaml").write_text("0: [0.8, 0.0]\n2: [0.1, 0.0]\n")
    res = runner.invoke(app, ["label", str(img), "--backend", "sim", "--class-image", str(tmp_path / "classes.png"),
                              "--class-table", str(tmp_path / "table.yaml"), "--out", str(tmp_path / "o"),
                              "--max-regions", "6", "--seed", "3"])
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "o" / "result.json").read_text())
    assert data["model"] == "sim" and data["prompt_tokens"] is None


@pytest.mark.parametrize(("h", "w", "channels"), [(61, 97, 4), (33, 47, 3)])
def test_label_accepts_rgba_and_odd_sizes(tmp_path, monkeypatch, h, w, channels):
    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "odd.png", h, w, channels)
    with FakeChatServer(default_text=_answer(5)) as srv:
        res = runner.invoke(app, ["label", str(img), "--out", str(tmp_path / "o"), "--base-url", srv.base_url,
                                  "--max-regions", "5"])
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "o" / "result.json").read_text())
    assert data["image_size"] == [w, h]
    marked = cv2.imread(str(tmp_path / "o" / "marked.png"))
    assert marked.shape == (h, w, 3)


def test_label_bad_inputs(tmp_path, monkeypatch):
    _clean_env(monkeypatch)
    res = runner.invoke(app, ["label", str(tmp_path / "missing.png"), "--backend", "sim"])
    assert res.exit_code == 2 and "not found" in res.output
    (tmp_path / "junk.png").write_bytes(b"not an image")
    res = runner.invoke(app, ["label", str(tmp_path / "junk.png"), "--backend", "sim"])
    assert res.exit_code == 2 and "cannot be decoded" in res.output
    res = runner.invoke(app, ["label", str(tmp_path / "junk.png"), "--segmenter", "kmeans"])
    assert res.exit_code == 2 and "--segmenter" in res.output
    img = _write_image(tmp_path / "photo.png")
    res = runner.invoke(app, ["label", str(img), "--base-url", "localhost:11434/v1", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--base-url: expected an http(s) URL" in res.output
    monkeypatch.setenv("OPENAI_BASE_URL", "localhost:11434/v1")
    res = runner.invoke(app, ["label", str(img), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "$OPENAI_BASE_URL: expected an http(s) URL" in res.output
    assert not (tmp_path / "o" / "result.json").exists()


def test_label_backend_failure_exit_1(tmp_path, monkeypatch):
    from zestnav.oracle.fake_server import Reply

    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png")
    cfg = tmp_path / "cfg.yaml"
    with FakeChatServer() as srv:
        cfg.write_text(f"oracle:\n  backend: openai\n  base_url: {srv.base_url}\n  max_retries: 1\n  backoff_s: 0.0\n")
        srv.script(Reply(status=500), Reply(status=502))
        res = runner.invoke(app, ["label", str(img), "--config", str(cfg), "--out", str(tmp_path / "o")])
    assert res.exit_code == 1 and "HTTP 502" in res.output


def test_label_unwritable_out(tmp_path, monkeypatch):
    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with FakeChatServer(default_text=_answer(4)) as srv:
        res = runner.invoke(app, ["label", str(img), "--out", str(blocker / "sub"), "--base-url", srv.base_url,
                                  "--max-regions", "4"])
    assert res.exit_code == 2 and "error:" in res.output


def test_label_against_fake_server_process(tmp_path, monkeypatch):
    """The fake server as its own process (python -m ...), the real CLI pointed at it by OPENAI_BASE_URL."""
    import os
    import subprocess
    import sys

    _clean_env(monkeypatch)
    img = _write_image(tmp_path / "photo.png")
    proc = subprocess.Popen([sys.executable, "-m", "zestnav.oracle.fake_server", "--text", _answer(5)],
                            stdout=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/v1")
        env = {**os.environ, "OPENAI_BASE_URL": url, "OPENAI_API_KEY": SECRET}
        env.pop("ZEST_ORACLE_MODEL", None)
        out = tmp_path / "out"
        res = subprocess.run([sys.executable, "-c", "from zestnav.cli.main import main; main()", "label", str(img),
                              "--out", str(out),
                              "--max-regions", "5"], env=env, capture_output=True, text=True, timeout=120)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert res.returncode == 0, res.stderr
    data = json.loads((out / "result.json").read_text())
    assert data["endpoint"] == url and data["raw_answer"] == _answer(5) and data["tokens"]["prompt"] == 321
    assert SECRET not in res.stdout + res.stderr
    for p in out.iterdir():
        assert b"LABEL-SECRET" not in p.read_bytes(), p
