"""The traversability oracle: prompt from a robot profile, VLM backends, robust parsing, async queries.

Stage 1b of the ZeST pipeline (paper, "Querying the Large Language Model"): the marked image
and a prompt describing the robot go to a multimodal LLM, whose text answer is parsed into one
traversability value in [0, 1] per numbered region.

Public API
----------
- :func:`parse_traversability` / :class:`OracleParseError` — robust, never-evaluating parser.
- :class:`OracleRequest`, :class:`OracleAnswer`, :class:`Oracle` (protocol).
- Backends: :class:`OpenAIOracle` (any OpenAI-compatible endpoint), :class:`SimulatedOracle`
  (ground-truth classes + error model), :class:`CachedOracle` and :class:`ReplayOracle`.
- :class:`AsyncOracle` / :class:`Delivered` — non-blocking queries with a sim or wall clock.
- :func:`build_prompt`, :func:`load_profile`, :class:`RobotProfile`.
- :func:`make_oracle` — the backend selected by ``oracle.backend`` (+ cache).
- :func:`encode_image`, :func:`latency_stats`, :func:`plot_latency_histogram`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from zestnav.oracle.async_oracle import AsyncOracle, AsyncOracleCounters, Delivered
from zestnav.oracle.config import OracleConfig
from zestnav.oracle.errors import (
    OracleBackendError,
    OracleError,
    OracleNotConfiguredError,
    OracleParseError,
    ReplayMissError,
)
from zestnav.oracle.latency import latency_stats, plot_latency_histogram, sample_latencies
from zestnav.oracle.parse import OracleParseWarning, ParseResult, parse_traversability, parse_traversability_detailed
from zestnav.oracle.profile import RobotProfile, build_prompt, default_profile, load_profile
from zestnav.oracle.simulated import SimulatedOracle, region_class_stats, region_truth
from zestnav.oracle.types import Oracle, OracleAnswer, OracleRequest

if TYPE_CHECKING:  # the network backend and cache import the openai SDK lazily
    from zestnav.oracle.cache import CachedOracle, ReplayOracle, cache_key
    from zestnav.oracle.encode import encode_image, image_data_url
    from zestnav.oracle.factory import make_oracle
    from zestnav.oracle.openai_backend import OpenAIOracle, resolve_endpoint

_LAZY = {
    "OpenAIOracle": "zestnav.oracle.openai_backend",
    "resolve_endpoint": "zestnav.oracle.openai_backend",
    "CachedOracle": "zestnav.oracle.cache",
    "ReplayOracle": "zestnav.oracle.cache",
    "cache_key": "zestnav.oracle.cache",
    "encode_image": "zestnav.oracle.encode",
    "image_data_url": "zestnav.oracle.encode",
    "make_oracle": "zestnav.oracle.factory",
}

__all__ = [
    "AsyncOracle",
    "AsyncOracleCounters",
    "CachedOracle",
    "Delivered",
    "OpenAIOracle",
    "Oracle",
    "OracleAnswer",
    "OracleBackendError",
    "OracleConfig",
    "OracleError",
    "OracleNotConfiguredError",
    "OracleParseError",
    "OracleParseWarning",
    "OracleRequest",
    "ParseResult",
    "ReplayMissError",
    "ReplayOracle",
    "RobotProfile",
    "SimulatedOracle",
    "build_prompt",
    "cache_key",
    "default_profile",
    "encode_image",
    "image_data_url",
    "latency_stats",
    "load_profile",
    "make_oracle",
    "parse_traversability",
    "parse_traversability_detailed",
    "plot_latency_histogram",
    "region_class_stats",
    "region_truth",
    "resolve_endpoint",
    "sample_latencies",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'zestnav.oracle' has no attribute {name!r}")
