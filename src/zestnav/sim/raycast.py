"""Numba ray casting against a 2.5-D heightfield (shared by the camera renderer and the LiDAR).

The world is a grid of columns: cell ``[iy, ix]`` is solid from the ground plane z = 0 up to
``heights[iy, ix]`` (flat cells have height 0, so the ground plane is the top of every flat
column). A ray is traversed cell by cell with the Amanatides–Woo DDA over its xy projection;
inside a cell the ray hits the column if its height at the cell's entry is below the column top
(a side face) or it descends below the top before leaving the cell (the top face).

Conventions: outside the heightfield there is nothing (a miss). The cell that contains the ray
origin is skipped when the origin lies inside its column (a sensor standing in tall grass is
not blinded by the grass stalks at its own position).

Faces: 0 = miss, 1 = top (or ground), 2 = side face crossed along x, 3 = side face along y.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

__all__ = ["cast_ray", "cast_ray_simple", "cast_rays", "block_max", "BLOCK"]

#: Cells per side of the coarse max-height blocks used to skip empty space.
BLOCK = 8

_EPS = 1e-9


@nb.njit(cache=True, nogil=True, error_model="numpy")
def cast_ray_simple(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float,
                    heights: NDArray[np.float64], x0: float, y0: float, res: float,
                    max_t: float, hmax: float) -> tuple[float, int, int, int]:
    """Cast one ray ``o + t d`` (``d`` unit) against the heightfield, cell by cell.

    The reference implementation; :func:`cast_ray` gives the same answers faster.

    Parameters
    ----------
    ox, oy, oz : float
        Ray origin in the map frame, metres.
    dx, dy, dz : float
        Unit direction.
    heights : (H, W) float64
        Column heights, metres (>= 0).
    x0, y0 : float
        Map-frame outer corner of cell [0, 0]; ``res`` the cell size.
    max_t : float
        Largest range considered, metres.
    hmax : float
        ``heights.max()`` (passed in so that it is computed once per image/scan).

    Returns
    -------
    t, iy, ix, face
        Range along the ray (``inf`` on a miss), the hit cell and the face code.
    """
    H, W = heights.shape
    t0, t1, face0 = _clip_ray(ox, oy, oz, dx, dy, dz, x0, y0, x0 + W * res, y0 + H * res, max_t, hmax)
    if t0 > t1:
        return math.inf, -1, -1, 0
    return _fine(ox, oy, oz, dx, dy, dz, heights, x0, y0, res, t0, t1, face0, face0 == -1, 0, H - 1, 0, W - 1)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def cast_rays(origin: NDArray[np.float64], dirs: NDArray[np.float64], heights: NDArray[np.float64],
              coarse: NDArray[np.float64], x0: float, y0: float, res: float,
              max_t: float) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Cast ``(N, 3)`` unit directions from one origin; returns ``t (N,)``, ``iy, ix, face (N,)``."""
    n = dirs.shape[0]
    hmax = heights.max()
    t = np.empty(n)
    iy = np.empty(n, np.int64)
    ix = np.empty(n, np.int64)
    face = np.empty(n, np.int64)
    for k in range(n):
        t[k], iy[k], ix[k], face[k] = cast_ray(origin[0], origin[1], origin[2], dirs[k, 0], dirs[k, 1],
                                               dirs[k, 2], heights, coarse, x0, y0, res, max_t, hmax)
    return t, iy, ix, face


def block_max(heights: NDArray[np.float64], block: int = BLOCK) -> NDArray[np.float64]:
    """Max column height of each ``block x block`` group of cells (edge blocks may be partial)."""
    h, w = heights.shape
    hc, wc = -(-h // block), -(-w // block)
    padded = np.zeros((hc * block, wc * block))
    padded[:h, :w] = heights
    return np.ascontiguousarray(padded.reshape(hc, block, wc, block).max(axis=(1, 3)))


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _clip_ray(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, x0: float, y0: float,
              x1: float, y1: float, max_t: float, hmax: float) -> tuple[float, float, int]:
    """Clip the ray to the box ``[x0, x1) x [y0, y1) x [0, hmax]`` and ``t <= max_t``.

    Returns ``(t0, t1, face0)``: the ray's part inside the box (``t0 > t1``: a miss) and the
    face it enters by (-1: the origin lies inside the xy extent, 1: the top, 2/3: a side along
    x/y). Shared by :func:`cast_ray_simple` and :func:`cast_ray`.
    """
    t0 = 0.0
    t1 = max_t
    face0 = -1  # -1: origin inside the map's xy extent
    # slabs in x and y
    if abs(dx) < _EPS:
        if ox < x0 or ox >= x1:
            return math.inf, -math.inf, 0
    else:
        ta = (x0 - ox) / dx
        tb = (x1 - ox) / dx
        if ta > tb:
            ta, tb = tb, ta
        if ta > t0:
            t0 = ta
            face0 = 2
        if tb < t1:
            t1 = tb
    if abs(dy) < _EPS:
        if oy < y0 or oy >= y1:
            return math.inf, -math.inf, 0
    else:
        ta = (y0 - oy) / dy
        tb = (y1 - oy) / dy
        if ta > tb:
            ta, tb = tb, ta
        if ta > t0:
            t0 = ta
            face0 = 3
        if tb < t1:
            t1 = tb
    # vertical band [0, hmax]
    if dz < -_EPS:
        tg = -oz / dz  # ground plane
        if tg < 0.0:
            return math.inf, -math.inf, 0
        if tg + 1e-6 < t1:
            t1 = tg + 1e-6
        if oz > hmax:
            ttop = (hmax - oz) / dz
            if ttop > t0:
                t0 = ttop
                face0 = 1
    elif dz > _EPS:
        if oz > hmax:
            return math.inf, -math.inf, 0
        ttop = (hmax - oz) / dz
        if ttop < t1:
            t1 = ttop
    else:
        if oz > hmax or oz < 0.0:
            return math.inf, -math.inf, 0
    return t0, t1, face0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _cell_setup(o: float, d: float, lo: float, i: int, res: float) -> tuple[int, float, float]:
    """DDA step, first boundary t and t per cell along one axis."""
    if d > _EPS:
        return 1, (lo + (i + 1) * res - o) / d, res / d
    if d < -_EPS:
        return -1, (lo + i * res - o) / d, -res / d
    return 0, math.inf, math.inf


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _fine(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, heights: NDArray[np.float64],
          x0: float, y0: float, res: float, t_a: float, t_b: float, face_in: int, skip_origin: bool,
          iy_lo: int, iy_hi: int, ix_lo: int, ix_hi: int) -> tuple[float, int, int, int]:
    """Cell-by-cell traversal of ``[t_a, t_b]`` inside the index box; face 0 = no hit there."""
    ix = int(math.floor((ox + dx * t_a - x0) / res))
    iy = int(math.floor((oy + dy * t_a - y0) / res))
    ix = min(max(ix, ix_lo), ix_hi)
    iy = min(max(iy, iy_lo), iy_hi)
    sx, tmx, tdx = _cell_setup(ox, dx, x0, ix, res)
    sy, tmy, tdy = _cell_setup(oy, dy, y0, iy, res)
    t_in = t_a
    face = face_in
    first = True
    while True:
        t_out = tmx if tmx < tmy else tmy
        if t_out > t_b:
            t_out = t_b
        h = heights[iy, ix]
        if not (first and skip_origin and oz <= h):
            if oz + dz * t_in <= h:
                if face == -1 or face == 1:
                    return t_in, iy, ix, 1
                return t_in, iy, ix, face
            if dz < 0.0 and oz + dz * t_out <= h:
                t_hit = (h - oz) / dz
                if t_hit < t_in:
                    t_hit = t_in
                return t_hit, iy, ix, 1
        first = False
        if t_out >= t_b:
            return math.inf, -1, -1, 0
        if tmx < tmy:
            ix += sx
            t_in = tmx
            tmx += tdx
            face = 2
        else:
            iy += sy
            t_in = tmy
            tmy += tdy
            face = 3
        if ix < ix_lo or ix > ix_hi or iy < iy_lo or iy > iy_hi:
            return math.inf, -1, -1, 0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def cast_ray(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float,
             heights: NDArray[np.float64], coarse: NDArray[np.float64], x0: float, y0: float, res: float,
             max_t: float, hmax: float) -> tuple[float, int, int, int]:
    """Cast one ray ``o + t d`` (``d`` unit) against the heightfield, skipping empty blocks.

    Same parameters and results as :func:`cast_ray_simple`, plus ``coarse`` =
    :func:`block_max` of ``heights`` (block size :data:`BLOCK`): a two-level DDA walks the
    coarse blocks and descends to cells only where the ray comes down to a block's tallest
    column.
    """
    H, W = heights.shape
    t0, t1, face0 = _clip_ray(ox, oy, oz, dx, dy, dz, x0, y0, x0 + W * res, y0 + H * res, max_t, hmax)
    if t0 > t1:
        return math.inf, -1, -1, 0
    B = BLOCK
    cres = res * B
    HC, WC = coarse.shape
    cx = int(math.floor((ox + dx * t0 - x0) / cres))
    cy = int(math.floor((oy + dy * t0 - y0) / cres))
    cx = min(max(cx, 0), WC - 1)
    cy = min(max(cy, 0), HC - 1)
    sx, tmx, tdx = _cell_setup(ox, dx, x0, cx, cres)
    sy, tmy, tdy = _cell_setup(oy, dy, y0, cy, cres)
    t_in = t0
    face = face0
    first = True
    while True:
        t_out = tmx if tmx < tmy else tmy
        if t_out > t1:
            t_out = t1
        hb = coarse[cy, cx]
        zmin = oz + dz * (t_out if dz < 0.0 else t_in)
        if zmin <= hb or (first and face0 == -1):
            t, iy, ix, f = _fine(ox, oy, oz, dx, dy, dz, heights, x0, y0, res, t_in, t_out, face,
                                 first and face0 == -1, cy * B, min(H, cy * B + B) - 1, cx * B,
                                 min(W, cx * B + B) - 1)
            if f != 0:
                return t, iy, ix, f
        first = False
        if t_out >= t1:
            return math.inf, -1, -1, 0
        if tmx < tmy:
            cx += sx
            t_in = tmx
            tmx += tdx
            face = 2
        else:
            cy += sy
            t_in = tmy
            tmy += tdy
            face = 3
        if cx < 0 or cx >= WC or cy < 0 or cy >= HC:
            return math.inf, -1, -1, 0
