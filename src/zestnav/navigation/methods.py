"""The navigation methods compared by ``zest bench nav`` (ZeST, baselines, ablations).

A method is a small frozen description that :class:`~zestnav.navigation.ZestNavigator` reads:
which grid it plans on, whether and how oracle answers are fused, and which planner or
controller term is switched off. All methods share the same planner (RRT*) and controller
(MPPI), so that differences come from what the grid knows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from zestnav.errors import InputError

__all__ = ["MethodSpec", "METHODS", "get_method", "method_names"]


@dataclass(frozen=True)
class MethodSpec:
    """What one navigation method does differently.

    Attributes
    ----------
    name : str
        Name used on the command line and in result tables.
    grid : {"zest", "geometric", "ground_truth", "convoi"}
        ``zest``: the voxel map's occupancy plus NIG/CVaR layers; ``geometric``: LiDAR
        occupancy and height only (CVaR = 1, counts saturated, so neither the planner's
        count cost nor the controller's slow-down acts); ``ground_truth``: the world's true
        traversability grid (upper bound); ``convoi``: the geometric grid, with the
        reference path chosen by the oracle among candidate paths drawn on the image.
    fusion : {"nig", "last_value", "none"}
        How oracle values enter the grid: NIG posterior and CVaR (the paper), the last value
        seen in the cell instead of the posterior (ablation), or not at all.
    count_cost : bool
        ``False`` sets the planner's count weight w2 to 0 (ablation).
    speed_conditioning : bool
        ``False`` removes the controller's count-conditioned slow-down (ablation).
    masks : {"segmenter", "ground_truth"}
        Where the numbered regions sent to the oracle come from: the configured segmenter, or
        the connected components of the true class image given to ``on_image`` (a
        perception upper bound, simulation only: every region holds one class).
    description : str
        One line for tables and docs.
    """

    name: str
    grid: Literal["zest", "geometric", "ground_truth", "convoi"]
    fusion: Literal["nig", "last_value", "none"]
    count_cost: bool = True
    speed_conditioning: bool = True
    masks: Literal["segmenter", "ground_truth"] = "segmenter"
    description: str = ""

    @property
    def uses_oracle(self) -> bool:
        """Whether the method sends images to an oracle."""
        return self.fusion != "none" or self.grid == "convoi"


METHODS: dict[str, MethodSpec] = {
    m.name: m
    for m in (
        MethodSpec("zest", "zest", "nig", description="ZeST: NIG map + CVaR, RRT*, speed-conditioned MPPI"),
        MethodSpec("geometric", "geometric", "none",
                   description="LiDAR occupancy/height only, same planner and controller"),
        MethodSpec("convoi", "convoi", "none",
                   description="CoNVOI-style: oracle picks one of the candidate paths drawn on the image"),
        MethodSpec("ground_truth", "ground_truth", "none", description="True traversability map (upper bound)"),
        MethodSpec("zest_last_value", "zest", "last_value",
                   description="Ablation: last oracle value per cell instead of the NIG posterior"),
        MethodSpec("zest_no_count", "zest", "nig", count_cost=False,
                   description="Ablation: planner count cost off (w2 = 0)"),
        MethodSpec("zest_no_speed", "zest", "nig", speed_conditioning=False,
                   description="Ablation: no speed conditioning in MPPI"),
        MethodSpec("zest_gt_masks", "zest", "nig", masks="ground_truth",
                   description="Perception upper bound: ZeST with the true class image's regions as masks"),
    )
}


def method_names() -> list[str]:
    """All method names, in table order."""
    return list(METHODS)


def get_method(name: str | MethodSpec) -> MethodSpec:
    """Look a method up by name.

    Raises
    ------
    InputError
        Unknown method name (the message lists the known ones).
    """
    if isinstance(name, MethodSpec):
        return name
    try:
        return METHODS[str(name)]
    except KeyError:
        raise InputError(f"method: unknown method {name!r}; known: {', '.join(METHODS)}") from None
