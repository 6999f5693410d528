"""Configuration of the probabilistic voxel map (DESIGN §3) and pillar compression (§4)."""

from __future__ import annotations

from zestnav.config_base import ConfigModel, field, paper

__all__ = ["MapConfig"]


class MapConfig(ConfigModel):
    """Voxel map geometry, insertion limits and priors."""

    resolution_m: float = field(0.1, "Voxel edge length, metres", gt=0)
    max_range_m: float = paper(10.0, "Insertion range; the paper's 10 m map horizon", gt=0)
