"""Configuration of the simulator (worlds, camera, LiDAR, odometry, robot model, episodes)."""

from __future__ import annotations

from typing import TypeVar

from zestnav.config_base import ConfigModel, field, paper
from zestnav.errors import InputError

__all__ = [
    "config_or_default",
    "SimConfig",
    "SimCameraConfig",
    "LidarConfig",
    "OdometryConfig",
    "SimRobotConfig",
    "WorldGenConfig",
]


_C = TypeVar("_C", bound=ConfigModel)


def config_or_default(value: _C | None, cls: type[_C], name: str = "config") -> _C:
    """``cls()`` for ``None``, else ``value`` itself if it is a ``cls``.

    Raises
    ------
    InputError
        ``value`` is neither ``None`` nor a ``cls`` (the message names ``name``).
    """
    if value is None:
        return cls()
    if not isinstance(value, cls):
        raise InputError(f"{name}: expected a {cls.__name__}, got {type(value).__name__}")
    return value


class SimCameraConfig(ConfigModel):
    """The simulated RGB-D camera: resolution, field of view, mount pose, rendering."""

    width_px: int = field(320, "Image width, pixels", ge=8, le=4096)
    height_px: int = field(240, "Image height, pixels", ge=8, le=4096)
    hfov_deg: float = field(90.0, "Horizontal field of view, degrees", gt=1.0, lt=179.0)
    mount_xyz_m: tuple[float, float, float] = field(
        (0.2, 0.0, 0.45), "Camera link position in base_link (x fwd, y left, z up), metres"
    )
    mount_rpy_rad: tuple[float, float, float] = field(
        (0.0, 0.35, 0.0),
        "Camera link roll, pitch, yaw in base_link (REP-103; positive pitch looks down), radians",
    )
    max_range_m: float = field(40.0, "Rays travelling farther than this see sky (no depth)", gt=0)
    fog_distance_m: float = field(60.0, "Distance over which colours fade towards the haze colour", gt=0)
    ambient: float = field(0.45, "Ambient share of the Lambert shading in [0, 1]", ge=0, le=1)


class LidarConfig(ConfigModel):
    """A VLP-16-like spinning LiDAR."""

    n_rings: int = paper(16, "Number of laser rings (VLP-16)", ge=1, le=256)
    fov_lower_deg: float = paper(-15.0, "Lowest ring elevation, degrees (VLP-16: -15)", ge=-90, le=90)
    fov_upper_deg: float = paper(15.0, "Highest ring elevation, degrees (VLP-16: +15)", ge=-90, le=90)
    points_per_ring: int = field(720, "Azimuth samples per ring over 360 degrees", ge=1, le=100000)
    max_range_m: float = field(20.0, "Returns beyond this range are dropped, metres", gt=0)
    min_range_m: float = field(0.3, "Returns closer than this are dropped (own body), metres", ge=0)
    range_noise_std_m: float = field(0.02, "Gaussian range noise sigma, metres", ge=0)
    mount_xyz_m: tuple[float, float, float] = field(
        (0.0, 0.0, 0.5), "LiDAR position in base_link, metres"
    )
    mount_rpy_rad: tuple[float, float, float] = field(
        (0.0, 0.0, 0.0), "LiDAR roll, pitch, yaw in base_link, radians"
    )


class OdometryConfig(ConfigModel):
    """Odometry noise: each increment is corrupted proportionally to its size (random walk)."""

    translation_noise: float = field(
        0.0, "Std of the translation error per metre driven (0.02 = 2 %), dimensionless", ge=0
    )
    rotation_noise_rad_per_rad: float = field(
        0.0, "Std of the heading error per radian turned, dimensionless", ge=0
    )
    rotation_noise_rad_per_m: float = field(
        0.0, "Std of the heading error per metre driven, rad/m", ge=0
    )


class SimRobotConfig(ConfigModel):
    """The simulated kinematic skid-steer (size and speed limits come from RobotConfig)."""

    max_substep_m: float = field(
        0.02, "Longest straight sub-step when integrating a step (collision checks per sub-step), metres", gt=0
    )
    footprint_sample_m: float = field(
        0.02, "Spacing of the sample points that rasterise the footprint, metres", gt=0
    )
    hazard_min_fraction: float = field(
        0.0,
        "Stuck when more than this fraction of the footprint's samples is on a hazard (0 = any)",
        ge=0, lt=1,
    )
    speed_factor_mode: str = field(
        "mean", "How the footprint's terrain speed factors combine: 'mean' or 'min'",
        pattern="^(mean|min)$",
    )


class WorldGenConfig(ConfigModel):
    """Defaults of the procedural worlds."""

    resolution_m: float = field(0.05, "Class-map cell size of generated worlds, metres", gt=0)
    goal_radius_m: float = field(0.6, "Radius of the goal region, metres", gt=0)
    max_attempts: int = field(50, "Re-draws allowed before a generator gives up", ge=1)
    ground_truth_count: float = field(
        1000.0, "Count the ground-truth traversability grid claims for every cell", gt=0
    )
    ground_truth_sigmas: float = field(
        0.0,
        "Ground-truth cvar = true mean - this many std (0 = the true mean), clipped to [0, 1]",
        ge=0,
    )


class SimConfig(ConfigModel):
    """Simulation rates, sensors, robot model and episode limits."""

    dt_s: float = field(0.05, "Simulation step, seconds", gt=0)
    episode_timeout_s: float = field(120.0, "An episode that has not reached the goal by then fails", gt=0)
    camera: SimCameraConfig = SimCameraConfig()
    lidar: LidarConfig = LidarConfig()
    odometry: OdometryConfig = OdometryConfig()
    robot: SimRobotConfig = SimRobotConfig()
    world: WorldGenConfig = WorldGenConfig()
