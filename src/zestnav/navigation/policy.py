"""Query policies: when an image is worth an oracle query.

The paper sends an image at every step while no query is in flight (:class:`EveryImagePolicy`).
:class:`InformationPolicy` sends one only when enough of the ground the camera sees is still
uncertain, i.e. lies on grid cells with fewer than ``count_threshold`` oracle answers — the count
is the map's epistemic uncertainty (DESIGN §3), so an image of well-observed ground adds little and
is skipped. "Enough" is measured over the image (the share of its depth points, i.e. of its
visible area, on uncertain cells; the default) or over the distinct grid cells those points hit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.navigation.config import QueryPolicyConfig

__all__ = ["QueryPolicy", "EveryImagePolicy", "InformationPolicy", "make_query_policy",
           "uncertain_ground_fraction", "QueryDecision"]


@dataclass(frozen=True)
class QueryDecision:
    """Outcome of a policy check: whether to query and the uncertain fraction seen (NaN if unused)."""

    query: bool
    uncertain_fraction: float = float("nan")


class QueryPolicy(Protocol):
    """Decides, for one captured image, whether to send it to the oracle."""

    def decide(
        self,
        time_s: float,
        *,
        in_flight: int,
        max_in_flight: int,
        last_query_time_s: float | None,
        grid: GridMap | None,
        ground_points_map: NDArray[np.float64],
        camera_xy: NDArray[np.float64],
    ) -> QueryDecision:
        """Return whether to query now."""
        ...


def uncertain_ground_fraction(
    grid: GridMap,
    ground_points_map: NDArray[np.float64],
    camera_xy: NDArray[np.float64],
    count_threshold: float,
    visible_range_m: float,
    weighting: str = "image",
) -> float:
    """Fraction of the visible ground whose grid count is low.

    With ``weighting="cells"`` every distinct grid cell hit by a visible point counts once;
    the many far cells that a depth image grazes in sparse stripes then dominate, and nearly every
    image reads as uncertain (0.9-1.0 in the simulator's episodes). With ``weighting="image"``
    every point counts once, so the fraction is the share of the image's visible area that shows
    uncertain ground (a depth image sampled at a fixed pixel stride); points outside the grid are
    uncertain (nothing is known there).

    Parameters
    ----------
    grid : GridMap
        Current grid; needs the ``count`` layer.
    ground_points_map : (N, 3) float
        Map-frame points seen in the image (e.g. depth pixels back-projected).
    camera_xy : (2,) float
        Camera position; points farther than ``visible_range_m`` are ignored.
    count_threshold : float
        A cell is uncertain while ``count < count_threshold``.
    visible_range_m : float
    weighting : {"cells", "image"}
        What one unit of the fraction is: a distinct grid cell, or a point (image area).

    Returns
    -------
    float
        In [0, 1]; 1.0 when no visible point lies inside the grid (nothing known: query).

    Raises
    ------
    InputError
        ``weighting`` is neither ``"cells"`` nor ``"image"`` (a ``ValueError``).
    """
    if weighting not in ("cells", "image"):
        raise InputError(f"weighting: expected 'cells' or 'image', got {weighting!r}")
    pts = np.asarray(ground_points_map, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if pts.shape[0] == 0:
        return 1.0
    d = np.hypot(pts[:, 0] - camera_xy[0], pts[:, 1] - camera_xy[1])
    pts = pts[d <= visible_range_m]
    if pts.shape[0] == 0:
        return 1.0
    inside = grid.contains_xy(pts[:, :2])
    if not inside.any():
        return 1.0
    iy, ix = grid.world_to_cell(pts[inside, :2])
    if weighting == "image":
        counts = np.asarray(grid["count"])[iy, ix]
        n_uncertain = int(np.count_nonzero(counts < count_threshold)) + int(np.count_nonzero(~inside))
        return n_uncertain / pts.shape[0]
    h, w = grid.shape
    cells = np.unique(iy.astype(np.int64) * w + ix.astype(np.int64))
    counts = np.asarray(grid["count"]).reshape(-1)[cells]
    return float(np.mean(counts < count_threshold))


class EveryImagePolicy:
    """The paper's policy: query each captured image while fewer than ``max_in_flight`` are in flight."""

    def decide(self, time_s, *, in_flight, max_in_flight, last_query_time_s, grid,
               ground_points_map, camera_xy) -> QueryDecision:  # noqa: D102
        return QueryDecision(query=in_flight < max_in_flight)


class InformationPolicy:
    """Query only when at least ``min_uncertain_fraction`` of the visible ground is uncertain.

    A safety net queries anyway when nothing was sent for ``max_interval_s``.
    """

    def __init__(self, config: QueryPolicyConfig) -> None:
        self.config = config

    def decide(self, time_s, *, in_flight, max_in_flight, last_query_time_s, grid,
               ground_points_map, camera_xy) -> QueryDecision:  # noqa: D102
        if in_flight >= max_in_flight:
            return QueryDecision(query=False)
        if grid is None or "count" not in grid:
            return QueryDecision(query=True, uncertain_fraction=1.0)
        frac = uncertain_ground_fraction(grid, ground_points_map, camera_xy, self.config.count_threshold,
                                         self.config.visible_range_m, weighting=self.config.weighting)
        due = last_query_time_s is None or (time_s - last_query_time_s) >= self.config.max_interval_s
        return QueryDecision(query=bool(frac >= self.config.min_uncertain_fraction or due),
                             uncertain_fraction=frac)


def make_query_policy(config: QueryPolicyConfig) -> QueryPolicy:
    """Build the policy named by ``config.kind``."""
    if config.kind == "information":
        return InformationPolicy(config)
    return EveryImagePolicy()
