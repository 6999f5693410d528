"""Lower-tail VaR / CVaR of the NIG Student-t (DESIGN §4): exact, fast, scales, bad input."""

import numpy as np
import pytest
from scipy import integrate, stats

from zestnav import risk
from zestnav.errors import InputError
from zestnav.risk import RiskConfig
from zestnav.risk import fast as rfast


def _quad_cvar(gamma, s, nu, c):
    """E[m | m < VaR_c] by numerical integration of the location-scale t density."""
    v = gamma - s * stats.t.ppf(c, nu)
    num, _ = integrate.quad(
        lambda m: m * stats.t.pdf((m - gamma) / s, nu) / s, -np.inf, v, limit=1000, epsabs=1e-13, epsrel=1e-12
    )
    mass, _ = integrate.quad(lambda m: stats.t.pdf((m - gamma) / s, nu) / s, -np.inf, v, epsabs=1e-14)
    return num / mass, v, mass


@pytest.mark.parametrize("nu", [1.05, 1.3, 2.0, 3.0, 7.5, 40.0, 250.0])
@pytest.mark.parametrize("c", [0.6, 0.9, 0.99])
def test_exact_matches_numerical_integration(nu, c):
    gamma, kappa, b = 0.6, 3.0, 0.2
    a = nu / 2
    s = float(risk.scale(kappa, a, b))
    want, v_want, mass = _quad_cvar(gamma, s, nu, c)
    assert mass == pytest.approx(1 - c, abs=1e-10)  # VaR really cuts off alpha = 1 - c
    assert float(risk.var(gamma, kappa, a, b, c)) == pytest.approx(v_want, abs=1e-12)
    got = float(risk.cvar(gamma, kappa, a, b, c))
    assert abs(got - want) <= 1e-9 * s
    # lower tail: CVaR < VaR < gamma
    assert got < float(risk.var(gamma, kappa, a, b, c)) < gamma


def test_scales_match_nig_sampling():
    """Predictive scale = distribution of a new observation, marginal = distribution of m."""
    rng = np.random.default_rng(3)
    gamma, kappa, a, b, c = 0.55, 2.5, 3.0, 0.12, 0.9
    n = 400_000
    sigma2 = b / rng.gamma(a, 1.0, n)  # InvGamma(a, b)
    m = rng.normal(gamma, np.sqrt(sigma2 / kappa))
    x = rng.normal(m, np.sqrt(sigma2))
    for samples, sc in ((x, "predictive"), (m, "marginal")):
        s = float(risk.scale(kappa, a, b, scale=sc))
        v = float(risk.var(gamma, kappa, a, b, c, scale=sc))
        assert np.quantile(samples, 1 - c) == pytest.approx(v, abs=0.01 * s)
        tail = samples[samples < v]
        assert tail.mean() == pytest.approx(float(risk.cvar(gamma, kappa, a, b, c, scale=sc)), abs=0.02 * s)
    ratio = risk.scale(kappa, a, b, "predictive") / risk.scale(kappa, a, b, "marginal")
    assert ratio == pytest.approx(np.sqrt(kappa + 1))


def _random_posteriors(rng, nu):
    n = nu.size
    a = nu / 2
    kappa = rng.uniform(1.0, 100.0, n)
    b = rng.uniform(1e-4, 1.0, n) * a  # noise scale ~ sqrt(b/a) in [0.01, 1]
    gamma = rng.uniform(0.0, 1.0, n)
    return gamma, kappa, a, b


@pytest.mark.parametrize("c", [0.9, 0.5, 0.95, 0.99])
@pytest.mark.parametrize("sc", ["predictive", "marginal"])
def test_fast_matches_exact_on_dense_nu_grid(c, sc):
    rng = np.random.default_rng(7)
    nu = np.concatenate(
        [
            1.0 + np.geomspace(1e-6, 1.0, 2000),  # right above the pole at nu = 1
            np.linspace(2.0, 60.0, 3000),  # includes the paper's switch at nu = 40
            np.geomspace(60.0, 1e7, 1000),  # to the normal limit
        ]
    )
    g, k, a, b = _random_posteriors(rng, nu)
    s = risk.scale(k, a, b, scale=sc)
    for fn in (risk.cvar, risk.var):
        exact = fn(g, k, a, b, c, method="exact", scale=sc)
        fastv = fn(g, k, a, b, c, method="fast", scale=sc)
        err = np.abs(fastv - exact) / s
        assert err.max() <= 1e-6, (fn.__name__, nu[err.argmax()], err.max())
    tab = rfast.table(c)
    assert tab.max_err_g <= rfast.TABLE_TOL and tab.max_err_q <= rfast.TABLE_TOL * max(1.0, abs(tab.coef_q[-1]))


def test_fast_table_normal_limit_and_cauchy_end():
    c = 0.9
    tab = rfast.table(c)
    h0 = tab.coef_h[3]  # value at u = 0 (knot): phi(z) / alpha
    z = stats.norm.ppf(c)
    assert h0 == pytest.approx(stats.norm.pdf(z) / (1 - c), rel=1e-12)
    assert tab.coef_q[3] == pytest.approx(z, rel=1e-12)
    # u = 1 (nu = 1, Cauchy): h = 1 / (pi alpha); evaluate the last cubic at t = 1
    last = tab.coef_h[-4:]
    assert last.sum() == pytest.approx(1 / (np.pi * (1 - c)), rel=1e-9)
    assert rfast.table(c) is tab  # cached


def test_broadcasting_shapes_and_no_mutation():
    rng = np.random.default_rng(1)
    g = rng.uniform(0, 1, (3, 1, 4))
    k = rng.uniform(1, 5, (5, 1))
    a = np.float32(1.5)  # scalar, other dtype
    b = rng.uniform(0.01, 0.3, 4)
    copies = [np.array(v, copy=True) for v in (g, k, a, b)]
    for method in ("exact", "fast"):
        out = risk.cvar(g, k, a, b, method=method)
        assert out.shape == (3, 5, 4) and out.dtype == np.float64
        ref = risk.cvar(*np.broadcast_arrays(g, k, np.float64(a), b), method="exact")
        np.testing.assert_allclose(out, ref, atol=1e-9)
    for v, cpy in zip((g, k, a, b), copies):
        np.testing.assert_array_equal(v, cpy)
    # scalars give 0-d arrays; non-contiguous views work
    assert risk.cvar(0.5, 1.0, 1.0, 0.1, method="fast").shape == ()
    big = rng.uniform(1, 3, (10, 8))
    np.testing.assert_allclose(
        risk.cvar(0.5, 2.0, big[:, ::2], 0.1, method="fast"), risk.cvar(0.5, 2.0, big[:, ::2], 0.1), atol=1e-9
    )
    assert risk.cvar(np.zeros(0), 1.0, 1.0, 0.1, method="fast").shape == (0,)
    ro = np.full((3, 4), 2.0)
    ro.setflags(write=False)  # GridMap layers are read-only
    np.testing.assert_allclose(risk.cvar(0.5, 2.0, ro, 0.1, method="fast"), risk.cvar(0.5, 2.0, ro, 0.1), atol=1e-9)


def test_monotone_in_confidence_and_uncertainty():
    base = dict(gamma=0.7, kappa=4.0, a=2.0)
    cv = [float(risk.cvar(b=0.1, confidence=c, method="fast", **base)) for c in (0.6, 0.8, 0.9, 0.99)]
    assert all(x > y for x, y in zip(cv, cv[1:]))  # higher confidence -> deeper tail
    lo = risk.cvar(0.7, 4.0, 2.0, np.array([0.01, 0.1, 1.0]), method="fast")
    assert np.all(np.diff(lo) < 0)  # more spread -> worse CVaR
    assert float(risk.cvar(0.7, 4.0, 2.0, 0.0, method="fast")) == pytest.approx(0.7)  # b = 0: no risk


def test_config_helpers():
    p = (0.5, 2.0, 1.5, 0.05)
    cfg = RiskConfig(confidence=0.8, method="exact", scale="marginal")
    assert float(risk.cvar_from_config(p, cfg)) == pytest.approx(
        float(risk.cvar(*p, confidence=0.8, method="exact", scale="marginal"))
    )
    assert float(risk.var_from_config(p, cfg)) == pytest.approx(float(risk.var(*p, confidence=0.8, scale="marginal")))
    with pytest.raises(InputError, match="params"):
        risk.cvar_from_config((0.5, 1.0), cfg)


@pytest.mark.parametrize("method", ["exact", "fast"])
@pytest.mark.parametrize("fn", [risk.cvar, risk.var])
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(a=0.5), r"a: .*> 0\.5"),
        (dict(a=0.2), r"a: "),
        (dict(a=np.array([1.0, np.nan])), r"a: 1 of 2"),
        (dict(kappa=0.0), r"kappa: "),
        (dict(kappa=np.inf), r"kappa: "),
        (dict(b=-1e-3), r"b: "),
        (dict(b=np.inf), r"b: "),
        (dict(gamma=np.nan), r"gamma: "),
        (dict(gamma=-np.inf), r"gamma: "),
        (dict(gamma=np.array(["x"])), r"gamma: .*numeric"),
        (dict(gamma=np.zeros(3), kappa=np.ones(4)), r"broadcast"),
        (dict(confidence=1.0), r"confidence"),
        (dict(confidence=0.0), r"confidence"),
        (dict(confidence=float("nan")), r"confidence"),
        (dict(scale="both"), r"scale"),
    ],
)
def test_invalid_inputs_raise_input_error(fn, method, kwargs, match):
    kwargs = dict(kwargs)  # parametrize shares the dict between cases
    args = dict(gamma=0.5, kappa=1.0, a=1.0, b=0.1)
    extra = {key: kwargs.pop(key) for key in ("confidence", "scale") if key in kwargs}
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        fn(**args, method=method, **extra)


def test_invalid_method_and_large_invalid_array():
    with pytest.raises(InputError, match="method"):
        risk.cvar(0.5, 1.0, 1.0, 0.1, method="paper")
    a = np.full(10_000, 2.0)
    a[7777] = 0.4
    with pytest.raises(InputError, match=r"a: 1 of 10000 .*0\.4"):
        risk.cvar(0.5, 1.0, a, 0.1, method="fast")
    with pytest.raises(ValueError):  # InputError is a ValueError
        risk.var(0.5, 1.0, 1.0, -0.1, method="fast")


def test_numba_scalar_helpers_match():
    tab = rfast.table(0.9)
    for a in (0.51, 1.0, 3.7, 1e5):
        got = rfast.fast_cvar_scalar(0.4, 2.0, a, 0.1, tab.coef_h, True)
        assert got == pytest.approx(float(risk.cvar(0.4, 2.0, a, 0.1)), abs=1e-9)
        got = rfast.fast_var_scalar(0.4, 2.0, a, 0.1, tab.coef_q, False)
        assert got == pytest.approx(float(risk.var(0.4, 2.0, a, 0.1, scale="marginal")), abs=1e-9)
