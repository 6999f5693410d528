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


def run(voxels, shape=(2, 3), ground_z=0.0, config=CFG):
    arr = np.array(voxels, dtype=float)
    return compress_pillars(arr[:, :3].astype(int), arr[:, 3], arr[:, 4], arr[:, 5], arr[:, 6], arr[:, 7],
                            ix0=0, iy0=0, shape=shape, resolution_m=0.1, robot=ROBOT, risk=RISK,
                            config=config, ground_z=ground_z)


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


def test_labelled_partly_filled_voxel_counts_with_labelled_occupancy_threshold():
    """A rock face filling part of a voxel: hits and passes mix (p 0.3), a camera point labelled it lethal."""
    rock, grass = [0.05, 0.1], [0.8, 0.75]
    vox = [
        # column (0,0): grass ground, a labelled rock voxel of the obstacle band at p 0.3
        voxel(0, 0, -1, 0.9, grass), voxel(0, 0, 2, 0.3, rock),
        # column (1,0): the ground split voxel just above z = 0 (iz 0, below the obstacle band), labelled, p 0.3
        voxel(1, 0, -1, 0.9, grass), voxel(1, 0, 0, 0.3, rock),
        # column (2,0): a labelled voxel of the band at p 0.05 (a stray point in free space)
        voxel(2, 0, -1, 0.9, grass), voxel(2, 0, 2, 0.05, rock),
    ]
    default = run(vox, shape=(1, 3))
    np.testing.assert_allclose(default["cvar"][0], c_of(grass), rtol=1e-9)  # the face falls through
    np.testing.assert_allclose(default["elevation"][0], 0.0, atol=1e-12)
    g = run(vox, shape=(1, 3), config=MapConfig(labelled_occupancy_threshold=0.1))
    np.testing.assert_allclose(g["cvar"][0], [c_of(rock), c_of(grass), c_of(grass)], rtol=1e-9)
    np.testing.assert_allclose(g["count"][0], [2, 2, 2])
    np.testing.assert_allclose(g["elevation"][0], [0.3, 0.0, 0.0], atol=1e-12)  # raised: a solid, not flat ground
    np.testing.assert_allclose(g["occupancy"][0], 0.0)  # labelled voxels are covered either way
    # with labelled_occupancy_max_mean only what the answers call an obstacle: a grass face's low-count labels
    # in a partly filled voxel (mean 0.5) leave the cell to its ground, the rock's face (mean ~0.2) does not
    grass_face = [voxel(0, 0, -1, 0.9, grass), voxel(0, 0, 2, 0.3, [0.5]), voxel(1, 0, -1, 0.9, grass),
                  voxel(1, 0, 2, 0.3, rock)]
    for max_mean, expect in ((1.0, [c_of([0.5]), c_of(rock)]), (0.3, [c_of(grass), c_of(rock)])):
        cfg = MapConfig(labelled_occupancy_threshold=0.1, labelled_occupancy_max_mean=max_mean)
        np.testing.assert_allclose(run(grass_face, shape=(1, 2), config=cfg)["cvar"][0], expect, rtol=1e-9)


def test_labelled_occupancy_threshold_on_a_scanned_face_and_validation():
    """A VoxelMap: a labelled face whose voxels rays also cross (more passes than hits) enters the grid with the key."""
    vm_cfg = MapConfig(labelled_occupancy_threshold=0.1)
    maps = {}
    for name, cfg in (("default", MapConfig()), ("labelled", vm_cfg)):
        vm = VoxelMap(cfg)
        face = np.array([[1.05, 0.05, z] for z in (0.15, 0.25, 0.35)])
        beyond = np.array([[1.35, 0.05, z] for z in (0.15, 0.25, 0.35)])  # rays through the face's voxels
        ground = np.array([[x, 0.05, 0.02] for x in np.arange(0.05, 1.5, 0.1)])
        for _ in range(3):
            vm.insert_scan(np.concatenate([face, ground]), [0.05, 0.05, 0.25],
                           values=np.concatenate([np.full(3, 0.05), np.full(len(ground), 0.8)]))
            for _ in range(2):
                vm.insert_scan(beyond, [0.05, 0.05, 0.25])
        q = vm.query(face)
        assert (q["p_occ"] < 0.5).all() and (q["p_occ"] > 0.1).all() and (q["count"] > 0).all()
        maps[name] = vm.to_grid(ROBOT, RISK, center_xy=(0.75, 0.05), size_m=(1.5, 0.3))
    cell = maps["default"].world_to_cell([1.05, 0.05])
    other = maps["default"].world_to_cell([0.55, 0.05])  # plain ground
    # default: the face's cell reads as the ground under it; with the key, as the face (lethal) and raised
    assert maps["default"]["cvar"][cell] == pytest.approx(maps["default"]["cvar"][other])
    assert maps["labelled"]["cvar"][cell] < 0.0 < maps["labelled"]["cvar"][other]
    assert maps["default"]["elevation"][cell] == pytest.approx(maps["default"]["elevation"][other])  # the ground's
    assert maps["labelled"]["elevation"][cell] == pytest.approx(0.4)
    assert maps["default"]["cvar"][other] == maps["labelled"]["cvar"][other]
    with pytest.raises(ValueError, match="labelled_occupancy_threshold"):
        MapConfig(labelled_occupancy_threshold=0.6)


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


@pytest.mark.parametrize("above_band_height_m", [None, 1.0])
def test_to_grid_equals_pure_function_on_the_map_arrays(above_band_height_m):
    vm = _scene_map()
    kw = dict(center_xy=(0.3, -0.2), size_m=(3.7, 2.9), ground_z=0.0, above_band_height_m=above_band_height_m)
    g = vm.to_grid(ROBOT, RISK, **kw)
    alpha, beta = vm.counts()
    pure = compress_pillars(vm.voxel_keys(), alpha / (alpha + beta), *vm.nig_params(),
                            ix0=int(round(g.origin_xy[0] / 0.1)), iy0=int(round(g.origin_xy[1] / 0.1)),
                            shape=g.shape, resolution_m=0.1, robot=ROBOT, risk=RISK, config=vm.config,
                            above_band_height_m=above_band_height_m)
    assert sorted(pure.layers) == sorted(g.layers)
    if above_band_height_m is not None:  # the scene has labelled and occupied voxels above the band
        assert np.isfinite(pure["above_mean"]).any() and np.isfinite(pure["above_elevation"]).any()
    for name in g.layers:
        np.testing.assert_array_equal(g[name], pure[name], err_msg=name)


def test_pure_function_rejects_a_bad_above_band_height():
    with pytest.raises(InputError, match="above_band_height_m"):
        compress_pillars(np.zeros((1, 3), int), [0.9], [0.5], [1], [1], [1], ix0=0, iy0=0, shape=(1, 1),
                         resolution_m=0.1, above_band_height_m=float("nan"))


def _random_labelled_map(seed):
    """A seeded random map: scans of points scattered from below the band to above a tall robot's band, half of
    them labelled, then labels fused into some free voxels (free labelled voxels above the band)."""
    rng = np.random.default_rng(seed)
    vm = VoxelMap(MapConfig(resolution_m=0.1))
    for _ in range(4):
        origin = np.array([*rng.uniform(-0.3, 0.3, 2), rng.uniform(0.3, 1.2)])
        n = 300
        pts = np.column_stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-1.2, 1.2, n), rng.uniform(-0.3, 1.8, n)])
        vm.insert_scan(pts, origin, values=np.where(rng.random(n) < 0.5, rng.random(n), np.nan))
    free = vm.voxel_centers()[~vm.occupied_mask()]
    vm.insert_values(free[rng.choice(free.shape[0], 60, replace=False)], rng.random(60))
    return vm


def test_pillar_reduce_arrays_equals_slots_kernel_on_a_random_map():
    """The array reference and the storage kernel agree on every output, the above-band ones included."""
    from zestnav.mapping import _kernels as K

    vm = _random_labelled_map(7)
    c = vm.config
    kappa0 = float(P0.kappa)
    keys = vm.voxel_keys()  # slot order
    alpha, beta = vm.counts()
    gamma, kappa, _, _ = vm.nig_params()
    p_occ = alpha / (alpha + beta)
    n_obs = np.maximum(kappa - kappa0, 0.0)
    nig_row = vm._nig_idx[: vm.n_voxels].astype(np.int64)  # voxel -> NIG row, as the slots kernel's cand_idx
    ix0, iy0, w, h = -8, -10, 15, 17  # the window cuts off some of the map's columns
    band = band_indices(0.1, 0.0, ROBOT, c)
    tall_hi = band_indices(0.1, 0.0, ROBOT.replace(height_m=1.5), c).iz_hi
    assert keys[:, 2].max() > tall_hi and keys[:, 2].min() < band.iz_lo  # voxels beyond both ends
    assert (keys[:, 0] < ix0).any() and (keys[:, 1] >= iy0 + h).any()  # and outside the window
    inputs = (keys[:, 0] - ix0, keys[:, 1] - iy0, keys[:, 2], p_occ, n_obs, gamma)
    before = [a.copy() for a in inputs]
    cases = ([(hi, float(c.occupancy_threshold), 1.0) for hi in (tall_hi, band.iz_hi, band.iz_hi - 2)]
             + [(tall_hi, 0.1, 1.0), (tall_hi, 0.1, 0.3)])
    for iz_above_hi, lab_thr, lab_max_gamma in cases:
        ref = K.pillar_reduce_arrays(*inputs, w, h, band.iz_lo, band.iz_hi, band.iz_obstacle,
                                     float(c.occupancy_threshold), float(c.obstacle_min_observations), iz_above_hi,
                                     lab_thr, lab_max_gamma)
        got = K.pillar_reduce_slots(vm._slot_key, vm.n_voxels, vm._alpha, vm._beta, vm._nig_idx, vm._nig[0],
                                    vm._nig[1], kappa0, ix0, iy0, w, h, band.iz_lo, band.iz_hi, band.iz_obstacle,
                                    float(c.occupancy_threshold), float(c.obstacle_min_observations), iz_above_hi,
                                    lab_thr, lab_max_gamma)
        assert len(ref) == len(got) == 7
        occ, top_iz, known, cand_col, cand_idx, above_iz, above_gamma = ref
        for name, a, b in (("occ", occ, got[0]), ("top_iz", top_iz, got[1]), ("known", known, got[2]),
                           ("above_iz", above_iz, got[5]), ("above_gamma", above_gamma, got[6])):
            assert a.shape == b.shape == (h * w,) and a.dtype == b.dtype, name
            np.testing.assert_array_equal(a, b, err_msg=name)  # NaNs at the same places
        pairs_ref = list(zip(cand_col.tolist(), nig_row[cand_idx].tolist()))
        pairs_got = list(zip(got[3].tolist(), got[4].tolist()))
        assert len(set(pairs_ref)) == len(pairs_ref) and set(pairs_ref) == set(pairs_got)
        assert len(pairs_got) == len(pairs_ref)
        # not vacuous: candidates, obstacle vetoes, occupied and labelled voxels in the band, and above it
        assert len(pairs_ref) > 10 and (occ > 0).sum() > 10 and (top_iz > K.INDEX_MIN - 1).sum() > 10
        if iz_above_hi > band.iz_hi:
            col_ok = (keys[:, 0] >= ix0) & (keys[:, 0] < ix0 + w) & (keys[:, 1] >= iy0) & (keys[:, 1] < iy0 + h)
            above = col_ok & (keys[:, 2] > band.iz_hi) & (keys[:, 2] <= iz_above_hi)
            lab = n_obs > 1e-9
            occd = p_occ > c.occupancy_threshold
            assert (above & lab & occd).sum() > 10 and (above & lab & ~occd).sum() > 10
            assert (above & occd & ~lab).sum() > 10
            assert (col_ok & lab & (keys[:, 2] > iz_above_hi)).any()  # labels beyond the tall band: ignored
            assert (above_iz > K.INDEX_MIN - 1).sum() > 10 and np.isfinite(above_gamma).sum() > 10
            # some column's lowest label above the band is a free voxel's (occupancy does not matter)
            free_min = np.full(h * w, np.inf)
            sel = above & lab & ~occd
            cols = (keys[sel, 1] - iy0) * w + (keys[sel, 0] - ix0)
            np.minimum.at(free_min, cols, gamma[sel])
            assert (free_min == above_gamma).any()
            assert (np.isfinite(above_gamma) != (above_iz > K.INDEX_MIN - 1)).any()  # the two differ somewhere
        else:
            assert (above_iz == K.INDEX_MIN - 1).all() and np.isnan(above_gamma).all()
    for a, b in zip(inputs, before):
        np.testing.assert_array_equal(a, b)  # a pure function
