"""VoxelMap insertion: counting sensor model with OctoMap once-per-scan semantics (DESIGN §3)."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.mapping import VoxelMap
from zestnav.mapping.config import MapConfig
from zestnav.mapping.nig import posterior, prior, update

from .raycast_reference import ref_scan_counts


def counts_by_key(vm):
    keys = [tuple(k) for k in vm.voxel_keys().tolist()]
    alpha, beta = vm.counts()
    return dict(zip(keys, zip(alpha.tolist(), beta.tolist())))


def random_scan(rng, n, origin, spread=3.0):
    pts = origin + rng.normal(size=(n, 3)) * spread
    return pts


@pytest.mark.parametrize("scratch", [1 << 26, 0], ids=["dense", "hash"])
def test_scan_matches_brute_force_counts(scratch):
    cfg = MapConfig(resolution_m=0.25, max_range_m=4.0, scratch_max_cells=scratch)
    rng = np.random.default_rng(3)
    origin = np.array([0.13, -0.07, 0.41])
    expect = {}
    vm = VoxelMap(cfg)
    for _ in range(3):
        pts = random_scan(rng, 60, origin)
        hits, free = ref_scan_counts(pts, origin, cfg.resolution_m, cfg.max_range_m)
        st = vm.insert_scan(pts, origin)
        assert st.dense_scratch == (scratch > 0)
        assert st.n_hit_voxels == len(hits) and st.n_free_voxels == len(free)
        for k in hits:
            a, b = expect.get(k, (cfg.alpha0, cfg.beta0))
            expect[k] = (a + 1, b)
        for k in free:
            a, b = expect.get(k, (cfg.alpha0, cfg.beta0))
            expect[k] = (a, b + 1)
        origin = origin + rng.normal(size=3) * 0.3
    got = counts_by_key(vm)
    assert got == expect


def test_dense_and_hash_paths_agree():
    rng = np.random.default_rng(11)
    pts = rng.uniform(-8, 8, size=(500, 3))
    a = VoxelMap(MapConfig(resolution_m=0.2))
    b = VoxelMap(MapConfig(resolution_m=0.2, scratch_max_cells=0))
    for vm in (a, b):
        vm.insert_scan(pts, [0.5, 0.5, 0.5])
        vm.insert_scan(pts[::-1] * 0.5, [1.0, -0.3, 0.2])
    assert counts_by_key(a) == counts_by_key(b)


def test_many_rays_through_one_voxel_count_once_and_hit_wins():
    vm = VoxelMap(MapConfig(resolution_m=0.1))
    origin = np.array([0.05, 0.05, 0.05])
    # 50 rays along +x through voxels 0..19; one of them ends at voxel 10, which others pass
    pts = np.array([[2.05, 0.05, 0.05]] * 49 + [[1.05, 0.05, 0.05]])
    st = vm.insert_scan(pts, origin)
    c = counts_by_key(vm)
    assert c[(10, 0, 0)] == (2.0, 1.0)       # one hit, no pass although 49 rays crossed it
    assert c[(20, 0, 0)] == (2.0, 1.0)
    assert c[(5, 0, 0)] == (1.0, 2.0)        # one pass, not 50
    assert c[(0, 0, 0)] == (1.0, 2.0)        # the sensor's own voxel is passed
    assert st.n_hit_voxels == 2 and st.n_free_voxels == 19


def test_zero_length_ray_is_a_hit_without_pass():
    vm = VoxelMap()
    st = vm.insert_scan([[0.01, 0.02, 0.03]], [0.04, 0.05, 0.06])
    assert vm.n_voxels == 1 and st.n_free_voxels == 0
    assert counts_by_key(vm) == {(0, 0, 0): (2.0, 1.0)}


def test_max_range_clipping_carves_free_space_only():
    vm = VoxelMap(MapConfig(resolution_m=0.1, max_range_m=10.0))
    st = vm.insert_scan([[15.05, 0.05, 0.05]], [0.05, 0.05, 0.05])
    assert st.n_hits == 0 and st.n_clipped == 1 and st.n_hit_voxels == 0
    c = counts_by_key(vm)
    # clipped end at x = 10.05 lies in voxel 100, which is excluded (as OctoMap)
    assert set(c) == {(i, 0, 0) for i in range(100)}
    assert all(v == (1.0, 2.0) for v in c.values())
    # exactly at max range: a hit
    vm2 = VoxelMap(MapConfig(resolution_m=0.1, max_range_m=10.0))
    assert vm2.insert_scan([[10.0, 0.0, 0.0]], [0.0, 0.0, 0.0]).n_hits == 1


def test_values_one_observation_per_voxel_per_call():
    cfg = MapConfig()
    vm = VoxelMap(cfg)
    origin = [0.05, 0.05, 1.05]
    pts = np.array([[3.01, 0.01, 0.01], [3.05, 0.05, 0.05], [3.09, 0.02, 0.08],  # one voxel
                    [4.05, 0.05, 0.05],                                           # another
                    [5.05, 0.05, 0.05],                                           # NaN only
                    [30.0, 0.0, 0.0]])                                            # beyond range
    vals = np.array([0.2, 0.4, 0.9, 0.7, np.nan, 0.1])
    st = vm.insert_scan(pts, origin, values=vals)
    assert st.n_value_points == 4 and st.n_value_voxels == 2
    q = vm.query(pts)
    p0 = prior(cfg)
    exp = update(*p0, 0.5)  # mean of 0.2, 0.4, 0.9
    np.testing.assert_allclose([q["gamma"][0], q["kappa"][0], q["a"][0], q["b"][0]], exp)
    np.testing.assert_allclose(q["count"], [1, 1, 1, 1, 0, 0])
    assert vm.n_observed_voxels == 2
    # a second call is a second observation; sequential = batch posterior of the per-call means
    vm.insert_values(pts[:3], [0.6, 0.6, np.nan])
    q = vm.query(pts[:1])
    np.testing.assert_allclose([q["gamma"][0], q["kappa"][0], q["a"][0], q["b"][0]],
                               posterior(np.array([0.5, 0.6]), prior=p0))


def test_insert_values_creates_voxels_without_occupancy_change():
    vm = VoxelMap()
    st = vm.insert_values([[1.0, 1.0, 0.0]], [0.8])
    assert st.n_value_voxels == 1 and st.n_new_voxels == 1 and vm.n_voxels == 1
    alpha, beta = vm.counts()
    assert (alpha[0], beta[0]) == (1.0, 1.0)
    assert vm.insert_values([[1.0, 1.0, 0.0]], [np.nan]).n_value_voxels == 0


@pytest.mark.parametrize("tol", [0.0, 0.02])
def test_value_face_tolerance_labels_the_ground_layer_below_a_boundary(tol):
    # flat ground exactly at z = 0: returns just above the face land in the free layer iz = 0,
    # returns just below in the occupied ground layer iz = -1 (what the pillar reads)
    cfg = MapConfig(value_face_tolerance_m=tol)
    vm = VoxelMap(cfg)
    xs = np.arange(1.05, 3.0, 0.1)
    ground = np.column_stack([xs, np.full_like(xs, 0.05), np.full_like(xs, -1e-6)])
    vm.insert_scan(ground, [0.05, 0.05, 0.45])
    above = ground + [0.0, 0.0, 2e-6]  # the same surface, returned a hair above the face
    mid = np.array([[2.05, 1.05, 0.05]])  # mid-voxel, in free air with no voxel below
    n_before = vm.n_voxels
    vm.insert_values(np.vstack([above, mid]), np.full(xs.size + 1, 0.9))
    assert vm.n_voxels == n_before + 1  # only the mid point's own voxel is new: the rule creates none
    g = vm.to_grid(center_xy=[2.0, 0.5], size_m=4.0)
    iy, ix = g.world_to_cell(ground[:, :2])
    count = g["count"][iy, ix]
    if tol == 0.0:
        assert np.all(count == 0)  # every value sits in the free layer above the ground
    else:
        np.testing.assert_allclose(count, 1.0)  # one observation per ground voxel
        assert np.all(g["mean"][iy, ix] > 0.5)
    q = vm.query(mid + [0.0, 0.0, -0.1])
    assert q["known"][0] == 0.0  # the mid-voxel point labelled nothing below it
    with pytest.raises(ValueError, match="value_face_tolerance_m"):
        MapConfig(value_face_tolerance_m=0.05)  # half the voxel: near both faces at once


def test_insert_scan_from_sensor_pose():
    vm = VoxelMap()
    T = np.eye(4)
    c, s = np.cos(0.3), np.sin(0.3)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [1.0, 2.0, 0.5]
    pts_s = np.array([[3.0, 0.0, -0.5], [2.0, 1.0, 0.0]])
    vm.insert_scan_from_sensor(pts_s, T)
    ref = VoxelMap()
    ref.insert_scan(pts_s @ T[:3, :3].T + T[:3, 3], T[:3, 3])
    assert counts_by_key(vm) == counts_by_key(ref)


BAD_SCANS = [
    ({"points_map": [[0, 0, np.nan]]}, "points_map"),
    ({"points_map": [[0, 0, np.inf]]}, "points_map"),
    ({"points_map": np.zeros((3, 2))}, "points_map"),
    ({"points_map": np.zeros((3,))}, "points_map"),
    ({"points_map": np.array([["a", "b", "c"]])}, "points_map"),
    ({"points_map": np.ones((2, 3), dtype=bool)}, "points_map"),
    ({"points_map": [[1e9, 0, 0]]}, "points_map"),
    ({"points_map": [[0, 0, 0], [1, 2]]}, "points_map"),             # ragged
    ({"points_map": np.zeros((1, 2, 3))}, "points_map"),
    ({"points_map": np.ones((2, 3), dtype=complex)}, "points_map"),
    ({"points_map": np.zeros((0, 3)), "values": np.zeros(0)}, "empty"),
    ({"points_map": [], "values": None}, "empty"),
    ({"origin_map": [0, 0]}, "origin_map"),
    ({"origin_map": [0, np.nan, 0]}, "origin_map"),
    ({"values": [0.5, 1.5]}, "values"),
    ({"values": [0.5, -0.1]}, "values"),
    ({"values": [0.5, np.inf]}, "values"),
    ({"values": [0.5]}, "values"),
    ({"values": [True, False]}, "values"),
    ({"values": [[0.5, 0.5]]}, "values"),
    ({"values": ["a", "b"]}, "values"),
]


@pytest.mark.parametrize("bad,name", BAD_SCANS)
def test_bad_inputs_raise_and_change_nothing(bad, name):
    vm = VoxelMap()
    vm.insert_scan([[2.0, 0.0, 0.0]], [0.0, 0.0, 0.5], values=[0.5])
    before = (counts_by_key(vm), vm.nig_params())
    args = {"points_map": [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0]], "origin_map": [0.0, 0.0, 0.5], "values": None}
    args.update(bad)
    with pytest.raises(InputError, match=name):
        vm.insert_scan(**args)
    if "origin_map" not in bad:  # points are checked before values, so bad points name points_map
        with pytest.raises(InputError, match=name):
            vm.insert_values(args["points_map"], [0.5, 0.5] if args["values"] is None else args["values"])
    if "points_map" in bad:  # the same points in the sensor frame, identity pose
        with pytest.raises(InputError, match="empty" if name == "empty" else "points_sensor"):
            vm.insert_scan_from_sensor(args["points_map"], np.eye(4), args["values"])
    after = (counts_by_key(vm), vm.nig_params())
    assert before[0] == after[0]
    for x, y in zip(before[1], after[1]):
        np.testing.assert_array_equal(x, y)
    assert isinstance(InputError("x"), ValueError)


def _bad_pose(kind):
    T = np.eye(4)
    T[:3, 3] = [0.5, 0.2, 0.4]
    if kind == "scale":
        T[0, 0] = 2.0
    elif kind == "shear":
        T[0, 1] = 0.3
    elif kind == "reflection":
        T[2, 2] = -1.0
    elif kind == "bottom row":
        T[3, 0] = 1.0
    elif kind == "nan":
        T[1, 3] = np.nan
    elif kind == "shape":
        T = T[:3]
    return T


@pytest.mark.parametrize("kind, match", [("scale", "orthonormal"), ("shear", "orthonormal"),
                                         ("reflection", "reflection"), ("bottom row", "bottom row"),
                                         ("nan", "non-finite"), ("shape", "shape")])
def test_non_rigid_pose_rejected_and_map_unchanged(kind, match):
    vm = VoxelMap()
    vm.insert_scan([[2.0, 0.0, 0.0]], [0.0, 0.0, 0.5], values=[0.5])
    before = (counts_by_key(vm), vm.nig_params())
    with pytest.raises(InputError, match=f"T_map_sensor: .*{match}"):
        vm.insert_scan_from_sensor([[1.0, 0.0, 0.0], [0.0, 2.0, 0.1]], _bad_pose(kind), values=[0.3, 0.7])
    assert counts_by_key(vm) == before[0]
    for x, y in zip(before[1], vm.nig_params()):
        np.testing.assert_array_equal(x, y)


def test_empty_cloud_is_rejected():
    vm = VoxelMap()
    with pytest.raises(InputError, match="points_map: empty point cloud"):
        vm.insert_scan(np.zeros((0, 3)), [0, 0, 0])
    with pytest.raises(InputError, match="points_map: empty point cloud"):
        vm.insert_values(np.zeros((0, 3)), np.zeros(0))
    with pytest.raises(InputError, match="points_sensor: empty point cloud"):
        vm.insert_scan_from_sensor([], np.eye(4))
    assert vm.n_voxels == 0 and vm.n_observed_voxels == 0
    assert vm.query(np.zeros((0, 3)))["known"].shape == (0,)  # queries may be empty


def test_growth_keeps_every_voxel():
    vm = VoxelMap(MapConfig(resolution_m=0.1, initial_capacity=16))
    rng = np.random.default_rng(5)
    pts = rng.uniform(-3, 3, size=(400, 3))
    vm.insert_scan(pts, [0, 0, 0])
    ref = VoxelMap(MapConfig(resolution_m=0.1))
    ref.insert_scan(pts, [0, 0, 0])
    assert counts_by_key(vm) == counts_by_key(ref)
    q = vm.query(pts)
    assert (q["known"] == 1).all() and (q["p_occ"] > 0.5).all()


def test_occupied_centers_and_memory_sparsity():
    vm = VoxelMap()
    vm.insert_scan([[100.05, 100.05, 0.05]], [100.05, 100.05, 0.55])
    occ = vm.occupied_centers()
    np.testing.assert_allclose(occ, [[100.05, 100.05, 0.05]])
    assert vm.n_voxels == 6  # 5 passed + 1 hit, regardless of how far from the origin


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_coord = st.one_of(st.floats(-3.0, 3.0, allow_nan=False), st.integers(-12, 12).map(lambda k: k * 0.25))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(_coord, _coord, _coord), min_size=1, max_size=8), st.tuples(_coord, _coord, _coord))
def test_property_counts_once_per_scan(points, origin):
    """Any small scan (incl. points on voxel faces): at most +1 per voxel, hits win, both paths agree,
    and every hit voxel is the voxel of an in-range point."""
    cfg = MapConfig(resolution_m=0.25, max_range_m=3.0)
    pts = np.array(points, dtype=float)
    dense, hashed = VoxelMap(cfg), VoxelMap(cfg.replace(scratch_max_cells=0))
    st_d = dense.insert_scan(pts, origin)
    hashed.insert_scan(pts, origin)
    cd = counts_by_key(dense)
    assert cd == counts_by_key(hashed)
    for a, b in cd.values():
        assert (a - 1.0) + (b - 1.0) == 1.0  # exactly one update per touched voxel
    d = np.linalg.norm(pts - np.array(origin), axis=1)
    hit_keys = {tuple(int(v) for v in np.floor(p / 0.25)) for p in pts[d <= 3.0]}
    assert {k for k, (a, _) in cd.items() if a == 2.0} == hit_keys
    assert st_d.n_hit_voxels == len(hit_keys)


def test_hash_path_batches_rays_without_changing_the_result(monkeypatch):
    import zestnav.mapping.voxel_map as vm_mod

    monkeypatch.setattr(vm_mod, "_RAY_BATCH_STEPS", 37)  # many small batches, one scan id
    rng = np.random.default_rng(9)
    pts = rng.uniform(-4, 4, size=(200, 3))
    a = VoxelMap(MapConfig(resolution_m=0.2))
    b = VoxelMap(MapConfig(resolution_m=0.2, scratch_max_cells=0))
    for vm in (a, b):
        vm.insert_scan(pts, [0.1, 0.2, 0.3])
        vm.insert_scan(pts * 0.8, [0.5, -0.4, 0.1])
    assert counts_by_key(a) == counts_by_key(b)


def test_memory_grows_with_observed_volume_not_extent():
    rng = np.random.default_rng(4)
    pts = rng.uniform(-2, 2, size=(300, 3))
    near, far = VoxelMap(), VoxelMap()
    near.insert_scan(pts, [0.05, 0.05, 0.05])
    far.insert_scan(pts + 5000.0, [5000.05, 5000.05, 5000.05])
    assert near.n_voxels == far.n_voxels and near.nbytes == far.nbytes
    np.testing.assert_array_equal(np.sort(near.voxel_keys(), axis=0) + 50000, np.sort(far.voxel_keys(), axis=0))


def _one_voxel_map(**cfg):
    return VoxelMap(MapConfig(**cfg)), np.array([[1.05, 1.05, 0.05]])


def test_near_views_replace_far_ones_and_then_far_views_are_skipped():
    vm, p = _one_voxel_map(value_near_range_m=2.0)
    p0 = prior(vm.config)
    # far views only: fused as usual (their conflict keeps the CVaR low)
    vm.insert_values(p, [0.05], ranges_m=[6.0])
    vm.insert_values(p, [0.7], ranges_m=[4.0])
    q = vm.query(p)
    assert q["count"][0] == pytest.approx(2.0) and q["view_range_m"][0] == pytest.approx(4.0)
    np.testing.assert_allclose([q["gamma"][0], q["kappa"][0], q["a"][0], q["b"][0]],
                               posterior(np.array([0.05, 0.7]), prior=p0))
    # the first near view restarts the posterior from the prior
    assert vm.insert_values(p, [0.8], ranges_m=[1.5]).n_value_voxels == 1
    q = vm.query(p)
    np.testing.assert_allclose([q["gamma"][0], q["kappa"][0], q["a"][0], q["b"][0]],
                               posterior(np.array([0.8]), prior=p0))
    assert q["view_range_m"][0] == pytest.approx(1.5)
    # now far views are skipped and change nothing ...
    st = vm.insert_values(p, [0.0], ranges_m=[3.0])
    assert st.n_value_voxels == 0 and st.n_value_points == 1
    q2 = vm.query(p)
    for k in ("gamma", "kappa", "a", "b", "view_range_m"):
        assert q2[k][0] == q[k][0]
    # ... and further near views are fused (no second restart), even from farther than the first
    vm.insert_values(p, [0.6], ranges_m=[1.9])
    q = vm.query(p)
    np.testing.assert_allclose([q["gamma"][0], q["kappa"][0], q["a"][0], q["b"][0]],
                               posterior(np.array([0.8, 0.6]), prior=p0))
    assert q["view_range_m"][0] == pytest.approx(1.5)


def test_grid_view_range_layer_is_the_closest_view_of_the_voxel_that_sets_the_cvar():
    vm = VoxelMap(MapConfig())
    ground = np.array([[1.05, 1.05, -0.05], [2.05, 1.05, -0.05], [1.05, 2.05, -0.05]])
    vm.insert_scan(ground, [1.5, 1.5, 0.45])
    vm.insert_values(ground, [0.05, 0.7, 0.6], ranges_m=[5.0, 1.5, 2.0])
    vm.insert_values(ground[:1], [0.1], ranges_m=[3.0])  # a closer view of the first voxel
    vm.insert_values(ground[2:], [0.5])  # no range: the closest stays 2.0
    plain = vm.to_grid(center_xy=[1.5, 1.5], size_m=3.0)
    assert "view_range_m" not in plain
    g = vm.to_grid(center_xy=[1.5, 1.5], size_m=3.0, view_range=True)
    iy, ix = g.world_to_cell(ground[:, :2])
    np.testing.assert_allclose(g["count"][iy, ix], [2.0, 1.0, 2.0])
    np.testing.assert_allclose(g["view_range_m"][iy, ix], [3.0, 1.5, 2.0])
    rest = np.ones(g.shape, dtype=bool)
    rest[iy, ix] = False
    assert np.all(np.isinf(g["view_range_m"][rest]))  # no labelled voxel there
    for k in plain.layers:  # the other layers are unchanged
        np.testing.assert_array_equal(g[k], plain[k])


def test_view_ranges_off_or_absent_fuse_every_value():
    # without ranges the rule cannot act; without the rule ranges are only recorded
    vm, p = _one_voxel_map(value_near_range_m=2.0)
    vm.insert_values(p, [0.8], ranges_m=[1.0])
    vm.insert_values(p, [0.0])
    assert vm.query(p)["count"][0] == pytest.approx(2.0)
    plain, _ = _one_voxel_map()
    for v, r in ((0.8, 1.0), (0.0, 6.0), (0.5, 0.1)):
        assert plain.insert_values(p, [v], ranges_m=[r]).n_value_voxels == 1
    q = plain.query(p)
    assert q["count"][0] == pytest.approx(3.0) and q["view_range_m"][0] == pytest.approx(0.1)
    # a voxel's view range is its closest point in the answer
    vm2, _ = _one_voxel_map()
    vm2.insert_values(np.vstack([p, p + 0.01]), [0.8, 0.6], ranges_m=[3.0, 2.0])
    assert vm2.query(p)["view_range_m"][0] == pytest.approx(2.0)
    assert plain.query([[9.0, 9.0, 9.0]])["view_range_m"][0] == np.inf


@pytest.mark.parametrize("ranges", [[np.nan], [-1.0], [1.0, 2.0], [True], [np.inf]])
def test_bad_view_ranges_are_rejected_and_change_nothing(ranges):
    vm, p = _one_voxel_map(value_near_range_m=2.0)
    with pytest.raises(InputError, match="ranges_m"):
        vm.insert_values(p, [0.8], ranges_m=ranges)
    assert vm.n_voxels == 0


@pytest.mark.parametrize("near", [0.0, -1.0])
def test_near_range_must_be_positive(near):
    with pytest.raises(ValueError):
        MapConfig(value_near_range_m=near)
