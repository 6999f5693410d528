"""The planner's cost field on a grid: footprint validity and segment costs (DESIGN §5).

:class:`CostField` binds a :class:`~zestnav.mapping.GridMap`, a
:class:`~zestnav.planning.config.PlannerConfig` and a robot into the numba context used by
RRT*, smoothing and the grid search, and exposes the same quantities to Python (tests,
benchmarks, other planners such as OMPL given the same objective).

Semantics (shared by every planner here):

- *Pose validity*: the footprint of ``(x, y, psi)`` is inside the map and covers no lethal
  cell.
- *Node validity*: the footprint is valid at **every** heading (the swept footprint), so the
  robot may rotate in place at any tree node or waypoint; the start pose only needs its own
  heading plus the rotation it actually performs. ``PlannerConfig.node_footprint_scale`` sizes
  this swept footprint separately (default: ``footprint_scale``). With
  ``PlannerConfig.node_check = "turn"``, RRT* and smoothing check at each waypoint only the turn
  the path makes there (:func:`zestnav.planning._kernels.turn_ok`); the goal, the grid search and
  :meth:`CostField.node_valid` keep the swept check.
- *Segment*: straight line; the footprint along it takes the segment's heading. A point's
  footprint is anchored at the point's cell, so the density is constant per crossed cell: the
  segment is walked cell by cell and ``∫ c ds`` is the exact sum of density x chord length,
  with every touched cell checked (no sample can skip a lethal corner). Rotation in place costs
  nothing (no distance travelled).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.planning import _kernels as K
from zestnav.planning.config import PlannerConfig
from zestnav.planning.footprint import FootprintModel, grid_layers, lethal_from_layers
from zestnav.robot import RobotConfig

__all__ = ["CostField"]


@dataclass(eq=False)
class CostField:
    """Footprint/cost context of one grid (lazily memoized densities).

    Build with :meth:`from_grid`. Not thread-safe (the memo arrays are filled on demand).
    """

    grid: GridMap
    config: PlannerConfig
    model: FootprintModel
    ctx: tuple[Any, ...]
    prm: NDArray[np.float64]
    c_min: float

    @classmethod
    def from_grid(
        cls, grid: GridMap, config: PlannerConfig | None = None, robot: RobotConfig | None = None
    ) -> CostField:
        """Validate the grid and prepare the context.

        Raises
        ------
        InputError
            Not a GridMap, missing ``cvar``/``count`` layer, NaN/inf in a used layer, wrong
            config type.
        """
        cfg = PlannerConfig() if config is None else config
        if not isinstance(cfg, PlannerConfig):
            raise InputError(f"config: expected a PlannerConfig, got {type(cfg).__name__}")
        rob = RobotConfig() if robot is None else robot
        if not isinstance(rob, RobotConfig):
            raise InputError(f"robot: expected a RobotConfig, got {type(rob).__name__}")
        cvar, count, occ = grid_layers(grid)
        lethal = lethal_from_layers(cvar, count, occ, cfg.cvar_lethal, cfg.occupancy_lethal,
                                    cfg.unknown_cvar_lethal).view(np.uint8)
        model = FootprintModel.from_robot(rob, cfg.footprint_scale, grid.resolution_m, cfg.n_heading_bins,
                                          cfg.footprint_coverage)
        # node validity: the swept (all-heading) footprint, optionally of another scale (turning in place)
        swept = model.swept_offsets if cfg.node_footprint_scale is None else FootprintModel.from_robot(
            rob, cfg.node_footprint_scale, grid.resolution_m, cfg.n_heading_bins, cfg.footprint_coverage).swept_offsets
        h, w = grid.shape
        n_fold = model.n_bins // 2 if model.n_bins % 2 == 0 else model.n_bins
        dcache = np.empty((n_fold, h, w), dtype=np.float64)
        dflag = np.zeros((n_fold, h, w), dtype=np.uint8)
        nflag = np.zeros((h, w), dtype=np.uint8)
        ctx = (cvar, count, lethal, np.ascontiguousarray(model.offsets), np.ascontiguousarray(model.n_cells),
               np.ascontiguousarray(swept), dcache, dflag, nflag)
        res = grid.resolution_m
        prm = np.array([grid.origin_xy[0], grid.origin_xy[1], res, cfg.w1, cfg.w2, cfg.kappa_b], dtype=np.float64)
        # Lower bound of the density anywhere (footprint means lie within the cell extremes).
        c_min = float(np.exp(-cfg.w1 * cvar.max()) + cfg.w2 * np.exp(cfg.kappa_b - count.max()))
        return cls(grid=grid, config=cfg, model=model, ctx=ctx, prm=prm, c_min=c_min)

    # ------------------------------------------------------------------ Python-level queries
    def pose_valid(self, x: float, y: float, psi: float) -> bool:
        """Footprint of the pose inside the map and free of lethal cells."""
        return K.pose_density(self.ctx, self.prm, float(x), float(y), float(psi)) >= 0.0

    def node_valid(self, x: float, y: float) -> bool:
        """Footprint valid at every heading at (x, y) (rotation in place is safe)."""
        return bool(K.node_valid(self.ctx, self.prm, float(x), float(y)))

    def node_valid_grid(self) -> NDArray[np.bool_]:
        """Node validity of every cell centre, ``(H, W)`` bool (footprint valid at every heading)."""
        return K.node_valid_all(self.ctx)

    def density(self, x: float, y: float, psi: float) -> float:
        """Cost density of the pose's footprint, or ``inf`` where the pose is invalid."""
        d = K.pose_density(self.ctx, self.prm, float(x), float(y), float(psi))
        return float("inf") if d < 0 else float(d)

    def segment_cost(self, a_xy: ArrayLike, b_xy: ArrayLike) -> float:
        """``∫ c ds`` along the straight segment a-b, or ``inf`` if some sample is invalid."""
        a = np.asarray(a_xy, dtype=np.float64).reshape(-1)
        b = np.asarray(b_xy, dtype=np.float64).reshape(-1)
        c = K.segment_cost(self.ctx, self.prm, a[0], a[1], b[0], b[1])
        return float("inf") if c < 0 else float(c)

    def path_cost(self, path: ArrayLike, start_psi: float | None = None) -> float:
        """Total cost of a waypoint path ``(M, 2|3)`` (``inf`` if any part is invalid).

        If ``start_psi`` is given, the rotation in place at the first waypoint from
        ``start_psi`` to the first segment's heading must be valid too (as in :func:`plan`).
        """
        p = np.asarray(path, dtype=np.float64)
        if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] < 2:
            raise InputError(f"path: expected an (M, 2) or (M, 3) array, got shape {p.shape}")
        tot = 0.0
        for i in range(p.shape[0] - 1):
            if i == 0 and start_psi is not None:
                c = K.root_edge_cost(self.ctx, self.prm, p[0, 0], p[0, 1], float(start_psi), p[1, 0], p[1, 1])
            else:
                c = K.segment_cost(self.ctx, self.prm, p[i, 0], p[i, 1], p[i + 1, 0], p[i + 1, 1])
            if c < 0:
                return float("inf")
            tot += c
        return tot
