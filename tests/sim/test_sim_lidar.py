"""LiDAR: a wall at a known range, ground returns, max range, noise; odometry drift."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.sim.config import LidarConfig, OdometryConfig
from zestnav.sim.lidar import Lidar, Odometry, lidar_directions, planar_to_transform, pose_from_xyz_rpy
from zestnav.sim.world import World


def wall_world(wall_x=6.0):
    cm = np.full((200, 300), 1, dtype=np.int32)  # 15 m x 10 m
    cm[:, int(wall_x / 0.05):int(wall_x / 0.05) + 4] = 10
    return World(class_map=cm, resolution_m=0.05, origin_xy=(0.0, 0.0), start=(1.0, 5.0, 0.0), goal=(3.0, 5.0, 0.5))


def test_pattern():
    cfg = LidarConfig(points_per_ring=90)
    d = lidar_directions(cfg)
    assert d.shape == (16 * 90, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    elev = np.rad2deg(np.arcsin(d[:, 2]))
    assert elev.min() == pytest.approx(-15.0) and elev.max() == pytest.approx(15.0)
    with pytest.raises(InputError, match="fov_lower_deg"):
        lidar_directions(LidarConfig(fov_lower_deg=10, fov_upper_deg=-10))


def test_wall_at_known_range():
    w = wall_world(6.0)
    lidar = Lidar(LidarConfig(points_per_ring=360, range_noise_std_m=0.0))
    T = pose_from_xyz_rpy((1.0, 5.0, 0.5), (0.0, 0.0, 0.0))
    full = lidar.scan_full(w, T)
    az0 = np.abs(np.arctan2(full.directions_map[:, 1], full.directions_map[:, 0])) < 1e-9
    elev = np.arcsin(full.directions_map[:, 2])
    # rays straight ahead that rise above -atan(0.5/5) reach the wall face at x = 6 (range 5 / cos(elev))
    wall_rays = az0 & (elev > -np.arctan(0.5 / 5.0) + 0.01)
    assert wall_rays.sum() >= 8
    assert np.allclose(full.ranges_m[wall_rays], 5.0 / np.cos(elev[wall_rays]), atol=1e-6)
    assert (full.class_ids[wall_rays] == 10).all()
    pts = full.points_map[np.abs(full.points_map[:, 1] - 5.0) < 1e-6]
    on_wall = pts[pts[:, 2] > 0.01]
    assert np.allclose(on_wall[:, 0], 6.0, atol=1e-6)


def test_ground_returns_and_max_range():
    cm = np.full((200, 200), 1, dtype=np.int32)
    w = World(class_map=cm, resolution_m=0.1, origin_xy=(-10.0, -10.0), start=(0.0, 0.0, 0.0), goal=(3.0, 0.0, 0.5))
    lidar = Lidar(LidarConfig(points_per_ring=100, range_noise_std_m=0.0, max_range_m=8.0))
    T = pose_from_xyz_rpy((0.0, 0.0, 0.5), (0.0, 0.0, 0.0))
    full = lidar.scan_full(w, T)
    pts = full.points_map
    assert np.allclose(pts[:, 2], 0.0, atol=1e-5)  # only ground returns on a flat world
    elev = np.arcsin(full.directions_map[:, 2])
    expect = np.where(elev < 0, 0.5 / np.sin(-np.minimum(elev, -1e-9)), np.inf)
    expect_valid = expect <= 8.0
    assert np.array_equal(full.valid, expect_valid)
    assert np.allclose(full.ranges_m[full.valid], expect[full.valid], atol=1e-5)
    assert pts.shape[0] == int(expect_valid.sum()) and np.isinf(full.ranges_m[elev > 0]).all()


def test_range_noise_is_seeded():
    w = wall_world(6.0)
    lidar = Lidar(LidarConfig(points_per_ring=360, range_noise_std_m=0.05))
    T = pose_from_xyz_rpy((1.0, 5.0, 0.5), (0.0, 0.0, 0.0))
    a = lidar.scan(w, T, np.random.default_rng(1))
    b = lidar.scan(w, T, np.random.default_rng(1))
    exact = lidar.scan_full(w, T)
    assert np.array_equal(a, b)
    noisy = lidar.scan_full(w, T, np.random.default_rng(2))
    both = exact.valid & noisy.valid
    err = noisy.ranges_m[both] - exact.ranges_m[both]
    assert 0.04 < err.std() < 0.06 and abs(err.mean()) < 0.01


def test_lidar_rejects_bad_pose():
    with pytest.raises(InputError, match="T_map_lidar"):
        Lidar().scan(wall_world(), np.eye(3))
    with pytest.raises(InputError, match="world: expected a zestnav.sim.World"):
        Lidar().scan(None, np.eye(4))
    with pytest.raises(InputError, match="min_range_m"):
        Lidar(LidarConfig(min_range_m=25.0, max_range_m=20.0))
    with pytest.raises(InputError, match="fov_lower_deg"):
        Lidar(LidarConfig(fov_lower_deg=10.0, fov_upper_deg=-10.0))


def test_odometry_drift():
    truth = [np.array([0.1 * k, 0.02 * k, 0.01 * k]) for k in range(100)]
    perfect = Odometry()
    perfect.reset(truth[0])
    for s in truth[1:]:
        est = perfect.update(s)
    assert np.allclose(est, truth[-1])
    cfg = OdometryConfig(translation_noise=0.05, rotation_noise_rad_per_m=0.02)
    runs = []
    for seed in (0, 0, 1):
        o = Odometry(cfg, np.random.default_rng(seed))
        o.reset(truth[0])
        for s in truth[1:]:
            est = o.update(s)
        runs.append(est)
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])
    assert 1e-3 < np.hypot(*(runs[0][:2] - truth[-1][:2])) < 2.0
    with pytest.raises(InputError, match="reset"):
        Odometry().update(truth[0])


def test_planar_to_transform():
    T = planar_to_transform((1.0, 2.0, np.pi / 2))
    assert np.allclose(T @ [1, 0, 0, 1], [1.0, 3.0, 0.0, 1.0])
