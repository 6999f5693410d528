"""The map-to-planning-grid rules of the navigator: pure array-in/array-out functions on grid layers.

:class:`~zestnav.navigation.navigator.ZestNavigator` builds its planning grid from the 2-D grid of
the voxel map (``mapping.compress_pillars``) with these rules, each switched and sized by a
``navigation`` key (docs/navigation.md, "Map-based methods"): hole filling of never-observed cells
(:func:`fill_unobserved`), the hazard shadow by the nearest labelled ground
(:func:`nearest_hazard_shadow`), what was inferred rather than seen (:func:`inferred_cells`), the
vegetation release of the occupancy veto (:func:`release_vegetation_veto`), the obstacle shadow
(:func:`obstacle_shadow`), the hazard prior along a labelled hazard (:func:`hazard_axis`,
:func:`hazard_prior`), lethal speckle removal (:func:`denoise_lethal_islands`) and the CVaR margins
(:func:`supported_lethal`, :func:`soft_cvar_margin`). Layers are ``(H, W)`` float arrays of one grid
(row = y, column = x, ``resolution_m`` per cell); no function changes its inputs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap

__all__ = [
    "crop_grid", "clamp_goal_to_grid", "connected_to", "disc_mask", "fill_unobserved", "nearest_hazard_shadow",
    "inferred_cells", "release_vegetation_veto", "SHADOW_MAX_MEAN", "VEGETATION_REACH_M", "obstacle_shadow",
    "within_m", "hazard_axis", "hazard_prior", "denoise_lethal_islands", "cvar_margin", "supported_lethal",
    "soft_cvar_margin",
]


def crop_grid(grid: GridMap, center_xy: ArrayLike, size_m: float) -> GridMap:
    """The square window of ``grid`` (side ``size_m``) centred on ``center_xy``, clipped to the grid."""
    c = np.asarray(center_xy, dtype=np.float64).reshape(2)
    h, w = grid.shape
    r = grid.resolution_m
    half = int(np.ceil(0.5 * size_m / r))
    iy, ix = grid.world_to_cell(c)
    y0, y1 = max(0, int(iy) - half), min(h, int(iy) + half)
    x0, x1 = max(0, int(ix) - half), min(w, int(ix) + half)
    if y1 <= y0 or x1 <= x0:
        raise InputError(f"center_xy: {c.tolist()} is outside the grid {grid.extent_xy}")
    layers = {k: v[y0:y1, x0:x1] for k, v in grid.layers.items()}
    origin = grid.origin_xy + np.array([x0 * r, y0 * r])
    return GridMap(layers=layers, resolution_m=r, origin_xy=origin)


def clamp_goal_to_grid(grid: GridMap, goal_xy: NDArray[np.float64], margin_m: float) -> NDArray[np.float64]:
    x0, x1, y0, y1 = grid.extent_xy
    m = min(margin_m, 0.25 * (x1 - x0), 0.25 * (y1 - y0))
    return np.array([np.clip(goal_xy[0], x0 + m, x1 - m), np.clip(goal_xy[1], y0 + m, y1 - m)])


def connected_to(obstacle: NDArray[np.bool_], seeds: NDArray[np.bool_], within: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Cells of ``obstacle & within`` 8-connected (inside ``within``) to an obstacle cell of ``seeds``.

    All arrays (h, w) bool; returns (h, w) bool (all False when no seed cell is an obstacle).
    """
    from scipy import ndimage

    cand = obstacle & within
    if not (cand & seeds).any():
        return np.zeros_like(cand)
    labels, _ = ndimage.label(cand, structure=np.ones((3, 3), dtype=bool))
    keep = np.unique(labels[cand & seeds])
    return np.isin(labels, keep[keep > 0])


def disc_mask(radius_m: float, resolution_m: float) -> NDArray[np.bool_] | None:
    k = int(np.floor(radius_m / resolution_m + 1e-9))
    if k < 1:
        return None
    yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
    return (xx * xx + yy * yy) <= k * k


def fill_unobserved(cvar: NDArray[np.float64], count: NDArray[np.float64], radius_m: float,
                    resolution_m: float, sources: NDArray[np.bool_] | None = None,
                    targets: NDArray[np.bool_] | None = None, lethal_below: float | None = None,
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Give never-observed cells near observed ones the worst CVaR and the lowest count around them.

    Depth and LiDAR points are sparse at range (a 10 cm grid seen from 4 m at a grazing angle
    gets stripes, not a surface), and label erosion at region boundaries leaves more holes.
    A hole keeps the prior's CVaR and, being unobserved, is valid for the planner: a mud patch
    seen as stripes would let a path through. Here a cell with ``count == 0`` that has an
    observed cell (``count > 0``, finite CVaR) within ``radius_m`` takes the minimum CVaR and
    the minimum count of the observed cells in that disc (conservative inpainting); cells
    farther from any observation keep the prior.

    Parameters
    ----------
    cvar, count : (H, W) float
        Grid layers (not modified).
    radius_m : float
        Disc radius, metres; below one cell nothing changes.
    resolution_m : float
    sources : (H, W) bool, optional
        Only observed cells where this is True give their values (default: every observed cell).
    targets : (H, W) bool, optional
        Only never-observed cells where this is True are filled (default: every one).
    lethal_below : float, optional
        Fill with lethal values (CVaR below this) only the holes *enclosed* by lethal sources:
        those inside the morphological closing (dilation, then erosion, by the disc) of the
        lethal sources, such as the gaps between stripes of labels on a mud patch. A hole on the
        outer edge of a lethal patch takes the worst non-lethal source in its disc instead, or
        stays unobserved when there is none, so that the filling closes gaps without growing the
        patch by ``radius_m``. Default: every hole takes the worst source (the plain fill).

    Returns
    -------
    (cvar, count) : two (H, W) float arrays
    """
    from scipy import ndimage

    disc = disc_mask(radius_m, resolution_m)
    if disc is None:
        return cvar, count
    src = (count > 0) & np.isfinite(cvar)
    if sources is not None:
        src &= sources
    worst = ndimage.minimum_filter(np.where(src, cvar, np.inf), footprint=disc, mode="nearest")
    fewest = ndimage.minimum_filter(np.where(src, count, np.inf), footprint=disc, mode="nearest")
    hole = (count <= 0) & np.isfinite(worst)
    if targets is not None:
        hole &= targets
    if lethal_below is None:
        return np.where(hole, worst, cvar), np.where(hole, fewest, count)
    lethal_src = src & (cvar < lethal_below)
    enclosed = ndimage.binary_erosion(ndimage.binary_dilation(lethal_src, structure=disc), structure=disc,
                                      border_value=1)
    safe = src & ~lethal_src
    worst_safe = ndimage.minimum_filter(np.where(safe, cvar, np.inf), footprint=disc, mode="nearest")
    fewest_safe = ndimage.minimum_filter(np.where(safe, count, np.inf), footprint=disc, mode="nearest")
    plain = hole & ((worst >= lethal_below) | enclosed)  # no lethal source near, or a gap between them
    edge = hole & ~plain & np.isfinite(worst_safe)  # outside the lethal patch: the safe sources decide
    cv = np.where(plain, worst, np.where(edge, worst_safe, cvar))
    cn = np.where(plain, fewest, np.where(edge, fewest_safe, count))
    return cv, cn


def nearest_hazard_shadow(cvar: NDArray[np.float64], count: NDArray[np.float64], labelled_flat: NDArray[np.bool_],
                          hazard: NDArray[np.bool_], targets: NDArray[np.bool_], radius_m: float,
                          resolution_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The hazard shadow by the nearest labelled flat ground: a target cell takes a hazard's values only when
    the labelled flat cell nearest to it is that hazard.

    :func:`fill_unobserved` (the default shadow) gives a never-seen cell the worst value within the radius,
    so the unseen middle of a ford takes the stream's water from both of its ends, however much of the
    ford's gravel the camera has labelled around it. Here each target cell looks only at the nearest cell
    of ``labelled_flat`` (Euclidean distance on the grid): within ``radius_m`` and in ``hazard``, the target
    takes that cell's CVaR and count; otherwise it is left as it is.

    Parameters
    ----------
    cvar, count : (H, W) float
        Grid layers (not modified).
    labelled_flat : (H, W) bool
        Flat cells answers label (count > 0): water, mud, and the passable ground beside them.
    hazard : (H, W) bool
        The lethal ones among them (the shadow's sources).
    targets : (H, W) bool
        Cells that may take a value (never seen, near labelled vegetation).
    radius_m, resolution_m : float
        The shadow's reach and the cell size, metres.

    Returns
    -------
    (cvar, count) : two (H, W) float arrays
    """
    from scipy import ndimage

    if not hazard.any() or not targets.any() or radius_m < resolution_m:
        return cvar, count
    dist, (iy, ix) = ndimage.distance_transform_edt(~labelled_flat, return_indices=True)
    take = targets & (dist * resolution_m <= radius_m) & hazard[iy, ix] & (count <= 0)
    return np.where(take, cvar[iy, ix], cvar), np.where(take, count[iy, ix], count)


def inferred_cells(grid: GridMap, seen: GridMap) -> NDArray[np.bool_] | None:
    """Cells that hold a value in ``grid`` and none in ``seen``: the values a rule lent, no answer gave.

    ``grid`` is the refined grid, ``seen`` the same grid before the hazard shadow (the pair of
    :meth:`ZestNavigator._refine_geometry_pair`); None when they are one grid or carry no count.

    Raises
    ------
    InputError
        The two grids differ in shape.
    """
    if grid is seen or "count" not in grid or "count" not in seen:
        return None
    if grid.shape != seen.shape:
        raise InputError(f"grid, seen: shapes differ ({grid.shape} vs {seen.shape})")
    return (np.asarray(grid["count"]) > 0) & (np.asarray(seen["count"]) <= 0)


def release_vegetation_veto(occupancy: NDArray[np.float64], cvar: NDArray[np.float64], count: NDArray[np.float64],
                            raised: NDArray[np.bool_], cvar_lethal: float, occupancy_lethal: float = 0.5,
                            ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Let the labels of passable vegetation decide the unlabelled LiDAR hits among them.

    The geometric veto (:func:`zestnav.mapping.pillar.compress_pillars`) keeps an occupied voxel
    that no label covers as an obstacle. On a face of tall grass the camera's points are sparser
    than the LiDAR's (depth stride, label erosion at the ground line) and miss some of the voxels
    the LiDAR hits: each such cell becomes a spot of occupancy, and the inflated footprint joins
    the spots into a wall in front of a passable grass passage. Here a vetoed cell is released
    when its 3 x 3 neighbourhood (itself included) holds raised, labelled cells (``raised`` and
    ``count > 0``) and *all* of them are non-lethal (CVaR at least ``cvar_lethal``): the cell
    takes the worst CVaR and the lowest count among them. A vetoed cell next to a labelled
    obstacle (a rock, a trunk, a box: lethal CVaR), or with no raised labelled neighbour, keeps
    its occupancy.

    Parameters
    ----------
    occupancy, cvar, count : (H, W) float
        Grid layers (not modified).
    raised : (H, W) bool
        Cells whose column rises above the climbable step (occupied voxels above it).
    cvar_lethal : float
        The planner's CVaR threshold.
    occupancy_lethal : float
        Occupancy at or above which a cell is vetoed.

    Returns
    -------
    (occupancy, cvar, count) : three (H, W) float arrays
    """
    from scipy import ndimage

    vetoed = occupancy >= occupancy_lethal
    if not vetoed.any():
        return occupancy, cvar, count
    lab = raised & (count > 0) & np.isfinite(cvar) & ~vetoed
    n_lab = ndimage.convolve(lab.astype(np.int32), np.ones((3, 3), dtype=np.int32), mode="constant")
    bad = ndimage.maximum_filter(lab & (cvar < cvar_lethal), size=3, mode="constant")
    worst = ndimage.minimum_filter(np.where(lab, cvar, np.inf), size=3, mode="constant", cval=np.inf)
    fewest = ndimage.minimum_filter(np.where(lab, count, np.inf), size=3, mode="constant", cval=np.inf)
    rel = vetoed & (n_lab > 0) & ~bad
    if not rel.any():
        return occupancy, cvar, count
    occ = np.where(rel, 0.0, occupancy)
    cv = np.where(rel, np.minimum(np.where(count > 0, cvar, np.inf), worst), cvar)
    cn = np.where(rel, np.where(count > 0, np.minimum(count, fewest), fewest), count)
    return occ, cv, cn


#: Labelled raised cells with a posterior mean below this are solids (rock, trunk), above it vegetation.
SHADOW_MAX_MEAN = 0.3
#: Shadows of solids and hazards fall only on never-seen cells this close to labelled vegetation, metres.
VEGETATION_REACH_M = 0.6


def obstacle_shadow(occupancy: NDArray[np.float64], never_seen: NDArray[np.bool_], obstacle: NDArray[np.bool_],
                    radius_m: float, resolution_m: float) -> NDArray[np.float64]:
    """Occupy never-seen cells within ``radius_m`` of an obstacle (its unseen continuation).

    A rock whose end lies inside tall grass is seen only where it rises out of the grass; the
    rest of it is in no sensor's view and, being unknown, valid for the planner, which then
    grazes the hidden part. Cells that no ray and no label ever reached (``never_seen``) within
    ``radius_m`` of an ``obstacle`` cell get occupancy 1.

    Parameters
    ----------
    occupancy : (H, W) float
        Occupancy layer (not modified).
    never_seen, obstacle : (H, W) bool
    radius_m, resolution_m : float

    Returns
    -------
    (H, W) float
    """
    from scipy import ndimage

    disc = disc_mask(radius_m, resolution_m)
    if disc is None or not obstacle.any():
        return occupancy
    near = ndimage.binary_dilation(obstacle, structure=disc)
    shadow = near & never_seen
    return np.where(shadow, np.maximum(occupancy, 1.0), occupancy) if shadow.any() else occupancy


def within_m(mask: NDArray[np.bool_], radius_m: float, resolution_m: float) -> NDArray[np.bool_]:
    """``(H, W)`` cells whose centre lies within ``radius_m`` of a cell of ``mask`` (``mask`` itself included).

    A Euclidean distance transform: a dilation by a disc of a stream's reach (metres) would be slow.
    """
    from scipy import ndimage

    return ndimage.distance_transform_edt(~mask) * resolution_m <= radius_m


def hazard_axis(hazard: NDArray[np.bool_], window_m: float, resolution_m: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The local direction of a hazard's extent: the major axis of its cells' scatter in a window.

    For every cell, the second moments of the ``hazard`` cells in the square window of side
    ``window_m`` centred on it (box filters of ``1, x, y, x^2, xy, y^2``) give a 2 x 2 covariance
    ``C``; its major eigenvector is the axis along which the hazard runs there (a stream's course,
    a mud patch's long side), and ``1 - lambda_min / lambda_max`` how elongated it is (0: a disc
    or a square, 1: a line).

    Parameters
    ----------
    hazard : (H, W) bool
        Not modified.
    window_m, resolution_m : float
        Window side and cell size, metres.

    Returns
    -------
    axis : (H, W, 2) float
        Unit major axis ``(d_row, d_col)`` per cell (sign arbitrary); zero where the window holds
        fewer than 3 hazard cells.
    elongation : (H, W) float
        ``1 - lambda_min / lambda_max`` in [0, 1]; 0 where ``axis`` is zero.

    Raises
    ------
    InputError
        ``hazard`` is not 2-D, or ``window_m`` is not positive.
    """
    from scipy import ndimage

    m = np.asarray(hazard, dtype=np.float64)
    if m.ndim != 2:
        raise InputError(f"hazard: expected a 2-D mask, got shape {m.shape}")
    if not window_m > 0:
        raise InputError(f"window_m must be positive, got {window_m}")
    size = max(3, int(round(window_m / resolution_m)) | 1)
    rows, cols = np.indices(m.shape, dtype=np.float64)

    def box(a: NDArray[np.float64]) -> NDArray[np.float64]:
        return ndimage.uniform_filter(a, size=size, mode="constant")

    n = box(m)
    with np.errstate(invalid="ignore", divide="ignore"):
        mr, mc = box(m * rows) / n, box(m * cols) / n
        crr = box(m * rows * rows) / n - mr * mr
        ccc = box(m * cols * cols) / n - mc * mc
        crc = box(m * rows * cols) / n - mr * mc
    enough = n * size * size >= 3 - 1e-9
    crr, ccc, crc = (np.where(enough, a, 0.0) for a in (crr, ccc, crc))
    # eigen-decomposition of [[crr, crc], [crc, ccc]]
    half_tr, det = 0.5 * (crr + ccc), crr * ccc - crc * crc
    disc = np.sqrt(np.maximum(half_tr * half_tr - det, 0.0))
    lmax, lmin = half_tr + disc, half_tr - disc
    theta = 0.5 * np.arctan2(2.0 * crc, crr - ccc)  # angle of the major axis from the row axis
    axis = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    ok = enough & (lmax > 1e-12)
    with np.errstate(invalid="ignore", divide="ignore"):
        elongation = np.where(ok, 1.0 - np.maximum(lmin, 0.0) / lmax, 0.0)
    axis[~ok] = 0.0
    return axis, np.clip(elongation, 0.0, 1.0)


def hazard_prior(cvar: NDArray[np.float64], count: NDArray[np.float64], unseen: NDArray[np.bool_],
                 hazard: NDArray[np.bool_], radius_m: float, prior_cvar: float,
                 resolution_m: float, along_cos: float | None = None, axis_window_m: float = 6.0,
                 min_elongation: float = 0.5) -> NDArray[np.float64]:
    """Lower the CVaR of never-observed cells near a hazard to ``prior_cvar``: a cost, not a wall.

    A stream seen in stretches goes on where no sensor has looked (inside tall grass, higher than
    the camera). Never-observed cells keep ``count == 0``, so the planner never treats them as
    lethal through their CVaR (``PlannerConfig.unknown_cvar_lethal``), but its density
    ``exp(-w1 CVaR) + w2 exp(kappa_b - count)`` (DESIGN §5) grows as their CVaR falls: a path
    through the unseen ground beside a known hazard then costs more than one across ground the
    sensors have seen, and a seen crossing wins over a guessed one without walling the robot in
    when there is none.

    Parameters
    ----------
    cvar, count : (H, W) float
        Grid layers (not modified).
    unseen : (H, W) bool
        Cells no ray has reached (only those with ``count <= 0`` among them change).
    hazard : (H, W) bool
        Observed hazard cells (flat, labelled lethal).
    radius_m, prior_cvar, resolution_m : float
    along_cos : float or None
        When given, only cells in the hazard's continuation change: a cell whose offset from its
        nearest hazard cell ``q`` makes an angle with the hazard's local axis at ``q``
        (:func:`hazard_axis`) whose cosine is at least ``along_cos``. A stream seen in stretches goes
        on along its course, not across it: the unseen ground beyond a stretch's end is taxed, the
        unseen far bank beside a seen ford is not. Where the hazard is not elongated there
        (``elongation < min_elongation``: a round mud patch) every direction counts. None = every
        cell within ``radius_m`` (session 27's rule).
    axis_window_m, min_elongation : float
        :func:`hazard_axis`'s window, and the elongation below which a hazard has no axis.

    Returns
    -------
    (H, W) float
        The CVaR layer, ``min(cvar, prior_cvar)`` on the unseen unobserved cells within ``radius_m``
        of a hazard cell (and, with ``along_cos``, in its continuation); the input itself when none is.

    Raises
    ------
    InputError
        The layers differ in shape, or ``along_cos`` is outside [0, 1].
    """
    from scipy import ndimage

    cv = np.asarray(cvar)
    if not (cv.shape == np.shape(count) == np.shape(unseen) == np.shape(hazard)):
        raise InputError(f"cvar, count, unseen, hazard: shapes differ ({cv.shape}, {np.shape(count)}, "
                         f"{np.shape(unseen)}, {np.shape(hazard)})")
    if along_cos is not None and not 0.0 <= along_cos <= 1.0:
        raise InputError(f"along_cos must lie in [0, 1], got {along_cos}")
    if radius_m < resolution_m or not np.any(hazard):
        return cvar
    hz = np.asarray(hazard, dtype=bool)
    if along_cos is None:
        near = within_m(hz, radius_m, resolution_m)
    else:
        dist, (qr, qc) = ndimage.distance_transform_edt(~hz, return_indices=True)
        near = dist * resolution_m <= radius_m
        axis, elongation = hazard_axis(hz, axis_window_m, resolution_m)
        rows, cols = np.indices(hz.shape)
        dr, dc = rows - qr, cols - qc
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.abs(dr * axis[qr, qc, 0] + dc * axis[qr, qc, 1]) / np.hypot(dr, dc)
        along = (cos >= along_cos - 1e-9) | (elongation[qr, qc] < min_elongation)
        near &= along | (dist == 0)  # a hazard cell itself has no offset, hence no direction: near, as without the gate
    near &= np.asarray(unseen, dtype=bool) & (np.asarray(count) <= 0)
    return np.where(near, np.minimum(cv, prior_cvar), cv) if near.any() else cvar


def denoise_lethal_islands(cvar: NDArray[np.float64], count: NDArray[np.float64], candidates: NDArray[np.bool_],
                           blocked: NDArray[np.bool_], cvar_lethal: float, max_cells: int, isolation_cells: int = 1,
                           min_observed_fraction: float = 1.0) -> NDArray[np.float64]:
    """Lift small isolated groups of lethal CVaR in passable ground to their surroundings' worst value.

    A region answer at a class boundary (a segment straddling gravel and water) gives a few cells
    of passable ground a low value; one such cell invalidates every planner node within the
    footprint's circumscribed radius, which closes a ford or a gap. As Nav2's denoise layer removes
    obstacle groups below a minimum size, here an 8-connected group of at most ``max_cells``
    lethal ``candidates`` (observed, ``count > 0``, CVaR below ``cvar_lethal``) is lifted when its
    surroundings (the cells within ``isolation_cells`` of it, a disc, the group excluded) hold no
    other lethal and no ``blocked`` cell, and at least ``min_observed_fraction`` of them are
    observed: the group then takes the minimum CVaR of the observed surrounding cells. A group near
    other lethal cells (the visible edge of a larger hazard, stripes of sparse labels on a patch),
    next to an obstacle or amid unobserved ground is kept.

    Parameters
    ----------
    cvar, count : (H, W) float
        Grid layers (not modified).
    candidates : (H, W) bool
        Cells the filter may lift (e.g. flat cells: label-only extents).
    blocked : (H, W) bool
        Geometric obstacles (occupancy at the veto).
    cvar_lethal : float
    max_cells : int
        Largest group lifted; below 1 nothing changes.
    isolation_cells : int
        >= 1; radius of the surroundings, cells (1: the 8-neighbours).
    min_observed_fraction : float
        In (0, 1]; 1 = every surrounding cell observed (an island enclosed by labels).

    Returns
    -------
    (H, W) float
        The CVaR layer; a new array only when some group was lifted.

    Raises
    ------
    InputError
        The layers differ in shape, or ``isolation_cells`` / ``min_observed_fraction`` are out of range.
    """
    from scipy import ndimage

    cv = np.asarray(cvar)
    cn = np.asarray(count)
    if not (cv.shape == cn.shape == np.shape(candidates) == np.shape(blocked)):
        raise InputError(f"cvar, count, candidates, blocked: shapes differ ({cv.shape}, {cn.shape}, "
                         f"{np.shape(candidates)}, {np.shape(blocked)})")
    if int(isolation_cells) < 1 or not 0.0 < float(min_observed_fraction) <= 1.0:
        raise InputError(f"isolation_cells must be >= 1 and min_observed_fraction in (0, 1], got "
                         f"{isolation_cells}, {min_observed_fraction}")
    if max_cells < 1:
        return cvar
    observed = (cn > 0) & np.isfinite(cv)
    lethal = observed & (cv < cvar_lethal)
    island = lethal & np.asarray(candidates, dtype=bool)
    if not island.any():
        return cvar
    eight = np.ones((3, 3), dtype=bool)
    lab, n = ndimage.label(island, structure=eight)
    sizes = np.bincount(lab.ravel(), minlength=n + 1)
    k_iso = int(isolation_cells)
    disc = eight if k_iso == 1 else disc_mask(k_iso, 1.0)
    # a surrounding cell that disqualifies its group: blocked, or lethal (and not in the group itself)
    bad = np.asarray(blocked, dtype=bool) | lethal
    h, w = cv.shape
    slices = ndimage.find_objects(lab)
    out = None
    for k in np.nonzero(sizes[1:] <= max_cells)[0] + 1:
        sy, sx = slices[k - 1]
        if sy.start < k_iso or sx.start < k_iso or sy.stop + k_iso > h or sx.stop + k_iso > w:
            continue  # its surroundings leave the grid: not known to be isolated
        y0, y1, x0, x1 = sy.start - k_iso, sy.stop + k_iso, sx.start - k_iso, sx.stop + k_iso
        grp = lab[y0:y1, x0:x1] == k
        ring = ndimage.binary_dilation(grp, structure=disc) & ~grp
        if bad[y0:y1, x0:x1][ring].any():
            continue
        seen = observed[y0:y1, x0:x1] & ring
        if seen.sum() < min_observed_fraction * ring.sum() or not seen.any():
            continue
        if out is None:
            out = np.array(cv, dtype=np.float64)
        out[y0:y1, x0:x1][grp] = cv[y0:y1, x0:x1][seen].min()
    return cvar if out is None else out


def cvar_margin(cvar: NDArray[np.float64], observed: NDArray[np.bool_], radius_m: float,
                resolution_m: float) -> NDArray[np.float64]:
    """Min filter of the CVaR of *observed* cells over a disc of ``radius_m``.

    Never-observed cells hold the prior's CVaR (low, since the prior is wide) and are not
    lethal by CVaR; they neither spread into nor receive the margin. NaN cells are ignored.
    """
    from scipy import ndimage

    disc = disc_mask(radius_m, resolution_m)
    if disc is None:
        return cvar
    use = observed & np.isfinite(cvar)
    filled = np.where(use, cvar, np.inf)
    out = ndimage.minimum_filter(filled, footprint=disc, mode="nearest")
    return np.where(use, np.minimum(cvar, out), cvar)


def supported_lethal(cvar: NDArray[np.float64], observed: NDArray[np.bool_], lethal_below: float,
                     radius_m: float, resolution_m: float, min_share: float) -> NDArray[np.bool_]:
    """Observed lethal cells whose neighbourhood agrees: at least ``min_share`` of the observed cells
    within ``radius_m`` (the cell itself included) are lethal too.

    A margin (:func:`soft_cvar_margin`, the hard min filter) grows every lethal source by its
    radius. A speck of lethal labels among passable ones (one mixed region's answer, a few cells
    on a ford) would then close a disc of ground twice that wide; a lethal cell with little
    support keeps its own value but can be left out of the margins' sources.

    Parameters
    ----------
    cvar : (H, W) float
        NaN cells count as not observed.
    observed : (H, W) bool
        Cells whose CVaR is a measurement.
    lethal_below : float
        CVaR below this is lethal.
    radius_m, resolution_m : float
        Neighbourhood disc radius and cell size, metres; a radius below one cell counts the cell alone.
    min_share : float
        In [0, 1]; 0 supports every lethal cell.

    Returns
    -------
    (H, W) bool
        Lethal observed cells with support (a subset of ``observed & (cvar < lethal_below)``).

    Raises
    ------
    InputError
        ``cvar`` and ``observed`` differ in shape, or ``min_share`` lies outside [0, 1].
    """
    from scipy import ndimage

    cv = np.asarray(cvar, dtype=np.float64)
    obs = np.asarray(observed, dtype=bool)
    if cv.shape != obs.shape:
        raise InputError(f"observed: expected shape {cv.shape} like cvar, got {obs.shape}")
    if not (0.0 <= min_share <= 1.0):
        raise InputError(f"min_share: expected a share in [0, 1], got {min_share!r}")
    use = obs & np.isfinite(cv)
    with np.errstate(invalid="ignore"):
        lethal = use & (cv < lethal_below)
    if min_share <= 0.0 or not lethal.any():
        return lethal
    disc = disc_mask(radius_m, resolution_m)
    if disc is None:
        return lethal
    k = disc.astype(np.float64)
    n_lethal = ndimage.convolve(lethal.astype(np.float64), k, mode="constant")
    n_obs = ndimage.convolve(use.astype(np.float64), k, mode="constant")
    return lethal & (n_lethal >= min_share * n_obs - 1e-9)


def soft_cvar_margin(cvar: NDArray[np.float64], observed: NDArray[np.bool_], slope_per_m: float,
                     resolution_m: float, levels: ArrayLike = np.arange(-0.3, 0.61, 0.1)) -> NDArray[np.float64]:
    """Lower each cell's CVaR to the worst observed CVaR nearby plus ``slope_per_m`` per metre of distance.

    ``cvar'(x) = min(cvar(x), min_y [cvar(y) + slope * |x - y|])`` over observed cells ``y``: the
    lower envelope of cones under each observation. A region value's position is uncertain by
    some decimetres (boundaries that miss the class edge, sparse points), so the risk of a cell
    next to mud is higher than its own value says. It acts like a costmap's inflation layer:
    the lethal zone grows by ``(cvar_lethal - cvar(y)) / slope`` around a low cell, and beyond it
    the cost ``exp(-w1 CVaR)`` decays towards the cell's own, so that paths keep to the middle
    of a corridor when there is room and still pass where there is not.

    The envelope is evaluated on level sets (one Euclidean distance transform per level in
    ``levels``): a source ``y`` is counted at the smallest level ``>= cvar(y)``, so the result is
    at most one level spacing above the exact envelope; sources below ``levels[0]`` count as
    ``levels[0]`` (their cone starts higher than exact; they are lethal themselves anyway).

    Parameters
    ----------
    cvar : (H, W) float
    observed : (H, W) bool
        Cells whose CVaR is a measurement (count > 0); only they are sources.
    slope_per_m : float
        > 0; CVaR units per metre.
    resolution_m : float
    levels : (L,) float, increasing

    Returns
    -------
    (H, W) float
        Never above ``cvar``.
    """
    from scipy import ndimage

    lv = np.asarray(levels, dtype=np.float64)
    cv = np.asarray(cvar, dtype=np.float64)
    out = cv.copy()
    src_ok = observed & np.isfinite(cv)
    if not src_ok.any():
        return out
    for tau in lv:
        src = src_ok & (cv <= tau)
        if not src.any():
            continue
        d = ndimage.distance_transform_edt(~src) * resolution_m
        np.minimum(out, tau + slope_per_m * d, out=out)
    return out
