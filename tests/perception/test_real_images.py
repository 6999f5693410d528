"""The real legged-robot images (../shared/data/real-images, MIT licence): RGBA, odd sizes."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from zestnav.perception import SegmentationConfig, draw_marks, make_segmenter, region_anchor_points


def _images_dir() -> Path:
    env = os.environ.get("ZEST_REAL_IMAGES")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "data" / "real-images"


def _load(name: str) -> np.ndarray:
    path = _images_dir() / name
    if not path.is_file():
        pytest.skip(f"real image {path} not available")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert raw is not None
    code = cv2.COLOR_BGRA2RGBA if raw.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return cv2.cvtColor(raw, code)


@pytest.mark.parametrize("method", ["slic", "felzenszwalb"])
@pytest.mark.parametrize("name", ["mountain_bike_trail_raw.png", "mpi_indoor_raw.png", "bahnhofstrasse_raw.png"])
def test_real_image_native_size(name: str, method: str) -> None:
    img = _load(name)  # 224 x 299 (odd width); two of them RGBA
    cfg = SegmentationConfig(method=method)
    labels = make_segmenter(cfg).segment(img)
    assert labels.shape == img.shape[:2]
    n = int(labels.max())
    assert 2 <= n <= cfg.max_regions
    np.testing.assert_array_equal(np.unique(labels), np.arange(1, n + 1))
    pts = region_anchor_points(labels)
    np.testing.assert_array_equal(labels[pts[:, 0], pts[:, 1]], np.arange(1, n + 1))
    marked = draw_marks(img, labels)
    assert marked.shape == img.shape[:2] + (3,) and marked.dtype == np.uint8


def test_real_rgba_alpha_ignored() -> None:
    img = _load("mountain_bike_trail_raw.png")
    assert img.shape[2] == 4
    seg = make_segmenter(SegmentationConfig())
    np.testing.assert_array_equal(seg.segment(img), seg.segment(np.ascontiguousarray(img[:, :, :3])))
