"""Pillar compression: voxel columns -> 2-D grid layers (DESIGN §4, paper §"Risk Assessment").

The paper compresses the z axis of its traversability octomap by taking "the worst case
scenario within each pillar". Here, for each ``(x, y)`` column of voxels:

``cvar``, ``count``, ``mean``, ``variance``
    Among the voxels of the column's *band* (the heights the robot can touch: from
    ``ground_z - band_below_ground_m`` up to ``ground_z + robot.height_m + band_margin_m``)
    that are occupied (``alpha / (alpha + beta) > occupancy_threshold``, or, for a voxel of the
    obstacle band whose mean is at most ``labelled_occupancy_max_mean``, ``> labelled_occupancy_threshold``: it
    holds an observation, so a surface) and
    hold at least one traversability observation (``kappa - kappa0 > 0``), the voxel with the *minimum* CVaR
    (the worst case) gives the cell its CVaR, its observation count ``kappa - kappa0``, its
    mean ``gamma`` and its ``variance`` = ``s^2``, the squared Student-t scale used by the
    CVaR (``b (kappa + 1) / (a kappa)`` for ``scale="predictive"``, ``b / (a kappa)`` for
    ``"marginal"``). A column with no such voxel takes the prior: count 0, CVaR, mean and
    variance of ``NIG(gamma0, kappa0, a0, b0)``.
``occupancy``
    The geometric veto: the largest ``P(occ)`` among the voxels of the column that lie in the
    *obstacle band* (lower face at least ``robot.max_step_m`` above ``ground_z``, lower face
    below the band top) and are *not covered* by traversability observations (count below
    ``obstacle_min_observations``). Voxels never observed by a ray are not in the map and do
    not count, so an unobserved column has occupancy 0 (and ``known`` 0).
``elevation``
    Upper face ``(iz + 1) r`` of the highest occupied voxel in the band (occupied as for ``cvar``), NaN if none.
``known``
    1 where the band of the column holds at least one observed voxel (a ray passed or ended
    there, or a value was fused), else 0.

Voxels above the band (overhangs: branches, a table top the robot passes under) never
influence the cell; voxels below the band (a ditch's bottom) neither.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.mapping import _kernels as K
from zestnav.mapping.config import MapConfig
from zestnav.mapping.grid import GridMap
from zestnav.mapping.nig import prior as nig_prior
from zestnav.risk.config import RiskConfig
from zestnav.robot import RobotConfig

__all__ = ["Band", "band_indices", "compress_pillars", "assemble_grid", "nig_scale_sq", "prior_cvar", "above_band_top",
           "with_above_band_layers", "labelled_threshold"]

_EPS = 1e-9


@dataclass(frozen=True)
class Band:
    """Voxel-index bounds (inclusive) of a column's band.

    Attributes
    ----------
    iz_lo, iz_hi : int
        Lowest and highest voxel layer of the band (the robot can touch these heights).
    iz_obstacle : int
        Lowest voxel layer counted as a geometric obstacle (lower face >= ground + max step).
    """

    iz_lo: int
    iz_hi: int
    iz_obstacle: int


def band_indices(resolution_m: float, ground_z: float, robot: RobotConfig, config: MapConfig) -> Band:
    """Integer voxel-layer bounds of the pillar band (see the module docstring).

    A layer ``iz`` covers ``[iz r, (iz + 1) r)``. The band holds every layer intersecting
    ``[ground_z - band_below_ground_m, ground_z + height_m + band_margin_m)``; obstacle layers
    are those of the band whose lower face ``iz r >= ground_z + max_step_m``.

    Raises
    ------
    InputError
        Non-finite ``ground_z``.
    """
    g = float(ground_z)
    if not math.isfinite(g):
        raise InputError(f"ground_z: must be finite, got {ground_z!r}")
    r = float(resolution_m)
    lo = g - config.band_below_ground_m
    hi = g + robot.height_m + config.band_margin_m
    iz_lo = math.floor(lo / r + _EPS)
    iz_hi = math.ceil(hi / r - _EPS) - 1
    iz_obs = math.ceil((g + robot.max_step_m) / r - _EPS)
    return Band(int(iz_lo), int(max(iz_hi, iz_lo)), int(iz_obs))


def nig_scale_sq(kappa: ArrayLike, a: ArrayLike, b: ArrayLike, scale: str) -> NDArray[np.float64]:
    """Squared Student-t scale of the NIG (DESIGN §4): predictive ``b (kappa+1)/(a kappa)`` or
    marginal ``b / (a kappa)``."""
    k = np.asarray(kappa, dtype=np.float64)
    if scale == "predictive":
        return np.asarray(b, dtype=np.float64) * (k + 1.0) / (np.asarray(a, dtype=np.float64) * k)
    if scale == "marginal":
        return np.asarray(b, dtype=np.float64) / (np.asarray(a, dtype=np.float64) * k)
    raise InputError(f"scale: expected 'predictive' or 'marginal', got {scale!r}")


def _risk_cvar(gamma, kappa, a, b, risk: RiskConfig) -> NDArray[np.float64]:
    from zestnav.risk import cvar  # helper B's public API (DESIGN §4)

    return np.asarray(
        cvar(gamma, kappa, a, b, confidence=risk.confidence, method=risk.method, scale=risk.scale),
        dtype=np.float64,
    )


def prior_cvar(config: MapConfig, risk: RiskConfig) -> float:
    """The CVaR of the NIG prior: what a column no labelled voxel sets holds in layer ``cvar``."""
    p0 = nig_prior(config)
    return float(_risk_cvar(p0.gamma, p0.kappa, p0.a, p0.b, risk))


def compress_pillars(
    ixyz: ArrayLike,
    p_occ: ArrayLike,
    gamma: ArrayLike,
    kappa: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    *,
    ix0: int,
    iy0: int,
    shape: tuple[int, int],
    resolution_m: float,
    robot: RobotConfig | None = None,
    risk: RiskConfig | None = None,
    config: MapConfig | None = None,
    ground_z: float = 0.0,
    above_band_height_m: float | None = None,
) -> GridMap:
    """Compress voxel columns into a :class:`GridMap` (pure; see the module docstring).

    Parameters
    ----------
    ixyz : (M, 3) int array_like
        Voxel indices of the observed voxels to consider (others are ignored; voxels outside
        the grid window or outside the band are skipped).
    p_occ : (M,) array_like
        Occupancy probability ``alpha / (alpha + beta)`` of each voxel.
    gamma, kappa, a, b : (M,) array_like
        NIG parameters per voxel (the prior for voxels without observations).
    ix0, iy0 : int
        Voxel column index of grid cell ``[0, 0]``.
    shape : (H, W)
        Grid size in cells (one cell per voxel column).
    resolution_m : float
        Voxel edge = cell edge, metres.
    robot, risk, config : optional
        Robot size (band height, max step), CVaR settings, map priors and band margins.
    ground_z : float
        Ground height in the map frame, metres.
    above_band_height_m : float, optional
        As :meth:`zestnav.mapping.VoxelMap.to_grid`: also read the layers above the band up to
        the band top of a robot this tall, into ``above_elevation`` (upper face of the highest
        occupied voxel there, NaN where none) and ``above_mean`` (lowest posterior mean of the
        labelled voxels there, occupied or free; NaN where none is labelled).

    Returns
    -------
    GridMap
        Layers ``cvar, count, mean, variance, occupancy, elevation, known`` of shape ``(H, W)``
        (and ``above_elevation``, ``above_mean`` with ``above_band_height_m``);
        ``origin_xy = (ix0 r, iy0 r)``.

    Raises
    ------
    InputError
        ``ixyz`` not integer ``(M, 3)``, mismatched lengths, a bad shape, a negative or non-finite
        ``above_band_height_m``, invalid NIG parameters (from :func:`zestnav.risk.cvar`).
    """
    robot = robot or RobotConfig()
    risk = risk or RiskConfig()
    config = config or MapConfig()
    r = float(resolution_m)
    if not (math.isfinite(r) and r > 0):
        raise InputError(f"resolution_m: must be positive, got {resolution_m!r}")
    h, w = (int(shape[0]), int(shape[1]))
    if h <= 0 or w <= 0:
        raise InputError(f"shape: expected positive (H, W), got {shape!r}")
    raw = np.asarray(ixyz)
    if raw.size == 0:
        raw = raw.reshape(0, 3)
    if raw.ndim != 2 or raw.shape[1] != 3 or not (np.issubdtype(raw.dtype, np.integer) or raw.size == 0):
        raise InputError(f"ixyz: expected integer voxel indices of shape (M, 3), got {raw.dtype} {raw.shape}")
    idx = raw.astype(np.int64, copy=False)
    arrays = [np.asarray(v, dtype=np.float64).reshape(-1) for v in (p_occ, gamma, kappa, a, b)]
    m = idx.shape[0]
    for name, arr in zip(("p_occ", "gamma", "kappa", "a", "b"), arrays):
        if arr.shape[0] != m:
            raise InputError(f"{name}: length {arr.shape[0]} differs from {m} voxels")
    p, g, k, aa, bb = arrays
    band = band_indices(r, ground_z, robot, config)
    iz_above_hi = above_band_top(band, r, ground_z, robot, config, above_band_height_m)
    p0 = nig_prior(config)
    n_obs = np.maximum(k - p0.kappa, 0.0)
    occ, top_iz, known, cand_col, cand_idx, above_iz, above_gamma = K.pillar_reduce_arrays(
        idx[:, 0] - int(ix0), idx[:, 1] - int(iy0), idx[:, 2], p, n_obs, g, w, h, band.iz_lo, band.iz_hi,
        band.iz_obstacle, float(config.occupancy_threshold), float(config.obstacle_min_observations),
        iz_above_hi, labelled_threshold(config), float(config.labelled_occupancy_max_mean))
    grid = assemble_grid(occ, top_iz, known, cand_col, g[cand_idx], k[cand_idx], aa[cand_idx], bb[cand_idx],
                         ix0=int(ix0), iy0=int(iy0), shape=(h, w), resolution_m=r, risk=risk, config=config)
    return grid if above_band_height_m is None else with_above_band_layers(grid, above_iz, above_gamma)


def labelled_threshold(config: MapConfig) -> float:
    """Occupancy threshold of the labelled voxels of the obstacle band (``labelled_occupancy_threshold``).

    ``config.occupancy_threshold`` when the key is None (every voxel the same test).
    """
    t = config.labelled_occupancy_threshold
    return float(config.occupancy_threshold if t is None else t)


def above_band_top(band: Band, resolution_m: float, ground_z: float, robot: RobotConfig, config: MapConfig,
                   above_band_height_m: float | None) -> int:
    """Highest layer read above the band: the band top of a robot ``above_band_height_m`` tall.

    ``band.iz_hi`` (no layer above the band) when ``above_band_height_m`` is None.

    Raises
    ------
    InputError
        ``above_band_height_m`` negative or not finite.
    """
    if above_band_height_m is None:
        return band.iz_hi
    hm = float(above_band_height_m)
    if not (math.isfinite(hm) and hm >= 0):
        raise InputError(f"above_band_height_m: expected a finite height >= 0, got {above_band_height_m!r}")
    return band_indices(resolution_m, ground_z, robot.replace(height_m=max(hm, robot.height_m)), config).iz_hi


def with_above_band_layers(grid: GridMap, above_iz: NDArray[np.int64], above_gamma: NDArray[np.float64]) -> GridMap:
    """``grid`` plus ``above_elevation`` (upper face of ``above_iz``, NaN where none) and ``above_mean``.

    ``above_iz``, ``above_gamma``: (H*W,) per-column outputs of the pillar kernels.
    """
    h, w = grid.shape
    return grid.with_layers(above_elevation=top_face_m(above_iz, grid.resolution_m).reshape(h, w),
                            above_mean=np.asarray(above_gamma).reshape(h, w))


def top_face_m(top_iz: NDArray[np.int64], resolution_m: float) -> NDArray[np.float64]:
    """Upper face ``(iz + 1) r`` of per-column top layers, NaN where a column has none (``INDEX_MIN - 1``)."""
    return np.where(top_iz > K.INDEX_MIN - 1, (top_iz + 1) * float(resolution_m), np.nan)


def assemble_grid(
    occ: NDArray[np.float64],
    top_iz: NDArray[np.int64],
    known: NDArray[np.bool_],
    cand_col: NDArray[np.int64],
    gamma: NDArray[np.float64],
    kappa: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    *,
    ix0: int,
    iy0: int,
    shape: tuple[int, int],
    resolution_m: float,
    risk: RiskConfig,
    config: MapConfig,
    view_range_m: NDArray[np.floating] | None = None,
) -> GridMap:
    """Final step of pillar compression: CVaR of the candidates, worst per column, the layers.

    ``occ``, ``top_iz``, ``known`` are the per-column reductions and ``cand_col`` / NIG arrays
    the CVaR candidates (occupied voxels with observations), as returned by the kernels
    :func:`zestnav.mapping._kernels.pillar_reduce_arrays` / ``pillar_reduce_slots``.
    ``view_range_m`` (one per candidate), when given, becomes layer ``view_range_m``: the value of
    the candidate that sets each column's CVaR (inf in columns without one).
    """
    h, w = shape
    r = float(resolution_m)
    p0 = nig_prior(config)
    n_cols = h * w
    prior_var = float(nig_scale_sq(p0.kappa, p0.a, p0.b, risk.scale))
    cvar_l = np.full(n_cols, prior_cvar(config, risk))
    count_l = np.zeros(n_cols)
    mean_l = np.full(n_cols, p0.gamma)
    var_l = np.full(n_cols, prior_var)
    if cand_col.shape[0]:
        cv = _risk_cvar(gamma, kappa, a, b, risk)
        best = K.argmin_per_column(cand_col, cv, n_cols)
        has = best >= 0
        bi = best[has]
        cvar_l[has] = cv[bi]
        count_l[has] = np.maximum(kappa[bi] - p0.kappa, 0.0)
        mean_l[has] = gamma[bi]
        var_l[has] = nig_scale_sq(kappa[bi], a[bi], b[bi], risk.scale)
    view_l = None
    if view_range_m is not None:
        view_l = np.full(n_cols, np.inf)
        if cand_col.shape[0]:
            view_l[has] = np.asarray(view_range_m, dtype=np.float64)[bi]
    elev = top_face_m(top_iz, r)
    layers = {
        "cvar": cvar_l.reshape(h, w),
        "count": count_l.reshape(h, w),
        "mean": mean_l.reshape(h, w),
        "variance": var_l.reshape(h, w),
        "occupancy": occ.reshape(h, w),
        "elevation": elev.reshape(h, w),
        "known": known.astype(np.float64).reshape(h, w),
    }
    if view_l is not None:
        layers["view_range_m"] = view_l.reshape(h, w)
    return GridMap(layers=layers, resolution_m=r, origin_xy=np.array([ix0 * r, iy0 * r]))
