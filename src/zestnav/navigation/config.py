"""Configuration of the closed ZeST navigation loop."""

from __future__ import annotations

from zestnav.config_base import ConfigModel, field

__all__ = ["NavigatorConfig"]


class NavigatorConfig(ConfigModel):
    """Rates of the loop's stages."""

    replan_period_s: float = field(1.0, "Replan with RRT* at least this often, seconds", gt=0)
