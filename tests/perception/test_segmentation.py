"""Segmenter contract for every implementation (synthetic, seeded images)."""

from __future__ import annotations

import numpy as np
import pytest

from zestnav.errors import ConfigError, InputError
from zestnav.perception import (
    SamSegmenter,
    SamUnavailableError,
    SegmentationConfig,
    Segmenter,
    SlicConfig,
    as_rgb_image,
    make_segmenter,
)
from zestnav.perception.config import SamConfig
from zestnav.perception.segmentation import connected_components, finalize_labels, masks_to_labels, upsample_labels


def _blocks_image(h: int = 96, w: int = 128, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Four coloured quadrants plus a disc, with mild noise; returns (rgb, ground-truth ids)."""
    rng = np.random.default_rng(seed)
    gt = np.zeros((h, w), dtype=np.int32)
    gt[: h // 2, w // 2 :] = 1
    gt[h // 2 :, : w // 2] = 2
    gt[h // 2 :, w // 2 :] = 3
    yy, xx = np.mgrid[:h, :w]
    gt[(yy - h // 4) ** 2 + (xx - w // 4) ** 2 < (min(h, w) // 8) ** 2] = 4
    colors = np.array([[200, 30, 30], [30, 200, 30], [30, 30, 200], [220, 220, 40], [240, 240, 240]], np.float64)
    img = colors[gt] + rng.normal(0, 6, size=(h, w, 3))
    return np.clip(img, 0, 255).astype(np.uint8), gt


def _natural_image(h: int = 120, w: int = 160, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, size=(h // 8 + 1, w // 8 + 1, 3)).astype(np.uint8)
    import cv2

    img = cv2.resize(base, (w, h), interpolation=cv2.INTER_CUBIC).astype(np.float64)
    img += rng.normal(0, 10, size=img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _fake_sam(rgb: np.ndarray) -> list[dict]:
    """A fake automatic mask generator: overlapping rectangles and a hole (uncovered pixels)."""
    h, w = rgb.shape[:2]
    m1 = np.zeros((h, w), bool)
    m1[: h // 2, :] = True
    m2 = np.zeros((h, w), bool)
    m2[h // 2 :, : w // 2] = True
    m3 = np.zeros((h, w), bool)
    m3[h // 8 : h // 4, w // 8 : w // 4] = True  # inside m1, smaller: stays on top
    return [{"segmentation": m1, "area": int(m1.sum())}, {"segmentation": m3}, {"segmentation": m2}]


CONFIGS = {
    "slic-numba": SegmentationConfig(method="slic", max_regions=12),
    "slic-opencv": SegmentationConfig(method="slic", max_regions=12, slic=SlicConfig(backend="opencv")),
    "slic-skimage": SegmentationConfig(method="slic", max_regions=12, slic=SlicConfig(backend="skimage")),
    "slic-fullres": SegmentationConfig(method="slic", max_regions=12, max_working_pixels=None),
    "felzenszwalb": SegmentationConfig(method="felzenszwalb", max_regions=12),
}


def _segmenters():
    out = {k: make_segmenter(c) for k, c in CONFIGS.items()}
    out["sam-fake"] = SamSegmenter(SegmentationConfig(method="sam", max_regions=12), mask_generator=_fake_sam)
    return out


SEGMENTERS = _segmenters()


def assert_contract(labels: np.ndarray, shape: tuple[int, int], max_regions: int) -> None:
    assert labels.shape == shape
    assert labels.dtype == np.int32
    n = int(labels.max())
    assert 1 <= n <= max_regions
    ids = np.unique(labels)
    np.testing.assert_array_equal(ids, np.arange(1, n + 1))  # contiguous and covering (no 0)
    # every region is one 4-connected component
    _, ncomp = connected_components(labels)
    assert ncomp == n


@pytest.mark.parametrize("key", list(SEGMENTERS))
@pytest.mark.parametrize("shape", [(96, 128), (61, 97), (240, 320)])
def test_contract(key: str, shape: tuple[int, int]) -> None:
    seg = SEGMENTERS[key]
    assert isinstance(seg, Segmenter)
    img = _natural_image(*shape)
    labels = seg.segment(img)
    assert_contract(labels, shape, 12)
    # deterministic
    np.testing.assert_array_equal(labels, seg.segment(img.copy()))


@pytest.mark.parametrize("key", list(CONFIGS))
def test_finds_known_regions(key: str) -> None:
    """On a piecewise-constant image most pixels fall in a region dominated by one true class."""
    img, gt = _blocks_image()
    cfg = CONFIGS[key]
    cfg = cfg.replace(slic=cfg.slic.replace(n_segments=48))  # over-segment, then merge by colour
    labels = make_segmenter(cfg).segment(img)
    assert labels.max() <= 12
    n = labels.max()
    purity = 0
    for r in range(1, n + 1):
        purity += np.bincount(gt[labels == r]).max()
    assert purity / gt.size > 0.93


@pytest.mark.parametrize("key", list(SEGMENTERS))
def test_input_variants_accepted(key: str) -> None:
    seg = SEGMENTERS[key]
    rgb = _natural_image(45, 67)
    rgba = np.concatenate([rgb, np.full(rgb.shape[:2] + (1,), 7, np.uint8)], axis=2)
    before = rgba.copy()
    l_rgba = seg.segment(rgba)
    np.testing.assert_array_equal(rgba, before)  # not mutated
    np.testing.assert_array_equal(l_rgba, seg.segment(rgb))  # alpha ignored
    np.testing.assert_array_equal(seg.segment(rgb.astype(np.float64) / 255.0), seg.segment(rgb))
    gray = rgb.mean(axis=2).astype(np.uint8)
    assert_contract(seg.segment(gray), gray.shape, 12)
    assert_contract(seg.segment(gray[:, :, None]), gray.shape, 12)


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (7, 1), (3, 3)])
def test_tiny_images(shape: tuple[int, int]) -> None:
    img = _natural_image(16, 16)[: shape[0], : shape[1]]
    for key, seg in SEGMENTERS.items():
        labels = seg.segment(img)
        assert_contract(labels, shape, 12)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((4, 5, 2), np.uint8),
        np.zeros((4, 5, 3, 1), np.uint8),
        np.zeros((0, 5, 3), np.uint8),
        np.full((4, 5, 3), 1.5),
        np.full((4, 5, 3), np.nan),
        np.full((4, 5), -1, np.int16),
        np.full((4, 5), 300, np.int32),
        np.array([["a"]]),
        "image.png",
        None,
    ],
)
def test_bad_input(bad) -> None:
    with pytest.raises(InputError):
        SEGMENTERS["slic-numba"].segment(bad)
    with pytest.raises(InputError):
        as_rgb_image(bad)


def test_max_regions_bound_and_min_size() -> None:
    img = _natural_image(120, 160)
    for m in (1, 3, 25):
        cfg = SegmentationConfig(max_regions=m, slic=SlicConfig(n_segments=60))
        labels = make_segmenter(cfg).segment(img)
        assert_contract(labels, img.shape[:2], m)
    cfg = SegmentationConfig(max_regions=200, min_region_fraction=0.02, slic=SlicConfig(n_segments=150))
    labels = make_segmenter(cfg).segment(img)
    sizes = np.bincount(labels.ravel())[1:]
    assert sizes.min() >= 0.02 * labels.size * 0.99
    assert labels.max() < 150


def test_finalize_merges_tiny_and_bounds_count() -> None:
    raw = np.zeros((20, 20), np.int64)
    raw[:, 10:] = 5
    raw[3, 3] = 9  # a 1-pixel sliver
    raw[15:, 15:] = 7  # 25 px region
    raw[0:2, 0:2] = 3  # 4 px region at the first position (nothing before it in raster order)
    out = finalize_labels(raw, min_size=10, max_regions=10)
    assert out.max() == 3  # left half, right half, the 25-px corner
    assert out[3, 3] == out[5, 5]
    assert out[0, 0] == out[5, 5]
    out1 = finalize_labels(raw, min_size=1, max_regions=2)
    assert out1.max() == 2
    np.testing.assert_array_equal(raw, raw)  # (raw is not modified: dtype/shape unchanged)
    assert raw[3, 3] == 9


def test_finalize_merges_by_colour_when_reducing_count() -> None:
    # 3 vertical strips of widths 6, 3, 4: the middle one is the smallest and goes first
    raw = np.zeros((6, 13), np.int64)
    raw[:, 6:9] = 1
    raw[:, 9:] = 2
    img = np.zeros((6, 13, 3), np.uint8)
    img[:, :6] = 10
    img[:, 6:9] = 200
    img[:, 9:] = 190  # closer in colour to the middle strip than the left one, despite the
    out = finalize_labels(raw, min_size=1, max_regions=2, image=img)  # equal boundary lengths
    assert out.max() == 2
    assert out[0, 7] == out[0, 10] != out[0, 0]
    img[:, :6] = 205  # now the left strip is the most similar
    out = finalize_labels(raw, min_size=1, max_regions=2, image=img)
    assert out[0, 7] == out[0, 0] != out[0, 10]


def test_upsample_keeps_ids_and_connectivity() -> None:
    small = np.array([[1, 2, 3], [4, 5, 6]], np.int32)
    big = upsample_labels(small, 5, 7)
    assert big.shape == (5, 7)
    np.testing.assert_array_equal(np.unique(big), np.arange(1, 7))
    assert connected_components(big)[1] == 6


def test_masks_to_labels_layering() -> None:
    rgb = np.zeros((16, 16, 3), np.uint8)
    masks = [r["segmentation"] for r in _fake_sam(rgb)]
    raw = masks_to_labels(masks, 16, 16)
    assert raw[3, 3] != raw[0, 0]  # the small mask stays on top of the large one
    assert raw[12, 12] == 0  # uncovered
    seg = SamSegmenter(SegmentationConfig(method="sam", min_region_fraction=0.0), mask_generator=_fake_sam)
    labels = seg.segment(rgb)
    assert labels.max() == 4  # top, small square, bottom-left, uncovered bottom-right
    assert labels[12, 12] != labels[12, 3]


def test_sam_bad_mask_records() -> None:
    seg = SamSegmenter(SegmentationConfig(method="sam"), mask_generator=lambda rgb: [{"area": 3}])
    with pytest.raises(SamUnavailableError, match="segmentation"):
        seg.segment(np.zeros((8, 8, 3), np.uint8))
    seg = SamSegmenter(SegmentationConfig(method="sam"), mask_generator=lambda rgb: [np.ones((4, 4), bool)])
    with pytest.raises(SamUnavailableError, match="shape"):
        seg.segment(np.zeros((8, 8, 3), np.uint8))


def test_sam_checkpoint_errors(tmp_path) -> None:
    img = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(ConfigError, match="checkpoint_path"):
        make_segmenter(SegmentationConfig(method="sam")).segment(img)
    missing = tmp_path / "nope.pth"
    cfg = SegmentationConfig(method="sam", sam=SamConfig(checkpoint_path=str(missing)))
    with pytest.raises(ConfigError, match="no such file"):
        make_segmenter(cfg).segment(img)
    empty = tmp_path / "empty.pth"
    empty.write_bytes(b"")
    cfg = SegmentationConfig(method="sam", sam=SamConfig(checkpoint_path=str(empty)))
    with pytest.raises(ConfigError, match="empty"):
        make_segmenter(cfg).segment(img)
    garbage = tmp_path / "garbage.pth"
    garbage.write_bytes(b"not a checkpoint")
    for variant in ("sam", "sam2"):
        cfg = SegmentationConfig(method="sam", sam=SamConfig(checkpoint_path=str(garbage), variant=variant))
        # without torch / segment-anything installed: a clear SamUnavailableError naming the fix;
        # with them installed: the garbage file fails to load, also SamUnavailableError
        with pytest.raises(SamUnavailableError):
            make_segmenter(cfg).segment(img)


@pytest.mark.parametrize("shape", [(2, 3, 480, 640), (173, 231, 480, 640), (239, 319, 479, 641), (1, 1, 4, 6)])
def test_upsample_matches_definition(shape) -> None:
    from zestnav.perception.segmentation._regions import upsample_labels_reference

    h, w, H, W = shape
    small = np.arange(1, h * w + 1, dtype=np.int32).reshape(h, w)
    big = upsample_labels(small, H, W)
    np.testing.assert_array_equal(big, upsample_labels_reference(small, H, W))
    np.testing.assert_array_equal(np.unique(big), np.arange(1, h * w + 1))


def test_finalize_dense_and_sparse_adjacency_agree(monkeypatch) -> None:
    from zestnav.perception.segmentation import _regions

    rng = np.random.default_rng(5)
    raw = rng.integers(0, 6, size=(40, 50))
    img = rng.integers(0, 256, size=(40, 50, 3), dtype=np.uint8)
    dense = finalize_labels(raw, min_size=3, max_regions=20, image=img)
    monkeypatch.setattr(_regions, "_DENSE_ADJACENCY_MAX", 0)
    sparse = finalize_labels(raw, min_size=3, max_regions=20, image=img)
    np.testing.assert_array_equal(dense, sparse)
    assert_contract(dense, raw.shape, 20)


@pytest.mark.parametrize("shape", [(1, 9), (9, 1), (2, 2), (20, 20), (20, 60), (60, 20)])
@pytest.mark.parametrize("n_segments", [1, 4, 500])
def test_opencv_backend_small_images_and_extreme_counts(shape, n_segments) -> None:
    """cv2.ximgproc SLIC segfaults on 1-pixel-thin images and region sizes above the image side;
    the wrapper must avoid both."""
    cfg = SegmentationConfig(max_regions=50, slic=SlicConfig(backend="opencv", n_segments=n_segments))
    img = _natural_image(64, 64)[: shape[0], : shape[1]]
    assert_contract(make_segmenter(cfg).segment(img), shape, 50)


def test_class_image_regions_are_the_class_images_components() -> None:
    from zestnav.perception.config import SegmentationConfig
    from zestnav.perception.segmentation import class_image_regions

    cls = np.zeros((40, 60), dtype=np.int32)
    cls[:, 20:40] = 3  # stripes 0 | 3 | 0: the two class-0 stripes are separate components
    cls[:5, :] = -1  # "sky" across the top touches all three
    cls[20:22, 8:10] = 7  # a 4-pixel speck
    before = cls.copy()
    cfg = SegmentationConfig(min_region_fraction=0.003, max_regions=40)  # min size ceil(7.2) = 8 pixels
    lab = class_image_regions(cls, cfg)
    np.testing.assert_array_equal(cls, before)  # input not modified
    assert lab.dtype == np.int32 and lab.shape == cls.shape
    assert lab.max() == 4 and set(np.unique(lab)) == {1, 2, 3, 4}
    assert lab[0, 0] == 1  # raster order: the sky first
    # every region holds one class (the speck went to the stripe round it), and the stripes are apart
    for r in range(1, 5):
        assert len(np.unique(np.where(cls == 7, 0, cls)[lab == r])) == 1
    assert lab[30, 5] != lab[30, 50] and lab[21, 9] == lab[30, 5]
    # the region budget merges the smallest regions away
    two = class_image_regions(cls, SegmentationConfig(min_region_fraction=0.003, max_regions=2))
    assert two.max() == 2


@pytest.mark.parametrize("bad, match", [(np.zeros((4, 4, 3), np.int32), "class image"),
                                        (np.zeros((0, 5), np.int32), "class image"),
                                        (np.zeros((4, 4)), "integer class ids")])
def test_class_image_regions_rejects_what_is_no_class_image(bad, match) -> None:
    from zestnav.perception.segmentation import class_image_regions

    with pytest.raises(InputError, match=match):
        class_image_regions(bad)
