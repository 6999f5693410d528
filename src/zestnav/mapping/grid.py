"""The 2-D grid that planners and controllers consume (DESIGN §2).

A :class:`GridMap` holds named ``(H, W)`` float layers indexed ``[iy, ix]`` (row = y,
column = x). ``origin_xy`` is the map-frame position of the *outer corner* of cell
``[0, 0]``, so cell ``[iy, ix]`` has its centre at
``origin_xy + ((ix + 0.5) * resolution_m, (iy + 0.5) * resolution_m)``.

Standard layer names: ``cvar``, ``count``, ``mean``, ``variance``, ``occupancy``,
``elevation``, ``known``. A grid can be built from plain arrays, so planners and controllers
are testable without a voxel map.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError

__all__ = ["GridMap", "STANDARD_LAYERS"]

#: Layer names with a fixed meaning across the package.
STANDARD_LAYERS = ("cvar", "count", "mean", "variance", "occupancy", "elevation", "known")


@dataclass(frozen=True, eq=False)
class GridMap:
    """Immutable bundle of 2-D layers with a common geometry.

    Parameters
    ----------
    layers : mapping of str to array_like
        Each layer is an ``(H, W)`` float array indexed ``[iy, ix]``. All layers share one
        shape. Arrays are copied and made read-only, so later changes by the caller do not
        alter the grid.
    resolution_m : float
        Cell edge length in metres (> 0).
    origin_xy : (2,) array_like
        Map-frame (x, y) of the outer corner of cell ``[0, 0]``, metres.

    Raises
    ------
    InputError
        Empty layers, differing shapes, non-2-D layers, non-positive resolution, or a
        non-finite origin. NaN inside a layer is *not* rejected here (a map may carry it
        deliberately); planners validate the layers they use.
    """

    layers: Mapping[str, NDArray[np.float64]]
    resolution_m: float
    origin_xy: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        if not isinstance(self.layers, Mapping) or len(self.layers) == 0:
            raise InputError("layers: need a non-empty mapping of name -> (H, W) array")
        try:
            res = float(self.resolution_m)
            origin = np.asarray(self.origin_xy, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"resolution_m, origin_xy: expected numbers, got {self.resolution_m!r}, "
                             f"{self.origin_xy!r}") from None
        if not np.isfinite(res) or res <= 0.0:
            raise InputError(f"resolution_m: must be a positive finite number, got {self.resolution_m!r}")
        if origin.shape != (2,) or not np.isfinite(origin).all():
            raise InputError(f"origin_xy: expected 2 finite numbers, got {self.origin_xy!r}")
        shape = None
        frozen: dict[str, NDArray[np.float64]] = {}
        for name, arr in self.layers.items():
            if not isinstance(name, str):
                raise InputError(f"layers: layer names must be strings, got {name!r}")
            try:
                a = np.array(arr, dtype=np.float64, copy=True)
            except (TypeError, ValueError) as exc:
                raise InputError(f"layers[{name!r}]: not a numeric array ({exc})") from None
            if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
                raise InputError(f"layers[{name!r}]: expected a non-empty (H, W) array, got shape {a.shape}")
            if shape is None:
                shape = a.shape
            elif a.shape != shape:
                raise InputError(f"layers[{name!r}]: shape {a.shape} differs from {shape} of the other layers")
            a.setflags(write=False)
            frozen[name] = a
        origin.setflags(write=False)
        object.__setattr__(self, "layers", MappingProxyType(frozen))
        object.__setattr__(self, "resolution_m", res)
        object.__setattr__(self, "origin_xy", origin)

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` = (number of rows along y, number of columns along x)."""
        return next(iter(self.layers.values())).shape  # type: ignore[return-value]

    @property
    def extent_xy(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid's outer boundary, metres."""
        h, w = self.shape
        x0, y0 = self.origin_xy
        return (x0, x0 + w * self.resolution_m, y0, y0 + h * self.resolution_m)

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        try:
            return self.layers[name]
        except KeyError:
            raise KeyError(f"GridMap has no layer {name!r}; layers: {sorted(self.layers)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.layers

    def world_to_cell(self, xy: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Map-frame points → integer cell indices ``(iy, ix)`` (may lie outside the grid).

        Parameters
        ----------
        xy : (..., 2) array_like
            Map-frame positions, metres.

        Returns
        -------
        iy, ix : ndarray of intp, shape (...)
        """
        p = np.asarray(xy, dtype=np.float64)
        if p.shape[-1] != 2:
            raise InputError(f"xy: last dimension must be 2, got shape {p.shape}")
        ix = np.floor((p[..., 0] - self.origin_xy[0]) / self.resolution_m).astype(np.intp)
        iy = np.floor((p[..., 1] - self.origin_xy[1]) / self.resolution_m).astype(np.intp)
        return iy, ix

    def cell_center(self, iy: ArrayLike, ix: ArrayLike) -> NDArray[np.float64]:
        """Cell indices → map-frame centres, shape ``(..., 2)``."""
        iy = np.asarray(iy, dtype=np.float64)
        ix = np.asarray(ix, dtype=np.float64)
        x = self.origin_xy[0] + (ix + 0.5) * self.resolution_m
        y = self.origin_xy[1] + (iy + 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def contains_xy(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """Whether map-frame points fall inside the grid, shape ``(...)``."""
        iy, ix = self.world_to_cell(xy)
        h, w = self.shape
        return (iy >= 0) & (iy < h) & (ix >= 0) & (ix < w)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        resolution_m: float,
        origin_xy: ArrayLike = (0.0, 0.0),
        **layers: ArrayLike,
    ) -> GridMap:
        """Build a grid from keyword layers, e.g. ``GridMap.from_arrays(0.1, cvar=a, count=b)``.

        Missing standard layers are *not* invented; use :meth:`with_defaults` for that.
        """
        return cls(layers=dict(layers), resolution_m=resolution_m, origin_xy=np.asarray(origin_xy))

    def with_layers(self, **layers: ArrayLike) -> GridMap:
        """A new grid with the given layers added or replaced (same geometry)."""
        merged: dict[str, ArrayLike] = dict(self.layers)
        merged.update(layers)
        return GridMap(layers=merged, resolution_m=self.resolution_m, origin_xy=self.origin_xy)

    def with_defaults(
        self,
        *,
        cvar: float = 0.0,
        count: float = 0.0,
        mean: float = 0.5,
        variance: float = 0.0,
        occupancy: float = 0.0,
        elevation: float = 0.0,
        known: float = 0.0,
    ) -> GridMap:
        """A new grid where every missing standard layer is filled with a constant."""
        fill = dict(cvar=cvar, count=count, mean=mean, variance=variance,
                    occupancy=occupancy, elevation=elevation, known=known)
        extra = {k: np.full(self.shape, v) for k, v in fill.items() if k not in self.layers}
        return self.with_layers(**extra) if extra else self

    def __repr__(self) -> str:
        h, w = self.shape
        return (f"GridMap({h}x{w} cells @ {self.resolution_m:g} m, origin=({self.origin_xy[0]:g}, "
                f"{self.origin_xy[1]:g}), layers={sorted(self.layers)})")
