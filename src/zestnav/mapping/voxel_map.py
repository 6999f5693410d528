"""Sparse 3-D probabilistic voxel map: occupancy counts + NIG traversability (DESIGN §3).

Per voxel the map stores the counting-sensor-model Beta counts ``(alpha, beta)`` (paper
§"Environment mapping") and, once a traversability value was fused, the NIG parameters
``(gamma, kappa, a, b)``. Memory grows with the observed volume: only voxels that a ray has
passed or ended in (or that received a value) exist. Storage is an open-addressing hash
(packed int64 voxel keys, see :mod:`zestnav.mapping._kernels`) into growable dense arrays.

Insertion semantics (:meth:`VoxelMap.insert_scan`), chosen to match OctoMap's
``insertPointCloud`` so the two can be compared voxel by voxel:

* A ray runs from the sensor origin to each point (3-D DDA, Amanatides & Woo). Every voxel
  it passes gets ``beta += 1``; the end voxel (the point's voxel) gets ``alpha += 1`` and
  *no* pass (OctoMap's ``computeRayKeys`` excludes it too). A point in the origin's voxel
  (a zero-length ray) is a hit with no passes.
* Points farther than ``max_range_m`` are clipped: the ray carves free space up to
  ``max_range_m`` (excluding the voxel holding the clipped end, as OctoMap) and adds no hit.
* Within one scan each voxel is counted at most once, and a voxel hit by any ray of the scan
  is not also counted free ("occupied wins", OctoMap's ``computeUpdate``). So one scan adds
  at most 1 to ``alpha`` or ``beta`` of a voxel, whatever the number of rays crossing it.
* Values (per point, NaN = none) update the NIG of the *end* voxels of in-range points: one
  observation per voxel per call, the mean of the finite values of that voxel's points
  (DESIGN §3), never one per point.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError, MapFileError
from zestnav.io import atomic_write
from zestnav.mapping import _kernels as K
from zestnav.mapping.config import MapConfig
from zestnav.mapping.grid import GridMap
from zestnav.mapping.nig import prior as nig_prior
from zestnav.mapping.nig import update as nig_update
from zestnav.mapping.pillar import (above_band_top, assemble_grid, band_indices, labelled_threshold,
                                    with_above_band_layers)
from zestnav.risk.config import RiskConfig
from zestnav.robot import RobotConfig
from zestnav.validation import as_float_array, as_points, as_transform, check_unit_interval

__all__ = ["VoxelMap", "InsertStats", "MAP_FILE_FORMAT", "MAP_FILE_VERSION"]

MAP_FILE_FORMAT = "zestnav.voxelmap"
MAP_FILE_VERSION = 1

_RAY_BATCH_STEPS = 1 << 20  # hash-only path: rays per batch bounded by this many DDA steps


@dataclass(frozen=True)
class InsertStats:
    """What one insertion did.

    Attributes
    ----------
    n_points : int
        Points given.
    n_hits : int
        Points within max range (their voxel got a hit).
    n_clipped : int
        Points beyond max range (free space carved up to max range, no hit).
    n_hit_voxels : int
        Distinct voxels whose ``alpha`` grew by 1.
    n_free_voxels : int
        Distinct voxels whose ``beta`` grew by 1.
    n_new_voxels : int
        Voxels created by this call.
    n_value_points : int
        Points whose finite value was used.
    n_value_voxels : int
        Voxels that received one NIG observation (the mean of their points' values).
    dense_scratch : bool
        Whether the fast dense per-scan scratch box was used (else the hash-stamp path).
    """

    n_points: int = 0
    n_hits: int = 0
    n_clipped: int = 0
    n_hit_voxels: int = 0
    n_free_voxels: int = 0
    n_new_voxels: int = 0
    n_value_points: int = 0
    n_value_voxels: int = 0
    dense_scratch: bool = False


def _reject_bool(x: ArrayLike, name: str, what: str) -> None:
    """Raise if ``x`` is a boolean array (valid numbers to numpy, but never coordinates or values)."""
    try:
        dtype = np.asarray(x).dtype
    except (TypeError, ValueError):
        return  # ragged and the like: the shape check that follows names the problem
    if dtype == np.bool_:
        raise InputError(f"{name}: expected {what}, got dtype bool")


def _next_pow2(n: int) -> int:
    return 1 << max(4, int(n - 1).bit_length())


class VoxelMap:
    """Sparse voxel map with Beta occupancy counts and NIG traversability per voxel.

    Parameters
    ----------
    config : MapConfig, optional
        Resolution, max range, priors, band margins (defaults: 0.1 m, 10 m).

    Notes
    -----
    Voxel ``(ix, iy, iz)`` covers ``[ix r, (ix+1) r) x [iy r, (iy+1) r) x [iz r, (iz+1) r)``
    in the map frame (``r`` = resolution), the OctoMap convention. Indices must stay within
    ``±2^20`` (±104 km at 0.1 m).

    Examples
    --------
    >>> vm = VoxelMap()
    >>> stats = vm.insert_scan([[2.0, 0.0, 0.05]], origin_map=[0.0, 0.0, 0.5])
    >>> stats.n_hits, vm.n_voxels > 1
    (1, True)
    """

    def __init__(self, config: MapConfig | None = None) -> None:
        if config is not None and not isinstance(config, MapConfig):
            raise InputError(f"config: expected a MapConfig, got {type(config).__name__}")
        self._config = config or MapConfig()
        self._prior = nig_prior(self._config)
        cap = int(self._config.initial_capacity)
        self._n = np.zeros(1, dtype=np.int64)
        self._slot_key = np.empty(cap, dtype=np.int64)
        self._alpha = np.empty(cap, dtype=np.float32)
        self._beta = np.empty(cap, dtype=np.float32)
        self._nig_idx = np.empty(cap, dtype=np.int32)
        self._stamp = np.empty(cap, dtype=np.int32)
        tcap = _next_pow2(2 * cap)
        self._table_key = np.full(tcap, K.EMPTY, dtype=np.int64)
        self._table_slot = np.empty(tcap, dtype=np.int32)
        self._shift = 64 - (tcap.bit_length() - 1)
        self._n_nig = 0
        self._nig = np.empty((4, 1024), dtype=np.float64)  # rows gamma, kappa, a, b
        # per NIG slot: the closest view range that labelled the voxel (inf = none given), metres
        self._nig_range = np.empty(1024, dtype=np.float32)
        self._scan_id = 0

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> MapConfig:
        """The map's configuration."""
        return self._config

    @property
    def resolution_m(self) -> float:
        """Voxel edge length, metres."""
        return float(self._config.resolution_m)

    @property
    def n_voxels(self) -> int:
        """Number of stored (observed) voxels."""
        return int(self._n[0])

    @property
    def n_observed_voxels(self) -> int:
        """Number of voxels holding NIG traversability observations."""
        return int(self._n_nig)

    @property
    def nbytes(self) -> int:
        """Bytes held by the map's arrays (capacity, not just the used part)."""
        arrs = (self._slot_key, self._alpha, self._beta, self._nig_idx, self._stamp, self._table_key,
                self._table_slot, self._nig, self._nig_range)
        return int(sum(a.nbytes for a in arrs))

    def __repr__(self) -> str:
        return (f"VoxelMap({self.n_voxels} voxels @ {self.resolution_m:g} m, "
                f"{self.n_observed_voxels} with traversability, max_range={self._config.max_range_m:g} m)")

    # ------------------------------------------------------------------ storage
    def _kargs(self) -> tuple:
        return (self._table_key, self._table_slot, self._shift, self._slot_key, self._alpha, self._beta,
                self._nig_idx, self._stamp, self._n, float(self._config.alpha0), float(self._config.beta0))

    def _reserve(self, n_new: int) -> None:
        """Make room for ``n_new`` more voxels (slot arrays and hash table load <= 1/2)."""
        need = self.n_voxels + int(n_new)
        cap = self._slot_key.shape[0]
        if need > cap:
            new_cap = max(need, 2 * cap)
            n = self.n_voxels
            for name in ("_slot_key", "_alpha", "_beta", "_nig_idx", "_stamp"):
                old = getattr(self, name)
                arr = np.empty(new_cap, dtype=old.dtype)
                arr[:n] = old[:n]
                setattr(self, name, arr)
        if 2 * need > self._table_key.shape[0]:
            tcap = _next_pow2(2 * need)
            self._table_key = np.full(tcap, K.EMPTY, dtype=np.int64)
            self._table_slot = np.empty(tcap, dtype=np.int32)
            self._shift = 64 - (tcap.bit_length() - 1)
            K.rehash(self._slot_key, self.n_voxels, self._table_key, self._table_slot, self._shift)

    def _reserve_nig(self, n_new: int) -> None:
        need = self._n_nig + int(n_new)
        cap = self._nig.shape[1]
        if need > cap:
            arr = np.empty((4, max(need, 2 * cap)), dtype=np.float64)
            arr[:, : self._n_nig] = self._nig[:, : self._n_nig]
            self._nig = arr
            rng = np.empty(arr.shape[1], dtype=np.float32)
            rng[: self._n_nig] = self._nig_range[: self._n_nig]
            self._nig_range = rng

    # ------------------------------------------------------------------ validation
    def _check_points(self, points: ArrayLike, name: str, *, allow_empty: bool = True) -> NDArray[np.float64]:
        _reject_bool(points, name, "float coordinates")
        pts = as_points(points, name)
        if not allow_empty and pts.shape[0] == 0:
            raise InputError(f"{name}: empty point cloud (N = 0), nothing to insert")
        self._check_extent(pts, name)
        return pts

    def _check_extent(self, pts: NDArray[np.float64], name: str) -> None:
        if pts.size:
            lim = (K.INDEX_MAX - 1) * self.resolution_m
            if np.abs(pts).max() >= lim:
                raise InputError(f"{name}: coordinates beyond the map's index range (|x| < {lim:g} m)")

    def _check_values(self, values: ArrayLike | None, n: int) -> NDArray[np.float64] | None:
        if values is None:
            return None
        _reject_bool(values, "values", "float values in [0, 1]")
        v = as_float_array(values, "values", shape=(n,), allow_nan=True)
        check_unit_interval(v, "values", allow_nan=True)
        return v

    # ------------------------------------------------------------------ insertion
    def insert_scan(
        self,
        points_map: ArrayLike,
        origin_map: ArrayLike,
        values: ArrayLike | None = None,
    ) -> InsertStats:
        """Insert one point cloud by ray casting from the sensor origin (module docstring).

        Parameters
        ----------
        points_map : (N, 3) array_like
            End points in the map frame, metres (N >= 1).
        origin_map : (3,) array_like
            Sensor origin in the map frame, metres.
        values : (N,) array_like, optional
            Traversability per point in [0, 1], NaN = none. Points beyond max range are
            skipped; each end voxel gets one NIG observation = the mean of its points' values.

        Returns
        -------
        InsertStats

        Raises
        ------
        InputError
            An empty cloud (N = 0), wrong shapes or dtypes, NaN/inf coordinates or origin,
            values outside [0, 1] or inf, coordinates beyond the index range. Validation is
            complete before the map is touched, so a rejected call changes nothing.
        """
        pts = self._check_points(points_map, "points_map", allow_empty=False)
        origin = as_float_array(origin_map, "origin_map", shape=(3,))
        self._check_extent(origin[None, :], "origin_map")
        vals = self._check_values(values, pts.shape[0])
        n = pts.shape[0]
        r = self.resolution_m
        R = float(self._config.max_range_m)
        d = pts - origin
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        hit = dist <= R
        ends = pts.copy()
        far = ~hit
        if far.any():
            ends[far] = origin + d[far] * (R / dist[far])[:, None]
        o_v = origin / r
        e_v = ends / r
        st = self._insert_rays(o_v, e_v, hit)
        n_vp = n_vv = 0
        if vals is not None:
            use = hit & np.isfinite(vals)
            if use.any():
                n_vp, n_vv, n_new_v = self._fuse_values(pts[use], vals[use])
                st["n_new_voxels"] += n_new_v
        return InsertStats(n_points=n, n_hits=int(hit.sum()), n_clipped=int(far.sum()),
                           n_value_points=n_vp, n_value_voxels=n_vv, **st)

    def insert_scan_from_sensor(
        self,
        points_sensor: ArrayLike,
        T_map_sensor: ArrayLike,
        values: ArrayLike | None = None,
    ) -> InsertStats:
        """:meth:`insert_scan` for points in the sensor frame with the sensor pose ``T_map_sensor``.

        Parameters
        ----------
        points_sensor : (N, 3) array_like
            Points in the sensor frame, metres (N >= 1).
        T_map_sensor : (4, 4) array_like
            Rigid pose of the sensor in the map frame; its translation is the ray origin.
        values : (N,) array_like, optional
            As :meth:`insert_scan`.

        Raises
        ------
        InputError
            As :meth:`insert_scan`, and a pose that is not a rigid transform.
        """
        T = as_transform(T_map_sensor, "T_map_sensor")
        pts = self._check_points(points_sensor, "points_sensor", allow_empty=False)
        pts_map = pts @ T[:3, :3].T + T[:3, 3]
        return self.insert_scan(pts_map, T[:3, 3], values)

    def _insert_rays(self, o_v: NDArray, e_v: NDArray, hit: NDArray[np.bool_]) -> dict[str, Any]:
        self._scan_id += 1
        max_steps, tot_steps = K.max_ray_steps(o_v, e_v)
        lo = np.floor(np.minimum(e_v.min(axis=0), o_v)).astype(np.int64)
        hi = np.floor(np.maximum(e_v.max(axis=0), o_v)).astype(np.int64)
        dims = hi - lo + 1
        cells = int(np.prod(dims.astype(np.float64)))
        if cells <= int(self._config.scratch_max_cells):
            cap = int(min(cells, tot_steps + 1))
            hit_cells, free_cells = K.collect_scan_dense(o_v, e_v, hit, lo, dims, int(max_steps), cap)
            self._reserve(hit_cells.shape[0] + free_cells.shape[0])
            kargs = self._kargs()
            n_new = K.apply_cells(hit_cells, lo, dims, True, *kargs)
            n_new += K.apply_cells(free_cells, lo, dims, False, *kargs)
            return dict(n_hit_voxels=int(hit_cells.shape[0]), n_free_voxels=int(free_cells.shape[0]),
                        n_new_voxels=int(n_new), dense_scratch=True)
        # hash-only path: per-voxel scan stamps; hits first so occupied wins over free
        self._reserve(int(hit.sum()))
        nh, n_new = K.apply_hits_stamped(e_v, hit, np.int32(self._scan_id), *self._kargs())
        steps = np.abs(np.floor(e_v).astype(np.int64) - np.floor(o_v).astype(np.int64)).sum(axis=1)
        csum = np.cumsum(steps)
        nf = 0
        first = 0
        n = e_v.shape[0]
        while first < n:
            base = csum[first - 1] if first > 0 else 0
            last = int(np.searchsorted(csum, base + _RAY_BATCH_STEPS, side="right"))
            last = min(max(last, first + 1), n)
            self._reserve(int(csum[last - 1] - base))
            f, nn = K.apply_free_stamped(o_v, e_v, first, last, np.int32(self._scan_id), int(max_steps),
                                         *self._kargs())
            nf += f
            n_new += nn
            first = last
        return dict(n_hit_voxels=int(nh), n_free_voxels=int(nf), n_new_voxels=int(n_new),
                    dense_scratch=False)

    def insert_values(
        self, points_map: ArrayLike, values: ArrayLike, ranges_m: ArrayLike | None = None
    ) -> InsertStats:
        """Fuse traversability values into the voxels holding ``points_map`` (no ray casting).

        Used when an oracle answer arrives for points captured earlier with its image: each
        voxel holding at least one point with a finite value gets ONE NIG observation, the
        mean of those values (DESIGN §3). Voxels are created if absent (prior occupancy).
        With ``MapConfig.value_face_tolerance_m > 0``, a point that close to a horizontal face of
        its voxel also counts for the voxel across that face, if that voxel is stored (a surface
        on a layer boundary: docs/mapping.md); this rule creates no voxel.
        There is no origin, hence no max-range limit: callers pass the points that were
        inserted (or are meant to be labelled) with the image.

        With ``ranges_m`` (each point's distance from the camera that labelled it), a voxel's
        view range is the smallest of its points' ranges, and the map keeps the closest view
        range of every voxel. With ``MapConfig.value_near_range_m`` set, a voxel's first view
        from within that range restarts its posterior from the prior before the update, and
        once it has such a near view, farther views are skipped (docs/mapping.md, "View
        range"). Without ``ranges_m`` every value is fused and the view ranges are left as
        they are.

        Parameters
        ----------
        points_map : (N, 3) array_like
            Points in the map frame, metres (N >= 1).
        values : (N,) array_like
            Values in [0, 1]; NaN = none.
        ranges_m : (N,) array_like, optional
            Distance of each point from the labelling camera, metres (finite, >= 0).

        Returns
        -------
        InsertStats
            ``n_points``, ``n_value_points``, ``n_value_voxels``, ``n_new_voxels`` are set;
            ``n_value_voxels`` counts the voxels actually updated (not those ``value_near_range_m`` skips).

        Raises
        ------
        InputError
            As :meth:`insert_scan`, or ``ranges_m`` of the wrong shape, negative or not finite;
            nothing is fused when any input is invalid.
        """
        pts = self._check_points(points_map, "points_map", allow_empty=False)
        if values is None:
            raise InputError("values: required (one value per point, NaN = none)")
        vals = self._check_values(values, pts.shape[0])
        rng = None
        if ranges_m is not None:
            _reject_bool(ranges_m, "ranges_m", "distances in metres")
            rng = as_float_array(ranges_m, "ranges_m", shape=(pts.shape[0],))
            if not np.isfinite(rng).all() or (rng < 0).any():
                raise InputError("ranges_m: every range must be finite and >= 0 (metres from the camera)")
        use = np.isfinite(vals)
        if not use.any():
            return InsertStats(n_points=pts.shape[0])
        n_vp, n_vv, n_new = self._fuse_values(pts[use], vals[use], None if rng is None else rng[use])
        return InsertStats(n_points=pts.shape[0], n_value_points=n_vp, n_value_voxels=n_vv, n_new_voxels=n_new)

    def _fuse_values(
        self, pts: NDArray[np.float64], vals: NDArray[np.float64], ranges: NDArray[np.float64] | None = None
    ) -> tuple[int, int, int]:
        r = self.resolution_m
        idx = np.floor(pts / r).astype(np.int64)
        tol = float(self._config.value_face_tolerance_m)
        if tol > 0.0:
            # a point within tol of its voxel's lower (upper) face also labels the voxel below (above),
            # when a ray has observed that voxel (the neighbour rule never creates voxels)
            dz_lo = pts[:, 2] - idx[:, 2] * r
            extra = [idx]
            ev = [vals]
            er = [ranges] if ranges is not None else None
            for near, step in ((dz_lo <= tol, -1), ((r - dz_lo) <= tol, 1)):
                if near.any():
                    e = idx[near].copy()
                    e[:, 2] += step
                    found = K.lookup_keys(K.pack_keys(e), self._table_key, self._table_slot, self._shift) >= 0
                    extra.append(e[found])
                    ev.append(vals[near][found])
                    if er is not None:
                        er.append(ranges[near][found])
            if len(extra) > 1:
                idx = np.concatenate(extra)
                vals = np.concatenate(ev)
                if er is not None:
                    ranges = np.concatenate(er)
        keys = K.pack_keys(idx)
        ukeys, inv = np.unique(keys, return_inverse=True)
        inv = inv.reshape(-1)
        sums = np.bincount(inv, weights=vals, minlength=ukeys.shape[0])
        cnts = np.bincount(inv, minlength=ukeys.shape[0])
        means = np.clip(sums / cnts, 0.0, 1.0)
        view = None
        if ranges is not None:  # a voxel's view range: its closest point in this answer
            view = np.full(ukeys.shape[0], np.inf)
            np.minimum.at(view, inv, ranges)
        self._reserve(ukeys.shape[0])
        slots, n_new = K.slots_for_keys(ukeys, *self._kargs())
        nig_i = self._nig_idx[slots].astype(np.int64)
        fresh = nig_i < 0
        n_fresh = int(fresh.sum())
        p0 = self._prior
        if n_fresh:
            self._reserve_nig(n_fresh)
            new_i = np.arange(self._n_nig, self._n_nig + n_fresh, dtype=np.int64)
            self._nig[0, new_i] = p0.gamma
            self._nig[1, new_i] = p0.kappa
            self._nig[2, new_i] = p0.a
            self._nig[3, new_i] = p0.b
            self._nig_range[new_i] = np.inf
            self._nig_idx[slots[fresh]] = new_i.astype(np.int32)
            nig_i[fresh] = new_i
            self._n_nig += n_fresh
        cur = self._nig[:, nig_i]
        if view is not None:
            near_m = self._config.value_near_range_m
            if near_m is not None:
                had_near = self._nig_range[nig_i] <= near_m
                near = view <= near_m
                first = near & ~had_near  # the first near view: the far labels are dropped
                if first.any():
                    cur[:, first] = np.asarray(p0, dtype=np.float64)[:, None]
                keep = near | ~had_near  # a far view of a voxel seen near: skipped
                nig_i, cur, means, view = nig_i[keep], cur[:, keep], means[keep], view[keep]
            self._nig_range[nig_i] = np.minimum(self._nig_range[nig_i], view.astype(np.float32))
        upd = nig_update(cur[0], cur[1], cur[2], cur[3], means)
        self._nig[0, nig_i] = upd.gamma
        self._nig[1, nig_i] = upd.kappa
        self._nig[2, nig_i] = upd.a
        self._nig[3, nig_i] = upd.b
        return int(pts.shape[0]), int(nig_i.shape[0]), int(n_new)

    # ------------------------------------------------------------------ queries
    def voxel_keys(self) -> NDArray[np.int64]:
        """Integer indices ``(n_voxels, 3)`` of every stored voxel (``floor(p / r)``), insertion order."""
        return K.unpack_keys(self._slot_key[: self.n_voxels])

    def voxel_centers(self) -> NDArray[np.float64]:
        """Map-frame centres ``(n_voxels, 3)`` of every stored voxel, metres."""
        return (self.voxel_keys() + 0.5) * self.resolution_m

    def occupancy_probability(self) -> NDArray[np.float64]:
        """Posterior mean ``alpha / (alpha + beta)`` of every stored voxel (order of :meth:`voxel_keys`)."""
        n = self.n_voxels
        a = self._alpha[:n].astype(np.float64)
        return a / (a + self._beta[:n])

    def occupied_mask(self) -> NDArray[np.bool_]:
        """Whether each stored voxel is occupied (``P(occ) > occupancy_threshold``)."""
        return self.occupancy_probability() > self._config.occupancy_threshold

    def occupied_keys(self) -> NDArray[np.int64]:
        """Indices ``(M, 3)`` of the occupied voxels."""
        return self.voxel_keys()[self.occupied_mask()]

    def occupied_centers(self) -> NDArray[np.float64]:
        """Map-frame centres ``(M, 3)`` of the occupied voxels, metres."""
        return (self.occupied_keys() + 0.5) * self.resolution_m

    def counts(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(alpha, beta)`` of every stored voxel, including the prior."""
        n = self.n_voxels
        return self._alpha[:n].astype(np.float64), self._beta[:n].astype(np.float64)

    def nig_params(self) -> tuple[NDArray[np.float64], ...]:
        """``(gamma, kappa, a, b)`` of every stored voxel (the prior where nothing was fused)."""
        return self._nig_of_slots(np.arange(self.n_voxels, dtype=np.int64))

    def _nig_of_slots(self, slots: NDArray[np.int64]) -> tuple[NDArray[np.float64], ...]:
        ni = self._nig_idx[slots]
        has = ni >= 0
        out = []
        for row, p in enumerate(self._prior):
            arr = np.full(slots.shape[0], float(p))
            arr[has] = self._nig[row, ni[has]]
            out.append(arr)
        return tuple(out)

    def query(self, points_map: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Per-point voxel statistics: ``known`` (0/1), ``p_occ``, ``alpha``, ``beta``, ``gamma``,
        ``kappa``, ``a``, ``b``, ``count`` (prior values where the voxel is not stored) and
        ``view_range_m``, the closest view range that labelled the voxel (inf = none recorded).

        Raises
        ------
        InputError
            Bad points.
        """
        pts = self._check_points(points_map, "points_map")
        keys = K.pack_keys(np.floor(pts / self.resolution_m).astype(np.int64))
        slots = K.lookup_keys(keys, self._table_key, self._table_slot, self._shift)
        found = slots >= 0
        c = self._config
        alpha = np.full(pts.shape[0], float(c.alpha0))
        beta = np.full(pts.shape[0], float(c.beta0))
        alpha[found] = self._alpha[slots[found]]
        beta[found] = self._beta[slots[found]]
        g, k, a, b = (np.full(pts.shape[0], float(p)) for p in self._prior)
        view = np.full(pts.shape[0], np.inf)
        if found.any():
            ng, nk, na, nb = self._nig_of_slots(slots[found])
            g[found], k[found], a[found], b[found] = ng, nk, na, nb
            ni = np.full(pts.shape[0], -1, dtype=np.int64)
            ni[found] = self._nig_idx[slots[found]]
            view[ni >= 0] = self._nig_range[ni[ni >= 0]]
        return {"known": found.astype(np.float64), "p_occ": alpha / (alpha + beta), "alpha": alpha,
                "beta": beta, "gamma": g, "kappa": k, "a": a, "b": b,
                "count": np.maximum(k - self._prior.kappa, 0.0), "view_range_m": view}

    # ------------------------------------------------------------------ 2-D grid
    def to_grid(
        self,
        robot: RobotConfig | None = None,
        risk: RiskConfig | None = None,
        *,
        center_xy: ArrayLike | None = None,
        size_m: float | ArrayLike | None = None,
        ground_z: float = 0.0,
        above_band_height_m: float | None = None,
        view_range: bool = False,
    ) -> GridMap:
        """Pillar-compress the map into a :class:`GridMap` (DESIGN §4, :mod:`zestnav.mapping.pillar`).

        Parameters
        ----------
        robot : RobotConfig, optional
            Robot height (band top) and max step (obstacle band).
        risk : RiskConfig, optional
            CVaR confidence, method and scale.
        center_xy : (2,) array_like, optional
            Window centre in the map frame; with ``size_m`` gives a window around the robot.
            Omit both for the whole map (the bounding box of all stored voxels).
        size_m : float or (2,) array_like, optional
            Window size (x, y), metres (a float = square).
        ground_z : float
            Ground height in the map frame, metres.
        above_band_height_m : float, optional
            Also reduce, in the same pass, the occupied voxels above the band up to the top of
            the band of a robot this tall (metres): layer ``above_elevation`` is the top of the
            highest of them per column (metres, NaN where there is none), and layer
            ``above_mean`` the lowest posterior mean of the labelled voxels (occupied or free)
            in those layers (NaN where none is labelled).
        view_range : bool
            Also give layer ``view_range_m``: the closest view range (see :meth:`insert_values`)
            of the voxel whose posterior sets the column's ``cvar`` (inf where no voxel does, or
            where it was labelled without ranges), metres.

        Returns
        -------
        GridMap
            Cells of the map's resolution aligned with the voxel columns; all standard layers
            (and ``above_elevation``, ``above_mean`` with ``above_band_height_m``;
            ``view_range_m`` with ``view_range``).

        Raises
        ------
        InputError
            Only one of ``center_xy``/``size_m``, non-positive size, non-finite values, a window
            beyond the index range, an empty map without a window, or a non-finite or negative
            ``above_band_height_m``.
        """
        robot = robot or RobotConfig()
        risk = risk or RiskConfig()
        r = self.resolution_m
        if (center_xy is None) != (size_m is None):
            raise InputError("center_xy, size_m: give both (a window) or neither (the whole map)")
        if center_xy is None:
            if self.n_voxels == 0:
                raise InputError("to_grid: the map is empty; give center_xy and size_m for a window")
            ix_min, ix_max, iy_min, iy_max = K.column_extent(self._slot_key, self.n_voxels)
            ix0, iy0 = int(ix_min), int(iy_min)
            w, h = int(ix_max - ix_min + 1), int(iy_max - iy_min + 1)
        else:
            c = as_float_array(center_xy, "center_xy", shape=(2,))
            s = as_float_array(size_m, "size_m")
            if s.ndim == 0:
                s = np.full(2, float(s))
            if s.shape != (2,):
                raise InputError(f"size_m: expected a number or shape (2,), got shape {s.shape}")
            if (s <= 0).any():
                raise InputError(f"size_m: must be positive, got {s.tolist()}")
            lo = c - s / 2.0
            lim = (K.INDEX_MAX - 1) * r
            if np.abs(lo).max() >= lim or np.abs(c + s / 2.0).max() >= lim:
                raise InputError(f"center_xy, size_m: window beyond the map's index range (|x| < {lim:g} m)")
            ix0 = math.floor(lo[0] / r + 1e-9)
            iy0 = math.floor(lo[1] / r + 1e-9)
            w = max(1, math.ceil(s[0] / r - 1e-9))
            h = max(1, math.ceil(s[1] / r - 1e-9))
        band = band_indices(r, ground_z, robot, self._config)
        c = self._config
        iz_above_hi = above_band_top(band, r, ground_z, robot, c, above_band_height_m)
        occ, top_iz, known, cand_col, cand_nig, above_iz, above_gamma = K.pillar_reduce_slots(
            self._slot_key, self.n_voxels, self._alpha, self._beta, self._nig_idx, self._nig[0], self._nig[1],
            float(self._prior.kappa), ix0, iy0, w, h, band.iz_lo, band.iz_hi, band.iz_obstacle,
            float(c.occupancy_threshold), float(c.obstacle_min_observations), iz_above_hi, labelled_threshold(c),
            float(c.labelled_occupancy_max_mean))
        nig = self._nig[:, cand_nig]
        g = assemble_grid(occ, top_iz, known, cand_col, nig[0], nig[1], nig[2], nig[3], ix0=ix0, iy0=iy0,
                          shape=(h, w), resolution_m=r, risk=risk, config=c,
                          view_range_m=self._nig_range[cand_nig] if view_range else None)
        return g if above_band_height_m is None else with_above_band_layers(g, above_iz, above_gamma)

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str], *, compress: bool = True) -> None:
        """Write the map to ``path`` as ``.npz``, atomically (temporary file + rename).

        The file holds a format tag and version, the map's configuration (JSON), the voxel
        keys and counts, the NIG parameters of observed voxels and their closest view ranges.
        """
        n = self.n_voxels
        ni = self._nig_idx[:n]
        obs_slots = np.flatnonzero(ni >= 0)
        nig = self._nig[:, ni[obs_slots]]
        payload = {
            "format": np.array(MAP_FILE_FORMAT),
            "version": np.array(MAP_FILE_VERSION, dtype=np.int64),
            "config_json": np.array(self._config.model_dump_json()),
            "n_voxels": np.array(n, dtype=np.int64),
            "keys": self._slot_key[:n].copy(),
            "alpha": self._alpha[:n].copy(),
            "beta": self._beta[:n].copy(),
            "obs_slots": obs_slots.astype(np.int64),
            "nig": nig,
            "nig_range_m": self._nig_range[ni[obs_slots]].copy(),
        }
        saver = np.savez_compressed if compress else np.savez
        with atomic_write(path, "wb") as fh:
            saver(fh, **payload)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> VoxelMap:
        """Read a map written by :meth:`save`.

        Raises
        ------
        MapFileError
            Missing, truncated or corrupted file, a foreign format, an incompatible version, or
            inconsistent contents. Nothing is returned unless the whole map checks out.
        """
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise MapFileError(f"{path}: no such map file") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            raise MapFileError(f"{path}: not a readable map file (truncated or corrupted: {exc})") from None
        except Exception as exc:  # zlib.error and other decoder errors
            raise MapFileError(f"{path}: corrupted map file ({type(exc).__name__}: {exc})") from None
        need = ("format", "version", "config_json", "n_voxels", "keys", "alpha", "beta", "obs_slots", "nig")
        missing = [k for k in need if k not in data]
        if missing:
            raise MapFileError(f"{path}: not a ZeST-Nav voxel map (missing {', '.join(missing)})")
        try:
            fmt = str(data["format"][()])
            version = int(data["version"][()])
            n = int(data["n_voxels"][()])
        except (TypeError, ValueError) as exc:
            raise MapFileError(f"{path}: bad header ({exc})") from None
        if fmt != MAP_FILE_FORMAT:
            raise MapFileError(f"{path}: format {fmt!r} is not {MAP_FILE_FORMAT!r}")
        if version != MAP_FILE_VERSION:
            raise MapFileError(f"{path}: format version {version} is not supported (expected {MAP_FILE_VERSION})")
        try:
            config = MapConfig.model_validate(json.loads(str(data["config_json"][()])))
        except Exception as exc:
            raise MapFileError(f"{path}: invalid map configuration ({exc})") from None
        keys, alpha, beta = data["keys"], data["alpha"], data["beta"]
        obs, nig = data["obs_slots"], data["nig"]
        if (keys.dtype != np.int64 or keys.shape != (n,) or alpha.shape != (n,) or beta.shape != (n,)
                or obs.ndim != 1 or obs.dtype != np.int64 or nig.shape != (4, obs.shape[0])
                or not np.issubdtype(alpha.dtype, np.floating) or not np.issubdtype(beta.dtype, np.floating)
                or not np.issubdtype(nig.dtype, np.floating)):
            raise MapFileError(f"{path}: inconsistent array shapes or dtypes")
        if n and (keys.min() < 0 or keys.max() >= (1 << 63) - 1):
            raise MapFileError(f"{path}: invalid voxel keys")
        if np.unique(keys).shape[0] != n:
            raise MapFileError(f"{path}: duplicate voxel keys")
        if not (np.isfinite(alpha).all() and np.isfinite(beta).all() and (alpha > 0).all() and (beta > 0).all()):
            raise MapFileError(f"{path}: occupancy counts must be finite and > 0")
        if obs.size and (obs.min() < 0 or obs.max() >= n or np.unique(obs).shape[0] != obs.shape[0]):
            raise MapFileError(f"{path}: invalid observed-voxel indices")
        if nig.size and not (np.isfinite(nig).all() and (nig[1] > 0).all() and (nig[2] > 0.5).all()
                             and (nig[3] >= 0).all()):
            raise MapFileError(f"{path}: invalid NIG parameters (need kappa > 0, a > 0.5, b >= 0)")
        view = data.get("nig_range_m")  # absent in files written before view ranges were kept
        if view is None:
            view = np.full(obs.shape[0], np.inf, dtype=np.float32)
        elif (view.shape != obs.shape or not np.issubdtype(view.dtype, np.floating) or np.isnan(view).any()
              or (view < 0).any()):
            raise MapFileError(f"{path}: invalid view ranges (need one range >= 0 or inf per observed voxel)")
        vm = cls(config)
        vm._reserve(n)
        vm._slot_key[:n] = keys
        vm._alpha[:n] = alpha
        vm._beta[:n] = beta
        vm._nig_idx[:n] = -1
        vm._stamp[:n] = 0
        vm._n[0] = n
        K.rehash(vm._slot_key, n, vm._table_key, vm._table_slot, vm._shift)
        m = obs.shape[0]
        vm._reserve_nig(m)
        vm._nig[:, :m] = nig
        vm._nig_range[:m] = view
        vm._nig_idx[obs] = np.arange(m, dtype=np.int32)
        vm._n_nig = m
        return vm
