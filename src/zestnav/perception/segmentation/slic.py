"""SLIC superpixels: a numba kernel (default) and wrappers of OpenCV and scikit-image."""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["slic_numba", "slic_opencv", "slic_skimage", "rgb_to_lab"]


def rgb_to_lab(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """CIELAB (L in [0, 100], a/b about [-127, 127]) of an RGB uint8 image, float32 (H, W, 3)."""
    return cv2.cvtColor(rgb.astype(np.float32) * np.float32(1.0 / 255.0), cv2.COLOR_RGB2Lab)


@numba.njit(cache=True)
def _slic_kernel(lab: np.ndarray, n_segments: int, compactness: float,
                 iterations: int) -> np.ndarray:  # pragma: no cover
    """SLIC of Achanta et al. (2012), Alg. 1, on a CIELAB float32 image (H, W, 3).

    Seeds on a regular grid of step S = sqrt(HW / K), moved to the lowest gradient in their
    3x3 neighbourhood; each iteration assigns every pixel in the 2S x 2S window of a centre
    to the centre minimising D^2 = d_lab^2 + (d_xy / S)^2 m^2, then moves the centres to the
    mean (L, a, b, y, x) of their pixels. Returns raw labels (H, W) int32 (0..K-1, -1 for a
    pixel no window reached); connectivity is enforced afterwards.
    """
    h, w, _ = lab.shape
    step = math.sqrt(h * w / n_segments)
    ny = max(1, int(round(h / step)))
    nx = max(1, int(round(w / step)))
    k = ny * nx
    c = np.empty((k, 5), dtype=np.float64)  # L, a, b, y, x
    i = 0
    for gy in range(ny):
        for gx in range(nx):
            cy = int((gy + 0.5) * h / ny)
            cx = int((gx + 0.5) * w / nx)
            # move the seed to the lowest gradient position in its 3x3 neighbourhood
            best_g = np.inf
            by, bx = cy, cx
            for yy in range(max(cy - 1, 1), min(cy + 2, h - 1)):
                for xx in range(max(cx - 1, 1), min(cx + 2, w - 1)):
                    g = 0.0
                    for ch in range(3):
                        dx = lab[yy, xx + 1, ch] - lab[yy, xx - 1, ch]
                        dy = lab[yy + 1, xx, ch] - lab[yy - 1, xx, ch]
                        g += dx * dx + dy * dy
                    if g < best_g:
                        best_g = g
                        by, bx = yy, xx
            c[i, 0] = lab[by, bx, 0]
            c[i, 1] = lab[by, bx, 1]
            c[i, 2] = lab[by, bx, 2]
            c[i, 3] = by
            c[i, 4] = bx
            i += 1
    labels = np.full((h, w), -1, dtype=np.int32)
    dist = np.empty((h, w), dtype=np.float32)
    sums = np.zeros((k, 6), dtype=np.float64)
    wxy = np.float32((compactness / step) ** 2)
    s_int = int(math.ceil(step))
    for _ in range(iterations):
        dist[:, :] = np.inf
        for j in range(k):
            cl = np.float32(c[j, 0])
            ca = np.float32(c[j, 1])
            cb = np.float32(c[j, 2])
            cy = c[j, 3]
            cx = c[j, 4]
            y0 = max(0, int(cy) - s_int)
            y1 = min(h, int(cy) + s_int + 1)
            x0 = max(0, int(cx) - s_int)
            x1 = min(w, int(cx) + s_int + 1)
            fcy = np.float32(cy)
            fcx = np.float32(cx)
            for y in range(y0, y1):
                dy = np.float32(y) - fcy
                dy2 = dy * dy
                for x in range(x0, x1):
                    dl = lab[y, x, 0] - cl
                    da = lab[y, x, 1] - ca
                    db = lab[y, x, 2] - cb
                    dx = np.float32(x) - fcx
                    d = dl * dl + da * da + db * db + (dx * dx + dy2) * wxy
                    if d < dist[y, x]:
                        dist[y, x] = d
                        labels[y, x] = j
        sums[:, :] = 0.0
        for y in range(h):
            for x in range(w):
                j = labels[y, x]
                if j >= 0:
                    sums[j, 0] += lab[y, x, 0]
                    sums[j, 1] += lab[y, x, 1]
                    sums[j, 2] += lab[y, x, 2]
                    sums[j, 3] += y
                    sums[j, 4] += x
                    sums[j, 5] += 1.0
        for j in range(k):
            if sums[j, 5] > 0:
                for q in range(5):
                    c[j, q] = sums[j, q] / sums[j, 5]
    return labels


def slic_numba(rgb: NDArray[np.uint8], n_segments: int, compactness: float, iterations: int) -> NDArray[np.int32]:
    """Raw SLIC labels of an RGB uint8 image with the numba kernel (see :func:`_slic_kernel`)."""
    lab = np.ascontiguousarray(rgb_to_lab(rgb))
    n_segments = int(min(max(1, n_segments), rgb.shape[0] * rgb.shape[1]))
    return _slic_kernel(lab, n_segments, float(compactness), int(iterations))


def slic_opencv(
    rgb: NDArray[np.uint8], n_segments: int, compactness: float, iterations: int, algorithm: str = "slico"
) -> NDArray[np.int32]:
    """Raw labels from ``cv2.ximgproc.createSuperpixelSLIC`` on the CIELAB image."""
    h, w = rgb.shape[:2]
    if min(h, w) < 2:
        # OpenCV's SLIC crashes (segfault) on images one pixel thin: treat as one region
        return np.zeros((h, w), dtype=np.int32)
    # ... and on a region size above the shorter side (e.g. 20x20 with region_size 40)
    region_size = min(max(2, int(round(math.sqrt(h * w / max(1, n_segments))))), min(h, w))
    algo = {"slico": cv2.ximgproc.SLICO, "slic": cv2.ximgproc.SLIC}[algorithm]
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2Lab)
    sp = cv2.ximgproc.createSuperpixelSLIC(lab, algorithm=algo, region_size=region_size, ruler=float(compactness))
    sp.iterate(int(iterations))
    sp.enforceLabelConnectivity(25)
    return sp.getLabels().astype(np.int32, copy=False)


def slic_skimage(rgb: NDArray[np.uint8], n_segments: int, compactness: float, iterations: int) -> NDArray[np.int32]:
    """Raw labels from ``skimage.segmentation.slic`` (the reference implementation)."""
    from skimage.segmentation import slic

    return slic(
        rgb, n_segments=int(n_segments), compactness=float(compactness), max_num_iter=int(iterations),
        start_label=1, enforce_connectivity=True, channel_axis=-1,
    ).astype(np.int32, copy=False)
