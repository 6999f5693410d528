"""On-disk answer cache and replay.

An entry is keyed by the SHA-256 of the backend's *fingerprint* of a request (for the OpenAI
backend: endpoint, model, system prompt, prompt, SHA-256 of the encoded image bytes,
temperature, max_tokens, seed, N) and the sample index, so a rerun with the same inputs is
free and repeatable, and any change of model, prompt, image or parameters misses. Entries are
JSON files ``<cache_dir>/<key[:2]>/<key>.json`` written atomically; they hold the raw answer
text, model, latency and token usage, never the API key (the fingerprint has none). Values are
re-parsed from the raw text on every read with the current parse policy, so the cache does not
depend on it.

:class:`ReplayOracle` answers only from the cache and never touches the network; a missing
entry raises :class:`~zestnav.oracle.ReplayMissError` naming the request, key and directory.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import warnings
from pathlib import Path
from typing import Any

from zestnav.errors import InputError
from zestnav.io import atomic_write_text
from zestnav.oracle.errors import ReplayMissError
from zestnav.oracle.types import Oracle, OracleAnswer, OracleRequest, answer_from_text

__all__ = ["CachedOracle", "ReplayOracle", "cache_key", "CACHE_VERSION"]

CACHE_VERSION = 1


def cache_key(fingerprint: dict[str, Any], sample_index: int) -> str:
    """SHA-256 hex key of a request fingerprint and a sample index."""
    blob = json.dumps({"v": CACHE_VERSION, "fp": fingerprint, "sample": int(sample_index)},
                      sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)
    return hashlib.sha256(blob.encode("ascii")).hexdigest()


def _entry_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / key[:2] / f"{key}.json"


def _fingerprint(keyer: Any, request: OracleRequest) -> dict[str, Any]:
    fp = getattr(keyer, "cache_fingerprint", None)
    if fp is None:
        raise InputError(f"{type(keyer).__name__} cannot be cached: it has no cache_fingerprint(request)")
    return fp(request)


def _read_entry(path: Path) -> dict[str, Any] | None:
    """The entry's answer dict, None when absent; raises ValueError when corrupt."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    data = json.loads(text)
    if not isinstance(data, dict) or data.get("version") != CACHE_VERSION or not isinstance(data.get("answer"), dict):
        raise ValueError("unexpected layout or version")
    ans = data["answer"]
    if not isinstance(ans.get("raw_text"), str) or not isinstance(ans.get("model"), str):
        raise ValueError("raw_text/model missing")
    return ans


def _answer_from_entry(ans: dict[str, Any], n: int, strict: bool, k: int) -> OracleAnswer:
    return answer_from_text(
        ans["raw_text"], n, strict, ans["model"], float(ans.get("latency_s", 0.0)), k,
        prompt_tokens=ans.get("prompt_tokens"), completion_tokens=ans.get("completion_tokens"),
        cached=True, attempts=0,
    )


def _strict_of(obj: Any) -> bool:
    cfg = getattr(obj, "config", None)
    return getattr(cfg, "parse_policy", "lenient") == "strict"


class CachedOracle:
    """Wrap a backend with the on-disk cache (read-through, write-back).

    Parameters
    ----------
    inner : Oracle
        Backend with ``cache_fingerprint(request)`` (OpenAIOracle, SimulatedOracle).
    cache_dir : path-like
        Cache directory (created on first write).

    Notes
    -----
    When every sample of a request is cached the backend is not called. Otherwise the backend
    answers the whole request and the samples not yet cached are stored; cached ones are
    returned from the cache.
    """

    def __init__(self, inner: Oracle, cache_dir: str | os.PathLike[str]) -> None:
        if not hasattr(inner, "cache_fingerprint"):
            raise InputError(f"{type(inner).__name__} cannot be cached: it has no cache_fingerprint(request)")
        self._inner = inner
        self._dir = Path(cache_dir)
        self.hits = 0
        self.misses = 0

    @property
    def name(self) -> str:
        """``"cached:<inner name>"``."""
        return f"cached:{self._inner.name}"

    @property
    def inner(self) -> Oracle:
        """The wrapped backend."""
        return self._inner

    @property
    def config(self) -> Any:
        """The wrapped backend's config (if it has one)."""
        return getattr(self._inner, "config", None)

    @property
    def cache_dir(self) -> Path:
        """Where the entries live."""
        return self._dir

    def cache_fingerprint(self, request: OracleRequest) -> dict[str, Any]:
        """The inner backend's fingerprint."""
        return _fingerprint(self._inner, request)

    def query(self, request: OracleRequest) -> list[OracleAnswer]:
        """Answer from the cache when complete, else ask the backend and store the new samples."""
        fp = _fingerprint(self._inner, request)
        n_samples = int(getattr(self._inner, "samples_per_query", 1))
        strict = _strict_of(self._inner)
        keys = [cache_key(fp, k) for k in range(n_samples)]
        cached: dict[int, OracleAnswer] = {}
        for k, key in enumerate(keys):
            path = _entry_path(self._dir, key)
            try:
                entry = _read_entry(path)
            except (ValueError, OSError) as exc:
                warnings.warn(f"oracle cache: ignoring corrupt entry {path} ({exc})", stacklevel=2)
                entry = None
            if entry is not None:
                cached[k] = _answer_from_entry(entry, request.n_regions, strict, k)
        if len(cached) == n_samples:
            self.hits += n_samples
            return [cached[k] for k in range(n_samples)]
        fresh = self._inner.query(request)
        self.misses += n_samples - len(cached)
        out = []
        for a in fresh:
            k = a.sample_index
            if k in cached:
                out.append(cached[k])
                continue
            if 0 <= k < n_samples and a.raw_text:
                self._store(keys[k], fp, a)
            out.append(a)
        return out

    def _store(self, key: str, fp: dict[str, Any], answer: OracleAnswer) -> None:
        entry = {
            "version": CACHE_VERSION,
            "key": key,
            "created_unix_s": time.time(),
            "fingerprint": fp,
            "answer": {
                "raw_text": answer.raw_text,
                "model": answer.model,
                "latency_s": float(answer.latency_s),
                "prompt_tokens": answer.prompt_tokens,
                "completion_tokens": answer.completion_tokens,
                "sample_index": int(answer.sample_index),
            },
        }
        atomic_write_text(_entry_path(self._dir, key), json.dumps(entry, indent=1, sort_keys=True) + "\n")


class ReplayOracle:
    """Answer only from a cache directory; never calls the network.

    Parameters
    ----------
    cache_dir : path-like
        A directory filled by :class:`CachedOracle`.
    keyer : object with ``cache_fingerprint(request)``, optional
        Computes the keys; default an :class:`~zestnav.oracle.OpenAIOracle` built from
        ``config`` and ``profile`` (it is only asked for fingerprints, needs no key, and
        opens no connection).
    config : OracleConfig, optional
        For the default keyer, the sample count and the parse policy.
    profile : RobotProfile, optional
        For the default keyer's prompt.

    Raises
    ------
    ReplayMissError
        From :meth:`query`, when an entry is missing or unreadable.
    """

    def __init__(self, cache_dir: str | os.PathLike[str], keyer: Any = None, *, config: Any = None,
                 profile: Any = None) -> None:
        from zestnav.oracle.config import OracleConfig

        self._dir = Path(cache_dir)
        if keyer is None:
            from zestnav.oracle.openai_backend import OpenAIOracle

            keyer = OpenAIOracle(config or OracleConfig(), profile)
        if not hasattr(keyer, "cache_fingerprint"):
            raise InputError(f"keyer: {type(keyer).__name__} has no cache_fingerprint(request)")
        self._keyer = keyer
        self._config = config if config is not None else getattr(keyer, "config", None) or OracleConfig()

    @property
    def name(self) -> str:
        """``"replay:<keyer name>"``."""
        return f"replay:{getattr(self._keyer, 'name', type(self._keyer).__name__)}"

    @property
    def config(self) -> Any:
        """The oracle configuration (sample count, parse policy)."""
        return self._config

    @property
    def samples_per_query(self) -> int:
        """Answers per request."""
        return int(self._config.samples_per_query)

    def cache_fingerprint(self, request: OracleRequest) -> dict[str, Any]:
        """The keyer's fingerprint."""
        return _fingerprint(self._keyer, request)

    def query(self, request: OracleRequest) -> list[OracleAnswer]:
        """The recorded answers of ``request``.

        Raises
        ------
        ReplayMissError
            An entry is missing or corrupt.
        """
        fp = _fingerprint(self._keyer, request)
        strict = self._config.parse_policy == "strict"
        out = []
        for k in range(self.samples_per_query):
            key = cache_key(fp, k)
            path = _entry_path(self._dir, key)
            try:
                entry = _read_entry(path)
            except (ValueError, OSError) as exc:
                raise ReplayMissError(f"replay: cache entry {path} is unreadable ({exc})") from None
            if entry is None:
                endpoint = fp.get("base_url") if isinstance(fp, dict) else None
                keyed = f"endpoint {endpoint}, " if endpoint else ""
                raise ReplayMissError(
                    f"replay: no recorded answer for request {request.request_id!r} (sample {k}, key "
                    f"{key[:16]}...) in {self._dir}; record it first by running the same command with "
                    "a live backend and the same cache directory (oracle.cache_dir / --cache-dir), "
                    f"with identical {keyed}model, prompt, image and parameters"
                )
            out.append(_answer_from_entry(entry, request.n_regions, strict, k))
        return out
