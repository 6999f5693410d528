"""Anchor points and drawn marks."""

from __future__ import annotations

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.perception import MarksConfig, SegmentationConfig, draw_marks, make_segmenter, region_anchor_points
from zestnav.perception.marks import region_boundaries, validate_labels


def _c_shape(h: int = 80, w: int = 80) -> np.ndarray:
    """Region 1 = a thick 'C' (concave; its centroid lies outside it), region 2 = the rest."""
    labels = np.full((h, w), 2, np.int32)
    labels[10:70, 10:30] = 1  # spine
    labels[10:25, 10:70] = 1  # top arm
    labels[55:70, 10:70] = 1  # bottom arm
    return labels


def test_anchor_inside_concave_region() -> None:
    labels = _c_shape()
    ys, xs = np.nonzero(labels == 1)
    cy, cx = int(round(ys.mean())), int(round(xs.mean()))
    assert labels[cy, cx] != 1  # the centroid is outside the C: a naive anchor fails
    pts = region_anchor_points(labels)
    assert pts.shape == (2, 2)
    for i, (r, c) in enumerate(pts):
        assert labels[r, c] == i + 1
    # deep inside: at least 5 px from any other label / the border
    r, c = pts[0]
    win = labels[max(r - 5, 0) : r + 6, max(c - 5, 0) : c + 6]
    assert (win == 1).all()


def test_anchor_u_shape_and_ring() -> None:
    labels = np.ones((60, 90), np.int32)
    labels[:45, 20:70] = 2  # U-shaped region 1 around a notch from the top
    pts = region_anchor_points(labels)
    assert labels[tuple(pts[0])] == 1 and labels[tuple(pts[1])] == 2
    ring = np.ones((50, 50), np.int32)
    ring[10:40, 10:40] = 2
    ring[20:30, 20:30] = 3
    pts = region_anchor_points(ring)
    for i, p in enumerate(pts):
        assert ring[tuple(p)] == i + 1


def test_anchor_many_random_regions() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, size=(70, 90, 3), dtype=np.uint8)
    labels = make_segmenter(SegmentationConfig(max_regions=30, max_working_pixels=None)).segment(img)
    pts = region_anchor_points(labels)
    assert pts.shape == (labels.max(), 2)
    np.testing.assert_array_equal(labels[pts[:, 0], pts[:, 1]], np.arange(1, labels.max() + 1))


def test_anchor_single_pixel_regions_and_zero() -> None:
    labels = np.array([[1, 2, 0], [3, 3, 3]], np.int64)
    pts = region_anchor_points(labels)
    np.testing.assert_array_equal(pts[:2], [[0, 0], [0, 1]])
    assert pts[2, 0] == 1


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((4, 4), np.int32),  # no region
        np.array([[1, 3], [3, 1]]),  # id 2 missing
        np.array([[1, -1]]),
        np.ones((4, 4), np.float32),
        np.ones((2, 2, 2), np.int32),
        np.ones((0, 3), np.int32),
    ],
)
def test_bad_labels(bad) -> None:
    with pytest.raises(InputError):
        region_anchor_points(bad)
    with pytest.raises(InputError):
        validate_labels(bad)


def test_draw_marks_changes_pixels_near_anchors_only_there() -> None:
    rng = np.random.default_rng(0)
    img = np.full((120, 160, 3), 128, np.uint8)
    img += rng.integers(0, 10, size=img.shape, dtype=np.uint8)
    labels = np.ones((120, 160), np.int32)
    labels[:, 80:] = 2
    labels[60:, :80] = 3
    before = img.copy()
    out = draw_marks(img, labels, config=MarksConfig(draw_outlines=False))
    np.testing.assert_array_equal(img, before)  # input not mutated
    assert out.shape == img.shape and out.dtype == np.uint8
    changed = (out != img).any(axis=2)
    pts = region_anchor_points(labels)
    for r, c in pts:
        assert changed[max(r - 4, 0) : r + 5, max(c - 4, 0) : c + 5].any()
    # away from every anchor nothing changed (no outlines requested)
    far = np.ones_like(changed)
    for r, c in pts:
        far[max(r - 25, 0) : r + 26, max(c - 25, 0) : c + 26] = False
    assert not changed[far].any()
    # light digits on a darkened box
    assert (out.min(axis=2) > 200).sum() > 10
    assert (out.max(axis=2) < 60).sum() > 30


def test_draw_marks_outlines_and_legibility_on_any_background() -> None:
    for bg in (0, 255):
        img = np.full((90, 120, 3), bg, np.uint8)
        labels = np.ones((90, 120), np.int32)
        labels[:, 60:] = 2
        out = draw_marks(img, labels, config=MarksConfig(box_alpha=1.0))
        # a dark box and white text appear whatever the background
        dark = (out.max(axis=2) < 20).sum()
        light = (out.min(axis=2) > 235).sum()
        assert dark > 30 and light > 10
        # the boundary column is outlined
        edge = region_boundaries(labels)
        assert edge[:, 59].all() and edge.sum() == 90
        assert (out[edge] != img[edge]).any(axis=1).mean() > 0.8


def test_draw_marks_inputs() -> None:
    rgb = np.random.default_rng(1).integers(0, 256, size=(33, 47, 3), dtype=np.uint8)
    labels = np.ones((33, 47), np.int32)
    labels[10:, 20:] = 2
    rgba = np.concatenate([rgb, np.zeros((33, 47, 1), np.uint8)], axis=2)
    np.testing.assert_array_equal(draw_marks(rgba, labels), draw_marks(rgb, labels))
    gray = draw_marks(rgb[:, :, 0], labels)
    assert gray.shape == (33, 47, 3)
    flt = draw_marks(rgb / 255.0, labels)
    np.testing.assert_array_equal(flt, draw_marks(rgb, labels))
    with pytest.raises(InputError, match="labels"):
        draw_marks(rgb, labels[:-1])
    with pytest.raises(InputError):
        draw_marks(rgb * 2.0, labels)
    with pytest.raises(InputError, match="anchors"):
        draw_marks(rgb, labels, anchors=np.zeros((3, 2), np.int64))


def test_font_scales_with_image() -> None:
    def ink(h: int, w: int) -> int:
        img = np.full((h, w, 3), 100, np.uint8)
        labels = np.ones((h, w), np.int32)
        out = draw_marks(img, labels, config=MarksConfig(draw_outlines=False, box_alpha=1.0))
        return int((out != 100).any(axis=2).sum())

    small, large = ink(300, 400), ink(1200, 1600)  # digit height 12 px vs 48 px
    assert large > 8 * small  # area of the mark grows ~ quadratically with the side


@pytest.mark.parametrize("shape", [(1, 1), (3, 5), (7, 2)])
def test_draw_marks_tiny_images(shape) -> None:
    img = np.full(shape + (3,), 90, np.uint8)
    labels = np.ones(shape, np.int32)
    if shape[1] > 1:
        labels[:, -1] = 2
    out = draw_marks(img, labels)
    assert out.shape == shape + (3,) and out.dtype == np.uint8
    assert (out != img).any()


def test_marks_config_validation() -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        MarksConfig(text_color=(300, 0, 0))
    with pytest.raises(ValidationError):
        MarksConfig(box_alpha=1.5)
    with pytest.raises(ValidationError):
        MarksConfig(font_height_fraction=0)
    with pytest.raises(ValidationError):
        SegmentationConfig(max_regions=0)
    with pytest.raises(ValidationError):
        SegmentationConfig(method="watershed")
    assert MarksConfig(text_color=[1, 2, 3]).text_color == (1, 2, 3)


def test_segmentation_config_round_trips_through_yaml(tmp_path) -> None:
    import yaml

    cfg = SegmentationConfig(max_regions=17, marks=MarksConfig(outline_color=(1, 2, 3)))
    text = yaml.safe_dump(cfg.model_dump(mode="json"))
    again = SegmentationConfig.model_validate(yaml.safe_load(text))
    assert again == cfg


def _strips() -> np.ndarray:
    """Two thin horizontal strips (12 px) above a large region: their anchors are 12 rows apart,
    closer than a box is tall, so boxes at the anchors would overlap."""
    labels = np.full((200, 300), 3, np.int32)
    labels[:12, :] = 1
    labels[12:24, :] = 2
    return labels


def _pairwise_overlap(boxes: np.ndarray) -> bool:
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            if a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]:
                return True
    return False


def test_mark_boxes_avoid_overlap() -> None:
    from zestnav.perception import mark_boxes

    labels = _strips()
    plain = mark_boxes(labels, config=MarksConfig(avoid_overlap=False))
    assert _pairwise_overlap(plain)
    boxes = mark_boxes(labels)
    assert boxes.shape == (3, 4)
    assert not _pairwise_overlap(boxes)
    for i, (x0, y0, bw, bh) in enumerate(boxes):
        assert 0 <= x0 and x0 + bw <= 300 and 0 <= y0 and y0 + bh <= 200
        assert labels[y0 + bh // 2, x0 + bw // 2] == i + 1  # the box centre stays in its region
    # and the drawing follows the boxes: ink inside every box
    img = np.full((200, 300, 3), 120, np.uint8)
    out = draw_marks(img, labels, config=MarksConfig(draw_outlines=False))
    for x0, y0, bw, bh in boxes:
        assert (out[y0 : y0 + bh, x0 : x0 + bw] != 120).any()


def test_mark_boxes_bad_anchors() -> None:
    from zestnav.perception import mark_boxes

    labels = _strips()
    with pytest.raises(InputError, match="anchors"):
        mark_boxes(labels, anchors=np.array([[0, 0], [500, 0], [50, 50]]))
    with pytest.raises(InputError, match="anchors"):
        mark_boxes(labels, anchors=np.zeros((3, 2)))
