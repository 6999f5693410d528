"""The robot's physical description, shared by planning, control, simulation and the prompt."""

from __future__ import annotations

from zestnav.config_base import ConfigModel, field, paper

__all__ = ["RobotConfig"]


class RobotConfig(ConfigModel):
    """Size and mobility of the robot (defaults: a small skid-steer like TerraSentia)."""

    name: str = paper("TerraSentia", "Robot name used in the prompt; the paper's platform")
    length_m: float = field(0.54, "Body length along x (base_link), metres", gt=0)
    width_m: float = field(0.35, "Body width along y, metres", gt=0)
    height_m: float = field(0.35, "Body height above ground, metres", gt=0)
    ground_clearance_m: float = field(0.06, "Ground clearance, metres", ge=0)
    max_step_m: float = field(0.05, "Highest step the robot can climb, metres", ge=0)
    max_slope_deg: float = field(20.0, "Steepest slope the robot can climb, degrees", ge=0, le=90)
    max_speed_mps: float = field(1.0, "Top forward speed, m/s", gt=0)
    max_yaw_rate_radps: float = field(1.5, "Top yaw rate, rad/s", gt=0)
    drive: str = paper("skid-steer", "Drive type (the paper's robot is skid-steer)")
