"""Risk benchmark: fast CVaR/VaR (spline over 1/nu, fused numba) vs scipy exact, and the paper's scheme.

Measured side by side on the same arrays of random, realistic NIG posteriors (10^6 cells by
default): ``nu = 2 a`` from the prior's ``2 a0`` upward (``a = a0 + n / 2`` with n observations,
n log-uniform up to 2000), ``kappa`` uniform in [1, 100], noise std uniform in [0.01, 0.3]
(``b = a sigma^2``), ``gamma`` uniform in [0, 1].

Methods:

* ``exact``: ``zestnav.risk.cvar(..., method="exact")`` — scipy ``t.ppf`` + ``t.pdf`` per cell.
* ``fast``: ``zestnav.risk.cvar(..., method="fast")`` — the public call, validation included.
* ``paper``: the paper's scheme re-implemented here as an equally fused numba kernel: a cubic
  spline of the quantile over nu (knots every 0.5 from 2 a0 to 40), the t density from its
  closed form (``lgamma``), and a switch to the normal distribution for ``nu >= 40``.

Errors are reported absolute and relative to the scale ``s`` (the requirement is
``max |fast - exact| <= 1e-4 s``), overall and per nu band, plus a dense sweep across the
paper's switch at nu = 40 and one right above the pole at nu = 1.

Run: ``.venv/bin/python benchmarks/bench_risk.py`` (options: ``--cells``, ``--repeats``,
``--confidence``). Prints Markdown tables and writes ``benchmarks/results/risk.json``.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np
from scipy import stats
from scipy.interpolate import CubicSpline

from common import print_table, write_json
from zestnav import risk
from zestnav.mapping.config import MapConfig
from zestnav.risk import fast as rfast

PAPER_SWITCH_NU = 40.0


# ----------------------------------------------------------------------------- paper scheme
def paper_table(confidence: float, nu_min: float, step: float = 0.5):
    """Quantile spline over nu on [nu_min, 40] (local cubic coefficients per interval)."""
    knots = np.arange(nu_min, PAPER_SWITCH_NU + 1e-9, step)
    if knots[-1] < PAPER_SWITCH_NU:
        knots = np.append(knots, PAPER_SWITCH_NU)
    sp = CubicSpline(knots, stats.t.ppf(confidence, knots))
    return knots, np.ascontiguousarray(sp.c.T)


@numba.njit(cache=True, error_model="numpy", boundscheck=False)
def paper_kernel(gamma, kappa, a, b, knots, coef, confidence, z_norm, out):
    """The paper's fast CVaR: spline quantile for nu < 40, normal formulas for nu >= 40."""
    alpha = 1.0 - confidence
    nu0 = knots[0]
    step = knots[1] - knots[0]
    nk = coef.shape[0]
    phi_z = math.exp(-0.5 * z_norm * z_norm) / math.sqrt(2.0 * math.pi)
    for i in range(out.size):
        aa = a[i]
        k = kappa[i]
        nu = 2.0 * aa
        s = math.sqrt(b[i] * (k + 1.0) / (aa * k))
        if nu >= 40.0:
            out[i] = gamma[i] - s * phi_z / alpha  # normal CVaR
        else:
            x = (nu - nu0) / step
            j = min(max(int(x), 0), nk - 1)
            t = nu - knots[j]
            q = ((coef[j, 0] * t + coef[j, 1]) * t + coef[j, 2]) * t + coef[j, 3]
            lf = (math.lgamma(0.5 * (nu + 1.0)) - math.lgamma(0.5 * nu) - 0.5 * math.log(nu * math.pi)
                  - 0.5 * (nu + 1.0) * math.log1p(q * q / nu))
            out[i] = gamma[i] - s * (nu + q * q) / (nu - 1.0) * math.exp(lf) / alpha


def paper_cvar(g, k, a, b, confidence, tab):
    knots, coef = tab
    out = np.empty(g.size)
    paper_kernel(g, k, a, b, knots, coef, confidence, stats.norm.ppf(confidence), out)
    return out


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _summ(ts):
    return {"min_s": float(min(ts)), "median_s": float(np.median(ts)), "mean_s": float(np.mean(ts))}


# ----------------------------------------------------------------------------- data
def realistic_posteriors(n: int, seed: int, a0: float):
    rng = np.random.default_rng(seed)
    n_obs = np.floor(np.expm1(rng.uniform(0.0, np.log1p(2000.0), n)))  # 0 .. 2000, log-uniform
    a = a0 + 0.5 * n_obs
    kappa = rng.uniform(1.0, 100.0, n)
    sigma = rng.uniform(0.01, 0.3, n)
    b = a * sigma**2
    gamma = rng.uniform(0.0, 1.0, n)
    return gamma, kappa, a, b


def err_stats(x, ref, s):
    e = np.abs(x - ref)
    return float(e.max()), float((e / s).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the (slow) exact call")
    ap.add_argument("--fast-repeats", type=int, default=5, help="fast calls timed after each exact call")
    ap.add_argument("--confidence", type=float, default=0.9)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    c = args.confidence
    a0 = MapConfig().a0
    g, k, a, b = realistic_posteriors(args.cells, args.seed, a0)
    nu = 2 * a
    s = risk.scale(k, a, b)

    # cold costs: table build for a new confidence (numba kernels are cached on disk)
    t0 = time.perf_counter()
    rfast.table.cache_clear()
    rfast.table(c)
    t_table = time.perf_counter() - t0
    ptab = paper_table(c, 2 * a0)

    res = {}
    res["exact"] = risk.cvar(g, k, a, b, c, method="exact")
    res["fast"] = risk.cvar(g, k, a, b, c, method="fast")
    res["paper"] = paper_cvar(g, k, a, b, c, ptab)
    var_exact = risk.var(g, k, a, b, c, method="exact")
    var_fast = risk.var(g, k, a, b, c, method="fast")

    # Timings, interleaved: the machine is shared and noisy, so every repeat times one exact call
    # and, right after it, the best of several fast / paper calls; the speed-up is reported as
    # best-vs-best and as the median of the per-repeat ratios.
    def interleaved(exact_fn, others):
        t_ex, t_o, ratios = [], {k_: [] for k_ in others}, {k_: [] for k_ in others}
        for fn in others.values():
            fn()  # warm-up
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            exact_fn()
            t_ex.append(time.perf_counter() - t0)
            for name_, fn in others.items():
                best = min(_timed(fn) for _ in range(args.fast_repeats))
                t_o[name_].append(best)
                ratios[name_].append(t_ex[-1] / best)
        out = {"exact": _summ(t_ex)}
        for name_ in others:
            out[name_] = _summ(t_o[name_]) | {"median_ratio": float(np.median(ratios[name_]))}
        return out

    tc = interleaved(lambda: risk.cvar(g, k, a, b, c, method="exact"),
                     {"fast": lambda: risk.cvar(g, k, a, b, c, method="fast"),
                      "paper": lambda: paper_cvar(g, k, a, b, c, ptab)})
    tv = interleaved(lambda: risk.var(g, k, a, b, c, method="exact"),
                     {"fast": lambda: risk.var(g, k, a, b, c, method="fast")})
    t_exact, t_fast, t_paper, t_var_exact, t_var_fast = tc["exact"], tc["fast"], tc["paper"], tv["exact"], tv["fast"]

    n = args.cells
    rows = []
    summary = {}
    for name, t, val, ref in [
        ("cvar exact (scipy)", t_exact, res["exact"], res["exact"]),
        ("cvar fast (ours)", t_fast, res["fast"], res["exact"]),
        ("cvar paper scheme (numba)", t_paper, res["paper"], res["exact"]),
        ("var exact (scipy)", t_var_exact, var_exact, var_exact),
        ("var fast (ours)", t_var_fast, var_fast, var_exact),
    ]:
        ea, es = err_stats(val, ref, s)
        base = t_exact if name.startswith("cvar") else t_var_exact
        ratio_min = base["min_s"] / t["min_s"]
        ratio_med = t.get("median_ratio", 1.0)
        rows.append([name, t["min_s"] * 1e3, t["median_s"] * 1e3, t["min_s"] / n * 1e9, ratio_min, ratio_med, ea, es])
        summary[name] = dict(time=t, ns_per_cell=t["min_s"] / n * 1e9, speedup_vs_exact_min=ratio_min,
                             speedup_vs_exact_median=ratio_med, max_abs_err=ea, max_err_over_s=es)
    print_table(
        f"CVaR/VaR on {n:,} cells (c = {c}, nu = 2a from {2 * a0:g} to {nu.max():.0f}, kappa 1..100)",
        ["method", "best ms", "median ms", "ns/cell (best)", "speed-up best/best", "speed-up median of pairs",
         "max |err|", "max |err|/s"],
        rows,
    )

    # errors per nu band
    bands = [(2 * a0, 5), (5, 20), (20, 39.999), (39.999, 40.001), (40.001, 100), (100, np.inf)]
    band_rows = []
    band_json = []
    for lo, hi in bands:
        m = (nu >= lo) & (nu < hi)
        if not m.any():
            continue
        ef = err_stats(res["fast"][m], res["exact"][m], s[m])
        ep = err_stats(res["paper"][m], res["exact"][m], s[m])
        band_rows.append([f"[{lo:g}, {hi:g})", int(m.sum()), ef[1], ep[1]])
        band_json.append(dict(nu_lo=lo, nu_hi=hi, cells=int(m.sum()), fast_err_over_s=ef[1], paper_err_over_s=ep[1]))
    print_table("CVaR error by nu band (max |err| / s)", ["nu band", "cells", "fast (ours)", "paper scheme"], band_rows)

    # dense sweeps: across the paper's switch at nu = 40, and right above the pole at nu = 1
    sweep_rows = []
    sweep_json = []
    for label, nus in [
        ("nu in [36, 44] (paper switch at 40)", np.linspace(36.0, 44.0, 8001)),
        ("nu in (1, 2] (above the pole; needs a0 < 1)", 1.0 + np.geomspace(1e-6, 1.0, 8001)),
        ("nu in [2, 1e6] (log grid)", np.geomspace(2.0, 1e6, 8001)),
    ]:
        ones = np.ones_like(nus)
        aa = nus / 2
        bb = aa * 0.01  # sigma = 0.1
        sc = risk.scale(ones * 3.0, aa, bb)
        ex = risk.cvar(ones * 0.5, ones * 3.0, aa, bb, c, method="exact")
        fa = risk.cvar(ones * 0.5, ones * 3.0, aa, bb, c, method="fast")
        ef = float((np.abs(fa - ex) / sc).max())
        if nus.min() >= 2 * a0:
            pa = paper_cvar(ones * 0.5, ones * 3.0, aa, bb, c, ptab)
            ep = float((np.abs(pa - ex) / sc).max())
            i40 = np.argmin(np.abs(nus - 40.0))
            at40 = float(np.abs(pa - ex)[i40] / sc[i40])
        else:
            ep, at40 = float("nan"), float("nan")  # the paper's table starts at 2 a0
        sweep_rows.append([label, ef, ep])
        sweep_json.append(dict(sweep=label, fast_err_over_s=ef, paper_err_over_s=ep, paper_err_over_s_at_40=at40))
    print_table("Dense nu sweeps (max |CVaR err| / s)", ["sweep", "fast (ours)", "paper scheme"], sweep_rows)

    g_t = float((40 + stats.t.ppf(c, 40) ** 2) / 39 * stats.t.pdf(stats.t.ppf(c, 40), 40) / (1 - c))
    g_n = float(stats.norm.pdf(stats.norm.ppf(c)) / (1 - c))
    print(f"\npaper's normal switch at nu = 40: g_t = {g_t:.5f}, g_normal = {g_n:.5f}, "
          f"relative jump {100 * (g_t - g_n) / g_t:.2f} % of the CVaR factor")
    tab = rfast.table(c)
    print(f"fast table: {tab.n_intervals} intervals over u = 1/nu in [0, 1], built in {t_table * 1e3:.1f} ms; "
          f"spline check error g {tab.max_err_g:.2e}, q {tab.max_err_q:.2e}")

    write_json("risk", dict(
        cells=n, confidence=c, a0=a0, nu_max=float(nu.max()), results=summary, bands=band_json,
        sweeps=sweep_json, paper_switch_jump_rel=(g_t - g_n) / g_t, table_build_s=t_table,
        table_intervals=tab.n_intervals, table_err_g=tab.max_err_g, table_err_q=tab.max_err_q,
        numba_threads_used=1,
    ))


if __name__ == "__main__":
    main()
