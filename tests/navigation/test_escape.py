"""plan_escape: the search for small moves out of a pocket, on the collision monitor's own check."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.navigation.escape import plan_escape
from zestnav.navigation.outline_checks import command_enters_lethal

RES = 0.1
HALF_L, HALF_W = 0.32, 0.225  # the robot's outline (0.54 x 0.35 m) plus the monitor's 0.05 m margin


def _grid(shape=(40, 40)):
    return np.zeros(shape, dtype=bool)


def _fill(lethal, x0, x1, y0, y1):
    """Cells whose centres lie in [x0, x1] x [y0, y1] (metres) become lethal."""
    xs = (np.arange(lethal.shape[1]) + 0.5) * RES
    ys = (np.arange(lethal.shape[0]) + 0.5) * RES
    lethal[np.ix_((ys >= y0) & (ys <= y1), (xs >= x0) & (xs <= x1))] = True


def _replay(lethal, state, plan):
    """Drive the plan's moves with the monitor's check of each; the poses after every move."""
    pose = np.asarray(state, dtype=float)
    poses = [pose]
    for m in plan.moves:
        assert not command_enters_lethal(lethal, (0.0, 0.0), RES, pose, (m.v_mps, m.omega_radps), m.duration_s,
                                         min(0.05, m.duration_s), HALF_L, HALF_W)
        if m.v_mps:
            d = m.v_mps * m.duration_s
            pose = np.array([pose[0] + d * np.cos(pose[2]), pose[1] + d * np.sin(pose[2]), pose[2]])
        else:
            pose = np.array([pose[0], pose[1], pose[2] + m.omega_radps * m.duration_s])
        poses.append(pose)
    return poses


def _pocket():
    """A robot at (2.0, 2.0) facing east, its bumper 0.03 m short of a wall at x >= 2.35 m; boxes beside its
    front corners (y 1.55-1.75 and 2.25-2.45, x 2.2-2.35) so that it cannot turn on the spot either way."""
    lethal = _grid()
    _fill(lethal, 2.35, 2.8, 1.0, 3.0)
    _fill(lethal, 2.2, 2.35, 1.55, 1.75)
    _fill(lethal, 2.2, 2.35, 2.25, 2.45)
    return lethal, np.array([2.0, 2.0, 0.0])


def test_the_pocket_blocks_every_forward_and_turning_command():
    lethal, state = _pocket()
    for command in ((0.15, 0.0), (0.0, 0.5), (0.0, -0.5), (0.3, 0.5), (0.3, -0.5)):
        assert command_enters_lethal(lethal, (0.0, 0.0), RES, state, command, 0.5, 0.05, HALF_L, HALF_W)
    assert not command_enters_lethal(lethal, (0.0, 0.0), RES, state, (-0.15, 0.0), 0.5, 0.05, HALF_L, HALF_W)


def test_escape_backs_out_of_a_pocket_turns_to_the_target_and_drives_on():
    lethal, state = _pocket()
    target = np.array([1.5, 3.2])  # the path goes back and round the wall, north-west of the robot
    plan = plan_escape(lethal, (0.0, 0.0), RES, state, target, HALF_L, HALF_W)
    assert plan.found and plan.expansions > 0
    assert plan.moves[0].v_mps < 0 and plan.moves[0].omega_radps == 0.0  # backwards first: no turn is free here
    assert any(m.omega_radps > 0 for m in plan.moves)  # north-west is counter-clockwise of east
    last = plan.moves[-1]
    assert last.v_mps > 0 and last.omega_radps == 0.0 and last.duration_s * last.v_mps >= 0.4 - 1e-9
    poses = _replay(lethal, state, plan)  # every move passes the monitor's check
    np.testing.assert_allclose(poses[-1], plan.end_pose, atol=1e-9)
    before_last = poses[-2]  # where the drive ahead starts: facing the target
    d = target - before_last[:2]
    err = (np.arctan2(d[1], d[0]) - before_last[2] + np.pi) % (2 * np.pi) - np.pi
    assert abs(err) <= 0.3 + 1e-9
    assert plan.duration_s == pytest.approx(sum(m.duration_s for m in plan.moves))


def test_escape_from_a_start_that_faces_a_free_way_is_the_drive_ahead_alone():
    lethal = _grid()
    _fill(lethal, 1.0, 3.0, 0.5, 1.3)  # something lethal nearby, not in the way
    plan = plan_escape(lethal, (0.0, 0.0), RES, (2.0, 2.0, 0.0), (3.5, 2.1), HALF_L, HALF_W, clear_ahead_m=0.5)
    assert plan.found and plan.expansions == 0 and len(plan.moves) == 1
    assert plan.moves[0].v_mps == pytest.approx(0.15) and plan.moves[0].duration_s == pytest.approx(0.5 / 0.15)
    np.testing.assert_allclose(plan.end_pose, [2.5, 2.0, 0.0], atol=1e-12)


def test_escape_finds_nothing_when_the_robot_is_boxed_in():
    lethal, state = _pocket()
    _fill(lethal, 1.4, 1.62, 1.0, 3.0)  # a wall 0.06 m behind the rear bumper too
    _fill(lethal, 1.4, 2.8, 2.3, 2.5)
    _fill(lethal, 1.4, 2.8, 1.5, 1.7)
    plan = plan_escape(lethal, (0.0, 0.0), RES, state, (1.5, 3.2), HALF_L, HALF_W)
    assert not plan.found and plan.moves == () and plan.end_pose is None


def test_escape_does_not_modify_its_inputs():
    lethal, state = _pocket()
    before, s_before = lethal.copy(), state.copy()
    plan_escape(lethal, (0.0, 0.0), RES, state, (1.5, 3.2), HALF_L, HALF_W)
    np.testing.assert_array_equal(lethal, before)
    np.testing.assert_array_equal(state, s_before)


@pytest.mark.parametrize("kwargs, match", [
    ({"lethal": np.zeros((4, 4))}, "lethal"),
    ({"state": (1.0, np.nan, 0.0)}, "state"),
    ({"target_xy": (1.0,)}, "target_xy"),
    ({"step_m": 0.0}, "step_m"),
    ({"reverse_cost": -1.0}, "reverse_cost"),
    ({"max_expansions": 0}, "max_expansions"),
    ({"cells": "corners"}, "cells"),
])
def test_escape_rejects_bad_input_by_name(kwargs, match):
    args = {"lethal": _grid(), "origin_xy": (0.0, 0.0), "resolution_m": RES, "state": (2.0, 2.0, 0.0),
            "target_xy": (3.0, 2.0), "half_length_m": HALF_L, "half_width_m": HALF_W}
    extra = {k: kwargs.pop(k) for k in list(kwargs) if k not in args}
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        plan_escape(**args, **extra)


def test_forward_blocked_cells_stop_the_drive_ahead_but_not_the_moves_backwards():
    # free ground ahead on the lethal cells, but never seen from x = 2.4 m: without forward_blocked the drive
    # ahead alone, into the band; with it the robot first backs off far enough that its 0.4 m stop short of it
    lethal = _grid()
    unseen = _grid()
    _fill(unseen, 2.4, 3.0, 0.0, 4.0)
    free = plan_escape(lethal, (0.0, 0.0), RES, (2.0, 2.0, 0.0), (3.5, 2.0), HALF_L, HALF_W)
    assert free.found and len(free.moves) == 1 and free.end_pose[0] + HALF_L > 2.45
    blocked = plan_escape(lethal, (0.0, 0.0), RES, (2.0, 2.0, 0.0), (3.5, 2.0), HALF_L, HALF_W,
                          forward_blocked=unseen)
    assert blocked.found and blocked.moves[0].v_mps < 0 and blocked.end_pose[0] + HALF_L < 2.45
    assert command_enters_lethal(unseen, (0.0, 0.0), RES, (2.0, 2.0, 0.0), (0.15, 0.0), 0.4 / 0.15, 0.05,
                                 HALF_L, HALF_W)  # the free plan's drive is one the check refuses
    # the pocket with unseen ground right behind it (where a wall boxed it in above): backing into it is allowed
    lethal, state = _pocket()
    behind = _grid()
    _fill(behind, 1.4, 1.62, 1.0, 3.0)
    plan = plan_escape(lethal, (0.0, 0.0), RES, state, (1.5, 3.2), HALF_L, HALF_W, forward_blocked=behind)
    assert plan.found and plan.moves[0].v_mps < 0
    poses = _replay(lethal, state, plan)
    for pose, m in zip(poses[:-1], plan.moves):  # no forward move newly enters the unseen cells
        if m.v_mps > 0:
            assert not command_enters_lethal(lethal | behind, (0.0, 0.0), RES, pose, (m.v_mps, 0.0), m.duration_s,
                                             min(0.05, m.duration_s), HALF_L, HALF_W)


def test_forward_blocked_must_match_the_lethal_cells():
    with pytest.raises(InputError, match="forward_blocked"):
        plan_escape(_grid(), (0.0, 0.0), RES, (2.0, 2.0, 0.0), (3.0, 2.0), HALF_L, HALF_W,
                    forward_blocked=np.zeros((4, 4), dtype=bool))
