"""Configuration of the footprint cost (DESIGN §5), RRT* and the grid-search reference."""

from __future__ import annotations

from zestnav.config_base import ConfigModel, field, paper

__all__ = ["PlannerConfig"]


class PlannerConfig(ConfigModel):
    """Footprint, cost weights and planner budgets."""

    footprint_scale: float = paper(0.5, "Footprint = scale x robot (length, width); the paper: half", gt=0)
