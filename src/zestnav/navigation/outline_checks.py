"""Collision checks of the robot's outline on a lethal-cell grid: pure functions of the grid and the poses.

The collision monitor, the turn-in-place check and the escape manoeuvre of
:class:`~zestnav.navigation.navigator.ZestNavigator` (and :func:`~zestnav.navigation.escape.plan_escape`)
ask whether a command held for a while, rolled out with the unicycle model, brings the robot's
rectangle (optionally the bare outline under the overlap rule) onto a lethal cell it does not
cover now (:func:`command_enters_lethal`). ``lethal`` is an ``(H, W)`` bool grid (row = y,
column = x), ``origin_xy`` its outer corner, poses ``(x, y, psi)`` in the map frame.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.validation import as_float_array, as_pose2d

__all__ = ["rect_mask", "command_enters_lethal", "outline_half_sizes", "command_sweeps_onto_lethal", "body_window",
           "swept_onto_lethal"]


def rect_mask(dx: NDArray[np.float64], dy: NDArray[np.float64], psi: float, half_l: float,
              half_w: float, cell_m: float = 0.0) -> NDArray[np.bool_]:
    """Cells at offsets ``(dx, dy)`` (broadcast) that a rectangle of half-sizes ``half_l, half_w`` at heading
    ``psi`` (centred at offset 0) covers.

    ``cell_m = 0``: a cell is covered when its centre lies inside the rectangle. ``cell_m > 0``: when the
    rectangle overlaps any part of the axis-aligned square cell of that side centred at the offset (the
    separating-axis test over the two rectangles' four axes; touching counts).
    """
    c, s = np.cos(psi), np.sin(psi)
    along, across = c * dx + s * dy, -s * dx + c * dy
    if cell_m <= 0.0:
        return (np.abs(along) <= half_l) & (np.abs(across) <= half_w)
    h = 0.5 * cell_m
    ac, as_ = abs(c), abs(s)
    return ((np.abs(along) <= half_l + h * (ac + as_)) & (np.abs(across) <= half_w + h * (ac + as_))
            & (np.abs(dx) <= h + half_l * ac + half_w * as_) & (np.abs(dy) <= h + half_l * as_ + half_w * ac))


def command_enters_lethal(lethal: NDArray[np.bool_], origin_xy: ArrayLike, resolution_m: float,
                          state: ArrayLike, command: ArrayLike, horizon_s: float, dt_s: float,
                          half_length_m: float, half_width_m: float, cells: str = "centre",
                          outline_half_m: ArrayLike | None = None) -> bool:
    """Whether holding ``command`` for ``horizon_s`` moves the body onto a lethal cell it is not on now.

    The pose is rolled out with the controller's motion model
    (:func:`zestnav.control.unicycle_rollout`) at ``command = (v, omega)`` every ``dt_s`` up to
    ``horizon_s``; at each pose the body is
    the rectangle of half-sizes ``half_length_m x half_width_m``. With ``cells="centre"`` a cell belongs
    to it when its centre does; with ``cells="overlap"`` when the body overlaps any part of the cell
    (an obstacle whose face lies anywhere inside a lethal cell is then never reached unseen, at the
    cost of up to half a cell of extra clearance). Cells under the body at ``state`` are ignored (the
    robot stands there; what it stands on is the planner's business), so a robot can always back out
    of, or turn within, what it already touches. With ``outline_half_m`` (the robot's own outline inside a
    body that adds a margin) a lethal cell already inside that margin is not ignored altogether: it may stay
    in the margin, but the outline may not come onto any part of it (the overlap rule, whatever ``cells``
    says for the body). This is the last check between the controller and the wheels (a collision
    monitor): it sees only what the map holds.

    Parameters
    ----------
    lethal : (H, W) bool
        Cells the body must not enter.
    origin_xy : (2,) array_like
        Map coordinates of the grid's lower-left corner, metres.
    resolution_m : float
    state : (3,) array_like
        Pose ``(x, y, psi)`` in the map frame.
    command : (2,) array_like
        ``(v, omega)``, m/s and rad/s.
    horizon_s, dt_s : float
        Look-ahead and rollout step, seconds (> 0).
    half_length_m, half_width_m : float
        Half-sizes of the body rectangle, metres.
    cells : {"centre", "overlap"}, default "centre"
        When a cell counts as under the body (see above).
    outline_half_m : (2,) array_like, optional
        ``(half_length, half_width)`` of the robot's outline, metres, no larger than the body's.

    Returns
    -------
    bool
        False also when the rollout stays outside the grid or ``lethal`` has no lethal cell near it.

    Raises
    ------
    InputError
        ``lethal`` not a 2-D bool array; a state, command or origin of the wrong shape or not finite;
        a non-positive horizon, step, resolution or half-size; an unknown ``cells`` rule; an outline larger
        than the body.
    """
    lethal = np.asarray(lethal)
    if lethal.ndim != 2 or lethal.dtype != np.bool_:
        raise InputError(f"lethal: expected a 2-D bool array, got shape {lethal.shape}, dtype {lethal.dtype}")
    x0 = as_pose2d(state, "state")
    u = as_float_array(command, "command", shape=(2,))
    origin_xy = as_float_array(origin_xy, "origin_xy", shape=(2,))
    for name, val in (("horizon_s", horizon_s), ("dt_s", dt_s), ("resolution_m", resolution_m),
                      ("half_length_m", half_length_m), ("half_width_m", half_width_m)):
        if not np.isfinite(val) or val <= 0:
            raise InputError(f"{name}: must be a positive finite number, got {val!r}")
    if cells not in ("centre", "overlap"):
        raise InputError(f"cells: expected 'centre' or 'overlap', got {cells!r}")
    outline = None
    if outline_half_m is not None:
        outline = (*outline_half_sizes(outline_half_m, half_length_m, half_width_m), float(resolution_m))
    cell_m = resolution_m if cells == "overlap" else 0.0
    return command_sweeps_onto_lethal(lethal, origin_xy, resolution_m, x0, u, horizon_s, dt_s,
                                      half_length_m, half_width_m, cell_m, outline)


def outline_half_sizes(outline_half_m: ArrayLike, half_length_m: float, half_width_m: float) -> tuple[float, float]:
    """``outline_half_m`` validated as two positive half-sizes no larger than the body's (InputError otherwise)."""
    o = as_float_array(outline_half_m, "outline_half_m", shape=(2,))
    if (o <= 0).any() or o[0] > half_length_m or o[1] > half_width_m:
        raise InputError(f"outline_half_m: expected two positive half-sizes no larger than the body's "
                         f"({half_length_m}, {half_width_m}), got {o.tolist()}")
    return float(o[0]), float(o[1])


def command_sweeps_onto_lethal(lethal: NDArray[np.bool_], origin_xy: NDArray[np.float64], resolution_m: float,
                               x0: NDArray[np.float64], u: NDArray[np.float64], horizon_s: float, dt_s: float,
                               half_l: float, half_w: float, cell_m: float,
                               outline: tuple[float, float, float] | None = None) -> bool:
    """The kernel of :func:`command_enters_lethal` on validated arguments (``cell_m``: the cell rule of
    :func:`rect_mask`), for callers that check many commands on one grid
    (:func:`~zestnav.navigation.escape.plan_escape`)."""
    from zestnav.control import unicycle_rollout

    n = max(1, int(np.ceil(horizon_s / dt_s - 1e-9)))
    P = unicycle_rollout(x0, np.tile(u, (n, 1)), dt_s)  # the controller's own motion model
    win = body_window(P, half_l, half_w, origin_xy, resolution_m, lethal.shape)
    if win is None:
        return False
    (iy0, iy1, ix0, ix1), cx, cy = win
    return swept_onto_lethal(lethal[iy0:iy1, ix0:ix1], cx, cy, P, half_l, half_w, cell_m, outline)


def body_window(poses: NDArray[np.float64], half_l: float, half_w: float, origin_xy: ArrayLike,
                resolution_m: float, shape: tuple[int, ...]
                ) -> tuple[tuple[int, int, int, int], NDArray[np.float64], NDArray[np.float64]] | None:
    """The grid window a ``half_l x half_w`` body at ``poses`` (K, 2+) can touch, with its cells' centres.

    Returns ``((iy0, iy1, ix0, ix1), cx (ix1 - ix0,), cy (iy1 - iy0,))`` in map metres, or None when the window
    lies outside the ``shape`` (H, W) grid. The window reaches one cell beyond the body's circumscribed circle,
    so both cell rules of :func:`rect_mask` find nothing outside it.
    """
    rad = float(np.hypot(half_l, half_w)) + resolution_m
    h, wd = shape[0], shape[1]
    ox, oy = float(origin_xy[0]), float(origin_xy[1])
    ix0 = max(int(np.floor((poses[:, 0].min() - rad - ox) / resolution_m)), 0)
    iy0 = max(int(np.floor((poses[:, 1].min() - rad - oy) / resolution_m)), 0)
    ix1 = min(int(np.ceil((poses[:, 0].max() + rad - ox) / resolution_m)), wd)
    iy1 = min(int(np.ceil((poses[:, 1].max() + rad - oy) / resolution_m)), h)
    if ix1 <= ix0 or iy1 <= iy0:
        return None
    cx = ox + (np.arange(ix0, ix1) + 0.5) * resolution_m
    cy = oy + (np.arange(iy0, iy1) + 0.5) * resolution_m
    return (iy0, iy1, ix0, ix1), cx, cy


def swept_onto_lethal(lethal: NDArray[np.bool_], cx: NDArray[np.float64], cy: NDArray[np.float64],
                      poses: NDArray[np.float64], half_l: float, half_w: float, cell_m: float,
                      outline: tuple[float, float, float] | None = None) -> bool:
    """Whether the body at ``poses[1:]`` (K, 3) covers a cell of ``lethal`` (h, w) that it does not cover at
    ``poses[0]``; ``cx`` (w,), ``cy`` (h,) are the cells' centres and ``cell_m`` the cell rule of
    :func:`rect_mask`. With ``outline = (half_l, half_w, cell_m)`` of a smaller rectangle inside the body (and
    its own cell rule), also whether that outline at ``poses[1:]`` covers a cell the body covers at ``poses[0]``
    and the outline does not. The kernel of :func:`command_enters_lethal` and of the turn-in-place check."""
    if not lethal.any():
        return False
    now = rect_mask(cx[None, :] - poses[0, 0], cy[:, None] - poses[0, 1], poses[0, 2], half_l, half_w, cell_m)
    new = lethal & ~now
    near = None
    if outline is not None:
        near = lethal & now & ~rect_mask(cx[None, :] - poses[0, 0], cy[:, None] - poses[0, 1], poses[0, 2],
                                         outline[0], outline[1], outline[2])
        if not near.any():
            near = None
    any_new = bool(new.any())
    if not any_new and near is None:
        return False
    for px, py, pp in poses[1:, :3]:
        dx, dy = cx[None, :] - px, cy[:, None] - py
        if any_new and (new & rect_mask(dx, dy, pp, half_l, half_w, cell_m)).any():
            return True
        if near is not None and (near & rect_mask(dx, dy, pp, outline[0], outline[1], outline[2])).any():
            return True
    return False
