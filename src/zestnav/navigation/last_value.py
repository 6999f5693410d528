"""A sparse 2-D layer holding the last oracle value seen per cell (the ``zest_last_value`` ablation).

The ablation replaces the NIG posterior and its CVaR by the most recent value an answer gave to
a cell: no averaging over answers and no risk term, so one noisy or wrong answer decides.
Storage is tiled (dict of ``tile x tile`` blocks), so memory grows with the observed area and
the layer is not tied to a world's extent.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap

__all__ = ["LastValueLayer"]


class LastValueLayer:
    """Last value per 2-D cell of a fixed resolution, sparse and unbounded.

    Parameters
    ----------
    resolution_m : float
        Cell size (use the grid's resolution so cells line up).
    tile : int
        Tile edge in cells.
    """

    def __init__(self, resolution_m: float, tile: int = 64) -> None:
        if not np.isfinite(resolution_m) or resolution_m <= 0:
            raise InputError(f"resolution_m: must be positive, got {resolution_m!r}")
        self.resolution_m = float(resolution_m)
        self.tile = int(tile)
        self._tiles: dict[tuple[int, int], NDArray[np.float64]] = {}

    def insert(self, points_map: NDArray[np.float64], values: NDArray[np.float64]) -> int:
        """Set each cell hit by a point with a finite value to the mean of this call's values there.

        Returns the number of cells written.
        """
        pts = np.asarray(points_map, dtype=np.float64).reshape(-1, 3)
        vals = np.asarray(values, dtype=np.float64).reshape(-1)
        if vals.shape[0] != pts.shape[0]:
            raise InputError(f"values: expected {pts.shape[0]} values, got {vals.shape[0]}")
        ok = np.isfinite(vals) & np.isfinite(pts).all(axis=1)
        if not ok.any():
            return 0
        cx = np.floor(pts[ok, 0] / self.resolution_m).astype(np.int64)
        cy = np.floor(pts[ok, 1] / self.resolution_m).astype(np.int64)
        v = vals[ok]
        key = np.stack([cx, cy], axis=1)
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        sums = np.bincount(inv, weights=v, minlength=len(uniq))
        cnts = np.bincount(inv, minlength=len(uniq))
        means = sums / cnts
        t = self.tile
        tx, ty = np.floor_divide(uniq[:, 0], t), np.floor_divide(uniq[:, 1], t)
        for (kx, ky) in set(zip(tx.tolist(), ty.tolist())):
            sel = (tx == kx) & (ty == ky)
            arr = self._tiles.get((kx, ky))
            if arr is None:
                arr = np.full((t, t), np.nan)
                self._tiles[(kx, ky)] = arr
            arr[uniq[sel, 1] - ky * t, uniq[sel, 0] - kx * t] = means[sel]
        return int(len(uniq))

    def sample(self, grid: GridMap) -> NDArray[np.float64]:
        """The layer resampled onto ``grid``'s cells (nearest cell centre), NaN where never seen."""
        h, w = grid.shape
        iy, ix = np.mgrid[0:h, 0:w]
        centers = grid.cell_center(iy, ix)
        cx = np.floor(centers[..., 0] / self.resolution_m).astype(np.int64)
        cy = np.floor(centers[..., 1] / self.resolution_m).astype(np.int64)
        out = np.full((h, w), np.nan)
        t = self.tile
        tx, ty = np.floor_divide(cx, t), np.floor_divide(cy, t)
        for (kx, ky), arr in self._tiles.items():
            sel = (tx == kx) & (ty == ky)
            if sel.any():
                out[sel] = arr[cy[sel] - ky * t, cx[sel] - kx * t]
        return out

    @property
    def n_cells(self) -> int:
        """Number of cells holding a value."""
        return int(sum(np.isfinite(a).sum() for a in self._tiles.values()))
