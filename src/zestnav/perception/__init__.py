"""perception stage of ZeST-Nav: camera model, segmentation into numbered regions, set-of-marks."""

from zestnav.perception.camera import (
    T_BASE_OPTICAL_ROT,
    PinholeCamera,
    optical_from_camera_link,
    point_values_from_labels,
    transform_points,
)
from zestnav.perception.config import (
    FelzenszwalbConfig,
    MarksConfig,
    SamConfig,
    SegmentationConfig,
    SlicConfig,
)
from zestnav.perception.marks import draw_marks, mark_boxes, region_anchor_points, region_boundaries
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
    "PinholeCamera",
    "T_BASE_OPTICAL_ROT",
    "optical_from_camera_link",
    "point_values_from_labels",
    "transform_points",
    "FelzenszwalbConfig",
    "MarksConfig",
    "SamConfig",
    "SegmentationConfig",
    "SlicConfig",
    "draw_marks",
    "mark_boxes",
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
