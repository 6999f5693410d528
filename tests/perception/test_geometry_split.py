"""Regions cut by the height each pixel sees (zestnav.perception.geometry_split)."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.perception import PinholeCamera
from zestnav.perception.geometry_split import pixel_heights_m, split_regions_by_height


def _down_looking(height_m):
    """Optical frame 'height_m' above the map origin looking straight down (optical z = -map z)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # x right = map x, y down = -map y, z forward = -map z
    T[2, 3] = height_m
    return T


def test_pixel_heights_of_a_down_looking_camera_are_the_camera_height_minus_the_depth():
    cam = PinholeCamera(width=8, height=6, fx=5.0, fy=5.0, cx=3.5, cy=2.5)
    depth = np.full((6, 8), 2.0)
    depth[1, 2] = 1.25  # something 0.75 m tall under that pixel
    depth[0, 0] = np.nan
    depth[0, 1] = np.inf
    depth[0, 2] = 0.0
    z = pixel_heights_m(depth, _down_looking(2.0), cam)
    assert z.shape == (6, 8)
    assert np.isnan(z[0, :3]).all()
    assert z[1, 2] == pytest.approx(0.75)
    rest = np.isfinite(z)
    rest[1, 2] = False
    np.testing.assert_allclose(z[rest], 0.0, atol=1e-12)


def test_pixel_heights_of_a_tilted_camera_match_the_back_projected_points():
    cam = PinholeCamera(width=10, height=8, fx=6.0, fy=6.0, cx=4.5, cy=3.5)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 5.0, (8, 10))
    before = depth.copy()
    c, s = np.cos(0.4), np.sin(0.4)
    # optical axes in the map frame: a camera 0.45 m up, pitched 0.4 rad down, looking along map +x
    R = np.array([[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [1.0, 2.0, 0.45]
    z = pixel_heights_m(depth, T, cam)
    pts, rows, cols = cam.depth_to_points(depth, 1, return_pixels=True)
    np.testing.assert_allclose(z[rows, cols], (pts @ R.T + T[:3, 3])[:, 2])
    np.testing.assert_array_equal(depth, before)  # input untouched


def test_pixel_heights_reject_a_depth_image_of_the_wrong_shape():
    cam = PinholeCamera(width=8, height=6, fx=5.0, fy=5.0, cx=3.5, cy=2.5)
    with pytest.raises(InputError, match="depth: expected shape"):
        pixel_heights_m(np.ones((6, 7)), _down_looking(1.0), cam)
    with pytest.raises(InputError, match="depth: expected a numeric image"):
        pixel_heights_m(np.full((6, 8), "x"), _down_looking(1.0), cam)
    with pytest.raises(InputError, match="T_map_optical"):
        pixel_heights_m(np.ones((6, 8)), np.ones((4, 4)), cam)


def test_one_region_over_ground_and_a_rock_becomes_two():
    labels = np.ones((20, 30), dtype=np.int32)
    labels[:, 20:] = 2  # a second colour region to the right
    heights = np.zeros((20, 30))
    heights[5:15, 5:15] = 0.4  # a rock inside region 1
    before = labels.copy(), heights.copy()
    out = split_regions_by_height(labels, heights, [0.12], min_pixels=8)
    assert out.dtype == np.int32 and out.shape == labels.shape
    assert out.max() == 3 and set(np.unique(out)) == {1, 2, 3}
    rock = out[5:15, 5:15]
    assert np.unique(rock).size == 1
    ground1 = np.ones((20, 30), dtype=bool)
    ground1[:, 20:] = False
    ground1[5:15, 5:15] = False
    assert np.unique(out[ground1]).size == 1 and out[ground1][0] != rock[0, 0]
    assert np.unique(out[:, 20:]).size == 1  # region 2 is flat: untouched
    assert out[0, 0] == 1  # raster order of the first pixel
    np.testing.assert_array_equal(labels, before[0])
    np.testing.assert_array_equal(heights, before[1])


def test_pixels_without_height_form_their_own_piece_and_small_pieces_are_absorbed():
    labels = np.ones((20, 20), dtype=np.int32)
    heights = np.zeros((20, 20))
    heights[:4, :] = np.nan  # sky
    heights[10:12, 10:12] = 1.0  # 4 pixels: below min_pixels
    out = split_regions_by_height(labels, heights, [0.12], min_pixels=8)
    assert out.max() == 2
    assert np.unique(out[:4]).size == 1 and out[0, 0] != out[10, 10]
    assert out[10, 10] == out[15, 15]  # the tiny raised piece joined the ground around it


def test_the_region_count_is_capped():
    labels = (np.arange(40)[None, :] // 4 + 1).repeat(10, axis=0).astype(np.int32)  # 10 vertical stripes
    heights = np.zeros((10, 40))
    heights[5:, :] = 0.5  # every stripe has a raised lower half: 20 pieces
    assert split_regions_by_height(labels, heights, [0.12], min_pixels=1, max_regions=100).max() == 20
    capped = split_regions_by_height(labels, heights, [0.12], min_pixels=1, max_regions=12)
    assert capped.max() == 12


@pytest.mark.parametrize("kwargs, match", [
    (dict(heights_m=np.zeros((4, 5))), "heights_m: expected shape"),
    (dict(edges_m=[]), "edges_m"),
    (dict(edges_m=[0.3, 0.1]), "edges_m"),
    (dict(edges_m=[np.nan]), "edges_m"),
    (dict(labels=np.ones((4, 4))), "labels: expected integer"),
    (dict(labels=-np.ones((4, 4), dtype=int)), "labels: region ids"),
    (dict(min_pixels=0), "min_pixels"),
    (dict(max_regions=0), "max_regions"),
    (dict(image=np.zeros((3, 3, 3), dtype=np.uint8)), "image: expected shape"),
])
def test_split_rejects_bad_input(kwargs, match):
    args = dict(labels=np.ones((4, 4), dtype=np.int32), heights_m=np.zeros((4, 4)), edges_m=[0.12])
    args.update(kwargs)
    labels, heights, edges = args.pop("labels"), args.pop("heights_m"), args.pop("edges_m")
    with pytest.raises(InputError, match=match):
        split_regions_by_height(labels, heights, edges, **args)


def test_no_region_pixels_stay_zero_and_ids_stay_contiguous():
    labels = np.ones((12, 12), dtype=np.int32)
    labels[:, 6:] = 2
    labels[:3, :] = 0  # no region
    heights = np.zeros((12, 12))
    heights[6:, :6] = 0.5
    rgb = np.zeros((12, 12, 3), dtype=np.float64)  # a float image in [0, 1] is accepted for the colours
    out = split_regions_by_height(labels, heights, [0.12], min_pixels=4, image=rgb)
    assert (out[:3] == 0).all() and (out[3:] > 0).all()
    assert set(np.unique(out[3:])) == {1, 2, 3}
    assert out[3, 0] == 1 and out[3, 6] == 2 and out[6, 0] == 3  # raster order of the first pixel
