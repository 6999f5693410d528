"""Image encoding for the request: downscale to a longest side, JPEG/PNG, base64 data URL."""

from __future__ import annotations

import base64

import cv2
import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.oracle.config import ImageEncodingConfig
from zestnav.oracle.types import as_rgb_u8

__all__ = ["resize_longest_side", "encode_image", "image_data_url", "MIME_TYPES"]

MIME_TYPES = {"jpeg": "image/jpeg", "png": "image/png"}


def resize_longest_side(image: NDArray[np.uint8], longest_side_px: int) -> NDArray[np.uint8]:
    """Downscale (area interpolation, aspect kept) so that max(H, W) <= ``longest_side_px``.

    Smaller images are returned unchanged (never upscaled). The input is not modified.

    Raises
    ------
    InputError
        ``longest_side_px`` < 1 or a bad image.
    """
    rgb = as_rgb_u8(image)
    if longest_side_px < 1:
        raise InputError(f"longest_side_px: expected >= 1, got {longest_side_px}")
    h, w = rgb.shape[:2]
    side = max(h, w)
    if side <= longest_side_px:
        return rgb
    scale = longest_side_px / side
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)


def encode_image(image: NDArray[np.uint8], config: ImageEncodingConfig | None = None) -> bytes:
    """Encode an RGB/RGBA/gray uint8 image as JPEG or PNG bytes after :func:`resize_longest_side`.

    Raises
    ------
    InputError
        A bad image, or the encoder failed.
    """
    cfg = config or ImageEncodingConfig()
    rgb = resize_longest_side(image, cfg.longest_side_px)
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    if cfg.format == "jpeg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(cfg.jpeg_quality)])
    else:
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, int(cfg.png_compression)])
    if not ok:  # pragma: no cover - OpenCV fails only on exotic inputs
        raise InputError(f"image: OpenCV could not encode it as {cfg.format}")
    return buf.tobytes()


def image_data_url(data: bytes, fmt: str = "jpeg") -> str:
    """``data:image/<fmt>;base64,...`` for already encoded image bytes.

    Raises
    ------
    InputError
        Unknown ``fmt``.
    """
    if fmt not in MIME_TYPES:
        raise InputError(f"fmt: expected one of {sorted(MIME_TYPES)}, got {fmt!r}")
    return f"data:{MIME_TYPES[fmt]};base64,{base64.b64encode(data).decode('ascii')}"
