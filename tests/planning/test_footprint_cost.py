"""Footprint rasterization, statistics, lethal cells and the cost density (DESIGN §5)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.planning import CostField, PlannerConfig, cost_density, evaluate_footprints, footprint_stats, lethal_mask
from zestnav.planning.footprint import FootprintModel
from zestnav.robot import RobotConfig


def cells(model, k):
    return {tuple(o) for o in model.offsets[k, : model.n_cells[k]].tolist()}


def test_rectangle_rotations_0_45_90():
    m = FootprintModel.from_size(0.5, 0.1, 0.1, n_heading_bins=8)   # 5 x 1 cells
    assert cells(m, 0) == {(0, d) for d in range(-2, 3)}             # along x
    assert cells(m, 2) == {(d, 0) for d in range(-2, 3)}             # 90 deg: along y
    # 45 deg: cell centres within 0.25 m along the diagonal and 0.05 m across it
    assert cells(m, 1) == {(0, 0), (1, 1), (-1, -1)}
    assert cells(m, 4) == cells(m, 0)                                # psi + pi: same cells
    assert m.swept_offsets.shape[1] == 2 and len(m.swept_offsets) >= 9


def test_from_robot_scales_size():
    robot = RobotConfig(length_m=1.0, width_m=0.6)
    m = FootprintModel.from_robot(robot, 0.5, 0.1, n_heading_bins=4)
    assert m.length_m == pytest.approx(0.5) and m.width_m == pytest.approx(0.3)
    assert cells(m, 0) == {(dy, dx) for dy in (-1, 0, 1) for dx in range(-2, 3)}


def test_bad_model_arguments():
    with pytest.raises(InputError, match="resolution_m"):
        FootprintModel.from_size(0.5, 0.2, 0.0)
    with pytest.raises(InputError, match="n_heading_bins"):
        FootprintModel.from_size(0.5, 0.2, 0.1, n_heading_bins=0)


def test_means_edges_and_lethal_corner():
    h, w = 20, 30
    cvar = np.tile(np.linspace(0.2, 0.9, w), (h, 1))       # varies with x
    count = np.tile(np.arange(h, dtype=float)[:, None], (1, w))  # count = row index
    g = GridMap.from_arrays(0.1, cvar=cvar, count=count)
    m = FootprintModel.from_size(0.5, 0.3, 0.1, n_heading_bins=4)  # 5 x 3 cells
    # pose in cell [10, 15]
    st = evaluate_footprints(g, [[1.55, 1.05, 0.0], [1.55, 1.05, math.pi / 2]], m, cvar_lethal=0.0)
    assert st.cvar[0] == pytest.approx(cvar[10, 13:18].mean())
    assert st.count[0] == pytest.approx(10.0)
    assert st.cvar[1] == pytest.approx(cvar[10, 14:17].mean())
    assert st.count[1] == pytest.approx(10.0)
    assert st.inside.all() and not st.lethal.any()
    # map edge: centred in cell [0, 15], heading along x -> rows -1..1 needed -> outside
    st = evaluate_footprints(g, [[1.55, 0.05, 0.0], [1.55, 0.15, 0.0], [0.05, 1.05, 0.0], [0.25, 1.05, 0.0]],
                             m, cvar_lethal=0.0)
    assert st.inside.tolist() == [False, True, False, True]
    assert not st.valid[0] and st.valid[1]
    # a lethal cell under one corner of the 0-degree footprint (row +1, column +2)
    occ = np.zeros((h, w))
    occ[11, 17] = 1.0
    g2 = g.with_layers(occupancy=occ)
    st = evaluate_footprints(g2, [[1.55, 1.05, 0.0], [1.55, 1.05, math.pi / 2], [1.55, 1.05, math.pi]], m, 0.0)
    assert st.lethal.tolist() == [True, False, True]


def test_cells_at_are_the_cells_the_statistics_read():
    m = FootprintModel.from_size(0.5, 0.3, 0.1, n_heading_bins=4)  # 5 x 3 cells
    iy, ix = m.cells_at([1.55, 1.05, 0.0], (0.0, 0.0), (20, 30))  # pose in cell [10, 15]
    assert sorted(zip(iy.tolist(), ix.tolist())) == [(r, c) for r in (9, 10, 11) for c in range(13, 18)]
    iy, ix = m.cells_at([1.55, 1.05, math.pi / 2], (0.0, 0.0), (20, 30))
    assert sorted(zip(iy.tolist(), ix.tolist())) == [(r, c) for r in range(8, 13) for c in (14, 15, 16)]
    # swept: the union over the heading bins, whatever the heading; cells off the grid are left out
    iy, ix = m.cells_at([1.55, 1.05, 2.0], (0.0, 0.0), (20, 30), swept=True)
    assert len(iy) == len(m.swept_offsets) and {(10, 13), (8, 15)} <= set(zip(iy.tolist(), ix.tolist()))
    iy, ix = m.cells_at([0.05, 0.05, 0.0], (0.0, 0.0), (20, 30))
    assert sorted(zip(iy.tolist(), ix.tolist())) == [(r, c) for r in (0, 1) for c in (0, 1, 2)]
    # the cells agree with footprint_stats' lethal test: a lethal cell among them is found, one beside is not
    iy, ix = m.cells_at([1.55, 1.05, 0.0], (0.0, 0.0), (20, 30))
    cells = set(zip(iy.tolist(), ix.tolist()))
    for cell in ((11, 17), (12, 17), (9, 13), (9, 12)):
        occ = np.zeros((20, 30))
        occ[cell] = 1.0
        g = GridMap.from_arrays(0.1, cvar=np.full((20, 30), 0.8), count=np.ones((20, 30)), occupancy=occ)
        assert bool(evaluate_footprints(g, [[1.55, 1.05, 0.0]], m, cvar_lethal=0.0).lethal[0]) == (cell in cells)
    with pytest.raises(InputError, match="pose"):
        m.cells_at([1.0, np.nan, 0.0], (0.0, 0.0), (20, 30))


def test_footprint_stats_callable_from_njit(maps):
    g = maps.make_grid(10, 10, cvar=0.7, count=2.0)
    m = FootprintModel.from_size(0.3, 0.1, 0.1, n_heading_bins=4)
    lethal = lethal_mask(g, 0.1).astype(np.uint8)

    @numba.njit
    def mean_cvar(cvar, count, lethal, offsets, n_cells):
        c, n, le, ins = footprint_stats(cvar, count, lethal, 0.0, 0.0, 0.1, offsets, n_cells, 0.55, 0.55, 0.0)
        return c + n + (10.0 if le else 0.0) + (100.0 if ins else 0.0)

    assert mean_cvar(g["cvar"], g["count"], lethal, m.offsets, m.n_cells) == pytest.approx(102.7)


def test_lethal_mask_rules():
    cvar = np.array([[0.05, 0.05, 0.5, 0.5]])
    count = np.array([[3.0, 0.0, 3.0, 3.0]])
    occ = np.array([[0.0, 0.0, 0.49, 0.5]])
    g = GridMap.from_arrays(0.1, cvar=cvar, count=count, occupancy=occ)
    assert lethal_mask(g, 0.1).tolist() == [[True, False, False, True]]      # unknown: not by CVaR
    assert lethal_mask(g, 0.1, unknown_cvar_lethal=True).tolist() == [[True, True, False, True]]
    no_occ = GridMap.from_arrays(0.1, cvar=cvar, count=count)                 # occupancy defaults to 0
    assert lethal_mask(no_occ, 0.1).tolist() == [[True, False, False, False]]
    no_count = GridMap.from_arrays(0.1, cvar=cvar, occupancy=occ)             # count defaults to observed
    assert lethal_mask(no_count, 0.1).tolist() == [[True, True, False, True]]


def test_cost_density_monotone():
    cv = np.linspace(-1.0, 1.0, 41)
    n = np.linspace(0.0, 10.0, 41)
    c_cv = cost_density(cv, 3.0, 2.0, 0.5, 0.0)
    c_n = cost_density(0.5, n, 2.0, 0.5, 0.0)
    assert np.all(np.diff(c_cv) < 0) and np.all(np.diff(c_n) < 0)
    assert cost_density(0.5, 2.0, 2.0, 0.5, 1.0) == pytest.approx(math.exp(-1.0) + 0.5 * math.exp(-1.0))


def test_segment_cost_monotone_in_grid_values(maps):
    base = maps.make_grid(20, 40, cvar=0.5, count=2.0)
    better_cvar = maps.make_grid(20, 40, cvar=0.7, count=2.0)
    more_count = maps.make_grid(20, 40, cvar=0.5, count=4.0)
    a, b = (0.5, 1.0), (3.5, 1.0)
    c0 = CostField.from_grid(base).segment_cost(a, b)
    assert CostField.from_grid(better_cvar).segment_cost(a, b) < c0
    assert CostField.from_grid(more_count).segment_cost(a, b) < c0
    cfg = PlannerConfig()
    expected = 3.0 * (math.exp(-cfg.w1 * 0.5) + cfg.w2 * math.exp(cfg.kappa_b - 2.0))
    assert c0 == pytest.approx(expected, rel=1e-9)          # integral = density x length
    f = CostField.from_grid(base)
    assert f.segment_cost(a, b) == f.segment_cost(b, a)      # symmetric


def test_unknown_cells_valid_but_costly(maps):
    g = maps.make_grid(20, 40, cvar=0.05, count=0.0)              # never observed, pessimistic prior
    f = CostField.from_grid(g)
    assert f.pose_valid(2.0, 1.0, 0.0)
    known = CostField.from_grid(maps.make_grid(20, 40, cvar=0.8, count=5.0))
    assert f.segment_cost((0.5, 1.0), (3.5, 1.0)) > 3 * known.segment_cost((0.5, 1.0), (3.5, 1.0))


def test_bad_layers_raise(maps):
    g = maps.make_grid(10, 10)
    bad = g.with_layers(cvar=np.where(np.eye(10) > 0, np.nan, 0.5))
    with pytest.raises(ValueError, match="cvar"):
        evaluate_footprints(bad, [[0.5, 0.5, 0.0]], FootprintModel.from_size(0.2, 0.1, 0.1), 0.1)
    with pytest.raises(InputError, match="cvar"):
        CostField.from_grid(GridMap.from_arrays(0.1, count=np.zeros((5, 5))))
    no_count = CostField.from_grid(GridMap.from_arrays(0.1, cvar=np.full((5, 5), 0.8)))
    assert no_count.pose_valid(0.25, 0.25, 0.0)                    # count missing = well observed
    with pytest.raises(InputError, match="resolution"):
        evaluate_footprints(g, [[0.5, 0.5, 0.0]], FootprintModel.from_size(0.2, 0.1, 0.2), 0.1)
    with pytest.raises(InputError, match="poses"):
        evaluate_footprints(g, [[0.5, np.nan, 0.0]], FootprintModel.from_size(0.2, 0.1, 0.1), 0.1)


def test_segment_through_cell_corner_checks_both_side_cells(maps):
    cfg = PlannerConfig(footprint_scale=0.1)             # footprint = a single cell
    occ = np.zeros((5, 5))
    free = CostField.from_grid(maps.make_grid(5, 5, occupancy=occ), cfg)
    a, b = (0.05, 0.05), (0.25, 0.25)                   # centre to centre through two corners
    assert np.isfinite(free.segment_cost(a, b))
    assert free.segment_cost(a, b) == pytest.approx(free.density(0.15, 0.15, math.pi / 4) * math.hypot(0.2, 0.2))
    occ[1, 0] = 1.0                                      # a side cell at the first corner
    blocked = CostField.from_grid(maps.make_grid(5, 5, occupancy=occ), cfg)
    assert math.isinf(blocked.segment_cost(a, b)) and math.isinf(blocked.segment_cost(b, a))
    assert np.isfinite(blocked.segment_cost((0.05, 0.05), (0.45, 0.05)))   # along row 0: untouched


def test_node_valid_grid_matches_pointwise(maps):
    occ = np.zeros((12, 12))
    occ[6, 6] = 1.0
    f = CostField.from_grid(maps.make_grid(12, 12, occupancy=occ))
    grid_valid = f.node_valid_grid()
    g = f.grid
    assert all(grid_valid[iy, ix] == f.node_valid(*g.cell_center(iy, ix)) for iy in range(12) for ix in range(12))
    assert not grid_valid[0, 0] and not grid_valid[6, 6] and grid_valid[3, 3]


def _rect_cell_centres_inside(model, pose_offset_xy, psi, res):
    """Cells (relative to the pose's cell) whose centres lie in the rectangle at the exact pose."""
    hl, hw = 0.5 * model.length_m, 0.5 * model.width_m
    out = set()
    r = int(math.ceil(math.hypot(hl, hw) / res)) + 2
    c, s = math.cos(psi), math.sin(psi)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            ex, ey = dx * res - pose_offset_xy[0], dy * res - pose_offset_xy[1]
            if abs(ex * c + ey * s) <= hl + 1e-9 and abs(-ex * s + ey * c) <= hw + 1e-9:
                out.add((dy, dx))
    return out


def test_conservative_coverage_contains_every_exact_pose_in_the_cell_and_bin():
    from zestnav.planning.footprint import heading_bin

    robot = RobotConfig()
    centre = FootprintModel.from_robot(robot, 1.3, 0.1, 32)
    cons = FootprintModel.from_robot(robot, 1.3, 0.1, 32, coverage="conservative")
    assert cons.coverage == "conservative" and centre.coverage == "centre"
    rng = np.random.default_rng(0)
    missed_by_centre = 0
    for _ in range(300):
        off = rng.uniform(-0.05, 0.05, 2)
        psi = rng.uniform(-math.pi, math.pi)
        k = int(heading_bin(psi, 32))
        exact = _rect_cell_centres_inside(cons, off, psi, 0.1)
        assert exact <= cells(cons, k)  # never misses a cell the exact pose covers
        missed_by_centre += bool(exact - cells(centre, k))
    assert missed_by_centre > 0  # the centre rule does miss some (the coverage gap it closes)
    for k in range(32):
        assert cells(centre, k) <= cells(cons, k)  # a superset of the centre rule
        assert cells(cons, (k + 16) % 32) == {(-a, -b) for a, b in cells(cons, k)}  # still point-symmetric
    with pytest.raises(InputError, match="coverage"):
        FootprintModel.from_robot(robot, 1.3, 0.1, 32, coverage="exact")


def test_planner_config_coverage_reaches_the_cost_field(maps):
    g = maps.make_grid(40, 40, cvar=0.7, count=2.0)
    occ = np.zeros(g.shape)
    occ[20, 24] = 1.0  # 0.4 m ahead of a pose at the centre of cell [20, 20]: outside the 1.3 x length (0.351 m)
    g = g.with_layers(occupancy=occ)
    centre = CostField.from_grid(g, PlannerConfig(footprint_scale=1.3))
    cons = CostField.from_grid(g, PlannerConfig(footprint_scale=1.3, footprint_coverage="conservative"))
    assert centre.pose_valid(2.05, 2.05, 0.0)
    assert not cons.pose_valid(2.05, 2.05, 0.0)  # a pose 0.05 m further on reaches it: the conservative mask says so


def test_node_footprint_scale_sizes_only_the_turn_in_place_disc(maps):
    """A corridor 0.7 m wide (x 1-5 m): the 1.3x footprint (0.70 x 0.455 m) drives along it, but its
    turning disc (radius 0.418 m) does not fit; at node_footprint_scale 1.0 (radius 0.32 m) it does."""
    occ = np.zeros((40, 60))
    occ[:17, 10:50] = 1.0
    occ[24:, 10:50] = 1.0  # free rows 17-23: y in [1.7, 2.4)
    g = maps.make_grid(40, 60, occupancy=occ)
    wide = CostField.from_grid(g, PlannerConfig(footprint_scale=1.3))
    turn = CostField.from_grid(g, PlannerConfig(footprint_scale=1.3, node_footprint_scale=1.0))
    assert not wide.node_valid(3.05, 2.05) and turn.node_valid(3.05, 2.05)
    # the footprint of a pose and along a segment keeps its own scale: the same validity and cost either way
    assert wide.segment_cost((2.05, 2.05), (4.05, 2.05)) == pytest.approx(turn.segment_cost((2.05, 2.05), (4.05, 2.05)))
    assert np.isfinite(turn.segment_cost((2.05, 2.05), (4.05, 2.05)))
    for psi in np.linspace(0.0, np.pi, 9):
        for y in (1.85, 2.05, 2.25):
            assert wide.pose_valid(3.05, y, psi) == turn.pose_valid(3.05, y, psi)
    # the same scale as the footprint is the default
    same = CostField.from_grid(g, PlannerConfig(footprint_scale=1.3, node_footprint_scale=1.3))
    np.testing.assert_array_equal(same.node_valid_grid(), wide.node_valid_grid())
