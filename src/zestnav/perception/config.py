"""Configuration of segmentation, marks and the camera model."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from zestnav.config_base import ConfigModel, field

__all__ = [
    "SegmentationConfig",
    "SlicConfig",
    "FelzenszwalbConfig",
    "SamConfig",
    "MarksConfig",
]


#: An RGB colour, three integers in [0, 255].
RGBColor = tuple[
    Annotated[int, Field(ge=0, le=255)], Annotated[int, Field(ge=0, le=255)], Annotated[int, Field(ge=0, le=255)]
]


class SlicConfig(ConfigModel):
    """SLIC superpixels (Achanta et al. 2012), the paper's real-time mask generator."""

    backend: Literal["numba", "opencv", "skimage"] = field(
        "numba",
        "Implementation: 'numba' (our SLIC kernel, fastest, measured in benchmarks/bench_segment.py), "
        "'opencv' (cv2.ximgproc SLICO/SLIC) or 'skimage' (skimage.segmentation.slic)",
    )
    n_segments: int | None = field(
        None,
        "Number of superpixel seeds; None = max_regions (tiny regions are merged afterwards)",
        ge=1,
    )
    compactness: float = field(
        10.0,
        "Weight m of the spatial distance against the CIELAB colour distance "
        "(D = sqrt(d_lab^2 + (d_xy / S)^2 m^2)); larger = more regular, square-ish regions",
        gt=0,
    )
    iterations: int = field(
        5,
        "Number of assignment/update iterations (the SLIC paper uses 10; at the default working "
        "resolution 5 measured within 1 % of 10 in boundary recall at ~60 % of the time)",
        ge=1,
        le=100,
    )
    opencv_algorithm: Literal["slico", "slic"] = field(
        "slico", "cv2.ximgproc algorithm when backend='opencv' (SLICO adapts the compactness per region)"
    )


class FelzenszwalbConfig(ConfigModel):
    """Felzenszwalb-Huttenlocher graph segmentation (skimage.segmentation.felzenszwalb)."""

    scale: float = field(
        50.0,
        "Scale k of the merge criterion at the working resolution; larger = larger regions "
        "(50 measured best of 50/150/300/600 on the synthetic images of benchmarks/bench_segment.py)",
        gt=0,
    )
    sigma: float = field(0.8, "Gaussian pre-smoothing sigma (pixels at the working resolution)", ge=0)


class SamConfig(ConfigModel):
    """Segment Anything (SAM / SAM 2) automatic masks; optional extra ``pip install zestnav[sam]``.

    Weights are loaded only from ``checkpoint_path``; nothing is ever downloaded.
    """

    variant: Literal["sam", "sam2"] = field(
        "sam", "'sam' = package segment-anything, 'sam2' = package sam2 (install it separately)"
    )
    checkpoint_path: str | None = field(
        None, "Path to the model checkpoint file (.pth / .pt); required, never fetched from a hub"
    )
    model_type: str = field(
        "vit_b",
        "SAM: registry key 'vit_b' | 'vit_l' | 'vit_h'; SAM 2: the model config name "
        "(e.g. 'configs/sam2.1/sam2.1_hiera_t.yaml')",
    )
    device: str = field("cpu", "torch device, e.g. 'cpu' or 'cuda'")
    points_per_side: int = field(16, "Point-grid density of the automatic mask generator", ge=1, le=128)
    pred_iou_thresh: float = field(0.86, "Drop masks whose predicted IoU is below this", ge=0, le=1)
    stability_score_thresh: float = field(0.92, "Drop masks whose stability score is below this", ge=0, le=1)


class MarksConfig(ConfigModel):
    """Numbered marks (set-of-marks) drawn on the image the VLM sees."""

    font_height_fraction: float = field(
        0.04, "Height of the digits as a fraction of the shorter image side", gt=0, le=0.5
    )
    min_font_height_px: int = field(12, "Lower bound of the digit height in pixels", ge=5)
    text_color: RGBColor = field((255, 255, 255), "RGB colour of the numbers")
    box_color: RGBColor = field((0, 0, 0), "RGB colour of the filled box behind each number")
    box_alpha: float = field(0.85, "Opacity of the box behind each number (0 = no box)", ge=0, le=1)
    avoid_overlap: bool = field(
        True,
        "Move a number's box (by one or two box sizes, staying inside its region) when it would "
        "overlap another region's box",
    )
    draw_outlines: bool = field(True, "Draw region boundaries")
    outline_color: RGBColor = field((255, 255, 0), "RGB colour of the region boundaries")
    outline_alpha: float = field(0.7, "Opacity of the region boundaries", ge=0, le=1)


class SegmentationConfig(ConfigModel):
    """Segmenter choice, region count and post-processing."""

    method: Literal["slic", "felzenszwalb", "sam"] = field(
        "felzenszwalb", "Segmenter. The paper deploys SLIC (0.1 s) over SAM (1 s); the default since session 23 is "
        "Felzenszwalb's graph segmentation, whose regions follow colour boundaries instead of a grid, so that the "
        "far ground (a few pixel rows at a grazing angle) keeps its own regions (docs/perception.md, 'Ground labels "
        "by range'; 'slic' is configs/slic-segmentation.yaml)"
    )
    max_regions: int = field(40, "Upper bound N on the number of regions", ge=1)
    min_region_fraction: float = field(
        0.003,
        "Regions smaller than this fraction of the image are merged into the neighbour they share "
        "the longest boundary with (so every number has room)",
        ge=0,
        lt=1,
    )
    max_working_pixels: int | None = field(
        240 * 180,
        "SLIC/Felzenszwalb run on the image downscaled (area interpolation) to at most this many "
        "pixels; labels are upsampled (nearest) to the input size. None = full resolution",
        ge=64,
    )
    slic: SlicConfig = field(SlicConfig(), "SLIC parameters")
    felzenszwalb: FelzenszwalbConfig = field(FelzenszwalbConfig(), "Felzenszwalb parameters")
    sam: SamConfig = field(SamConfig(), "SAM / SAM 2 parameters")
    marks: MarksConfig = field(MarksConfig(), "Numbered marks drawn for the VLM")
