"""MPPI controller with the ZeST cost and speed conditioning (paper "Traversability-based Model
Predictive Controller"; DESIGN §6).

Model: unicycle / skid-steer, state ``x = (x, y, psi)`` in the map frame, control
``u = (v, omega)`` (m/s, rad/s), integrated with the midpoint rule at ``dt_s``. Controls are
limited to ``[v_min, v_max] x [-omega_max, omega_max]`` and their change per step to
``accel_max dt`` and ``alpha_max dt``; every sample is clamped sequentially from the command
applied last, so the weighted average (a convex combination) respects the same limits.

One :meth:`MPPI.step`:

1. reference: the point of ``path`` closest to the robot, then ``N`` steps along the path at
   the reference speed (braking to the path's end; times ``f(n)`` of the path's footprint
   count when ``condition_reference_speed``), and the nominal controls ``u^r``;
2. ``K`` samples ``u_k = clamp(u_nom + Sigma^(1/2) eps_k)``, scored by the fused numba kernel
   (cost in :mod:`zestnav.control._kernels`);
3. weights ``w_k = exp(-(S_k - min S) / lambda) / eta`` (baseline subtraction), optimal sequence
   ``u* = sum_k w_k u_k``;
4. apply ``u*_0``; the next nominal sequence is ``u*`` shifted by one step (last repeated),
   or by ``round(call_period_s / dt_s)`` steps when the controller runs slower than ``dt_s``.
   Within ``goal_tolerance_m`` of the path's end ``u*`` is replaced by braking to (0, 0):
   MPPI's clamped noise (``v >= v_min = 0``) biases the average forward and would creep on.

State kept between calls (and nothing else): the shifted sequence (warm start), the command
applied last (the rate limits are measured from it; ``step(..., u_prev=...)`` overrides it)
and the seeded generator that gives each call its noise seed. :meth:`MPPI.reset` clears the
first two and re-seeds the third, so a reset controller repeats its outputs exactly. (Scratch
buffers are also reused between calls for speed; their contents never carry over.) One
controller must not be stepped from two threads at once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.control import _kernels as K
from zestnav.control._rng import ziggurat_tables
from zestnav.control.config import MPPIConfig
from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.planning.config import PlannerConfig
from zestnav.planning.footprint import FootprintModel, grid_layers, lethal_from_layers
from zestnav.robot import RobotConfig
from zestnav.validation import as_float_array, as_pose2d

__all__ = ["MPPI", "ControlResult", "ControlLimits", "unicycle_rollout"]


@dataclass(frozen=True)
class ControlLimits:
    """Resolved command limits (config values, or RobotConfig where the config says None)."""

    v_min_mps: float
    v_max_mps: float
    omega_max_radps: float
    accel_max_mps2: float
    alpha_max_radps2: float


@dataclass(frozen=True, eq=False)
class ControlResult:
    """Outcome of one :meth:`MPPI.step`.

    Attributes
    ----------
    command : (float, float)
        ``(v m/s, omega rad/s)`` to apply now (first control of ``controls``).
    controls : (N, 2) ndarray
        Optimal control sequence ``u*`` (weighted average of the samples).
    rollout : (N+1, 3) ndarray
        States ``(x, y, psi)`` predicted for ``controls`` from the current state (row 0).
    reference : (N+1, 3) ndarray
        Reference states ``x^r`` resampled from the path.
    reference_controls : (N, 2) ndarray
        Nominal controls ``u^r`` (before the speed factor).
    speed_factor : (N,) ndarray
        ``f(n_i)`` along ``rollout`` (footprint count at ``x_i``).
    rollout_cvar, rollout_count : (N+1,) ndarray
        Footprint CVaR and count along ``rollout``.
    rollout_lethal : (N+1,) bool ndarray
        Footprint lethal or outside the map along ``rollout``.
    cost_min, cost_mean : float
        Minimum and mean rollout cost over the K samples.
    cost_optimal : float
        Cost of ``rollout`` (the averaged sequence).
    effective_sample_size : float
        ``1 / sum_k w_k^2`` in ``[1, K]``.
    lethal_fraction : float
        Fraction of the samples with at least one lethal/outside predicted state.
    path_progress_m, distance_to_path_m, path_length_m : float
        Arc length of the path point closest to the robot, distance to it, path length.
    remaining_m : float
        ``path_length_m - path_progress_m``.
    at_goal : bool
        The robot is within ``goal_tolerance_m`` of the path's end; ``controls`` then brake
        to a stop at the rate limits (the samples are still drawn and scored).
    noise_seed : int
        Seed of this call's noise (reproduces the samples with ``_rng.fill_std_normal``).
    compute_time_s : float
        Wall time of the step.
    """

    command: tuple[float, float]
    controls: NDArray[np.float64]
    rollout: NDArray[np.float64]
    reference: NDArray[np.float64]
    reference_controls: NDArray[np.float64]
    speed_factor: NDArray[np.float64]
    rollout_cvar: NDArray[np.float64]
    rollout_count: NDArray[np.float64]
    rollout_lethal: NDArray[np.bool_]
    cost_min: float
    cost_mean: float
    cost_optimal: float
    effective_sample_size: float
    lethal_fraction: float
    path_progress_m: float
    distance_to_path_m: float
    path_length_m: float
    remaining_m: float
    at_goal: bool
    noise_seed: int
    compute_time_s: float

    @property
    def cost_stats(self) -> dict[str, float]:
        """``min``, ``mean``, ``optimal`` cost, ``ess`` and ``lethal_fraction`` in one dict."""
        return {"min": self.cost_min, "mean": self.cost_mean, "optimal": self.cost_optimal,
                "ess": self.effective_sample_size, "lethal_fraction": self.lethal_fraction}

    @property
    def all_samples_lethal(self) -> bool:
        """Every sample hit a lethal cell or left the map (the robot may be boxed in)."""
        return self.lethal_fraction >= 1.0


@dataclass(eq=False)
class _Workspace:
    """Scratch arrays of the fused kernel (no state: see ``MPPI._workspace``)."""

    key: tuple
    tab: NDArray[np.float64]
    lin4: NDArray[np.int64]
    win: NDArray[np.int64]
    slot: NDArray[np.int32]
    memo: NDArray[np.float64]
    keys: NDArray[np.int64]
    mcount: NDArray[np.int64]
    u_samples: NDArray[np.float64]
    costs: NDArray[np.float64]
    nbad: NDArray[np.int64]


def unicycle_rollout(state: ArrayLike, controls: ArrayLike, dt_s: float) -> NDArray[np.float64]:
    """States of the controller's motion model for a control sequence.

    Parameters
    ----------
    state : (3,) array_like
        Initial ``(x, y, psi)``, map frame.
    controls : (N, 2) array_like
        ``(v m/s, omega rad/s)`` per step (not clamped).
    dt_s : float
        Step, seconds (> 0).

    Returns
    -------
    (N+1, 3) ndarray
        Row 0 is ``state``; midpoint rule ``x += v cos(psi + omega dt / 2) dt`` etc.

    Raises
    ------
    InputError
        Bad shapes, non-finite values or a non-positive ``dt_s``.
    """
    x0 = as_pose2d(state, "state")
    u = as_float_array(controls, "controls", shape=(None, 2))
    if not np.isfinite(dt_s) or dt_s <= 0:
        raise InputError(f"dt_s: must be a positive finite number, got {dt_s!r}")
    out = np.empty((u.shape[0] + 1, 3))
    return K.rollout_states(x0, np.ascontiguousarray(u), float(dt_s), out)


class MPPI:
    """Model Predictive Path Integral controller with ZeST's CVaR and count costs.

    Parameters
    ----------
    config : MPPIConfig, optional
        Sampling, limits and weights (defaults if None).
    robot : RobotConfig, optional
        Speed limits when the config leaves them None, and the footprint size.
    planner_config : PlannerConfig, optional
        Footprint scale, heading bins and lethal thresholds, shared with the planner so that
        both agree on what is lethal.
    seed : int
        Seed of the noise; equal seeds and equal call sequences give equal outputs.

    Examples
    --------
    >>> ctrl = MPPI(MPPIConfig(num_samples=256, horizon=20))
    >>> res = ctrl.step((0.0, 0.0, 0.0), grid, path)      # doctest: +SKIP
    >>> v, omega = res.command                             # doctest: +SKIP
    """

    def __init__(
        self,
        config: MPPIConfig | None = None,
        robot: RobotConfig | None = None,
        planner_config: PlannerConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.config = config if config is not None else MPPIConfig()
        self.robot = robot if robot is not None else RobotConfig()
        self.planner_config = planner_config if planner_config is not None else PlannerConfig()
        for name, obj, cls in (("config", self.config, MPPIConfig), ("robot", self.robot, RobotConfig),
                               ("planner_config", self.planner_config, PlannerConfig)):
            if not isinstance(obj, cls):
                raise InputError(f"{name}: expected a {cls.__name__}, got {type(obj).__name__}")
        try:
            self.seed = int(seed)
        except (TypeError, ValueError):
            raise InputError(f"seed: expected an integer, got {seed!r}") from None
        if self.seed < 0:
            raise InputError(f"seed: must be >= 0, got {seed!r}")
        c = self.config
        self.limits = ControlLimits(
            v_min_mps=float(c.v_min_mps),
            v_max_mps=float(c.v_max_mps if c.v_max_mps is not None else self.robot.max_speed_mps),
            omega_max_radps=float(
                c.omega_max_radps if c.omega_max_radps is not None else self.robot.max_yaw_rate_radps),
            accel_max_mps2=float(c.accel_max_mps2),
            alpha_max_radps2=float(c.alpha_max_radps2),
        )
        period = c.call_period_s if c.call_period_s is not None else c.dt_s
        self._shift_steps = max(1, int(round(period / c.dt_s)))
        self._rng = np.random.default_rng(self.seed)
        self._u_nom: NDArray[np.float64] | None = None
        self._u_last = np.zeros(2)
        self._ws: _Workspace | None = None  # scratch buffers only (see _workspace)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the warm start and the last command (zero), and re-seed the noise."""
        self._rng = np.random.default_rng(self.seed)
        self._u_nom = None
        self._u_last = np.zeros(2)

    @property
    def last_command(self) -> tuple[float, float]:
        """The command returned by the last :meth:`step` (``(0, 0)`` after a reset)."""
        return float(self._u_last[0]), float(self._u_last[1])

    # ------------------------------------------------------------------ helpers
    def _workspace(self, n_samples: int, n_steps: int, radius: int, fp: FootprintModel) -> _Workspace:
        """Scratch buffers, reused between calls to avoid ~2 ms of page faults per step.

        Their contents never carry over: everything is overwritten each call, and the memo's
        slot table is restored to -1 by the kernel before it returns.
        """
        key = (n_samples, n_steps, radius, fp.offsets.shape)
        ws = self._ws
        if ws is None or ws.key != key:
            side = 2 * radius + 1
            n_memo = side * side * fp.offsets.shape[0]
            cap = min(n_memo, 65536)
            ws = _Workspace(
                key=key,
                tab=np.empty(max(side * side * 4, 4)),
                lin4=np.zeros(fp.offsets.shape[:2], dtype=np.int64),
                win=np.zeros(5, dtype=np.int64),
                slot=np.full(n_memo, -1, dtype=np.int32),
                memo=np.empty((cap, 4)),
                keys=np.empty(cap, dtype=np.int64),
                mcount=np.zeros(1, dtype=np.int64),
                u_samples=np.empty((n_samples, n_steps, 2)),
                costs=np.empty(n_samples),
                nbad=np.empty(n_samples, dtype=np.int64),
            )
            self._ws = ws
        return ws

    def _params(self, grid: GridMap) -> NDArray[np.float64]:
        c = self.config
        lim = self.limits
        prm = np.zeros(K.P_SIZE)
        prm[K.P_DT] = c.dt_s
        prm[K.P_SIG_V] = c.noise_sigma_v_mps
        prm[K.P_SIG_W] = c.noise_sigma_omega_radps
        prm[K.P_VMIN] = lim.v_min_mps
        prm[K.P_VMAX] = lim.v_max_mps
        prm[K.P_WMAX] = lim.omega_max_radps
        prm[K.P_DV] = lim.accel_max_mps2 * c.dt_s
        prm[K.P_DW] = lim.alpha_max_radps2 * c.dt_s
        prm[K.P_QX], prm[K.P_QY], prm[K.P_QPSI] = c.q
        prm[K.P_QNX], prm[K.P_QNY], prm[K.P_QNPSI] = c.q_terminal
        prm[K.P_RV], prm[K.P_RW] = c.r
        prm[K.P_W1] = c.w1
        prm[K.P_W2] = c.w2
        prm[K.P_N0] = c.n0
        prm[K.P_LETHAL] = c.lethal_penalty
        prm[K.P_LGAIN] = c.lethal_overlap_gain
        prm[K.P_GAMMA] = c.info_gamma
        prm[K.P_PLAIN_NORM] = 1.0 if c.action_norm == "plain" else 0.0
        prm[K.P_OX] = float(grid.origin_xy[0])
        prm[K.P_OY] = float(grid.origin_xy[1])
        prm[K.P_RES] = float(grid.resolution_m)
        return prm

    def _grid_arrays(self, grid: GridMap):
        if not isinstance(grid, GridMap):
            raise InputError(f"grid: expected a zestnav.mapping.GridMap, got {type(grid).__name__}")
        pc = self.planner_config
        cvar, count, occ = grid_layers(grid)
        lethal = lethal_from_layers(cvar, count, occ, pc.cvar_lethal, occupancy_lethal=pc.occupancy_lethal,
                                    unknown_cvar_lethal=pc.unknown_cvar_lethal).astype(np.uint8)
        # FootprintModel memoizes its masks per (size, resolution, bins, coverage)
        fp = FootprintModel.from_robot(self.robot, pc.footprint_scale, float(grid.resolution_m),
                                       int(pc.n_heading_bins), pc.footprint_coverage)
        return cvar, count, lethal, fp

    # ------------------------------------------------------------------ control
    def step(
        self,
        state: ArrayLike,
        grid: GridMap,
        path: ArrayLike,
        *,
        u_prev: ArrayLike | None = None,
        speed_count: ArrayLike | None = None,
    ) -> ControlResult:
        """One MPPI iteration: the command to apply now and the predicted optimal rollout.

        Parameters
        ----------
        state : (3,) array_like
            Robot pose ``(x, y, psi)`` in the map frame (the grid's frame).
        grid : GridMap
            Layers ``cvar`` and ``count`` (required) and ``occupancy`` (optional); lethal
            cells as :func:`zestnav.planning.footprint.lethal_mask` with the planner config.
        path : (M, 3) array_like
            Planner path ``(x, y, psi)`` in the map frame, M >= 1 (one point = hold there).
        u_prev : (2,) array_like, optional
            Command actually applied last, if it differs from the one this controller
            returned (e.g. an emergency stop); the rate limits start from it.
        speed_count : (H, W) array_like, optional
            The count ``n`` the speed factor ``f(n)`` reads (in the rollouts and the reference),
            instead of the grid's ``count`` layer, which still decides the lethal cells (a
            never-observed cell is not lethal by its CVaR). E.g. the count the answers gave, where
            the grid's count also holds values lent to unobserved cells. Finite, ``>= 0``.

        Returns
        -------
        ControlResult

        Raises
        ------
        InputError
            Non-finite or mis-shaped ``state``/``path``/``u_prev``, an empty path, a grid
            without the needed layers or with NaN in them, or a ``speed_count`` not of the grid's
            shape, not finite or negative.
        """
        t0 = time.perf_counter()
        c = self.config
        x0 = np.ascontiguousarray(as_pose2d(state, "state"))
        p = as_float_array(path, "path")
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"path: expected shape (M, 3) of (x, y, psi), got {p.shape}")
        if p.shape[0] == 0:
            raise InputError("path: is empty (need at least one (x, y, psi) point)")
        p = np.ascontiguousarray(p)
        if u_prev is not None:
            u_last = np.array(as_float_array(u_prev, "u_prev", shape=(2,)), dtype=np.float64)
        else:
            u_last = self._u_last.copy()
        cvar, count, lethal, fp = self._grid_arrays(grid)
        if speed_count is not None:
            count = as_float_array(speed_count, "speed_count", shape=count.shape)
            if np.any(count < 0):
                raise InputError("speed_count: must be >= 0 (a count of observations)")
            count = np.ascontiguousarray(count, dtype=np.float64)
        if c.ignore_start_lethal:
            # the cells a turn in place here covers are not lethal for these rollouts (a copy: the grid is not changed)
            iy0, ix0 = fp.cells_at(x0, grid.origin_xy, lethal.shape, swept=True)
            if np.any(lethal[iy0, ix0]):
                lethal = lethal.copy()
                lethal[iy0, ix0] = 0
        prm = self._params(grid)
        n_steps = c.horizon
        n_samples = c.num_samples
        lim = self.limits

        ref_x = np.empty((n_steps + 1, 3))
        ref_u = np.empty((n_steps, 2))
        v_ref = min(c.reference_speed_mps, lim.v_max_mps)
        s0, dist, total = K.build_reference(
            p, x0, n_steps, v_ref, 0.5 * lim.accel_max_mps2, c.condition_reference_speed,
            0 if c.heading_reference == "tangent" else 1, cvar, count, lethal, fp.offsets, fp.n_cells,
            prm, ref_x, ref_u)

        if c.warm_start and self._u_nom is not None and self._u_nom.shape == (n_steps, 2):
            u_nom = self._u_nom
        else:
            # cold start: the reference controls, slowed by the path's speed factor, feasible
            cv_r = np.empty(n_steps + 1)
            n_r = np.empty(n_steps + 1)
            bad_r = np.empty(n_steps + 1, dtype=np.bool_)
            f_r = np.empty(n_steps)
            K.simulate(x0, ref_u, ref_x, ref_u, cvar, count, lethal, fp.offsets, fp.n_cells, prm,
                       np.empty((n_steps + 1, 3)), cv_r, n_r, bad_r, f_r)
            guess = ref_u * f_r[:, None]
            u_nom = K.clamp_sequence(np.ascontiguousarray(guess), u_last, prm, np.empty((n_steps, 2)))

        # the footprint terms at x_0, as the kernels compute them at every later state
        cv0, n0_, bad0, share0 = K.footprint_terms(x0[0], x0[1], x0[2], cvar, count, lethal, fp.offsets,
                                                   fp.n_cells, prm)
        fp0 = np.array([cv0, n0_, 1.0 if bad0 else 0.0, share0])

        # pack the cells the rollouts can reach (speed limit x horizon) for the fused kernel
        res = float(grid.resolution_m)
        reach = int(np.abs(fp.offsets).max()) if fp.offsets.size else 0
        max_dist = max(abs(lim.v_min_mps), lim.v_max_mps) * n_steps * c.dt_s
        radius = int(np.ceil(max_dist / res)) + reach + 2
        iy_c = int(np.floor((x0[1] - prm[K.P_OY]) / res))
        ix_c = int(np.floor((x0[0] - prm[K.P_OX]) / res))
        ws = self._workspace(n_samples, n_steps, radius, fp)
        K.build_window(cvar, count, lethal, iy_c, ix_c, radius, reach, fp.offsets, fp.n_cells,
                       ws.tab, ws.lin4, ws.win)

        seed = int(self._rng.integers(0, 2**63 - 1))
        ki, wi, fi = ziggurat_tables()
        u_new = np.empty((n_steps, 2))
        kernel = K.mppi_iteration_parallel if c.parallel else K.mppi_iteration
        cost_min, cost_mean, ess = kernel(
            np.uint64(seed), x0, u_last, np.ascontiguousarray(u_nom), ref_x, ref_u, ws.tab, ws.lin4,
            ws.win, ws.slot, ws.memo, ws.keys, ws.mcount, cvar, count, lethal, fp.offsets, fp.n_cells,
            prm, fp0, ki, wi, fi, n_samples, float(c.temperature), ws.u_samples, ws.costs, ws.nbad,
            u_new)

        at_goal = False
        if c.goal_tolerance_m > 0.0:
            d_end = float(np.hypot(x0[0] - p[-1, 0], x0[1] - p[-1, 1]))
            at_goal = d_end <= c.goal_tolerance_m and total - s0 <= c.goal_tolerance_m
        if at_goal:
            # hold at the end of the path: brake to zero within the rate limits
            u_new = K.clamp_sequence(np.zeros((n_steps, 2)), u_last, prm, np.empty((n_steps, 2)))

        states = np.empty((n_steps + 1, 3))
        cv_o = np.empty(n_steps + 1)
        n_o = np.empty(n_steps + 1)
        bad_o = np.empty(n_steps + 1, dtype=np.bool_)
        f_o = np.empty(n_steps)
        cost_opt = K.simulate(x0, u_new, ref_x, ref_u, cvar, count, lethal, fp.offsets, fp.n_cells,
                              prm, states, cv_o, n_o, bad_o, f_o)

        # warm start: shift by the call period (one step by default), repeat the last control
        shift = min(self._shift_steps, n_steps)
        nxt = np.empty_like(u_new)
        nxt[: n_steps - shift] = u_new[shift:]
        nxt[n_steps - shift:] = u_new[-1]
        self._u_nom = nxt
        self._u_last = u_new[0].copy()

        return ControlResult(
            command=(float(u_new[0, 0]), float(u_new[0, 1])),
            controls=u_new,
            rollout=states,
            reference=ref_x,
            reference_controls=ref_u,
            speed_factor=f_o,
            rollout_cvar=cv_o,
            rollout_count=n_o,
            rollout_lethal=bad_o,
            cost_min=float(cost_min),
            cost_mean=float(cost_mean),
            cost_optimal=float(cost_opt),
            effective_sample_size=float(ess),
            lethal_fraction=float(np.count_nonzero(ws.nbad) / n_samples),
            path_progress_m=float(s0),
            distance_to_path_m=float(dist),
            path_length_m=float(total),
            remaining_m=float(max(total - s0, 0.0)),
            at_goal=at_goal,
            noise_seed=seed,
            compute_time_s=time.perf_counter() - t0,
        )
