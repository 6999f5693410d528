"""Build the configured oracle backend (``oracle.backend`` + ``oracle.cache_dir``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from zestnav.errors import ConfigError
from zestnav.oracle.config import OracleConfig

__all__ = ["make_oracle"]


def make_oracle(
    config: OracleConfig | None = None,
    *,
    class_traversability: Mapping[int, tuple[float, float]] | None = None,
    profile: Any = None,
    seed: int = 0,
) -> Any:
    """The backend selected by ``config.backend``, wrapped in the cache when ``cache_dir`` is set.

    Parameters
    ----------
    config : OracleConfig, optional
        ``backend`` in {"openai", "sim", "replay"}, ``cache_dir``, and the backend's knobs.
    class_traversability : Mapping[int, (mean, std)], optional
        Required for ``backend="sim"`` (e.g. ``World.class_traversability()``).
    profile : RobotProfile, optional
        Prompt profile for the OpenAI backend and replay keys (default: ``config.profile``).
    seed : int
        Seed of the simulated oracle.

    Returns
    -------
    Oracle
        ``SimulatedOracle`` / ``OpenAIOracle`` (both possibly inside ``CachedOracle``) or
        ``ReplayOracle``.

    Raises
    ------
    ConfigError
        ``sim`` without ``class_traversability``, or ``replay`` without ``cache_dir``.
    OracleNotConfiguredError
        ``openai`` with neither an API key nor a base URL (says what to set).
    """
    from zestnav.oracle.cache import CachedOracle, ReplayOracle
    from zestnav.oracle.openai_backend import OpenAIOracle
    from zestnav.oracle.simulated import SimulatedOracle

    cfg = config or OracleConfig()
    if cfg.backend == "sim":
        if class_traversability is None:
            raise ConfigError("oracle.backend 'sim' needs class_traversability (class id -> (mean, std))")
        oracle: Any = SimulatedOracle(class_traversability, cfg, seed=seed)
    elif cfg.backend == "replay":
        if not cfg.cache_dir:
            raise ConfigError("oracle.backend 'replay' needs oracle.cache_dir (a directory of recorded answers)")
        return ReplayOracle(cfg.cache_dir, config=cfg, profile=profile)
    else:
        oracle = OpenAIOracle(cfg, profile)
        oracle.check_configured()
    return CachedOracle(oracle, cfg.cache_dir) if cfg.cache_dir else oracle
