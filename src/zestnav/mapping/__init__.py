"""Mapping stage: NIG math, sparse voxel map with ray casting, pillar compression, GridMap."""

from zestnav.mapping.grid import STANDARD_LAYERS, GridMap
from zestnav.mapping.voxel_map import InsertStats, VoxelMap

__all__ = ["GridMap", "STANDARD_LAYERS", "InsertStats", "VoxelMap"]
