"""Image segmentation into numbered regions (paper §"Mask Generation").

One interface, :class:`Segmenter` (``segment(image) -> labels``), three implementations:
:class:`SlicSegmenter` (superpixels, the paper's real-time choice), :class:`FelzenszwalbSegmenter`
(graph-based) and :class:`SamSegmenter` (Segment Anything, optional extra). Build one from the
configuration with :func:`make_segmenter`. In simulation, :func:`class_image_regions` turns a
true class image into a label image under the same contract (the perception upper bound of
the ``zest_gt_masks`` navigation method).

The label image contract: ``(H, W)`` int32, ids ``1..N`` contiguous, every pixel labelled,
each region 4-connected, regions smaller than ``min_region_fraction`` of the image merged into
a neighbour, ``N <= max_regions``, ids numbered in raster order of each region's first pixel.
All implementations are deterministic (no random state): the same image and configuration
give the same labels.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import ConfigError, InputError
from zestnav.perception.config import SegmentationConfig
from zestnav.perception.segmentation._image import as_rgb_image
from zestnav.perception.segmentation._regions import (
    connected_components,
    finalize_labels,
    masks_to_labels,
    upsample_labels,
)
from zestnav.perception.segmentation.sam import (
    MaskGenerator,
    SamUnavailableError,
    load_sam_mask_generator,
    sam_masks_to_arrays,
)
from zestnav.perception.segmentation.slic import slic_numba, slic_opencv, slic_skimage

__all__ = [
    "Segmenter",
    "SlicSegmenter",
    "FelzenszwalbSegmenter",
    "SamSegmenter",
    "SamUnavailableError",
    "make_segmenter",
    "class_image_regions",
    "as_rgb_image",
    "finalize_labels",
    "connected_components",
    "masks_to_labels",
    "upsample_labels",
    "region_count",
]


@runtime_checkable
class Segmenter(Protocol):
    """Splits an image into numbered regions."""

    name: str

    def segment(self, image: ArrayLike) -> NDArray[np.int32]:
        """Label image (H, W) int32 with ids 1..N (see the module docstring for the contract).

        Raises
        ------
        InputError
            If ``image`` is not an RGB/RGBA/gray uint8 or [0, 1] float image.
        """
        ...


def region_count(labels: NDArray[np.integer]) -> int:
    """Number of regions N of a contract label image (its maximum id)."""
    return int(labels.max()) if labels.size else 0


def _working_image(rgb: NDArray[np.uint8], max_pixels: int | None) -> NDArray[np.uint8]:
    h, w = rgb.shape[:2]
    if max_pixels is None or h * w <= max_pixels:
        return rgb
    s = math.sqrt(max_pixels / (h * w))
    ws, hs = max(1, int(w * s)), max(1, int(h * s))
    return cv2.resize(rgb, (ws, hs), interpolation=cv2.INTER_AREA)


class _WorkingResolutionSegmenter:
    """Shared pipeline: validate → downscale → raw labels → finalize → upsample."""

    name = "base"

    def __init__(self, config: SegmentationConfig | None = None) -> None:
        self.config = config if config is not None else SegmentationConfig()

    def _raw(self, rgb: NDArray[np.uint8]) -> NDArray[np.integer]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _working_max_pixels(self) -> int | None:
        return self.config.max_working_pixels

    def segment(self, image: ArrayLike) -> NDArray[np.int32]:
        """Label image (H, W) int32 with ids 1..N, N <= ``config.max_regions``.

        Parameters
        ----------
        image : array_like, shape (H, W, 3) | (H, W, 4) | (H, W)
            RGB, RGBA (alpha ignored) or gray; uint8 or float in [0, 1]. Not modified.

        Returns
        -------
        ndarray, shape (H, W), int32

        Raises
        ------
        InputError
            On an invalid image.
        """
        rgb = as_rgb_image(image)
        h, w = rgb.shape[:2]
        small = _working_image(rgb, self._working_max_pixels())
        raw = self._raw(small)
        min_size = int(math.ceil(self.config.min_region_fraction * small.shape[0] * small.shape[1]))
        labels = finalize_labels(
            raw, min_size=max(1, min_size), max_regions=self.config.max_regions, image=small
        )
        return upsample_labels(labels, h, w)


class SlicSegmenter(_WorkingResolutionSegmenter):
    """SLIC superpixels (``config.slic``); ``n_segments`` seeds (default ``max_regions``)."""

    name = "slic"

    def _raw(self, rgb: NDArray[np.uint8]) -> NDArray[np.integer]:
        sc = self.config.slic
        n = sc.n_segments if sc.n_segments is not None else self.config.max_regions
        if sc.backend == "numba":
            return slic_numba(rgb, n, sc.compactness, sc.iterations)
        if sc.backend == "opencv":
            return slic_opencv(rgb, n, sc.compactness, sc.iterations, sc.opencv_algorithm)
        return slic_skimage(rgb, n, sc.compactness, sc.iterations)


class FelzenszwalbSegmenter(_WorkingResolutionSegmenter):
    """Felzenszwalb-Huttenlocher graph segmentation (scikit-image), count bounded by merging."""

    name = "felzenszwalb"

    def _raw(self, rgb: NDArray[np.uint8]) -> NDArray[np.integer]:
        from skimage.segmentation import felzenszwalb

        fc = self.config.felzenszwalb
        min_size = max(1, int(math.ceil(self.config.min_region_fraction * rgb.shape[0] * rgb.shape[1])))
        return felzenszwalb(rgb, scale=fc.scale, sigma=fc.sigma, min_size=min_size, channel_axis=-1)


class SamSegmenter(_WorkingResolutionSegmenter):
    """Segment Anything automatic masks turned into a contract label image.

    Masks are painted largest first (smaller ones stay on top); uncovered pixels form regions
    of their own; then tiny regions are merged and the count bounded as for every segmenter.

    Parameters
    ----------
    config : SegmentationConfig, optional
    mask_generator : callable, optional
        ``generate(rgb) -> list of {"segmentation": (H, W) bool, ...}``. Default: loaded from
        ``config.sam`` (local checkpoint) on first use. Inject one to test or to reuse a model.

    Raises
    ------
    ConfigError, SamUnavailableError
        On first :meth:`segment` without an injected generator, if the checkpoint path is
        unset/missing or torch / segment-anything are not installed.
    """

    name = "sam"

    def __init__(self, config: SegmentationConfig | None = None, mask_generator: MaskGenerator | None = None) -> None:
        super().__init__(config)
        self._generator = mask_generator

    def _working_max_pixels(self) -> int | None:
        return None  # SAM resizes internally; masks come at the input resolution

    def _raw(self, rgb: NDArray[np.uint8]) -> NDArray[np.integer]:
        if self._generator is None:
            self._generator = load_sam_mask_generator(self.config.sam)
        records = self._generator(rgb)
        masks = sam_masks_to_arrays(records, rgb.shape[0], rgb.shape[1])
        return masks_to_labels(masks, rgb.shape[0], rgb.shape[1])


def make_segmenter(config: SegmentationConfig | None = None) -> Segmenter:
    """Build the segmenter selected by ``config.method`` ("slic" | "felzenszwalb" | "sam").

    Raises
    ------
    ConfigError
        On an unknown method.
    """
    config = config if config is not None else SegmentationConfig()
    if config.method == "slic":
        return SlicSegmenter(config)
    if config.method == "felzenszwalb":
        return FelzenszwalbSegmenter(config)
    if config.method == "sam":
        return SamSegmenter(config)
    raise ConfigError(f"segmentation.method: unknown segmenter {config.method!r}")  # pragma: no cover


def class_image_regions(class_ids: ArrayLike, config: SegmentationConfig | None = None) -> NDArray[np.int32]:
    """Regions of a true class image: its 4-connected components of one class each.

    The label image contract of this module holds: components smaller than
    ``config.min_region_fraction`` of the image are merged into a neighbour, and while there are
    more than ``config.max_regions`` the smallest is merged into the neighbour it shares the
    longest boundary with (those merged regions hold more than one class). Resolution is the
    class image's own (``max_working_pixels`` is not applied).

    Parameters
    ----------
    class_ids : array_like, shape (H, W), integer
        Class id per pixel (any integers, e.g. ``-1`` for sky); not modified.
    config : SegmentationConfig, optional
        Reads ``max_regions`` and ``min_region_fraction``.

    Returns
    -------
    ndarray, shape (H, W), int32
        Ids ``1..N``, ``N <= max_regions``.

    Raises
    ------
    InputError
        ``class_ids`` is not a non-empty 2-D integer array.
    """
    config = config if config is not None else SegmentationConfig()
    cls = np.asarray(class_ids)
    if cls.ndim != 2 or cls.size == 0:
        raise InputError(f"class_ids: expected a non-empty (H, W) class image, got shape {cls.shape}")
    if not np.issubdtype(cls.dtype, np.integer):
        raise InputError(f"class_ids: expected integer class ids, got dtype {cls.dtype}")
    min_size = int(math.ceil(config.min_region_fraction * cls.shape[0] * cls.shape[1]))
    return finalize_labels(cls.astype(np.int64), min_size=max(1, min_size), max_regions=config.max_regions)
