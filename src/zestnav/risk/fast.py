"""Fast Student-t VaR/CVaR: a spline table over ``u = 1/nu`` and a fused numba kernel (DESIGN §4).

CVaR depends on the degrees of freedom ``nu = 2a`` only through the factor

    g(nu) = (nu + q^2) / (nu - 1) * f_nu(q) / alpha,     q = t_nu^{-1}(c),  alpha = 1 - c,

and VaR only through ``q(nu)``. Both are tabulated over the variable ``u = 1/nu`` in
``[0, 1]``:

* ``u = 0`` is the normal limit (``q = Phi^{-1}(c)``, ``g = phi(q)/alpha``), so large ``nu`` is
  covered by the same table: there is no switch to the normal distribution and no error
  jump at a switch point (the paper switches at ``nu >= 40``, which costs about 3 % of ``g``).
* ``u = 1`` is ``nu = 1`` (Cauchy), where ``g`` has a pole. The table holds the smooth
  function ``h(u) = (1 - u) g = (1 + q^2/nu) f_nu(q) / alpha`` instead (finite at both ends:
  ``phi(z)/alpha`` at ``u = 0`` and ``1/(pi alpha)`` at ``u = 1``); the kernel returns
  ``g = h(u) / (1 - u)``. The spline error of ``h`` vanishes at the knot ``u = 1``, so the
  error of ``g`` stays bounded as ``nu -> 1+``.

The tables are not-a-knot cubic splines (:class:`scipy.interpolate.CubicSpline`)
on a uniform grid of ``u``, so lookup is a multiply and a truncation. They are built lazily the
first time a confidence level is used and cached (:func:`table`); after building, the spline is
checked against scipy at the interval midpoints and quarter points, and the grid is refined
until the error of ``g`` and ``q`` is below :data:`TABLE_TOL` (``1e-6``, against the required
``1e-4``). With 1024 intervals (the start) the measured error of ``g`` is ~1e-9 at c = 0.9.

The evaluation kernel (:func:`risk_kernel`) validates, converts ``a`` to ``u``, evaluates the
spline and the scale and writes the result in a single sweep over the data, without numpy
temporaries (blocks of 256 cells, each in two cache-resident passes so the arithmetic
vectorizes).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError

__all__ = [
    "TABLE_TOL",
    "FastTable",
    "table",
    "risk_kernel",
    "fast_cvar_scalar",
    "fast_var_scalar",
    "KIND_CVAR",
    "KIND_VAR",
]

#: Largest accepted table error in ``g`` (CVaR factor) and ``q`` (VaR quantile).
TABLE_TOL = 1e-6
_N_START = 1024
_N_MAX = 1 << 15

KIND_CVAR = 0
KIND_VAR = 1


@dataclass(frozen=True)
class FastTable:
    """Spline tables for one confidence level.

    Attributes
    ----------
    confidence : float
        c in (0, 1).
    n_intervals : int
        Number N of uniform intervals over ``u = 1/nu`` in [0, 1].
    coef_h : ndarray, shape (4 N,)
        Flat per-interval cubics: on interval j, ``h(u) = ((c0 t + c1) t + c2) t + c3`` with
        ``(c0, c1, c2, c3) = coef_h[4j : 4j + 4]`` and ``t = N u - j`` in [0, 1];
        ``h = (1 - u) g``.
    coef_q : ndarray, shape (4 N,)
        Same for the quantile ``q(u) = t_{1/u}^{-1}(c)``.
    max_err_g, max_err_q : float
        Measured maximum spline error of ``g`` and ``q`` at the check points.
    """

    confidence: float
    n_intervals: int
    coef_h: NDArray[np.float64]
    coef_q: NDArray[np.float64]
    max_err_g: float
    max_err_q: float


def exact_h_q(u: NDArray[np.float64], confidence: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``h(u) = (1 + q^2 u) f_nu(q) / alpha`` and ``q(u)`` with scipy (``nu = 1/u``).

    ``u = 0`` gives the normal limit.
    """
    from scipy import stats  # lazy: importing scipy.stats costs ~0.5 s

    u = np.asarray(u, dtype=np.float64)
    alpha = 1.0 - confidence
    q = np.empty_like(u)
    h = np.empty_like(u)
    zero = u <= 0.0
    if zero.any():
        z = stats.norm.ppf(confidence)
        q[zero] = z
        h[zero] = stats.norm.pdf(z) / alpha
    pos = ~zero
    if pos.any():
        nu = 1.0 / u[pos]
        qq = stats.t.ppf(confidence, nu)
        q[pos] = qq
        h[pos] = (1.0 + qq * qq / nu) * stats.t.pdf(qq, nu) / alpha
    return h, q


def _local_coefficients(spline, n: int) -> NDArray[np.float64]:
    """Rescale scipy's ``c[m, j] (x - x_j)^(3-m)`` to ``t = (x - x_j) / step`` in [0, 1)."""
    step = 1.0 / n
    c = spline.c  # (4, n)
    scale = np.array([step**3, step**2, step, 1.0])[:, None]
    return np.ascontiguousarray((c * scale).T).reshape(-1)


def _eval_local(coef: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    coef = coef.reshape(-1, 4)
    n = coef.shape[0]
    x = u * n
    j = np.minimum(x.astype(np.int64), n - 1)
    t = x - j
    c = coef[j]
    return ((c[:, 0] * t + c[:, 1]) * t + c[:, 2]) * t + c[:, 3]


def _build(confidence: float, n: int) -> FastTable:
    from scipy.interpolate import CubicSpline

    u_knots = np.linspace(0.0, 1.0, n + 1)
    h, q = exact_h_q(u_knots, confidence)
    coef_h = _local_coefficients(CubicSpline(u_knots, h), n)
    coef_q = _local_coefficients(CubicSpline(u_knots, q), n)
    # check at the quarter points of every interval (the spline is exact at the knots)
    u_chk = (np.arange(n)[:, None] + np.array([0.25, 0.5, 0.75])[None, :]).ravel() / n
    h_ex, q_ex = exact_h_q(u_chk, confidence)
    err_g = float(np.max(np.abs(_eval_local(coef_h, u_chk) - h_ex) / (1.0 - u_chk)))
    err_q = float(np.max(np.abs(_eval_local(coef_q, u_chk) - q_ex)))
    coef_h.setflags(write=False)
    coef_q.setflags(write=False)
    return FastTable(float(confidence), n, coef_h, coef_q, err_g, err_q)


@functools.lru_cache(maxsize=64)
def table(confidence: float) -> FastTable:
    """The (cached) fast table for a confidence level, built on first use.

    Parameters
    ----------
    confidence : float
        c in (0, 1).

    Returns
    -------
    FastTable

    Raises
    ------
    InputError
        ``confidence`` not in (0, 1), or so extreme that no table up to 32768 intervals
        reaches :data:`TABLE_TOL` (use ``method="exact"`` then).
    """
    c = float(confidence)
    if not (0.0 < c < 1.0):
        raise InputError(f"confidence: must lie in (0, 1), got {confidence!r}")
    n = _N_START
    while True:
        tab = _build(c, n)
        ok = np.isfinite(tab.max_err_g) and np.isfinite(tab.max_err_q)
        if ok and tab.max_err_g <= TABLE_TOL and tab.max_err_q <= TABLE_TOL * max(1.0, abs(tab.coef_q[-1])):
            return tab
        if n >= _N_MAX:
            raise InputError(
                f"confidence: {c!r} is too extreme for the fast table (spline error "
                f"g {tab.max_err_g:.2e}, q {tab.max_err_q:.2e} > {TABLE_TOL:g}); use method='exact'"
            )
        n *= 2


_JIT = dict(cache=True, nogil=True, boundscheck=False, error_model="numpy")
# error_model="numpy": no ZeroDivisionError branches, so LLVM can vectorize the arithmetic.


@numba.njit(**_JIT)
def _spline(coef, u):
    """Evaluate a flat (4N,) local-coefficient table at ``u`` in [0, 1] (clamped, NaN -> end)."""
    nk = coef.size // 4
    x = u * nk
    x = x if x < nk else float(nk)  # also maps NaN to the end: never out of bounds
    x = x if x > 0.0 else 0.0
    j = min(int(x), nk - 1)
    t = x - j
    jj = 4 * j
    return ((coef[jj] * t + coef[jj + 1]) * t + coef[jj + 2]) * t + coef[jj + 3]


@numba.njit(**_JIT)
def fast_cvar_scalar(gamma, kappa, a, b, coef_h, predictive):
    """CVaR of one cell from a table's flat ``coef_h`` (for use inside numba kernels).

    No validation: callers guarantee finite ``gamma``, ``kappa > 0``, ``a > 0.5``, ``b >= 0``.
    ``predictive`` selects ``s = sqrt(b (kappa + 1) / (a kappa))``, else ``sqrt(b / (a kappa))``.
    """
    u = 0.5 / a
    kp = kappa + 1.0 if predictive else 1.0
    s = math.sqrt(b * kp / (a * kappa))
    return gamma - s * _spline(coef_h, u) / (1.0 - u)


@numba.njit(**_JIT)
def fast_var_scalar(gamma, kappa, a, b, coef_q, predictive):
    """VaR of one cell from a table's flat ``coef_q`` (for use inside numba kernels); no validation."""
    u = 0.5 / a
    kp = kappa + 1.0 if predictive else 1.0
    s = math.sqrt(b * kp / (a * kappa))
    return gamma - s * _spline(coef_q, u)


_BLOCK = 256


@numba.njit(**_JIT)
def risk_kernel(gamma, kappa, a, b, coef, kind, predictive, out):
    """Fused validation + table lookup + scale for ``out.size`` cells (DESIGN §4).

    Processes blocks of 256 cells in two passes: a branch-free, SIMD-vectorizable pass
    (validation count, one division, one square root, table coordinate) into small block
    buffers, then the table gather and Horner evaluation. With ``d = a - 1/2`` and
    ``r = 1 / (a kappa d^2)``::

        u = 1/nu = 0.5 / a          = 0.5 kappa d^2 r
        s^2                          = b kp d^2 r          (kp = kappa + 1 predictive, else 1)
        (s / (1 - u))^2 = (s a / d)^2 = b kp a^2 r          (CVaR = gamma - s h(u) / (1 - u))

    Parameters
    ----------
    gamma, kappa, a, b : 1-D float64 arrays of length ``out.size`` (0-stride views broadcast
        scalars).
    coef : (4N,) float64 flat spline table (``coef_h`` for CVaR, ``coef_q`` for VaR).
    kind : int
        :data:`KIND_CVAR` or :data:`KIND_VAR`.
    predictive : bool
        Scale choice (see :func:`fast_cvar_scalar`).
    out : 1-D float64 array, written in place.

    Returns
    -------
    int
        Number of invalid cells (non-finite values, ``kappa <= 0``, ``a <= 0.5``, ``b < 0``).
        When it is not 0, ``out`` holds garbage there and must be discarded; the table index
        is clamped, so invalid input never reads out of bounds.
    """
    nk = coef.size // 4
    top = float(nk)
    half_nk = 0.5 * nk
    inf = np.inf
    n = out.size
    bad = 0
    xs = np.empty(_BLOCK)
    ss = np.empty(_BLOCK)
    for start in range(0, n, _BLOCK):
        m = min(_BLOCK, n - start)
        for li in range(m):
            i = start + li
            g = gamma[i]
            k = kappa[i]
            aa = a[i]
            bb = b[i]
            ok = (
                (aa > 0.5) & (aa < inf) & (k > 0.0) & (k < inf) & (bb >= 0.0) & (bb < inf)
                & (g - g == 0.0)
            )
            bad += 1 - np.intp(ok)
            d = aa - 0.5
            r = 1.0 / (aa * k * d * d)
            x = half_nk * k * d * d * r
            x = x if x < top else top
            xs[li] = x if x > 0.0 else 0.0
            kp = k + 1.0 if predictive else 1.0
            if kind == 0:
                ss[li] = math.sqrt(bb * kp * aa * aa * r)
            else:
                ss[li] = math.sqrt(bb * kp * d * d * r)
        for li in range(m):
            x = xs[li]
            j = min(int(x), nk - 1)
            t = x - j
            jj = 4 * j
            out[start + li] = gamma[start + li] - ss[li] * (
                ((coef[jj] * t + coef[jj + 1]) * t + coef[jj + 2]) * t + coef[jj + 3]
            )
    return bad
