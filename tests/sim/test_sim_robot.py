"""Kinematic robot: mud gets it stuck, walls stop it, tall grass slows it, limits and arcs."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.robot import RobotConfig
from zestnav.sim.robot import Robot, reached_goal, unicycle_step
from zestnav.sim.world import World


def strip_world(band_class=None, band_x=(3.0, 3.5), base=1):
    cm = np.full((60, 200), base, dtype=np.int32)  # 10 m x 3 m
    if band_class is not None:
        cm[:, int(band_x[0] / 0.05):int(band_x[1] / 0.05)] = band_class
    return World(class_map=cm, resolution_m=0.05, origin_xy=(0.0, 0.0), start=(1.0, 1.5, 0.0), goal=(9.0, 1.5, 0.5))


def drive(robot, world, state, command, n, dt=0.05):
    events = []
    for _ in range(n):
        r = robot.step(state, command, dt, world)
        state = r.state
        events.append(r.event)
        if r.event != "none":
            break
    return state, events, r


def test_stuck_in_mud():
    w = strip_world(band_class=6)
    robot = Robot()
    state, events, r = drive(robot, w, w.start, (1.0, 0.0), 200)
    assert events[-1] == "hazard" and r.contact_class == 6
    front = state[0] + robot.robot.length_m / 2
    assert 3.0 <= front <= 3.0 + 0.05  # stopped as soon as the footprint entered the mud
    r2 = robot.step(state, (1.0, 0.0), 0.05, w)
    assert r2.event == "hazard" and np.array_equal(r2.state, state) and r2.distance_m == 0.0


def test_blocked_by_wall():
    w = strip_world(band_class=10)
    robot = Robot()
    state, events, r = drive(robot, w, w.start, (1.0, 0.0), 200)
    assert events[-1] == "collision" and r.contact_class == 10
    front = state[0] + robot.robot.length_m / 2
    assert 3.0 - 0.03 <= front < 3.0  # last collision-free sub-step, just short of the wall
    r2 = robot.step(state, (-0.5, 0.0), 0.1, w)  # backing off is allowed
    assert r2.event == "none" and r2.state[0] < state[0]


def test_leaving_the_world_is_a_collision():
    w = strip_world()
    r = Robot().step((0.4, 1.5, 0.0), (-1.0, 0.0), 0.2, w)
    assert r.event == "collision" and r.contact_class == 0


def test_speed_factor_in_tall_grass():
    w_grass = strip_world(base=4)
    w_pave = strip_world(base=1)
    robot = Robot()
    g = robot.step(w_grass.start, (0.8, 0.0), 0.5, w_grass)
    p = robot.step(w_pave.start, (0.8, 0.0), 0.5, w_pave)
    sf = w_grass.terrains.by_name("tall_grass").speed_factor
    assert g.event == "none" and g.speed_factor == pytest.approx(sf)
    assert g.state[0] - 1.0 == pytest.approx(0.8 * 0.5 * sf)
    assert p.state[0] - 1.0 == pytest.approx(0.4)


def test_limits_and_exact_arc():
    cm = np.full((200, 200), 1, dtype=np.int32)
    w = World(class_map=cm, resolution_m=0.05, origin_xy=(-5.0, -5.0), start=(0.0, 0.0, 0.0), goal=(3.0, 3.0, 0.5))
    robot = Robot(RobotConfig(max_speed_mps=1.0, max_yaw_rate_radps=1.0))
    r = robot.step(w.start, (5.0, -9.0), 0.1, w)
    assert np.allclose(r.command, [1.0, -1.0])
    s = unicycle_step(np.zeros(3), 1.0, 1.0, np.pi / 2)
    assert np.allclose(s, [1.0, 1.0, np.pi / 2])
    q = robot.step(w.start, (1.0, 1.0), np.pi / 2, w)
    assert np.allclose(q.state, [1.0, 1.0, np.pi / 2], atol=1e-9)
    assert q.distance_m == pytest.approx(np.pi / 2)


def test_goal_check_and_bad_input():
    w = strip_world()
    assert reached_goal((9.3, 1.6, 0.0), w) and not reached_goal((8.0, 1.5, 0.0), w)
    robot = Robot()
    with pytest.raises(InputError, match="dt_s"):
        robot.step(w.start, (1.0, 0.0), 0.0, w)
    with pytest.raises(InputError, match="command"):
        robot.step(w.start, (np.nan, 0.0), 0.1, w)
    with pytest.raises(InputError, match="state"):
        robot.step((1.0, 2.0), (1.0, 0.0), 0.1, w)
    with pytest.raises(InputError, match="world: expected a zestnav.sim.World"):
        robot.step(w.start, (1.0, 0.0), 0.1, None)
    with pytest.raises(InputError, match="robot: expected a RobotConfig"):
        Robot({"length_m": 0.5})
    with pytest.raises(InputError, match="config: expected a SimRobotConfig"):
        Robot(None, "fast")
    with pytest.raises(InputError, match="world"):
        robot.footprint_status(w.start, w.class_map)
    with pytest.raises(InputError, match="world"):
        reached_goal(w.start, {"goal": (0.0, 0.0, 1.0)})
