"""The result object every planner returns (never ``None``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["PlanResult", "PlanStatus"]

PlanStatus = Literal["ok", "start_invalid", "goal_invalid", "unreachable"]


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Outcome of a planning query.

    Attributes
    ----------
    status : {"ok", "start_invalid", "goal_invalid", "unreachable"}
        ``"ok"`` iff a path was found. ``"start_invalid"``: the start footprint is outside the
        map or on a lethal cell. ``"goal_invalid"``: the goal cannot hold the footprint at every
        heading (or is outside the map). ``"unreachable"``: no path within the budget (RRT*) or
        none exists (grid search).
    path : (M, 3) float64
        Map-frame waypoints ``(x, y, psi)``, first = start position; ``psi`` of waypoint i is
        the heading of the segment leaving it (the last waypoint keeps the arriving heading; a
        one-point path keeps the start heading). Empty ``(0, 3)`` unless ``status == "ok"``.
    cost : float
        Sum of ``∫ c ds`` over the segments (``inf`` unless ok).
    iterations : int
        RRT* iterations run (grid search: cells expanded).
    time_s : float
        Wall-clock time of the query, seconds.
    message : str
        Human-readable explanation (why it failed, or a summary).
    algorithm : str
        ``"rrt_star"`` or ``"grid_search"``.
    n_nodes : int
        Tree size (grid search: cells reached).
    first_solution_iteration : int
        Iteration at which the goal region was first reached (-1: never).
    first_solution_time_s : float
        Time until then, measured at the end of the batch of iterations that found it (NaN: never).
    cost_before_smoothing : float
        Cost of the raw tree path (equal to ``cost`` without smoothing).
    """

    status: PlanStatus
    path: NDArray[np.float64]
    cost: float
    iterations: int
    time_s: float
    message: str
    algorithm: str = "rrt_star"
    n_nodes: int = 0
    first_solution_iteration: int = -1
    first_solution_time_s: float = float("nan")
    cost_before_smoothing: float = float("inf")

    @property
    def ok(self) -> bool:
        """True iff a path was found."""
        return self.status == "ok"

    def __repr__(self) -> str:
        return (f"PlanResult(status={self.status!r}, {self.algorithm}, {len(self.path)} waypoints, "
                f"cost={self.cost:.4g}, iterations={self.iterations}, time_s={self.time_s:.4g})")
