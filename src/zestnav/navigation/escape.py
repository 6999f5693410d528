"""A short manoeuvre out of a pocket: the collision monitor's vetoes turned into a search.

A robot the collision monitor keeps vetoing (its controller asks for a motion that would put the body
onto a lethal cell) can stand between two turns it may not make and a forward move it may not make,
while a move backwards and a turn would free it (docs/navigation.md, sessions 25 and 31).
:func:`plan_escape` searches, on the monitor's own lethal cells and with the monitor's own check
(:func:`zestnav.navigation.outline_checks.command_enters_lethal`), for the cheapest sequence of small
moves (forward, backward, turn in place either way) after which the robot faces a target point (the
path ahead) with the ground in front of it free. It is a uniform-cost search over poses, as the
recovery behaviours of Nav2 (back up, spin) chained towards a goal instead of run blind.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.validation import as_float_array, as_pose2d

__all__ = ["EscapeMove", "EscapePlan", "plan_escape"]


@dataclass(frozen=True)
class EscapeMove:
    """One command of an escape: ``(v_mps, omega_radps)`` held for ``duration_s``."""

    v_mps: float
    omega_radps: float
    duration_s: float


@dataclass(frozen=True)
class EscapePlan:
    """What :func:`plan_escape` found.

    Attributes
    ----------
    found : bool
        Whether a pose meeting the goal test was reached.
    moves : tuple of EscapeMove
        The commands to hold in order (consecutive equal moves merged, turns up to a quarter turn each),
        the last one the drive ahead; empty when nothing was found.
    end_pose : (3,) ndarray or None
        The pose after the moves (None when not found).
    expansions : int
        Poses expanded by the search.
    """

    found: bool
    moves: tuple[EscapeMove, ...]
    end_pose: NDArray[np.float64] | None
    expansions: int

    @property
    def duration_s(self) -> float:
        """Total time the moves take, seconds."""
        return float(sum(m.duration_s for m in self.moves))


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


def plan_escape(lethal: NDArray[np.bool_], origin_xy: ArrayLike, resolution_m: float, state: ArrayLike,
                target_xy: ArrayLike, half_length_m: float, half_width_m: float, *, cells: str = "centre",
                step_m: float = 0.1, turn_rad: float = 0.25, v_mps: float = 0.15, omega_radps: float = 0.5,
                heading_tol_rad: float = 0.3, clear_ahead_m: float = 0.4, max_travel_m: float = 1.0,
                reverse_cost: float = 2.0, turn_cost_per_rad: float = 0.4,
                max_expansions: int = 3000, forward_blocked: NDArray[np.bool_] | None = None,
                outline_half_m: ArrayLike | None = None) -> EscapePlan:
    """The cheapest sequence of small moves after which the robot faces ``target_xy``, then ``clear_ahead_m`` ahead.

    Moves: forward or backward ``step_m`` at ``v_mps``, or a turn in place of ``turn_rad`` at
    ``omega_radps`` either way. Each move is valid when
    :func:`~zestnav.navigation.outline_checks.command_enters_lethal` (the collision monitor's check, with
    ``cells``) finds that holding it for its duration puts the body onto no lethal cell it was not on
    at the move's start (a forward move, with ``forward_blocked``, onto none of those cells either). The
    goal test at a pose: the bearing to ``target_xy`` lies within ``heading_tol_rad`` of the heading, and
    driving ``clear_ahead_m`` straight ahead is valid too.
    Cost: metres driven (backwards times ``reverse_cost``) plus ``turn_cost_per_rad`` per radian
    turned. Poses are told apart at 0.05 m and ``turn_rad``; the search stays within
    ``max_travel_m`` of the start and stops after ``max_expansions`` poses. The plan ends with the drive
    ``clear_ahead_m`` ahead that the goal test checked (so that the robot leaves the pocket rather than
    hand back to a controller whose command the monitor vetoed there); a start that meets the goal test
    gets that drive alone.

    Parameters
    ----------
    lethal : (H, W) bool
        Cells the body must not enter (the collision monitor's).
    origin_xy : (2,) array_like
        Map coordinates of the grid's lower-left corner, metres.
    resolution_m : float
        Cell size, metres (> 0).
    state : (3,) array_like
        Start pose ``(x, y, psi)`` in the map frame.
    target_xy : (2,) array_like
        Point to face at the end (a point of the path ahead), map frame, metres.
    half_length_m, half_width_m : float
        Half-sizes of the checked body, metres (> 0).
    cells : {"centre", "overlap"}
        When a cell counts as under the body (as ``command_enters_lethal``).
    step_m, turn_rad, v_mps, omega_radps, heading_tol_rad, clear_ahead_m, max_travel_m : float
        Move sizes and speeds, the goal test and the search radius (all > 0).
    reverse_cost, turn_cost_per_rad : float
        Cost of a metre backwards (a metre forwards costs 1) and of a radian turned (>= 0).
    max_expansions : int
        Search budget (>= 1).
    forward_blocked : (H, W) bool, optional
        Cells that the forward moves (the steps forwards and the drive ahead) must not enter either, though
        turns and moves backwards may: ground no sensor has seen, which the robot should not drive into
        blind (the navigator's ``escape_avoid_unseen``). None: only ``lethal``.
    outline_half_m : (2,) array_like, optional
        ``(half_length, half_width)`` of the robot's bare outline, metres, no larger than the checked body: a
        move is also invalid when it brings that outline, with the overlap rule, onto any part of a lethal
        cell it does not overlap at the move's start (the navigator's ``command_check_outline_overlap``).

    Returns
    -------
    EscapePlan

    Raises
    ------
    InputError
        ``lethal`` not a 2-D bool array, or ``forward_blocked`` not a bool array of its shape; a state, target or
        origin of the wrong shape or not finite; a non-positive size, speed, tolerance or budget; a negative cost;
        an unknown ``cells`` rule; an outline larger than the body.
    """
    from zestnav.navigation.outline_checks import command_sweeps_onto_lethal, outline_half_sizes

    lethal = np.asarray(lethal)
    if lethal.ndim != 2 or lethal.dtype != np.bool_:
        raise InputError(f"lethal: expected a 2-D bool array, got shape {lethal.shape}, dtype {lethal.dtype}")
    if forward_blocked is not None:
        forward_blocked = np.asarray(forward_blocked)
        if forward_blocked.shape != lethal.shape or forward_blocked.dtype != np.bool_:
            raise InputError(f"forward_blocked: expected a bool array of lethal's shape {lethal.shape}, got shape "
                             f"{forward_blocked.shape}, dtype {forward_blocked.dtype}")
        forward_lethal = lethal | forward_blocked
    else:
        forward_lethal = lethal
    s0 = as_pose2d(state, "state")
    target = as_float_array(target_xy, "target_xy", shape=(2,))
    origin = as_float_array(origin_xy, "origin_xy", shape=(2,))
    for name, val in (("resolution_m", resolution_m), ("half_length_m", half_length_m),
                      ("half_width_m", half_width_m), ("step_m", step_m), ("turn_rad", turn_rad),
                      ("v_mps", v_mps), ("omega_radps", omega_radps), ("heading_tol_rad", heading_tol_rad),
                      ("clear_ahead_m", clear_ahead_m), ("max_travel_m", max_travel_m)):
        if not np.isfinite(val) or val <= 0:
            raise InputError(f"{name}: must be a finite number > 0, got {val!r}")
    for name, val in (("reverse_cost", reverse_cost), ("turn_cost_per_rad", turn_cost_per_rad)):
        if not np.isfinite(val) or val < 0:
            raise InputError(f"{name}: must be a finite number >= 0, got {val!r}")
    if int(max_expansions) < 1:
        raise InputError(f"max_expansions: must be >= 1, got {max_expansions!r}")
    if cells not in ("centre", "overlap"):
        raise InputError(f"cells: expected 'centre' or 'overlap', got {cells!r}")

    own = None if outline_half_m is None else outline_half_sizes(outline_half_m, half_length_m, half_width_m)

    cell_m = resolution_m if cells == "overlap" else 0.0

    def enters(pose: NDArray[np.float64], v: float, w: float, duration: float) -> bool:
        # command_enters_lethal's kernel: the arguments are validated once above, not at every move tried
        cells_hit = forward_lethal if v > 0 else lethal
        u = np.array([v, w])
        if command_sweeps_onto_lethal(cells_hit, origin, resolution_m, pose, u, duration, min(0.05, duration),
                                      half_length_m, half_width_m, cell_m):
            return True
        return own is not None and command_sweeps_onto_lethal(cells_hit, origin, resolution_m, pose, u, duration,
                                                              min(0.05, duration), own[0], own[1], resolution_m)

    def goal(pose: NDArray[np.float64]) -> bool:
        d = target - pose[:2]
        if np.hypot(*d) < 1e-6 or abs(_wrap(float(np.arctan2(d[1], d[0])) - pose[2])) > heading_tol_rad:
            return False
        return not enters(pose, v_mps, 0.0, clear_ahead_m / v_mps)

    ahead = EscapeMove(v_mps, 0.0, clear_ahead_m / v_mps)

    def drive_ahead(p: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([p[0] + clear_ahead_m * np.cos(p[2]), p[1] + clear_ahead_m * np.sin(p[2]), p[2]])

    if goal(s0):
        return EscapePlan(True, (ahead,), drive_ahead(s0), 0)
    t_step, t_turn = step_m / v_mps, turn_rad / omega_radps
    moves = ((v_mps, 0.0, t_step, step_m), (-v_mps, 0.0, t_step, reverse_cost * step_m),
             (0.0, omega_radps, t_turn, turn_cost_per_rad * turn_rad),
             (0.0, -omega_radps, t_turn, turn_cost_per_rad * turn_rad))
    n_head = max(1, int(round(2.0 * np.pi / turn_rad)))

    def key(p: NDArray[np.float64]) -> tuple[int, int, int]:
        return (int(round(p[0] / 0.05)), int(round(p[1] / 0.05)), int(round(p[2] / (2.0 * np.pi / n_head))) % n_head)

    poses: list[NDArray[np.float64]] = [s0.copy()]
    parent: list[tuple[int, int]] = [(-1, -1)]
    best = {key(s0): 0.0}
    heap: list[tuple[float, int]] = [(0.0, 0)]
    expansions = 0
    end = -1
    while heap and expansions < int(max_expansions):
        c, i = heapq.heappop(heap)
        p = poses[i]
        if c > best.get(key(p), np.inf) + 1e-12:
            continue
        if i > 0 and goal(p):
            end = i
            break
        expansions += 1
        for m, (v, w, dur, cost) in enumerate(moves):
            if v != 0.0:
                q = np.array([p[0] + np.cos(p[2]) * v * dur, p[1] + np.sin(p[2]) * v * dur, p[2]])
                if np.hypot(q[0] - s0[0], q[1] - s0[1]) > max_travel_m:
                    continue
            else:
                q = np.array([p[0], p[1], _wrap(p[2] + w * dur)])
            k, nc = key(q), c + cost
            if nc >= best.get(k, np.inf) - 1e-12:
                continue
            if enters(p, v, w, dur):
                continue
            best[k] = nc
            poses.append(q)
            parent.append((i, m))
            heapq.heappush(heap, (nc, len(poses) - 1))
    if end < 0:
        return EscapePlan(False, (), None, expansions)
    seq: list[int] = []
    j = end
    while parent[j][0] >= 0:
        seq.append(parent[j][1])
        j = parent[j][0]
    seq.reverse()
    merged: list[EscapeMove] = []
    for m in seq:
        v, w, dur, _ = moves[m]
        # a turn is merged only up to a quarter turn, so that its progress (the wrapped change of heading) is
        # measurable by whoever drives it
        if (merged and merged[-1].v_mps == v and merged[-1].omega_radps == w
                and (w == 0.0 or abs(w) * (merged[-1].duration_s + dur) <= 0.5 * np.pi + 1e-9)):
            merged[-1] = EscapeMove(v, w, merged[-1].duration_s + dur)
        else:
            merged.append(EscapeMove(v, w, dur))
    if merged[-1].v_mps == v_mps and merged[-1].omega_radps == 0.0:
        merged[-1] = EscapeMove(v_mps, 0.0, merged[-1].duration_s + ahead.duration_s)
    else:
        merged.append(ahead)
    return EscapePlan(True, tuple(merged), drive_ahead(poses[end]), expansions)
