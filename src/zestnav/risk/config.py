"""Configuration of the risk assessment (DESIGN §4)."""

from __future__ import annotations

from typing import Literal

from zestnav.config_base import ConfigModel, field

__all__ = ["RiskConfig"]


class RiskConfig(ConfigModel):
    """CVaR confidence, method and scale."""

    confidence: float = field(0.9, "CVaR confidence c; the tail is alpha = 1 - c", gt=0, lt=1)
    method: Literal["exact", "fast"] = field("fast", "'exact' (scipy) or 'fast' (table + spline)")
    scale: Literal["predictive", "marginal"] = field(
        "predictive", "'predictive' sqrt(b(k+1)/(a k)) as the paper, or 'marginal' sqrt(b/(a k))"
    )
