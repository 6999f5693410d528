"""Numba building blocks of the MPPI controller: noise, motion model, reference, fused cost."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from zestnav.control import MPPI, MPPIConfig, unicycle_rollout
from zestnav.control import _kernels as K
from zestnav.control._rng import fill_std_normal, ziggurat_tables
from zestnav.errors import InputError
from zestnav.mapping import GridMap
from zestnav.planning.config import PlannerConfig
from zestnav.planning.footprint import FootprintModel, lethal_mask
from zestnav.robot import RobotConfig


def test_ziggurat_is_standard_normal_and_seeded():
    ki, wi, fi = ziggurat_tables()
    out = np.empty((400, 500))
    fill_std_normal(out, 12345, ki, wi, fi)
    x = out.ravel()
    assert abs(x.mean()) < 0.01
    assert abs(x.std() - 1.0) < 0.01
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # the tails (rejection branches, base layer) are populated with the right mass
    assert abs((np.abs(x) > 3.0).mean() - 2 * stats.norm.sf(3.0)) < 0.0015
    assert (np.abs(x) > 3.7).any()
    again = fill_std_normal(np.empty((400, 500)), 12345, ki, wi, fi)
    np.testing.assert_array_equal(out, again)
    other = fill_std_normal(np.empty((400, 500)), 12346, ki, wi, fi)
    assert not np.array_equal(out, other)
    # streams of different rows are not copies of each other
    assert abs(np.corrcoef(out[0], out[1])[0, 1]) < 0.2


def test_unicycle_rollout_matches_exact_arcs():
    u = np.array([[0.8, 0.0]] * 10 + [[0.5, 1.2]] * 20 + [[0.0, -1.0]] * 5)
    dt = 0.05
    states = unicycle_rollout((1.0, -2.0, 0.3), u, dt)
    assert states.shape == (36, 3)
    x, y, psi = 1.0, -2.0, 0.3
    for v, w in u:  # exact integration of constant (v, w) over dt
        if abs(w) < 1e-12:
            x += v * math.cos(psi) * dt
            y += v * math.sin(psi) * dt
        else:
            x += v / w * (math.sin(psi + w * dt) - math.sin(psi))
            y -= v / w * (math.cos(psi + w * dt) - math.cos(psi))
        psi += w * dt
    np.testing.assert_allclose(states[-1], [x, y, psi], atol=2e-4)
    with pytest.raises(InputError):
        unicycle_rollout((0, 0, np.nan), u, dt)
    with pytest.raises(InputError):
        unicycle_rollout((0, 0, 0), u[:, :1], dt)
    with pytest.raises(InputError):
        unicycle_rollout((0, 0, 0), u, 0.0)


def _grid(h=60, w=80, seed=0):
    rng = np.random.default_rng(seed)
    cvar = 0.3 + 0.6 * rng.random((h, w))
    count = 6.0 * rng.random((h, w))
    occ = np.zeros((h, w))
    occ[rng.random((h, w)) < 0.03] = 1.0
    return GridMap.from_arrays(0.1, (-1.0, -2.0), cvar=cvar, count=count, occupancy=occ)


def _kernel_inputs(grid, x0, n_steps=25):
    ctrl = MPPI(MPPIConfig(num_samples=64, horizon=n_steps))
    cvar, count, lethal, fp = ctrl._grid_arrays(grid)
    prm = ctrl._params(grid)
    return ctrl, cvar, count, lethal, fp, prm


@pytest.mark.parametrize("lgain", [0.0, 3.0])
@pytest.mark.parametrize("x0", [(3.0, 1.0, 0.4), (-0.85, -1.8, 2.5), (6.9, 3.9, -1.0)])
def test_fused_kernel_cost_equals_reference_simulation(x0, lgain):
    """score_samples (inline footprint on the packed window) == simulate (planning's footprint_stats),
    with the binary lethal penalty and with the graded one."""
    grid = _grid()
    x0 = np.array(x0)
    n_steps = 25
    ctrl, cvar, count, lethal, fp, prm = _kernel_inputs(grid, x0, n_steps)
    prm[K.P_GAMMA] = 0.05  # exercise the information term too
    prm[K.P_LGAIN] = lgain
    path = np.array([[x0[0], x0[1], 0.0], [x0[0] + 3.0, x0[1] + 1.0, 0.0], [x0[0] + 4.0, x0[1] - 2.0, 0.0]])
    ref_x = np.empty((n_steps + 1, 3))
    ref_u = np.empty((n_steps, 2))
    K.build_reference(path, x0, n_steps, 0.6, 0.75, True, 0, cvar, count, lethal, fp.offsets,
                      fp.n_cells, prm, ref_x, ref_u)
    res = grid.resolution_m
    reach = int(np.abs(fp.offsets).max())
    radius = 12  # deliberately small: many rollouts leave the window and take the fallback
    iy_c = int(np.floor((x0[1] - prm[K.P_OY]) / res))
    ix_c = int(np.floor((x0[0] - prm[K.P_OX]) / res))
    tab = np.empty((2 * radius + 1) ** 2 * 4)
    lin4 = np.zeros(fp.offsets.shape[:2], dtype=np.int64)
    win = np.zeros(5, dtype=np.int64)
    K.build_window(cvar, count, lethal, iy_c, ix_c, radius, reach, fp.offsets, fp.n_cells, tab, lin4, win)
    cv0, n0, bad0, share0 = K.footprint_terms(x0[0], x0[1], x0[2], cvar, count, lethal, fp.offsets, fp.n_cells, prm)
    fp0 = np.array([cv0, n0, 1.0 if bad0 else 0.0, share0])
    ki, wi, fi = ziggurat_tables()
    n_samples = 64
    u_nom = np.tile([0.5, 0.2], (n_steps, 1))
    u_s = np.empty((n_samples, n_steps, 2))
    costs = np.empty(n_samples)
    nbad = np.empty(n_samples, dtype=np.int64)
    u_new = np.empty((n_steps, 2))
    prm[K.P_SIG_V] = 0.6
    prm[K.P_SIG_W] = 1.5
    n_memo = (2 * radius + 1) ** 2 * fp.offsets.shape[0]
    slot = np.full(n_memo, -1, dtype=np.int32)
    memo = np.empty((50, 4))  # deliberately small: the memo fills up and the rest is computed directly
    keys = np.empty(50, dtype=np.int64)
    mcount = np.zeros(1, dtype=np.int64)
    cmin, cmean, ess = K.mppi_iteration(np.uint64(7), x0, np.zeros(2), u_nom, ref_x, ref_u, tab, lin4, win,
                                        slot, memo, keys, mcount, cvar, count, lethal, fp.offsets,
                                        fp.n_cells, prm, fp0, ki, wi, fi, n_samples, 0.5, u_s, costs, nbad,
                                        u_new)
    assert (slot == -1).all() and mcount[0] == 0  # the memo leaves no trace
    assert cmin == costs.min() and np.isclose(cmean, costs.mean())
    assert 1.0 <= ess <= n_samples
    assert nbad.max() > 0  # the random obstacles are hit by some rollouts
    for k in range(n_samples):
        st = np.empty((n_steps + 1, 3))
        cv, nn, bad = np.empty(n_steps + 1), np.empty(n_steps + 1), np.empty(n_steps + 1, dtype=bool)
        f = np.empty(n_steps)
        c = K.simulate(x0, np.ascontiguousarray(u_s[k]), ref_x, ref_u, cvar, count, lethal, fp.offsets,
                       fp.n_cells, prm, st, cv, nn, bad, f)
        gam = prm[K.P_GAMMA] * np.sum(u_nom[:, 0] * (u_s[k, :, 0] - u_nom[:, 0]) / prm[K.P_SIG_V] ** 2
                                      + u_nom[:, 1] * (u_s[k, :, 1] - u_nom[:, 1]) / prm[K.P_SIG_W] ** 2)
        assert c + gam == pytest.approx(costs[k], rel=1e-9, abs=1e-7)
        assert int(bad.sum()) == nbad[k]
    # the weighted average is a convex combination of the samples
    assert (u_new >= u_s.min(axis=0) - 1e-12).all() and (u_new <= u_s.max(axis=0) + 1e-12).all()


def test_footprint_along_rollout_matches_planning_module():
    grid = _grid(seed=3)
    robot, pc = RobotConfig(), PlannerConfig()
    ctrl = MPPI(MPPIConfig(num_samples=32, horizon=30), robot, pc)
    path = np.array([[0.0, 0.0, 0.0], [5.0, 2.0, 0.0]])
    res = ctrl.step((0.2, 0.1, 0.3), grid, path)
    model = FootprintModel.from_robot(robot, pc.footprint_scale, grid.resolution_m, pc.n_heading_bins)
    from zestnav.planning.footprint import evaluate_footprints

    st = evaluate_footprints(grid, res.rollout, model, pc.cvar_lethal)
    ok = np.isfinite(st.cvar)
    np.testing.assert_allclose(res.rollout_cvar[ok], st.cvar[ok])
    np.testing.assert_allclose(res.rollout_count[ok], st.count[ok])
    np.testing.assert_array_equal(res.rollout_lethal, st.lethal | ~st.inside)
    assert lethal_mask(grid, pc.cvar_lethal).any()


def test_reference_resampling_straight_path():
    h, w = 40, 200
    grid = GridMap.from_arrays(0.1, (-2.0, -2.0), cvar=np.full((h, w), 0.8), count=np.full((h, w), 50.0))
    n_steps = 40
    ctrl = MPPI(MPPIConfig(num_samples=8, horizon=n_steps, reference_speed_mps=0.5))
    cvar, count, lethal, fp = ctrl._grid_arrays(grid)
    prm = ctrl._params(grid)
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    ref_x = np.empty((n_steps + 1, 3))
    ref_u = np.empty((n_steps, 2))
    s0, dist, total = K.build_reference(path, np.array([0.4, 0.3, 1.0]), n_steps, 0.5, 0.75, True, 0,
                                        cvar, count, lethal, fp.offsets, fp.n_cells, prm, ref_x, ref_u)
    assert s0 == pytest.approx(0.4) and dist == pytest.approx(0.3) and total == pytest.approx(3.0)
    assert ref_x[0] == pytest.approx([0.4, 0.0, 0.0])
    # f(50) = 1: the reference advances at 0.5 m/s * 0.05 s
    np.testing.assert_allclose(np.diff(ref_x[:, 0])[:30], 0.025, rtol=1e-9)
    np.testing.assert_allclose(ref_x[:, 1:], 0.0)
    np.testing.assert_allclose(ref_u[:, 1], 0.0)
    # braking at the end: v = min(v_ref, sqrt(2 a (L - s)))
    s_end = 0.4 + 0.025 * 39
    assert ref_u[-1, 0] == pytest.approx(min(0.5, math.sqrt(2 * 0.75 * (3.0 - s_end))))
    # close to the end the reference stops at the last point
    s0, _, _ = K.build_reference(path, np.array([2.9, 0.0, 0.0]), n_steps, 0.5, 0.75, True, 0,
                                 cvar, count, lethal, fp.offsets, fp.n_cells, prm, ref_x, ref_u)
    assert ref_x[-1, 0] == pytest.approx(3.0, abs=1e-6)
    assert ref_u[-1, 0] < 0.05


def test_reference_slows_over_unknown_ground_and_turns():
    h, w = 60, 200
    count = np.full((h, w), 50.0)
    count[:, 60:] = 0.0  # x >= 4 m (origin -2) never observed
    grid = GridMap.from_arrays(0.1, (-2.0, -2.0), cvar=np.full((h, w), 0.8), count=count)
    n_steps = 30
    cfg = MPPIConfig(num_samples=8, horizon=n_steps, reference_speed_mps=0.5)
    ctrl = MPPI(cfg)
    cvar, cnt, lethal, fp = ctrl._grid_arrays(grid)
    prm = ctrl._params(grid)
    path = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    ref_x = np.empty((n_steps + 1, 3))
    ref_u = np.empty((n_steps, 2))
    K.build_reference(path, np.array([0.0, 0.0, 0.0]), n_steps, 0.5, 0.75, True, 0,
                      cvar, cnt, lethal, fp.offsets, fp.n_cells, prm, ref_x, ref_u)
    fast = np.diff(ref_x[:, 0]).mean()
    K.build_reference(path, np.array([5.0, 0.0, 0.0]), n_steps, 0.5, 0.75, True, 0,
                      cvar, cnt, lethal, fp.offsets, fp.n_cells, prm, ref_x, ref_u)
    slow = np.diff(ref_x[:, 0]).mean()
    f0 = 1.0 - math.exp((cfg.n0 - 0.0) * cfg.w2)
    assert slow == pytest.approx(fast * f0, rel=1e-6)
    np.testing.assert_allclose(ref_u[:, 0], 0.5)  # u^r itself is unconditioned
    # an L-shaped path: heading reference follows the tangent, the yaw rate is clipped
    path = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 2.0, 0.0]])
    K.build_reference(path, np.array([0.0, 0.0, 0.0]), n_steps, 0.5, 0.75, False, 0,
                      cvar, cnt, lethal, fp.offsets, fp.n_cells, prm, ref_x, ref_u)
    assert ref_x[0, 2] == pytest.approx(0.0) and ref_x[-1, 2] == pytest.approx(math.pi / 2)
    assert np.abs(ref_u[:, 1]).max() == pytest.approx(ctrl.limits.omega_max_radps)
    # 'path' heading mode interpolates the path's psi column (wrapped)
    path = np.array([[0.0, 0.0, 3.0], [2.0, 0.0, -3.0]])
    K.build_reference(path, np.array([1.0, 0.0, 0.0]), n_steps, 0.5, 0.75, False, 1,
                      cvar, cnt, lethal, fp.offsets, fp.n_cells, prm, ref_x, ref_u)
    expected = 3.0 + 0.5 * (2 * math.pi - 6.0)
    assert K.wrap_angle(ref_x[0, 2] - expected) == pytest.approx(0.0, abs=1e-9)
