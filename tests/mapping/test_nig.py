"""NIG math (DESIGN §3): sequential weighted update == the paper's batch formulas."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zestnav.errors import InputError
from zestnav.mapping import nig
from zestnav.mapping.nig import NIGParams


def _paper_batch(x, g0, k0, a0, b0):
    """The paper's formulas written out literally (unweighted)."""
    n = len(x)
    xbar = float(np.mean(x)) if n else 0.0
    kn = k0 + n
    gn = (g0 * k0 + n * xbar) / kn
    an = a0 + n / 2
    bn = b0 + 0.5 * float(np.sum((np.asarray(x) - xbar) ** 2)) + k0 * n * (xbar - g0) ** 2 / (2 * (k0 + n))
    return gn, kn, an, bn


priors = st.tuples(
    st.floats(-1.0, 2.0),  # gamma0
    st.floats(0.05, 20.0),  # kappa0
    st.floats(0.51, 10.0),  # a0
    st.floats(0.0, 2.0),  # b0
)


@settings(max_examples=60, deadline=None)
@given(p=priors, x=st.lists(st.floats(0.0, 1.0), min_size=0, max_size=12))
def test_sequential_equals_paper_batch(p, x):
    g, k, a, b = p
    for xi in x:
        g, k, a, b = nig.update(g, k, a, b, xi)
    want = _paper_batch(x, *p)
    np.testing.assert_allclose([g, k, a, b], want, rtol=1e-9, atol=1e-12)
    got = nig.posterior(np.asarray(x, dtype=float), prior=NIGParams(*p))
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    p=priors,
    xw=st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(0.01, 5.0)), min_size=1, max_size=10),
    seed=st.integers(0, 1000),
)
def test_weighted_sequential_equals_batch_in_any_order(p, xw, seed):
    x = np.array([v for v, _ in xw])
    w = np.array([u for _, u in xw])
    order = np.random.default_rng(seed).permutation(len(x))
    g, k, a, b = p
    for i in order:
        g, k, a, b = nig.update(g, k, a, b, x[i], w[i])
    got = nig.posterior(x, w, prior=NIGParams(*p))
    np.testing.assert_allclose([g, k, a, b], got, rtol=1e-9, atol=1e-12)


def test_integer_weight_equals_repeated_sample():
    once = nig.update(0.3, 2.0, 1.5, 0.2, 0.9, w=3.0)
    s = (0.3, 2.0, 1.5, 0.2)
    for _ in range(3):
        s = nig.update(*s, 0.9)
    np.testing.assert_allclose(once, s, rtol=1e-12)


def test_vectorized_broadcasting_and_no_mutation():
    rng = np.random.default_rng(0)
    g = rng.uniform(0, 1, (4, 5))
    k = np.full((4, 5), 2.0)
    a = np.full((4, 5), 1.0)
    b = np.full((4, 5), 0.1)
    x = rng.uniform(0, 1, (4, 5))
    copies = [v.copy() for v in (g, k, a, b, x)]
    out = nig.update(g, k, a, b, x, w=np.array([1.0, 2.0, 0.5, 1.0, 1.0]))
    for v, c in zip((g, k, a, b, x), copies):
        np.testing.assert_array_equal(v, c)
    assert all(o.shape == (4, 5) for o in out)
    for i in range(4):
        for j in range(5):
            one = nig.update(g[i, j], k[i, j], a[i, j], b[i, j], x[i, j], [1.0, 2.0, 0.5, 1.0, 1.0][j])
            np.testing.assert_allclose([o[i, j] for o in out], one, rtol=1e-13)
    # scalar prior broadcast against an array of observations
    out2 = nig.update(0.5, 1.0, 1.0, 0.05, x)
    assert out2.gamma.shape == (4, 5) and out2.kappa.shape == (4, 5)


def test_posterior_batched_ragged_via_zero_weights():
    x = np.array([[0.2, 0.4, 0.9], [0.7, 0.0, 0.0]])
    w = np.array([[1.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
    p = nig.prior()
    got = nig.posterior(x, w, prior=p)
    np.testing.assert_allclose([v[0] for v in got], _paper_batch([0.2, 0.4, 0.9], *p))
    np.testing.assert_allclose([v[1] for v in got], _paper_batch([0.7], *p))
    empty = nig.posterior(np.zeros((3, 0)), prior=p)
    np.testing.assert_allclose(np.stack(empty), np.tile(np.array(p)[:, None], (1, 3)))


def test_prior_defaults_config_and_overrides():
    from zestnav.mapping.config import MapConfig

    p = nig.prior()
    c = MapConfig()
    assert p == (c.gamma0, c.kappa0, c.a0, c.b0)
    assert p == (nig.DEFAULT_GAMMA0, nig.DEFAULT_KAPPA0, nig.DEFAULT_A0, nig.DEFAULT_B0)
    assert 2 * p.a > 1
    assert nig.prior(MapConfig(kappa0=2.0, b0=0.3)) == (c.gamma0, 2.0, c.a0, 0.3)

    class Cfg:
        gamma0 = 0.2
        kappa0 = 3.0
        a0 = 2.0  # b0 missing -> default

    q = nig.prior(Cfg())
    assert q == (0.2, 3.0, 2.0, nig.DEFAULT_B0)
    assert nig.prior(Cfg(), a0=0.75).a == 0.75
    with pytest.raises(InputError, match="a0"):
        nig.prior(a0=0.5)
    with pytest.raises(InputError, match="kappa0"):
        nig.prior(kappa0=0.0)
    with pytest.raises(InputError, match="b0"):
        nig.prior(b0=-1.0)


def test_count_and_uncertainty():
    p = nig.prior()
    s = nig.posterior(np.array([0.1, 0.5, 0.6]), prior=p)
    assert nig.count(s.kappa, p.kappa) == pytest.approx(3.0)
    np.testing.assert_array_equal(nig.count(np.array([1.0, 1.0 - 1e-15, 4.0]), 1.0), [0.0, 0.0, 3.0])
    with pytest.raises(InputError, match="kappa"):
        nig.count(0.5, 1.0)
    ale, epi = nig.uncertainty(0.5, np.array([1.0, 4.0]), np.array([0.8, 3.0]), 0.5)
    assert np.isinf(ale[0]) and ale[1] == pytest.approx(0.25) and epi[1] == pytest.approx(0.0625)
    with pytest.raises(InputError, match="broadcast"):
        nig.uncertainty(np.zeros(3), np.ones(2), 1.0, 0.1)


def test_scalar_kernel_matches_update():
    want = nig.update(0.4, 1.5, 1.2, 0.3, 0.95, 0.7)
    got = nig.nig_update_scalar(0.4, 1.5, 1.2, 0.3, 0.95, 0.7)
    np.testing.assert_allclose(got, want, rtol=1e-14)


@pytest.mark.parametrize(
    "args, match",
    [
        ((0.5, 1.0, 1.0, 0.1, np.nan), "x"),
        ((0.5, 1.0, 1.0, 0.1, np.inf), "x"),
        ((0.5, 0.0, 1.0, 0.1, 0.5), "kappa"),
        ((0.5, 1.0, 0.0, 0.1, 0.5), "a"),
        ((0.5, 1.0, 1.0, -0.1, 0.5), "b"),
        ((np.nan, 1.0, 1.0, 0.1, 0.5), "gamma"),
        ((0.5, 1.0, 1.0, 0.1, "x"), "x"),
    ],
)
def test_update_rejects_invalid(args, match):
    with pytest.raises(InputError, match=match):
        nig.update(*args)


def test_update_rejects_bad_weights_and_shapes():
    with pytest.raises(InputError, match="w"):
        nig.update(0.5, 1.0, 1.0, 0.1, 0.5, w=0.0)
    with pytest.raises(InputError, match="w"):
        nig.update(0.5, 1.0, 1.0, 0.1, 0.5, w=-1.0)
    with pytest.raises(InputError, match="broadcast"):
        nig.update(np.zeros(3), 1.0, 1.0, 0.1, np.zeros(4))
    with pytest.raises(InputError, match="x"):
        nig.posterior(np.array([0.1, np.nan]))
    with pytest.raises(InputError, match="w"):
        nig.posterior(np.array([0.1, 0.2]), w=np.array([1.0, -1.0]))
    with pytest.raises(InputError, match="scalar"):
        nig.posterior(0.3)
