"""Normal-Inverse-Gamma (NIG) posterior of a voxel's traversability (DESIGN §3).

The traversability observations ``x`` of one voxel are modelled as i.i.d. draws from
``N(m, sigma^2)`` with a conjugate NIG prior on ``(m, sigma^2)``::

    sigma^2 ~ InvGamma(a, b),    m | sigma^2 ~ N(gamma, sigma^2 / kappa)

Symbols follow the paper (§"Learning a Traversability Distribution"): location ``gamma``,
pseudo-count ``kappa``, shape ``a`` and rate ``b``.

Everything here is a pure, vectorized array-in/array-out function that broadcasts like numpy
and never mutates its inputs. :func:`nig_update_scalar` is the same update as a numba
``njit`` function for use inside other jitted kernels (e.g. the voxel map's insertion loop).

Weighted observations
---------------------
An observation may carry a weight ``w > 0`` (``w = 1`` is one ordinary sample). A weight acts
like a (possibly fractional) repetition count: ``update(..., x, w=2)`` equals two updates with
``x`` up to the sample-variance term, which is zero for identical samples, so the two agree
exactly. The batch :func:`posterior` uses the weighted sufficient statistics
``W = sum w_i``, ``xbar = sum w_i x_i / W`` and ``S = sum w_i (x_i - xbar)^2`` in place of
``n``, the sample mean and the sum of squares; with all weights 1 these are exactly the
paper's formulas. Sequential and batch forms agree (tested) because both are the exact
conjugate posterior of the weighted Gaussian likelihood ``prod N(x_i; m, sigma^2 / w_i)``
(with ``a`` advanced by ``W / 2``).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.mapping.config import MapConfig

__all__ = [
    "NIGParams",
    "DEFAULT_GAMMA0",
    "DEFAULT_KAPPA0",
    "DEFAULT_A0",
    "DEFAULT_B0",
    "prior",
    "update",
    "posterior",
    "count",
    "uncertainty",
    "nig_update_scalar",
]

# Fallback prior values, used only for fields a ``config`` object lacks. They equal the
# defaults of :class:`~zestnav.mapping.config.MapConfig` (which documents the choice).
#: Prior location: the neutral middle of [0, 1].
DEFAULT_GAMMA0 = 0.5
#: Prior pseudo-count: the prior mean weighs like half an observation.
DEFAULT_KAPPA0 = 0.5
#: Prior shape: ``nu0 = 2 a0 = 2`` > 1, so CVaR exists everywhere (DESIGN §4).
DEFAULT_A0 = 1.0
#: Prior rate: prior noise scale ``sqrt(b0 / a0) = 0.1``.
DEFAULT_B0 = 0.01


class NIGParams(NamedTuple):
    """NIG parameters; each field is a float or an array (all broadcastable together).

    Attributes
    ----------
    gamma : float or ndarray
        Location (posterior mean of ``m``).
    kappa : float or ndarray
        Pseudo-count of the mean, ``> 0``.
    a : float or ndarray
        Inverse-gamma shape, ``> 0`` (``> 0.5`` for CVaR to exist).
    b : float or ndarray
        Inverse-gamma rate, ``>= 0``.
    """

    gamma: float | NDArray[np.float64]
    kappa: float | NDArray[np.float64]
    a: float | NDArray[np.float64]
    b: float | NDArray[np.float64]


def _arr(x: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected a numeric array ({exc})") from None
    return arr


def _check_params(gamma, kappa, a, b) -> tuple[NDArray[np.float64], ...]:
    """Convert and validate NIG parameters (finite, kappa > 0, a > 0, b >= 0)."""
    g = _arr(gamma, "gamma")
    k = _arr(kappa, "kappa")
    aa = _arr(a, "a")
    bb = _arr(b, "b")
    if not np.isfinite(g).all():
        raise InputError("gamma: contains NaN or inf")
    if not (np.isfinite(k).all() and (k > 0).all()):
        raise InputError("kappa: must be finite and > 0")
    if not (np.isfinite(aa).all() and (aa > 0).all()):
        raise InputError("a: must be finite and > 0")
    if not (np.isfinite(bb).all() and (bb >= 0).all()):
        raise InputError("b: must be finite and >= 0")
    return g, k, aa, bb


def _out(x: NDArray[np.float64]) -> float | NDArray[np.float64]:
    """0-d arrays become numpy float scalars; arrays stay arrays."""
    return x[()] if x.ndim == 0 else x


def prior(
    config: object | None = None,
    *,
    gamma0: float | None = None,
    kappa0: float | None = None,
    a0: float | None = None,
    b0: float | None = None,
) -> NIGParams:
    """The NIG prior ``(gamma0, kappa0, a0, b0)`` of an unobserved voxel.

    Values come from, in order of precedence: the explicit keyword arguments, the attributes
    ``gamma0, kappa0, a0, b0`` of ``config`` (a :class:`~zestnav.mapping.config.MapConfig`;
    any object with those attributes works, missing ones fall back to the module constants
    :data:`DEFAULT_GAMMA0` = 0.5, :data:`DEFAULT_KAPPA0` = 0.5, :data:`DEFAULT_A0` = 1,
    :data:`DEFAULT_B0` = 0.01).

    Parameters
    ----------
    config : MapConfig or None
        Map configuration holding the prior fields; ``None`` means ``MapConfig()`` (the
        shipped defaults).
    gamma0, kappa0, a0, b0 : float, optional
        Explicit overrides.

    Returns
    -------
    NIGParams
        Python floats.

    Raises
    ------
    InputError
        If ``gamma0`` is not finite, ``kappa0 <= 0``, ``a0 <= 0.5`` (the prior must keep
        ``nu = 2 a > 1`` so CVaR exists, DESIGN §4) or ``b0 < 0``.
    """
    defaults = {"gamma0": DEFAULT_GAMMA0, "kappa0": DEFAULT_KAPPA0, "a0": DEFAULT_A0, "b0": DEFAULT_B0}
    given = {"gamma0": gamma0, "kappa0": kappa0, "a0": a0, "b0": b0}
    if config is None:
        config = MapConfig()
    vals = {}
    for key, default in defaults.items():
        v = given[key]
        if v is None:
            v = getattr(config, key, None)
        v = default if v is None else v
        try:
            vals[key] = float(v)
        except (TypeError, ValueError):
            raise InputError(f"{key}: expected a number, got {v!r}") from None
    if not np.isfinite(vals["gamma0"]):
        raise InputError(f"gamma0: must be finite, got {vals['gamma0']}")
    if not (np.isfinite(vals["kappa0"]) and vals["kappa0"] > 0):
        raise InputError(f"kappa0: must be finite and > 0, got {vals['kappa0']}")
    if not (np.isfinite(vals["a0"]) and vals["a0"] > 0.5):
        raise InputError(f"a0: must be finite and > 0.5 (nu0 = 2 a0 > 1 for CVaR), got {vals['a0']}")
    if not (np.isfinite(vals["b0"]) and vals["b0"] >= 0):
        raise InputError(f"b0: must be finite and >= 0, got {vals['b0']}")
    return NIGParams(vals["gamma0"], vals["kappa0"], vals["a0"], vals["b0"])


def update(
    gamma: ArrayLike,
    kappa: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    x: ArrayLike,
    w: ArrayLike = 1.0,
) -> NIGParams:
    """Exact sequential NIG update with one (weighted) observation per element (DESIGN §3).

    ::

        kappa' = kappa + w
        gamma' = (kappa gamma + w x) / (kappa + w)
        a'     = a + w / 2
        b'     = b + kappa w (x - gamma)^2 / (2 (kappa + w))

    Repeated application equals the paper's batch formulas (:func:`posterior`).

    Parameters
    ----------
    gamma, kappa, a, b : array_like
        Current parameters, broadcastable together and with ``x`` and ``w``.
    x : array_like
        Observation(s), finite (traversability values normally lie in [0, 1]; this function
        does not enforce it).
    w : array_like, default 1.0
        Observation weight(s), finite and ``> 0``.

    Returns
    -------
    NIGParams
        New arrays of the broadcast shape (numpy scalars for scalar inputs). Inputs are not
        mutated.

    Raises
    ------
    InputError
        Non-finite ``gamma``/``x``/``w``, ``kappa <= 0``, ``a <= 0``, ``b < 0``, ``w <= 0``,
        or shapes that do not broadcast.
    """
    g, k, aa, bb = _check_params(gamma, kappa, a, b)
    xx = _arr(x, "x")
    ww = _arr(w, "w")
    if not np.isfinite(xx).all():
        raise InputError("x: contains NaN or inf (drop missing observations before updating)")
    if not (np.isfinite(ww).all() and (ww > 0).all()):
        raise InputError("w: weights must be finite and > 0")
    try:
        np.broadcast_shapes(g.shape, k.shape, aa.shape, bb.shape, xx.shape, ww.shape)
    except ValueError as exc:
        raise InputError(f"gamma, kappa, a, b, x, w: shapes do not broadcast ({exc})") from None
    k_new = k + ww
    d = xx - g
    g_new = g + ww * d / k_new  # = (kappa gamma + w x) / (kappa + w), cancellation-free
    a_new = aa + 0.5 * ww
    b_new = bb + k * ww * d * d / (2.0 * k_new)
    shape = np.broadcast_shapes(g.shape, k.shape, aa.shape, bb.shape, xx.shape, ww.shape)
    return NIGParams(
        _out(np.broadcast_to(g_new, shape).copy()),
        _out(np.broadcast_to(k_new, shape).copy()),
        _out(np.broadcast_to(a_new, shape).copy()),
        _out(np.broadcast_to(b_new, shape).copy()),
    )


def posterior(
    x: ArrayLike,
    w: ArrayLike | None = None,
    prior: NIGParams | None = None,
) -> NIGParams:
    """Batch NIG posterior of samples along the last axis (paper, §"Learning a Traversability
    Distribution")::

        kappa_n = kappa0 + n
        gamma_n = (kappa0 gamma0 + n xbar) / kappa_n
        a_n     = a0 + n / 2
        b_n     = b0 + 1/2 sum_i (x_i - xbar)^2 + kappa0 n (xbar - gamma0)^2 / (2 (kappa0 + n))

    With weights, ``n`` becomes ``W = sum w_i``, ``xbar`` the weighted mean and the sum of
    squares ``sum w_i (x_i - xbar)^2`` (see the module docstring). The result equals
    applying :func:`update` once per sample, in any order.

    Parameters
    ----------
    x : array_like, shape (..., n)
        Samples; a 1-D array is one sample set. ``n`` may be 0 (the prior is returned).
    w : array_like, optional
        Weights broadcastable to ``x``, finite and ``>= 0``; a zero weight removes the sample
        (a way to batch sample sets of different sizes). Default: all ones.
    prior : NIGParams, optional
        Prior parameters (floats or arrays broadcastable to ``x.shape[:-1]``). Default:
        :func:`zestnav.mapping.nig.prior` with its defaults.

    Returns
    -------
    NIGParams
        Arrays of shape ``x.shape[:-1]`` broadcast with the prior (numpy scalars for 1-D ``x``
        and a scalar prior).

    Raises
    ------
    InputError
        0-d ``x``, non-finite ``x`` or ``w``, negative weights, invalid prior parameters, or
        shapes that do not broadcast.
    """
    p = _default_prior() if prior is None else prior
    if len(p) != 4:
        raise InputError("prior: expected NIGParams (gamma, kappa, a, b)")
    g0, k0, a0, b0 = _check_params(*p)
    xx = _arr(x, "x")
    if xx.ndim == 0:
        raise InputError("x: expected samples along the last axis, got a scalar")
    if not np.isfinite(xx).all():
        raise InputError("x: contains NaN or inf")
    if w is None:
        ww = np.ones_like(xx)
    else:
        ww = _arr(w, "w")
        if not (np.isfinite(ww).all() and (ww >= 0).all()):
            raise InputError("w: weights must be finite and >= 0")
        try:
            ww = np.broadcast_to(ww, xx.shape)
        except ValueError:
            raise InputError(f"w: shape {ww.shape} does not broadcast to x's shape {xx.shape}") from None
    W = ww.sum(axis=-1)
    safe_W = np.where(W > 0, W, 1.0)
    xbar = (ww * xx).sum(axis=-1) / safe_W
    S = (ww * (xx - xbar[..., None]) ** 2).sum(axis=-1)
    try:
        shape = np.broadcast_shapes(W.shape, g0.shape, k0.shape, a0.shape, b0.shape)
    except ValueError as exc:
        raise InputError(f"prior: shapes do not broadcast with x.shape[:-1] ({exc})") from None
    k_n = k0 + W
    g_n = (k0 * g0 + W * xbar) / k_n
    a_n = a0 + 0.5 * W
    b_n = b0 + 0.5 * S + k0 * W * (xbar - g0) ** 2 / (2.0 * k_n)
    return NIGParams(
        _out(np.broadcast_to(g_n, shape).copy()),
        _out(np.broadcast_to(k_n, shape).copy()),
        _out(np.broadcast_to(a_n, shape).copy()),
        _out(np.broadcast_to(b_n, shape).copy()),
    )


def _default_prior() -> NIGParams:
    return prior(None)


def count(kappa: ArrayLike, kappa0: ArrayLike) -> float | NDArray[np.float64]:
    """Number of (weighted) observations behind a posterior, ``kappa - kappa0`` (DESIGN §3).

    This is the paper's ``kappa`` in the planner costs and ``n`` in the controller. Tiny
    negative round-off is clipped to 0.

    Parameters
    ----------
    kappa : array_like
        Posterior pseudo-counts.
    kappa0 : array_like
        Prior pseudo-count(s), broadcastable to ``kappa``.

    Returns
    -------
    float or ndarray
        ``max(kappa - kappa0, 0)``.

    Raises
    ------
    InputError
        Non-finite inputs, or ``kappa < kappa0`` by more than round-off (the posterior cannot
        have fewer observations than the prior).
    """
    k = _arr(kappa, "kappa")
    k0 = _arr(kappa0, "kappa0")
    if not (np.isfinite(k).all() and np.isfinite(k0).all()):
        raise InputError("kappa, kappa0: contain NaN or inf")
    n = k - k0
    tol = 1e-9 * np.maximum(1.0, np.abs(k0))
    if (n < -tol).any():
        raise InputError("kappa: smaller than kappa0 (not a posterior of this prior)")
    return _out(np.maximum(n, 0.0))


def uncertainty(
    gamma: ArrayLike, kappa: ArrayLike, a: ArrayLike, b: ArrayLike
) -> tuple[float | NDArray[np.float64], float | NDArray[np.float64]]:
    """Aleatoric and epistemic variance of the NIG posterior.

    ``aleatoric = E[sigma^2] = b / (a - 1)`` (noise of the observations) and
    ``epistemic = Var[m] = b / ((a - 1) kappa)`` (uncertainty of the mean); both are ``inf``
    where ``a <= 1`` (the moments do not exist).

    Parameters
    ----------
    gamma, kappa, a, b : array_like
        NIG parameters (``gamma`` is only validated and sets the broadcast shape).

    Returns
    -------
    (aleatoric, epistemic) : tuple of float or ndarray

    Raises
    ------
    InputError
        Invalid parameters (see :func:`update`) or shapes that do not broadcast.
    """
    g, k, aa, bb = _check_params(gamma, kappa, a, b)
    try:
        shape = np.broadcast_shapes(g.shape, k.shape, aa.shape, bb.shape)
    except ValueError as exc:
        raise InputError(f"gamma, kappa, a, b: shapes do not broadcast ({exc})") from None
    with np.errstate(divide="ignore", invalid="ignore"):
        ale = np.where(aa > 1.0, bb / np.where(aa > 1.0, aa - 1.0, 1.0), np.inf)
        epi = ale / k
    return _out(np.broadcast_to(ale, shape).copy()), _out(np.broadcast_to(epi, shape).copy())


@numba.njit(cache=True, nogil=True)
def nig_update_scalar(
    gamma: float, kappa: float, a: float, b: float, x: float, w: float
) -> tuple[float, float, float, float]:
    """Scalar NIG update (DESIGN §3) for use inside numba kernels; no validation.

    Same formulas as :func:`update`. Callers must guarantee finite ``x``, ``w > 0`` and
    valid parameters.

    Returns
    -------
    (gamma', kappa', a', b') : tuple of float
    """
    k_new = kappa + w
    d = x - gamma
    return gamma + w * d / k_new, k_new, a + 0.5 * w, b + kappa * w * d * d / (2.0 * k_new)
