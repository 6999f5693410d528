"""The simulator's 2.5-D world: a class map over the ground plane, a start pose and a goal.

Cell ``[iy, ix]`` of ``class_map`` covers ``origin_xy + ([ix, ix+1) res, [iy, iy+1) res)``
(same convention as :class:`zestnav.mapping.GridMap`, DESIGN §2). Each cell holds a terrain
class id; its geometry is a column from the ground plane z = 0 up to the class's ``height_m``.
Outside the class map there is nothing: sensors see no return there and the robot treats
leaving the map as a collision.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.sim.terrain import TerrainSet, default_terrains

__all__ = ["World", "as_world", "footprint_samples", "reachable", "passable_mask", "clearance_m"]


@dataclass(frozen=True, eq=False)
class World:
    """A 2.5-D world of terrain classes.

    Parameters
    ----------
    class_map : (H, W) array_like of int
        Terrain class id per cell, indexed ``[iy, ix]``; every id must exist in ``terrains``.
        Copied and made read-only.
    resolution_m : float
        Cell edge length, metres.
    origin_xy : (2,) array_like
        Map-frame (x, y) of the outer corner of cell ``[0, 0]``, metres.
    start : (3,) array_like
        Start pose ``(x, y, psi)`` in the map frame (m, m, rad); must lie inside the map.
    goal : (3,) array_like
        Goal region ``(x, y, radius_m)``; the centre must lie inside the map, radius > 0.
    terrains : TerrainSet, optional
        Terrain classes (default: the built-in ``terrains.yaml``).
    name : str
        Human-readable name.
    meta : mapping, optional
        Free-form description (generator kind, seed, ...); copied, read-only.

    Raises
    ------
    InputError
        Wrong shapes, non-finite values, unknown class ids (listed), start or goal outside.
    """

    class_map: NDArray[np.int32]
    resolution_m: float
    origin_xy: NDArray[np.float64]
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    terrains: TerrainSet = field(default_factory=default_terrains)
    name: str = "world"
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        cm = np.asarray(self.class_map)
        if cm.ndim != 2 or cm.shape[0] < 1 or cm.shape[1] < 1:
            raise InputError(f"class_map: expected a non-empty (H, W) array, got shape {cm.shape}")
        if not np.issubdtype(cm.dtype, np.integer):
            raise InputError(f"class_map: expected integer class ids, got dtype {cm.dtype}")
        cm = np.array(cm, dtype=np.int32, copy=True)
        if not isinstance(self.terrains, TerrainSet):
            raise InputError(f"terrains: expected a TerrainSet, got {type(self.terrains).__name__}")
        ids = np.unique(cm)
        unknown = [int(i) for i in ids if i < 0 or i > 255 or int(i) not in self.terrains]
        if unknown:
            raise InputError(f"class_map: unknown terrain class id(s) {unknown}; known: {list(self.terrains)}")
        res = float(self.resolution_m)
        if not np.isfinite(res) or res <= 0:
            raise InputError(f"resolution_m: must be a positive finite number, got {self.resolution_m!r}")
        origin = np.array(self.origin_xy, dtype=np.float64).reshape(-1)
        if origin.shape != (2,) or not np.isfinite(origin).all():
            raise InputError(f"origin_xy: expected 2 finite numbers, got {self.origin_xy!r}")
        start = np.array(self.start, dtype=np.float64).reshape(-1)
        if start.shape != (3,) or not np.isfinite(start).all():
            raise InputError(f"start: expected finite (x, y, psi), got {self.start!r}")
        goal = np.array(self.goal, dtype=np.float64).reshape(-1)
        if goal.shape != (3,) or not np.isfinite(goal).all():
            raise InputError(f"goal: expected finite (x, y, radius_m), got {self.goal!r}")
        if goal[2] <= 0:
            raise InputError(f"goal: radius must be > 0, got {goal[2]:g}")
        h, w = cm.shape
        x0, y0 = origin
        x1, y1 = x0 + w * res, y0 + h * res
        for label, p in (("start", start), ("goal", goal)):
            if not (x0 <= p[0] < x1 and y0 <= p[1] < y1):
                raise InputError(
                    f"{label}: ({p[0]:g}, {p[1]:g}) lies outside the world "
                    f"[{x0:g}, {x1:g}) x [{y0:g}, {y1:g})"
                )
        for a in (cm, origin, start, goal):
            a.setflags(write=False)
        object.__setattr__(self, "class_map", cm)
        object.__setattr__(self, "resolution_m", res)
        object.__setattr__(self, "origin_xy", origin)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))
        hm = np.asarray(self.terrains.lut("height"))[cm]
        hm.setflags(write=False)
        object.__setattr__(self, "_height_map", hm)

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the class map."""
        return self.class_map.shape  # type: ignore[return-value]

    @property
    def size_m(self) -> tuple[float, float]:
        """``(size_x, size_y)`` in metres."""
        h, w = self.shape
        return (w * self.resolution_m, h * self.resolution_m)

    @property
    def extent_xy(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the world, metres."""
        sx, sy = self.size_m
        return (self.origin_xy[0], self.origin_xy[0] + sx, self.origin_xy[1], self.origin_xy[1] + sy)

    @property
    def height_map(self) -> NDArray[np.float64]:
        """``(H, W)`` column height of every cell (from its class), metres; read-only."""
        return self._height_map  # type: ignore[attr-defined,no-any-return]

    @cached_property
    def height_blocks(self) -> NDArray[np.float64]:
        """Max column height per block of :data:`zestnav.sim.raycast.BLOCK` cells (ray casting's
        empty-space skipping); computed once, read-only."""
        from zestnav.sim.raycast import block_max

        b = block_max(np.ascontiguousarray(self.height_map, dtype=np.float64))
        b.setflags(write=False)
        return b

    @property
    def terrain_classes(self) -> TerrainSet:
        """The world's terrain classes (same as ``terrains``)."""
        return self.terrains

    @property
    def goal_xy(self) -> NDArray[np.float64]:
        """Goal centre ``(x, y)``."""
        return self.goal[:2]

    @property
    def goal_radius_m(self) -> float:
        """Goal radius, metres."""
        return float(self.goal[2])

    # The cell convention is GridMap's (DESIGN §2); both use only ``origin_xy`` and
    # ``resolution_m``, so the world shares GridMap's functions instead of a copy.
    world_to_cell = GridMap.world_to_cell
    cell_center = GridMap.cell_center

    def class_at(self, xy: ArrayLike) -> NDArray[np.int32]:
        """Terrain class id at map-frame positions ``(..., 2)``; 0 outside the world."""
        iy, ix = self.world_to_cell(xy)
        h, w = self.shape
        inside = (iy >= 0) & (iy < h) & (ix >= 0) & (ix < w)
        out = np.zeros(iy.shape, dtype=np.int32)
        out[inside] = self.class_map[iy[inside], ix[inside]]
        return out

    def top_down_rgb(self) -> NDArray[np.uint8]:
        """``(H, W, 3)`` uint8 image of the class base colours, indexed ``[iy, ix]`` like
        ``class_map`` (row 0 = smallest y: show with ``imshow(img, origin="lower",
        extent=world.extent_xy)``)."""
        return np.asarray(self.terrains.lut("color"), dtype=np.uint8)[self.class_map]

    # ------------------------------------------------------------------ semantics
    def true_traversability(self, class_id: int) -> tuple[float, float]:
        """True ``(mean, std)`` traversability of a class.

        Raises
        ------
        KeyError
            Unknown class id.
        """
        t = self.terrains[class_id]
        return (t.trav_mean, t.trav_std)

    def class_traversability(self) -> dict[int, tuple[float, float]]:
        """``{class_id: (mean, std)}`` of every class (what ``SimulatedOracle`` takes)."""
        return {cid: (t.trav_mean, t.trav_std) for cid, t in self.terrains.items()}

    def ground_truth_grid(
        self,
        resolution_m: float | None = None,
        *,
        sigmas: float = 0.0,
        count: float = 1000.0,
    ) -> GridMap:
        """The true traversability as a :class:`GridMap` (the ground-truth baseline's map).

        Each output cell is super-sampled at the class-map resolution; it takes the worst case
        (minimum) of ``clip(mean - sigmas * std, 0, 1)`` over its samples, like the pillar
        compression's worst case (DESIGN §4).

        Parameters
        ----------
        resolution_m : float, optional
            Output cell size (default: the world's resolution). The grid covers the world
            from ``origin_xy`` (the last row/column may extend beyond it; samples outside the
            world count as solid).
        sigmas : float
            ``cvar = mean - sigmas * std`` (0 = the true mean).
        count : float
            Observation count claimed in every cell (high = certain).

        Returns
        -------
        GridMap
            Layers ``cvar`` (min over samples), ``mean`` (mean of the samples' true means),
            ``variance`` (mean of their std²), ``count`` (constant), ``occupancy`` (1 where any
            sample is solid), ``elevation`` (max column height), ``known`` (1), and ``hazard``
            (1 where any sample is a hazard class).

        Raises
        ------
        InputError
            Non-positive resolution, negative ``sigmas`` or non-positive ``count``.
        """
        res = self.resolution_m if resolution_m is None else float(resolution_m)
        if not np.isfinite(res) or res <= 0:
            raise InputError(f"resolution_m: must be positive, got {resolution_m!r}")
        if not np.isfinite(sigmas) or sigmas < 0:
            raise InputError(f"sigmas: must be >= 0, got {sigmas!r}")
        if not np.isfinite(count) or count <= 0:
            raise InputError(f"count: must be > 0, got {count!r}")
        sx, sy = self.size_m
        wo = max(1, int(np.ceil(sx / res - 1e-9)))
        ho = max(1, int(np.ceil(sy / res - 1e-9)))
        k = max(1, int(np.ceil(res / self.resolution_m - 1e-9)))
        sub = (np.arange(k) + 0.5) / k * res
        xs = self.origin_xy[0] + (np.arange(wo)[:, None] * res + sub[None, :]).reshape(-1)
        ys = self.origin_xy[1] + (np.arange(ho)[:, None] * res + sub[None, :]).reshape(-1)
        X, Y = np.meshgrid(xs, ys)  # (ho*k, wo*k)
        ids = self.class_at(np.stack([X, Y], axis=-1))
        outside = ids == 0
        T = self.terrains
        mean = np.asarray(T.lut("mean"))[ids]
        std = np.asarray(T.lut("std"))[ids]
        mean = np.where(outside, 0.0, mean)
        std = np.where(outside, 0.0, std)
        low = np.clip(mean - sigmas * std, 0.0, 1.0)
        solid = np.asarray(T.lut("solid"))[ids] | outside
        hazard = np.asarray(T.lut("hazard"))[ids]
        height = np.asarray(T.lut("height"))[ids]

        def blocks(a: NDArray[Any]) -> NDArray[Any]:
            return a.reshape(ho, k, wo, k).swapaxes(1, 2).reshape(ho, wo, k * k)

        return GridMap.from_arrays(
            res,
            self.origin_xy,
            cvar=blocks(low).min(axis=-1),
            mean=blocks(mean).mean(axis=-1),
            variance=blocks(std**2).mean(axis=-1),
            count=np.full((ho, wo), float(count)),
            occupancy=blocks(solid.astype(np.float64)).max(axis=-1),
            elevation=blocks(height).max(axis=-1),
            known=np.ones((ho, wo)),
            hazard=blocks(hazard.astype(np.float64)).max(axis=-1),
        )

    def replace(self, **changes: Any) -> World:
        """A validated copy with some fields changed."""
        data = dict(class_map=self.class_map, resolution_m=self.resolution_m, origin_xy=self.origin_xy,
                    start=self.start, goal=self.goal, terrains=self.terrains, name=self.name,
                    meta=dict(self.meta))
        data.update(changes)
        return World(**data)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # picklable (for worker processes) although ``meta`` is a read-only mapping proxy
        return (World, (self.class_map, self.resolution_m, self.origin_xy, self.start, self.goal,
                        self.terrains, self.name, dict(self.meta)))

    def __repr__(self) -> str:
        h, w = self.shape
        return (f"World({self.name!r}, {w}x{h} cells @ {self.resolution_m:g} m, start=({self.start[0]:.2f}, "
                f"{self.start[1]:.2f}, {self.start[2]:.2f}), goal=({self.goal[0]:.2f}, {self.goal[1]:.2f}, "
                f"r={self.goal[2]:.2f}))")


# ---------------------------------------------------------------------- footprint helpers
def as_world(world: Any, name: str = "world") -> World:
    """``world`` itself if it is a :class:`World`.

    Raises
    ------
    InputError
        ``world`` is not a :class:`World` (the message names ``name`` and the type).
    """
    if not isinstance(world, World):
        raise InputError(f"{name}: expected a zestnav.sim.World, got {type(world).__name__}")
    return world


def footprint_samples(length_m: float, width_m: float, spacing_m: float) -> NDArray[np.float64]:
    """Sample points ``(K, 2)`` covering a ``length x width`` rectangle centred on base_link.

    The points form a regular grid including the rectangle's edges and corners, spaced at most
    ``spacing_m`` apart (x along the length, y along the width).

    Raises
    ------
    InputError
        Non-positive sizes or spacing.
    """
    if not (length_m > 0 and width_m > 0 and spacing_m > 0):
        raise InputError(f"footprint: length, width and spacing must be > 0, got {length_m}, {width_m}, {spacing_m}")
    nx = int(np.ceil(length_m / spacing_m)) + 1
    ny = int(np.ceil(width_m / spacing_m)) + 1
    xs = np.linspace(-length_m / 2, length_m / 2, nx)
    ys = np.linspace(-width_m / 2, width_m / 2, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], axis=-1)


def passable_mask(world: World, *, hazard_ok: bool = False, blocked: tuple[str, ...] = ()) -> NDArray[np.bool_]:
    """``(H, W)`` cells the robot may drive on: not solid, not a hazard (unless ``hazard_ok``),
    and not one of the classes named in ``blocked``."""
    T = as_world(world).terrains
    ok = ~np.asarray(T.lut("solid"))[world.class_map]
    if not hazard_ok:
        ok &= ~np.asarray(T.lut("hazard"))[world.class_map]
    for name in blocked:
        ok &= world.class_map != T.id_of(name)
    return ok


def clearance_m(mask: NDArray[np.bool_], resolution_m: float) -> NDArray[np.float64]:
    """Distance from each cell centre to the nearest non-passable cell's edge (or the world's
    border), metres; 0 on non-passable cells."""
    padded = np.pad(mask, 1, constant_values=False)
    d = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * resolution_m
    return np.where(mask, np.maximum(d - 0.5 * resolution_m, 0.0), 0.0)


def reachable(
    world: World,
    radius_m: float,
    *,
    mask: NDArray[np.bool_] | None = None,
    start_xy: ArrayLike | None = None,
    goal_xy: ArrayLike | None = None,
    goal_radius_m: float | None = None,
) -> bool:
    """Whether a disc of ``radius_m`` can move from the start to the goal region.

    A sufficient test for a robot that turns on the spot and fits in that disc (use the
    footprint's circumscribed radius): cells whose clearance is at least ``radius_m`` form the
    free space, 4-connected components are compared (a breadth-first flood fill).

    Parameters
    ----------
    world : World
    radius_m : float
        Disc radius, metres.
    mask : (H, W) bool, optional
        Passable cells (default :func:`passable_mask`).
    start_xy, goal_xy, goal_radius_m : optional
        Override the world's start position and goal region.
    """
    world = as_world(world)
    if mask is None:
        mask = passable_mask(world)
    free = clearance_m(mask, world.resolution_m) >= radius_m
    sxy = np.asarray(world.start[:2] if start_xy is None else start_xy, dtype=np.float64)
    gxy = np.asarray(world.goal[:2] if goal_xy is None else goal_xy, dtype=np.float64)
    gr = world.goal_radius_m if goal_radius_m is None else float(goal_radius_m)
    iy, ix = world.world_to_cell(sxy)
    h, w = world.shape
    if not (0 <= iy < h and 0 <= ix < w) or not free[iy, ix]:
        return False
    labels, _ = ndimage.label(free)
    comp = labels[iy, ix]
    gy0, gx0 = world.world_to_cell(gxy)
    r = int(np.ceil(gr / world.resolution_m)) + 1
    ys = np.arange(max(0, gy0 - r), min(h, gy0 + r + 1))
    xs = np.arange(max(0, gx0 - r), min(w, gx0 + r + 1))
    if ys.size == 0 or xs.size == 0:
        return False
    YY, XX = np.meshgrid(ys, xs, indexing="ij")
    c = world.cell_center(YY, XX)
    near = np.hypot(c[..., 0] - gxy[0], c[..., 1] - gxy[1]) <= gr
    return bool(np.any((labels[YY, XX] == comp) & near))
