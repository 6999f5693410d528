"""RRT* over (x, y, psi) with the footprint cost (paper Algorithm 1; DESIGN §5).

How psi enters: a tree edge is a straight segment and the robot's heading along it is the
segment's heading, so psi of a node is the heading of the edge that reaches it; between edges
the robot rotates in place (the paper's footprint choice "allows the robot to rotate in place").
Rotation costs nothing (no distance travelled), but must be safe: every tree node must hold the
footprint at every heading (see :mod:`zestnav.planning.cost`); the start pose only needs its own
heading plus the rotation to its first edge. With ``PlannerConfig.node_check = "turn"`` a node
needs only the rotation its path makes there, from the heading of the edge reaching it to the
heading of each edge leaving it (checked when an edge is added, when a node is rewired, for the
rewired node's children, and by every smoothing shortcut). Nearest/near queries use the Euclidean (x, y)
distance, which with this convention is the metric of the state space.

Algorithm 1 steps, all inside one numba kernel run in batches of iterations:

- Sample: the goal with probability ``goal_bias``, else uniform over the map extent.
- Nearest: a compiled linear scan while the tree has fewer nodes than there are buckets, then
  spatial hashing (grid buckets over the map, ring search); Near: the buckets within r (at
  most 1024 neighbours are considered). No Python loop per node.
- Steer: at most ``step_m`` towards the sample; the new node must be node-valid (with
  ``node_check = "turn"``: the turn at its parent onto the new edge instead).
- Choose parent: minimum ``J(start, x) + J(x, x_new)`` over the near set (the nearest node is
  always a candidate), edges checked by footprint along the segment.
- Rewire: near nodes whose cost drops through ``x_new`` are re-parented and the change is
  propagated to their subtrees.
- Radius: fixed ``rewire_radius_m`` or ``min(rewire_radius_m, gamma sqrt(log n / n))``.
- Goal region: a node within ``goal_tolerance_m`` of the goal; the best such node is kept
  (anytime). ``stop_at_first_solution`` returns at the first one as printed in Algorithm 1.
  ``goal_connect`` (off by default) keeps extending towards a goal sample until blocked.
- Branch and bound: with ``c_min`` the smallest possible density, candidates that cannot
  improve (``J + c_min * distance >= best``) are skipped; this changes no result, only speed.

Determinism: random numbers come from ``numpy.random.default_rng(seed)`` in fixed-size
batches, so a given seed and iteration budget always give the same tree; a time budget (only
when set) may stop earlier.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.planning import _kernels as K
from zestnav.planning.config import PlannerConfig
from zestnav.planning.cost import CostField
from zestnav.planning.result import PlanResult
from zestnav.robot import RobotConfig
from zestnav.validation import as_float_array, as_pose2d

__all__ = ["rrt_star", "smooth_path", "parse_query"]

_MAX_NEAR = 1024
# istate layout
_N, _BEST, _ITERS, _FIRST, _NBX, _NBY, _CAP, _STOP = range(8)


@numba.njit(cache=True)
def _bucket_of(x, y, geo, nbx, nby):
    bs = geo[4]
    bx = int((x - geo[0]) / bs)
    by = int((y - geo[2]) / bs)
    bx = min(max(bx, 0), nbx - 1)
    by = min(max(by, 0), nby - 1)
    return bx, by


@numba.njit(cache=True)
def _nearest(nx, ny, bhead, bnext, geo, nbx, nby, qx, qy):
    cx, cy = _bucket_of(qx, qy, geo, nbx, nby)
    best = -1
    bd = np.inf
    bs = geo[4]
    max_ring = max(nbx, nby)
    for ring in range(max_ring + 1):
        for by in range(cy - ring, cy + ring + 1):
            if by < 0 or by >= nby:
                continue
            full = by == cy - ring or by == cy + ring
            bx = cx - ring
            while bx <= cx + ring:
                if 0 <= bx < nbx:
                    j = bhead[by * nbx + bx]
                    while j >= 0:
                        dx = nx[j] - qx
                        dy = ny[j] - qy
                        d = dx * dx + dy * dy
                        if d < bd:
                            bd = d
                            best = j
                        j = bnext[j]
                if full or ring == 0:
                    bx += 1
                else:
                    bx += 2 * ring
        if best >= 0 and math.sqrt(bd) <= ring * bs:
            break
    return best


@numba.njit(cache=True)
def _near(nx, ny, bhead, bnext, geo, nbx, nby, qx, qy, r, out):
    cx, cy = _bucket_of(qx, qy, geo, nbx, nby)
    rings = int(math.ceil(r / geo[4]))
    r2 = r * r
    m = 0
    for by in range(max(cy - rings, 0), min(cy + rings + 1, nby)):
        for bx in range(max(cx - rings, 0), min(cx + rings + 1, nbx)):
            j = bhead[by * nbx + bx]
            while j >= 0:
                dx = nx[j] - qx
                dy = ny[j] - qy
                if dx * dx + dy * dy <= r2 and m < out.shape[0]:
                    out[m] = j
                    m += 1
                j = bnext[j]
    return m


@numba.njit(cache=True)
def _edge(ctx, prm, geo, nx, ny, p, x, y):
    if p == 0:
        return K.root_edge_cost(ctx, prm, geo[7], geo[8], geo[9], x, y)
    return K.segment_cost(ctx, prm, nx[p], ny[p], x, y)


@numba.njit(cache=True)
def _heading_in(nx, ny, parent, geo, p):
    """Heading of the edge reaching tree node ``p`` (the start's heading at the root)."""
    if p == 0:
        return geo[9]
    q = parent[p]
    return math.atan2(ny[p] - ny[q], nx[p] - nx[q])


@numba.njit(cache=True)
def _children_turns_ok(ctx, prm, nx, ny, fchild, nsib, p, psi_in):
    """With the heading ``psi_in`` into node ``p``, the turn at ``p`` towards each of its children is valid."""
    ch = fchild[p]
    while ch >= 0:
        if not K.turn_ok(ctx, prm, nx[p], ny[p], psi_in, nx[ch], ny[ch]):
            return False
        ch = nsib[ch]
    return True


@numba.njit(cache=True)
def _rrt_chunk(ctx, prm, nx, ny, parent, cost, ecost, fchild, nsib, bnext, bhead, isgoal,
               geo, opts, istate, fstate, rand, near_i, near_c, stack):
    """Run ``rand.shape[0]`` RRT* iterations on the tree arrays (in place)."""
    step, goal_bias, tol = opts[0], opts[1], opts[2]
    fixed, rmax, gamma = opts[3] > 0.5, opts[4], opts[5]
    stop_first, c_min = opts[6] > 0.5, opts[7]
    connect = opts[8] > 0.5
    max_ext = int(opts[9]) if connect else 1
    turn = opts[10] > 0.5  # node_check "turn": check the turn at each node, not every heading
    gx, gy = geo[5], geo[6]
    nbx, nby, cap = istate[_NBX], istate[_NBY], istate[_CAP]
    for it in range(rand.shape[0]):
        n = istate[_N]
        if n >= cap or istate[_STOP] != 0:
            break
        istate[_ITERS] += 1
        # Sample
        if rand[it, 2] < goal_bias:
            qx, qy = gx, gy
        else:
            qx = geo[0] + rand[it, 0] * (geo[1] - geo[0])
            qy = geo[2] + rand[it, 1] * (geo[3] - geo[2])
        # Nearest, Steer
        if n <= nbx * nby:  # small tree: a linear scan beats walking many empty buckets
            inear = 0
            bd = np.inf
            for j in range(n):
                ddx = nx[j] - qx
                ddy = ny[j] - qy
                dj = ddx * ddx + ddy * ddy
                if dj < bd:
                    bd = dj
                    inear = j
        else:
            inear = _nearest(nx, ny, bhead, bnext, geo, nbx, nby, qx, qy)
        is_goal_sample = rand[it, 2] < goal_bias
        for _ext in range(max_ext):
            dx = qx - nx[inear]
            dy = qy - ny[inear]
            d = math.sqrt(dx * dx + dy * dy)
            if d < 1e-9:
                break
            if d > step:
                newx = nx[inear] + dx / d * step
                newy = ny[inear] + dy / d * step
            else:
                newx, newy = qx, qy
            if not turn and not K.node_valid(ctx, prm, newx, newy):
                break  # (with the turn check the edge's footprint covers the new node at its heading)
            # Near
            if fixed:
                r = rmax
            else:
                r = min(rmax, gamma * math.sqrt(math.log(n + 1.0) / (n + 1.0)))
            m = _near(nx, ny, bhead, bnext, geo, nbx, nby, newx, newy, r, near_i)
            has = False
            for j in range(m):
                if near_i[j] == inear:
                    has = True
                    break
            if not has:
                if m < near_i.shape[0]:
                    near_i[m] = inear
                    m += 1
                else:
                    near_i[m - 1] = inear
            # Choose parent
            best_par = -1
            best_c = np.inf
            best_e = 0.0
            for j in range(m):
                p = near_i[j]
                ddx = nx[p] - newx
                ddy = ny[p] - newy
                dd = math.sqrt(ddx * ddx + ddy * ddy)
                if cost[p] + c_min * dd >= best_c:
                    near_c[j] = np.nan
                    continue
                c = _edge(ctx, prm, geo, nx, ny, p, newx, newy)
                near_c[j] = c  # the rewire step reuses it for the reverse edge (segments are symmetric)
                if turn and c >= 0.0 and p != 0 and not K.turn_ok(
                        ctx, prm, nx[p], ny[p], _heading_in(nx, ny, parent, geo, p), newx, newy):
                    continue  # the edge is fine but the robot cannot turn onto it at p
                if c >= 0.0 and cost[p] + c < best_c:
                    best_c = cost[p] + c
                    best_par = p
                    best_e = c
            if best_par < 0:
                break
            hx = gx - newx
            hy = gy - newy
            to_goal = max(0.0, math.sqrt(hx * hx + hy * hy) - tol)
            if best_c + c_min * to_goal >= fstate[0]:
                break  # branch and bound: cannot improve the best solution
            # Add x_new
            k = n
            nx[k] = newx
            ny[k] = newy
            parent[k] = best_par
            cost[k] = best_c
            ecost[k] = best_e
            fchild[k] = -1
            nsib[k] = fchild[best_par]
            fchild[best_par] = k
            bx, by = _bucket_of(newx, newy, geo, nbx, nby)
            b = by * nbx + bx
            bnext[k] = bhead[b]
            bhead[b] = k
            istate[_N] = n + 1
            at_goal = math.sqrt(hx * hx + hy * hy) <= tol
            isgoal[k] = 1 if at_goal else 0
            if at_goal and best_c < fstate[0]:
                fstate[0] = best_c
                istate[_BEST] = k
                if istate[_FIRST] < 0:
                    istate[_FIRST] = istate[_ITERS]
            # Rewire
            for j in range(m):
                p = near_i[j]
                if p == best_par or p == 0:
                    continue
                ddx = nx[p] - newx
                ddy = ny[p] - newy
                dd = math.sqrt(ddx * ddx + ddy * ddy)
                if best_c + c_min * dd >= cost[p]:
                    continue
                c = near_c[j]
                if np.isnan(c):
                    c = K.segment_cost(ctx, prm, newx, newy, nx[p], ny[p])
                if c < 0.0:
                    continue
                nc = best_c + c
                if nc >= cost[p]:
                    continue
                if turn:
                    # the turn at x_new onto the edge to p, and p's turns onto its children's edges
                    # from the new incoming heading
                    if not K.turn_ok(ctx, prm, newx, newy, _heading_in(nx, ny, parent, geo, k), nx[p], ny[p]):
                        continue
                    if not _children_turns_ok(ctx, prm, nx, ny, fchild, nsib, p,
                                              math.atan2(ny[p] - newy, nx[p] - newx)):
                        continue
                # detach p from its parent's child list
                op = parent[p]
                q = fchild[op]
                if q == p:
                    fchild[op] = nsib[p]
                else:
                    while q >= 0:
                        if nsib[q] == p:
                            nsib[q] = nsib[p]
                            break
                        q = nsib[q]
                parent[p] = k
                ecost[p] = c
                nsib[p] = fchild[k]
                fchild[k] = p
                delta = nc - cost[p]
                top = 0
                stack[top] = p
                top += 1
                while top > 0:
                    top -= 1
                    q = stack[top]
                    cost[q] += delta
                    if isgoal[q] != 0 and cost[q] < fstate[0]:
                        fstate[0] = cost[q]
                        istate[_BEST] = q
                    ch = fchild[q]
                    while ch >= 0:
                        stack[top] = ch
                        top += 1
                        ch = nsib[ch]
            # goal connect: keep extending from the new node towards a goal sample
            if not (connect and is_goal_sample) or at_goal:
                break
            inear = k
            n = istate[_N]
            if n >= cap:
                break
        if stop_first and istate[_BEST] >= 0:
            istate[_STOP] = 1
            break


@numba.njit(cache=True)
def _shortcut_cost(ctx, prm, x, y, spsi, a, b, m, turn):
    """Cost of the straight segment from waypoint ``a`` to waypoint ``b`` (from the start,
    ``a == 0``, with the start's turn in place, as an RRT* root edge); -1.0 if invalid.

    With ``turn`` (``node_check = "turn"``) the turns at ``a`` (from the segment into ``a``) and at
    ``b`` (onto the segment to ``b + 1``, if ``b`` is not the last of the ``m`` waypoints) must be
    valid too."""
    if a == 0:
        c = K.root_edge_cost(ctx, prm, x[0], y[0], spsi, x[b], y[b])
    else:
        c = K.segment_cost(ctx, prm, x[a], y[a], x[b], y[b])
        if turn and c >= 0.0 and not K.turn_ok(ctx, prm, x[a], y[a], math.atan2(y[a] - y[a - 1], x[a] - x[a - 1]),
                                               x[b], y[b]):
            return -1.0
    if turn and c >= 0.0 and b < m - 1 and not K.turn_ok(ctx, prm, x[b], y[b],
                                                         math.atan2(y[b] - y[a], x[b] - x[a]), x[b + 1], y[b + 1]):
        return -1.0
    return c


@numba.njit(cache=True)
def _drop_between(x, y, e, m, a, b, c):
    """Remove waypoints ``a+1 .. b-1`` of the first ``m`` (edge costs ``e``), joining ``a`` and
    ``b`` by an edge of cost ``c``; returns the new number of waypoints."""
    shift = b - a - 1
    for t in range(a + 1, m - shift):
        x[t] = x[t + shift]
        y[t] = y[t + shift]
    e[a] = c
    for t in range(a + 1, m - 1 - shift):
        e[t] = e[t + shift]
    return m - shift


@numba.njit(cache=True)
def _smooth(ctx, prm, px, py, spsi, rand, turn):
    """Shortcut smoothing: replace a sub-path by a straight segment whenever that is valid and
    strictly cheaper. A greedy pass (farthest cheaper shortcut from each waypoint) then random
    pairs drawn from ``rand (K, 2)``. The cost never increases. Returns ``(x, y, cost)``;
    ``cost = -1.0`` (and the input unchanged) if a segment of the input path (or, with ``turn``, a
    turn at one of its waypoints) is invalid."""
    m = px.shape[0]
    x = px.copy()
    y = py.copy()
    e = np.empty(max(m - 1, 1))
    for i in range(m - 1):
        e[i] = _shortcut_cost(ctx, prm, x, y, spsi, i, i + 1, m, turn)
        if e[i] < 0.0:
            return x, y, -1.0
    i = 0
    while i < m - 2:
        acc = 0.0
        for t in range(i, m - 1):
            acc += e[t]
        j = m - 1
        while j >= i + 2:
            c = _shortcut_cost(ctx, prm, x, y, spsi, i, j, m, turn)
            if c >= 0.0 and c < acc - 1e-12:
                m = _drop_between(x, y, e, m, i, j, c)
                break
            acc -= e[j - 1]
            j -= 1
        i += 1
    for r in range(rand.shape[0]):
        if m < 3:
            break
        a = int(rand[r, 0] * m)
        b = int(rand[r, 1] * m)
        if a > b:
            a, b = b, a
        if b - a < 2 or b >= m:
            continue
        acc = 0.0
        for t in range(a, b):
            acc += e[t]
        c = _shortcut_cost(ctx, prm, x, y, spsi, a, b, m, turn)
        if c >= 0.0 and c < acc - 1e-12:
            m = _drop_between(x, y, e, m, a, b, c)
    tot = 0.0
    for t in range(m - 1):
        tot += e[t]
    return x[:m].copy(), y[:m].copy(), tot


def _with_headings(xy: NDArray[np.float64], start_psi: float) -> NDArray[np.float64]:
    """(M, 2) waypoints -> (M, 3) with psi = heading of the segment leaving each waypoint."""
    m = xy.shape[0]
    out = np.empty((m, 3))
    out[:, :2] = xy
    if m == 1:
        out[0, 2] = start_psi
        return out
    d = np.diff(xy, axis=0)
    out[:-1, 2] = np.arctan2(d[:, 1], d[:, 0])
    out[-1, 2] = out[-2, 2]
    return out


def parse_query(start: ArrayLike, goal: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate ``start (x, y, psi)`` and ``goal (x, y)`` (a goal heading, if given, is ignored).

    Raises
    ------
    InputError
        Wrong length or non-finite entries.
    """
    s = as_pose2d(start, "start")
    g = as_float_array(goal, "goal").reshape(-1)
    if g.shape[0] not in (2, 3):
        raise InputError(f"goal: expected (x, y) or (x, y, psi), got {g.shape[0]} values")
    return s, g[:2].copy()


def smooth_path(
    field: CostField, path: ArrayLike, start_psi: float, iterations: int, seed: int = 0
) -> tuple[NDArray[np.float64], float]:
    """Shortcut-smooth a valid waypoint path on ``field``; returns ``(path (M, 3), cost)``.

    The cost never increases: a shortcut is applied only if its segment is valid and strictly
    cheaper than the sub-path it replaces.

    Raises
    ------
    InputError
        ``path`` is not an ``(M, 2|3)`` finite array or one of its segments is invalid (see
        :meth:`CostField.path_cost`), ``start_psi`` is not finite, ``iterations`` or ``seed`` is
        negative or not an integer.
    """
    p = as_float_array(path, "path")
    if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] < 2:
        raise InputError(f"path: expected an (M, 2) or (M, 3) array, got shape {p.shape}")
    if not math.isfinite(start_psi):
        raise InputError(f"start_psi: expected a finite heading, got {start_psi!r}")
    if int(iterations) != iterations or iterations < 0:
        raise InputError(f"iterations: expected a non-negative integer, got {iterations!r}")
    seed = check_seed(seed)
    rng = np.random.default_rng(seed)
    rand = rng.random((int(iterations), 2))
    x, y, tot = _smooth(field.ctx, field.prm, np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                        float(start_psi), rand, field.config.node_check == "turn")
    if tot < 0.0:
        raise InputError("path: a segment leaves the map or crosses a lethal cell (or the start cannot "
                         "turn to the first segment, or with node_check 'turn' a waypoint's turn is "
                         "blocked); smoothing needs a valid path")
    return _with_headings(np.stack([x, y], axis=1), float(start_psi)), float(tot)


def _fail(status: str, message: str, t0: float, algorithm: str, iterations: int = 0, n_nodes: int = 0) -> PlanResult:
    return PlanResult(status=status, path=np.zeros((0, 3)), cost=float("inf"), iterations=iterations,
                      time_s=time.perf_counter() - t0, message=message, algorithm=algorithm, n_nodes=n_nodes)


def prepare_field(grid: GridMap, config: PlannerConfig | None, robot: RobotConfig | None,
                  field: CostField | None) -> CostField:
    """The cost field of a query: built from ``grid``/``config``/``robot``, or ``field`` if given.

    Raises
    ------
    InputError
        ``field`` is not a :class:`CostField`, was built from another grid object, or has
        another config than a given ``config``; or what :meth:`CostField.from_grid` raises.
    """
    if field is None:
        return CostField.from_grid(grid, config, robot)
    if not isinstance(field, CostField):
        raise InputError(f"field: expected a CostField, got {type(field).__name__}")
    if field.grid is not grid:
        raise InputError("field: it was built from another grid; pass the grid it was built from "
                         "(field.grid), or no field")
    if config is not None and config != field.config:
        raise InputError("config: differs from field.config (the field's config is the one used); "
                         "pass config=None or a field built with this config")
    return field


def check_seed(seed: object) -> int:
    """``seed`` as an int; InputError unless it is a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    return int(seed)


def _extent_text(grid: GridMap) -> str:
    x0, x1, y0, y1 = (float(v) for v in grid.extent_xy)
    return f"[{x0:g}, {x1:g}) x [{y0:g}, {y1:g})"


def check_endpoints(field: CostField, s: NDArray[np.float64], g: NDArray[np.float64], t0: float,
                    algorithm: str) -> PlanResult | None:
    """The failure result for an invalid start or goal, or None when both are valid."""
    grid = field.grid
    if not grid.contains_xy(s[:2]):
        return _fail("start_invalid", f"start ({s[0]:g}, {s[1]:g}) lies outside the map {_extent_text(grid)}",
                     t0, algorithm)
    if not field.pose_valid(*s):
        return _fail("start_invalid", f"start footprint at ({s[0]:g}, {s[1]:g}, {s[2]:g}) leaves the map "
                     "or covers a lethal cell", t0, algorithm)
    if not grid.contains_xy(g):
        return _fail("goal_invalid", f"goal ({g[0]:g}, {g[1]:g}) lies outside the map {_extent_text(grid)}",
                     t0, algorithm)
    if not field.node_valid(*g):
        return _fail("goal_invalid", f"goal ({g[0]:g}, {g[1]:g}): the footprint leaves the map or covers a "
                     "lethal cell at some heading", t0, algorithm)
    return None


def _alloc_tree(cap: int) -> tuple[NDArray, ...]:
    """Uninitialized tree arrays (the kernel writes every field of a node when adding it)."""
    f = np.empty
    return (f(cap), f(cap), f(cap, dtype=np.int64), f(cap), f(cap), f(cap, dtype=np.int64),
            f(cap, dtype=np.int64), f(cap, dtype=np.int64), f(cap, dtype=np.uint8), f(cap, dtype=np.int64))


def _grow_tree(tree: tuple[NDArray, ...], cap: int) -> tuple[NDArray, ...]:
    new = _alloc_tree(cap)
    for a, b in zip(tree, new):
        b[: len(a)] = a
    return new


def rrt_star(
    grid: GridMap,
    start: ArrayLike,
    goal: ArrayLike,
    config: PlannerConfig | None = None,
    seed: int = 0,
    *,
    robot: RobotConfig | None = None,
    field: CostField | None = None,
) -> PlanResult:
    """RRT* (Algorithm 1) from ``start (x, y, psi)`` to the goal region around ``goal (x, y)``.

    Parameters
    ----------
    grid : GridMap
        Layers ``cvar`` and ``count`` (required), ``occupancy`` (optional, missing = free).
    start : (3,) array_like
        Start pose in the map frame.
    goal : (2,) array_like
        Goal position in the map frame (a third entry, a heading, is ignored).
    config : PlannerConfig, optional
        Weights, budgets, radii (defaults: ``PlannerConfig()``).
    seed : int
        Seed of the sampler; same seed + iteration budget = same result.
    robot : RobotConfig, optional
        Robot size for the footprint (defaults: ``RobotConfig()``).
    field : CostField, optional
        A prepared cost field of ``grid`` to reuse (its memo survives between queries).

    Returns
    -------
    PlanResult
        Never None; see :class:`PlanResult` for statuses.

    Raises
    ------
    InputError
        Bad start/goal, missing layers, NaN in a used layer, wrong config type, a negative or
        non-integer seed, a ``field`` of another grid (see :func:`prepare_field`).
    """
    t0 = time.perf_counter()
    s, g = parse_query(start, goal)
    seed = check_seed(seed)
    cf = prepare_field(grid, config, robot, field)
    cfg = cf.config
    bad = check_endpoints(cf, s, g, t0, "rrt_star")
    if bad is not None:
        return bad
    if math.hypot(g[0] - s[0], g[1] - s[1]) <= cfg.goal_tolerance_m:
        return PlanResult(status="ok", path=s.reshape(1, 3).copy(), cost=0.0, iterations=0,
                          time_s=time.perf_counter() - t0, message="start lies in the goal region",
                          n_nodes=1, first_solution_iteration=0, first_solution_time_s=0.0,
                          cost_before_smoothing=0.0)
    x0, x1, y0, y1 = grid.extent_xy
    rmax = cfg.rewire_radius_m
    bs = max(2.0 * grid.resolution_m, min(cfg.step_m, rmax) / 2.0)
    nbx = max(1, int(math.ceil((x1 - x0) / bs)))
    nby = max(1, int(math.ceil((y1 - y0) / bs)))
    area = (x1 - x0) * (y1 - y0)
    gamma = cfg.rewire_gamma if cfg.rewire_gamma is not None else 2.0 * math.sqrt(1.5 * area / math.pi)
    cap_max = int(min(cfg.max_nodes, cfg.max_iterations + 1))
    cap = min(cap_max, 4096)
    tree = _alloc_tree(cap)
    bhead = np.full(nbx * nby, -1, dtype=np.int64)
    near_i = np.empty(_MAX_NEAR, dtype=np.int64)
    near_c = np.empty(_MAX_NEAR)
    geo = np.array([x0, x1, y0, y1, bs, g[0], g[1], s[0], s[1], s[2]], dtype=np.float64)
    opts = np.array([cfg.step_m, cfg.goal_bias, cfg.goal_tolerance_m, 1.0 if cfg.rewire == "fixed" else 0.0,
                     rmax, gamma, 1.0 if cfg.stop_at_first_solution else 0.0, cf.c_min,
                     1.0 if cfg.goal_connect else 0.0,
                     max(1.0, math.ceil(math.hypot(x1 - x0, y1 - y0) / cfg.step_m)),
                     1.0 if cfg.node_check == "turn" else 0.0], dtype=np.float64)
    istate = np.array([1, -1, 0, -1, nbx, nby, cap, 0], dtype=np.int64)
    fstate = np.array([np.inf])
    nx, ny, parent, cost, ecost, fchild, nsib, bnext, isgoal, stack = tree
    nx[0], ny[0], cost[0], parent[0], fchild[0], nsib[0], bnext[0], isgoal[0] = s[0], s[1], 0.0, -1, -1, -1, -1, 0
    bx = min(max(int((s[0] - x0) / bs), 0), nbx - 1)
    by = min(max(int((s[1] - y0) / bs), 0), nby - 1)
    bhead[by * nbx + bx] = 0

    rng = np.random.default_rng(seed)
    budget_t = cfg.time_budget_s
    chunk = 16
    first_time = float("nan")
    while istate[_ITERS] < cfg.max_iterations and istate[_STOP] == 0:
        if istate[_N] >= istate[_CAP]:
            if istate[_CAP] >= cap_max:
                break
            tree = _grow_tree(tree, min(cap_max, 2 * int(istate[_CAP])))
            nx, ny, parent, cost, ecost, fchild, nsib, bnext, isgoal, stack = tree
            istate[_CAP] = len(nx)
        n_it = int(min(chunk, cfg.max_iterations - istate[_ITERS]))
        rand = rng.random((n_it, 3))
        _rrt_chunk(cf.ctx, cf.prm, nx, ny, parent, cost, ecost, fchild, nsib, bnext, bhead, isgoal,
                   geo, opts, istate, fstate, rand, near_i, near_c, stack)
        now = time.perf_counter() - t0
        if istate[_FIRST] >= 0 and math.isnan(first_time):
            first_time = now
        if budget_t is not None and now >= budget_t:
            break
        chunk = min(chunk * 2, 256)
    iters = int(istate[_ITERS])
    n_nodes = int(istate[_N])
    best = int(istate[_BEST])
    if best < 0:
        why = "tree full (max_nodes)" if n_nodes >= cap_max else "budget exhausted"
        return _fail("unreachable", f"no path reaches the goal region ({why} after {iters} iterations, "
                     f"{n_nodes} nodes); the goal may be walled in", t0, "rrt_star", iters, n_nodes)
    chain = []
    j = best
    while j >= 0:
        chain.append(j)
        j = int(parent[j])
    chain.reverse()
    raw_xy = np.stack([nx[chain], ny[chain]], axis=1)
    raw_cost = float(cost[best])
    if cfg.smoothing_iterations > 0:
        path, total = smooth_path(cf, raw_xy, float(s[2]), cfg.smoothing_iterations, seed)
    else:
        path, total = _with_headings(raw_xy, float(s[2])), raw_cost
    if total > raw_cost:  # cannot happen (shortcuts only lower the cost); keep the raw path if it did
        path, total = _with_headings(raw_xy, float(s[2])), raw_cost
    return PlanResult(status="ok", path=path, cost=total, iterations=iters, time_s=time.perf_counter() - t0,
                      message=f"path of {len(path)} waypoints, cost {total:.4g} (raw {raw_cost:.4g}) after "
                              f"{iters} iterations, {n_nodes} nodes",
                      algorithm="rrt_star", n_nodes=n_nodes, first_solution_iteration=int(istate[_FIRST]),
                      first_solution_time_s=first_time, cost_before_smoothing=raw_cost)
