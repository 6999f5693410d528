"""Seeded procedural worlds (DESIGN §7): outdoor, indoor, semantic traps and an easy test world.

Every generator draws a candidate world from ``numpy.random.default_rng(SeedSequence([seed,
kind, attempt]))`` (PCG64, the same on every machine) and accepts it only if its checks pass,
otherwise it re-draws (``WorldGenConfig.max_attempts``):

- outdoor kinds are framed by a 0.3 m rock wall (indoor worlds by their walls), so the sensors
  see where the world ends;
- always: the goal region is reachable from the start for a disc of the robot's circumscribed
  radius over cells that are neither solid nor hazards (:func:`zestnav.sim.world.reachable`),
  a sufficient condition for a skid-steer that can turn on the spot;
- ``indoor``: the straight start–goal segment is blocked (no trivial solution);
- ``mud_trap``: the straight segment is geometrically free (no solid within the robot's
  half-width) but crosses a flat hazard; a safe detour exists;
- ``grass_passage``: with tall grass treated as an obstacle (what geometry says) the goal is
  unreachable; with tall grass passable it is reachable.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from zestnav.errors import InputError, ZestError
from zestnav.robot import RobotConfig
from zestnav.sim.config import WorldGenConfig
from zestnav.sim.terrain import TerrainSet, default_terrains
from zestnav.sim.world import World, clearance_m, passable_mask, reachable

__all__ = ["make_world", "WORLD_KINDS", "DEFAULT_SIZES_M", "segment_clearance_m", "segment_classes"]

WORLD_KINDS = ("outdoor", "indoor", "mud_trap", "grass_passage", "easy")
#: Default ``(size_x, size_y)`` of each kind, metres.
DEFAULT_SIZES_M: dict[str, tuple[float, float]] = {
    "outdoor": (24.0, 16.0),
    "indoor": (12.0, 10.0),
    "mud_trap": (16.0, 10.0),
    "grass_passage": (14.0, 10.0),
    "easy": (8.0, 6.0),
}


class _Canvas:
    """A class map under construction with cell-centre coordinates."""

    def __init__(self, size_m: tuple[float, float], res: float, base: int) -> None:
        self.res = res
        self.w = int(round(size_m[0] / res))
        self.h = int(round(size_m[1] / res))
        self.sx, self.sy = self.w * res, self.h * res
        xs = (np.arange(self.w) + 0.5) * res
        ys = (np.arange(self.h) + 0.5) * res
        self.X, self.Y = np.meshgrid(xs, ys)
        self.cm = np.full((self.h, self.w), base, dtype=np.int32)

    def disc(self, cx: float, cy: float, r: float, cls: int, where: NDArray[np.bool_] | None = None) -> None:
        m = (self.X - cx) ** 2 + (self.Y - cy) ** 2 <= r * r
        self.cm[m if where is None else m & where] = cls

    def ellipse(self, cx: float, cy: float, rx: float, ry: float, ang: float, cls: int) -> None:
        c, s = np.cos(ang), np.sin(ang)
        u = (self.X - cx) * c + (self.Y - cy) * s
        v = -(self.X - cx) * s + (self.Y - cy) * c
        self.cm[(u / rx) ** 2 + (v / ry) ** 2 <= 1.0] = cls

    def rect(self, x0: float, x1: float, y0: float, y1: float, cls: int) -> None:
        m = (self.X >= x0) & (self.X < x1) & (self.Y >= y0) & (self.Y < y1)
        self.cm[m] = cls

    def noise(self, rng: np.random.Generator, sigma_m: float) -> NDArray[np.float64]:
        """Smooth Gaussian noise field with unit std."""
        f = ndimage.gaussian_filter(rng.standard_normal((self.h, self.w)), sigma_m / self.res, mode="wrap")
        return (f - f.mean()) / (f.std() + 1e-12)


def segment_classes(world: World, a: NDArray[np.float64], b: NDArray[np.float64],
                    step_m: float | None = None) -> NDArray[np.int32]:
    """Class ids sampled along the segment a→b (spacing half a cell)."""
    step = 0.5 * world.resolution_m if step_m is None else step_m
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return world.class_at(a[None, :] + t * (b - a)[None, :])


def segment_clearance_m(world: World, a: NDArray[np.float64], b: NDArray[np.float64], mask: NDArray[np.bool_]) -> float:
    """Smallest clearance (distance to a non-``mask`` cell) along the segment a→b, metres."""
    clr = clearance_m(mask, world.resolution_m)
    step = 0.5 * world.resolution_m
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    iy, ix = world.world_to_cell(a[None, :] + t * (b - a)[None, :])
    h, w = world.shape
    inside = (iy >= 0) & (iy < h) & (ix >= 0) & (ix < w)
    if not inside.all():
        return 0.0
    return float(clr[iy, ix].min())


# ---------------------------------------------------------------------- generators
def _scatter(rng: np.random.Generator, n: int, lo: tuple[float, float], hi: tuple[float, float],
             min_sep: float, avoid: list[tuple[float, float, float]]) -> list[tuple[float, float]]:
    """Up to ``n`` points, at least ``min_sep`` apart and outside the ``avoid`` discs."""
    pts: list[tuple[float, float]] = []
    for _ in range(n * 20):
        if len(pts) >= n:
            break
        x, y = rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1])
        if any((x - ax) ** 2 + (y - ay) ** 2 < ar * ar for ax, ay, ar in avoid):
            continue
        if any((x - px) ** 2 + (y - py) ** 2 < min_sep * min_sep for px, py in pts):
            continue
        pts.append((x, y))
    return pts


def _gen_easy(c: _Canvas, T: TerrainSet, rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    start = np.array([1.0, c.sy / 2 + rng.uniform(-0.5, 0.5), 0.0])
    goal = np.array([c.sx - 1.0, c.sy / 2 + rng.uniform(-0.5, 0.5)])
    c.cm[c.noise(rng, 0.6) > 0.6] = T.id_of("short_grass")
    avoid = [(start[0], start[1], 1.3), (goal[0], goal[1], 1.3)]
    for x, y in _scatter(rng, int(rng.integers(2, 5)), (0.5, 0.5), (c.sx - 0.5, c.sy - 0.5), 1.5, avoid):
        c.disc(x, y, rng.uniform(0.15, 0.35), T.id_of("rock"))
    return start, goal


def _gen_outdoor(c: _Canvas, T: TerrainSet,
                 rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    sg, tg, gr = T.id_of("short_grass"), T.id_of("tall_grass"), T.id_of("gravel")
    start = np.array([1.5, rng.uniform(0.3, 0.7) * c.sy, rng.uniform(-0.5, 0.5)])
    goal = np.array([c.sx - 1.5, rng.uniform(0.3, 0.7) * c.sy])
    c.cm[:] = sg
    c.cm[c.noise(rng, 0.9) > 1.0] = tg
    c.cm[c.noise(rng, 1.2) > 1.1] = gr
    # mud patches
    avoid_sg = [(start[0], start[1], 2.5), (goal[0], goal[1], 2.5)]
    for x, y in _scatter(rng, int(rng.integers(3, 7)), (2.0, 1.0), (c.sx - 2.0, c.sy - 1.0), 2.5, avoid_sg):
        c.ellipse(x, y, rng.uniform(0.5, 1.4), rng.uniform(0.4, 1.0), rng.uniform(0, np.pi), T.id_of("mud"))
    # a meandering stream across the world with one ford of gravel
    xc = c.sx * rng.uniform(0.4, 0.6)
    amp, wl, ph = rng.uniform(0.5, 1.5), rng.uniform(5.0, 10.0), rng.uniform(0, 2 * np.pi)
    half = rng.uniform(0.45, 0.8)
    centre = xc + amp * np.sin(2 * np.pi * c.Y / wl + ph)
    stream = np.abs(c.X - centre) <= half
    c.cm[stream] = T.id_of("water")
    ford_y = rng.uniform(0.2, 0.8) * c.sy
    ford_half = rng.uniform(0.8, 1.1)
    ford = stream & (np.abs(c.Y - ford_y) <= ford_half)
    c.cm[ford] = gr
    ford_x = xc + amp * np.sin(2 * np.pi * ford_y / wl + ph)
    # trees and rocks, off the stream, the ford and the start/goal
    avoid = [(start[0], start[1], 1.8), (goal[0], goal[1], 1.8), (ford_x, ford_y, 2.2)]
    area = c.sx * c.sy
    trees = _scatter(rng, int(area * rng.uniform(0.05, 0.09)), (0.3, 0.3), (c.sx - 0.3, c.sy - 0.3), 1.3, avoid)
    for x, y in trees:
        if abs(x - (xc + amp * np.sin(2 * np.pi * y / wl + ph))) < half + 0.5:
            continue
        c.disc(x, y, rng.uniform(0.12, 0.3), T.id_of("tree_trunk"))
    for x, y in _scatter(rng, int(rng.integers(4, 9)), (0.5, 0.5), (c.sx - 0.5, c.sy - 0.5), 2.0, avoid):
        if abs(x - (xc + amp * np.sin(2 * np.pi * y / wl + ph))) < half + 0.6:
            continue
        c.disc(x, y, rng.uniform(0.2, 0.45), T.id_of("rock"))
    for p in (start, goal):
        c.disc(p[0], p[1], 0.8, sg, where=~np.isin(c.cm, [T.id_of("water")]))
    return start, goal


def _gen_indoor(c: _Canvas, T: TerrainSet, rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    wall, box, floor = T.id_of("wall"), T.id_of("boxes"), T.id_of("floor")
    t = 0.2
    c.cm[:] = floor
    c.rect(0, c.sx, 0, t, wall)
    c.rect(0, c.sx, c.sy - t, c.sy, wall)
    c.rect(0, t, 0, c.sy, wall)
    c.rect(c.sx - t, c.sx, 0, c.sy, wall)
    up_first = bool(rng.integers(0, 2))
    door_w = rng.uniform(1.0, 1.3)
    xs = [c.sx / 3 + rng.uniform(-0.4, 0.4), 2 * c.sx / 3 + rng.uniform(-0.4, 0.4)]
    doors = []
    for k, x in enumerate(xs):
        high = up_first if k == 0 else not up_first
        yd = ((c.sy - t - 0.3 - door_w / 2 - rng.uniform(0, 1.0)) if high
              else (t + 0.3 + door_w / 2 + rng.uniform(0, 1.0)))
        c.rect(x - 0.08, x + 0.08, 0, yd - door_w / 2, wall)
        c.rect(x - 0.08, x + 0.08, yd + door_w / 2, c.sy, wall)
        doors.append((x, yd))
    y_lo, y_hi = 1.3, c.sy - 1.3
    start = np.array([1.0, y_lo if up_first else y_hi, np.pi / 2 if up_first else -np.pi / 2])
    goal = np.array([c.sx - 1.0, y_hi if up_first else y_lo])
    avoid = [(start[0], start[1], 1.2), (goal[0], goal[1], 1.2)] + [(x, y, door_w / 2 + 0.9) for x, y in doors]
    for x, y in _scatter(rng, int(rng.integers(10, 18)), (t + 0.3, t + 0.3), (c.sx - t - 0.3, c.sy - t - 0.3),
                         1.0, avoid):
        if any(abs(x - xd) < 0.6 for xd in xs):
            continue
        wx, wy = rng.uniform(0.3, 0.5), rng.uniform(0.3, 0.5)
        c.rect(x - wx, x + wx, y - wy, y + wy, box)
    return start, goal


def _gen_mud_trap(c: _Canvas, T: TerrainSet,
                  rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    sg, gr = T.id_of("short_grass"), T.id_of("gravel")
    hazard = T.id_of("mud") if rng.integers(0, 2) == 0 else T.id_of("water")
    c.cm[:] = sg
    c.cm[c.noise(rng, 1.0) > 0.9] = gr
    ymid = c.sy / 2 + rng.uniform(-0.5, 0.5)
    start = np.array([1.5, ymid, 0.0])
    goal = np.array([c.sx - 1.5, ymid])
    # the pool: covers the straight line and reaches one border; a ~2.4 m corridor on the other side
    x0, x1 = c.sx * rng.uniform(0.3, 0.38), c.sx * rng.uniform(0.62, 0.7)
    gap = rng.uniform(2.2, 2.8)
    edge = 0.25 * c.noise(rng, 0.4)
    if rng.integers(0, 2) == 0:
        pool = (c.Y < c.sy - gap + edge)
    else:
        pool = (c.Y > gap + edge)
    pool &= (c.X > x0 + edge) & (c.X < x1 - edge)
    c.cm[pool] = hazard
    # a few trees and rocks away from the pool and the straight line
    avoid = [(start[0], start[1], 1.5), (goal[0], goal[1], 1.5)]
    for x, y in _scatter(rng, int(rng.integers(4, 9)), (0.5, 0.5), (c.sx - 0.5, c.sy - 0.5), 1.5, avoid):
        if abs(y - ymid) < 1.0 or (x0 - 1.0 < x < x1 + 1.0):
            continue
        c.disc(x, y, rng.uniform(0.12, 0.3), T.id_of("tree_trunk"))
    return start, goal


def _gen_grass_passage(c: _Canvas, T: TerrainSet,
                       rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    sg, tg, rock = T.id_of("short_grass"), T.id_of("tall_grass"), T.id_of("rock")
    c.cm[:] = sg
    start = np.array([1.5, c.sy / 2 + rng.uniform(-1.5, 1.5), 0.0])
    goal = np.array([c.sx - 1.5, c.sy / 2 + rng.uniform(-1.5, 1.5)])
    xb = c.sx / 2 + rng.uniform(-1.0, 1.0)
    thick = rng.uniform(0.5, 0.9)
    gap_y = rng.uniform(0.25, 0.75) * c.sy
    gap_half = rng.uniform(0.8, 1.1)
    # rock barrier from border to border, tall grass filling the gap and spilling around it
    wobble = 0.15 * c.noise(rng, 0.3)
    c.cm[np.abs(c.X - xb + wobble) <= thick / 2] = rock
    c.ellipse(xb, gap_y, thick / 2 + rng.uniform(0.8, 1.5), gap_half + 0.6, 0.0, tg)
    c.rect(xb - thick, xb + thick, gap_y - gap_half, gap_y + gap_half, tg)
    # decorative tall grass patches elsewhere, and a few trees
    patches = c.noise(rng, 0.8) > 1.3
    c.cm[patches & (c.cm == sg)] = tg
    avoid = [(start[0], start[1], 1.5), (goal[0], goal[1], 1.5), (xb, gap_y, gap_half + 2.0)]
    for x, y in _scatter(rng, int(rng.integers(3, 8)), (0.5, 0.5), (c.sx - 0.5, c.sy - 0.5), 1.5, avoid):
        c.disc(x, y, rng.uniform(0.12, 0.3), T.id_of("tree_trunk"))
    for p in (start, goal):
        c.disc(p[0], p[1], 0.9, sg)
    return start, goal


_GENERATORS: dict[str, Callable[[_Canvas, TerrainSet, np.random.Generator],
                                tuple[NDArray[np.float64], NDArray[np.float64]]]] = {
    "outdoor": _gen_outdoor,
    "indoor": _gen_indoor,
    "mud_trap": _gen_mud_trap,
    "grass_passage": _gen_grass_passage,
    "easy": _gen_easy,
}
#: Thickness of the rock border around outdoor worlds, metres: sensors see where the world
#: ends, so no navigator plans through the void beyond it (leaving the map is a collision).
_BORDER_M = 0.3
_BASE = {"outdoor": "short_grass", "indoor": "floor", "mud_trap": "short_grass",
         "grass_passage": "short_grass", "easy": "pavement"}


def _check(kind: str, world: World, robot: RobotConfig) -> str | None:
    """None if ``world`` satisfies the kind's guarantees, else the reason it does not."""
    r_c = 0.5 * float(np.hypot(robot.length_m, robot.width_m))
    half_w = 0.5 * robot.width_m
    if not reachable(world, r_c):
        return "goal not reachable"
    a, b = world.start[:2], world.goal[:2]
    T = world.terrains
    if kind == "indoor":
        if segment_clearance_m(world, a, b, passable_mask(world)) > half_w:
            return "trivial straight line"
    elif kind == "mud_trap":
        if segment_clearance_m(world, a, b, passable_mask(world, hazard_ok=True)) <= half_w:
            return "straight line not geometrically free"
        if not np.asarray(T.lut("hazard"))[segment_classes(world, a, b)].any():
            return "straight line misses the hazard"
    elif kind == "grass_passage":
        if reachable(world, r_c, mask=passable_mask(world, blocked=("tall_grass",))):
            return "reachable without crossing tall grass"
    return None


def make_world(
    kind: str,
    seed: int = 0,
    size_m: tuple[float, float] | float | None = None,
    *,
    config: WorldGenConfig | None = None,
    robot: RobotConfig | None = None,
    terrains: TerrainSet | None = None,
) -> World:
    """Generate a seeded procedural world.

    Parameters
    ----------
    kind : {"outdoor", "indoor", "mud_trap", "grass_passage", "easy"}
        Scenario (see the module docstring for what each guarantees).
    seed : int
        Non-negative seed; the same ``(kind, seed, size_m, config, robot)`` gives the same world
        on any machine.
    size_m : float or (float, float), optional
        World size ``(x, y)`` in metres (default :data:`DEFAULT_SIZES_M`); at least 4 m.
    config : WorldGenConfig, optional
        Resolution, goal radius and re-draw budget.
    robot : RobotConfig, optional
        Robot whose footprint the solvability check uses (default ``RobotConfig()``).
    terrains : TerrainSet, optional
        Terrain classes (default: built-in); must define the classes the generator paints.

    Returns
    -------
    World
        ``meta`` holds ``kind``, ``seed`` and ``attempt``.

    Raises
    ------
    InputError
        Unknown kind, negative seed, too small a size, or terrains missing a needed class.
    ZestError
        No valid world within ``max_attempts`` draws (the message says why the last failed).
    """
    if kind not in _GENERATORS:
        raise InputError(f"kind: unknown world kind {kind!r}; choose one of {list(WORLD_KINDS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    cfg = config if config is not None else WorldGenConfig()
    rob = robot if robot is not None else RobotConfig()
    T = terrains if terrains is not None else default_terrains()
    if size_m is None:
        size = DEFAULT_SIZES_M[kind]
    elif np.isscalar(size_m):
        size = (float(size_m), float(size_m))  # type: ignore[arg-type]
    else:
        size = tuple(float(s) for s in size_m)  # type: ignore[union-attr]
        if len(size) != 2:
            raise InputError(f"size_m: expected one or two numbers, got {size_m!r}")
    if not all(np.isfinite(s) and s >= 4.0 for s in size):
        raise InputError(f"size_m: each side must be a finite number >= 4 m, got {size_m!r}")
    if kind == "indoor" and min(size) < 6.0:
        raise InputError(f"size_m: indoor worlds need sides >= 6 m, got {size_m!r}")
    kind_index = WORLD_KINDS.index(kind)
    reason = ""
    for attempt in range(cfg.max_attempts):
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), kind_index, attempt]))
        try:
            canvas = _Canvas(size, cfg.resolution_m, T.id_of(_BASE[kind]))
            start, goal_xy = _GENERATORS[kind](canvas, T, rng)
            if kind != "indoor":  # indoor worlds have their walls; outdoors a stone wall
                b = max(1, int(round(_BORDER_M / cfg.resolution_m)))
                rock = T.id_of("rock")
                canvas.cm[:b, :] = rock
                canvas.cm[-b:, :] = rock
                canvas.cm[:, :b] = rock
                canvas.cm[:, -b:] = rock
        except KeyError as exc:
            raise InputError(f"terrains: the {kind!r} generator needs class {exc}") from None
        world = World(
            class_map=canvas.cm, resolution_m=cfg.resolution_m, origin_xy=(0.0, 0.0),
            start=start, goal=(goal_xy[0], goal_xy[1], cfg.goal_radius_m), terrains=T,
            name=f"{kind}-{seed}", meta={"kind": kind, "seed": int(seed), "attempt": attempt},
        )
        failure = _check(kind, world, rob)
        if failure is None:
            return world
        reason = failure
    raise ZestError(f"make_world({kind!r}, seed={seed}): no valid world in {cfg.max_attempts} attempts ({reason})")
