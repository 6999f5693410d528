"""RRT* (Algorithm 1), shortcut smoothing and the grid-search reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from zestnav.errors import InputError
from zestnav.planning import CostField, PlannerConfig, grid_search, plan, smooth_path
from zestnav.planning.footprint import lethal_mask

FAST = PlannerConfig(max_iterations=3000)


def dense_samples(path, step):
    pts = [path[0, :2]]
    heads = []
    for a, b in zip(path[:-1, :2], path[1:, :2]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        t = (np.arange(n) + 0.5) / n
        seg = a + t[:, None] * (b - a)
        pts.extend(seg)
        heads.extend([math.atan2(b[1] - a[1], b[0] - a[0])] * n)
    return np.asarray(pts[1:]), np.asarray(heads)


def assert_path_safe(grid, res, cfg=PlannerConfig()):
    """Every densely sampled point of the path: its cell is not lethal and the footprint
    along the segment heading is valid."""
    assert res.status == "ok"
    pts, heads = dense_samples(res.path, grid.resolution_m / 4)
    lethal = lethal_mask(grid, cfg.cvar_lethal)
    iy, ix = grid.world_to_cell(pts)
    assert grid.contains_xy(pts).all()
    assert not lethal[iy, ix].any()
    f = CostField.from_grid(grid, cfg)
    assert all(f.pose_valid(x, y, p) for (x, y), p in zip(pts, heads))


@pytest.mark.parametrize("seed,connect", [(0, False), (1, False), (2, False), (3, True)])
def test_maze_single_corridor(maps, seed, connect):
    g = maps.maze_grid()
    res = plan(g, (0.5, 0.5, 0.0), (5.5, 5.5), FAST.replace(goal_connect=connect), seed=seed)
    assert res.status == "ok", res.message
    assert_path_safe(g, res)
    # the path crosses wall 1 (y ~ 1.95) inside gap 1 and wall 2 (y ~ 4.05) inside gap 2
    pts, _ = dense_samples(res.path, 0.02)
    at1 = pts[np.abs(pts[:, 1] - 1.95) < 0.02, 0]
    at2 = pts[np.abs(pts[:, 1] - 4.05) < 0.02, 0]
    assert len(at1) and np.all((at1 > 4.8) & (at1 < 5.6))
    assert len(at2) and np.all((at2 > 0.4) & (at2 < 1.2))
    assert np.allclose(res.path[0, :2], (0.5, 0.5))
    assert np.hypot(*(res.path[-1, :2] - (5.5, 5.5))) <= FAST.goal_tolerance_m + 1e-9
    assert res.cost == pytest.approx(CostField.from_grid(g).path_cost(res.path, start_psi=0.0))


@pytest.mark.parametrize("seed", [3, 4, 5, 6])
def test_close_to_grid_optimum(maps, seed):
    g = maps.clutter_grid(seed)
    start, goal = (0.5, 0.5, 0.3), (5.5, 5.5)
    ref = grid_search(g, start, goal)
    assert ref.status == "ok", ref.message
    res = plan(g, start, goal, PlannerConfig(max_iterations=6000), seed=seed)
    assert res.status == "ok", res.message
    assert_path_safe(g, res)
    assert res.cost <= 1.2 * ref.cost
    assert res.cost <= res.cost_before_smoothing + 1e-12


def test_deterministic_for_seed(maps):
    g = maps.clutter_grid(7)
    a = plan(g, (0.5, 0.5, 0.0), (5.5, 5.5), FAST, seed=11)
    b = plan(g, (0.5, 0.5, 0.0), (5.5, 5.5), FAST, seed=11)
    assert a.status == b.status == "ok"
    assert np.array_equal(a.path, b.path) and a.cost == b.cost and a.iterations == b.iterations


def test_goal_walled_in_is_unreachable(maps):
    occ = np.zeros((60, 60))
    occ[40:56, 40] = occ[40:56, 55] = 1.0
    occ[40, 40:56] = occ[55, 40:56] = 1.0
    g = maps.make_grid(60, 60, occupancy=occ)
    res = plan(g, (0.5, 0.5, 0.0), (4.75, 4.75), PlannerConfig(max_iterations=1500))
    assert res.status == "unreachable" and res.path.shape == (0, 3) and math.isinf(res.cost)
    assert "goal" in res.message
    assert grid_search(g, (0.5, 0.5, 0.0), (4.75, 4.75)).status == "unreachable"


def test_invalid_start_and_goal(maps):
    occ = np.zeros((40, 40))
    occ[5, 5] = 1.0
    occ[30, 30] = 1.0
    g = maps.make_grid(40, 40, occupancy=occ)
    for fn in (plan, grid_search):
        r = fn(g, (0.55, 0.55, 0.0), (3.5, 3.5))
        assert r.status == "start_invalid" and "start" in r.message
        r = fn(g, (-1.0, 0.5, 0.0), (3.5, 3.5))
        assert r.status == "start_invalid"
        r = fn(g, (1.5, 1.5, 0.0), (3.05, 3.05))
        assert r.status == "goal_invalid" and "goal" in r.message
        r = fn(g, (1.5, 1.5, 0.0), (9.0, 1.0))
        assert r.status == "goal_invalid"


def test_nan_layer_and_bad_arguments(maps):
    g = maps.make_grid(20, 20)
    bad = g.with_layers(count=np.full((20, 20), np.nan))
    with pytest.raises(ValueError, match="count"):
        plan(bad, (0.5, 0.5, 0.0), (1.5, 1.5))
    with pytest.raises(ValueError, match="count"):
        grid_search(bad, (0.5, 0.5, 0.0), (1.5, 1.5))
    for layer in ("cvar", "occupancy"):              # one NaN cell is enough, far from the query
        arr = g[layer].copy()
        arr[19, 19] = np.nan
        for fn in (plan, grid_search):
            with pytest.raises(ValueError, match=layer):
                fn(g.with_layers(**{layer: arr}), (0.5, 0.5, 0.0), (1.5, 1.5))
    with pytest.raises(InputError, match="start"):
        plan(g, (0.5, 0.5), (1.5, 1.5))
    with pytest.raises(InputError, match="goal"):
        plan(g, (0.5, 0.5, 0.0), (np.nan, 1.5))
    with pytest.raises(InputError, match="config"):
        plan(g, (0.5, 0.5, 0.0), (1.5, 1.5), config={"step_m": 1.0})
    for seed in (-1, 1.5, "0", True):
        with pytest.raises(InputError, match="seed"):
            plan(g, (0.5, 0.5, 0.0), (1.5, 1.5), seed=seed)
    other = CostField.from_grid(maps.make_grid(20, 20))
    for fn in (plan, grid_search):
        with pytest.raises(InputError, match="another grid"):
            fn(g, (0.5, 0.5, 0.0), (1.5, 1.5), field=other)
        with pytest.raises(InputError, match="field: expected a CostField"):
            fn(g, (0.5, 0.5, 0.0), (1.5, 1.5), field="cached")
        with pytest.raises(InputError, match="differs from field.config"):
            fn(g, (0.5, 0.5, 0.0), (1.5, 1.5), PlannerConfig(w1=3.0), field=CostField.from_grid(g))
    own = CostField.from_grid(g, FAST)
    assert plan(g, (0.5, 0.5, 0.0), (1.5, 1.5), FAST, field=own).ok      # the same config is fine
    r = grid_search(g, (0.5, 0.5, 0.0), (9.0, 1.0))
    assert r.status == "goal_invalid" and "[0, 2) x [0, 2)" in r.message


def test_start_in_goal_region(maps):
    g = maps.make_grid(20, 20)
    r = plan(g, (1.0, 1.0, 0.7), (1.05, 1.0))
    assert r.status == "ok" and r.path.shape == (1, 3) and r.cost == 0.0 and r.path[0, 2] == 0.7


def test_time_budget_stops_early(maps):
    g = maps.clutter_grid(8)
    full_cfg = PlannerConfig(max_iterations=10_000_000, max_nodes=8_000, smoothing_iterations=0)
    full = plan(g, (0.5, 0.5, 0.0), (5.5, 5.5), full_cfg)         # runs until the tree is full
    assert full.n_nodes == 8_000
    r = plan(g, (0.5, 0.5, 0.0), (5.5, 5.5), full_cfg.replace(time_budget_s=0.01))
    assert r.status in ("ok", "unreachable") and r.iterations < full.iterations and r.n_nodes < 8_000


def test_stop_at_first_solution(maps):
    g = maps.clutter_grid(9)
    cfg = PlannerConfig(max_iterations=20000, stop_at_first_solution=True, smoothing_iterations=0)
    r = plan(g, (0.5, 0.5, 0.0), (5.5, 5.5), cfg)
    assert r.status == "ok" and r.iterations == r.first_solution_iteration < 20000
    assert r.cost == r.cost_before_smoothing


def test_smoothing_never_increases_cost(maps):
    g = maps.clutter_grid(10)
    ref = grid_search(g, (0.5, 0.5, 0.0), (5.5, 5.5))
    f = CostField.from_grid(g)
    for seed in range(3):
        path, cost = smooth_path(f, ref.path, 0.0, iterations=50, seed=seed)
        assert cost <= ref.cost + 1e-9
        assert cost == pytest.approx(f.path_cost(path, start_psi=0.0))
        assert np.allclose(path[0, :2], ref.path[0, :2]) and np.allclose(path[-1, :2], ref.path[-1, :2])
    # a zigzag in open space is straightened
    zig = np.array([[0.5, 0.5], [1.0, 1.5], [1.5, 0.5], [2.0, 1.5], [2.5, 0.5]])
    path, cost = smooth_path(CostField.from_grid(maps.make_grid(20, 30)), zig, 0.0, 10)
    assert len(path) == 2 and cost < CostField.from_grid(maps.make_grid(20, 30)).path_cost(zig)


def test_smooth_path_rejects_invalid_paths_and_arguments(maps):
    occ = np.zeros((20, 30))
    occ[:, 15] = 1.0                                  # a wall across the map at x = 1.5 m
    f = CostField.from_grid(maps.make_grid(20, 30, occupancy=occ))
    through_wall = np.array([[0.5, 1.0], [1.0, 1.0], [2.5, 1.0]])
    with pytest.raises(InputError, match="segment"):
        smooth_path(f, through_wall, 0.0, 10)
    ok = np.array([[0.5, 1.0], [1.0, 1.0]])
    with pytest.raises(InputError, match="start_psi"):
        smooth_path(f, ok, np.nan, 10)
    with pytest.raises(InputError, match="iterations"):
        smooth_path(f, ok, 0.0, -1)
    path, cost = smooth_path(f, ok, 0.0, 0)
    assert path.shape == (2, 3) and cost == pytest.approx(f.path_cost(ok, start_psi=0.0))


def test_headings_follow_segments(maps):
    r = plan(maps.clutter_grid(3), (0.5, 0.5, 0.0), (5.5, 5.5), FAST)
    d = np.diff(r.path[:, :2], axis=0)
    assert np.allclose(r.path[:-1, 2], np.arctan2(d[:, 1], d[:, 0]))


@pytest.mark.parametrize("conn", [8, 16])
def test_grid_search_matches_scipy_dijkstra(maps, conn):
    """A* result equals a brute-force Dijkstra over the same graph (scipy.sparse.csgraph)."""
    g = maps.clutter_grid(12, h=18, w=18, n_blocks=4)
    cfg = PlannerConfig(grid_connectivity=conn, step_m=0.05)   # start: only the ordinary moves
    f = CostField.from_grid(g, cfg)
    from zestnav.planning.grid_search import MOVES
    h, w = g.shape
    rows, cols, vals = [], [], []
    for iy in range(h):
        for ix in range(w):
            if not f.node_valid(*g.cell_center(iy, ix)):
                continue
            for dy, dx in MOVES[conn]:
                jy, jx = iy + dy, ix + dx
                if 0 <= jy < h and 0 <= jx < w and f.node_valid(*g.cell_center(jy, jx)):
                    c = f.segment_cost(g.cell_center(iy, ix), g.cell_center(jy, jx))
                    if np.isfinite(c):
                        rows.append(iy * w + ix)
                        cols.append(jy * w + jx)
                        vals.append(c)
    m = sp.csr_matrix((vals, (rows, cols)), shape=(h * w, h * w))
    start, goal = (0.15, 0.15, 0.0), (1.65, 1.65)      # both at cell centres
    d = dijkstra(m, indices=1 * w + 1)
    r = grid_search(g, start, goal, cfg)
    assert r.status == "ok"
    assert r.cost == pytest.approx(d[16 * w + 16], rel=1e-9)


def test_grid_search_uniform_map_near_straight_line(maps):
    g = maps.make_grid(40, 40, cvar=0.6, count=4.0)
    cfg = PlannerConfig()
    dens = math.exp(-cfg.w1 * 0.6) + cfg.w2 * math.exp(cfg.kappa_b - 4.0)
    r = grid_search(g, (0.25, 0.25, math.atan2(2, 1)), (3.45, 1.85))
    straight = dens * math.hypot(3.2, 1.6)
    assert straight - 1e-9 <= r.cost <= 1.03 * straight      # 16-connected: knight move is exact here
    r8 = grid_search(g, (0.25, 0.25, 0.0), (3.45, 1.85), PlannerConfig(grid_connectivity=8))
    assert r8.cost >= r.cost - 1e-12
    assert plan(g, (0.25, 0.25, 0.0), (3.45, 1.85), PlannerConfig(algorithm="grid_search")).algorithm == "grid_search"


def test_start_heading_matters_in_a_tight_corridor(maps):
    """A one-cell-wide corridor: the footprint fits along it (psi = 0) but not across it, so
    the robot may leave it straight ahead but could not have been placed turned by 90 deg."""
    occ = np.zeros((40, 60))
    occ[18, 0:12] = 1.0
    occ[20, 0:12] = 1.0                                  # corridor = row 19, x in [0, 1.2) m
    g = maps.make_grid(40, 60, occupancy=occ)
    start = (0.35, 1.95)
    for fn in (plan, grid_search):
        r = fn(g, (*start, 0.0), (4.5, 1.95))
        assert r.status == "ok", r.message
        assert_path_safe(g, r)
        assert abs(r.path[0, 2]) < 0.2                   # leaves along the corridor
        assert fn(g, (*start, math.pi / 2), (4.5, 1.95)).status == "start_invalid"


def test_origin_offset_shifts_everything(maps):
    from zestnav.mapping.grid import GridMap
    g0 = maps.clutter_grid(5)
    off = np.array([-3.0, 2.0])
    g1 = GridMap.from_arrays(0.1, off, **{k: g0[k] for k in ("cvar", "count", "occupancy")})
    a = grid_search(g0, (0.5, 0.5, 0.3), (5.5, 5.5))
    b = grid_search(g1, (0.5 + off[0], 0.5 + off[1], 0.3), (5.5 + off[0], 5.5 + off[1]))
    assert a.status == b.status == "ok"
    assert b.cost == pytest.approx(a.cost, rel=1e-9)
    assert np.allclose(b.path[:, :2] - off, a.path[:, :2])
    r = plan(g1, (0.5 + off[0], 0.5 + off[1], 0.3), (5.5 + off[0], 5.5 + off[1]), FAST)
    assert r.status == "ok"
    assert_path_safe(g1, r)


@pytest.mark.parametrize("node_scale", [None, 1.0])
def test_node_footprint_scale_lets_the_planners_through_a_corridor_too_narrow_to_turn_in(maps, node_scale):
    """Walls with a 0.7 m gap corridor between two open rooms: the 1.3x footprint fits the corridor,
    its turning disc does not; with node_footprint_scale 1.0 RRT* and the grid search get through."""
    occ = np.zeros((40, 80))
    occ[:17, 30:50] = 1.0
    occ[24:, 30:50] = 1.0
    g = maps.make_grid(40, 80, occupancy=occ)
    cfg = PlannerConfig(footprint_scale=1.3, node_footprint_scale=node_scale, max_iterations=4000)
    start, goal = (1.0, 2.05, 0.0), (7.0, 2.05)
    for res in (plan(g, start, goal, cfg, seed=3), grid_search(g, start, goal, cfg)):
        if node_scale is None:
            assert res.status == "unreachable"
        else:
            assert res.status == "ok"
            path = np.asarray(res.path)
            inside = (path[:, 0] > 3.0) & (path[:, 0] < 5.0)
            assert np.all(np.abs(path[inside, 1] - 2.05) < 0.2)  # through the corridor


def _turns_are_clear(field, path, start_psi, n_samples=16):
    """Every rotation in place the path makes (at the start and at each interior waypoint) keeps the
    footprint valid at every sampled heading between the incoming and the outgoing segment's heading."""
    p = np.asarray(path)
    psi_in = start_psi
    for i in range(len(p) - 1):
        psi_out = math.atan2(p[i + 1, 1] - p[i, 1], p[i + 1, 0] - p[i, 0])
        d = (psi_out - psi_in + math.pi) % (2 * math.pi) - math.pi
        for t in np.linspace(0.0, 1.0, n_samples):
            if not field.pose_valid(p[i, 0], p[i, 1], psi_in + t * d):
                return False
        psi_in = psi_out
    return True


def _corridor_worlds(maps, width_cells):
    """A straight corridor between two rooms, and an L-bend of the same width (0.1 m cells)."""
    straight = np.ones((40, 80))
    straight[:, :30] = 0.0
    straight[:, 50:] = 0.0
    straight[18:18 + width_cells, :] = 0.0
    bend = np.ones((80, 60))
    bend[:40, :20] = 0.0  # west room
    bend[18:18 + width_cells, 20:27 + width_cells] = 0.0  # east along the corridor
    bend[18:60, 27:27 + width_cells] = 0.0  # then north
    bend[60:, 10:60] = 0.0  # north room
    return maps.make_grid(40, 80, occupancy=straight), maps.make_grid(80, 60, occupancy=bend)


def test_turn_node_check_passes_a_corridor_narrower_than_the_turning_disc(maps):
    """A 0.5 m corridor: the 1.3x footprint (0.455 m wide) fits it, its turning disc (0.84 m) does not.
    The swept node check finds no path; the turn-aware one drives straight through."""
    g, _ = _corridor_worlds(maps, 5)
    start, goal = (1.0, 2.05, 0.0), (7.0, 2.05)
    swept = PlannerConfig(footprint_scale=1.3, max_iterations=4000)
    assert swept.node_check == "swept"
    turn = swept.replace(node_check="turn")
    for seed in range(3):
        assert plan(g, start, goal, swept, seed=seed).status == "unreachable"
        res = plan(g, start, goal, turn, seed=seed)
        assert res.status == "ok"
        path = np.asarray(res.path)
        inside = (path[:, 0] > 3.0) & (path[:, 0] < 5.0)
        assert np.all(np.abs(path[inside, 1] - 2.05) < 0.1)
        field = CostField.from_grid(g, turn)
        assert math.isfinite(field.path_cost(path, start_psi=start[2]))
        assert _turns_are_clear(field, path, start[2])
    # the grid search keeps the swept check (it has no headings between cells)
    assert grid_search(g, start, goal, turn).status == "unreachable"


def test_turn_node_check_still_needs_room_for_the_turn_at_a_corner(maps):
    """The same 0.5 m corridor bending north by 90 degrees: the footprint cannot turn at the corner,
    so the turn-aware check finds no path either; a 1.0 m bend it passes, turning clear of the walls."""
    cfg = PlannerConfig(footprint_scale=1.3, node_check="turn", max_iterations=6000)
    start, goal = (1.0, 2.05, 0.0), (4.0, 7.0)
    _, narrow = _corridor_worlds(maps, 5)
    _, wide = _corridor_worlds(maps, 10)
    field = CostField.from_grid(wide, cfg)
    for seed in range(3):
        assert plan(narrow, start, goal, cfg, seed=seed).status == "unreachable"
        res = plan(wide, (1.0, 2.3, 0.0), goal, cfg, seed=seed)
        assert res.status == "ok"
        assert _turns_are_clear(field, res.path, 0.0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_turn_node_check_plans_only_clear_turns_in_clutter(maps, seed):
    # RRT* with rewiring and shortcut smoothing: every turn of the returned path is clear, and the
    # path is never more expensive than with the stricter swept check
    g = maps.clutter_grid(seed)
    base = PlannerConfig(footprint_scale=1.3, max_iterations=3000)
    turn = base.replace(node_check="turn")
    start, goal = (0.5, 0.5, 0.3), (5.5, 5.5)
    res = plan(g, start, goal, turn, seed=seed)
    assert res.status == "ok"
    field = CostField.from_grid(g, turn)
    assert _turns_are_clear(field, res.path, start[2])
    assert math.isfinite(field.path_cost(res.path, start_psi=start[2]))
    swept = plan(g, start, goal, base, seed=seed)
    assert swept.status == "ok"
    assert res.cost <= swept.cost * 1.15  # a larger feasible set; RRT* is random, so only roughly


def test_smooth_path_with_turn_check_rejects_a_path_whose_turn_is_blocked(maps):
    # one obstacle cell 0.28 m north-east of a waypoint where the path turns from east to north: the
    # footprint (1.0x: 0.54 x 0.35 m) heading east or north misses it, and so do both segments, but the
    # turn between sweeps over it (about 12 degrees into the turn)
    occ = np.zeros((40, 60))
    occ[22, 32] = 1.0  # cell centre (3.25, 2.25); the waypoint is the cell centre (3.05, 2.05)
    g = maps.make_grid(40, 60, occupancy=occ)
    path = np.array([[1.05, 2.05], [3.05, 2.05], [3.05, 3.45]])
    swept = PlannerConfig(footprint_scale=1.0)
    f_swept = CostField.from_grid(g, swept)
    assert f_swept.pose_valid(3.05, 2.05, 0.0) and f_swept.pose_valid(3.05, 2.05, math.pi / 2)
    assert not f_swept.pose_valid(3.05, 2.05, math.radians(12.0))
    assert math.isfinite(f_swept.path_cost(path, start_psi=0.0))  # each segment is valid
    smooth_path(f_swept, path, 0.0, 0)  # smoothing alone does not look at the waypoints' turns
    f_turn = CostField.from_grid(g, swept.replace(node_check="turn"))
    with pytest.raises(InputError, match="turn"):
        smooth_path(f_turn, path, 0.0, 0)
    moved = np.array([[1.05, 2.05], [2.85, 2.05], [2.85, 3.45]])  # the same turn 0.2 m further west is clear
    smooth_path(f_turn, moved, 0.0, 0)
