"""Configuration of the footprint cost (DESIGN §5), RRT* and the grid-search reference."""

from __future__ import annotations

from typing import Literal, Optional

from zestnav.config_base import ConfigModel, field, paper

__all__ = ["PlannerConfig"]


class PlannerConfig(ConfigModel):
    """Footprint, cost weights and planner budgets.

    The paper defines the cost terms (w1, w2, kappa_b) but gives no values; the defaults here
    are chosen so that well-observed good ground (CVaR 0.8, count >= 3) costs about 0.2 per
    metre, poor ground (CVaR 0.3) about 0.55 and never-observed ground about 1.5.
    """

    algorithm: Literal["rrt_star", "grid_search"] = field(
        "rrt_star", "Planner used by zestnav.planning.plan: 'rrt_star' (Algorithm 1) or 'grid_search'")
    # ---------------------------------------------------------------- footprint
    footprint_scale: float = paper(0.5, "Footprint = scale x robot (length, width); the paper: half", gt=0)
    node_footprint_scale: Optional[float] = field(
        None, "Footprint scale (x robot) of node validity only: the disc the robot sweeps when it turns in place at "
        "a tree node or waypoint; the footprint along each segment keeps footprint_scale. null = footprint_scale", gt=0)
    node_check: Literal["swept", "turn"] = field(
        "swept", "Node validity of RRT* and smoothing: 'swept' = the footprint (node_footprint_scale) at every "
        "heading, so the robot may turn in place at any waypoint in any direction; 'turn' = only the turn the "
        "path makes at the waypoint, from the incoming to the outgoing segment's heading, at footprint_scale "
        "(a straight path through a gap needs the footprint's width, not its turning disc). The goal and the "
        "grid search keep the swept check")
    n_heading_bins: int = field(32, "Heading bins of the precomputed footprint masks", ge=1, le=720)
    footprint_coverage: Literal["centre", "conservative"] = field(
        "centre", "Footprint rasterization: 'centre' = cells whose centres lie in the rectangle placed at the centre "
        "of the pose's cell at the bin's heading; 'conservative' = their union over every position in the cell and "
        "heading in the bin (no centre-covered cell missed, about half a cell larger per side)")
    # ---------------------------------------------------------------- cost density
    w1: float = field(2.0, "w1 of c_CVaR = exp(-w1 CVaR_fp) (paper symbol; value not given there)", ge=0)
    w2: float = field(0.5, "w2 of c_kappa = w2 exp(kappa_b - count_fp) (paper symbol; value not given)", ge=0)
    kappa_b: float = field(0.0, "Bias kappa_b of c_kappa (paper symbol; value not given)")
    cvar_lethal: float = field(0.1, "Cells with CVaR below this are lethal (observed cells only, see next)")
    unknown_cvar_lethal: bool = field(
        False, "If false, never-observed cells (count <= 0) are lethal only via occupancy: valid but costly")
    occupancy_lethal: float = field(0.5, "Cells with occupancy >= this are geometric obstacles", gt=0, le=1)
    # ---------------------------------------------------------------- RRT*
    step_m: float = field(1.0, "Steer step delta of Algorithm 1, metres", gt=0)
    rewire: Literal["shrinking", "fixed"] = field(
        "shrinking", "Rewire radius: 'fixed' = rewire_radius_m, 'shrinking' = min(rewire_radius_m, "
        "gamma sqrt(log n / n))")
    rewire_radius_m: float = field(2.0, "Fixed rewire radius r, and the cap of the shrinking one, metres", gt=0)
    rewire_gamma: Optional[float] = field(
        None, "gamma of the shrinking radius; null = 2 sqrt(1.5 A / pi) from the map area A (Karaman-Frazzoli)",
        gt=0)
    goal_bias: float = field(0.05, "Probability of sampling the goal instead of a uniform state", ge=0, le=1)
    goal_connect: bool = field(
        False, "On a goal sample keep extending towards the goal (RRT-Connect style) until blocked or there")
    goal_tolerance_m: float = field(0.2, "Goal region radius: a node this close to the goal reaches it", gt=0)
    max_iterations: int = field(5000, "Iteration budget N of Algorithm 1 (deterministic for a seed)", ge=1)
    time_budget_s: Optional[float] = field(
        None, "Wall-clock budget; null = iterations only (deterministic). Whichever ends first stops", gt=0)
    stop_at_first_solution: bool = field(
        False, "Return at the first path reaching the goal (Algorithm 1 as printed) instead of anytime")
    max_nodes: int = field(200_000, "Tree capacity; sampling stops adding nodes when full", ge=2)
    # ---------------------------------------------------------------- smoothing
    smoothing_iterations: int = field(
        200, "Random shortcut attempts after planning (each kept only if it lowers the cost); 0 = off", ge=0)
    # ---------------------------------------------------------------- grid search
    grid_connectivity: Literal[4, 8, 16] = field(
        16, "Neighbourhood of the grid-search reference (16 adds knight moves: any-angle error ~1-3 %)")
