"""perception stage of ZeST-Nav: segmentation into numbered regions and set-of-marks drawing."""

from zestnav.perception.config import (
    FelzenszwalbConfig,
    MarksConfig,
    SamConfig,
    SegmentationConfig,
    SlicConfig,
)
from zestnav.perception.marks import draw_marks, region_anchor_points, region_boundaries
from zestnav.perception.segmentation import (
    FelzenszwalbSegmenter,
    SamSegmenter,
    SamUnavailableError,
    Segmenter,
    SlicSegmenter,
    as_rgb_image,
    make_segmenter,
)

__all__ = [
    "FelzenszwalbConfig",
    "MarksConfig",
    "SamConfig",
    "SegmentationConfig",
    "SlicConfig",
    "draw_marks",
    "region_anchor_points",
    "region_boundaries",
    "FelzenszwalbSegmenter",
    "SamSegmenter",
    "SamUnavailableError",
    "Segmenter",
    "SlicSegmenter",
    "as_rgb_image",
    "make_segmenter",
]
