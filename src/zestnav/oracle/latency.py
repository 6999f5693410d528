"""Latency model of the simulated oracle, latency statistics and the latency histogram figure.

The paper ("Latency Analysis", Fig. latency) reports for GPT-4o that most queries take about
1-2.5 s, with occasional outliers up to 5 s. The simulated oracle draws its latency from a
two-component mixture chosen to match that description:

* body (probability ``1 - p_out``): lognormal with median ``latency_median_s`` (1.6 s) and
  log-sigma ``latency_sigma`` (0.28), so about 87 % of the body lies in [1, 2.5] s;
* outliers (probability ``p_out`` = 0.05): uniform on ``latency_outlier_range_s`` (2.5-5 s);

and clips the result to ``[latency_min_s, latency_max_s]`` = [0.3, 5] s. With the defaults
about 83 % of all draws fall in [1, 2.5] s and none exceeds 5 s
(``benchmarks/bench_oracle.py`` prints the measured shares).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.oracle.config import SimOracleConfig

__all__ = ["sample_latencies", "latency_stats", "plot_latency_histogram"]


def sample_latencies(n: int, rng: np.random.Generator, config: SimOracleConfig | None = None) -> NDArray[np.float64]:
    """Draw ``n`` latencies (seconds) from the simulated oracle's latency model.

    Parameters
    ----------
    n : int
        Number of draws (>= 0).
    rng : numpy.random.Generator
        Random source (the caller seeds it).
    config : SimOracleConfig, optional
        Mixture parameters (defaults match the paper's histogram, see the module docstring).

    Returns
    -------
    ndarray, (n,) float64
        Latencies in ``[latency_min_s, latency_max_s]``.

    Raises
    ------
    InputError
        ``n`` < 0 or an inconsistent outlier range.
    """
    cfg = config or SimOracleConfig()
    if n < 0:
        raise InputError(f"n: expected >= 0, got {n}")
    lo, hi = cfg.latency_outlier_range_s
    if hi < lo:
        raise InputError(f"sim.latency_outlier_range_s: upper {hi} < lower {lo}")
    body = np.exp(rng.normal(np.log(cfg.latency_median_s), cfg.latency_sigma, size=n))
    outlier = rng.random(n) < cfg.latency_outlier_prob
    tail = rng.uniform(lo, hi, size=n)
    lat = np.where(outlier, tail, body)
    return np.clip(lat, cfg.latency_min_s, max(cfg.latency_max_s, cfg.latency_min_s))


def latency_stats(latencies_s: Sequence[float] | NDArray[np.floating]) -> dict[str, float | int]:
    """Summary statistics of latencies (seconds); NaN entries are ignored.

    Returns
    -------
    dict
        ``n``, ``mean_s``, ``std_s``, ``min_s``, ``p50_s``, ``p90_s``, ``p95_s``, ``p99_s``,
        ``max_s`` and ``share_1_to_2p5_s`` (fraction in [1, 2.5] s, the paper's "majority").
        With no finite latency every float is NaN and ``n`` is 0.
    """
    arr = np.asarray(latencies_s, dtype=np.float64).ravel()
    arr = arr[np.isfinite(arr)]
    keys = ("mean_s", "std_s", "min_s", "p50_s", "p90_s", "p95_s", "p99_s", "max_s", "share_1_to_2p5_s")
    if arr.size == 0:
        return {"n": 0, **{k: float("nan") for k in keys}}
    p50, p90, p95, p99 = np.percentile(arr, [50, 90, 95, 99])
    return {
        "n": int(arr.size),
        "mean_s": float(arr.mean()),
        "std_s": float(arr.std()),
        "min_s": float(arr.min()),
        "p50_s": float(p50),
        "p90_s": float(p90),
        "p95_s": float(p95),
        "p99_s": float(p99),
        "max_s": float(arr.max()),
        "share_1_to_2p5_s": float(((arr >= 1.0) & (arr <= 2.5)).mean()),
    }


def plot_latency_histogram(
    latencies_s: Sequence[float] | NDArray[np.floating],
    path: str | os.PathLike[str],
    *,
    title: str = "Histogram of latency",
    bin_width_s: float = 0.25,
) -> None:
    """Write a latency histogram PNG like the paper's Fig. latency (matplotlib, Agg backend).

    Parameters
    ----------
    latencies_s : array_like
        Latencies in seconds (NaN ignored).
    path : path-like
        PNG file written atomically.
    title : str
        Figure title.
    bin_width_s : float
        Histogram bin width, seconds (> 0).

    Raises
    ------
    InputError
        ``bin_width_s`` <= 0.
    """
    import io

    from matplotlib.figure import Figure  # no pyplot: no global backend state is touched

    from zestnav.io import atomic_write_bytes

    if not bin_width_s > 0:
        raise InputError(f"bin_width_s: expected > 0, got {bin_width_s}")
    arr = np.asarray(latencies_s, dtype=np.float64).ravel()
    arr = arr[np.isfinite(arr)]
    fig = Figure(figsize=(5.0, 3.2), dpi=120)
    ax = fig.add_subplot(1, 1, 1)
    top = max(5.0, float(arr.max()) if arr.size else 5.0)
    bins = np.arange(0.0, top + bin_width_s, bin_width_s)
    ax.hist(arr, bins=bins, color="#4C72B0", edgecolor="white")
    stats = latency_stats(arr)
    if arr.size:
        ax.axvline(stats["p50_s"], color="#C44E52", linestyle="--", linewidth=1.2,
                   label=f"median {stats['p50_s']:.2f} s")
        ax.legend(loc="upper right", frameon=False)
    ax.set_xlabel("Latency (s)")
    ax.set_ylabel("Number of queries")
    ax.set_title(f"{title} (n={stats['n']})")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())
