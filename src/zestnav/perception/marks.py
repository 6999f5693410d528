"""Numbered marks (set-of-marks) on a segmented image: what the VLM sees (paper §"Mask Generation").

Each region ``i`` of a label image gets the number ``i`` drawn at a point deep inside it (the
maximum of the distance to the region's boundary, so the number stays inside concave
regions), as white digits on a dark box, with optional region outlines.
"""

from __future__ import annotations

import cv2
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.perception.config import MarksConfig
from zestnav.perception.segmentation._image import as_rgb_image

__all__ = ["region_anchor_points", "region_boundaries", "draw_marks", "mark_boxes", "validate_labels"]

_FONT = cv2.FONT_HERSHEY_SIMPLEX


def validate_labels(labels: ArrayLike, name: str = "labels", shape: tuple[int, int] | None = None) -> NDArray[np.int32]:
    """Check a label image: (H, W) integers >= 0 with every id 1..max(labels) present.

    Label 0 (no region) is allowed and gets no mark.

    Returns
    -------
    ndarray, shape (H, W), int32 (C-contiguous; a copy when a conversion was needed)

    Raises
    ------
    InputError
        On a non-integer array, wrong shape, negative ids, ids missing from 1..N, or an
        image without any region.
    """
    arr = np.asarray(labels)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(f"{name}: expected a non-empty (H, W) label image, got shape {arr.shape}")
    if shape is not None and arr.shape != tuple(shape):
        raise InputError(f"{name}: shape {arr.shape} does not match the image {tuple(shape)}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"{name}: expected an integer label image, got dtype {arr.dtype}")
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0:
        raise InputError(f"{name}: negative label {lo}; ids must be 0 (none) or 1..N")
    if hi < 1:
        raise InputError(f"{name}: no region (all labels are 0)")
    if hi > np.iinfo(np.int32).max:
        raise InputError(f"{name}: label {hi} does not fit int32")
    out = np.ascontiguousarray(arr, dtype=np.int32)
    present = np.bincount(out.ravel(), minlength=hi + 1)[1:] > 0
    if not present.all():
        missing = (np.flatnonzero(~present) + 1)[:5].tolist()
        raise InputError(f"{name}: ids must be contiguous 1..{hi}; missing {missing}")
    return out


def region_boundaries(labels: NDArray[np.integer]) -> NDArray[np.bool_]:
    """Pixels (H, W) bool whose right or lower 4-neighbour has a different label."""
    b = np.zeros(labels.shape, dtype=bool)
    dx = labels[:, 1:] != labels[:, :-1]
    dy = labels[1:, :] != labels[:-1, :]
    b[:, :-1] |= dx
    b[:-1, :] |= dy
    return b


@numba.njit(cache=True)
def _argmax_per_label(labels: np.ndarray, dist: np.ndarray, n: int) -> np.ndarray:  # pragma: no cover - jitted
    """(n, 2) (row, col) of the largest ``dist`` per label 1..n (first in raster order on ties)."""
    h, w = labels.shape
    best = np.full(n + 1, -1.0, dtype=np.float64)
    out = np.zeros((n + 1, 2), dtype=np.int64)
    for y in range(h):
        for x in range(w):
            r = labels[y, x]
            if r > 0 and dist[y, x] > best[r]:
                best[r] = dist[y, x]
                out[r, 0] = y
                out[r, 1] = x
    return out[1:]


@numba.njit(cache=True)
def _inside_mask(labels: np.ndarray) -> np.ndarray:  # pragma: no cover - jitted
    """uint8 (H, W): 1 where all 4 neighbours exist and carry the same label, else 0."""
    h, w = labels.shape
    out = np.zeros((h, w), dtype=np.uint8)
    for y in range(1, h - 1):
        for x in range(1, w - 1):
            v = labels[y, x]
            if labels[y - 1, x] == v and labels[y + 1, x] == v and labels[y, x - 1] == v and labels[y, x + 1] == v:
                out[y, x] = 1
    return out


@numba.njit(cache=True)
def _blend_boundaries(img: np.ndarray, labels: np.ndarray, color: np.ndarray, alpha: float) -> None:  # pragma: no cover
    """In place: blend ``color`` into the pixels of ``img`` whose right/lower neighbour differs."""
    h, w = labels.shape
    for y in range(h):
        for x in range(w):
            v = labels[y, x]
            if (x + 1 < w and labels[y, x + 1] != v) or (y + 1 < h and labels[y + 1, x] != v):
                for c in range(3):
                    img[y, x, c] = np.uint8(min(255.0, (1.0 - alpha) * img[y, x, c] + alpha * color[c] + 0.5))


def _inner_distance(labels: NDArray[np.int32]) -> NDArray[np.float32]:
    """Distance (pixels, 5x5 chamfer approximation of L2) of every pixel to the nearest pixel
    whose 4-neighbourhood leaves its region or the image."""
    return cv2.distanceTransform(_inside_mask(labels), cv2.DIST_L2, cv2.DIST_MASK_5)


def region_anchor_points(labels: ArrayLike) -> NDArray[np.int64]:
    """A point deep inside each region: the maximum of its distance transform.

    Each pixel's distance to the nearest pixel where the label changes (or to the image
    border) is computed once for the whole image (``cv2.distanceTransform``, 5x5 chamfer
    mask); region ``i``'s
    anchor is its pixel of largest distance, i.e. the centre of its largest inscribed disc,
    which lies inside the region even when the region is concave (C/U shapes).

    Parameters
    ----------
    labels : array_like, shape (H, W), integer
        Label image with ids 1..N (0 = no region, gets no anchor).

    Returns
    -------
    ndarray, shape (N, 2), int64
        ``(row, col)`` of region ``i + 1`` in row ``i``; ``labels[row, col] == i + 1``.

    Raises
    ------
    InputError
        On an invalid label image (see :func:`validate_labels`).
    """
    lab = validate_labels(labels)
    n = int(lab.max())
    dist = _inner_distance(lab)
    return _argmax_per_label(lab, dist, n)


def _font_scale_for_height(height_px: float, thickness: int) -> float:
    (_, h), _ = cv2.getTextSize("0", _FONT, 1.0, thickness)
    return float(height_px) / float(h)


def _overlaps(rect: tuple[int, int, int, int], placed: NDArray[np.int64], k: int) -> bool:
    if k == 0:
        return False
    x0, y0, bw, bh = rect
    p = placed[:k]
    return bool(np.any((p[:, 0] < x0 + bw) & (x0 < p[:, 0] + p[:, 2]) & (p[:, 1] < y0 + bh) & (y0 < p[:, 1] + p[:, 3])))


def _text_metrics(h: int, w: int, cfg: MarksConfig) -> tuple[float, int, int]:
    """(font scale, thickness, padding) for an image of h x w pixels."""
    text_h = max(float(cfg.min_font_height_px), cfg.font_height_fraction * min(h, w))
    thickness = max(1, int(round(text_h / 8.0)))
    return _font_scale_for_height(text_h, thickness), thickness, max(1, int(round(text_h * 0.25)))


def mark_boxes(
    labels: ArrayLike, *, config: MarksConfig | None = None, anchors: ArrayLike | None = None
) -> NDArray[np.int64]:
    """Where :func:`draw_marks` puts each number's box: ``(N, 4)`` int64 ``(x0, y0, width, height)``.

    Each box is centred on the region's anchor (:func:`region_anchor_points`) and shifted to
    stay inside the image. With ``config.avoid_overlap``, regions are placed tightest first (by
    the inscribed-disc radius at the anchor); a box that would overlap one already placed is
    moved by one or two box sizes (8 directions) to the first position whose centre is still
    inside its region and that overlaps nothing; if there is none, it stays at the anchor.

    Raises
    ------
    InputError
        On an invalid label image or anchors of the wrong shape.
    """
    return _mark_boxes(validate_labels(labels), config if config is not None else MarksConfig(), anchors)


def _mark_boxes(lab: NDArray[np.int32], cfg: MarksConfig, anchors: ArrayLike | None) -> NDArray[np.int64]:
    """:func:`mark_boxes` on an already validated label image."""
    h, w = lab.shape
    n = int(lab.max())
    dist = _inner_distance(lab)
    if anchors is None:
        pts = _argmax_per_label(lab, dist, n)
    else:
        pts = np.asarray(anchors)
        if pts.shape != (n, 2) or not np.issubdtype(pts.dtype, np.integer):
            raise InputError(f"anchors: expected an integer array of shape ({n}, 2), got {pts.dtype} {pts.shape}")
        if (pts[:, 0] < 0).any() or (pts[:, 0] >= h).any() or (pts[:, 1] < 0).any() or (pts[:, 1] >= w).any():
            raise InputError(f"anchors: (row, col) must lie inside the {h}x{w} image")
    scale, thickness, pad = _text_metrics(h, w, cfg)

    def rect_at(r: int, c: int, bw: int, bh: int) -> tuple[int, int, int, int]:
        return (min(max(c - bw // 2, 0), max(w - bw, 0)), min(max(r - bh // 2, 0), max(h - bh, 0)), bw, bh)

    out = np.zeros((n, 4), dtype=np.int64)
    order = np.argsort(dist[pts[:, 0], pts[:, 1]], kind="stable") if cfg.avoid_overlap else np.arange(n)
    for k, i in enumerate(order.tolist()):
        (tw, th), _ = cv2.getTextSize(str(i + 1), _FONT, scale, thickness)
        bw, bh = tw + 2 * pad, th + 2 * pad
        r, c = int(pts[i, 0]), int(pts[i, 1])
        rect = rect_at(r, c, bw, bh)
        if cfg.avoid_overlap and _overlaps(rect, out[order[:k]], k):
            for step in (1, 2):
                found = False
                for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)):
                    rr, cc = r + dy * step * bh, c + dx * step * bw
                    if not (0 <= rr < h and 0 <= cc < w) or lab[rr, cc] != i + 1:
                        continue
                    cand = rect_at(rr, cc, bw, bh)
                    if not _overlaps(cand, out[order[:k]], k):
                        rect, found = cand, True
                        break
                if found:
                    break
        out[i] = rect
    return out


def draw_marks(
    image: ArrayLike,
    labels: ArrayLike,
    *,
    config: MarksConfig | None = None,
    anchors: ArrayLike | None = None,
) -> NDArray[np.uint8]:
    """Draw each region's number (1..N) at its anchor point; the marked image for the VLM.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) | (H, W, 4) | (H, W)
        RGB / RGBA / gray, uint8 or float in [0, 1]. Not modified.
    labels : array_like, shape (H, W), integer
        Label image with ids 1..N (0 = no region).
    config : MarksConfig, optional
        Font size, colours, outlines.
    anchors : array_like, shape (N, 2), optional
        ``(row, col)`` per region; default :func:`region_anchor_points`. Boxes are placed
        as :func:`mark_boxes` says (moved off an anchor only to avoid overlapping boxes).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        A new RGB image.

    Raises
    ------
    InputError
        On an invalid image, label image, or a shape mismatch.
    """
    cfg = config if config is not None else MarksConfig()
    rgb = as_rgb_image(image)
    h, w = rgb.shape[:2]
    lab = validate_labels(labels, shape=(h, w))
    boxes = _mark_boxes(lab, cfg, anchors)
    out = rgb.copy()

    if cfg.draw_outlines and cfg.outline_alpha > 0:
        _blend_boundaries(out, lab, np.asarray(cfg.outline_color, dtype=np.float64), float(cfg.outline_alpha))

    if cfg.box_alpha > 0:
        box = np.asarray(cfg.box_color, dtype=np.float32) * np.float32(cfg.box_alpha)
        keep = np.float32(1.0 - cfg.box_alpha)
        for x0, y0, bw, bh in boxes.tolist():
            roi = out[y0 : y0 + bh, x0 : x0 + bw]
            roi[...] = np.clip(roi.astype(np.float32) * keep + box + 0.5, 0, 255).astype(np.uint8)
    scale, thickness, pad = _text_metrics(h, w, cfg)
    color = tuple(int(v) for v in cfg.text_color)
    for i, (x0, y0, bw, bh) in enumerate(boxes.tolist()):
        cv2.putText(out, str(i + 1), (x0 + pad, y0 + bh - pad), _FONT, scale, color, thickness, cv2.LINE_AA)
    return out
