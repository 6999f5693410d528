"""Robot footprint on the 2-D grid and the planner's cost density (paper "Footprint
Approximation"; DESIGN §5).

The footprint of a pose ``(x, y, psi)`` is a rectangle aligned with ``psi`` of size
``scale * (length, width)`` (the paper: half the robot's size). It is *rasterized per heading
bin*: for each of ``n_bins`` headings ``psi_k = 2 pi k / n_bins`` we precompute the cell
offsets ``[d_iy, d_ix]``, measured from the cell holding the pose (the pose's own cell is
always included). Two coverage rules:

- ``"centre"`` (default): the cells whose centres fall inside the rectangle placed at the
  centre of the pose's cell with heading ``psi_k``. A pose elsewhere in its cell, or at a
  heading up to half a bin away, is covered only up to about half a cell (0.05-0.07 m at
  0.1 m cells) plus the bin's rotation at the corners.
- ``"conservative"``: the union of those cells over the positions of the pose inside its cell
  and the headings of the bin, sampled on a 5 x 5 grid of positions (edges included) and 3
  headings (the bin's ends and centre): a pose anywhere in the cell and the bin can then only
  miss what a shift of an eighth of a cell or a quarter of a bin uncovers (no miss in the
  randomized test). The masks are about half a cell larger per side.

Evaluating a pose is then a table look-up plus a short loop over a handful of cells — array
work, no geometry.
A heading is assigned to the nearest bin. For an even number of bins the offsets of
``psi + pi`` are exactly the negated offsets of ``psi`` (the rectangle is centred), so a
segment costs the same in both directions.

Footprint statistics (paper): CVaR_fp and count_fp are the *means* over the covered cells;
the footprint is lethal when *any* covered cell is lethal (:func:`lethal_mask`), and not
``inside`` when any covered cell lies outside the map — the planner treats both as invalid.

Cost density (DESIGN §5)::

    c = exp(-w1 * CVaR_fp) + w2 * exp(kappa_b - count_fp)

Grid layers used: ``cvar`` and ``count`` (required), ``occupancy`` (optional, missing = 0,
i.e. no geometric obstacle). NaN in a used layer raises :class:`~zestnav.errors.InputError`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.robot import RobotConfig
from zestnav.validation import as_float_array, as_pose2d

__all__ = [
    "FootprintModel",
    "FootprintStats",
    "grid_layers",
    "lethal_mask",
    "footprint_stats",
    "heading_bin",
    "evaluate_footprints",
    "cost_density",
]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class FootprintModel:
    """Rasterized, per-heading-bin footprint masks.

    Attributes
    ----------
    offsets : (n_bins, max_cells, 2) int32
        ``[d_iy, d_ix]`` cell offsets covered at heading bin ``k`` (rows beyond
        ``n_cells[k]`` are padding, zero).
    n_cells : (n_bins,) int32
        Number of valid offset rows per bin.
    swept_offsets : (n_swept, 2) int32
        Union of the offsets over all bins: the cells a rotation in place can touch.
    length_m, width_m : float
        Footprint rectangle size (already scaled), metres.
    resolution_m : float
        Grid resolution the offsets were built for.
    coverage : {"centre", "conservative"}
        Rasterization rule (module docstring).
    """

    offsets: NDArray[np.int32]
    n_cells: NDArray[np.int32]
    swept_offsets: NDArray[np.int32]
    length_m: float
    width_m: float
    resolution_m: float
    coverage: str = "centre"

    @property
    def n_bins(self) -> int:
        """Number of heading bins."""
        return int(self.offsets.shape[0])

    def cells_at(self, pose: ArrayLike, origin_xy: ArrayLike, shape: tuple[int, int], *,
                 swept: bool = False) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Grid cells ``(iy, ix)`` the footprint covers at ``pose``, those inside a grid of ``shape``.

        The cells :func:`footprint_stats` reads at that pose (the pose's cell plus the offsets of its
        heading bin), or with ``swept`` those of every heading bin (``swept_offsets``: what a turn in
        place at the pose's position covers; the heading is then ignored).

        Parameters
        ----------
        pose : (3,) array_like
            ``(x, y, psi)`` in the grid's frame.
        origin_xy : (2,) array_like
            Outer corner of cell ``[0, 0]``, metres.
        shape : (int, int)
            Grid shape ``(H, W)``.
        swept : bool, default False
            Every heading's cells instead of the pose's heading bin's.

        Returns
        -------
        iy, ix : (n,) intp
            Row and column indices (cells outside the grid left out).

        Raises
        ------
        InputError
            A pose or origin of the wrong shape or not finite.
        """
        x, y, psi = as_pose2d(pose, "pose")
        ox, oy = as_float_array(origin_xy, "origin_xy", shape=(2,))
        if swept:
            off = self.swept_offsets
        else:
            k = heading_bin(float(psi), self.n_bins)
            off = self.offsets[k, : int(self.n_cells[k])]
        iy = int(math.floor((y - oy) / self.resolution_m)) + off[:, 0].astype(np.intp)
        ix = int(math.floor((x - ox) / self.resolution_m)) + off[:, 1].astype(np.intp)
        keep = (iy >= 0) & (iy < shape[0]) & (ix >= 0) & (ix < shape[1])
        return iy[keep], ix[keep]

    @classmethod
    def from_robot(
        cls,
        robot: RobotConfig,
        scale: float,
        resolution_m: float,
        n_heading_bins: int = 32,
        coverage: str = "centre",
    ) -> FootprintModel:
        """Footprint of ``scale * (robot.length_m, robot.width_m)`` on a grid of ``resolution_m``.

        Parameters
        ----------
        robot : RobotConfig
            Robot size (``length_m`` along x of base_link, ``width_m`` along y).
        scale : float
            Footprint scale (> 0); the paper uses 0.5.
        resolution_m : float
            Grid cell size (> 0), metres.
        n_heading_bins : int
            Number of heading bins (>= 1; an even number makes costs direction-symmetric).
        coverage : {"centre", "conservative"}
            Rasterization rule (module docstring).

        Raises
        ------
        InputError
            Non-positive or non-finite scale/resolution, fewer than one bin, or an unknown
            coverage rule.
        """
        return cls.from_size(robot.length_m * float(scale), robot.width_m * float(scale),
                             resolution_m, n_heading_bins, coverage)

    @classmethod
    def from_size(
        cls, length_m: float, width_m: float, resolution_m: float, n_heading_bins: int = 32,
        coverage: str = "centre",
    ) -> FootprintModel:
        """Footprint of an explicit rectangle ``length_m x width_m`` (already scaled).

        Models are immutable and memoized per (size, resolution, bins, coverage).

        Raises
        ------
        InputError
            Non-positive or non-finite sizes, fewer than one bin, or an unknown coverage rule.
        """
        for name, v in (("length_m", length_m), ("width_m", width_m), ("resolution_m", resolution_m)):
            if not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v) or v <= 0:
                raise InputError(f"{name}: must be a positive finite number, got {v!r}")
        if isinstance(n_heading_bins, bool) or int(n_heading_bins) != n_heading_bins or n_heading_bins < 1:
            raise InputError(f"n_heading_bins: must be an integer >= 1, got {n_heading_bins!r}")
        if coverage not in COVERAGE_RULES:
            raise InputError(f"coverage: expected one of {list(COVERAGE_RULES)}, got {coverage!r}")
        return _build_model(cls, float(length_m), float(width_m), float(resolution_m), int(n_heading_bins),
                            str(coverage))


#: Footprint rasterization rules (:class:`FootprintModel`).
COVERAGE_RULES = ("centre", "conservative")
#: Conservative coverage: pose positions per cell axis and headings per bin that are unioned.
_PHASES_PER_AXIS = 5
_HEADINGS_PER_BIN = 3


@functools.lru_cache(maxsize=64)
def _build_model(cls: type, length_m: float, width_m: float, res: float, n: int,
                 coverage: str = "centre") -> FootprintModel:
    """Rasterize the rectangle per heading bin (memoized; the result is immutable)."""
    hl, hw = 0.5 * float(length_m), 0.5 * float(width_m)
    reach = int(math.ceil(math.hypot(hl, hw) / res)) + 2
    d = np.arange(-reach, reach + 1)
    diy, dix = np.meshgrid(d, d, indexing="ij")
    diy, dix = diy.ravel(), dix.ravel()
    dx, dy = dix * res, diy * res
    eps = 1e-9 * res
    per_bin: list[NDArray[np.int32]] = []
    for k in range(n):
        if n % 2 == 0 and k >= n // 2:
            per_bin.append(-per_bin[k - n // 2])
            continue
        if coverage == "conservative":
            # every pose position in its cell (offsets from the cell centre in [-res/2, res/2]) and
            # every heading of the bin [psi_k - pi/n, psi_k + pi/n]
            ph = (np.arange(_PHASES_PER_AXIS) / (_PHASES_PER_AXIS - 1) - 0.5) * res
            ths = _TWO_PI * k / n + (np.arange(_HEADINGS_PER_BIN) / (_HEADINGS_PER_BIN - 1) - 0.5) * (_TWO_PI / n)
        else:
            ph = np.zeros(1)
            ths = np.array([_TWO_PI * k / n])
        inside = (diy == 0) & (dix == 0)
        for th in ths:
            c, s = math.cos(th), math.sin(th)
            for ox in ph:
                for oy in ph:
                    along = (dx - ox) * c + (dy - oy) * s
                    lateral = -(dx - ox) * s + (dy - oy) * c
                    inside |= (np.abs(along) <= hl + eps) & (np.abs(lateral) <= hw + eps)
        per_bin.append(np.stack([diy[inside], dix[inside]], axis=1).astype(np.int32))
    max_cells = max(len(o) for o in per_bin)
    offsets = np.zeros((n, max_cells, 2), dtype=np.int32)
    n_cells = np.zeros(n, dtype=np.int32)
    for k, o in enumerate(per_bin):
        offsets[k, : len(o)] = o
        n_cells[k] = len(o)
    swept = np.unique(np.concatenate(per_bin, axis=0), axis=0).astype(np.int32)
    for a in (offsets, n_cells, swept):
        a.setflags(write=False)
    return cls(offsets=offsets, n_cells=n_cells, swept_offsets=swept,
               length_m=2 * hl, width_m=2 * hw, resolution_m=res, coverage=coverage)


@dataclass(frozen=True, eq=False)
class FootprintStats:
    """Footprint statistics of M poses (arrays of shape (M,)).

    Attributes
    ----------
    cvar : float64 — mean CVaR over the covered cells inside the map (NaN if none inside).
    count : float64 — mean count over the covered cells inside the map (NaN if none inside).
    lethal : bool — any covered cell (inside the map) is lethal.
    inside : bool — every covered cell lies inside the map.
    """

    cvar: NDArray[np.float64]
    count: NDArray[np.float64]
    lethal: NDArray[np.bool_]
    inside: NDArray[np.bool_]

    @property
    def valid(self) -> NDArray[np.bool_]:
        """``inside & ~lethal``: where the planner may put the robot."""
        return self.inside & ~self.lethal


#: Count given to every cell of a grid that has no ``count`` layer (treated as well observed).
OBSERVED_COUNT = 1.0e6


def grid_layers(grid: GridMap) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The layers the planner uses, validated: ``(cvar, count, occupancy)`` as C-contiguous float64.

    ``cvar`` is required. A missing ``occupancy`` means no geometric obstacles (zeros); a
    missing ``count`` means every cell counts as well observed (``OBSERVED_COUNT``), so the
    count cost vanishes and CVaR alone decides, as in the plain lethal rule.

    Raises
    ------
    InputError
        ``grid`` is not a GridMap, a required layer is missing, or a used layer holds NaN/inf.
    """
    if not isinstance(grid, GridMap):
        raise InputError(f"grid: expected a zestnav.mapping.GridMap, got {type(grid).__name__}")
    out = []
    for name in ("cvar", "count", "occupancy"):
        if name not in grid:
            if name == "occupancy":
                out.append(np.zeros(grid.shape))
                continue
            if name == "count":
                out.append(np.full(grid.shape, OBSERVED_COUNT))
                continue
            raise InputError(f"grid: the planner needs layer {name!r}; layers: {sorted(grid.layers)}")
        a = grid[name]
        if not np.isfinite(a).all():
            bad = int((~np.isfinite(a)).sum())
            raise InputError(f"grid layer {name!r}: contains {bad} non-finite value(s) (NaN or inf)")
        out.append(np.ascontiguousarray(a, dtype=np.float64))
    return out[0], out[1], out[2]


def lethal_mask(
    grid: GridMap,
    cvar_lethal: float,
    *,
    occupancy_lethal: float = 0.5,
    unknown_cvar_lethal: bool = False,
) -> NDArray[np.bool_]:
    """Lethal cells: ``occupancy >= occupancy_lethal`` or ``cvar < cvar_lethal``.

    Parameters
    ----------
    grid : GridMap
        Needs ``cvar`` and ``count``; ``occupancy`` optional (missing = 0).
    cvar_lethal : float
        CVaR threshold; cells below it are lethal.
    occupancy_lethal : float
        Occupancy probability at or above which a cell is a geometric obstacle (0.5).
    unknown_cvar_lethal : bool
        If False (default), a never-observed cell (``count <= 0``) is lethal only through its
        occupancy, never through its prior CVaR: unknown ground is valid but costly
        (DESIGN §5), whatever CVaR the prior implies.

    Returns
    -------
    (H, W) bool

    Raises
    ------
    InputError
        As :func:`grid_layers`, or a non-finite threshold.
    """
    cvar, count, occ = grid_layers(grid)
    return lethal_from_layers(cvar, count, occ, cvar_lethal, occupancy_lethal, unknown_cvar_lethal)


def lethal_from_layers(
    cvar: NDArray[np.float64],
    count: NDArray[np.float64],
    occupancy: NDArray[np.float64],
    cvar_lethal: float,
    occupancy_lethal: float = 0.5,
    unknown_cvar_lethal: bool = False,
) -> NDArray[np.bool_]:
    """:func:`lethal_mask` on already validated ``(H, W)`` layers (see there).

    Raises
    ------
    InputError
        Non-finite thresholds.
    """
    if not np.isfinite(cvar_lethal) or not np.isfinite(occupancy_lethal):
        raise InputError("cvar_lethal / occupancy_lethal: must be finite numbers")
    by_cvar = cvar < cvar_lethal
    if not unknown_cvar_lethal:
        by_cvar &= count > 0
    return (occupancy >= occupancy_lethal) | by_cvar


@numba.njit(cache=True, inline="always")
def heading_bin(psi: float, n_bins: int) -> int:
    """Index of the heading bin nearest to ``psi`` (any real angle), in ``[0, n_bins)``."""
    t = psi / _TWO_PI
    t -= math.floor(t)
    k = int(math.floor(t * n_bins + 0.5))
    if k >= n_bins:
        k -= n_bins
    return k


@numba.njit(cache=True)
def footprint_stats(cvar, count, lethal_u8, origin_x, origin_y, res, offsets, n_cells, x, y, psi):
    """Footprint statistics of one pose (numba kernel, callable from other njit code).

    Parameters
    ----------
    cvar, count : (H, W) float64
        Grid layers indexed ``[iy, ix]``.
    lethal_u8 : (H, W) uint8
        Nonzero where a cell is lethal (``lethal_mask(...).astype(np.uint8)``).
    origin_x, origin_y, res : float
        Grid geometry (outer corner of cell [0, 0], cell size).
    offsets : (n_bins, max_cells, 2) int32
    n_cells : (n_bins,) int32
        From :class:`FootprintModel`.
    x, y, psi : float
        Pose in the map frame.

    Returns
    -------
    cvar_mean, count_mean : float
        Means over the covered cells inside the map (NaN if none is inside).
    is_lethal : bool
        A covered cell inside the map is lethal.
    inside : bool
        All covered cells are inside the map (outside = invalid for the planner).
    """
    h, w = cvar.shape
    n_bins = offsets.shape[0]
    k = heading_bin(psi, n_bins)
    ix0 = int(math.floor((x - origin_x) / res))
    iy0 = int(math.floor((y - origin_y) / res))
    s_c = 0.0
    s_n = 0.0
    m = 0
    lethal = False
    inside = True
    for j in range(n_cells[k]):
        iy = iy0 + offsets[k, j, 0]
        ix = ix0 + offsets[k, j, 1]
        if iy < 0 or iy >= h or ix < 0 or ix >= w:
            inside = False
            continue
        s_c += cvar[iy, ix]
        s_n += count[iy, ix]
        m += 1
        if lethal_u8[iy, ix] != 0:
            lethal = True
    if m == 0:
        return np.nan, np.nan, lethal, False
    return s_c / m, s_n / m, lethal, inside


@numba.njit(cache=True)
def footprint_lethal_share(lethal_u8, origin_x, origin_y, res, offsets, n_cells, x, y, psi):
    """Share of a pose's footprint cells that are lethal or outside the map (numba kernel).

    Parameters are those of :func:`footprint_stats`. Returns a float in [0, 1] (0 for an empty
    footprint). MPPI's graded lethal cost (``MPPIConfig.lethal_overlap_gain``) uses it.
    """
    h, w = lethal_u8.shape
    k = heading_bin(psi, offsets.shape[0])
    ix0 = int(math.floor((x - origin_x) / res))
    iy0 = int(math.floor((y - origin_y) / res))
    m = n_cells[k]
    if m == 0:
        return 0.0
    bad = 0
    for j in range(m):
        iy = iy0 + offsets[k, j, 0]
        ix = ix0 + offsets[k, j, 1]
        if iy < 0 or iy >= h or ix < 0 or ix >= w or lethal_u8[iy, ix] != 0:
            bad += 1
    return bad / m


@numba.njit(cache=True)
def _footprints_batch(cvar, count, lethal_u8, origin_x, origin_y, res, offsets, n_cells, poses):
    m = poses.shape[0]
    c_out = np.empty(m)
    n_out = np.empty(m)
    l_out = np.empty(m, dtype=np.bool_)
    i_out = np.empty(m, dtype=np.bool_)
    for i in range(m):
        c, n, le, ins = footprint_stats(cvar, count, lethal_u8, origin_x, origin_y, res,
                                        offsets, n_cells, poses[i, 0], poses[i, 1], poses[i, 2])
        c_out[i] = c
        n_out[i] = n
        l_out[i] = le
        i_out[i] = ins
    return c_out, n_out, l_out, i_out


def evaluate_footprints(
    grid: GridMap,
    poses: ArrayLike,
    model: FootprintModel,
    cvar_lethal: float,
    *,
    occupancy_lethal: float = 0.5,
    unknown_cvar_lethal: bool = False,
) -> FootprintStats:
    """Footprint statistics of many poses at once.

    Parameters
    ----------
    grid : GridMap
        Layers ``cvar``, ``count`` (required), ``occupancy`` (optional).
    poses : (M, 3) array_like
        Map-frame ``(x, y, psi)``.
    model : FootprintModel
        Built for ``grid.resolution_m``.
    cvar_lethal, occupancy_lethal, unknown_cvar_lethal
        As :func:`lethal_mask`.

    Returns
    -------
    FootprintStats
        Arrays of length M.

    Raises
    ------
    InputError
        Bad poses (shape, NaN), a model built for another resolution, or bad grid layers.
    """
    p = as_float_array(poses, "poses", shape=(None, 3))
    if not isinstance(model, FootprintModel):
        raise InputError(f"model: expected a FootprintModel, got {type(model).__name__}")
    if not np.isclose(model.resolution_m, grid.resolution_m, rtol=1e-9, atol=0.0):
        raise InputError(
            f"model: built for resolution {model.resolution_m:g} m, grid has {grid.resolution_m:g} m")
    cvar, count, _ = grid_layers(grid)
    lethal = lethal_mask(grid, cvar_lethal, occupancy_lethal=occupancy_lethal,
                         unknown_cvar_lethal=unknown_cvar_lethal).astype(np.uint8)
    c, n, le, ins = _footprints_batch(cvar, count, lethal, float(grid.origin_xy[0]),
                                      float(grid.origin_xy[1]), float(grid.resolution_m),
                                      model.offsets, model.n_cells, np.ascontiguousarray(p))
    return FootprintStats(cvar=c, count=n, lethal=le, inside=ins)


@numba.njit(cache=True)
def cost_density(cvar_fp, count_fp, w1, w2, kappa_b):
    """Planner cost density per metre (DESIGN §5; paper c = c_CVaR + c_kappa).

    ``c = exp(-w1 * CVaR_fp) + w2 * exp(kappa_b - count_fp)``. Works on floats or numpy
    arrays (broadcasting) from Python and from other njit code.

    Parameters
    ----------
    cvar_fp, count_fp : float or ndarray
        Footprint CVaR and count.
    w1, w2, kappa_b : float
        Paper weights ``w1``, ``w2`` and bias ``kappa_b``.

    Returns
    -------
    float or ndarray
        Cost density (> 0).
    """
    return np.exp(-w1 * cvar_fp) + w2 * np.exp(kappa_b - count_fp)
