"""Configuration of the simulator (worlds, camera, LiDAR, robot model)."""

from __future__ import annotations

from zestnav.config_base import ConfigModel, field

__all__ = ["SimConfig"]


class SimConfig(ConfigModel):
    """Simulation rates and sensor settings."""

    dt_s: float = field(0.05, "Simulation step, seconds", gt=0)
