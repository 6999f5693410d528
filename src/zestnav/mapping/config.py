"""Configuration of the probabilistic voxel map (DESIGN §3) and pillar compression (§4).

Prior choice (documented in ``docs/mapping.md``):

* Occupancy: ``Beta(alpha0, beta0)`` with ``alpha0 = beta0 = 1`` is the uniform prior; a voxel
  is occupied when its posterior mean ``alpha / (alpha + beta)`` exceeds
  ``occupancy_threshold`` (0.5). One hit makes a fresh voxel occupied (2/3), one hit and one
  pass leave it at 0.5 (not occupied), so "hits must outnumber passes".
* Traversability: ``NIG(gamma0, kappa0, a0, b0)``. ``gamma0 = 0.5`` is the neutral middle of
  [0, 1]; ``kappa0 = 0.5`` weighs the prior mean like half an observation; ``a0 = 1`` gives
  ``nu0 = 2 a0 = 2 > 1``, so the Student-t CVaR exists everywhere (DESIGN §4 needs a0 > 0.5);
  ``b0 = 0.01`` puts the prior noise scale ``sqrt(b0 / a0) = 0.1`` on the order of the spread
  of repeated oracle answers (values are given to one decimal).
"""

from __future__ import annotations

from typing import Optional

from pydantic import model_validator

from zestnav.config_base import ConfigModel, field, paper

__all__ = ["MapConfig"]


class MapConfig(ConfigModel):
    """Voxel map geometry, insertion limits, priors and pillar-compression band."""

    resolution_m: float = field(0.1, "Voxel edge length, metres", gt=0)
    max_range_m: float = paper(10.0, "Insertion range; the paper's 10 m map horizon", gt=0)
    # -- occupancy: counting sensor model with a Beta prior (paper eq. Beta(alpha0, beta0))
    alpha0: float = field(1.0, "Beta prior hit count alpha0 of every voxel (uniform prior)", gt=0)
    beta0: float = field(1.0, "Beta prior pass count beta0 of every voxel (uniform prior)", gt=0)
    occupancy_threshold: float = field(
        0.5, "A voxel is occupied when alpha / (alpha + beta) exceeds this", gt=0, lt=1
    )
    # -- traversability: Normal-Inverse-Gamma prior (DESIGN §3)
    gamma0: float = field(0.5, "NIG prior mean traversability gamma0 (neutral)", ge=0, le=1)
    kappa0: float = field(0.5, "NIG prior pseudo-count kappa0 of the mean", gt=0)
    a0: float = field(1.0, "NIG prior shape a0; must exceed 0.5 so nu = 2 a0 > 1 and CVaR exists", gt=0.5)
    b0: float = field(0.01, "NIG prior rate b0 (prior noise scale sqrt(b0/a0) = 0.1)", gt=0)
    value_face_tolerance_m: float = field(
        0.0,
        "A fused traversability value also goes to the voxel across a horizontal voxel face lying within this "
        "distance of its point, metres. Returns from a surface at a layer boundary (flat ground at z = 0) split "
        "between two layers; the upper one is free space (passes outnumber its hits), so the values of half the "
        "points would never reach the grid; 0 = only the point's own voxel; below resolution_m / 2",
        ge=0,
    )
    # -- view-range gating of traversability values (docs/mapping.md, "View range")
    value_near_range_m: Optional[float] = field(
        None,
        "insert_values with ranges_m: once a voxel has been labelled from within this distance of the camera, "
        "only such near views are fused into it: the first near view restarts its posterior from the prior "
        "and later farther views are skipped (far, grazing views label ground through mixed regions: "
        "docs/mapping.md, 'View range'). null = every value is fused",
        gt=0,
    )
    # -- pillar compression (DESIGN §4)
    band_below_ground_m: float = field(
        0.2, "Voxels down to this depth below ground_z belong to a column's band (ground surface)", ge=0
    )
    band_margin_m: float = field(
        0.1, "Band top = ground_z + robot height + this margin; voxels above are overhangs, ignored", ge=0
    )
    obstacle_min_observations: float = field(
        1.0,
        "An occupied voxel with at least this many traversability observations is 'covered' and "
        "decided by its CVaR, not by the geometric occupancy veto",
        gt=0,
    )
    labelled_occupancy_threshold: Optional[float] = field(
        None,
        "Pillar compression: a voxel of the obstacle band (lower face at least robot.max_step_m above the "
        "ground) that holds a traversability observation is occupied (a CVaR candidate, and counted for the "
        "elevation) when alpha / (alpha + beta) exceeds this instead of occupancy_threshold. A camera point "
        "landed in it, so it holds a surface; a rock or box face that fills part of it mixes the hits with the "
        "passes of the rays through the rest and stays below occupancy_threshold (docs/mapping.md, 'Partly "
        "filled voxels'). null = occupancy_threshold; at most occupancy_threshold",
        gt=0,
        lt=1,
    )
    labelled_occupancy_max_mean: float = field(
        1.0,
        "With labelled_occupancy_threshold: only the labelled voxels whose posterior mean traversability gamma is "
        "at most this count under the lower threshold (what the answers call an obstacle, a rock's or a box's face; "
        "a grass face filling part of a voxel then leaves the cell to the ground's value, while a few answers' low "
        "CVaR on it would close it); 1 = every labelled voxel",
        ge=0,
        le=1,
    )
    # -- implementation limits
    initial_capacity: int = field(1 << 16, "Initial number of voxel slots (grows by doubling)", ge=16)
    scratch_max_cells: int = field(
        1 << 26,
        "Largest dense per-scan scratch box (cells, 1 byte each) used to count each voxel once per "
        "scan; bigger scans fall back to a slower hash-stamp pass",
        ge=0,
    )

    @model_validator(mode="after")
    def _check_labelled_threshold(self) -> MapConfig:
        t = self.labelled_occupancy_threshold
        if t is not None and t > self.occupancy_threshold:
            raise ValueError(
                f"labelled_occupancy_threshold ({t}) must not exceed occupancy_threshold ({self.occupancy_threshold}): "
                "it only admits labelled voxels the occupancy test leaves out"
            )
        return self

    @model_validator(mode="after")
    def _check_face_tolerance(self) -> MapConfig:
        if self.value_face_tolerance_m >= 0.5 * self.resolution_m:
            raise ValueError(
                f"value_face_tolerance_m ({self.value_face_tolerance_m}) must be below half of resolution_m "
                f"({self.resolution_m}): a point cannot lie near both faces of its voxel"
            )
        return self
