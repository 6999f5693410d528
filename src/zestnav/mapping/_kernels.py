"""Numba kernels of the sparse voxel map: key packing, open-addressing hash, 3-D DDA.

Internal module; :class:`zestnav.mapping.voxel_map.VoxelMap` is the public face.

Voxel ``(ix, iy, iz)`` covers ``[ix r, (ix + 1) r) x [iy r, (iy + 1) r) x [iz r, (iz + 1) r)``
with ``r`` the resolution (the OctoMap convention ``floor(coord / r)``, map origin at 0).

Keys
    ``key = (ix + 2^20) << 42 | (iy + 2^20) << 21 | (iz + 2^20)``: 21 bits per axis, so each
    index must lie in ``[-2^20, 2^20 - 1]`` (±104 km at 0.1 m). Keys are non-negative int64;
    ``-1`` marks an empty hash bucket.

Hash
    Linear probing over a power-of-two table ``table_key`` / ``table_slot`` (bucket -> slot
    index into the dense per-voxel arrays). Fibonacci hashing of the key. The Python side
    grows the table (load factor <= 1/2) and the slot arrays *before* a kernel runs, so
    kernels never reallocate.

DDA
    Amanatides & Woo (1987), "A fast voxel traversal algorithm for ray tracing", in voxel
    units. Each step moves exactly one axis one voxel towards the end voxel and an axis that
    has reached the end voxel's index is frozen, so after exactly ``N = |de_x|+|de_y|+|de_z|``
    steps the walk stands on the end voxel: round-off can never make it overshoot or loop.
    The start voxel and the ``N - 1`` voxels in between are emitted; the end voxel is not
    (it is the hit, as in OctoMap's ``computeRayKeys``). At exact ties (a ray through an
    edge or corner) the lower axis steps first.
"""

from __future__ import annotations

import math

import numba
import numpy as np

KEY_BITS = 21
KEY_OFFSET = 1 << 20
KEY_FIELD_MASK = (1 << KEY_BITS) - 1
#: Largest |voxel index| that packs (inclusive bounds: [-KEY_OFFSET, KEY_OFFSET - 1]).
INDEX_MIN = -KEY_OFFSET
INDEX_MAX = KEY_OFFSET - 1
EMPTY = -1

_HASH_MUL = np.uint64(0x9E3779B97F4A7C15)


@numba.njit(cache=True, inline="always")
def pack_key(ix, iy, iz):
    """Voxel indices -> packed non-negative int64 key."""
    return ((np.int64(ix) + KEY_OFFSET) << 42) | ((np.int64(iy) + KEY_OFFSET) << 21) | (
        np.int64(iz) + KEY_OFFSET
    )


def pack_keys(idx: np.ndarray) -> np.ndarray:
    """Vectorized :func:`pack_key` for an ``(N, 3)`` int64 array (numpy, no jit)."""
    idx = idx.astype(np.int64, copy=False)
    return ((idx[:, 0] + KEY_OFFSET) << 42) | ((idx[:, 1] + KEY_OFFSET) << 21) | (idx[:, 2] + KEY_OFFSET)


def unpack_keys(keys: np.ndarray) -> np.ndarray:
    """Packed keys ``(N,)`` -> voxel indices ``(N, 3)`` int64 (numpy, no jit)."""
    keys = keys.astype(np.int64, copy=False)
    out = np.empty((keys.shape[0], 3), dtype=np.int64)
    out[:, 0] = ((keys >> 42) & KEY_FIELD_MASK) - KEY_OFFSET
    out[:, 1] = ((keys >> 21) & KEY_FIELD_MASK) - KEY_OFFSET
    out[:, 2] = (keys & KEY_FIELD_MASK) - KEY_OFFSET
    return out


@numba.njit(cache=True, inline="always")
def _bucket(key, shift):
    return np.int64((np.uint64(key) * _HASH_MUL) >> np.uint64(shift))


@numba.njit(cache=True, inline="always")
def find_or_insert(key, table_key, table_slot, shift, slot_key, alpha, beta, nig_idx, stamp, n_used,
                   alpha0, beta0):
    """Slot of ``key``; a new slot (prior counts, no NIG) if absent. Returns (slot, is_new)."""
    mask = table_key.shape[0] - 1
    h = _bucket(key, shift)
    while True:
        k = table_key[h]
        if k == key:
            return table_slot[h], False
        if k == EMPTY:
            s = n_used[0]
            n_used[0] = s + 1
            table_key[h] = key
            table_slot[h] = s
            slot_key[s] = key
            alpha[s] = alpha0
            beta[s] = beta0
            nig_idx[s] = -1
            stamp[s] = 0
            return s, True
        h = (h + 1) & mask


@numba.njit(cache=True)
def lookup_keys(keys, table_key, table_slot, shift):
    """Slot of each key, ``-1`` where absent."""
    mask = table_key.shape[0] - 1
    out = np.empty(keys.shape[0], dtype=np.int64)
    for i in range(keys.shape[0]):
        key = keys[i]
        h = _bucket(key, shift)
        res = -1
        while True:
            k = table_key[h]
            if k == key:
                res = table_slot[h]
                break
            if k == EMPTY:
                break
            h = (h + 1) & mask
        out[i] = res
    return out


@numba.njit(cache=True)
def rehash(slot_key, n_used, table_key, table_slot, shift):
    """Fill an empty table (all ``EMPTY``) with the first ``n_used`` slots."""
    mask = table_key.shape[0] - 1
    for s in range(n_used):
        key = slot_key[s]
        h = _bucket(key, shift)
        while table_key[h] != EMPTY:
            h = (h + 1) & mask
        table_key[h] = key
        table_slot[h] = s


@numba.njit(cache=True)
def slots_for_keys(keys, table_key, table_slot, shift, slot_key, alpha, beta, nig_idx, stamp, n_used,
                   alpha0, beta0):
    """Find or create the slot of each key; returns (slots, number of new voxels)."""
    out = np.empty(keys.shape[0], dtype=np.int64)
    n_new = 0
    for i in range(keys.shape[0]):
        s, new = find_or_insert(keys[i], table_key, table_slot, shift, slot_key, alpha, beta, nig_idx,
                                stamp, n_used, alpha0, beta0)
        out[i] = s
        if new:
            n_new += 1
    return out, n_new


# ----------------------------------------------------------------------------- DDA
@numba.njit(cache=True, inline="always")
def dda(o0, o1, o2, p0, p1, p2, buf):
    """Amanatides-Woo walk from ``o`` to ``p`` (voxel units); writes voxels into ``buf``.

    Emits the start voxel ``floor(o)`` and every voxel up to, *excluding*, the end voxel
    ``floor(p)``. ``buf`` must have at least ``N = sum |floor(p) - floor(o)|`` rows.

    Returns
    -------
    int
        ``N``, the number of rows written (0 when ``o`` and ``p`` share a voxel).
    """
    s0 = np.int64(math.floor(o0))
    s1 = np.int64(math.floor(o1))
    s2 = np.int64(math.floor(o2))
    e0 = np.int64(math.floor(p0))
    e1 = np.int64(math.floor(p1))
    e2 = np.int64(math.floor(p2))
    r0 = abs(e0 - s0)
    r1 = abs(e1 - s1)
    r2 = abs(e2 - s2)
    n = r0 + r1 + r2
    if n == 0:
        return 0
    inf = np.inf
    d0 = p0 - o0
    d1 = p1 - o1
    d2 = p2 - o2
    # axis 0
    if e0 > s0:
        st0 = 1
        tm0 = (s0 + 1.0 - o0) / d0
        td0 = 1.0 / d0
    elif e0 < s0:
        st0 = -1
        tm0 = (o0 - s0) / (-d0)
        td0 = -1.0 / d0
    else:
        st0 = 0
        tm0 = inf
        td0 = inf
    # axis 1
    if e1 > s1:
        st1 = 1
        tm1 = (s1 + 1.0 - o1) / d1
        td1 = 1.0 / d1
    elif e1 < s1:
        st1 = -1
        tm1 = (o1 - s1) / (-d1)
        td1 = -1.0 / d1
    else:
        st1 = 0
        tm1 = inf
        td1 = inf
    # axis 2
    if e2 > s2:
        st2 = 1
        tm2 = (s2 + 1.0 - o2) / d2
        td2 = 1.0 / d2
    elif e2 < s2:
        st2 = -1
        tm2 = (o2 - s2) / (-d2)
        td2 = -1.0 / d2
    else:
        st2 = 0
        tm2 = inf
        td2 = inf
    c0 = s0
    c1 = s1
    c2 = s2
    for k in range(n):
        buf[k, 0] = c0
        buf[k, 1] = c1
        buf[k, 2] = c2
        if tm0 <= tm1 and tm0 <= tm2:
            c0 += st0
            r0 -= 1
            tm0 = inf if r0 == 0 else tm0 + td0
        elif tm1 <= tm2:
            c1 += st1
            r1 -= 1
            tm1 = inf if r1 == 0 else tm1 + td1
        else:
            c2 += st2
            r2 -= 1
            tm2 = inf if r2 == 0 else tm2 + td2
    return n


@numba.njit(cache=True)
def ray_voxels(o, p):
    """All voxels a single ray passes (excluding the end voxel), ``(N, 3)`` int64, voxel units."""
    n = (abs(np.int64(math.floor(p[0])) - np.int64(math.floor(o[0])))
         + abs(np.int64(math.floor(p[1])) - np.int64(math.floor(o[1])))
         + abs(np.int64(math.floor(p[2])) - np.int64(math.floor(o[2]))))
    buf = np.empty((n, 3), dtype=np.int64)
    dda(o[0], o[1], o[2], p[0], p[1], p[2], buf)
    return buf


@numba.njit(cache=True)
def max_ray_steps(o, ends):
    """Largest and total DDA step count over rays ``o -> ends[i]`` (voxel units)."""
    s0 = np.int64(math.floor(o[0]))
    s1 = np.int64(math.floor(o[1]))
    s2 = np.int64(math.floor(o[2]))
    mx = 0
    tot = 0
    for i in range(ends.shape[0]):
        n = (abs(np.int64(math.floor(ends[i, 0])) - s0) + abs(np.int64(math.floor(ends[i, 1])) - s1)
             + abs(np.int64(math.floor(ends[i, 2])) - s2))
        tot += n
        if n > mx:
            mx = n
    return mx, tot


# ----------------------------------------------------------------------------- scan insertion
@numba.njit(cache=True)
def collect_scan_dense(o, ends, hit, lo, dims, max_steps, list_cap):
    """Distinct hit and free voxels of one scan, via a dense scratch box.

    Parameters
    ----------
    o : (3,) float64
        Sensor origin, voxel units.
    ends : (N, 3) float64
        Ray ends (already clipped to max range), voxel units.
    hit : (N,) bool
        Whether the ray ends in a hit (inside max range).
    lo, dims : (3,) int64
        Scratch box: lowest voxel index and size per axis; it must contain every voxel.
    max_steps : int
        Longest ray in DDA steps (buffer size).
    list_cap : int
        Capacity of the free list (>= number of distinct free voxels).

    Returns
    -------
    hit_cells, free_cells : int64 arrays
        Linear scratch indices, each voxel at most once, hits first: a voxel that is hit by any
        ray of the scan is never also counted free (occupied wins, as OctoMap).
    """
    d1 = dims[1]
    d2 = dims[2]
    scratch = np.zeros(dims[0] * d1 * d2, dtype=np.uint8)
    n = ends.shape[0]
    hit_cells = np.empty(n, dtype=np.int64)
    nh = 0
    for i in range(n):
        if hit[i]:
            ix = np.int64(math.floor(ends[i, 0])) - lo[0]
            iy = np.int64(math.floor(ends[i, 1])) - lo[1]
            iz = np.int64(math.floor(ends[i, 2])) - lo[2]
            idx = (ix * d1 + iy) * d2 + iz
            if scratch[idx] == 0:
                scratch[idx] = 2
                hit_cells[nh] = idx
                nh += 1
    free_cells = np.empty(list_cap, dtype=np.int64)
    nf = 0
    buf = np.empty((max(max_steps, 1), 3), dtype=np.int64)
    for i in range(n):
        m = dda(o[0], o[1], o[2], ends[i, 0], ends[i, 1], ends[i, 2], buf)
        for k in range(m):
            idx = ((buf[k, 0] - lo[0]) * d1 + (buf[k, 1] - lo[1])) * d2 + (buf[k, 2] - lo[2])
            if scratch[idx] == 0:
                scratch[idx] = 1
                free_cells[nf] = idx
                nf += 1
    return hit_cells[:nh], free_cells[:nf]


@numba.njit(cache=True)
def apply_cells(cells, lo, dims, is_hit, table_key, table_slot, shift, slot_key, alpha, beta, nig_idx,
                stamp, n_used, alpha0, beta0):
    """Add one hit (alpha) or one pass (beta) to each scratch cell's voxel. Returns #new voxels.

    The cells are first bucket-sorted by the high bits of their hash bucket (a two-pass
    counting sort into <= 4096 bins), so the hash table is swept in address order instead
    of being hit at random: far fewer cache misses on big scans.
    """
    d1 = dims[1]
    d2 = dims[2]
    n = cells.shape[0]
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        idx = cells[i]
        iz = idx % d2
        t = idx // d2
        iy = t % d1
        ix = t // d1
        keys[i] = pack_key(ix + lo[0], iy + lo[1], iz + lo[2])
    log2cap = 64 - shift
    bin_shift = max(log2cap - 12, 0)
    n_bins = 1 << (log2cap - bin_shift)
    counts = np.zeros(n_bins + 1, dtype=np.int64)
    bins = np.empty(n, dtype=np.int64)
    for i in range(n):
        b = _bucket(keys[i], shift) >> bin_shift
        bins[i] = b
        counts[b + 1] += 1
    for b in range(n_bins):
        counts[b + 1] += counts[b]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        b = bins[i]
        order[counts[b]] = i
        counts[b] += 1
    n_new = 0
    for j in range(n):
        key = keys[order[j]]
        s, new = find_or_insert(key, table_key, table_slot, shift, slot_key, alpha, beta, nig_idx, stamp,
                                n_used, alpha0, beta0)
        if new:
            n_new += 1
        if is_hit:
            alpha[s] += 1.0
        else:
            beta[s] += 1.0
    return n_new


@numba.njit(cache=True)
def apply_hits_stamped(ends, hit, scan_id, table_key, table_slot, shift, slot_key, alpha, beta, nig_idx,
                       stamp, n_used, alpha0, beta0):
    """Hash-only path, pass 1: alpha += 1 once per distinct hit voxel; stamps it with scan_id.

    Returns (number of distinct hit voxels, number of new voxels)."""
    nh = 0
    n_new = 0
    for i in range(ends.shape[0]):
        if not hit[i]:
            continue
        key = pack_key(np.int64(math.floor(ends[i, 0])), np.int64(math.floor(ends[i, 1])),
                       np.int64(math.floor(ends[i, 2])))
        s, new = find_or_insert(key, table_key, table_slot, shift, slot_key, alpha, beta, nig_idx, stamp,
                                n_used, alpha0, beta0)
        if new:
            n_new += 1
        if stamp[s] != scan_id:
            stamp[s] = scan_id
            alpha[s] += 1.0
            nh += 1
    return nh, n_new


@numba.njit(cache=True)
def apply_free_stamped(o, ends, first, last, scan_id, max_steps, table_key, table_slot, shift, slot_key,
                       alpha, beta, nig_idx, stamp, n_used, alpha0, beta0):
    """Hash-only path, pass 2 over rays ``first:last``: beta += 1 once per voxel not yet stamped.

    Returns (number of distinct free voxels, number of new voxels)."""
    nf = 0
    n_new = 0
    buf = np.empty((max(max_steps, 1), 3), dtype=np.int64)
    for i in range(first, last):
        m = dda(o[0], o[1], o[2], ends[i, 0], ends[i, 1], ends[i, 2], buf)
        for k in range(m):
            key = pack_key(buf[k, 0], buf[k, 1], buf[k, 2])
            s, new = find_or_insert(key, table_key, table_slot, shift, slot_key, alpha, beta, nig_idx,
                                    stamp, n_used, alpha0, beta0)
            if new:
                n_new += 1
            if stamp[s] != scan_id:
                stamp[s] = scan_id
                beta[s] += 1.0
                nf += 1
    return nf, n_new


# ----------------------------------------------------------------------------- extraction
@numba.njit(cache=True)
def column_extent(slot_key, n_used):
    """``(ix_min, ix_max, iy_min, iy_max)`` over the first ``n_used`` slots (n_used > 0)."""
    ix_min = np.int64(1) << 40
    iy_min = ix_min
    ix_max = -ix_min
    iy_max = -ix_min
    for s in range(n_used):
        key = slot_key[s]
        ix = ((key >> 42) & KEY_FIELD_MASK) - KEY_OFFSET
        iy = ((key >> 21) & KEY_FIELD_MASK) - KEY_OFFSET
        ix_min = min(ix_min, ix)
        ix_max = max(ix_max, ix)
        iy_min = min(iy_min, iy)
        iy_max = max(iy_max, iy)
    return ix_min, ix_max, iy_min, iy_max


@numba.njit(cache=True)
def pillar_reduce_arrays(cx, cy, iz, p_occ, n_obs, gamma, w, h, iz_lo, iz_hi, iz_obs, occ_thr, min_obs,
                         iz_above_hi, lab_thr, lab_max_gamma):
    """Per-column reductions of pillar compression over voxel arrays (one pass).

    ``cx, cy`` are column indices relative to the window; voxels outside the window or the
    layers ``[iz_lo, max(iz_hi, iz_above_hi)]`` are skipped. Voxels in ``[iz_lo, iz_hi]`` form
    the band; those in ``(iz_hi, iz_above_hi]`` (none when ``iz_above_hi <= iz_hi``) only feed
    the above-band reductions. A voxel is *labelled* when ``n_obs > 0`` (more than 1e-9). The
    inputs are not modified.

    Returns
    -------
    occ : (h*w,) float64
        Max ``p_occ`` over voxels in the obstacle band (``iz >= iz_obs``) with fewer than
        ``min_obs`` observations; 0 if none.
    top_iz : (h*w,) int64
        Highest ``iz`` among occupied voxels (``p_occ > occ_thr``; a labelled voxel of the obstacle band,
        ``iz >= iz_obs``, also when ``p_occ > lab_thr`` and ``gamma <= lab_max_gamma``), ``INDEX_MIN - 1`` if
        none.
    known : (h*w,) bool
        The column's band holds at least one voxel.
    cand_col, cand_idx : (m,) int64
        Column and voxel index of every CVaR candidate (occupied as for ``top_iz``, ``n_obs > 0``), in
        input order.
    above_iz : (h*w,) int64
        Highest ``iz`` among occupied voxels in ``(iz_hi, iz_above_hi]``, ``INDEX_MIN - 1`` if none.
    above_gamma : (h*w,) float64
        Lowest ``gamma`` among labelled voxels (occupied or free) in ``(iz_hi, iz_above_hi]``,
        NaN if none is labelled.
    """
    n_cols = w * h
    occ = np.zeros(n_cols)
    top_iz = np.full(n_cols, INDEX_MIN - 1, dtype=np.int64)
    above_iz = np.full(n_cols, INDEX_MIN - 1, dtype=np.int64)
    above_gamma = np.full(n_cols, np.nan)
    known = np.zeros(n_cols, dtype=np.bool_)
    n = cx.shape[0]
    cand_col = np.empty(n, dtype=np.int64)
    cand_idx = np.empty(n, dtype=np.int64)
    m = 0
    iz_max = max(iz_hi, iz_above_hi)
    for i in range(n):
        x = cx[i]
        y = cy[i]
        z = iz[i]
        if x < 0 or x >= w or y < 0 or y >= h or z < iz_lo or z > iz_max:
            continue
        c = y * w + x
        p = p_occ[i]
        cnt = n_obs[i]
        if z > iz_hi:
            if p > occ_thr and z > above_iz[c]:
                above_iz[c] = z
            if cnt > 1e-9:
                g = gamma[i]
                if not (g >= above_gamma[c]):  # NaN (none yet) or lower
                    above_gamma[c] = g
            continue
        known[c] = True
        labelled = cnt > 1e-9
        # a labelled voxel of the obstacle band holds a surface the camera saw: a face filling part of it
        # mixes hits with the passes of rays through the rest (lab_thr <= occ_thr); lab_max_gamma keeps it to
        # what the answers call an obstacle
        if p > occ_thr or (labelled and z >= iz_obs and p > lab_thr and gamma[i] <= lab_max_gamma):
            if z > top_iz[c]:
                top_iz[c] = z
            if labelled:
                cand_col[m] = c
                cand_idx[m] = i
                m += 1
        if z >= iz_obs and cnt < min_obs and p > occ[c]:
            occ[c] = p
    return occ, top_iz, known, cand_col[:m], cand_idx[:m], above_iz, above_gamma


@numba.njit(cache=True)
def pillar_reduce_slots(slot_key, n_used, alpha, beta, nig_idx, nig_gamma, nig_kappa, kappa0, ix0, iy0, w, h, iz_lo,
                        iz_hi, iz_obs, occ_thr, min_obs, iz_above_hi, lab_thr, lab_max_gamma):
    """:func:`pillar_reduce_arrays` straight from the map's storage (no intermediate arrays).

    ``cand_idx`` holds NIG row indices (into the map's NIG arrays) instead of voxel indices;
    ``p_occ = alpha / (alpha + beta)``, ``n_obs = kappa - kappa0`` (0 without NIG row) and
    ``gamma`` come from the slots. The above-band reductions, as in the reference:
    ``above_iz``, the highest occupied layer in ``(iz_hi, iz_above_hi]`` per column
    (``INDEX_MIN - 1`` where none; none at all when ``iz_above_hi <= iz_hi``), for the
    navigator's occluded-solid cue; and ``above_gamma``, the lowest posterior mean (gamma) of the
    labelled voxels (occupied or free) in those layers (NaN where none is labelled): what the
    oracle said about what stands above the band.
    """
    n_cols = w * h
    occ = np.zeros(n_cols)
    top_iz = np.full(n_cols, INDEX_MIN - 1, dtype=np.int64)
    above_iz = np.full(n_cols, INDEX_MIN - 1, dtype=np.int64)
    above_gamma = np.full(n_cols, np.nan)
    known = np.zeros(n_cols, dtype=np.bool_)
    cand_col = np.empty(1024, dtype=np.int64)
    cand_idx = np.empty(1024, dtype=np.int64)
    m = 0
    iz_max = max(iz_hi, iz_above_hi)
    for s in range(n_used):
        key = slot_key[s]
        z = (key & KEY_FIELD_MASK) - KEY_OFFSET
        if z < iz_lo or z > iz_max:
            continue
        x = ((key >> 42) & KEY_FIELD_MASK) - KEY_OFFSET - ix0
        if x < 0 or x >= w:
            continue
        y = ((key >> 21) & KEY_FIELD_MASK) - KEY_OFFSET - iy0
        if y < 0 or y >= h:
            continue
        c = y * w + x
        a = np.float64(alpha[s])
        p = a / (a + beta[s])
        ni = nig_idx[s]
        if z > iz_hi:
            if p > occ_thr and z > above_iz[c]:
                above_iz[c] = z
            if ni >= 0 and nig_kappa[ni] - kappa0 > 1e-9:
                g = nig_gamma[ni]
                if not (g >= above_gamma[c]):  # NaN (none yet) or lower
                    above_gamma[c] = g
            continue
        known[c] = True
        cnt = nig_kappa[ni] - kappa0 if ni >= 0 else 0.0
        labelled = cnt > 1e-9
        if p > occ_thr or (labelled and z >= iz_obs and p > lab_thr and nig_gamma[ni] <= lab_max_gamma):
            if z > top_iz[c]:
                top_iz[c] = z
            if labelled:
                if m == cand_col.shape[0]:
                    cc = np.empty(2 * m, dtype=np.int64)
                    ci = np.empty(2 * m, dtype=np.int64)
                    cc[:m] = cand_col
                    ci[:m] = cand_idx
                    cand_col = cc
                    cand_idx = ci
                cand_col[m] = c
                cand_idx[m] = ni
                m += 1
        if z >= iz_obs and cnt < min_obs and p > occ[c]:
            occ[c] = p
    return occ, top_iz, known, cand_col[:m], cand_idx[:m], above_iz, above_gamma


@numba.njit(cache=True)
def argmin_per_column(cand_col, values, n_cols):
    """Index (into ``cand_col``) of the smallest value per column, -1 where a column has none.

    Ties keep the first candidate.
    """
    best = np.full(n_cols, -1, dtype=np.int64)
    for i in range(cand_col.shape[0]):
        c = cand_col[i]
        b = best[c]
        if b < 0 or values[i] < values[b]:
            best[c] = i
    return best
