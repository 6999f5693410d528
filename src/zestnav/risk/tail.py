"""Lower-tail VaR and CVaR of the NIG posterior's Student-t (paper §"Risk Assessment", DESIGN §4).

The traversability ``m`` of a cell is Student-t with ``nu = 2a`` degrees of freedom, location
``gamma`` and scale

* ``scale="predictive"`` (the paper): ``s = sqrt(b (kappa + 1) / (a kappa))`` — the posterior
  predictive of a new observation (aleatoric + epistemic);
* ``scale="marginal"``: ``s = sqrt(b / (a kappa))`` — the marginal posterior of the mean ``m``.

Low traversability is the danger, so the risk is in the lower tail. With confidence ``c``,
tail ``alpha = 1 - c`` and ``q = t_nu^{-1}(c) > 0`` (for c > 0.5)::

    VaR_c  = gamma - s q
    CVaR_c = E[m | m < VaR_c] = gamma - s (nu + q^2) / (nu - 1) f_nu(q) / alpha     (nu > 1)

``f_nu`` is the standard t density. This is the paper's formula with its ``1 - F(t)`` written
as ``alpha`` and the sign of the lower tail (the paper's ``VaR = gamma + s t`` is the upper
tail and a typo, DESIGN §4).

Both functions share one domain: ``a > 0.5`` (``nu > 1``, where CVaR exists; the map's prior
guarantees it), ``kappa > 0``, ``b >= 0``, everything finite.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.risk import fast as _fast

__all__ = ["cvar", "var", "cvar_from_config", "var_from_config", "scale"]

Method = Literal["exact", "fast"]
Scale = Literal["predictive", "marginal"]


def _check_confidence(confidence: float) -> float:
    try:
        c = float(confidence)
    except (TypeError, ValueError):
        raise InputError(f"confidence: expected a number in (0, 1), got {confidence!r}") from None
    if not (0.0 < c < 1.0):
        raise InputError(f"confidence: must lie in (0, 1), got {confidence!r}")
    return c


def _check_choice(value: str, name: str, options: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in options:
        raise InputError(f"{name}: must be one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def _as_f64(x: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(x)
    except Exception as exc:
        raise InputError(f"{name}: cannot be converted to an array ({exc})") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
        raise InputError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.complexfloating):
        raise InputError(f"{name}: complex values are not accepted")
    return arr.astype(np.float64, copy=False)


def _validate(g, k, a, b) -> None:
    """Raise an InputError naming the first invalid parameter (numpy path)."""

    def bad(name: str, mask: NDArray[np.bool_], arr: NDArray[np.float64], rule: str) -> None:
        if mask.any():
            first = float(arr[mask].ravel()[0])
            raise InputError(
                f"{name}: {int(mask.sum())} of {arr.size} value(s) invalid, {rule} "
                f"(first bad value {first!r})"
            )

    bad("gamma", ~np.isfinite(g), g, "must be finite")
    bad("kappa", ~(np.isfinite(k) & (k > 0)), k, "must be finite and > 0")
    bad("a", ~(np.isfinite(a) & (a > 0.5)), a,
        "must be finite and > 0.5 (nu = 2a > 1, where CVaR exists)")
    bad("b", ~(np.isfinite(b) & (b >= 0)), b, "must be finite and >= 0")


def _prepare(gamma, kappa, a, b):
    g = _as_f64(gamma, "gamma")
    k = _as_f64(kappa, "kappa")
    aa = _as_f64(a, "a")
    bb = _as_f64(b, "b")
    try:
        shape = np.broadcast_shapes(g.shape, k.shape, aa.shape, bb.shape)
    except ValueError as exc:
        raise InputError(f"gamma, kappa, a, b: shapes do not broadcast ({exc})") from None
    return g, k, aa, bb, shape


def scale(kappa: ArrayLike, a: ArrayLike, b: ArrayLike, scale: Scale = "predictive") -> NDArray[np.float64]:
    """Student-t scale ``s`` of the NIG posterior (see the module docstring).

    Parameters
    ----------
    kappa, a, b : array_like
        NIG parameters, broadcastable.
    scale : {"predictive", "marginal"}

    Returns
    -------
    ndarray
        ``s``, broadcast shape.

    Raises
    ------
    InputError
        Invalid parameters or scale name.
    """
    _check_choice(scale, "scale", ("predictive", "marginal"))
    g, k, aa, bb, shape = _prepare(0.0, kappa, a, b)
    _validate(g, k, aa, bb)
    if scale == "predictive":
        return np.broadcast_to(np.sqrt(bb * (k + 1.0) / (aa * k)), shape).copy()
    return np.broadcast_to(np.sqrt(bb / (aa * k)), shape).copy()


def _exact(g, k, aa, bb, shape, c: float, kind: int, scale_name: str) -> NDArray[np.float64]:
    from scipy import stats  # lazy: importing scipy.stats costs ~0.5 s

    _validate(g, k, aa, bb)
    g, k, aa, bb = np.broadcast_arrays(g, k, aa, bb)
    nu = 2.0 * aa
    if scale_name == "predictive":
        s = np.sqrt(bb * (k + 1.0) / (aa * k))
    else:
        s = np.sqrt(bb / (aa * k))
    q = stats.t.ppf(c, nu)
    if kind == _fast.KIND_VAR:
        out = g - s * q
    else:
        alpha = 1.0 - c
        out = g - s * (nu + q * q) / (nu - 1.0) * stats.t.pdf(q, nu) / alpha
    return np.array(out, dtype=np.float64).reshape(shape)


def _flat(x: NDArray[np.float64], shape: tuple[int, ...], n: int) -> NDArray[np.float64]:
    """1-D length-``n`` array for the kernel: a view when possible; scalars become 0-stride views."""
    if x.shape == shape:
        return x.reshape(-1)  # view when C-contiguous, else one copy
    if x.size == 1:
        return np.broadcast_to(x.reshape(1), (n,))
    return np.ascontiguousarray(np.broadcast_to(x, shape)).reshape(-1)


def _fast_eval(g, k, aa, bb, shape, c: float, kind: int, scale_name: str) -> NDArray[np.float64]:
    tab = _fast.table(c)
    coef = tab.coef_h if kind == _fast.KIND_CVAR else tab.coef_q
    n = int(np.prod(shape, dtype=np.int64))
    out = np.empty(n, dtype=np.float64)
    if n == 0:
        return out.reshape(shape)
    n_bad = _fast.risk_kernel(
        _flat(g, shape, n), _flat(k, shape, n), _flat(aa, shape, n), _flat(bb, shape, n),
        coef, kind, scale_name == "predictive", out,
    )
    if n_bad:
        _validate(g, k, aa, bb)  # raises with the full message
        raise InputError(f"gamma, kappa, a, b: {n_bad} invalid cell(s)")  # pragma: no cover
    return out.reshape(shape)


def _risk(gamma, kappa, a, b, confidence, method, scale_name, kind) -> NDArray[np.float64]:
    c = _check_confidence(confidence)
    _check_choice(method, "method", ("exact", "fast"))
    _check_choice(scale_name, "scale", ("predictive", "marginal"))
    g, k, aa, bb, shape = _prepare(gamma, kappa, a, b)
    if method == "exact":
        return _exact(g, k, aa, bb, shape, c, kind, scale_name)
    return _fast_eval(g, k, aa, bb, shape, c, kind, scale_name)


def cvar(
    gamma: ArrayLike,
    kappa: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    confidence: float = 0.9,
    method: Method = "exact",
    scale: Scale = "predictive",
) -> NDArray[np.float64]:
    """Lower-tail CVaR of the NIG posterior's Student-t (DESIGN §4).

    ``CVaR_c = gamma - s (nu + q^2)/(nu - 1) f_nu(q)/alpha`` with ``nu = 2a``,
    ``q = t_nu^{-1}(c)``, ``alpha = 1 - c``: the expected traversability in the worst
    ``alpha`` fraction of outcomes.

    Parameters
    ----------
    gamma, kappa, a, b : array_like
        NIG parameters, broadcastable together (any dtype convertible to float64).
    confidence : float, default 0.9
        c in (0, 1).
    method : {"exact", "fast"}, default "exact"
        ``"exact"``: scipy's t quantile and density per cell. ``"fast"``: cached spline table
        over ``1/nu`` evaluated in a fused numba kernel (see :mod:`zestnav.risk.fast`); max
        error below ``1e-6 s`` (table-checked; ~1e-9 s at c = 0.9), about 100x faster on large arrays.
    scale : {"predictive", "marginal"}, default "predictive"
        ``s = sqrt(b (kappa+1) / (a kappa))`` (paper) or ``sqrt(b / (a kappa))``.

    Returns
    -------
    ndarray
        float64 array of the broadcast shape (0-d for scalar inputs).

    Raises
    ------
    InputError
        NaN/inf parameters, ``kappa <= 0``, ``a <= 0.5`` (``nu <= 1``: CVaR does not exist),
        ``b < 0``, non-broadcastable shapes, ``confidence`` outside (0, 1), unknown
        ``method`` or ``scale``. The message names the argument.
    """
    return _risk(gamma, kappa, a, b, confidence, method, scale, _fast.KIND_CVAR)


def var(
    gamma: ArrayLike,
    kappa: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    confidence: float = 0.9,
    method: Method = "exact",
    scale: Scale = "predictive",
) -> NDArray[np.float64]:
    """Lower-tail VaR ``gamma - s t_nu^{-1}(c)`` of the NIG posterior's Student-t (DESIGN §4).

    Same parameters, return value and errors as :func:`cvar` (including the ``a > 0.5``
    domain, so that VaR and CVaR are always defined together).
    """
    return _risk(gamma, kappa, a, b, confidence, method, scale, _fast.KIND_VAR)


def cvar_from_config(params, risk_config) -> NDArray[np.float64]:
    """:func:`cvar` of ``params = (gamma, kappa, a, b)`` with the confidence, method and
    scale of a :class:`~zestnav.risk.config.RiskConfig`.

    Raises
    ------
    InputError
        As :func:`cvar`; also when ``params`` does not have four entries.
    """
    if len(params) != 4:
        raise InputError("params: expected (gamma, kappa, a, b)")
    return cvar(*params, confidence=risk_config.confidence, method=risk_config.method,
                scale=risk_config.scale)


def var_from_config(params, risk_config) -> NDArray[np.float64]:
    """:func:`var` with the settings of a :class:`~zestnav.risk.config.RiskConfig`."""
    if len(params) != 4:
        raise InputError("params: expected (gamma, kappa, a, b)")
    return var(*params, confidence=risk_config.confidence, method=risk_config.method,
               scale=risk_config.scale)
