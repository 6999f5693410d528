"""The simulator: terrain classes, 2.5-D worlds, camera renderer, LiDAR, odometry, robot.

See ``docs/sim.md``. Nothing here compiles numba kernels at import time; they compile (and are
cached on disk) on first use.
"""

from zestnav.sim.config import LidarConfig, OdometryConfig, SimCameraConfig, SimConfig, SimRobotConfig, WorldGenConfig
from zestnav.sim.generators import DEFAULT_SIZES_M, WORLD_KINDS, make_world
from zestnav.sim.lidar import Lidar, LidarScan, Odometry, planar_to_transform, pose_from_xyz_rpy
from zestnav.sim.render import CameraRenderer, Frame, T_base_optical_from_config, camera_from_config
from zestnav.sim.robot import Event, Robot, StepResult, reached_goal
from zestnav.sim.terrain import TerrainClass, TerrainSet, default_terrains, load_terrains, parse_terrains
from zestnav.sim.world import World, passable_mask, reachable
from zestnav.sim.world_io import WorldFileError, example_world, example_world_path, load_world, save_world

__all__ = [
    "SimConfig", "SimCameraConfig", "LidarConfig", "OdometryConfig", "SimRobotConfig", "WorldGenConfig",
    "make_world", "WORLD_KINDS", "DEFAULT_SIZES_M",
    "Lidar", "LidarScan", "Odometry", "planar_to_transform", "pose_from_xyz_rpy",
    "CameraRenderer", "Frame", "camera_from_config", "T_base_optical_from_config",
    "Robot", "StepResult", "Event", "reached_goal",
    "TerrainClass", "TerrainSet", "default_terrains", "load_terrains", "parse_terrains",
    "World", "passable_mask", "reachable",
    "WorldFileError", "load_world", "save_world", "example_world", "example_world_path",
]
