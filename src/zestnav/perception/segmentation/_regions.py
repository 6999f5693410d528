"""Label-image post-processing shared by every segmenter.

Raw segmenter output (any integer labels, possibly disconnected, with slivers) becomes the
contract label image: 4-connected regions with ids ``1..N`` numbered in raster order of their
first pixel. Fragments smaller than ``min_size`` pixels are first absorbed into a neighbour in
one linear pass (SLIC's connectivity enforcement); any region still smaller than ``min_size``
is merged into the neighbour it shares the longest boundary with; then, while there are more
than ``max_regions``, the smallest region is merged into its neighbour of most similar mean
colour (longest boundary when no colours are given).
"""

from __future__ import annotations

import heapq

import cv2
import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["finalize_labels", "upsample_labels", "connected_components", "masks_to_labels"]


@numba.njit(cache=True)
def _connected_components(raw: np.ndarray, min_size: int) -> tuple[np.ndarray, int]:  # pragma: no cover - jitted
    """4-connected components of equal values; ids 1..n in raster order of first pixel.

    A component with fewer than ``min_size`` pixels is absorbed into the component that holds
    the pixel left of (or above) its first pixel, if any: the connectivity enforcement of the
    SLIC reference code (Achanta et al. 2012), linear in the number of pixels.
    """
    h, w = raw.shape
    out = np.zeros((h, w), dtype=np.int32)
    stack = np.empty(h * w, dtype=np.int64)
    n = 0
    for y0 in range(h):
        for x0 in range(w):
            if out[y0, x0] != 0:
                continue
            adj = 0
            if x0 > 0:
                adj = out[y0, x0 - 1]
            elif y0 > 0:
                adj = out[y0 - 1, x0]
            n += 1
            v = raw[y0, x0]
            out[y0, x0] = n
            top = 0
            stack[top] = y0 * w + x0
            top += 1
            count = 0
            while top > 0:
                top -= 1
                p = stack[top]
                count += 1
                y = p // w
                x = p - y * w
                if y > 0 and out[y - 1, x] == 0 and raw[y - 1, x] == v:
                    out[y - 1, x] = n
                    stack[top] = p - w
                    top += 1
                if y < h - 1 and out[y + 1, x] == 0 and raw[y + 1, x] == v:
                    out[y + 1, x] = n
                    stack[top] = p + w
                    top += 1
                if x > 0 and out[y, x - 1] == 0 and raw[y, x - 1] == v:
                    out[y, x - 1] = n
                    stack[top] = p - 1
                    top += 1
                if x < w - 1 and out[y, x + 1] == 0 and raw[y, x + 1] == v:
                    out[y, x + 1] = n
                    stack[top] = p + 1
                    top += 1
            if count < min_size and adj > 0:
                # absorb: re-flood this component with the neighbour's id
                top = 0
                stack[top] = y0 * w + x0
                top += 1
                out[y0, x0] = adj
                while top > 0:
                    top -= 1
                    p = stack[top]
                    y = p // w
                    x = p - y * w
                    if y > 0 and out[y - 1, x] == n:
                        out[y - 1, x] = adj
                        stack[top] = p - w
                        top += 1
                    if y < h - 1 and out[y + 1, x] == n:
                        out[y + 1, x] = adj
                        stack[top] = p + w
                        top += 1
                    if x > 0 and out[y, x - 1] == n:
                        out[y, x - 1] = adj
                        stack[top] = p - 1
                        top += 1
                    if x < w - 1 and out[y, x + 1] == n:
                        out[y, x + 1] = adj
                        stack[top] = p + 1
                        top += 1
                n -= 1
    return out, n


@numba.njit(cache=True)
def _apply_lut_first_appearance(labels: np.ndarray, lut: np.ndarray) -> tuple[np.ndarray, int]:  # pragma: no cover
    """Map ``labels`` through ``lut`` and renumber the results 1..m by first raster appearance."""
    h, w = labels.shape
    new_id = np.zeros(lut.shape[0], dtype=np.int32)
    out = np.empty((h, w), dtype=np.int32)
    m = 0
    for y in range(h):
        for x in range(w):
            r = lut[labels[y, x]]
            if new_id[r] == 0:
                m += 1
                new_id[r] = m
            out[y, x] = new_id[r]
    return out, m


def connected_components(raw: NDArray[np.integer], min_size: int = 1) -> tuple[NDArray[np.int32], int]:
    """4-connected components of equal values of ``raw`` (H, W): ``(labels 1..n, n)``.

    Components smaller than ``min_size`` pixels are absorbed into the neighbouring component
    that contains the pixel left of (or else above) their first pixel in raster order.
    """
    return _connected_components(np.ascontiguousarray(raw), int(min_size))


@numba.njit(cache=True)
def _dense_adjacency(labels: np.ndarray, n: int) -> np.ndarray:  # pragma: no cover - jitted
    """(n+1, n+1) int64 shared 4-neighbour boundary lengths (symmetric), one pass."""
    h, w = labels.shape
    adj = np.zeros((n + 1, n + 1), dtype=np.int64)
    for y in range(h):
        for x in range(w):
            r = labels[y, x]
            if x + 1 < w:
                q = labels[y, x + 1]
                if q != r:
                    adj[r, q] += 1
                    adj[q, r] += 1
            if y + 1 < h:
                q = labels[y + 1, x]
                if q != r:
                    adj[r, q] += 1
                    adj[q, r] += 1
    return adj


@numba.njit(cache=True)
def _sizes_and_colour_sums(labels: np.ndarray, n: int,
                           img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    h, w = labels.shape
    sizes = np.zeros(n + 1, dtype=np.int64)
    csum = np.zeros((n + 1, 3), dtype=np.float64)
    for y in range(h):
        for x in range(w):
            r = labels[y, x]
            sizes[r] += 1
            for c in range(3):
                csum[r, c] += img[y, x, c]
    return sizes, csum


_DENSE_ADJACENCY_MAX = 1024


def _adjacency(labels: NDArray[np.int32], n: int) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Undirected 4-neighbour region adjacency: arrays (a, b, shared boundary length), a < b."""
    left, right = labels[:, :-1].ravel(), labels[:, 1:].ravel()
    up, down = labels[:-1, :].ravel(), labels[1:, :].ravel()
    a = np.concatenate([left, up]).astype(np.int64)
    b = np.concatenate([right, down]).astype(np.int64)
    diff = a != b
    a, b = a[diff], b[diff]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys = lo * (n + 1) + hi
    uniq, counts = np.unique(keys, return_counts=True)
    return uniq // (n + 1), uniq % (n + 1), counts.astype(np.int64)


def finalize_labels(
    raw: NDArray[np.integer],
    *,
    min_size: int,
    max_regions: int,
    image: NDArray[np.uint8] | None = None,
) -> NDArray[np.int32]:
    """Turn a raw label image into the contract label image.

    Parameters
    ----------
    raw : ndarray, shape (H, W), integer
        Any labelling (equal value = same segment); not modified.
    min_size : int
        Regions with fewer pixels are merged away: fragments are first absorbed into the
        neighbour left of (or above) their first pixel, what remains below the size is merged
        into the neighbour sharing the longest boundary.
    max_regions : int
        Upper bound on the number of regions (>= 1).
    image : ndarray, shape (H, W, 3), uint8, optional
        Colours used to choose the merge partner when reducing the count (most similar mean
        colour among the neighbours); without it, the longest boundary decides.

    Returns
    -------
    ndarray, shape (H, W), int32
        Connected regions with ids 1..N, N <= max_regions, numbered in raster order.
    """
    comp, n = connected_components(raw, min_size)
    if n <= 1:
        return comp
    if image is not None:
        sizes, csum = _sizes_and_colour_sums(comp, n, np.ascontiguousarray(image))
    else:
        sizes, csum = np.bincount(comp.ravel(), minlength=n + 1).astype(np.int64), None
    if n <= _DENSE_ADJACENCY_MAX:
        dense = _dense_adjacency(comp, n)
        a, b = np.nonzero(np.triu(dense, 1))
        length = dense[a, b]
    else:
        a, b, length = _adjacency(comp, n)
    nbrs: list[dict[int, int]] = [dict() for _ in range(n + 1)]
    for ai, bi, li in zip(a.tolist(), b.tolist(), length.tolist()):
        nbrs[ai][bi] = li
        nbrs[bi][ai] = li
    parent = np.arange(n + 1, dtype=np.int64)
    alive = n
    heap = [(int(sizes[i]), i) for i in range(1, n + 1)]
    heapq.heapify(heap)
    while heap and alive > 1:
        size, r = heapq.heappop(heap)
        if parent[r] != r or size != sizes[r]:
            continue  # stale entry
        tiny = size < min_size
        if not tiny and alive <= max_regions:
            break
        cand = nbrs[r]
        if not cand:  # isolated (cannot happen for a connected image); skip
            continue
        if tiny or csum is None:
            target = max(cand.items(), key=lambda kv: (kv[1], -kv[0]))[0]
        else:
            mean_r = csum[r] / sizes[r]
            target = min(
                cand, key=lambda q: (float(np.sum((csum[q] / sizes[q] - mean_r) ** 2)), -cand[q], q)
            )
        # merge r into target
        parent[r] = target
        sizes[target] += sizes[r]
        if csum is not None:
            csum[target] += csum[r]
        del nbrs[target][r]
        for q, li in cand.items():
            if q == target:
                continue
            del nbrs[q][r]
            nbrs[target][q] = nbrs[target].get(q, 0) + li
            nbrs[q][target] = nbrs[target][q]
        nbrs[r] = {}
        alive -= 1
        heapq.heappush(heap, (int(sizes[target]), target))
    # resolve union chains
    root = parent.copy()
    for i in range(n + 1):
        j = i
        while root[j] != j:
            j = root[j]
        root[i] = j
    out, _ = _apply_lut_first_appearance(comp, root.astype(np.int32))
    return out


def upsample_labels(labels: NDArray[np.int32], height: int, width: int) -> NDArray[np.int32]:
    """Nearest-neighbour upsampling of a label image to (height, width) >= its shape.

    Output pixel (i, j) takes source pixel (floor(i h / height), floor(j w / width)); when
    enlarging, every source pixel maps to a non-empty rectangle of output pixels, so ids stay
    contiguous and regions stay connected. (``cv2.resize`` with ``INTER_NEAREST`` computes
    exactly this mapping, 3x faster than numpy indexing; a test checks the equality.)
    """
    h, w = labels.shape
    if (h, w) == (height, width):
        return labels
    if height < h or width < w:
        raise ValueError(f"upsample_labels: target {(height, width)} is smaller than {(h, w)}")
    return cv2.resize(np.ascontiguousarray(labels, dtype=np.int32), (width, height), interpolation=cv2.INTER_NEAREST)


def upsample_labels_reference(labels: NDArray[np.int32], height: int, width: int) -> NDArray[np.int32]:
    """Numpy version of :func:`upsample_labels` (the definition; used by the tests)."""
    h, w = labels.shape
    rows = (np.arange(height, dtype=np.int64) * h) // height
    cols = (np.arange(width, dtype=np.int64) * w) // width
    return np.ascontiguousarray(labels[rows[:, None], cols[None, :]])


def masks_to_labels(masks: list[NDArray[np.bool_]], height: int, width: int) -> NDArray[np.int32]:
    """Paint binary masks (largest first, so smaller masks stay on top) into a raw label image.

    Pixels covered by no mask get label 0 (their connected pieces become regions of their own
    in :func:`finalize_labels`).
    """
    raw = np.zeros((height, width), dtype=np.int32)
    order = sorted(range(len(masks)), key=lambda i: -int(np.count_nonzero(masks[i])))
    for k, i in enumerate(order, start=1):
        raw[masks[i]] = k
    return raw
