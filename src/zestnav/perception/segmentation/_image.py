"""Validation and conversion of input images (RGB, RGBA, gray, float) to RGB uint8."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError

__all__ = ["as_rgb_image"]


def as_rgb_image(image: ArrayLike, name: str = "image") -> NDArray[np.uint8]:
    """Return ``image`` as a C-contiguous ``(H, W, 3)`` RGB uint8 array.

    Accepted inputs: ``(H, W, 3)`` RGB, ``(H, W, 4)`` RGBA (alpha dropped), ``(H, W)`` or
    ``(H, W, 1)`` grayscale (replicated), each either uint8, another integer type with values
    in [0, 255], bool, or float with values in [0, 1] (scaled by 255 and rounded).

    Parameters
    ----------
    image : array_like
        The image. It is never modified; the result may share memory with it when no
        conversion is needed.
    name : str
        Argument name used in error messages.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8

    Raises
    ------
    InputError
        On a non-array, wrong number of dimensions or channels, an empty image, NaN/inf,
        float values outside [0, 1] or integer values outside [0, 255].
    """
    if isinstance(image, (str, bytes)) or image is None:
        raise InputError(f"{name}: expected an image array, got {type(image).__name__}")
    try:
        arr = np.asarray(image)
    except Exception as exc:
        raise InputError(f"{name}: cannot be converted to an array ({exc})") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
        raise InputError(f"{name}: expected a numeric image, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.complexfloating):
        raise InputError(f"{name}: complex images are not accepted")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim == 2:
        pass
    elif arr.ndim == 3 and arr.shape[2] in (3, 4):
        arr = arr[:, :, :3]
    else:
        raise InputError(
            f"{name}: expected shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), got {arr.shape}"
        )
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(f"{name}: empty image of shape {arr.shape}")

    if arr.dtype == np.uint8:
        out = arr
    elif arr.dtype == np.bool_:
        out = arr.astype(np.uint8) * np.uint8(255)
    elif np.issubdtype(arr.dtype, np.integer):
        lo, hi = int(arr.min()), int(arr.max())
        if lo < 0 or hi > 255:
            raise InputError(
                f"{name}: integer image of dtype {arr.dtype} must hold values in [0, 255], "
                f"got [{lo}, {hi}]"
            )
        out = arr.astype(np.uint8)
    else:  # floating
        if not np.isfinite(arr).all():
            raise InputError(f"{name}: float image contains NaN or inf")
        lo, hi = float(arr.min()), float(arr.max())
        if lo < 0.0 or hi > 1.0:
            raise InputError(
                f"{name}: float images must hold values in [0, 1], got [{lo:.4g}, {hi:.4g}]"
            )
        out = np.rint(arr.astype(np.float64) * 255.0).astype(np.uint8)
    if out.ndim == 2:
        out = np.repeat(out[:, :, None], 3, axis=2)
    return np.ascontiguousarray(out)
