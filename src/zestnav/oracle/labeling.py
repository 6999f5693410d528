"""Label one image end to end: segment, mark, ask the oracle, and draw the traversability overlay.

Used by ``zest label``; also a small public API for notebooks::

    result = label_image(rgb, make_segmenter(seg_cfg), oracle)
    overlay = traversability_overlay(rgb, result.labels, result.values)
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.oracle.types import Oracle, OracleAnswer, OracleRequest, as_rgb_u8

__all__ = ["LabelResult", "label_image", "combine_samples", "traversability_overlay", "traversability_colors"]


@dataclasses.dataclass(frozen=True, eq=False)
class LabelResult:
    """Outcome of :func:`label_image`.

    Attributes
    ----------
    labels : ndarray, (H, W) int32
        Region ids 1..N.
    marked : ndarray, (H, W, 3) uint8
        The marked image sent to the oracle.
    answers : list of OracleAnswer
        One per sample.
    values : ndarray, (N,) float
        Per-region mean over the samples' finite values (NaN where no sample gave one).
    anchors : ndarray, (N, 2) int
        (row, col) where each region's number is drawn.
    timings_s : dict
        ``segment``, ``marks``, ``query`` wall times.
    """

    labels: NDArray[np.int32]
    marked: NDArray[np.uint8]
    answers: list[OracleAnswer]
    values: NDArray[np.float64]
    anchors: NDArray[np.int64]
    timings_s: dict[str, float]

    @property
    def n_regions(self) -> int:
        """N."""
        return int(self.values.shape[0])


def combine_samples(answers: list[OracleAnswer], n_regions: int) -> NDArray[np.float64]:
    """Per-region mean of the samples' finite values; NaN where none has one."""
    if not answers:
        return np.full(n_regions, np.nan)
    stack = np.vstack([a.values for a in answers])
    finite = np.isfinite(stack)
    counts = finite.sum(axis=0)
    sums = np.where(finite, stack, 0.0).sum(axis=0)
    return np.divide(sums, counts, out=np.full(n_regions, np.nan), where=counts > 0)


def label_image(
    image: NDArray[np.uint8],
    segmenter: Any,
    oracle: Oracle,
    *,
    class_image: NDArray[np.integer] | None = None,
    request_id: str = "image",
    marks_config: Any = None,
) -> LabelResult:
    """Segment ``image``, draw the numbered marks, query ``oracle`` once.

    Parameters
    ----------
    image : ndarray, (H, W, 3|4) or (H, W) uint8
        The photo.
    segmenter : object with ``segment(image) -> labels``
        E.g. ``zestnav.perception.segmentation.make_segmenter(config)``.
    oracle : Oracle
        Backend.
    class_image : ndarray, (H, W) int, optional
        Ground-truth classes (for the simulated oracle).
    request_id : str
        Passed to the request.
    marks_config : MarksConfig, optional
        For :func:`zestnav.perception.marks.draw_marks`.

    Raises
    ------
    InputError
        Bad image, or a class image of another size.
    OracleError
        From the backend (not configured, failed, replay miss).
    """
    from zestnav.perception.marks import draw_marks, region_anchor_points

    rgb = as_rgb_u8(image)
    if class_image is not None and np.asarray(class_image).shape != rgb.shape[:2]:
        raise InputError(
            f"class_image: shape {np.asarray(class_image).shape} does not match the image {rgb.shape[:2]}"
        )
    t0 = time.perf_counter()
    labels = np.asarray(segmenter.segment(rgb), dtype=np.int32)
    t1 = time.perf_counter()
    n = int(labels.max())
    if n < 1:
        raise InputError("segmenter produced no region")
    anchors = region_anchor_points(labels)
    marked = draw_marks(rgb, labels, config=marks_config, anchors=anchors)
    t2 = time.perf_counter()
    request = OracleRequest(image=marked, labels=labels, n_regions=n, class_image=class_image, request_id=request_id)
    answers = list(oracle.query(request))
    t3 = time.perf_counter()
    return LabelResult(
        labels=labels, marked=marked, answers=answers, values=combine_samples(answers, n),
        anchors=np.asarray(anchors, dtype=np.int64), timings_s={"segment": t1 - t0, "marks": t2 - t1, "query": t3 - t2},
    )


def traversability_colors(values: NDArray[np.floating]) -> NDArray[np.uint8]:
    """RGB colour per value: red (0, impassable) -> yellow -> green (1); NaN grey. (N, 3) uint8."""
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v)
    t = np.clip(np.where(finite, v, 0.0), 0.0, 1.0)
    r = np.where(t < 0.5, 1.0, 2.0 * (1.0 - t))
    g = np.where(t < 0.5, 2.0 * t, 1.0)
    rgb = np.stack([r * 215 + 25, g * 190 + 25, np.full_like(t, 40.0)], axis=-1)
    rgb[~finite] = (128, 128, 128)
    return np.clip(np.round(rgb), 0, 255).astype(np.uint8)


def traversability_overlay(
    image: NDArray[np.uint8],
    labels: NDArray[np.integer],
    values: NDArray[np.floating],
    *,
    alpha: float = 0.55,
    legend: bool = True,
) -> NDArray[np.uint8]:
    """The image with each region tinted by its traversability (and a colour-bar legend).

    Parameters
    ----------
    image : ndarray, (H, W, 3|4) or (H, W) uint8
    labels : ndarray, (H, W) int
        Ids 1..N (0 untinted).
    values : ndarray, (N,)
        Traversability per region (NaN drawn grey: no answer).
    alpha : float
        Tint opacity in [0, 1].
    legend : bool
        Append a 0..1 colour bar below the image.

    Returns
    -------
    ndarray, (H + legend height, W, 3) uint8

    Raises
    ------
    InputError
        Shape mismatch or labels outside 0..N.
    """
    rgb = as_rgb_u8(image)
    lab = np.asarray(labels)
    vals = np.asarray(values, dtype=np.float64).ravel()
    if lab.shape != rgb.shape[:2]:
        raise InputError(f"labels: shape {lab.shape} does not match the image {rgb.shape[:2]}")
    if lab.size and (lab.min() < 0 or lab.max() > vals.size):
        raise InputError(f"labels: ids must lie in 0..{vals.size}")
    if not 0.0 <= alpha <= 1.0:
        raise InputError(f"alpha: expected a value in [0, 1], got {alpha}")
    lut = np.vstack([np.zeros((1, 3), np.uint8), traversability_colors(vals)])
    tint = lut[lab]
    mask = (lab > 0)[:, :, None]
    out = np.where(mask, (1 - alpha) * rgb + alpha * tint, rgb)
    out = np.clip(np.round(out), 0, 255).astype(np.uint8)
    # region borders in dark grey so the regions stay readable
    border = np.zeros(lab.shape, bool)
    border[:, 1:] |= lab[:, 1:] != lab[:, :-1]
    border[1:, :] |= lab[1:, :] != lab[:-1, :]
    out[border] = (40, 40, 40)
    if not legend:
        return out
    h, w = out.shape[:2]
    bar_h = max(16, h // 20)
    ramp = traversability_colors(np.linspace(0.0, 1.0, w))
    bar = np.repeat(ramp[None, :, :], bar_h, axis=0)
    scale = max(0.35, bar_h / 40.0)
    thick = max(1, int(round(scale * 2)))
    y = int(bar_h * 0.75)
    for text, x in (("0 impassable", 4), ("no answer: grey", w // 2 - int(60 * scale)), ("1", w - int(18 * scale) - 4)):
        cv2.putText(bar, text, (max(0, x), y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), thick, cv2.LINE_AA)
    return np.vstack([out, bar])
