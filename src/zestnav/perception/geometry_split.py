"""Split image regions by the height of what each pixel sees (RGB-D refinement of the marks).

A superpixel is made by colour. Seen from afar, grey gravel and a grey rock, or short grass and a
tree trunk, fall into one region: the rock's face fills more pixel rows than the ground around
it, so the region's one answer (the rock's) lands on the gravel too, and a ford reads as blocked
(docs/navigation.md, session 22). The depth image captured with the RGB image tells the ground
from what stands on it: :func:`pixel_heights_m` gives every pixel's height in the map frame and
:func:`split_regions_by_height` cuts every region at chosen heights, so a region never holds
both ground and an obstacle's face.

Pure functions; the navigator applies them when ``navigation.split_regions_height_m`` is set.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.perception.camera import PinholeCamera
from zestnav.perception.segmentation import as_rgb_image, finalize_labels
from zestnav.validation import as_float_array, as_transform

__all__ = ["pixel_heights_m", "split_regions_by_height"]


def pixel_heights_m(depth: ArrayLike, T_map_optical: ArrayLike, camera: PinholeCamera) -> NDArray[np.float64]:
    """Map-frame height ``z`` of the surface each pixel of a depth image sees.

    Parameters
    ----------
    depth : (H, W) array_like
        Optical z per pixel, metres; NaN, inf or <= 0 = no return. ``(H, W)`` must be the
        camera's ``(height, width)``.
    T_map_optical : (4, 4) array_like
        Pose of the optical frame in the map frame at capture.
    camera : PinholeCamera
        Intrinsics.

    Returns
    -------
    (H, W) ndarray of float64
        ``z`` in the map frame, metres; NaN where the pixel has no return.

    Raises
    ------
    InputError
        ``depth`` of the wrong shape or not numeric, or ``T_map_optical`` not a rigid transform.
    """
    T = as_transform(T_map_optical, "T_map_optical")
    pts, rows, cols = camera.depth_to_points(depth, 1, return_pixels=True)  # validates the shape and dtype
    z = np.full((camera.height, camera.width), np.nan)
    z[rows, cols] = pts @ T[2, :3] + T[2, 3]
    return z


def split_regions_by_height(
    labels: ArrayLike,
    heights_m: ArrayLike,
    edges_m: ArrayLike,
    *,
    min_pixels: int = 32,
    max_regions: int = 80,
    image: ArrayLike | None = None,
) -> NDArray[np.int32]:
    """Cut every region of a label image at the given heights.

    Each pixel falls in a height band (``np.digitize(heights_m, edges_m)``; pixels without a
    height form one more band of their own), and every (region, band) pair becomes its own
    region. The result is made a contract label image again (:func:`finalize_labels`): 4-connected
    regions ``1..N`` in raster order, pieces smaller than ``min_pixels`` absorbed into a
    neighbour, at most ``max_regions`` regions (the smallest merged into its neighbour of most
    similar colour when ``image`` is given).

    Parameters
    ----------
    labels : (H, W) array_like of int
        A label image with ids ``1..N``; pixels labelled 0 (no region) stay 0.
    heights_m : (H, W) array_like of float
        Height of each pixel's surface (e.g. :func:`pixel_heights_m` minus the ground height),
        metres; NaN = unknown.
    edges_m : (K,) array_like of float
        Increasing cut heights, metres (K >= 1).
    min_pixels : int, default 32
        Smallest piece kept as a region of its own (>= 1).
    max_regions : int, default 80
        Upper bound on the number of regions after the split (>= 1).
    image : (H, W, 3) array_like, optional
        Colours that choose the merge partner when the count exceeds ``max_regions`` (any image
        :func:`~zestnav.perception.segmentation.as_rgb_image` accepts).

    Returns
    -------
    (H, W) ndarray of int32
        The split label image. Inputs are not modified.

    Raises
    ------
    InputError
        Shapes that differ, non-integer or negative labels, ``edges_m`` empty, not finite or not
        increasing, ``min_pixels < 1`` or ``max_regions < 1``.
    """
    lab = np.asarray(labels)
    if lab.ndim != 2 or lab.size == 0:
        raise InputError(f"labels: expected a non-empty (H, W) label image, got shape {lab.shape}")
    if not np.issubdtype(lab.dtype, np.integer):
        raise InputError(f"labels: expected integer region ids, got dtype {lab.dtype}")
    if lab.min() < 0:
        raise InputError("labels: region ids must be >= 0")
    h = as_float_array(heights_m, "heights_m", allow_nan=True)
    if h.shape != lab.shape:
        raise InputError(f"heights_m: expected shape {lab.shape} like labels, got {h.shape}")
    edges = as_float_array(edges_m, "edges_m").reshape(-1)
    if edges.size == 0 or not np.isfinite(edges).all() or (np.diff(edges) <= 0).any():
        raise InputError(f"edges_m: expected finite, strictly increasing cut heights, got {edges.tolist()}")
    if int(min_pixels) < 1:
        raise InputError(f"min_pixels: must be >= 1, got {min_pixels}")
    if int(max_regions) < 1:
        raise InputError(f"max_regions: must be >= 1, got {max_regions}")
    rgb = None if image is None else as_rgb_image(image)
    if rgb is not None and rgb.shape[:2] != lab.shape:
        raise InputError(f"image: expected shape {lab.shape} (+ channels) like labels, got {rgb.shape}")
    n_bands = edges.size + 2  # the bands of np.digitize plus one for pixels without a height
    band = np.where(np.isfinite(h), np.digitize(np.nan_to_num(h), edges), n_bands - 1)
    none = lab == 0
    raw = np.where(none, 0, lab.astype(np.int64) * n_bands + band + 1)  # label 0 (no region) stays one value
    out = finalize_labels(raw, min_size=int(min_pixels), max_regions=int(max_regions), image=rgb)
    if not none.any():
        return out
    # keep "no region" pixels at 0 and renumber the rest 1..M in raster order of their first pixel
    out = np.where(none, 0, out)
    ids, first = np.unique(out.ravel(), return_index=True)
    keep = ids > 0
    order = ids[keep][np.argsort(first[keep], kind="stable")]
    lut = np.zeros(int(out.max()) + 1, dtype=np.int32)
    lut[order] = np.arange(1, order.size + 1, dtype=np.int32)
    return lut[out]
