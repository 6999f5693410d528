"""Input checks used at public boundaries.

Each helper returns a validated (possibly converted) *copy-free view or new array* and raises
:class:`zestnav.errors.InputError` with a message naming the argument. Inputs are never
mutated.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError

__all__ = [
    "as_float_array",
    "as_points",
    "as_pose2d",
    "as_transform",
    "check_unit_interval",
]


def as_float_array(
    x: ArrayLike,
    name: str,
    *,
    shape: Sequence[int | None] | None = None,
    allow_nan: bool = False,
    dtype: type = np.float64,
) -> NDArray[np.floating]:
    """Convert ``x`` to a float array and check its shape and finiteness.

    Parameters
    ----------
    x : array_like
        Input.
    name : str
        Argument name used in error messages.
    shape : sequence of int or None, optional
        Expected shape; ``None`` entries match any length. ``None`` skips the check.
    allow_nan : bool
        If True, NaN is accepted (inf never is).
    dtype : numpy dtype
        Result dtype.

    Returns
    -------
    ndarray
        ``x`` as an array of ``dtype`` (a new array when a conversion was needed).

    Raises
    ------
    InputError
        If ``x`` is not numeric, has the wrong shape, or holds inf (or NaN when not allowed).
    """
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{name}: cannot be converted to an array ({exc})") from None
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.bool_)
    ):
        raise InputError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.complexfloating):
        raise InputError(f"{name}: complex values are not accepted")
    arr = arr.astype(dtype, copy=False)
    if shape is not None:
        if arr.ndim != len(shape) or any(
            want is not None and have != want for have, want in zip(arr.shape, shape)
        ):
            want_s = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            raise InputError(f"{name}: expected shape {want_s}, got {arr.shape}")
    if allow_nan:
        if np.isinf(arr).any():
            raise InputError(f"{name}: contains inf")
    elif not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).sum())
        raise InputError(f"{name}: contains {bad} non-finite value(s) (NaN or inf)")
    return arr


def as_points(points: ArrayLike, name: str = "points") -> NDArray[np.float64]:
    """Validate an ``(N, 3)`` finite float point array (N may be 0).

    Raises
    ------
    InputError
        Wrong shape, non-numeric dtype, NaN or inf.
    """
    try:
        arr = np.asarray(points) if not isinstance(points, np.ndarray) else points
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{name}: cannot be converted to an array ({exc})") from None
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 3)
    return as_float_array(arr, name, shape=(None, 3))


def as_transform(T: ArrayLike, name: str = "T", *, atol: float = 1e-6) -> NDArray[np.float64]:
    """Validate a 4×4 homogeneous rigid transform.

    Checks shape, finiteness, a bottom row of ``[0, 0, 0, 1]`` and an orthonormal rotation
    block with determinant +1 (within ``atol``).

    Raises
    ------
    InputError
        If any check fails; the message says which.
    """
    arr = as_float_array(T, name, shape=(4, 4))
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0], atol=atol):
        raise InputError(f"{name}: bottom row must be [0, 0, 0, 1], got {arr[3].tolist()}")
    R = arr[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=max(atol, 1e-5)):
        raise InputError(f"{name}: rotation block is not orthonormal (not a rigid transform)")
    if np.linalg.det(R) < 0:
        raise InputError(f"{name}: rotation block has determinant -1 (a reflection)")
    return arr


def as_pose2d(pose: ArrayLike, name: str = "pose") -> NDArray[np.float64]:
    """Validate a planar pose ``(x, y, psi)``; returns a float array of shape (3,).

    Raises
    ------
    InputError
        Wrong length or non-finite entries.
    """
    return as_float_array(pose, name, shape=(3,))


def check_unit_interval(values: NDArray[np.floating], name: str, *, allow_nan: bool = True) -> None:
    """Raise :class:`InputError` if finite entries of ``values`` fall outside [0, 1].

    Raises
    ------
    InputError
        Values outside [0, 1], inf, or NaN when ``allow_nan`` is False.
    """
    v = np.asarray(values)
    if np.isinf(v).any():
        raise InputError(f"{name}: contains inf")
    nan = np.isnan(v)
    if nan.any() and not allow_nan:
        raise InputError(f"{name}: contains NaN")
    finite = v[~nan]
    if finite.size and (finite.min() < 0.0 or finite.max() > 1.0):
        raise InputError(
            f"{name}: values must lie in [0, 1], got range [{finite.min():g}, {finite.max():g}]"
        )
