"""Numba kernels of the MPPI controller (private; the public API is :mod:`zestnav.control.mppi`).

One fused pass per sample ``k``: draw the noise (ziggurat, stream ``(seed, k)``), clamp the
perturbed controls to the limits and rate limits, integrate the unicycle, look up the
footprint statistics and accumulate the rollout cost of DESIGN §6 / the paper's
Eq. (zest-optimization)::

    S_k = sum_{i=0}^{N-1} ( ||x_i - x_i^r||^2_Q + J_i - W1 CVaR_fp(x_i) + P_i )
          + ||x_N - x_N^r||^2_{Q_N} - W1 CVaR_fp(x_N) + P_N
          (+ gamma sum_i u_nom_i^T Sigma^-1 (u_i - u_nom_i), MPPI's information term, 0 by default)

    J_i = ||u_i - u_i^r f(n_i)||^2_R ,   f(n) = clip(1 - exp((n0 - n) W2), 0, 1)

where ``n_i`` is the footprint count at ``x_i`` and ``P_i = P (1 + g s_i) [x_i lethal]``:
"lethal" means the footprint touches a lethal cell or leaves the map, ``s_i`` is the share of
its cells that are lethal or outside, ``P`` the lethal penalty and ``g`` the overlap gain (0 by
default: the paper's binary penalty; with g > 0 the cost still steers when every sample starts
on lethal cells). Scalars travel in one float64 vector ``prm`` (indices below).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange

from zestnav.control._rng import fill_std_normal_row, stream_seed
from zestnav.planning.footprint import footprint_lethal_share, footprint_stats

# indices into prm
P_DT = 0
P_SIG_V = 1
P_SIG_W = 2
P_VMIN = 3
P_VMAX = 4
P_WMAX = 5
P_DV = 6  # accel_max * dt
P_DW = 7  # alpha_max * dt
P_QX = 8
P_QY = 9
P_QPSI = 10
P_QNX = 11
P_QNY = 12
P_QNPSI = 13
P_RV = 14
P_RW = 15
P_W1 = 16
P_W2 = 17
P_N0 = 18
P_LETHAL = 19
P_GAMMA = 20
P_PLAIN_NORM = 21  # 1.0 = unsquared norm
P_OX = 22
P_OY = 23
P_RES = 24
P_LGAIN = 25  # overlap gain g of the graded lethal cost
P_SIZE = 26

_PI = math.pi
_TWO_PI = 2.0 * math.pi
# No fast-math in any kernel: with it (reassoc, contract, afn) LLVM's rewrites depend on the compilation
# context, and a kernel compiled in the process and the same kernel loaded from numba's on-disk cache gave
# results that differed in the last bits; in closed loop that grew into different episodes for one seed
# (session 33: outdoor seed 1 #7 ended in the water on a cold cache and timed out on a warm one). Without
# it the MPPI kernel is ~15 % slower (docs/control.md), and its results no longer depend on the cache.


@numba.njit(cache=True, inline="always")
def wrap_angle(a):
    """Angle wrapped to [-pi, pi)."""
    if a >= 3.0 * _PI or a < -3.0 * _PI:
        a = (a + _PI) % _TWO_PI - _PI
    while a >= _PI:
        a -= _TWO_PI
    while a < -_PI:
        a += _TWO_PI
    return a


@numba.njit(cache=True, inline="always")
def speed_factor(n, n0, w2):
    """Paper's speed factor with DESIGN's clip: ``f(n) = clip(1 - exp((n0 - n) W2), 0, 1)``."""
    f = 1.0 - math.exp((n0 - n) * w2)
    if f < 0.0:
        return 0.0
    if f > 1.0:
        return 1.0
    return f


@numba.njit(cache=True, inline="always")
def _rotate(c, s, a):
    """(cos, sin) of (theta + a) from (cos theta, sin theta); Taylor series for small |a|."""
    if -0.25 < a < 0.25:
        a2 = a * a
        ca = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (1.0 / 40320.0))))
        sa = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (1.0 / 362880.0)))))
    else:
        ca = math.cos(a)
        sa = math.sin(a)
    return c * ca - s * sa, s * ca + c * sa


@numba.njit(cache=True, inline="always")
def unicycle_step(x, y, psi, c, s, v, w, dt):
    """Midpoint unicycle step (heading at the half step); keeps (c, s) = (cos psi, sin psi)."""
    half = 0.5 * w * dt
    cm, sm = _rotate(c, s, half)
    x += v * cm * dt
    y += v * sm * dt
    c, s = _rotate(cm, sm, half)
    psi += w * dt
    return x, y, psi, c, s


@numba.njit(cache=True, inline="always")
def _clamp(u, lo, hi):
    if u < lo:
        return lo
    if u > hi:
        return hi
    return u


@numba.njit(cache=True, inline="always")
def footprint_terms(x, y, psi, cvar, count, lethal, offsets, n_cells, prm):
    """Footprint statistics with NaN-free outputs: (cvar, count, bad = lethal or outside, lethal share).

    The share is computed only when it is used (``bad`` and a positive overlap gain), else 1.0 or 0.0.
    """
    cv, n, le, inside = footprint_stats(cvar, count, lethal, prm[P_OX], prm[P_OY], prm[P_RES],
                                        offsets, n_cells, x, y, psi)
    if not (cv == cv):  # NaN: no covered cell inside the map
        cv = 0.0
        n = 0.0
    bad = le or not inside
    share = 1.0 if bad else 0.0
    if bad and prm[P_LGAIN] > 0.0:
        share = footprint_lethal_share(lethal, prm[P_OX], prm[P_OY], prm[P_RES], offsets, n_cells, x, y, psi)
    return cv, n, bad, share


@numba.njit(cache=True, inline="always")
def _stage_cost(x, y, psi, v, w, i, ref_x, ref_u, cv, n, bad, share, prm):
    ex = x - ref_x[i, 0]
    ey = y - ref_x[i, 1]
    ep = wrap_angle(psi - ref_x[i, 2])
    cost = prm[P_QX] * ex * ex + prm[P_QY] * ey * ey + prm[P_QPSI] * ep * ep
    f = speed_factor(n, prm[P_N0], prm[P_W2])
    dv = v - ref_u[i, 0] * f
    dw = w - ref_u[i, 1] * f
    a = prm[P_RV] * dv * dv + prm[P_RW] * dw * dw
    if prm[P_PLAIN_NORM] != 0.0:
        a = math.sqrt(a)
    cost += a - prm[P_W1] * cv
    if bad:
        cost += prm[P_LETHAL] * (1.0 + prm[P_LGAIN] * share)
    return cost


@numba.njit(cache=True, inline="always")
def _terminal_cost(x, y, psi, n_idx, ref_x, cv, bad, share, prm):
    ex = x - ref_x[n_idx, 0]
    ey = y - ref_x[n_idx, 1]
    ep = wrap_angle(psi - ref_x[n_idx, 2])
    cost = prm[P_QNX] * ex * ex + prm[P_QNY] * ey * ey + prm[P_QNPSI] * ep * ep - prm[P_W1] * cv
    if bad:
        cost += prm[P_LETHAL] * (1.0 + prm[P_LGAIN] * share)
    return cost


@numba.njit(cache=True)
def build_window(cvar, count, lethal, iy_c, ix_c, radius, reach, offsets, n_cells, tab, lin4, win):
    """Pack the cells within ``radius`` of cell ``(iy_c, ix_c)`` for the fused kernel.

    ``tab`` (>= wh*ww*4,) receives ``[cvar, count, lethal (0/1), 0]`` per window cell, row-major;
    ``lin4[k, j]`` the footprint offsets of bin ``k`` as flat ``tab`` offsets; ``win`` =
    ``[wy0, wx0, wh, ww, reach]``. The window is clipped to the grid; a pose whose footprint
    lies wholly inside it is evaluated from ``tab`` (no bounds checks), any other pose by
    :func:`zestnav.planning.footprint.footprint_stats` on the full grid (same result).
    """
    h, w = cvar.shape
    wy0 = max(iy_c - radius, 0)
    wx0 = max(ix_c - radius, 0)
    wy1 = min(iy_c + radius + 1, h)
    wx1 = min(ix_c + radius + 1, w)
    wh = max(wy1 - wy0, 0)
    ww = max(wx1 - wx0, 0)
    q = 0
    for iy in range(wy0, wy0 + wh):
        for ix in range(wx0, wx0 + ww):
            tab[q] = cvar[iy, ix]
            tab[q + 1] = count[iy, ix]
            tab[q + 2] = 1.0 if lethal[iy, ix] != 0 else 0.0
            tab[q + 3] = 0.0
            q += 4
    for k in range(offsets.shape[0]):
        for j in range(n_cells[k]):
            lin4[k, j] = (offsets[k, j, 0] * ww + offsets[k, j, 1]) * 4
    win[0] = wy0
    win[1] = wx0
    win[2] = wh
    win[3] = ww
    win[4] = reach


@numba.njit(cache=True)
def score_samples(k0, k1, seed, x0, u_last, u_nom, ref_x, ref_u, tab, lin4, win, slot, memo, keys,
                  mcount, use_memo, cvar, count, lethal, offsets, n_cells, prm, fp0, ki, wi, fi,
                  u_out, costs, nbad_out):
    """Samples ``k0 <= k < k1``: noise, clamped controls (into ``u_out[k]``), rollout cost
    ``costs[k]`` and the number of lethal/outside predicted states ``nbad_out[k]``.

    The whole step (clamp, cost, midpoint unicycle, footprint look-up) is written out in the
    loop body on purpose, and one call handles a whole range of samples: numba calls cost
    ~40 ns for helpers returning tuples and ~400 ns for this many array arguments
    (reference counting), which together more than doubled the kernel's time. Only the scalar
    :func:`wrap_angle` (``inline="always"``: numba inlines it in its IR, same code and results)
    is called. The midpoint step stays written out (the helper call costs time).
    :func:`simulate` evaluates the same cost with the helpers (a test checks the two agree).

    With ``use_memo`` (serial kernel only) the footprint statistics and ``f(n)`` of each
    (window cell, heading bin) pair ``mi`` are computed once per control step and memoized:
    ``slot[mi]`` (-1 = not yet) indexes the compact table ``memo (cap, 4)`` = (CVaR, count,
    f, lethal), ``keys`` lists the used ``mi`` and ``mcount[0]`` counts them (when ``cap`` is
    full, further pairs are computed without memo; the lethal column holds the lethal share,
    0 = not lethal). The K x N rollouts revisit only a few
    hundred to a few thousand pairs, so the table stays in cache.
    """
    n_steps = u_nom.shape[0]
    dt = prm[P_DT]
    sig_v = prm[P_SIG_V]
    sig_w = prm[P_SIG_W]
    vmin = prm[P_VMIN]
    vmax = prm[P_VMAX]
    wmax = prm[P_WMAX]
    dvm = prm[P_DV]
    dwm = prm[P_DW]
    qx = prm[P_QX]
    qy = prm[P_QY]
    qp = prm[P_QPSI]
    rv = prm[P_RV]
    rw = prm[P_RW]
    w1 = prm[P_W1]
    w2 = prm[P_W2]
    n0 = prm[P_N0]
    pen = prm[P_LETHAL]
    lgain = prm[P_LGAIN]
    gamma = prm[P_GAMMA]
    plain = prm[P_PLAIN_NORM] != 0.0
    ox = prm[P_OX]
    oy = prm[P_OY]
    res = prm[P_RES]
    n_bins = lin4.shape[0]
    wy0 = win[0]
    wx0 = win[1]
    wh = win[2]
    ww = win[3]
    reach = win[4]
    for k in range(k0, k1):
        row = u_out[k].reshape(2 * n_steps)
        fill_std_normal_row(row, stream_seed(seed, np.uint64(k)), ki, wi, fi)
        x = x0[0]
        y = x0[1]
        psi = x0[2]
        c = math.cos(psi)
        s = math.sin(psi)
        vp = u_last[0]
        wp = u_last[1]
        cv = fp0[0]
        n = fp0[1]
        bad = fp0[2] != 0.0
        share = fp0[3]
        f = min(max(1.0 - math.exp((n0 - n) * w2), 0.0), 1.0)
        cost = 0.0
        nbad = 0
        for i in range(n_steps):
            # ---- sampled, clamped control
            v = u_nom[i, 0] + sig_v * u_out[k, i, 0]
            w = u_nom[i, 1] + sig_w * u_out[k, i, 1]
            # rate limit first, then the limits (branch-free min/max: the noise makes branches
            # unpredictable)
            v = min(max(min(max(v, vp - dvm), vp + dvm), vmin), vmax)
            w = min(max(min(max(w, wp - dwm), wp + dwm), -wmax), wmax)
            u_out[k, i, 0] = v
            u_out[k, i, 1] = w
            # ---- stage cost at x_i (same formula as _stage_cost)
            ex = x - ref_x[i, 0]
            ey = y - ref_x[i, 1]
            ep = wrap_angle(psi - ref_x[i, 2])
            dv = v - ref_u[i, 0] * f
            dw = w - ref_u[i, 1] * f
            a = rv * dv * dv + rw * dw * dw
            if plain:
                a = math.sqrt(a)
            cost += qx * ex * ex + qy * ey * ey + qp * ep * ep + a - w1 * cv
            if bad:
                cost += pen * (1.0 + lgain * share)
                nbad += 1
            if gamma > 0.0:
                cost += gamma * (u_nom[i, 0] * (v - u_nom[i, 0]) / (sig_v * sig_v)
                                 + u_nom[i, 1] * (w - u_nom[i, 1]) / (sig_w * sig_w))
            # ---- midpoint unicycle step (as unicycle_step)
            ha = 0.5 * w * dt
            if -0.25 < ha < 0.25:
                a2 = ha * ha
                ca = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (1.0 / 40320.0))))
                sa = ha * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (1.0 / 362880.0)))))
            else:
                ca = math.cos(ha)
                sa = math.sin(ha)
            cm = c * ca - s * sa
            sm = s * ca + c * sa
            x += v * cm * dt
            y += v * sm * dt
            c = cm * ca - sm * sa
            s = sm * ca + cm * sa
            psi += w * dt
            # ---- footprint at x_{i+1} (as footprint_stats)
            t = psi / _TWO_PI
            t -= math.floor(t)
            kb = int(math.floor(t * n_bins + 0.5))
            if kb >= n_bins:
                kb -= n_bins
            ix0 = int(math.floor((x - ox) / res))
            iy0 = int(math.floor((y - oy) / res))
            ly = iy0 - wy0
            lx = ix0 - wx0
            if ly >= reach and ly < wh - reach and lx >= reach and lx < ww - reach:
                mi = (ly * ww + lx) * n_bins + kb
                js = -1
                if use_memo:
                    js = slot[mi]
                if js < 0:
                    base = (ly * ww + lx) * 4
                    sc = 0.0
                    sn = 0.0
                    sl = 0.0
                    m = n_cells[kb]
                    for j in range(m):
                        q = base + lin4[kb, j]
                        sc += tab[q]
                        sn += tab[q + 1]
                        sl += tab[q + 2]
                    cv = sc / m
                    n = sn / m
                    bad = sl > 0.0
                    share = sl / m
                    f = 1.0 - math.exp((n0 - n) * w2)
                    f = min(max(f, 0.0), 1.0)
                    if use_memo and mcount[0] < memo.shape[0]:
                        js = mcount[0]
                        memo[js, 0] = cv
                        memo[js, 1] = n
                        memo[js, 2] = f
                        memo[js, 3] = share
                        keys[js] = mi
                        slot[mi] = js
                        mcount[0] = js + 1
                else:
                    cv = memo[js, 0]
                    n = memo[js, 1]
                    f = memo[js, 2]
                    share = memo[js, 3]
                    bad = share != 0.0
            else:
                cv, n, le, inside = footprint_stats(cvar, count, lethal, ox, oy, res, offsets, n_cells,
                                                    x, y, psi)
                if not (cv == cv):
                    cv = 0.0
                    n = 0.0
                bad = le or not inside
                share = 1.0 if bad else 0.0
                if bad and lgain > 0.0:
                    share = footprint_lethal_share(lethal, ox, oy, res, offsets, n_cells, x, y, psi)
                f = 1.0 - math.exp((n0 - n) * w2)
                f = min(max(f, 0.0), 1.0)
            vp = v
            wp = w
        # ---- terminal cost at x_N
        ex = x - ref_x[n_steps, 0]
        ey = y - ref_x[n_steps, 1]
        ep = wrap_angle(psi - ref_x[n_steps, 2])
        cost += prm[P_QNX] * ex * ex + prm[P_QNY] * ey * ey + prm[P_QNPSI] * ep * ep - w1 * cv
        if bad:
            cost += pen * (1.0 + lgain * share)
            nbad += 1
        costs[k] = cost
        nbad_out[k] = nbad


@numba.njit(cache=True)
def _softmax_average(u_samples, costs, lam, u_new):
    """MPPI weights ``w_k = exp(-(S_k - min S) / lambda) / eta`` and ``u_new = sum_k w_k u_k``.

    Returns ``(min S, mean S, effective sample size 1 / sum w_k^2)``.
    """
    n_samples = costs.shape[0]
    beta = costs[0]
    tot = 0.0
    for k in range(n_samples):
        tot += costs[k]
        if costs[k] < beta:
            beta = costs[k]
    wts = np.empty(n_samples)
    eta = 0.0
    for k in range(n_samples):
        wts[k] = math.exp(-(costs[k] - beta) / lam)
        eta += wts[k]
    ess_den = 0.0
    for k in range(n_samples):
        wts[k] /= eta
        ess_den += wts[k] * wts[k]
    u_new[:, :] = 0.0
    n_steps = u_new.shape[0]
    for k in range(n_samples):
        wk = wts[k]
        if wk < 1e-300:
            continue
        for i in range(n_steps):
            u_new[i, 0] += wk * u_samples[k, i, 0]
            u_new[i, 1] += wk * u_samples[k, i, 1]
    return beta, tot / n_samples, 1.0 / ess_den


@numba.njit(cache=True)
def mppi_iteration(seed, x0, u_last, u_nom, ref_x, ref_u, tab, lin4, win, slot, memo, keys, mcount,
                   cvar, count, lethal, offsets, n_cells, prm, fp0, ki, wi, fi, n_samples, lam,
                   u_samples, costs, nbad, u_new):
    """All K samples serially (footprint memo on), then the softmax average into ``u_new``.

    ``slot`` (>= wh*ww*n_bins,) int32 must be all -1 on entry and is all -1 again on return;
    ``memo``, ``keys``, ``mcount`` are scratch (see :func:`score_samples`).
    Returns ``(min S, mean S, ESS)``.
    """
    mcount[0] = 0
    score_samples(0, n_samples, seed, x0, u_last, u_nom, ref_x, ref_u, tab, lin4, win, slot, memo,
                  keys, mcount, True, cvar, count, lethal, offsets, n_cells, prm, fp0, ki, wi, fi,
                  u_samples, costs, nbad)
    for j in range(mcount[0]):
        slot[keys[j]] = -1
    mcount[0] = 0
    return _softmax_average(u_samples, costs, lam, u_new)


@numba.njit(cache=True, parallel=True)
def mppi_iteration_parallel(seed, x0, u_last, u_nom, ref_x, ref_u, tab, lin4, win, slot, memo, keys,
                            mcount, cvar, count, lethal, offsets, n_cells, prm, fp0, ki, wi, fi,
                            n_samples, lam, u_samples, costs, nbad, u_new):
    """As :func:`mppi_iteration` with the samples spread over threads (identical results;
    no footprint memo, which the threads would race on; the memo arguments are unused)."""
    chunk = 64
    n_chunks = (n_samples + chunk - 1) // chunk
    for ic in prange(n_chunks):
        score_samples(ic * chunk, min((ic + 1) * chunk, n_samples), seed, x0, u_last, u_nom, ref_x,
                      ref_u, tab, lin4, win, slot, memo, keys, mcount, False, cvar, count, lethal,
                      offsets, n_cells, prm, fp0, ki, wi, fi, u_samples, costs, nbad)
    return _softmax_average(u_samples, costs, lam, u_new)


@numba.njit(cache=True)
def simulate(x0, u, ref_x, ref_u, cvar, count, lethal, offsets, n_cells, prm, states, cv_out,
             n_out, bad_out, f_out):
    """Roll out one control sequence ``u (N, 2)`` (no clamping) and return its cost.

    Fills ``states (N+1, 3)``, footprint ``cv_out``, ``n_out``, ``bad_out`` (N+1,) and the
    speed factors ``f_out (N,)`` of the action term.
    """
    n_steps = u.shape[0]
    dt = prm[P_DT]
    x = x0[0]
    y = x0[1]
    psi = x0[2]
    c = math.cos(psi)
    s = math.sin(psi)
    cv, n, bad, share = footprint_terms(x, y, psi, cvar, count, lethal, offsets, n_cells, prm)
    cost = 0.0
    for i in range(n_steps):
        states[i, 0] = x
        states[i, 1] = y
        states[i, 2] = psi
        cv_out[i] = cv
        n_out[i] = n
        bad_out[i] = bad
        f_out[i] = speed_factor(n, prm[P_N0], prm[P_W2])
        v = u[i, 0]
        w = u[i, 1]
        cost += _stage_cost(x, y, psi, v, w, i, ref_x, ref_u, cv, n, bad, share, prm)
        x, y, psi, c, s = unicycle_step(x, y, psi, c, s, v, w, dt)
        cv, n, bad, share = footprint_terms(x, y, psi, cvar, count, lethal, offsets, n_cells, prm)
    states[n_steps, 0] = x
    states[n_steps, 1] = y
    states[n_steps, 2] = psi
    cv_out[n_steps] = cv
    n_out[n_steps] = n
    bad_out[n_steps] = bad
    cost += _terminal_cost(x, y, psi, n_steps, ref_x, cv, bad, share, prm)
    return cost


@numba.njit(cache=True)
def rollout_states(x0, u, dt, states):
    """Unicycle states ``(N+1, 3)`` of controls ``u (N, 2)`` from ``x0`` (midpoint rule)."""
    x = x0[0]
    y = x0[1]
    psi = x0[2]
    c = math.cos(psi)
    s = math.sin(psi)
    states[0, 0] = x
    states[0, 1] = y
    states[0, 2] = psi
    for i in range(u.shape[0]):
        x, y, psi, c, s = unicycle_step(x, y, psi, c, s, u[i, 0], u[i, 1], dt)
        states[i + 1, 0] = x
        states[i + 1, 1] = y
        states[i + 1, 2] = psi
    return states


@numba.njit(cache=True)
def clamp_sequence(u, u_last, prm, out):
    """Clamp ``u (N, 2)`` to the limits and the rate limits starting from ``u_last``."""
    vp = u_last[0]
    wp = u_last[1]
    for i in range(u.shape[0]):
        v = _clamp(_clamp(u[i, 0], vp - prm[P_DV], vp + prm[P_DV]), prm[P_VMIN], prm[P_VMAX])
        w = _clamp(_clamp(u[i, 1], wp - prm[P_DW], wp + prm[P_DW]), -prm[P_WMAX], prm[P_WMAX])
        out[i, 0] = v
        out[i, 1] = w
        vp = v
        wp = w
    return out


# ------------------------------------------------------------------------------ reference
@numba.njit(cache=True)
def _path_point(path, cum, seg_head, s, j, heading_mode):
    """Point at arc length ``s`` on the polyline (segment hint ``j``); returns (x, y, psi, j)."""
    m = path.shape[0]
    total = cum[m - 1]
    if s >= total:
        s = total
    while j < m - 2 and cum[j + 1] < s:
        j += 1
    if m == 1:
        return path[0, 0], path[0, 1], path[0, 2], 0
    seg = cum[j + 1] - cum[j]
    t = 0.0
    if seg > 0.0:
        t = (s - cum[j]) / seg
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    x = path[j, 0] + t * (path[j + 1, 0] - path[j, 0])
    y = path[j, 1] + t * (path[j + 1, 1] - path[j, 1])
    if heading_mode == 0:
        psi = seg_head[j]
    else:
        psi = path[j, 2] + t * wrap_angle(path[j + 1, 2] - path[j, 2])
    return x, y, psi, j


@numba.njit(cache=True)
def build_reference(path, x0, n_steps, v_ref, a_brake, condition, heading_mode, cvar, count,
                    lethal, offsets, n_cells, prm, ref_x, ref_u):
    """Reference states ``ref_x (N+1, 3)`` and controls ``ref_u (N, 2)`` from a path.

    The reference starts at the point of the polyline closest to the robot and advances by
    ``v_i dt`` per step, with ``v_i = min(v_ref, sqrt(2 a_brake (L - s_i)))`` (braking to a
    stop at the path's end) times ``f(n)`` of the footprint at the reference point when
    ``condition``. ``u^r_i = (v_i, omega_i)`` is the *unconditioned* nominal command: the
    action term multiplies it by ``f(n_i)`` of the rollout. ``heading_mode`` 0 = the path's
    direction of travel, 1 = its psi column. Returns ``(s0, distance to the path, L)``.
    """
    m = path.shape[0]
    cum = np.zeros(m)
    seg_head = np.zeros(max(m - 1, 1))
    last_head = path[m - 1, 2]
    have = False
    for j in range(m - 1):
        dx = path[j + 1, 0] - path[j, 0]
        dy = path[j + 1, 1] - path[j, 1]
        d = math.sqrt(dx * dx + dy * dy)
        cum[j + 1] = cum[j] + d
        if d > 1e-12:
            last_head = math.atan2(dy, dx)
            if not have:
                for jj in range(j):
                    seg_head[jj] = last_head
                have = True
        seg_head[j] = last_head
    if not have:
        for j in range(seg_head.shape[0]):
            seg_head[j] = path[m - 1, 2]
    total = cum[m - 1]
    # closest point on the polyline
    best = math.inf
    s0 = 0.0
    j0 = 0
    if m == 1:
        dx = x0[0] - path[0, 0]
        dy = x0[1] - path[0, 1]
        best = dx * dx + dy * dy
    for j in range(m - 1):
        ax = path[j, 0]
        ay = path[j, 1]
        bx = path[j + 1, 0] - ax
        by = path[j + 1, 1] - ay
        l2 = bx * bx + by * by
        t = 0.0
        if l2 > 0.0:
            t = ((x0[0] - ax) * bx + (x0[1] - ay) * by) / l2
            if t < 0.0:
                t = 0.0
            elif t > 1.0:
                t = 1.0
        dx = x0[0] - (ax + t * bx)
        dy = x0[1] - (ay + t * by)
        d2 = dx * dx + dy * dy
        if d2 < best:
            best = d2
            s0 = cum[j] + t * (cum[j + 1] - cum[j])
            j0 = j
    dt = prm[P_DT]
    wmax = prm[P_WMAX]
    s = s0
    j = j0
    for i in range(n_steps + 1):
        px, py, ppsi, j = _path_point(path, cum, seg_head, s, j, heading_mode)
        ref_x[i, 0] = px
        ref_x[i, 1] = py
        ref_x[i, 2] = ppsi
        if i == n_steps:
            break
        rem = total - s
        if rem < 0.0:
            rem = 0.0
        v = min(v_ref, math.sqrt(2.0 * a_brake * rem))
        # nominal yaw rate: heading change over one unconditioned step
        _, _, psi_next, _ = _path_point(path, cum, seg_head, s + v * dt, j, heading_mode)
        w = _clamp(wrap_angle(psi_next - ppsi) / dt, -wmax, wmax)
        ref_u[i, 0] = v
        ref_u[i, 1] = w
        f = 1.0
        if condition:
            _, n, _, _ = footprint_terms(px, py, ppsi, cvar, count, lethal, offsets, n_cells, prm)
            f = speed_factor(n, prm[P_N0], prm[P_W2])
        s += v * f * dt
        if s > total:
            s = total
    return s0, math.sqrt(best), total
