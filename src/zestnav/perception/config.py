"""Configuration of segmentation, marks and the camera model."""

from __future__ import annotations

from typing import Literal

from zestnav.config_base import ConfigModel, field, paper

__all__ = ["SegmentationConfig"]


class SegmentationConfig(ConfigModel):
    """Segmenter choice and region count."""

    method: Literal["slic", "felzenszwalb", "sam"] = paper(
        "slic", "Segmenter; the paper deploys SLIC (0.1 s) over SAM (1 s)"
    )
    max_regions: int = field(40, "Upper bound N on the number of regions", ge=1)
