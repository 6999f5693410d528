"""Numba kernels shared by RRT*, shortcut smoothing and the grid search (private).

All kernels take a *context* tuple built by :func:`zestnav.planning.cost.CostField.ctx`::

    ctx = (cvar, count, lethal_u8, offsets, n_cells, swept, dcache, dflag, nflag)
    prm = float64[ox, oy, res, w1, w2, kappa_b]

``dcache[k, iy, ix]`` memoizes the cost density of the footprint of heading bin ``k`` at cell
``[iy, ix]`` (``dflag`` 0 = not computed, 1 = valid, 2 = invalid: lethal or outside), lazily,
so a plan only pays for the cells it touches. Bins are folded modulo pi (the rasterized
rectangle is point-symmetric), so a segment costs exactly the same in both directions.
``nflag`` memoizes node validity (the swept footprint: valid at every heading). With the
turn-aware node check (``PlannerConfig.node_check = "turn"``) RRT* and smoothing use
:func:`turn_ok` at each waypoint instead: only the turn the path makes there must be valid.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from zestnav.planning.footprint import heading_bin

#: Two cell-boundary crossings closer than this (in segment parameter t) count as a corner.
_TIE = 1e-9


@numba.njit(cache=True, inline="always")
def fold_bin(k, n_bins):
    """Heading bin modulo pi (identical footprint cells)."""
    if n_bins % 2 == 0:
        half = n_bins // 2
        if k >= half:
            return k - half
    return k


@numba.njit(cache=True)
def _density_miss(ctx, prm, iy, ix, k):
    """Compute and memoize the density of bin k at an in-map cell (memo miss path)."""
    cvar = ctx[0]
    count = ctx[1]
    lethal = ctx[2]
    offsets = ctx[3]
    h, w = cvar.shape
    s_c = 0.0
    s_n = 0.0
    m = ctx[4][k]
    for j in range(m):
        yy = iy + offsets[k, j, 0]
        xx = ix + offsets[k, j, 1]
        if yy < 0 or yy >= h or xx < 0 or xx >= w or lethal[yy, xx] != 0:
            ctx[7][k, iy, ix] = 2
            return -1.0
        s_c += cvar[yy, xx]
        s_n += count[yy, xx]
    d = math.exp(-prm[3] * (s_c / m)) + prm[4] * math.exp(prm[5] - s_n / m)
    ctx[6][k, iy, ix] = d
    ctx[7][k, iy, ix] = 1
    return d


@numba.njit(cache=True)
def density_cell(ctx, prm, iy, ix, k):
    """Cost density of the footprint of (folded) bin k at cell [iy, ix]; -1.0 if invalid.

    Hot loops (:func:`segment_cost`) repeat this memo look-up inline: a call per sample costs
    far more than the look-up itself (reference counting of the array arguments)."""
    h, w = ctx[0].shape
    if iy < 0 or iy >= h or ix < 0 or ix >= w:
        return -1.0
    f = ctx[7][k, iy, ix]
    if f == 1:
        return ctx[6][k, iy, ix]
    if f == 2:
        return -1.0
    return _density_miss(ctx, prm, iy, ix, k)


@numba.njit(cache=True)
def node_valid_cell(ctx, iy, ix):
    """Swept footprint (all headings) at cell [iy, ix] is inside the map and not lethal."""
    lethal = ctx[2]
    swept = ctx[5]
    nflag = ctx[8]
    h, w = lethal.shape
    if iy < 0 or iy >= h or ix < 0 or ix >= w:
        return False
    f = nflag[iy, ix]
    if f == 1:
        return True
    if f == 2:
        return False
    for j in range(swept.shape[0]):
        yy = iy + swept[j, 0]
        xx = ix + swept[j, 1]
        if yy < 0 or yy >= h or xx < 0 or xx >= w or lethal[yy, xx] != 0:
            nflag[iy, ix] = 2
            return False
    nflag[iy, ix] = 1
    return True


@numba.njit(cache=True, inline="always")
def cell_of(prm, x, y):
    ix = int(math.floor((x - prm[0]) / prm[2]))
    iy = int(math.floor((y - prm[1]) / prm[2]))
    return iy, ix


@numba.njit(cache=True)
def node_valid(ctx, prm, x, y):
    """Node validity at a position: footprint valid at every heading (rotation in place)."""
    iy, ix = cell_of(prm, x, y)
    return node_valid_cell(ctx, iy, ix)


@numba.njit(cache=True)
def pose_density(ctx, prm, x, y, psi):
    """Cost density of the footprint of pose (x, y, psi); -1.0 if invalid."""
    n_bins = ctx[3].shape[0]
    iy, ix = cell_of(prm, x, y)
    return density_cell(ctx, prm, iy, ix, fold_bin(heading_bin(psi, n_bins), n_bins))


@numba.njit(cache=True)
def segment_cost(ctx, prm, ax, ay, bx, by):
    """Exact integral of the cost density along the straight segment a-b; -1.0 if invalid.

    The footprint along the segment takes the segment's heading, and the density of a point
    is that of the footprint anchored at the point's cell, so the density is piecewise
    constant over the cells the segment crosses. The segment is traversed cell by cell
    (Amanatides-Woo) and each crossed cell contributes ``density * chord length`` — the
    integral sampled at the grid resolution, without gaps: every cell the segment touches is
    checked for validity (at an exact corner crossing both side cells are checked).
    Endpoints are put in a canonical order so cost(a, b) == cost(b, a) exactly.
    """
    if bx < ax or (bx == ax and by < ay):
        ax, ay, bx, by = bx, by, ax, ay
    dx = bx - ax
    dy = by - ay
    length = math.sqrt(dx * dx + dy * dy)
    if length <= 0.0:
        return 0.0
    n_bins = ctx[3].shape[0]
    k = fold_bin(heading_bin(math.atan2(dy, dx), n_bins), n_bins)
    h, w = ctx[0].shape
    ox, oy, res = prm[0], prm[1], prm[2]
    fx = (ax - ox) / res
    fy = (ay - oy) / res
    gx = (bx - ox) / res
    gy = (by - oy) / res
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    ex = int(math.floor(gx))
    ey = int(math.floor(gy))
    ddx = gx - fx
    ddy = gy - fy
    inf = np.inf
    if ddx > 0.0:
        sx, tdx, tmx = 1, 1.0 / ddx, (ix + 1 - fx) / ddx
    elif ddx < 0.0:
        sx, tdx, tmx = -1, -1.0 / ddx, (fx - ix) / (-ddx)
    else:
        sx, tdx, tmx = 0, inf, inf
    if ddy > 0.0:
        sy, tdy, tmy = 1, 1.0 / ddy, (iy + 1 - fy) / ddy
    elif ddy < 0.0:
        sy, tdy, tmy = -1, -1.0 / ddy, (fy - iy) / (-ddy)
    else:
        sy, tdy, tmy = 0, inf, inf
    n_steps = abs(ex - ix) + abs(ey - iy) + 1
    t = 0.0
    tot = 0.0
    for _ in range(n_steps + 1):
        if iy < 0 or iy >= h or ix < 0 or ix >= w:
            return -1.0
        f = ctx[7][k, iy, ix]
        if f == 1:
            d = ctx[6][k, iy, ix]
        elif f == 2:
            return -1.0
        else:
            d = _density_miss(ctx, prm, iy, ix, k)
            if d < 0.0:
                return -1.0
        if ix == ex and iy == ey:
            tot += d * (1.0 - t)
            t = 1.0
            break
        tn = min(tmx, tmy, 1.0)
        if tn > t:
            tot += d * (tn - t)
            t = tn
        if t >= 1.0:
            break  # the segment ends on this cell's boundary
        if sx != 0 and sy != 0 and abs(tmx - tmy) <= _TIE:
            # through a cell corner: both side cells are touched (zero length); check them,
            # then step diagonally
            if density_cell(ctx, prm, iy, ix + sx, k) < 0.0 or density_cell(ctx, prm, iy + sy, ix, k) < 0.0:
                return -1.0
            ix += sx
            iy += sy
            tmx += tdx
            tmy += tdy
        elif tmx < tmy:
            ix += sx
            tmx += tdx
        else:
            iy += sy
            tmy += tdy
    if t < 1.0:
        # floating-point drift left the walk one cell short of the end cell: charge the rest
        # to the end cell (checked for validity like the others)
        if ey < 0 or ey >= h or ex < 0 or ex >= w:
            return -1.0
        d = density_cell(ctx, prm, ey, ex, k)
        if d < 0.0:
            return -1.0
        tot += d * (1.0 - t)
    return tot * length


@numba.njit(cache=True)
def rotation_ok(ctx, prm, x, y, psi_from, psi_to):
    """Rotation in place at (x, y) from psi_from to psi_to (shorter way) stays valid."""
    n_bins = ctx[3].shape[0]
    iy, ix = cell_of(prm, x, y)
    k0 = heading_bin(psi_from, n_bins)
    k1 = heading_bin(psi_to, n_bins)
    diff = (k1 - k0) % n_bins
    step = 1
    cnt = diff
    if diff > n_bins // 2:
        step = -1
        cnt = n_bins - diff
    for s in range(cnt + 1):
        k = (k0 + s * step) % n_bins
        if density_cell(ctx, prm, iy, ix, fold_bin(k, n_bins)) < 0.0:
            return False
    return True


@numba.njit(cache=True)
def turn_ok(ctx, prm, x, y, psi_in, bx, by):
    """Rotation in place at waypoint (x, y) from the incoming heading ``psi_in`` to the heading of the
    segment towards (bx, by) stays valid (the turn-aware node check, ``PlannerConfig.node_check``)."""
    if bx == x and by == y:
        return True
    return rotation_ok(ctx, prm, x, y, psi_in, math.atan2(by - y, bx - x))


@numba.njit(cache=True)
def root_edge_cost(ctx, prm, sx, sy, spsi, bx, by):
    """Cost of the first edge from the start pose: rotation in place to the segment heading
    (free, but must stay valid) then the segment; -1.0 if invalid."""
    if bx == sx and by == sy:
        return 0.0
    if not turn_ok(ctx, prm, sx, sy, spsi, bx, by):
        return -1.0
    return segment_cost(ctx, prm, sx, sy, bx, by)


@numba.njit(cache=True)
def node_valid_all(ctx):
    """Node validity of every cell, (H, W) bool."""
    h, w = ctx[0].shape
    out = np.empty((h, w), dtype=np.bool_)
    for iy in range(h):
        for ix in range(w):
            out[iy, ix] = node_valid_cell(ctx, iy, ix)
    return out


def walk_cells(fx: float, fy: float, gx: float, gy: float) -> list[tuple[int, int, float]]:
    """Cells ``(iy, ix, fraction of the length)`` crossed by the segment from ``(fx, fy)`` to
    ``(gx, gy)`` in cell units (same walk and corner rule as :func:`segment_cost`; the side
    cells at a corner get fraction 0). Python; used to precompute the grid-search moves."""
    ix, iy = math.floor(fx), math.floor(fy)
    ex, ey = math.floor(gx), math.floor(gy)
    ddx, ddy = gx - fx, gy - fy
    inf = math.inf
    if ddx > 0:
        sx, tdx, tmx = 1, 1.0 / ddx, (ix + 1 - fx) / ddx
    elif ddx < 0:
        sx, tdx, tmx = -1, -1.0 / ddx, (fx - ix) / (-ddx)
    else:
        sx, tdx, tmx = 0, inf, inf
    if ddy > 0:
        sy, tdy, tmy = 1, 1.0 / ddy, (iy + 1 - fy) / ddy
    elif ddy < 0:
        sy, tdy, tmy = -1, -1.0 / ddy, (fy - iy) / (-ddy)
    else:
        sy, tdy, tmy = 0, inf, inf
    out: list[tuple[int, int, float]] = []
    t = 0.0
    for _ in range(abs(ex - ix) + abs(ey - iy) + 2):
        if ix == ex and iy == ey:
            out.append((iy, ix, 1.0 - t))
            t = 1.0
            break
        tn = min(tmx, tmy, 1.0)
        out.append((iy, ix, max(tn - t, 0.0)))
        t = max(t, tn)
        if t >= 1.0:
            break
        if sx != 0 and sy != 0 and abs(tmx - tmy) <= _TIE:
            out.append((iy, ix + sx, 0.0))
            out.append((iy + sy, ix, 0.0))
            ix, iy, tmx, tmy = ix + sx, iy + sy, tmx + tdx, tmy + tdy
        elif tmx < tmy:
            ix, tmx = ix + sx, tmx + tdx
        else:
            iy, tmy = iy + sy, tmy + tdy
    if t < 1.0:
        out.append((ey, ex, 1.0 - t))
    return out
