"""Renderer geometry: known class at a known pixel and depth; conventions shared with the camera model;
the accelerated ray caster against the reference one."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.perception.camera import PinholeCamera, optical_from_camera_link
from zestnav.sim.lidar import planar_to_transform, pose_from_xyz_rpy
from zestnav.sim.raycast import block_max, cast_ray, cast_ray_simple
from zestnav.sim.render import CameraRenderer
from zestnav.sim.world import World

WALL, PAVE, TALL = 10, 1, 4


def corridor(wall_x=4.0, first=None):
    cm = np.full((200, 200), PAVE, dtype=np.int32)  # 10 m x 10 m
    cm[:, int(wall_x / 0.05):int(wall_x / 0.05) + 4] = WALL
    if first is not None:
        cm[:, 0:int(wall_x / 0.05)][first] = TALL
    return World(class_map=cm, resolution_m=0.05, origin_xy=(0.0, 0.0), start=(1.0, 5.0, 0.0), goal=(3.0, 5.0, 0.5))


def T_optical(x, y, z, yaw=0.0, pitch=0.0):
    return pose_from_xyz_rpy((x, y, z), (0.0, pitch, yaw)) @ optical_from_camera_link()


CAM = PinholeCamera.from_fov(81, 61, np.radians(90))  # odd sizes: the centre pixel is on the axis


def test_wall_ahead_at_image_centre():
    w = corridor(wall_x=4.0)
    f = CameraRenderer(CAM).render(w, T_optical(1.0, 5.02, 1.0))
    assert f.rgb.shape == (61, 81, 3) and f.rgb.dtype == np.uint8
    assert f.depth.dtype == np.float32 and f.class_ids.dtype == np.int32
    assert f.class_ids[30, 40] == WALL
    assert f.depth[30, 40] == pytest.approx(3.0, abs=1e-5)
    # a pixel 10 columns right of centre sees the wall plane at the same optical depth
    assert f.depth[30, 50] == pytest.approx(3.0, abs=1e-5)
    # the ground below: row r sees the ground at depth 1.0 * fy / (r - cy)
    r = 55
    assert f.class_ids[r, 40] == PAVE
    assert f.depth[r, 40] == pytest.approx(1.0 * CAM.fy / (r - CAM.cy), rel=1e-5)
    # the top row looks 36 deg up: over the 2 m wall at 3 m -> sky
    assert f.class_ids[0, 40] == 0 and np.isinf(f.depth[0, 40])


def test_yaw_moves_the_wall_and_pitch_moves_the_horizon():
    w = corridor(wall_x=4.0)
    R = CameraRenderer(CAM)
    side = R.render(w, T_optical(1.0, 5.0, 1.0, yaw=np.pi / 2))  # looking +y: the wall (+x) is on the right
    wall_cols = np.nonzero((side.class_ids == WALL).any(axis=0))[0]
    assert wall_cols.size > 0 and wall_cols.min() > 40
    down = R.render(w, T_optical(1.0, 5.0, 1.0, pitch=np.pi / 4))
    assert down.depth[30, 40] == pytest.approx(np.sqrt(2.0), rel=1e-5)  # centre ray hits the ground 1 m ahead
    assert down.class_ids[30, 40] == PAVE


def test_depth_points_fall_on_their_class():
    """Back-projecting the depth with the camera model lands on cells of the rendered class."""
    w = corridor(wall_x=4.0, first=(slice(0, 200), slice(50, 60)))  # a band of tall grass at x in [2.5, 3)
    cam = PinholeCamera.from_fov(64, 48, np.radians(80))
    T = T_optical(1.0, 5.0, 0.45, pitch=0.3)
    f = CameraRenderer(cam).render(w, T)
    pts_opt, rows, cols = cam.depth_to_points(np.where(np.isfinite(f.depth), f.depth, np.nan), return_pixels=True)
    pts = pts_opt @ T[:3, :3].T + T[:3, 3]
    cls = f.class_ids[rows, cols]
    # nudge each point 1 cm further along its ray so side-face hits fall inside the hit cell
    ray_xy = pts[:, :2] - T[:2, 3]
    inside_xy = pts[:, :2] + 0.01 * ray_xy / np.linalg.norm(ray_xy, axis=1, keepdims=True).clip(1e-9)
    agree = (w.class_at(inside_xy) == cls).mean()
    assert agree > 0.98
    assert (cls == TALL).any() and (cls == PAVE).any()
    tall_z = pts[cls == TALL, 2]
    assert tall_z.max() <= 0.6 + 1e-4 and tall_z.min() >= -1e-4
    uv, ok = cam.project(pts_opt)
    assert ok.all() and np.allclose(uv[:, 0], cols, atol=1e-6) and np.allclose(uv[:, 1], rows, atol=1e-6)


def test_texture_deterministic_and_not_flat():
    w = corridor()
    R = CameraRenderer(CAM)
    T = T_optical(1.0, 5.0, 1.0, pitch=0.6)
    a, b = R.render(w, T), R.render(w, T)
    assert np.array_equal(a.rgb, b.rgb)
    pave = a.rgb[a.class_ids == PAVE].astype(float)
    assert pave.std(axis=0).min() > 1.0  # texture noise gives segmentation real work
    base = np.array(w.terrains[PAVE].color, float)
    assert np.all(np.abs(pave.mean(axis=0) - base) < 0.35 * base)


def test_camera_inside_tall_grass_sees_beyond_its_own_cell():
    cm = np.full((100, 100), TALL, dtype=np.int32)
    w = World(class_map=cm, resolution_m=0.05, origin_xy=(0.0, 0.0), start=(2.5, 2.5, 0.0), goal=(4.0, 4.0, 0.3))
    f = CameraRenderer(CAM).render(w, T_optical(2.51, 2.51, 0.4))
    assert f.class_ids[30, 40] == TALL
    assert 0.0 < f.depth[30, 40] <= 0.05


def test_bad_input():
    R = CameraRenderer(CAM)
    with pytest.raises(InputError, match="T_map_optical"):
        R.render(corridor(), np.eye(4)[:3])
    with pytest.raises(InputError, match="world: expected a zestnav.sim.World, got str"):
        R.render("corridor", np.eye(4))

    class Broken:
        width, height = 4, 3

        def pixel_rays(self):
            return np.zeros((2, 2, 3))

    with pytest.raises(InputError, match="pixel_rays"):
        CameraRenderer(Broken())


def test_accelerated_cast_matches_reference():
    rng = np.random.default_rng(0)
    heights = np.where(rng.random((77, 93)) < 0.08, rng.choice([0.3, 0.6, 2.0], size=(77, 93)), 0.0)
    heights[10:20, 30:35] = 0.6
    coarse = block_max(heights)
    hmax = heights.max()
    n_hit = 0
    for _ in range(3000):
        o = np.array([rng.uniform(-2, 6), rng.uniform(-2, 5), rng.uniform(0.05, 3.5)])
        d = rng.normal(size=3)
        d[2] = -abs(d[2]) if rng.random() < 0.7 else d[2]
        d /= np.linalg.norm(d)
        a = cast_ray_simple(o[0], o[1], o[2], d[0], d[1], d[2], heights, -0.3, 0.2, 0.05, 12.0, hmax)
        b = cast_ray(o[0], o[1], o[2], d[0], d[1], d[2], heights, coarse, -0.3, 0.2, 0.05, 12.0, hmax)
        if np.isfinite(a[0]):
            n_hit += 1
            assert b[0] == pytest.approx(a[0], abs=1e-9) and a[1:] == b[1:]
        else:
            assert not np.isfinite(b[0])
    assert n_hit > 500


def test_renders_a_generated_world():
    from zestnav.sim.generators import make_world

    w = make_world("grass_passage", 0)
    cam = PinholeCamera.from_fov(80, 60, np.radians(90))
    T = (planar_to_transform(w.start) @ pose_from_xyz_rpy((0.2, 0.0, 0.45), (0.0, 0.35, 0.0))
         @ optical_from_camera_link())
    f = CameraRenderer(cam).render(w, T)
    ids = set(np.unique(f.class_ids).tolist())
    assert 0 in ids and w.terrains.id_of("short_grass") in ids
    assert np.isfinite(f.depth[f.class_ids > 0]).all() and np.isinf(f.depth[f.class_ids == 0]).all()
