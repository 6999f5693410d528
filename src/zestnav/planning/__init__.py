"""Planning stage of ZeST-Nav: footprint cost, RRT* (paper Algorithm 1), shortcut smoothing and
an optimal grid-search reference (DESIGN §5).

>>> from zestnav.planning import plan, grid_search
>>> res = plan(grid, start=(1.0, 1.0, 0.0), goal=(18.0, 18.0), seed=0)   # doctest: +SKIP
>>> res.status, res.path.shape, res.cost                                  # doctest: +SKIP
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.planning.config import PlannerConfig
from zestnav.planning.cost import CostField
from zestnav.planning.footprint import (
    FootprintModel,
    FootprintStats,
    cost_density,
    evaluate_footprints,
    footprint_stats,
    lethal_mask,
)
from zestnav.planning.grid_search import grid_search
from zestnav.planning.result import PlanResult
from zestnav.planning.rrt import rrt_star, smooth_path
from zestnav.robot import RobotConfig

__all__ = [
    "plan",
    "rrt_star",
    "grid_search",
    "smooth_path",
    "PlanResult",
    "PlannerConfig",
    "CostField",
    "FootprintModel",
    "FootprintStats",
    "cost_density",
    "evaluate_footprints",
    "footprint_stats",
    "lethal_mask",
]


def plan(
    grid: GridMap,
    start: ArrayLike,
    goal: ArrayLike,
    config: PlannerConfig | None = None,
    seed: int = 0,
    *,
    robot: RobotConfig | None = None,
    field: CostField | None = None,
) -> PlanResult:
    """Plan a path from ``start (x, y, psi)`` to ``goal (x, y)`` on ``grid``.

    Uses RRT* (:func:`rrt_star`) unless ``config.algorithm == "grid_search"``
    (:func:`grid_search`). See those functions for parameters.

    Returns
    -------
    PlanResult
        ``status`` in {"ok", "start_invalid", "goal_invalid", "unreachable"}; never None.

    Raises
    ------
    InputError
        Bad start/goal, missing ``cvar``/``count`` layer, NaN in a used layer, bad config type,
        a negative or non-integer seed, a ``field`` built from another grid.
    """
    cfg = PlannerConfig() if config is None else config
    if not isinstance(cfg, PlannerConfig):
        raise InputError(f"config: expected a PlannerConfig, got {type(cfg).__name__}")
    if cfg.algorithm == "grid_search":
        return grid_search(grid, start, goal, cfg, robot=robot, field=field)
    return rrt_star(grid, start, goal, cfg, seed, robot=robot, field=field)
