"""Simulated oracle: answers from ground-truth classes, with a configurable error model.

For the simulator, where each pixel's terrain class is known. Each region's answer is drawn
from its majority class's ``(mean, std)`` with extra noise, bias, missing values and
malformed answers, written as TEXT in the shapes real models use (bare list, code fence,
prose, numbered lines) and read back through the same :func:`parse_traversability` as the
real backend, so the whole text path is exercised. The latency is a draw from
:func:`zestnav.oracle.latency.sample_latencies`; the oracle does not sleep (unless asked):
:class:`~zestnav.oracle.AsyncOracle` with ``clock="sim"`` makes the answer available at capture
time + latency.

Determinism: the random stream of a request is seeded by ``(seed, request_id, sample_index)``,
so the same request id gives the same answer regardless of call order or threads.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.oracle.config import OracleConfig
from zestnav.oracle.latency import sample_latencies
from zestnav.oracle.types import OracleAnswer, OracleRequest, answer_from_text

__all__ = ["SimulatedOracle", "region_class_stats", "region_truth"]


def region_class_stats(
    labels: NDArray[np.integer], class_image: NDArray[np.integer], n_regions: int
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Per-region class histogram of a class-label image.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Region ids 0..n_regions (0 = no region, ignored).
    class_image : ndarray, (H, W) int
        Ground-truth class id of every pixel.
    n_regions : int
        N.

    Returns
    -------
    majority : ndarray, (N,) int64
        Majority class of region i+1 at index i (-1 for a region with no pixel).
    majority_share : ndarray, (N,) float64
        Share of the region's pixels in its majority class (0 for empty regions).
    classes : ndarray, (K,) int64
        The distinct class ids present.
    shares : ndarray, (N, K) float64
        Share of each class in each region (rows of empty regions are 0).

    Raises
    ------
    InputError
        Shapes differ, or labels are outside 0..N.
    """
    labels = np.asarray(labels)
    class_image = np.asarray(class_image)
    if labels.shape != class_image.shape or labels.ndim != 2:
        raise InputError(f"class_image: shape {class_image.shape} does not match labels {labels.shape}")
    if labels.size and (labels.min() < 0 or labels.max() > n_regions):
        raise InputError(f"labels: ids must lie in 0..{n_regions}")
    flat = class_image.ravel()
    lo, hi = (int(flat.min()), int(flat.max())) if flat.size else (0, -1)
    if lo >= 0 and hi < 4096:  # small non-negative ids: one bincount, no sort
        k_all = hi + 1
        counts_all = np.bincount(
            labels.ravel().astype(np.int64) * k_all + flat, minlength=(n_regions + 1) * k_all
        ).reshape(n_regions + 1, k_all)
        present = np.flatnonzero(counts_all.sum(axis=0))
        classes = present.astype(np.int64)
        counts = counts_all[1:, present].astype(np.float64)
    else:
        classes, cls_idx = np.unique(flat, return_inverse=True)
        kk = classes.size
        counts = np.bincount(labels.ravel().astype(np.int64) * kk + cls_idx.ravel(), minlength=(n_regions + 1) * kk)
        counts = counts.reshape(n_regions + 1, kk)[1:].astype(np.float64)
    k = classes.size
    totals = counts.sum(axis=1)
    shares = np.divide(counts, totals[:, None], out=np.zeros_like(counts), where=totals[:, None] > 0)
    best = counts.argmax(axis=1) if k else np.zeros(n_regions, dtype=np.int64)
    majority = np.where(totals > 0, classes[best] if k else -1, -1).astype(np.int64)
    majority_share = shares[np.arange(n_regions), best] if k else np.zeros(n_regions)
    return majority, majority_share, classes.astype(np.int64), shares


def region_truth(
    labels: NDArray[np.integer],
    class_image: NDArray[np.integer],
    n_regions: int,
    class_traversability: Mapping[int, tuple[float, float]],
    min_region_fraction: float = 0.5,
    class_bias: Mapping[int, float] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Ground-truth (mean, std, bias) of every region.

    A region takes its majority class's ``(mean, std)`` when that class covers at least
    ``min_region_fraction`` of its pixels of known class; otherwise the pixel-weighted mixture
    of its known classes (mean of means, std of the mixture). Classes absent from
    ``class_traversability`` are unknown and ignored; a region with no known class gets NaN.

    Returns
    -------
    mean, std, bias : ndarray, (N,) float64
        NaN mean/std for regions with no known class; bias is the matching per-class offset.
    """
    _, _, classes, shares = region_class_stats(labels, class_image, n_regions)
    bias_map = dict(class_bias or {})
    known = np.array([int(c) in class_traversability for c in classes], dtype=bool)
    mu_c = np.array([class_traversability[int(c)][0] if kn else 0.0 for c, kn in zip(classes, known)])
    sd_c = np.array([class_traversability[int(c)][1] if kn else 0.0 for c, kn in zip(classes, known)])
    b_c = np.array([float(bias_map.get(int(c), 0.0)) for c in classes])
    w = shares * known[None, :]
    wsum = w.sum(axis=1)
    mean = np.full(n_regions, np.nan)
    std = np.full(n_regions, np.nan)
    bias = np.zeros(n_regions)
    has = wsum > 0
    if not has.any():
        return mean, std, bias
    wn = np.divide(w, wsum[:, None], out=np.zeros_like(w), where=wsum[:, None] > 0)
    top = wn.argmax(axis=1)
    top_share = wn[np.arange(n_regions), top]
    pure = has & (top_share >= min_region_fraction)
    mix = has & ~pure
    mean[pure] = mu_c[top[pure]]
    std[pure] = sd_c[top[pure]]
    bias[pure] = b_c[top[pure]]
    if mix.any():
        m = wn[mix] @ mu_c
        second = wn[mix] @ (sd_c**2 + mu_c**2)
        mean[mix] = m
        std[mix] = np.sqrt(np.maximum(second - m**2, 0.0))
        bias[mix] = wn[mix] @ b_c
    return mean, std, bias


def _stream_seed(seed: int, request_id: str, sample_index: int) -> list[int]:
    digest = hashlib.blake2b(request_id.encode("utf-8", "surrogatepass"), digest_size=8).digest()
    return [int(seed) & 0xFFFFFFFF, int.from_bytes(digest[:4], "little"),
            int.from_bytes(digest[4:], "little"), int(sample_index)]


def _fmt(v: float, decimals: int) -> str:
    return "None" if not np.isfinite(v) else f"{v:.{decimals}f}"


def _write_answer(values: NDArray[np.float64], rng: np.random.Generator, decimals: int) -> str:
    """Well-formed answer text in one of the shapes real models use."""
    items = [_fmt(v, decimals) for v in values]
    listing = "[" + ", ".join(items) + "]"
    style = rng.choice(4, p=[0.55, 0.2, 0.15, 0.1])
    if style == 0:
        return listing
    if style == 1:
        return f"```python\n{listing}\n```"
    if style == 2:
        return (
            "Based on the visible terrain and the robot's clearance, here are my estimates:\n\n"
            f"{listing}\n\nRegions with low values look risky for this robot."
        )
    lines = [f"Region {i + 1}: {('N/A' if it == 'None' else it)}" for i, it in enumerate(items)]
    return "\n".join(lines)


def _write_malformed(values: NDArray[np.float64], rng: np.random.Generator, decimals: int) -> str:
    """A malformed answer: refusal, truncated list, wrong length, no list or words."""
    items = [_fmt(v, decimals) for v in values]
    kind = rng.integers(5)
    if kind == 0:
        return "I'm sorry, but I can't determine the traversability of these regions from this image."
    if kind == 1:  # cut off mid-list (max_tokens hit)
        cut = max(1, len(items) // 2)
        return "[" + ", ".join(items[:cut]) + ","
    if kind == 2 and len(items) > 1:  # wrong length
        drop = int(rng.integers(len(items)))
        return "[" + ", ".join(items[:drop] + items[drop + 1:]) + "]"
    if kind == 3:
        return "The image shows grass on the left, a path in the middle and trees on the right."
    return "[" + ", ".join("high" if (v != "None" and float(v) > 0.5) else "low" for v in items) + "]"


class SimulatedOracle:
    """Oracle that answers from ground-truth classes (for the simulator).

    Parameters
    ----------
    class_traversability : Mapping[int, tuple[float, float]]
        Class id -> (mean, std) of its traversability in [0, 1] (e.g.
        ``World.class_traversability()``). Classes missing here are unknown: regions made of
        them get no value.
    config : OracleConfig, optional
        ``config.sim`` holds the error and latency model, ``config.samples_per_query`` the
        number of samples and ``config.parse_policy`` how the text is read back.
    seed : int
        Base seed; with the request id and sample index it seeds every draw.
    sleep : bool
        If True, :meth:`query` really sleeps for the drawn latency (for wall-clock demos).
        The default reports ``latency_s`` without sleeping.

    Raises
    ------
    InputError
        A mean or std outside [0, 1] / negative, or a non-int class id.
    """

    def __init__(
        self,
        class_traversability: Mapping[int, tuple[float, float]],
        config: OracleConfig | None = None,
        seed: int = 0,
        *,
        sleep: bool = False,
    ) -> None:
        table: dict[int, tuple[float, float]] = {}
        for key, val in dict(class_traversability).items():
            if isinstance(key, bool) or not isinstance(key, int | np.integer):
                raise InputError(f"class_traversability: class ids must be ints, got {key!r}")
            try:
                mean, std = (float(x) for x in val)
            except (TypeError, ValueError):
                raise InputError(f"class_traversability[{key}]: expected (mean, std), got {val!r}") from None
            if not (0.0 <= mean <= 1.0) or not (std >= 0.0) or not np.isfinite(std):
                raise InputError(
                    f"class_traversability[{key}]: mean must be in [0, 1] and std >= 0, got ({mean}, {std})"
                )
            table[int(key)] = (mean, std)
        self._table = table
        self._config = config or OracleConfig()
        self._seed = int(seed)
        self._sleep = bool(sleep)

    @property
    def name(self) -> str:
        """``"sim"``."""
        return "sim"

    @property
    def config(self) -> OracleConfig:
        """The oracle configuration."""
        return self._config

    @property
    def class_traversability(self) -> dict[int, tuple[float, float]]:
        """A copy of the class table."""
        return dict(self._table)

    def cache_fingerprint(self, request: OracleRequest) -> dict[str, Any]:
        """What determines this oracle's answers to ``request`` (for the on-disk cache)."""
        if request.class_image is None:
            raise InputError("SimulatedOracle needs request.class_image (ground-truth class ids)")
        h = hashlib.sha256()
        for arr in (request.labels, request.class_image):
            h.update(np.ascontiguousarray(arr).tobytes())
            h.update(repr(arr.shape).encode())
        return {
            "backend": "sim",
            "seed": self._seed,
            "request_id": request.request_id,
            "n_regions": request.n_regions,
            "classes": sorted([k, *v] for k, v in self._table.items()),
            "sim": self._config.sim.model_dump(mode="json"),
            "parse_policy": self._config.parse_policy,
            "arrays_sha256": h.hexdigest(),
        }

    @property
    def samples_per_query(self) -> int:
        """Answers per request."""
        return self._config.samples_per_query

    def query(self, request: OracleRequest) -> list[OracleAnswer]:
        """Answer ``request`` with ``samples_per_query`` simulated samples.

        Raises
        ------
        InputError
            ``request.class_image`` is None.
        """
        if request.class_image is None:
            raise InputError(
                "SimulatedOracle needs request.class_image (ground-truth class ids per pixel); "
                "it cannot rate a real photo"
            )
        cfg = self._config.sim
        n = request.n_regions
        mean, std, cbias = region_truth(
            request.labels, request.class_image, n, self._table, cfg.min_region_fraction, cfg.class_bias
        )
        strict = self._config.parse_policy == "strict"
        answers = []
        for k in range(self._config.samples_per_query):
            rng = np.random.default_rng(_stream_seed(self._seed, request.request_id, k))
            latency = float(sample_latencies(1, rng, cfg)[0])
            offset = rng.normal(0.0, cfg.image_noise_std) if cfg.image_noise_std > 0 else 0.0
            z1 = rng.standard_normal(n)
            z2 = rng.standard_normal(n)
            raw = mean + cfg.bias + cbias + offset + np.nan_to_num(std) * z1 + cfg.noise_std * z2
            vals = np.clip(raw, 0.0, 1.0)
            vals[~np.isfinite(mean)] = np.nan
            missing = rng.random(n) < cfg.missing_prob
            vals[missing] = np.nan
            vals = np.round(vals, cfg.decimals)
            if rng.random() < cfg.malformed_prob:
                text = _write_malformed(vals, rng, cfg.decimals)
            else:
                text = _write_answer(vals, rng, cfg.decimals)
            answers.append(answer_from_text(text, n, strict, "sim", latency, k))
            if self._sleep:
                time.sleep(latency)
        return answers
