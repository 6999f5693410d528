"""Pillar compression on hand-built columns (DESIGN §4)."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.mapping import VoxelMap
from zestnav.mapping.config import MapConfig
from zestnav.mapping.nig import posterior, prior
from zestnav.mapping.pillar import band_indices, compress_pillars, nig_scale_sq
from zestnav.risk import cvar
from zestnav.risk.config import RiskConfig
from zestnav.robot import RobotConfig

CFG = MapConfig()
ROBOT = RobotConfig()          # height 0.35, max step 0.05
RISK = RiskConfig(method="exact")
P0 = prior(CFG)


def voxel(ix, iy, iz, p_occ, samples=()):
    nig = posterior(np.asarray(samples, float), prior=P0) if len(samples) else P0
    return (ix, iy, iz, p_occ, *[float(v) for v in nig])


def run(voxels, shape=(2, 3), ground_z=0.0):
    arr = np.array(voxels, dtype=float)
    return compress_pillars(arr[:, :3].astype(int), arr[:, 3], arr[:, 4], arr[:, 5], arr[:, 6], arr[:, 7],
                            ix0=0, iy0=0, shape=shape, resolution_m=0.1, robot=ROBOT, risk=RISK,
                            config=CFG, ground_z=ground_z)


def c_of(samples):
    return float(cvar(*posterior(np.asarray(samples, float), prior=P0), confidence=0.9, method="exact"))


def test_band_indices_default_robot():
    b = band_indices(0.1, 0.0, ROBOT, CFG)
    assert (b.iz_lo, b.iz_hi, b.iz_obstacle) == (-2, 4, 1)
    b = band_indices(0.1, 1.0, ROBOT, CFG)
    assert (b.iz_lo, b.iz_hi, b.iz_obstacle) == (8, 14, 11)


def test_hand_built_columns():
    good, bad = [0.9, 0.85, 0.95], [0.1, 0.2]
    vox = [
        # column (0,0): good ground + a bad occupied voxel in the band -> worst case wins
        voxel(0, 0, -1, 0.8, good), voxel(0, 0, 2, 0.7, bad),
        # column (1,0): good ground, bad overhang above the robot (iz 8 = 0.8 m) is ignored,
        # and an occupied bad voxel below the band (ditch bottom) too
        voxel(1, 0, 0, 0.9, good), voxel(1, 0, 8, 0.9, bad), voxel(1, 0, -5, 0.9, bad),
        # column (2,0): geometric obstacle, never labelled -> occupancy veto, prior CVaR
        voxel(2, 0, 2, 0.9), voxel(2, 0, 0, 0.3),
        # column (1,1): only free voxels observed
        voxel(1, 1, 0, 0.2), voxel(1, 1, 3, 0.25),
        # column (2,1): labelled but not occupied (p = 0.4): not a candidate; a ground voxel
        # below the obstacle band (iz 0) does not count as an obstacle
        voxel(2, 1, 1, 0.4, bad), voxel(2, 1, 0, 0.9),
    ]
    g = run(vox)
    assert g.shape == (2, 3)
    prior_cvar = float(cvar(*P0, confidence=0.9, method="exact"))
    np.testing.assert_allclose(g["cvar"][0], [c_of(bad), c_of(good), prior_cvar], rtol=1e-9)
    np.testing.assert_allclose(g["count"][0], [2, 3, 0])
    np.testing.assert_allclose(g["mean"][0, :2], [posterior(np.array(bad), prior=P0).gamma,
                                                  posterior(np.array(good), prior=P0).gamma])
    pb = posterior(np.array(bad), prior=P0)
    np.testing.assert_allclose(g["variance"][0, 0], nig_scale_sq(pb.kappa, pb.a, pb.b, "predictive"))
    # occupancy: column (0,0)'s bad voxel is covered (labelled) -> no veto
    np.testing.assert_allclose(g["occupancy"][0], [0.0, 0.0, 0.9])
    np.testing.assert_allclose(g["elevation"][0], [0.3, 0.1, 0.3])
    # row 1: (0,1) unknown, (1,1) free, (2,1) labelled-but-free voxel
    np.testing.assert_allclose(g["known"], [[1, 1, 1], [0, 1, 1]])
    np.testing.assert_allclose(g["count"][1], [0, 0, 0])
    np.testing.assert_allclose(g["cvar"][1], prior_cvar)
    np.testing.assert_allclose(g["occupancy"][1], [0.0, 0.25, 0.0])  # (2,1,1) is labelled: covered
    assert np.isnan(g["elevation"][1, 0]) and np.isnan(g["elevation"][1, 1])
    np.testing.assert_allclose(g["elevation"][1, 2], 0.1)
    np.testing.assert_allclose(g.origin_xy, [0.0, 0.0])


def test_ground_z_shifts_the_band():
    vox = [voxel(0, 0, 12, 0.9)]  # 1.2 m: overhang for ground 0, obstacle for ground 1
    assert run(vox, shape=(1, 1))["occupancy"][0, 0] == 0.0
    assert run(vox, shape=(1, 1), ground_z=1.0)["occupancy"][0, 0] == 0.9


def test_mismatched_lengths_raise():
    with pytest.raises(InputError, match="gamma"):
        compress_pillars(np.zeros((2, 3), int), [0.9, 0.9], [0.5], [1, 1], [1, 1], [1, 1],
                         ix0=0, iy0=0, shape=(1, 1), resolution_m=0.1)
    with pytest.raises(InputError, match="shape"):
        compress_pillars(np.zeros((0, 3), int), [], [], [], [], [], ix0=0, iy0=0, shape=(0, 1),
                         resolution_m=0.1)
    for bad in (np.zeros((3, 2), int), np.zeros((2, 3)) + 0.5):  # wrong width, float indices
        with pytest.raises(InputError, match="ixyz"):
            compress_pillars(bad, [0.9] * 3, [0.5] * 3, [1] * 3, [1] * 3, [1] * 3,
                             ix0=0, iy0=0, shape=(1, 1), resolution_m=0.1)


def _scene_map():
    """Flat ground labelled 0.9 with a wall at x in [2.0, 2.1) labelled 0.0 on its left half."""
    vm = VoxelMap(MapConfig(resolution_m=0.1))
    origin = np.array([0.05, 0.05, 0.5])
    xs, ys = np.meshgrid(np.arange(-1.0, 1.95, 0.05) + 0.025, np.arange(-1.5, 1.5, 0.05) + 0.025)
    ground = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.02)], axis=1)
    wy, wz = np.meshgrid(np.arange(-1.5, 1.5, 0.05) + 0.025, np.arange(0.0, 1.0, 0.05) + 0.025)
    wall = np.stack([np.full(wy.size, 2.05), wy.ravel(), wz.ravel()], axis=1)
    pts = np.concatenate([ground, wall])
    vals = np.concatenate([np.full(len(ground), 0.9), np.where(wall[:, 1] < 0, 0.0, np.nan)])
    for _ in range(2):
        vm.insert_scan(pts, origin, values=vals)
    return vm


def test_to_grid_on_a_small_scene():
    vm = _scene_map()
    g = vm.to_grid(ROBOT, RISK, center_xy=(0.5, 0.0), size_m=(4.0, 3.0))
    assert g.shape == (30, 40)
    np.testing.assert_allclose(g.origin_xy, [-1.5, -1.5])
    iy, ix = g.world_to_cell([1.0, 0.5])
    assert g["count"][iy, ix] == 2 and g["known"][iy, ix] == 1
    np.testing.assert_allclose(g["occupancy"][iy, ix], 1 / 4)  # free voxels above: Beta(1, 1 + 2)
    np.testing.assert_allclose(g["mean"][iy, ix], posterior(np.array([0.9, 0.9]), prior=P0).gamma)
    wy_lab, wx = g.world_to_cell([2.05, -0.75])
    wy_unl, _ = g.world_to_cell([2.05, 0.75])
    assert g["cvar"][wy_lab, wx] < 0.0 and g["count"][wy_lab, wx] == 2 and g["occupancy"][wy_lab, wx] == 0
    assert g["occupancy"][wy_unl, wx] > 0.5 and g["count"][wy_unl, wx] == 0
    np.testing.assert_allclose(g["elevation"][wy_unl, wx], 0.5)  # band top, wall is taller
    # behind the wall nothing is observed
    by, bx = g.world_to_cell([2.3, 0.0])
    assert g["known"][by, bx] == 0 and g["count"][by, bx] == 0
    # whole map covers every voxel column
    full = vm.to_grid(ROBOT, RISK)
    keys = vm.voxel_keys()
    assert full.shape == (np.ptp(keys[:, 1]) + 1, np.ptp(keys[:, 0]) + 1)


def test_to_grid_argument_errors():
    vm = VoxelMap()
    with pytest.raises(InputError, match="empty"):
        vm.to_grid()
    with pytest.raises(InputError, match="center_xy"):
        vm.to_grid(center_xy=(0, 0))
    with pytest.raises(InputError, match="size_m"):
        vm.to_grid(center_xy=(0, 0), size_m=-1.0)
    with pytest.raises(InputError, match="size_m"):
        vm.to_grid(center_xy=(0, 0), size_m="big")
    with pytest.raises(InputError, match="size_m"):
        vm.to_grid(center_xy=(0, 0), size_m=(1.0, 2.0, 3.0))
    with pytest.raises(InputError, match="center_xy"):
        vm.to_grid(center_xy=(0, np.nan), size_m=1.0)
    with pytest.raises(InputError, match="index range"):  # not a MemoryError deep in numpy
        vm.to_grid(center_xy=(0, 0), size_m=1e7)
    with pytest.raises(InputError, match="ground_z"):
        vm.to_grid(center_xy=(0, 0), size_m=1.0, ground_z=np.nan)
    g = vm.to_grid(center_xy=(0, 0), size_m=1.0)
    assert g.shape == (10, 10) and (g["known"] == 0).all()


def test_above_band_layer_is_the_taller_bands_top_in_the_same_pass():
    """``above_elevation``: the top of the highest occupied voxel above the band (up to a taller band), the
    information a second compression with a taller robot would give, without changing the standard layers."""
    vm = _scene_map()  # the wall is 1 m tall, the band tops out at 0.5 m
    vm.insert_scan([[0.55, 0.55, 1.65], [0.55, 0.55, 2.95]], [0.05, 0.05, 0.5])  # returns at 1.65 m and 2.95 m
    kw = dict(center_xy=(0.5, 0.0), size_m=(4.0, 3.0))
    plain = vm.to_grid(ROBOT, RISK, **kw)
    g = vm.to_grid(ROBOT, RISK, above_band_height_m=2.0, **kw)
    assert "above_elevation" not in plain.layers
    for name in plain.layers:
        np.testing.assert_array_equal(g[name], plain[name], err_msg=name)
    tall = vm.to_grid(ROBOT.replace(height_m=2.0), RISK, **kw)
    band_top = (band_indices(0.1, 0.0, ROBOT, vm.config).iz_hi + 1) * 0.1
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(np.isfinite(g["above_elevation"]), tall["elevation"] > band_top + 1e-9)
    wy, wx = g.world_to_cell([2.05, 0.75])
    np.testing.assert_allclose(g["above_elevation"][wy, wx], 1.0)  # the wall's top
    py, px = g.world_to_cell([0.55, 0.55])
    np.testing.assert_allclose(g["above_elevation"][py, px], 1.7)  # the 1.65 m return; 2.95 m is above 2.1 m
    assert np.isnan(g["above_elevation"][g.world_to_cell([1.0, -1.0])])  # ground only
    low = vm.to_grid(ROBOT, RISK, above_band_height_m=0.1, **kw)  # lower than the robot: nothing above
    assert np.isnan(low["above_elevation"]).all()
    for bad in (np.nan, -1.0):
        with pytest.raises(InputError, match="above_band_height_m"):
            vm.to_grid(ROBOT, RISK, above_band_height_m=bad, **kw)


def test_above_mean_layer_is_the_lowest_label_above_the_band():
    """``above_mean``: the lowest posterior mean of labelled voxels (occupied or free) above the band; NaN where
    nothing above the band is labelled, and labels inside the band do not count."""
    vm = _scene_map()  # the wall (1 m) is labelled 0.0 on its left half (y < 0), unlabelled on its right half
    origin = [0.05, 0.05, 1.5]
    vm.insert_scan([[0.55, 0.55, 0.65]], origin, values=[0.8])  # a labelled return above the band
    vm.insert_scan([[0.55, 0.55, 0.75]], origin, values=[0.6])  # and a second, lower label in the same column
    vm.insert_values([[0.95, 0.55, 0.65]], [0.7])  # a free voxel the low rays to the wall passed through
    kw = dict(center_xy=(0.5, 0.0), size_m=(4.0, 3.0))
    g = vm.to_grid(ROBOT, RISK, above_band_height_m=2.0, **kw)
    assert g["above_mean"].shape == g.shape
    py, px = g.world_to_cell([0.55, 0.55])
    assert g["above_mean"][py, px] == pytest.approx(min(
        vm.query([[0.55, 0.55, 0.65], [0.55, 0.55, 0.75]])["gamma"]))
    assert 0.55 < g["above_mean"][py, px] < 0.8
    wall = vm.query([[2.05, -0.75, z] for z in (0.55, 0.65, 0.75, 0.85, 0.95)])["gamma"]  # the labelled wall
    assert g["above_mean"][g.world_to_cell([2.05, -0.75])] == pytest.approx(wall.min()) and wall.max() < 0.2
    assert np.isnan(g["above_mean"][g.world_to_cell([2.05, 0.75])])  # the unlabelled half
    assert np.isnan(g["above_mean"][g.world_to_cell([1.0, -1.0])])  # ground labels lie in the band
    free = vm.query([[0.95, 0.55, 0.65]])
    assert free["p_occ"][0] < 0.5 and g["above_mean"][g.world_to_cell([0.95, 0.55])] == pytest.approx(free["gamma"][0])


def test_to_grid_equals_pure_function_on_the_map_arrays():
    vm = _scene_map()
    kw = dict(center_xy=(0.3, -0.2), size_m=(3.7, 2.9), ground_z=0.0)
    g = vm.to_grid(ROBOT, RISK, **kw)
    alpha, beta = vm.counts()
    pure = compress_pillars(vm.voxel_keys(), alpha / (alpha + beta), *vm.nig_params(),
                            ix0=int(round(g.origin_xy[0] / 0.1)), iy0=int(round(g.origin_xy[1] / 0.1)),
                            shape=g.shape, resolution_m=0.1, robot=ROBOT, risk=RISK, config=vm.config)
    for name in g.layers:
        np.testing.assert_array_equal(g[name], pure[name], err_msg=name)
