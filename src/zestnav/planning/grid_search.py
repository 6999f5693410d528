"""Optimal reference planner: A* on the (x, y) grid with the same cost as RRT* (DESIGN §5).

Graph: the centres of the grid cells; an edge joins a cell to each neighbour of the chosen
connectivity (4, 8, or 16 = 8 plus the knight moves (±1, ±2), (±2, ±1)). The edge cost is the
same segment integral RRT* uses (:func:`~zestnav.planning.cost.CostField.segment_cost`:
footprint aligned with the edge, validity along it), and every cell on the path must hold the
footprint at every heading (node validity: the heading-independent *swept* footprint, so the
robot can turn in place at each waypoint). The start pose connects to every node-valid cell
centre within ``step_m`` (and always to its own cell and that cell's neighbours) by a rotation
in place plus a segment, exactly like an RRT* root edge — so a start squeezed into a passage
where the robot cannot turn can still drive out straight; the goal cell's centre connects to
the exact goal.

Every grid path is therefore a feasible RRT* path with the same cost, and A* (heuristic
``c_min * euclidean distance``, consistent because every density is >= ``c_min``) returns the
cheapest one: the optimum over paths through cell centres. Continuous (any-angle) paths can be
cheaper: with 16-connectivity straight-line lengths are overstated by at most ~2.7 %
(8-connectivity: up to ~8 %), so RRT* / optimum ratios slightly below 1 are possible.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
from numpy.typing import ArrayLike

from zestnav.mapping.grid import GridMap
from zestnav.planning import _kernels as K
from zestnav.planning.config import PlannerConfig
from zestnav.planning.cost import CostField
from zestnav.planning.footprint import heading_bin
from zestnav.planning.result import PlanResult
from zestnav.planning.rrt import _fail, _with_headings, check_endpoints, parse_query, prepare_field
from zestnav.robot import RobotConfig

__all__ = ["grid_search", "MOVES"]

_M4 = [(0, 1), (1, 0), (0, -1), (-1, 0)]
_M8 = _M4 + [(1, 1), (1, -1), (-1, 1), (-1, -1)]
_M16 = _M8 + [(1, 2), (2, 1), (-1, 2), (-2, 1), (1, -2), (2, -1), (-1, -2), (-2, -1)]
#: Neighbour offsets ``(d_iy, d_ix)`` per connectivity.
MOVES = {4: np.array(_M4, dtype=np.int64), 8: np.array(_M8, dtype=np.int64), 16: np.array(_M16, dtype=np.int64)}


@numba.njit(cache=True)
def _sift_up(hk, hv, pos, i):
    while i > 0:
        p = (i - 1) // 2
        if hk[p] <= hk[i]:
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        pos[hv[p]] = p
        pos[hv[i]] = i
        i = p


@numba.njit(cache=True)
def _heap_set(hk, hv, pos, size, key, v):
    """Insert cell ``v`` with ``key`` or lower its key (indexed binary heap); returns the size."""
    i = pos[v]
    if i < 0:
        i = size
        hk[i] = key
        hv[i] = v
        pos[v] = i
        size += 1
    else:
        hk[i] = key
    _sift_up(hk, hv, pos, i)
    return size


@numba.njit(cache=True)
def _heap_pop(hk, hv, pos, size):
    """Remove the minimum; returns ``(v, new_size)``."""
    v = hv[0]
    pos[v] = -2  # popped
    size -= 1
    if size > 0:
        hk[0] = hk[size]
        hv[0] = hv[size]
        pos[hv[0]] = 0
        i = 0
        while True:
            a = 2 * i + 1
            if a >= size:
                break
            b = a + 1
            c = a if (b >= size or hk[a] <= hk[b]) else b
            if hk[i] <= hk[c]:
                break
            hk[c], hk[i] = hk[i], hk[c]
            hv[c], hv[i] = hv[i], hv[c]
            pos[hv[c]] = c
            pos[hv[i]] = i
            i = c
    return v, size


def move_tables(conn: int, n_bins: int) -> tuple[np.ndarray, ...]:
    """Per move: the crossed cells relative to the source cell, their length fractions, the
    folded heading bin and the length in cells — the walk :func:`segment_cost` performs between
    two cell centres, precomputed once (same corner rule, same canonical direction)."""
    moves = MOVES[conn]
    walks = []
    for dy, dx in moves:
        if dx < 0 or (dx == 0 and dy < 0):       # canonical order as in segment_cost
            fx, fy, gx, gy = 0.5 + dx, 0.5 + dy, 0.5, 0.5
        else:
            fx, fy, gx, gy = 0.5, 0.5, 0.5 + dx, 0.5 + dy
        walks.append(K.walk_cells(fx, fy, gx, gy))
    m = max(len(wk) for wk in walks)
    cells = np.zeros((len(moves), m, 2), dtype=np.int64)
    frac = np.zeros((len(moves), m))
    ncell = np.zeros(len(moves), dtype=np.int64)
    kbin = np.zeros(len(moves), dtype=np.int64)
    length = np.zeros(len(moves))
    for t, ((dy, dx), wk) in enumerate(zip(moves, walks)):
        ncell[t] = len(wk)
        for q, (cy, cx, fr) in enumerate(wk):
            cells[t, q] = (cy, cx)
            frac[t, q] = fr
        cdx, cdy = (-dx, -dy) if (dx < 0 or (dx == 0 and dy < 0)) else (dx, dy)
        kbin[t] = K.fold_bin(heading_bin(math.atan2(cdy, cdx), n_bins), n_bins)
        length[t] = math.hypot(dx, dy)
    return moves, cells, frac, ncell, kbin, length


@numba.njit(cache=True)
def _astar(ctx, prm, moves, mcells, mfrac, mncell, mkbin, mlen, sx, sy, spsi, giy, gix, gx, gy, c_min,
           root_radius):
    h, w = ctx[0].shape
    ox, oy, res = prm[0], prm[1], prm[2]
    n = h * w
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, dtype=np.int64)
    hk = np.empty(n)
    hv = np.empty(n, dtype=np.int64)
    pos = np.full(n, -1, dtype=np.int64)  # heap slot of a cell; -1 never queued, -2 closed
    size = 0
    siy, six = K.cell_of(prm, sx, sy)
    rc = int(math.ceil(root_radius / res)) + 2
    for iy in range(siy - rc, siy + rc + 1):
        for ix in range(six - rc, six + rc + 1):
            if iy < 0 or iy >= h or ix < 0 or ix >= w:
                continue
            dy0 = iy - siy
            dx0 = ix - six
            is_move = dx0 * dx0 + dy0 * dy0 <= 2 or (dx0 * dx0 + dy0 * dy0 == 5 and moves.shape[0] == 16)
            cx = ox + (ix + 0.5) * res
            cy = oy + (iy + 0.5) * res
            if not is_move and math.hypot(cx - sx, cy - sy) > root_radius:
                continue
            if not K.node_valid_cell(ctx, iy, ix):
                continue
            c = K.root_edge_cost(ctx, prm, sx, sy, spsi, cx, cy)
            if c < 0.0:
                continue
            v = iy * w + ix
            if c < dist[v]:
                dist[v] = c
                prev[v] = -2  # from the start pose
                hx = gx - cx
                hy = gy - cy
                size = _heap_set(hk, hv, pos, size, c + c_min * math.sqrt(hx * hx + hy * hy), v)
    goal = giy * w + gix
    expanded = 0
    nflag = ctx[8]
    dflag = ctx[7]
    dcache = ctx[6]
    while size > 0:
        v, size = _heap_pop(hk, hv, pos, size)
        expanded += 1
        if v == goal:
            break
        iy = v // w
        ix = v - iy * w
        dv = dist[v]
        for t in range(moves.shape[0]):
            jy = iy + moves[t, 0]
            jx = ix + moves[t, 1]
            if jy < 0 or jy >= h or jx < 0 or jx >= w:
                continue
            u = jy * w + jx
            if pos[u] == -2:
                continue
            nf = nflag[jy, jx]
            if nf == 2 or (nf == 0 and not K.node_valid_cell(ctx, jy, jx)):
                continue
            k = mkbin[t]
            c = 0.0
            ok = True
            for q in range(mncell[t]):
                cy = iy + mcells[t, q, 0]
                cx = ix + mcells[t, q, 1]
                if cy < 0 or cy >= h or cx < 0 or cx >= w:
                    ok = False
                    break
                f = dflag[k, cy, cx]
                if f == 1:
                    d = dcache[k, cy, cx]
                elif f == 2:
                    ok = False
                    break
                else:
                    d = K._density_miss(ctx, prm, cy, cx, k)
                    if d < 0.0:
                        ok = False
                        break
                c += mfrac[t, q] * d
            if not ok:
                continue
            nd = dv + c * mlen[t] * res
            if nd < dist[u]:
                dist[u] = nd
                prev[u] = v
                hx = gx - (ox + (jx + 0.5) * res)
                hy = gy - (oy + (jy + 0.5) * res)
                size = _heap_set(hk, hv, pos, size, nd + c_min * math.sqrt(hx * hx + hy * hy), u)
    return dist, prev, expanded


def grid_search(
    grid: GridMap,
    start: ArrayLike,
    goal: ArrayLike,
    config: PlannerConfig | None = None,
    *,
    robot: RobotConfig | None = None,
    field: CostField | None = None,
) -> PlanResult:
    """Cheapest path through cell centres (A*), the optimal reference of :func:`plan`.

    Parameters
    ----------
    grid : GridMap
        Layers ``cvar`` and ``count`` (required), ``occupancy`` (optional, missing = free).
    start : (3,) array_like
        Start pose ``(x, y, psi)``, map frame.
    goal : (2,) array_like
        Goal position ``(x, y)``; the path ends exactly there.
    config : PlannerConfig, optional
        Cost weights, footprint and ``grid_connectivity`` (4, 8 or 16; default 16).
    robot : RobotConfig, optional
        Robot size for the footprint.
    field : CostField, optional
        A prepared cost field of ``grid`` to reuse.

    Returns
    -------
    PlanResult
        ``algorithm="grid_search"``, ``iterations`` = cells expanded, ``n_nodes`` = cells
        reached. ``"unreachable"`` means no path exists at all under these rules.

    Raises
    ------
    InputError
        Bad start/goal, missing layers, NaN in a used layer, wrong config type, a ``field`` of
        another grid (see :func:`~zestnav.planning.rrt.prepare_field`).
    """
    t0 = time.perf_counter()
    s, g = parse_query(start, goal)
    cf = prepare_field(grid, config, robot, field)
    bad = check_endpoints(cf, s, g, t0, "grid_search")
    if bad is not None:
        return bad
    conn = int(cf.config.grid_connectivity)
    giy, gix = (int(v) for v in grid.world_to_cell(g))
    tables = move_tables(conn, cf.model.n_bins)
    dist, prev, expanded = _astar(cf.ctx, cf.prm, *tables, float(s[0]), float(s[1]), float(s[2]),
                                  giy, gix, float(g[0]), float(g[1]), cf.c_min, float(cf.config.step_m))
    h, w = grid.shape
    goal_v = giy * w + gix
    reached = int(np.isfinite(dist).sum())
    if not np.isfinite(dist[goal_v]):
        return _fail("unreachable", f"no path through cell centres ({conn}-connected) joins start and goal; "
                     f"{reached} cells reachable", t0, "grid_search", expanded, reached)
    cells = []
    v = goal_v
    while v >= 0:
        cells.append(v)
        v = int(prev[v])
    cells.reverse()
    cells_a = np.asarray(cells)
    centers = grid.cell_center(cells_a // w, cells_a % w)
    pts = [s[:2].copy()]
    for c in centers:
        if not np.array_equal(c, pts[-1]):
            pts.append(c)
    if not np.array_equal(g, pts[-1]):
        pts.append(g.copy())
    xy = np.asarray(pts)
    total = cf.path_cost(xy, start_psi=float(s[2]))
    if not math.isfinite(total):  # defensive: the last sub-cell hop is inside a node-valid cell
        return _fail("unreachable", "the final hop from the goal cell centre to the goal is invalid",
                     t0, "grid_search", expanded, reached)
    path = _with_headings(xy, float(s[2]))
    return PlanResult(status="ok", path=path, cost=total, iterations=int(expanded),
                      time_s=time.perf_counter() - t0,
                      message=f"optimal {conn}-connected grid path of {len(path)} waypoints, cost {total:.4g}, "
                              f"{expanded} cells expanded",
                      algorithm="grid_search", n_nodes=reached, first_solution_iteration=int(expanded),
                      first_solution_time_s=time.perf_counter() - t0, cost_before_smoothing=total)
