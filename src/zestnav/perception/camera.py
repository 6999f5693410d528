"""Pinhole camera model, projection and label look-up (DESIGN §1–2, issue 2 "Camera model").

Frames (REP-103): a camera *link* is x forward, y left, z up; the camera *optical* frame is
z forward (along the optical axis), x right, y down. Extrinsics are ``T_base_optical`` (4×4),
the pose of the optical frame in ``base_link``; for a camera link mounted at ``T_base_link``,
``T_base_optical = T_base_link @ optical_from_camera_link()``.

Pixel convention: ``u`` is the column, ``v`` the row, in pixels; the centre of pixel
``[row, col]`` is at ``(u, v) = (col, row)``, so the pixel covers ``[col - 0.5, col + 0.5)``
and a projected point falls into pixel ``(floor(v + 0.5), floor(u + 0.5))``. A point is
inside the image when ``-0.5 <= u < width - 0.5`` and ``-0.5 <= v < height - 0.5``.
"Depth" is the z coordinate in the optical frame (distance along the optical axis), not the
range along the ray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.validation import as_float_array, as_points, as_transform, check_unit_interval

__all__ = [
    "PinholeCamera",
    "T_BASE_OPTICAL_ROT",
    "optical_from_camera_link",
    "transform_points",
    "point_values_from_labels",
    "region_boundary_mask",
]

#: Rotation ``R_link_optical`` (3×3): the optical frame's axes expressed in a REP-103 camera
#: link (columns: optical x = -link y, optical y = -link z, optical z = link x). It is the
#: rotation block of ``T_base_optical`` for a camera link aligned with ``base_link``.
T_BASE_OPTICAL_ROT = np.array(
    [
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
    ]
)
T_BASE_OPTICAL_ROT.setflags(write=False)


def optical_from_camera_link() -> NDArray[np.float64]:
    """``T_link_optical`` (4×4): the pose of the optical frame in a REP-103 camera link.

    Pure rotation :data:`T_BASE_OPTICAL_ROT`, no translation. Compose as
    ``T_base_optical = T_base_link @ optical_from_camera_link()``.

    Returns
    -------
    ndarray, shape (4, 4)
        A new (writable) array.
    """
    T = np.eye(4)
    T[:3, :3] = T_BASE_OPTICAL_ROT
    return T


def transform_points(T_a_b: ArrayLike, points_b: ArrayLike) -> NDArray[np.float64]:
    """Map points from frame b into frame a: ``p_a = R p_b + t`` with ``T_a_b = [R t; 0 1]``.

    Parameters
    ----------
    T_a_b : array_like, shape (4, 4)
        Rigid transform (pose of frame b in frame a).
    points_b : array_like, shape (N, 3)

    Returns
    -------
    ndarray, shape (N, 3)

    Raises
    ------
    InputError
        Non-rigid transform, wrong shapes, NaN or inf.
    """
    T = as_transform(T_a_b, "T_a_b")
    p = as_points(points_b, "points_b")
    return p @ T[:3, :3].T + T[:3, 3]


def _check_pos_int(v: object, name: str) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or int(v) <= 0:
        raise InputError(f"{name}: must be a positive integer, got {v!r}")
    return int(v)


def _check_finite(v: object, name: str, positive: bool = False) -> float:
    try:
        f = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {v!r}") from None
    if not math.isfinite(f) or (positive and f <= 0):
        raise InputError(f"{name}: must be finite{' and > 0' if positive else ''}, got {v!r}")
    return f


@dataclass(frozen=True)
class PinholeCamera:
    """Ideal pinhole intrinsics (no distortion); pixel convention in the module docstring.

    Attributes
    ----------
    width, height : int
        Image size in pixels (columns, rows).
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point (u = column, v = row) in pixels.

    Raises
    ------
    InputError
        Non-positive size or focal length, non-finite principal point.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "width", _check_pos_int(self.width, "width"))
        object.__setattr__(self, "height", _check_pos_int(self.height, "height"))
        object.__setattr__(self, "fx", _check_finite(self.fx, "fx", positive=True))
        object.__setattr__(self, "fy", _check_finite(self.fy, "fy", positive=True))
        object.__setattr__(self, "cx", _check_finite(self.cx, "cx"))
        object.__setattr__(self, "cy", _check_finite(self.cy, "cy"))

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_rad: float) -> "PinholeCamera":
        """Square-pixel camera with horizontal field of view ``hfov_rad`` and a centred
        principal point.

        ``fx = fy = (width / 2) / tan(hfov / 2)`` (the FOV spans the outer pixel edges),
        ``cx = (width - 1) / 2``, ``cy = (height - 1) / 2``.

        Raises
        ------
        InputError
            ``hfov_rad`` not in (0, pi), or invalid size.
        """
        w = _check_pos_int(width, "width")
        h = _check_pos_int(height, "height")
        fov = _check_finite(hfov_rad, "hfov_rad")
        if not (0.0 < fov < math.pi):
            raise InputError(f"hfov_rad: must lie in (0, pi), got {hfov_rad!r}")
        f = 0.5 * w / math.tan(0.5 * fov)
        return cls(w, h, f, f, 0.5 * (w - 1), 0.5 * (h - 1))

    @property
    def K(self) -> NDArray[np.float64]:
        """Intrinsic matrix (3×3), ``[u, v, 1]^T ~ K p_optical``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view across the outer pixel edges, radians."""
        return math.atan((self.cx + 0.5) / self.fx) + math.atan((self.width - 0.5 - self.cx) / self.fx)

    @property
    def vfov_rad(self) -> float:
        """Vertical field of view across the outer pixel edges, radians."""
        return math.atan((self.cy + 0.5) / self.fy) + math.atan((self.height - 0.5 - self.cy) / self.fy)

    def project(self, points_optical: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Project optical-frame points to pixel coordinates.

        Parameters
        ----------
        points_optical : array_like, shape (N, 3)
            Points in the optical frame, metres.

        Returns
        -------
        uv : ndarray, shape (N, 2)
            ``(u, v) = (fx x / z + cx, fy y / z + cy)`` (column, row); NaN where ``z <= 0``.
        valid : ndarray of bool, shape (N,)
            ``z > 0`` and inside the image (see the module docstring).

        Raises
        ------
        InputError
            Wrong shape, NaN or inf.
        """
        p = as_points(points_optical, "points_optical")
        z = p[:, 2]
        front = z > 0.0
        uv = np.full((p.shape[0], 2), np.nan)
        zf = z[front]
        uv[front, 0] = self.fx * p[front, 0] / zf + self.cx
        uv[front, 1] = self.fy * p[front, 1] / zf + self.cy
        with np.errstate(invalid="ignore"):
            valid = (
                front
                & (uv[:, 0] >= -0.5) & (uv[:, 0] < self.width - 0.5)
                & (uv[:, 1] >= -0.5) & (uv[:, 1] < self.height - 0.5)
            )
        return uv, valid

    def pixel_indices(self, uv: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Pixel ``(row, col)`` containing each ``(u, v)``: ``floor(v + 0.5), floor(u + 0.5)``.

        Only meaningful for points that :meth:`project` marks valid.

        Raises
        ------
        InputError
            ``uv`` not of shape (N, 2) or non-finite.
        """
        q = as_float_array(uv, "uv", shape=(None, 2))
        return np.floor(q[:, 1] + 0.5).astype(np.intp), np.floor(q[:, 0] + 0.5).astype(np.intp)

    def backproject(self, uv: ArrayLike, depth: ArrayLike) -> NDArray[np.float64]:
        """Optical-frame points at pixel coordinates ``uv`` with depth (optical z) ``depth``.

        Parameters
        ----------
        uv : array_like, shape (N, 2)
        depth : array_like, shape (N,)

        Returns
        -------
        ndarray, shape (N, 3)

        Raises
        ------
        InputError
            Wrong shapes or non-finite values.
        """
        q = as_float_array(uv, "uv", shape=(None, 2))
        z = as_float_array(depth, "depth", shape=(q.shape[0],))
        return np.column_stack(((q[:, 0] - self.cx) / self.fx * z, (q[:, 1] - self.cy) / self.fy * z, z))

    def pixel_rays(self) -> NDArray[np.float64]:
        """Unit ray through every pixel centre, in the optical frame.

        Returns
        -------
        ndarray, shape (height, width, 3)
            ``normalize(((col - cx) / fx, (row - cy) / fy, 1))`` at ``[row, col]``.
        """
        x = (np.arange(self.width) - self.cx) / self.fx
        y = (np.arange(self.height) - self.cy) / self.fy
        rays = np.empty((self.height, self.width, 3))
        rays[:, :, 0] = x[None, :]
        rays[:, :, 1] = y[:, None]
        rays[:, :, 2] = 1.0
        rays /= np.linalg.norm(rays, axis=2, keepdims=True)
        return rays

    def _check_image(self, img: ArrayLike, name: str) -> NDArray:
        arr = np.asarray(img)
        if arr.shape != (self.height, self.width):
            raise InputError(f"{name}: expected shape ({self.height}, {self.width}) (height, width), got {arr.shape}")
        return arr

    def depth_to_points(
        self, depth: ArrayLike, stride: int = 1, *, return_pixels: bool = False
    ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
        """Optical-frame points of a depth image (depth = optical z, metres).

        Pixels with non-finite (NaN, inf = no return) or non-positive depth are skipped.

        Parameters
        ----------
        depth : array_like, shape (height, width)
        stride : int, default 1
            Use every ``stride``-th row and column (starting at 0).
        return_pixels : bool, default False
            Also return the ``(rows, cols)`` of the points.

        Returns
        -------
        points : ndarray, shape (M, 3)
            Row-major order of the used pixels.
        rows, cols : ndarray of intp, shape (M,)
            Only with ``return_pixels=True``.

        Raises
        ------
        InputError
            Wrong shape or dtype, ``stride < 1``.
        """
        d = self._check_image(depth, "depth")
        if not (np.issubdtype(d.dtype, np.floating) or np.issubdtype(d.dtype, np.integer)):
            raise InputError(f"depth: expected a numeric image, got dtype {d.dtype}")
        if isinstance(stride, (bool, np.bool_)) or not isinstance(stride, (int, np.integer)) or stride < 1:
            raise InputError(f"stride: must be an integer >= 1, got {stride!r}")
        sub = np.asarray(d[::stride, ::stride], dtype=np.float64)
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(sub) & (sub > 0.0)
        rr, cc = np.nonzero(ok)
        z = sub[rr, cc]
        rows = rr * stride
        cols = cc * stride
        pts = np.column_stack(((cols - self.cx) / self.fx * z, (rows - self.cy) / self.fy * z, z))
        if return_pixels:
            return pts, rows.astype(np.intp), cols.astype(np.intp)
        return pts


def point_values_from_labels(
    points_map: ArrayLike,
    T_map_optical: ArrayLike,
    camera: PinholeCamera,
    labels: ArrayLike,
    region_values: ArrayLike,
    depth: ArrayLike | None = None,
    depth_tol_m: float = 0.2,
    boundary_px: int = 0,
    keep_thin_regions: bool = False,
) -> NDArray[np.float64]:
    """Give each point the value of the image region it projects into (DESIGN §1).

    Parameters
    ----------
    points_map : array_like, shape (N, 3)
        Points in the map frame (e.g. the LiDAR scan captured with the image).
    T_map_optical : array_like, shape (4, 4)
        Pose of the camera optical frame in the map frame at capture time.
    camera : PinholeCamera
        Intrinsics; ``labels`` (and ``depth``) must be ``(camera.height, camera.width)``.
    labels : array_like of int, shape (H, W)
        Region ids: 0 = no region, 1..R index ``region_values[label - 1]``.
    region_values : array_like, shape (R,)
        One value per region (traversability in [0, 1]); NaN = the oracle gave none.
    depth : array_like, shape (H, W), optional
        Depth image (optical z) for an occlusion check: a point whose optical z exceeds the
        depth at its pixel by more than ``depth_tol_m`` is hidden behind the surface the
        camera saw and gets NaN. Pixels with NaN or non-positive depth (no measurement) and
        ``+inf`` (nothing hit) do not hide points.
    depth_tol_m : float, default 0.2
        Occlusion tolerance, metres (>= 0).
    boundary_px : int, default 0
        Points projecting within this many pixels (Chebyshev distance) of another region get
        NaN: a region's boundary rarely lies exactly on the class edge, and values bleeding
        across it (a wall's value on the ground at its base, grass's on the rim of a mud
        patch) are the oracle's most common error. Other views, whose boundaries fall
        elsewhere, label those points. 0 keeps every pixel.
    keep_thin_regions : bool, default False
        With ``boundary_px``: a region that the erosion would remove entirely (nowhere wider
        than ``2 * boundary_px + 1`` pixels: a stream or a mud patch seen from afar, a few
        pixels tall at a grazing angle) loses only its outermost pixel ring instead
        (:func:`region_boundary_mask`).

    Returns
    -------
    ndarray, shape (N,)
        float64 values; NaN where the point is behind the camera, outside the image, on a
        label-0 pixel, on a region whose value is NaN, occluded, or near a region boundary.

    Raises
    ------
    InputError
        Non-rigid ``T_map_optical``; wrong shapes; NaN/inf points; non-integer labels or
        labels outside 0..R; region values outside [0, 1] or inf; bad ``depth``,
        ``depth_tol_m`` or ``boundary_px``.
    """
    if not isinstance(camera, PinholeCamera):
        raise InputError(f"camera: expected a PinholeCamera, got {type(camera).__name__}")
    pts = as_points(points_map, "points_map")
    T = as_transform(T_map_optical, "T_map_optical")
    lab = camera._check_image(labels, "labels")
    if lab.dtype == np.bool_ or not np.issubdtype(lab.dtype, np.integer):
        raise InputError(f"labels: expected an integer label image, got dtype {lab.dtype}")
    vals = as_float_array(region_values, "region_values", allow_nan=True)
    if vals.ndim != 1:
        raise InputError(f"region_values: expected shape (R,), got {vals.shape}")
    check_unit_interval(vals, "region_values", allow_nan=True)
    n_regions = vals.shape[0]
    if lab.size:
        lo, hi = int(lab.min()), int(lab.max())
        if lo < 0 or hi > n_regions:
            raise InputError(
                f"labels: ids must lie in 0..{n_regions} (len(region_values)), got range [{lo}, {hi}]"
            )
    tol = _check_finite(depth_tol_m, "depth_tol_m")
    if tol < 0:
        raise InputError(f"depth_tol_m: must be >= 0, got {depth_tol_m!r}")
    if isinstance(boundary_px, bool) or not isinstance(boundary_px, (int, np.integer)) or boundary_px < 0:
        raise InputError(f"boundary_px: expected an integer >= 0, got {boundary_px!r}")
    d_img = None
    if depth is not None:
        d_img = camera._check_image(depth, "depth")
        if not (np.issubdtype(d_img.dtype, np.floating) or np.issubdtype(d_img.dtype, np.integer)):
            raise InputError(f"depth: expected a numeric image, got dtype {d_img.dtype}")

    out = np.full(pts.shape[0], np.nan)
    if pts.shape[0] == 0:
        return out
    # p_optical = R^T (p_map - t)
    p_opt = (pts - T[:3, 3]) @ T[:3, :3]
    uv, valid = camera.project(p_opt)
    idx = np.flatnonzero(valid)
    rows, cols = camera.pixel_indices(uv[idx])
    # u + 0.5 may round up to W right at the edge u -> W - 0.5: clip
    np.clip(rows, 0, camera.height - 1, out=rows)
    np.clip(cols, 0, camera.width - 1, out=cols)
    lbl = lab[rows, cols].astype(np.intp)
    keep = lbl > 0
    if boundary_px > 0:
        keep &= ~region_boundary_mask(lab, int(boundary_px), keep_thin=bool(keep_thin_regions))[rows, cols]
    if d_img is not None:
        d_at = np.asarray(d_img[rows, cols], dtype=np.float64)
        with np.errstate(invalid="ignore"):
            hidden = (d_at > 0.0) & (p_opt[idx, 2] > d_at + tol)  # NaN / inf depth never hides
        keep &= ~hidden
    idx, lbl = idx[keep], lbl[keep]
    out[idx] = vals[lbl - 1]
    return out


def region_boundary_mask(labels: ArrayLike, radius_px: int, keep_thin: bool = False) -> NDArray[np.bool_]:
    """Pixels with another label within ``radius_px`` (a (2r+1) x (2r+1) square around them).

    With ``keep_thin``, a region whose every pixel has another label within ``radius_px``
    (its Chebyshev depth ``d_max``, the largest distance from one of its pixels to another
    label, is at most ``radius_px``) would vanish; for such a region only the pixels with
    another label in their 3 x 3 neighbourhood are masked (depth 1), so a region at least
    3 pixels across keeps its core. Regions deeper than ``radius_px`` are masked as without
    ``keep_thin``.

    Parameters
    ----------
    labels : array_like of int, shape (H, W)
    radius_px : int
        >= 0; 0 gives an all-False mask.
    keep_thin : bool, default False

    Returns
    -------
    ndarray of bool, shape (H, W)

    Raises
    ------
    InputError
        ``labels`` is not a 2-D integer image or ``radius_px`` is negative.
    """
    from scipy import ndimage

    lab = np.asarray(labels)
    if lab.ndim != 2 or lab.dtype == np.bool_ or not np.issubdtype(lab.dtype, np.integer):
        raise InputError(f"labels: expected a 2-D integer image, got shape {lab.shape}, dtype {lab.dtype}")
    if radius_px < 0:
        raise InputError(f"radius_px: must be >= 0, got {radius_px!r}")
    if radius_px == 0 or lab.size == 0:
        return np.zeros(lab.shape, dtype=np.bool_)
    size = 2 * int(radius_px) + 1
    hi = ndimage.maximum_filter(lab, size=size, mode="nearest")
    lo = ndimage.minimum_filter(lab, size=size, mode="nearest")
    mask = hi != lo
    if not keep_thin or not mask.any():
        return mask
    # Chebyshev distance to the nearest other label: 1 on the inner rim, +1 per ring inwards
    rim = ndimage.maximum_filter(lab, size=3, mode="nearest") != ndimage.minimum_filter(lab, size=3, mode="nearest")
    depth = ndimage.distance_transform_cdt(~rim, metric="chessboard") + 1
    ids, inv = np.unique(lab, return_inverse=True)
    d_max = ndimage.maximum(depth, labels=inv.reshape(lab.shape), index=np.arange(ids.size))
    thin = (np.asarray(d_max) <= radius_px)[inv.reshape(lab.shape)]
    return np.where(thin, rim, mask)
