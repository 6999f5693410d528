"""Brute-force references for the voxel map tests (not a test module)."""

from __future__ import annotations

import math

import numpy as np


def ref_ray_voxels(o, p):
    """Voxels (voxel units, floor convention) the segment o->p touches, minus the end voxel.

    Samples the segment at t = 0, at every plane crossing, and half-way between consecutive
    crossings, so every half-open voxel the segment meets is found (exact up to round-off).
    """
    o = np.asarray(o, float)
    p = np.asarray(p, float)
    d = p - o
    ts = [0.0, 1.0]
    for ax in range(3):
        if d[ax] == 0:
            continue
        a, b = sorted((o[ax], p[ax]))
        for k in range(math.floor(a), math.floor(b) + 2):
            with np.errstate(over="ignore"):  # a subnormal d[ax] gives t = inf, outside (0, 1)
                t = (k - o[ax]) / d[ax]
            if 0.0 < t < 1.0:
                ts.append(t)
    ts = np.unique(ts)
    samples = list(ts) + list((ts[1:] + ts[:-1]) / 2)
    cells = {tuple(np.floor(o + t * d).astype(int)) for t in samples}
    cells.add(tuple(np.floor(o).astype(int)))
    cells.discard(tuple(np.floor(p).astype(int)))
    return cells


def ref_scan_counts(points, origin, res, max_range):
    """OctoMap-semantics expected (hit set, free set) for one scan, voxel index tuples."""
    points = np.asarray(points, float)
    origin = np.asarray(origin, float)
    hits, free = set(), set()
    for p in points:
        d = p - origin
        r = float(np.linalg.norm(d))
        if r <= max_range:
            hits.add(tuple(np.floor(p / res).astype(int)))
            end = p
        else:
            end = origin + d * (max_range / r)
        free |= ref_ray_voxels(origin / res, end / res)
    return hits, free - hits


def segment_box_overlap(o, p, cell, shrink=0.0):
    """Length (in t) of the segment o->p inside the box ``cell + [shrink, 1 - shrink]^3``.

    A negative shrink grows the box; returns -inf when they do not meet.
    """
    o = np.asarray(o, float)
    d = np.asarray(p, float) - o
    t0, t1 = 0.0, 1.0
    for ax in range(3):
        lo, hi = cell[ax] + shrink, cell[ax] + 1 - shrink
        if d[ax] == 0.0:
            if not (lo <= o[ax] <= hi):
                return -np.inf
            continue
        ta, tb = (lo - o[ax]) / d[ax], (hi - o[ax]) / d[ax]
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
    return t1 - t0
