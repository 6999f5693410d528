"""Pinhole camera, frames and label look-up (zestnav.perception.camera)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zestnav.errors import InputError
from zestnav.perception.camera import (
    T_BASE_OPTICAL_ROT,
    PinholeCamera,
    optical_from_camera_link,
    point_values_from_labels,
    transform_points,
)


def _cam():
    return PinholeCamera.from_fov(64, 48, math.radians(90.0))


def test_from_fov_intrinsics():
    cam = _cam()
    assert cam.fx == pytest.approx(32.0) and cam.fy == pytest.approx(32.0)
    assert (cam.cx, cam.cy) == (31.5, 23.5)
    assert cam.hfov_rad == pytest.approx(math.radians(90.0))
    assert cam.vfov_rad == pytest.approx(2 * math.atan(24 / 32))
    np.testing.assert_allclose(cam.K, [[32, 0, 31.5], [0, 32, 23.5], [0, 0, 1]])


def test_known_point_lands_on_known_pixel():
    cam = PinholeCamera(width=100, height=80, fx=50.0, fy=40.0, cx=49.5, cy=39.5)
    pts = np.array([[0.0, 0.0, 2.0], [1.0, -0.5, 2.0], [0.0, 0.0, -1.0], [10.0, 0.0, 1.0]])
    uv, valid = cam.project(pts)
    np.testing.assert_allclose(uv[0], [49.5, 39.5])
    np.testing.assert_allclose(uv[1], [50 * 0.5 + 49.5, 40 * -0.25 + 39.5])
    assert np.isnan(uv[2]).all()  # behind the camera
    assert valid.tolist() == [True, True, False, False]  # last one right of the image


def test_image_edges_are_half_open():
    cam = PinholeCamera(width=10, height=10, fx=10.0, fy=10.0, cx=4.5, cy=4.5)
    z = 1.0
    u_vals = np.array([-0.5, -0.5001, 9.4999, 9.5])
    pts = np.column_stack(((u_vals - cam.cx) / cam.fx * z, np.zeros(4), np.full(4, z)))
    _, valid = cam.project(pts)
    assert valid.tolist() == [True, False, True, False]
    rows, cols = cam.pixel_indices(np.array([[-0.5, 0.49], [9.4999, 9.0]]))
    assert cols.tolist() == [0, 9] and rows.tolist() == [0, 9]


def test_pixel_rays_unit_and_through_centres():
    cam = _cam()
    rays = cam.pixel_rays()
    assert rays.shape == (48, 64, 3)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=2), 1.0)
    uv, valid = cam.project(rays.reshape(-1, 3) * 3.0)
    assert valid.all()
    cols, rows = np.meshgrid(np.arange(64), np.arange(48))
    np.testing.assert_allclose(uv[:, 0], cols.ravel(), atol=1e-9)
    np.testing.assert_allclose(uv[:, 1], rows.ravel(), atol=1e-9)
    # optical frame: +x right (increasing column), +y down (increasing row)
    assert rays[0, -1, 0] > 0 and rays[-1, 0, 1] > 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), stride=st.integers(1, 4))
def test_depth_backproject_round_trip(seed, stride):
    cam = PinholeCamera(width=20, height=15, fx=18.0, fy=17.0, cx=9.7, cy=7.2)
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.5, 30.0, (15, 20))
    depth[rng.random((15, 20)) < 0.2] = np.nan
    depth[0, 0] = np.inf
    depth[1, 1] = -1.0
    pts, rows, cols = cam.depth_to_points(depth, stride=stride, return_pixels=True)
    sub = depth[::stride, ::stride]
    n_ok = int((np.isfinite(sub) & (sub > 0)).sum())
    assert pts.shape == (n_ok, 3)
    np.testing.assert_allclose(pts[:, 2], depth[rows, cols])
    uv, valid = cam.project(pts)
    assert valid.all()
    np.testing.assert_allclose(uv, np.column_stack((cols, rows)), atol=1e-9)
    np.testing.assert_allclose(cam.backproject(uv, pts[:, 2]), pts, atol=1e-12)
    np.testing.assert_array_equal(cam.depth_to_points(depth, stride=stride), pts)


def test_optical_from_camera_link_axes():
    T = optical_from_camera_link()
    np.testing.assert_array_equal(T[:3, :3], T_BASE_OPTICAL_ROT)
    # a point 2 m ahead of the camera link (link x) is on the optical axis (optical z)
    p_opt = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    p_link = transform_points(T, p_opt)
    np.testing.assert_allclose(p_link[0], [2.0, 0.0, 0.0])
    np.testing.assert_allclose(p_link[1], [1.0, -1.0, 0.0])  # optical x = right = -link y
    np.testing.assert_allclose(p_link[2], [1.0, 0.0, -1.0])  # optical y = down = -link z
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def _T_map_optical(x, y, z, yaw):
    """Camera link at (x, y, z) with heading yaw (level), composed with the optical rotation."""
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [x, y, z]
    return T @ optical_from_camera_link()


def test_point_values_from_labels_regions_nan_and_outside():
    cam = PinholeCamera(width=40, height=30, fx=20.0, fy=20.0, cx=19.5, cy=14.5)
    labels = np.zeros((30, 40), dtype=np.int32)
    labels[:, :20] = 1  # left half: region 1
    labels[:, 20:] = 2  # right half: region 2
    labels[:5, :] = 3  # top rows: region 3 (value NaN)
    labels[14:16, 19:21] = 0  # a hole at the centre: no region
    values = np.array([0.9, 0.2, np.nan])
    T = _T_map_optical(1.0, 2.0, 0.5, math.pi / 2)  # camera looks along map +y
    pts = np.array(
        [
            [1.0 + 1.0, 2.0 + 4.0, 0.5],  # 4 m ahead, 1 m to the right -> region 2
            [1.0 - 1.0, 2.0 + 4.0, 0.5],  # 1 m to the left -> region 1
            [1.0, 2.0 + 4.0, 0.5 + 2.5],  # high up (v = 2) -> top rows, region 3 -> NaN
            [1.0, 2.0 + 4.0, 0.5],  # optical axis -> hole -> NaN
            [1.0, 2.0 - 4.0, 0.5],  # behind the camera -> NaN
            [1.0 + 40.0, 2.0 + 1.0, 0.5],  # far outside the FOV -> NaN
        ]
    )
    out = point_values_from_labels(pts, T, cam, labels, values)
    assert out[0] == pytest.approx(0.2) and out[1] == pytest.approx(0.9)
    assert np.isnan(out[2:]).all()
    p_in = pts.copy()
    point_values_from_labels(pts, T, cam, labels, values)
    np.testing.assert_array_equal(pts, p_in)


def test_point_values_occlusion_with_depth():
    cam = PinholeCamera(width=10, height=10, fx=10.0, fy=10.0, cx=4.5, cy=4.5)
    labels = np.ones((10, 10), dtype=np.int32)
    T = np.eye(4)  # optical frame = map frame
    pts = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 5.0], [0.0, 0.0, 5.15], [2.0, 0.0, 8.0]])
    depth = np.full((10, 10), 5.0)
    depth[4:6, 7:10] = np.nan  # no measurement where the last point lands: not hidden
    got = point_values_from_labels(pts, T, cam, labels, [0.7], depth=depth, depth_tol_m=0.2)
    np.testing.assert_allclose(got, [0.7, 0.7, 0.7, 0.7])
    got = point_values_from_labels(pts, T, cam, labels, [0.7], depth=np.full((10, 10), 4.0), depth_tol_m=0.2)
    assert got[0] == pytest.approx(0.7) and np.isnan(got[1:]).all()
    assert np.isnan(point_values_from_labels(pts, T, cam, labels, [0.7], depth=depth * 0 + 5.0, depth_tol_m=0.1)[2])
    inf_depth = np.full((10, 10), np.inf)
    assert not np.isnan(point_values_from_labels(pts, T, cam, labels, [0.7], depth=inf_depth)).any()


def test_empty_points():
    cam = _cam()
    out = point_values_from_labels(np.zeros((0, 3)), np.eye(4), cam, np.zeros((48, 64), np.int32), [0.5])
    assert out.shape == (0,)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(T=np.diag([1.0, 1.0, -1.0, 1.0])), "T_map_optical"),
        (dict(T=np.eye(4) * 2.0), "T_map_optical"),
        (dict(points=np.array([[0.0, 0.0, np.nan]])), "points_map"),
        (dict(points=np.zeros((3, 2))), "points_map"),
        (dict(labels=np.zeros((10, 9), np.int32)), "labels"),
        (dict(labels=np.zeros((10, 10), np.float32)), "labels"),
        (dict(labels=np.full((10, 10), 3, np.int32)), r"labels: ids must lie in 0\.\.2"),
        (dict(labels=np.full((10, 10), -1, np.int32)), "labels"),
        (dict(values=np.array([0.5, np.inf])), "region_values"),
        (dict(values=np.array([0.5, 1.2])), r"region_values: values must lie in \[0, 1\]"),
        (dict(values=np.array([-0.1, np.nan])), r"region_values: values must lie in \[0, 1\]"),
        (dict(values=np.ones((2, 1))), "region_values"),
        (dict(depth=np.ones((3, 3))), "depth"),
        (dict(tol=-0.1), "depth_tol_m"),
    ],
)
def test_point_values_invalid_inputs(change, match):
    cam = PinholeCamera(width=10, height=10, fx=10.0, fy=10.0, cx=4.5, cy=4.5)
    args = dict(points=np.array([[0.0, 0.0, 1.0]]), T=np.eye(4), labels=np.ones((10, 10), np.int32),
                values=np.array([0.5, 0.6]), depth=None, tol=0.2)
    args.update(change)
    with pytest.raises(InputError, match=match):
        point_values_from_labels(args["points"], args["T"], cam, args["labels"], args["values"],
                                 depth=args["depth"], depth_tol_m=args["tol"])


def test_camera_invalid_construction_and_inputs():
    with pytest.raises(InputError, match="width"):
        PinholeCamera(0, 10, 1.0, 1.0, 0.0, 0.0)
    with pytest.raises(InputError, match="fx"):
        PinholeCamera(10, 10, -1.0, 1.0, 0.0, 0.0)
    with pytest.raises(InputError, match="cy"):
        PinholeCamera(10, 10, 1.0, 1.0, 0.0, float("nan"))
    with pytest.raises(InputError, match="hfov_rad"):
        PinholeCamera.from_fov(10, 10, math.pi)
    cam = _cam()
    with pytest.raises(InputError, match="points_optical"):
        cam.project(np.array([[0.0, np.inf, 1.0]]))
    with pytest.raises(InputError, match="depth"):
        cam.depth_to_points(np.ones((5, 5)))
    with pytest.raises(InputError, match="stride"):
        cam.depth_to_points(np.ones((48, 64)), stride=0)
    with pytest.raises(InputError, match="T_a_b"):
        transform_points(np.zeros((4, 4)), np.zeros((1, 3)))
    with pytest.raises(AttributeError):
        cam.fx = 3.0  # frozen


def test_region_boundary_mask_marks_pixels_near_another_region():
    from zestnav.perception.camera import region_boundary_mask

    labels = np.ones((6, 8), dtype=np.int32)
    labels[:, 4:] = 2
    m1 = region_boundary_mask(labels, 1)
    assert m1[:, 3:5].all() and not m1[:, :3].any() and not m1[:, 5:].any()
    m2 = region_boundary_mask(labels, 2)
    assert m2[:, 2:6].all() and not m2[:, :2].any() and not m2[:, 6:].any()
    assert not region_boundary_mask(labels, 0).any()
    assert not region_boundary_mask(np.ones((4, 4), np.int32), 3).any()  # one region: no boundary
    with pytest.raises(InputError):
        region_boundary_mask(labels.astype(float), 1)


def test_region_boundary_mask_keep_thin_keeps_the_core_of_regions_the_erosion_would_erase():
    from zestnav.perception.camera import region_boundary_mask

    labels = np.ones((24, 30), dtype=np.int32)
    labels[10:15, :] = 2   # a band 5 px tall across the image (a stream seen from afar)
    labels[:, 24:] = 3     # a strip 6 px wide at the right edge: depth 5 from region 1 and 2, deeper than r
    labels[3:5, 3:9] = 4   # a sliver 2 px tall inside region 1: depth 1 everywhere
    plain = region_boundary_mask(labels, 4)
    thin = region_boundary_mask(labels, 4, keep_thin=True)
    band = labels == 2
    assert plain[band].all()                                      # the erosion erases the band...
    kept = band & ~thin
    assert kept.any() and set(np.nonzero(kept)[0]) == {11, 12, 13}  # ...keep_thin loses only its rim rows
    for lab in (1, 3):                                            # deeper regions: masked exactly as before
        np.testing.assert_array_equal(thin[labels == lab], plain[labels == lab])
    assert thin[labels == 4].all()                                # nothing is kept of a region 2 px across
    assert not (thin & ~plain).any()                              # keep_thin never masks more
    assert not region_boundary_mask(np.ones((4, 4), np.int32), 3, keep_thin=True).any()


def test_point_values_keep_thin_regions_labels_a_thin_band():
    cam = PinholeCamera(width=40, height=30, fx=20.0, fy=20.0, cx=19.5, cy=14.5)
    labels = np.ones((30, 40), dtype=np.int32)
    labels[13:18, :] = 2  # rows 13-17: a band 5 px tall through the image centre (row 14.5)
    T = _T_map_optical(0.0, 0.0, 0.5, math.pi / 2)  # looks along +y; a point at z = 0.5 m projects to row 14.5
    pts = np.array([[0.0, 4.0, 0.5], [1.5, 4.0, 0.5]])
    vals = [0.9, 0.05]
    eroded = point_values_from_labels(pts, T, cam, labels, vals, boundary_px=4)
    assert np.isnan(eroded).all()
    kept = point_values_from_labels(pts, T, cam, labels, vals, boundary_px=4, keep_thin_regions=True)
    np.testing.assert_allclose(kept, [0.05, 0.05])


def test_point_values_boundary_px_drops_points_near_region_edges():
    cam = PinholeCamera(width=40, height=30, fx=20.0, fy=20.0, cx=19.5, cy=14.5)
    labels = np.ones((30, 40), dtype=np.int32)
    labels[:, 20:] = 2
    T = _T_map_optical(0.0, 0.0, 0.5, math.pi / 2)  # looks along +y
    # u = cx + fx * x / depth: at 4 m ahead, x = 0.05 m lands on column 19.75 -> 20 (1 px right of the edge),
    # x = 1.5 m on column 27 (7 px right)
    pts = np.array([[0.05, 4.0, 0.5], [1.5, 4.0, 0.5], [-1.5, 4.0, 0.5]])
    vals = [0.9, 0.2]
    keep_all = point_values_from_labels(pts, T, cam, labels, vals)
    np.testing.assert_allclose(keep_all, [0.2, 0.2, 0.9])
    eroded = point_values_from_labels(pts, T, cam, labels, vals, boundary_px=3)
    assert np.isnan(eroded[0]) and eroded[1] == pytest.approx(0.2) and eroded[2] == pytest.approx(0.9)
    with pytest.raises(InputError, match="boundary_px"):
        point_values_from_labels(pts, T, cam, labels, vals, boundary_px=-1)
