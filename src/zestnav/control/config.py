"""Configuration of the MPPI controller (DESIGN §6)."""

from __future__ import annotations

from zestnav.config_base import ConfigModel, field

__all__ = ["MPPIConfig"]


class MPPIConfig(ConfigModel):
    """Sampling, horizon and cost weights."""

    num_samples: int = field(2000, "K, rollouts per control step", ge=1)
    horizon: int = field(50, "N, steps per rollout", ge=1)
    dt_s: float = field(0.05, "Rollout time step, seconds", gt=0)
