"""Fast, seedable standard-normal sampling inside numba kernels.

numpy's ``Generator.standard_normal`` needs ~3 ms for the 2000 x 50 x 2 noise of one MPPI step
and numba's ``np.random.standard_normal`` ~7 ms, more than the whole rollout. Here each sample
``k`` gets its own SplitMix64 stream (seeded by hashing ``(seed, k)``), and normals come from
the 256-layer ziggurat of Marsaglia & Tsang (2000) in the 52-bit form numpy uses, so a draw
costs a few nanoseconds and sample ``k``'s noise does not depend on the loop order (the
serial and the ``prange`` kernels give identical numbers).

The tables are built once, lazily (:func:`ziggurat_tables`), never at import.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np

__all__ = [
    "ziggurat_tables",
    "splitmix_next",
    "stream_seed",
    "fill_std_normal_row",
    "fill_std_normal",
]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S8 = np.uint64(8)
_S9 = np.uint64(9)
_S11 = np.uint64(11)
_MASK8 = np.uint64(0xFF)
_ONE = np.uint64(1)
_MASK52 = np.uint64(0x000FFFFFFFFFFFFF)

_ZIG_R = 3.6541528853610088  # right edge of the base layer (256 layers)
_ZIG_INV_R = 1.0 / _ZIG_R
_ZIG_V = 0.00492867323399  # area of each layer


@lru_cache(maxsize=1)
def ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ziggurat tables ``(ki int64 (256,), wi float64 (256,), fi float64 (256,))``.

    Marsaglia & Tsang's ``zigset`` for 256 layers scaled to 52-bit integers (as numpy's
    ``random_standard_normal``): ``x = rabs * wi[idx]`` is accepted at once when
    ``rabs < ki[idx]``. Arrays are read-only and shared.
    """
    m1 = 2.0**52
    dn = _ZIG_R
    tn = dn
    vn = _ZIG_V
    q = vn / math.exp(-0.5 * dn * dn)
    ki = np.zeros(256, dtype=np.int64)
    wi = np.zeros(256, dtype=np.float64)
    fi = np.zeros(256, dtype=np.float64)
    ki[0] = int((dn / q) * m1)
    ki[1] = 0
    wi[0] = q / m1
    wi[255] = dn / m1
    fi[0] = 1.0
    fi[255] = math.exp(-0.5 * dn * dn)
    for i in range(254, 0, -1):
        dn = math.sqrt(-2.0 * math.log(vn / dn + math.exp(-0.5 * dn * dn)))
        ki[i + 1] = int((dn / tn) * m1)
        tn = dn
        fi[i] = math.exp(-0.5 * dn * dn)
        wi[i] = dn / m1
    for a in (ki, wi, fi):
        a.setflags(write=False)
    return ki, wi, fi


@numba.njit(cache=True, inline="always")
def _mix(z):
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@numba.njit(cache=True, inline="always")
def stream_seed(seed, k):
    """Initial SplitMix64 state of stream ``k`` of generator ``seed`` (both uint64)."""
    return _mix(_mix(seed + _GOLDEN) ^ (k * _MIX2 + _ONE))


@numba.njit(cache=True, inline="always")
def splitmix_next(state):
    """One SplitMix64 step: returns ``(new_state, 64 random bits)``."""
    state = state + _GOLDEN
    return state, _mix(state)


@numba.njit(cache=True, inline="always")
def _uniform01(state):
    state, r = splitmix_next(state)
    return state, float(r >> _S11) * (1.0 / 9007199254740992.0)  # [0, 1), 53 bits


@numba.njit(cache=True)
def _zig_reject(state, r, idx, x, ki, wi, fi):
    """Finish a draw that missed the rectangles: base-layer tail or wedge test, else redraw."""
    while True:
        if idx == 0:
            while True:
                state, u1 = _uniform01(state)
                state, u2 = _uniform01(state)
                xx = -_ZIG_INV_R * math.log1p(-u1)
                yy = -math.log1p(-u2)
                if yy + yy > xx * xx:
                    if ((r >> _S8) & _ONE) == _ONE:
                        return state, -(_ZIG_R + xx)
                    return state, _ZIG_R + xx
        state, u = _uniform01(state)
        if (fi[idx - 1] - fi[idx]) * u + fi[idx] < math.exp(-0.5 * x * x):
            return state, x
        # rejected: a new draw
        state, r = splitmix_next(state)
        idx = np.int64(r & _MASK8)
        rabs = np.int64((r >> _S9) & _MASK52)
        x = float(rabs) * wi[idx]
        if ((r >> _S8) & _ONE) == _ONE:
            x = -x
        if rabs < ki[idx]:
            return state, x


@numba.njit(cache=True)
def fill_std_normal_row(buf, state, ki, wi, fi):
    """Fill the 1-D array ``buf`` with N(0, 1) draws from the stream ``state``; returns the new state.

    ~3.5 ns per draw (the ziggurat's fast path inline, the ~1 % rest out of line: a per-draw
    helper returning ``(state, value)`` measured ~45 ns, the tuple return defeats inlining).
    """
    for j in range(buf.shape[0]):
        state, r = splitmix_next(state)
        idx = np.int64(r & _MASK8)
        rabs = np.int64((r >> _S9) & _MASK52)
        x = float(rabs) * wi[idx]
        if ((r >> _S8) & _ONE) == _ONE:
            x = -x
        if rabs < ki[idx]:
            buf[j] = x
        else:
            state, buf[j] = _zig_reject(state, r, idx, x, ki, wi, fi)
    return state


@numba.njit(cache=True)
def fill_std_normal(out, seed, ki, wi, fi):
    """Fill a 2-D array ``out (K, L)`` with N(0, 1): row ``k`` from stream ``(seed, k)``.

    Row ``k`` equals the noise the MPPI kernel draws for sample ``k`` (entries ``2 i`` and
    ``2 i + 1`` = the unit noise of ``v`` and ``omega`` at step ``i``) when ``L = 2 N``.
    """
    s64 = np.uint64(seed)
    for k in range(out.shape[0]):
        state = stream_seed(s64, np.uint64(k))
        fill_std_normal_row(out[k], state, ki, wi, fi)
    return out
