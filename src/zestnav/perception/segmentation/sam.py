"""Segment Anything (SAM / SAM 2) automatic masks, an optional extra.

Install with ``pip install zestnav[sam]`` (torch + segment-anything); for SAM 2 install the
``sam2`` package. The checkpoint is loaded only from the path in
``SegmentationConfig.sam.checkpoint_path``: nothing is ever downloaded.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import ConfigError, ZestError
from zestnav.perception.config import SamConfig

__all__ = ["SamUnavailableError", "load_sam_mask_generator", "sam_masks_to_arrays"]

MaskGenerator = Callable[[NDArray[np.uint8]], Sequence[Any]]


class SamUnavailableError(ZestError, RuntimeError):
    """SAM cannot be used: the optional packages are missing or the checkpoint cannot be loaded."""


def _check_checkpoint(path: str | None) -> str:
    if path is None or str(path).strip() == "":
        raise ConfigError(
            "segmentation.sam.checkpoint_path: SAM needs a local checkpoint file "
            "(e.g. sam_vit_b_01ec64.pth); set the path, nothing is downloaded"
        )
    p = os.path.expanduser(str(path))
    if not os.path.isfile(p):
        raise ConfigError(f"segmentation.sam.checkpoint_path: no such file: {p!r}")
    if os.path.getsize(p) == 0:
        raise ConfigError(f"segmentation.sam.checkpoint_path: file is empty: {p!r}")
    return p


def load_sam_mask_generator(config: SamConfig) -> MaskGenerator:
    """Build the automatic mask generator from a local checkpoint.

    Returns
    -------
    callable
        ``generate(rgb (H, W, 3) uint8) -> list of mask records`` (dicts holding a
        boolean ``"segmentation"`` array, as SAM's ``SamAutomaticMaskGenerator.generate``).

    Raises
    ------
    ConfigError
        If ``checkpoint_path`` is unset, missing or empty.
    SamUnavailableError
        If torch / segment-anything (or sam2) are not installed, the model type is unknown or
        the checkpoint does not load into the model.
    """
    ckpt = _check_checkpoint(config.checkpoint_path)
    try:
        import torch  # noqa: F401
    except ImportError as exc:
        raise SamUnavailableError(
            f"SAM needs torch, which is not installed ({exc}); run `pip install zestnav[sam]`"
        ) from None
    if config.variant == "sam":
        try:
            from segment_anything import SamAutomaticMaskGenerator, sam_model_registry
        except ImportError as exc:
            raise SamUnavailableError(
                f"SAM needs the segment-anything package ({exc}); run `pip install zestnav[sam]`"
            ) from None
        if config.model_type not in sam_model_registry:
            raise SamUnavailableError(
                f"segmentation.sam.model_type: {config.model_type!r} is not one of "
                f"{sorted(k for k in sam_model_registry if k != 'default')}"
            )
        try:
            model = sam_model_registry[config.model_type](checkpoint=ckpt)
            model.to(device=config.device)
        except Exception as exc:  # wrong/corrupt checkpoint, size mismatch, bad device
            raise SamUnavailableError(
                f"segmentation.sam.checkpoint_path: cannot load {ckpt!r} as SAM {config.model_type} "
                f"on {config.device!r}: {type(exc).__name__}: {exc}"
            ) from None
        gen = SamAutomaticMaskGenerator(
            model,
            points_per_side=config.points_per_side,
            pred_iou_thresh=config.pred_iou_thresh,
            stability_score_thresh=config.stability_score_thresh,
        )
        return gen.generate
    try:
        from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator
        from sam2.build_sam import build_sam2
    except ImportError as exc:
        raise SamUnavailableError(
            f"SAM 2 needs the sam2 package ({exc}); install torch and sam2"
        ) from None
    try:
        model = build_sam2(config.model_type, ckpt, device=config.device)
    except Exception as exc:
        raise SamUnavailableError(
            f"segmentation.sam.checkpoint_path: cannot load {ckpt!r} with SAM 2 config "
            f"{config.model_type!r}: {type(exc).__name__}: {exc}"
        ) from None
    gen2 = SAM2AutomaticMaskGenerator(
        model,
        points_per_side=config.points_per_side,
        pred_iou_thresh=config.pred_iou_thresh,
        stability_score_thresh=config.stability_score_thresh,
    )
    return gen2.generate


def sam_masks_to_arrays(records: Sequence[Any], height: int, width: int) -> list[NDArray[np.bool_]]:
    """Extract the (H, W) boolean masks from mask-generator output (dicts or arrays).

    Raises
    ------
    SamUnavailableError
        If a record has no ``"segmentation"`` or a mask of the wrong shape (e.g. an RLE
        output mode, which is not supported).
    """
    out: list[NDArray[np.bool_]] = []
    for i, rec in enumerate(records):
        m = rec.get("segmentation") if isinstance(rec, dict) else rec
        if m is None:
            raise SamUnavailableError(f"SAM mask record {i} has no 'segmentation' array")
        arr = np.asarray(m)
        if arr.shape != (height, width):
            raise SamUnavailableError(
                f"SAM mask record {i} has shape {arr.shape}, expected {(height, width)} "
                "(use output_mode='binary_mask')"
            )
        out.append(arr.astype(bool, copy=False))
    return out
