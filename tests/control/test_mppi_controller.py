"""Closed-loop behaviour of the MPPI controller on small synthetic grids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zestnav.control import MPPI, ControlResult, MPPIConfig, unicycle_rollout
from zestnav.errors import InputError
from zestnav.mapping import GridMap
from zestnav.planning.config import PlannerConfig
from zestnav.planning.footprint import FootprintModel, evaluate_footprints
from zestnav.robot import RobotConfig

SMALL = dict(num_samples=256, horizon=30)


def _open_grid(h=80, w=120, res=0.1, origin=(-2.0, -4.0), cvar=0.8, count=20.0):
    return GridMap.from_arrays(res, origin, cvar=np.full((h, w), cvar), count=np.full((h, w), count),
                               occupancy=np.zeros((h, w)))


def _straight(x0, x1, y=0.0, n=30):
    xs = np.linspace(x0, x1, n)
    return np.stack([xs, np.full(n, y), np.zeros(n)], axis=1)


def _run(ctrl, grid, path, state, steps, stop_dist=None):
    """Closed loop: apply each command for one controller period with the exact unicycle."""
    dt = ctrl.config.dt_s
    states, cmds, results = [np.asarray(state, float)], [], []
    for _ in range(steps):
        res = ctrl.step(states[-1], grid, path)
        cmds.append(res.command)
        results.append(res)
        nxt = unicycle_rollout(states[-1], [res.command], dt)[-1]
        states.append(nxt)
        if stop_dist is not None and np.hypot(*(nxt[:2] - path[-1, :2])) < stop_dist:
            break
    return np.array(states), np.array(cmds), results


def test_drives_to_goal_on_open_map():
    grid = _open_grid()
    path = np.array([[0.0, 0.0, 0.0], [3.0, 1.5, 0.0], [6.0, 1.5, 0.0]])
    ctrl = MPPI(MPPIConfig(**SMALL), seed=1)
    states, cmds, results = _run(ctrl, grid, path, (0.0, 0.0, 0.0), 400)
    assert np.hypot(*(states[-1, :2] - path[-1, :2])) < 0.15
    assert abs(cmds[-1, 0]) < 0.05  # it stops at the end of the path
    # it follows the path: never far from the polyline
    assert max(r.distance_to_path_m for r in results) < 0.35
    r = results[10]
    assert isinstance(r, ControlResult)
    assert r.rollout.shape == (31, 3) and r.controls.shape == (30, 2) and r.reference.shape == (31, 3)
    assert r.speed_factor.shape == (30,) and r.rollout_lethal.shape == (31,)
    np.testing.assert_allclose(r.rollout[0], states[10])
    assert r.command == (r.controls[0, 0], r.controls[0, 1])
    assert 1.0 <= r.effective_sample_size <= 256 and r.cost_min <= r.cost_mean
    assert r.lethal_fraction == 0.0 and not r.all_samples_lethal


def test_turns_in_place_when_facing_away():
    grid = _open_grid()
    path = _straight(0.0, 4.0)
    ctrl = MPPI(MPPIConfig(**SMALL), seed=2)
    states, cmds, _ = _run(ctrl, grid, path, (0.0, 0.0, math.pi), 300)
    assert (cmds[:, 0] >= 0.0).all()  # v_min = 0: never reverses
    assert np.hypot(*(states[-1, :2] - path[-1, :2])) < 0.2


def test_steers_round_a_lethal_block():
    h, w = 80, 140
    occ = np.zeros((h, w))
    occ[35:46, 40:46] = 1.0  # a 0.6 x 1.1 m block on the straight line, x in [2, 2.6], y in [-0.5, 0.6]
    grid = GridMap.from_arrays(0.1, (-2.0, -4.0), cvar=np.full((h, w), 0.8), count=np.full((h, w), 20.0),
                               occupancy=occ)
    path = _straight(0.0, 5.0)
    robot, pc = RobotConfig(), PlannerConfig()
    ctrl = MPPI(MPPIConfig(num_samples=512, horizon=40), robot, pc, seed=3)
    states, _, results = _run(ctrl, grid, path, (0.0, 0.0, 0.0), 500, stop_dist=0.15)
    model = FootprintModel.from_robot(robot, pc.footprint_scale, grid.resolution_m, pc.n_heading_bins)
    fp = evaluate_footprints(grid, states, model, pc.cvar_lethal)
    assert not fp.lethal.any() and fp.inside.all()
    assert np.hypot(*(states[-1, :2] - path[-1, :2])) < 0.2
    # it really went round: at the block's x the robot was off the straight line
    at_block = (states[:, 0] > 2.0) & (states[:, 0] < 2.6)
    yb = states[at_block, 1]
    assert at_block.any() and ((yb < -0.5) | (yb > 0.6)).all()


def test_slower_over_low_count_than_high_count():
    h, w = 40, 160
    count = np.full((h, w), 30.0)
    count[:, 80:] = 0.0  # x >= 6 m: never observed
    grid = GridMap.from_arrays(0.1, (-2.0, -2.0), cvar=np.full((h, w), 0.7), count=count,
                               occupancy=np.zeros((h, w)))
    path = _straight(0.0, 11.0, n=60)
    ctrl = MPPI(MPPIConfig(**SMALL, reference_speed_mps=0.8), seed=4)
    states, cmds, results = _run(ctrl, grid, path, (0.0, 0.0, 0.0), 700, stop_dist=0.5)
    x = states[:-1, 0]
    v_high = cmds[(x > 2.0) & (x < 5.0), 0].mean()
    v_low = cmds[(x > 7.0) & (x < 10.0), 0].mean()
    assert v_high > 0.6
    assert v_low < 0.6 * v_high
    # the paper's form alone (action term only, reference not slowed) still slows down
    cfg = MPPIConfig(**SMALL, reference_speed_mps=0.8, condition_reference_speed=False)
    states1, cmds1, _ = _run(MPPI(cfg, seed=4), grid, path, (0.0, 0.0, 0.0), 700, stop_dist=0.5)
    x1 = states1[:-1, 0]
    assert cmds1[(x1 > 7.0) & (x1 < 10.0), 0].mean() < 0.8 * cmds1[(x1 > 2.0) & (x1 < 5.0), 0].mean()
    # the same run without speed conditioning does not slow down (the effect is the count term)
    cfg = MPPIConfig(**SMALL, reference_speed_mps=0.8, n0=-100.0)
    states2, cmds2, _ = _run(MPPI(cfg, seed=4), grid, path, (0.0, 0.0, 0.0), 700, stop_dist=0.5)
    x2 = states2[:-1, 0]
    assert cmds2[(x2 > 7.0) & (x2 < 10.0), 0].mean() > 0.9 * v_high


def test_respects_limits_and_rate_limits():
    grid = _open_grid()
    path = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [-1.0, 3.0, 0.0], [3.0, -2.0, 0.0]])
    cfg = MPPIConfig(**SMALL, v_max_mps=0.7, omega_max_radps=0.9, accel_max_mps2=0.8, alpha_max_radps2=2.0,
                     reference_speed_mps=1.5, noise_sigma_v_mps=1.0, noise_sigma_omega_radps=2.0)
    ctrl = MPPI(cfg, seed=5)
    dt = cfg.dt_s
    _, cmds, results = _run(ctrl, grid, path, (0.0, 0.0, 1.0), 150)
    eps = 1e-9
    assert (cmds[:, 0] >= -eps).all() and (cmds[:, 0] <= 0.7 + eps).all()
    assert (np.abs(cmds[:, 1]) <= 0.9 + eps).all()
    full = np.vstack([[0.0, 0.0], cmds])
    assert (np.abs(np.diff(full[:, 0])) <= 0.8 * dt + eps).all()
    assert (np.abs(np.diff(full[:, 1])) <= 2.0 * dt + eps).all()
    assert np.abs(cmds[:, 0]).max() > 0.65  # the limit is reached, not merely respected by idling
    for r in results[::10]:
        u = np.vstack([[r.controls[0]], r.controls])
        assert (np.abs(np.diff(r.controls[:, 0])) <= 0.8 * dt + eps).all()
        assert (np.abs(np.diff(r.controls[:, 1])) <= 2.0 * dt + eps).all()
        assert (u[:, 0] <= 0.7 + eps).all() and (np.abs(u[:, 1]) <= 0.9 + eps).all()
    # limits default to the robot's
    robot = RobotConfig(max_speed_mps=0.4, max_yaw_rate_radps=0.5)
    lim = MPPI(MPPIConfig(**SMALL), robot).limits
    assert lim.v_max_mps == 0.4 and lim.omega_max_radps == 0.5


def test_u_prev_sets_the_rate_limit_origin():
    grid = _open_grid()
    path = _straight(0.0, 4.0)
    cfg = MPPIConfig(**SMALL, accel_max_mps2=1.0)
    ctrl = MPPI(cfg, seed=6)
    r = ctrl.step((0.0, 0.0, 0.0), grid, path, u_prev=(0.9, 0.0))
    assert abs(r.command[0] - 0.9) <= 1.0 * cfg.dt_s + 1e-9
    r = ctrl.step((0.0, 0.0, 0.0), grid, path, u_prev=(0.0, 0.0))
    assert r.command[0] <= 1.0 * cfg.dt_s + 1e-9
    with pytest.raises(InputError, match="u_prev"):
        ctrl.step((0.0, 0.0, 0.0), grid, path, u_prev=(np.nan, 0.0))


def test_deterministic_for_a_seed_and_reset_repeats():
    grid = _open_grid()
    path = _straight(0.0, 4.0)
    cfg = MPPIConfig(num_samples=128, horizon=20)

    def seq(ctrl):
        out = []
        state = np.zeros(3)
        for _ in range(5):
            r = ctrl.step(state, grid, path)
            out.append(r.controls.copy())
            state = r.rollout[1]
        return np.array(out)

    a = seq(MPPI(cfg, seed=11))
    b = seq(MPPI(cfg, seed=11))
    c = seq(MPPI(cfg, seed=12))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    ctrl = MPPI(cfg, seed=11)
    first = seq(ctrl)
    ctrl.reset()
    assert ctrl.last_command == (0.0, 0.0)
    np.testing.assert_array_equal(seq(ctrl), first)


def test_warm_start_off_is_stateless_apart_from_the_rate_limit():
    grid = _open_grid()
    path = _straight(0.0, 4.0)
    cfg = MPPIConfig(num_samples=128, horizon=20, warm_start=False)
    ctrl = MPPI(cfg, seed=3)
    r1 = ctrl.step((0.0, 0.0, 0.0), grid, path, u_prev=(0.0, 0.0))
    r2 = ctrl.step((0.0, 0.0, 0.0), grid, path, u_prev=(0.0, 0.0))
    # same inputs, fresh noise: similar but not identical answers
    assert not np.array_equal(r1.controls, r2.controls)
    assert abs(r1.command[0] - r2.command[0]) < 0.05


def test_parallel_kernel_gives_identical_results():
    grid = _open_grid()
    path = _straight(0.0, 4.0)
    a = MPPI(MPPIConfig(num_samples=64, horizon=10), seed=9).step((0.1, 0.0, 0.2), grid, path)
    b = MPPI(MPPIConfig(num_samples=64, horizon=10, parallel=True), seed=9).step((0.1, 0.0, 0.2), grid, path)
    np.testing.assert_allclose(a.controls, b.controls, rtol=1e-12, atol=1e-12)
    assert a.cost_min == b.cost_min


def test_boxed_in_reports_all_samples_lethal():
    h, w = 60, 60
    occ = np.ones((h, w))
    grid = GridMap.from_arrays(0.1, (-3.0, -3.0), cvar=np.full((h, w), 0.8), count=np.full((h, w), 5.0),
                               occupancy=occ)
    r = MPPI(MPPIConfig(num_samples=32, horizon=10)).step((0.0, 0.0, 0.0), grid, _straight(0.0, 2.0))
    assert r.all_samples_lethal and r.rollout_lethal.all()
    # leaving the map counts as lethal too
    grid = _open_grid(h=20, w=20, origin=(-1.0, -1.0))
    r = MPPI(MPPIConfig(num_samples=32, horizon=40)).step((0.85, 0.0, 0.0), grid, _straight(0.0, 5.0))
    assert r.lethal_fraction > 0.5


def test_single_point_path_holds_position():
    grid = _open_grid()
    ctrl = MPPI(MPPIConfig(**SMALL), seed=8)
    states, cmds, _ = _run(ctrl, grid, np.array([[0.5, 0.0, 0.0]]), (0.0, 0.0, 0.0), 120)
    assert np.hypot(*(states[-1, :2] - [0.5, 0.0])) < 0.15


@pytest.mark.parametrize(
    "state, path, match",
    [
        ((np.nan, 0.0, 0.0), [[0, 0, 0], [1, 0, 0]], "state"),
        ((0.0, 0.0), [[0, 0, 0], [1, 0, 0]], "state"),
        ((0.0, 0.0, 0.0), [[0, 0], [1, 0]], "path"),
        ((0.0, 0.0, 0.0), np.zeros((0, 3)), "path"),
        ((0.0, 0.0, 0.0), [[0, 0, 0], [np.inf, 0, 0]], "path"),
        ((0.0, 0.0, 0.0), [0.0, 0.0, 0.0], "path"),
    ],
)
def test_invalid_inputs_raise_input_error(state, path, match):
    ctrl = MPPI(MPPIConfig(num_samples=8, horizon=5))
    with pytest.raises(InputError, match=match):
        ctrl.step(state, _open_grid(), path)
    assert ctrl.last_command == (0.0, 0.0)  # nothing applied


def test_invalid_grid_and_constructor_arguments():
    ctrl = MPPI(MPPIConfig(num_samples=8, horizon=5))
    path = _straight(0.0, 1.0)
    bad = _open_grid().with_layers(cvar=np.full((80, 120), np.nan))
    with pytest.raises(InputError, match="cvar"):
        ctrl.step((0.0, 0.0, 0.0), bad, path)
    no_cvar = GridMap.from_arrays(0.1, (0.0, 0.0), count=np.ones((5, 5)))
    with pytest.raises(InputError, match="cvar"):
        ctrl.step((0.0, 0.0, 0.0), no_cvar, path)
    with pytest.raises(InputError, match="grid"):
        ctrl.step((0.0, 0.0, 0.0), np.zeros((5, 5)), path)
    with pytest.raises(InputError, match="config"):
        MPPI({"num_samples": 3})
    with pytest.raises(InputError, match="seed"):
        MPPI(seed=-1)


def test_warm_start_shift_follows_the_call_period():
    grid = _open_grid()
    path = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [4.0, -1.0, 0.0]])
    cfg = MPPIConfig(num_samples=64, horizon=20, call_period_s=0.15)  # 3 steps of 0.05 s
    ctrl = MPPI(cfg, seed=1)
    r = ctrl.step((0.0, 0.0, 0.0), grid, path)
    np.testing.assert_array_equal(ctrl._u_nom[:17], r.controls[3:])
    np.testing.assert_array_equal(ctrl._u_nom[17:], np.repeat(r.controls[-1:], 3, axis=0))
    one = MPPI(cfg.replace(call_period_s=None), seed=1)
    r1 = one.step((0.0, 0.0, 0.0), grid, path)
    np.testing.assert_array_equal(one._u_nom[:19], r1.controls[1:])
    st = r1.cost_stats
    assert st["min"] == r1.cost_min and st["ess"] == r1.effective_sample_size
    assert set(st) == {"min", "mean", "optimal", "ess", "lethal_fraction"}


@pytest.mark.parametrize("gain", [0.0, 3.0])
def test_graded_lethal_cost_steers_out_when_every_sample_starts_lethal(gain):
    # a 0.4 m corridor (lethal below y = 1.1 m and above 1.5 m) narrower than the footprint (0.46 m
    # at 1.3x): every predicted state of every sample is lethal. The robot stands at y = 1.0 with
    # the path along y = 1.0. With the binary penalty every sample pays the same lethal cost and the
    # path holds the robot where it is; the graded one prefers the samples that shrink the
    # footprint's overlap, i.e. move into the corridor (+y).
    from zestnav.planning.footprint import footprint_lethal_share

    grid = _open_grid()
    occ = np.array(grid["occupancy"])

    def row(y):
        return int(round((y - grid.origin_xy[1]) / grid.resolution_m))

    occ[: row(1.1), :] = 1.0
    occ[row(1.5):, :] = 1.0
    grid = grid.with_layers(occupancy=occ)
    pc = PlannerConfig(footprint_scale=1.3)
    path = _straight(0.0, 5.0, y=1.0)
    ctrl = MPPI(MPPIConfig(lethal_overlap_gain=gain, **SMALL), RobotConfig(), pc, seed=0)
    states, _, results = _run(ctrl, grid, path, np.array([0.0, 1.0, 0.0]), 20)
    assert all(r.all_samples_lethal for r in results)
    model = FootprintModel.from_robot(RobotConfig(), pc.footprint_scale, grid.resolution_m, pc.n_heading_bins)
    lethal = (occ >= 0.5).astype(np.uint8)
    share = [footprint_lethal_share(lethal, *grid.origin_xy, grid.resolution_m, model.offsets, model.n_cells, *s)
             for s in states]
    assert share[0] == pytest.approx(0.6)
    if gain > 0:
        assert states[-1][1] > 1.15 and share[-1] < 0.4  # into the corridor
    else:
        assert abs(states[-1][1] - 1.0) < 0.05 and min(share) == pytest.approx(0.6)  # no pull out


@pytest.mark.parametrize("ignore", [False, True])
def test_ignore_start_lethal_tells_backing_out_from_driving_on(ignore):
    # ground lethal by CVaR beyond x = 0.3 m; the robot at the origin faces it, so the front of its 1.3x
    # footprint (0.35 m ahead) overlaps the lethal cells; the path turns away to the north-west. With the
    # paper's binary rule every sample starts lethal; with ignore_start_lethal the cells a turn in place
    # covers there do not count, so samples differ, and the robot turns away without covering more.
    from zestnav.planning.footprint import footprint_lethal_share

    grid = _open_grid(origin=(-6.0, -4.0))
    cvar = np.array(grid["cvar"])
    cvar[:, int(round((0.3 - grid.origin_xy[0]) / grid.resolution_m)):] = 0.0
    grid = grid.with_layers(cvar=cvar)
    before = {k: np.array(grid[k]) for k in grid.layers}
    pc = PlannerConfig(footprint_scale=1.3)
    path = np.stack([np.linspace(0.0, -1.5, 30), np.linspace(0.0, 3.0, 30), np.full(30, 2.03)], axis=1)
    ctrl = MPPI(MPPIConfig(ignore_start_lethal=ignore, **SMALL), RobotConfig(), pc, seed=0)
    states, _, results = _run(ctrl, grid, path, np.array([0.0, 0.0, 0.0]), 40)
    model = FootprintModel.from_robot(RobotConfig(), pc.footprint_scale, grid.resolution_m, pc.n_heading_bins)
    lethal = (cvar < pc.cvar_lethal).astype(np.uint8)
    share = [footprint_lethal_share(lethal, *grid.origin_xy, grid.resolution_m, model.offsets, model.n_cells, *s)
             for s in states]
    assert share[0] > 0.1
    on_lethal = [r for r, sh in zip(results, share) if sh > 0]  # steps taken from a pose overlapping lethal
    assert len(on_lethal) >= 5
    if ignore:  # the samples that stay clear of new lethal cells win: some sample and the optimal rollout are clear
        assert any(not r.all_samples_lethal and not r.rollout_lethal.any() for r in on_lethal[:5])
    else:
        assert all(r.all_samples_lethal for r in on_lethal)
    assert max(share) <= share[0] + 1e-12 and share[-1] == 0.0  # out, never deeper in
    for k, v in before.items():  # the grid is not changed
        np.testing.assert_array_equal(np.asarray(grid[k]), v)


def test_speed_count_slows_the_robot_where_it_says_nothing_was_observed():
    # the grid's count is 20 everywhere (labelled ground); speed_count says a band 1.0-2.0 m ahead holds
    # no observation (hole filling lent it the count around). The speed factor then reads 0 there:
    # the robot crosses the band at f(0) of the path's speed and speeds up again after it. The lethal
    # cells still come from the grid: a speed_count of 0 does not make low-CVaR cells valid.
    grid = _open_grid()
    path = _straight(0.0, 4.0)
    band = np.array(grid["count"])
    xs = grid.origin_xy[0] + (np.arange(grid.shape[1]) + 0.5) * grid.resolution_m
    band[:, (xs > 1.0) & (xs < 2.0)] = 0.0
    speeds = {}
    for name, kw in (("grid", {}), ("band", {"speed_count": band})):
        ctrl = MPPI(MPPIConfig(**SMALL), seed=3)
        st, v = np.array([0.0, 0.0, 0.0]), []
        for _ in range(120):
            r = ctrl.step(st, grid, path, **kw)
            v.append((st[0], r.command[0]))
            st = unicycle_rollout(st, [r.command], ctrl.config.dt_s)[-1]
        speeds[name] = np.array(v)

    def mean_v(name, lo, hi):
        a = speeds[name]
        sel = (a[:, 0] > lo) & (a[:, 0] < hi)
        assert sel.sum() >= 3
        return a[sel, 1].mean()
    assert mean_v("band", 1.2, 1.8) < 0.75 * mean_v("grid", 1.2, 1.8)
    assert mean_v("band", 0.3, 0.7) == pytest.approx(mean_v("grid", 0.3, 0.7), rel=0.2)
    # lethality still from the grid's own count and CVaR
    cv = np.array(grid["cvar"])
    cv[:, (xs > 1.0) & (xs < 2.0)] = 0.0
    wall = grid.with_layers(cvar=cv)
    r = MPPI(MPPIConfig(**SMALL), seed=3).step([0.9, 0.0, 0.0], wall, path, speed_count=band)
    assert r.all_samples_lethal
    with pytest.raises(InputError, match="speed_count"):
        MPPI(MPPIConfig(**SMALL)).step([0.0, 0.0, 0.0], grid, path, speed_count=band[:-1])
    with pytest.raises(InputError, match="speed_count"):
        MPPI(MPPIConfig(**SMALL)).step([0.0, 0.0, 0.0], grid, path, speed_count=-band)
