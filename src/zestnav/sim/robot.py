"""Kinematic skid-steer robot of the simulator (a unicycle with limits and terrain effects).

The state is the planar pose ``(x, y, psi)`` in the map frame. A command ``(v, omega)`` is
clipped to the robot's limits (``RobotConfig.max_speed_mps``, ``max_yaw_rate_radps``); the
forward speed is then multiplied by the speed factor of the terrain under the footprint (mean
or minimum over the footprint, ``SimConfig.robot.speed_factor_mode``); the yaw rate is not
scaled. A step is integrated as exact arcs in sub-steps no longer than ``max_substep_m``; after
each sub-step the footprint (the ``length_m x width_m`` rectangle) is checked:

- any part on a solid class or outside the world → event ``"collision"``; the robot stays at
  the last collision-free sub-step pose;
- more than ``hazard_min_fraction`` of it on a hazard class (mud, water) → event
  ``"hazard"``; the robot is stuck there (later steps do not move it and report ``"hazard"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.robot import RobotConfig
from zestnav.sim.config import SimRobotConfig, config_or_default
from zestnav.sim.world import World, as_world, footprint_samples
from zestnav.validation import as_float_array, as_pose2d

__all__ = ["Robot", "StepResult", "Event", "reached_goal", "footprint_classes", "unicycle_step"]

Event = Literal["none", "collision", "hazard"]


@dataclass(frozen=True)
class StepResult:
    """Outcome of :meth:`Robot.step`.

    Attributes
    ----------
    state : (3,) ndarray
        New pose ``(x, y, psi)``.
    event : {"none", "collision", "hazard"}
    speed_factor : float
        Terrain speed factor applied (at the step's start).
    distance_m : float
        Distance actually driven in this step.
    command : (2,) ndarray
        The command after clipping to the limits, before the speed factor.
    contact_class : int
        On ``"collision"``/``"hazard"``: the terrain class that caused it (0 = outside the
        world); 0 otherwise.
    """

    state: NDArray[np.float64]
    event: Event
    speed_factor: float
    distance_m: float
    command: NDArray[np.float64]
    contact_class: int = 0


def unicycle_step(state: NDArray[np.float64], v: float, omega: float, dt_s: float) -> NDArray[np.float64]:
    """Exact unicycle integration over ``dt_s`` at constant ``(v, omega)`` (an arc).

    Returns a new ``(3,)`` pose with ``psi`` wrapped to (-pi, pi].
    """
    x, y, psi = float(state[0]), float(state[1]), float(state[2])
    dpsi = omega * dt_s
    if abs(dpsi) < 1e-9:
        x += v * dt_s * np.cos(psi + 0.5 * dpsi)
        y += v * dt_s * np.sin(psi + 0.5 * dpsi)
    else:
        r = v / omega
        x += r * (np.sin(psi + dpsi) - np.sin(psi))
        y -= r * (np.cos(psi + dpsi) - np.cos(psi))
    psi = float(np.arctan2(np.sin(psi + dpsi), np.cos(psi + dpsi)))
    return np.array([x, y, psi])


def footprint_classes(world: World, pose: ArrayLike, samples: NDArray[np.float64]) -> NDArray[np.int32]:
    """Class ids under the footprint ``samples`` (``(K, 2)`` in base_link) at ``pose``; 0 = outside."""
    p = np.asarray(pose, dtype=np.float64)
    c, s = np.cos(p[2]), np.sin(p[2])
    xy = np.empty_like(samples)
    xy[:, 0] = p[0] + c * samples[:, 0] - s * samples[:, 1]
    xy[:, 1] = p[1] + s * samples[:, 0] + c * samples[:, 1]
    return world.class_at(xy)


def reached_goal(state: ArrayLike, world: World) -> bool:
    """Whether the robot's position lies inside the goal disc ``(x, y, radius)``."""
    s = as_pose2d(state, "state")
    world = as_world(world)
    return bool(np.hypot(s[0] - world.goal[0], s[1] - world.goal[1]) <= world.goal[2])


class Robot:
    """Kinematic skid-steer with terrain speed factors, collisions and hazards.

    Parameters
    ----------
    robot : RobotConfig, optional
        Size and limits (default ``RobotConfig()``).
    config : SimRobotConfig, optional
        Integration and footprint settings (default ``SimRobotConfig()``).

    The object holds no per-episode state: :meth:`step` is a pure function of its arguments.

    Raises
    ------
    InputError
        ``robot`` or ``config`` of the wrong type.
    """

    def __init__(self, robot: RobotConfig | None = None, config: SimRobotConfig | None = None) -> None:
        self.robot = config_or_default(robot, RobotConfig, "robot")
        self.config = config_or_default(config, SimRobotConfig)
        self.samples = footprint_samples(self.robot.length_m, self.robot.width_m, self.config.footprint_sample_m)
        self.samples.setflags(write=False)

    # ------------------------------------------------------------------ queries
    def footprint_status(self, state: ArrayLike, world: World) -> tuple[bool, bool, float]:
        """``(collides, in_hazard, speed_factor)`` of the footprint at ``state``.

        ``collides``: any sample on a solid class or outside the world. ``in_hazard``: the
        hazard share of the samples exceeds ``hazard_min_fraction``. ``speed_factor``: mean or
        min (config) of the samples' class speed factors.
        """
        collides, in_hazard, sf, _ = self._status(as_pose2d(state, "state"), as_world(world))
        return collides, in_hazard, sf

    def _status(self, pose: NDArray[np.float64], world: World) -> tuple[bool, bool, float, int]:
        ids = footprint_classes(world, pose, self.samples)
        T = world.terrains
        outside = ids == 0
        solid = np.asarray(T.lut("solid"))[ids]
        hazard = np.asarray(T.lut("hazard"))[ids]
        collides = bool(outside.any() or solid.any())
        in_hazard = float(hazard.mean()) > self.config.hazard_min_fraction
        contact = 0
        if collides:
            contact = 0 if outside.any() else int(ids[solid][0])
        elif in_hazard:
            contact = int(ids[hazard][0])
        sf_all = np.asarray(T.lut("speed"))[ids]
        sf = float(sf_all.min() if self.config.speed_factor_mode == "min" else sf_all.mean())
        return collides, in_hazard, sf, contact

    def speed_factor(self, state: ArrayLike, world: World) -> float:
        """Terrain speed factor under the footprint at ``state``."""
        return self.footprint_status(state, world)[2]

    def circumradius_m(self) -> float:
        """Radius of the disc that contains the footprint at any heading."""
        return 0.5 * float(np.hypot(self.robot.length_m, self.robot.width_m))

    # ------------------------------------------------------------------ dynamics
    def step(self, state: ArrayLike, command: ArrayLike, dt_s: float, world: World) -> StepResult:
        """Advance the robot by ``dt_s`` under ``command = (v, omega)``.

        Parameters
        ----------
        state : (3,) array_like
            Pose ``(x, y, psi)`` (m, m, rad) in the map frame.
        command : (2,) array_like
            Forward speed (m/s) and yaw rate (rad/s); clipped to the limits.
        dt_s : float
            Step length, seconds (> 0).
        world : World

        Returns
        -------
        StepResult
            New state and event (``"none"``, ``"collision"`` or ``"hazard"``).

        Raises
        ------
        InputError
            Wrong shapes, non-finite values, ``dt_s <= 0`` or ``world`` not a :class:`World`.
        """
        s = as_pose2d(state, "state")
        world = as_world(world)
        cmd = as_float_array(command, "command", shape=(2,))
        if not np.isfinite(dt_s) or dt_s <= 0:
            raise InputError(f"dt_s: must be a positive finite number, got {dt_s!r}")
        v = float(np.clip(cmd[0], -self.robot.max_speed_mps, self.robot.max_speed_mps))
        w = float(np.clip(cmd[1], -self.robot.max_yaw_rate_radps, self.robot.max_yaw_rate_radps))
        clipped = np.array([v, w])
        _, in_hazard, sf, contact = self._status(s, world)
        if in_hazard:
            return StepResult(s.copy(), "hazard", sf, 0.0, clipped, contact)
        v_eff = v * sf
        sweep = max(abs(v_eff) * dt_s, abs(w) * dt_s * self.circumradius_m())
        n = max(1, int(np.ceil(sweep / self.config.max_substep_m)))
        h = dt_s / n
        pose = s
        dist = 0.0
        for _ in range(n):
            nxt = unicycle_step(pose, v_eff, w, h)
            c, hz, _, contact = self._status(nxt, world)
            if c:
                return StepResult(pose, "collision", sf, dist, clipped, contact)
            dist += abs(v_eff) * h
            pose = nxt
            if hz:
                return StepResult(pose, "hazard", sf, dist, clipped, contact)
        return StepResult(pose, "none", sf, dist, clipped)
