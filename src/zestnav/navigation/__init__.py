"""The closed ZeST navigation loop, the simulated episode runner, baselines and the benchmark.

Public API (imported lazily, so that ``zestnav.config`` can import this package's config cheaply)
------------------------------------------------------------------------------------------------
- :class:`ZestNavigator` — sensor-agnostic loop: ``on_scan``, ``on_image``, ``step``.
- :func:`run_episode`, :class:`EpisodeResult`, :func:`episode_seeds` — one simulated episode.
- :func:`run_benchmark`, :func:`aggregate` — ``zest bench nav``.
- :data:`METHODS`, :func:`get_method` — zest, geometric, convoi, ground_truth and the ablations.
- :class:`EveryImagePolicy`, :class:`InformationPolicy` — query policies.
- :class:`SimulatedPathChoiceOracle`, :class:`OpenAIPathChoiceOracle` — the CoNVOI-style path choice.
- :func:`episode_figure`, :func:`episode_animation` — per-episode figures; :func:`budget_figure` — success
  by time budget (``zest bench budget``).
"""

from __future__ import annotations

import importlib
from typing import Any

from zestnav.navigation.config import NavigatorConfig

_LAZY = {
    "ZestNavigator": "zestnav.navigation.navigator",
    "NavStep": "zestnav.navigation.navigator",
    "NavigatorStats": "zestnav.navigation.navigator",
    "ImageContext": "zestnav.navigation.navigator",
    "FusionRecord": "zestnav.navigation.navigator",
    "crop_grid": "zestnav.navigation.grid_rules",
    "run_episode": "zestnav.navigation.episode",
    "EpisodeResult": "zestnav.navigation.episode",
    "EpisodeRecord": "zestnav.navigation.episode",
    "episode_seeds": "zestnav.navigation.episode",
    "SCENARIOS": "zestnav.navigation.episode",
    "run_benchmark": "zestnav.navigation.bench",
    "aggregate": "zestnav.navigation.bench",
    "RESULT_KEYS": "zestnav.navigation.bench",
    "METHODS": "zestnav.navigation.methods",
    "MethodSpec": "zestnav.navigation.methods",
    "get_method": "zestnav.navigation.methods",
    "EveryImagePolicy": "zestnav.navigation.policy",
    "InformationPolicy": "zestnav.navigation.policy",
    "make_query_policy": "zestnav.navigation.policy",
    "LastValueLayer": "zestnav.navigation.last_value",
    "SimulatedPathChoiceOracle": "zestnav.navigation.convoi",
    "OpenAIPathChoiceOracle": "zestnav.navigation.convoi",
    "PathChoiceRequest": "zestnav.navigation.convoi",
    "PathChoiceAnswer": "zestnav.navigation.convoi",
    "episode_figure": "zestnav.navigation.figures",
    "episode_animation": "zestnav.navigation.figures",
    "budget_figure": "zestnav.navigation.figures",
    "run_demo": "zestnav.navigation.demo",
}

__all__ = ["NavigatorConfig", *_LAZY]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'zestnav.navigation' has no attribute {name!r}")
    return getattr(importlib.import_module(mod), name)
