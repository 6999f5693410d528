"""Mapping stage: NIG math, sparse voxel map with ray casting, pillar compression, GridMap."""

from zestnav.mapping.grid import STANDARD_LAYERS, GridMap

__all__ = ["GridMap", "STANDARD_LAYERS"]
