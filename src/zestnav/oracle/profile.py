"""Robot profile (YAML) and the prompt built from it (paper, "Querying the Large Language Model").

The paper's prompt (its Fig. "Example of a prompt") describes the robot (size, mobility) and
gives reference terrains with traversability values, then asks for a Python list with one
value per numbered region. :func:`build_prompt` renders exactly that from a
:class:`RobotProfile`; the default profile ships in ``zestnav/data/profiles/terrasentia.yaml``.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

import yaml
from pydantic import Field, ValidationError

from zestnav.config_base import ConfigModel
from zestnav.errors import ConfigError, InputError
from zestnav.io import read_yaml

__all__ = [
    "RobotProfile",
    "RobotSize",
    "Mobility",
    "ReferenceTerrain",
    "load_profile",
    "default_profile",
    "build_prompt",
    "DEFAULT_PROFILE_NAME",
]

DEFAULT_PROFILE_NAME = "terrasentia.yaml"


class RobotSize(ConfigModel):
    """Body size of the robot."""

    length_m: float = Field(..., gt=0, description="Body length, metres")
    width_m: float = Field(..., gt=0, description="Body width, metres")
    height_m: float = Field(..., gt=0, description="Body height, metres")
    mass_kg: float | None = Field(None, gt=0, description="Mass, kg (optional)")


class Mobility(ConfigModel):
    """How the robot moves and what it can climb."""

    drive: str = Field("skid-steer", min_length=1, description="Drive type")
    max_step_m: float = Field(..., ge=0, description="Highest step it can climb, metres")
    max_slope_deg: float = Field(..., ge=0, le=90, description="Steepest slope, degrees")
    max_speed_mps: float | None = Field(None, gt=0, description="Top speed, m/s (optional)")
    notes: str | None = Field(None, description="Free-text mobility remarks (optional)")


class ReferenceTerrain(ConfigModel):
    """One example terrain with its traversability value."""

    name: str = Field(..., min_length=1, description="Terrain name")
    value: float = Field(..., ge=0, le=1, description="Traversability in [0, 1]")
    note: str | None = Field(None, description="Short description (optional)")


class RobotProfile(ConfigModel):
    """Everything the prompt says about the robot."""

    name: str = Field(..., min_length=1, description="Robot name")
    description: str | None = Field(None, description="One-line description")
    size: RobotSize
    ground_clearance_m: float = Field(..., ge=0, description="Ground clearance, metres")
    mobility: Mobility
    reference_terrains: list[ReferenceTerrain] = Field(..., min_length=1)


def load_profile(path: str | os.PathLike[str] | None = None) -> RobotProfile:
    """Load a robot profile YAML (``None``: the packaged TerraSentia profile).

    Raises
    ------
    ConfigError
        The file is missing, not YAML, or a field is invalid (the message names it).
    """
    from zestnav.config import format_validation_error

    if path is None:
        text = resources.files("zestnav").joinpath("data", "profiles", DEFAULT_PROFILE_NAME).read_text("utf-8")
        where = f"packaged profile {DEFAULT_PROFILE_NAME}"
        data = yaml.safe_load(text)
    else:
        where = f"robot profile {Path(path)}"
        data = read_yaml(path, "robot profile", ConfigError, where=where)
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level")
    try:
        return RobotProfile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{where}: {format_validation_error(exc, 'profile')}") from None


def default_profile() -> RobotProfile:
    """The packaged default profile (a small skid-steer like TerraSentia)."""
    return load_profile(None)


def _fmt(x: float) -> str:
    return f"{x:g}"


def _fmt_value(x: float) -> str:
    text = f"{x:.2f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def build_prompt(profile: RobotProfile, n_regions: int) -> str:
    """The text sent with the marked image.

    Parameters
    ----------
    profile : RobotProfile
        Robot description and reference terrains.
    n_regions : int
        N, the number of numbered regions in the image (>= 1).

    Returns
    -------
    str
        Robot description, reference terrains, and the request for a Python list of exactly
        N numbers in [0, 1] where position i is region i+1.

    Raises
    ------
    InputError
        ``n_regions`` < 1.
    """
    if isinstance(n_regions, bool) or not isinstance(n_regions, int) or n_regions < 1:
        raise InputError(f"n_regions: expected an int >= 1, got {n_regions!r}")
    s, m = profile.size, profile.mobility
    size = f"{_fmt(s.length_m)} m long, {_fmt(s.width_m)} m wide and {_fmt(s.height_m)} m tall"
    if s.mass_kg is not None:
        size += f", weighing {_fmt(s.mass_kg)} kg"
    lines = [
        f"You are rating terrain for {profile.name}, "
        + (f"{profile.description}." if profile.description else "a ground robot."),
        "",
        "Robot:",
        f"- Size: {size}.",
        f"- Ground clearance: {_fmt(profile.ground_clearance_m)} m.",
        f"- Mobility: {m.drive} drive; it can climb steps up to {_fmt(m.max_step_m)} m "
        f"and slopes up to {_fmt(m.max_slope_deg)} degrees"
        + (f"; top speed {_fmt(m.max_speed_mps)} m/s" if m.max_speed_mps is not None else "")
        + ".",
    ]
    if m.notes:
        lines.append(f"- Notes: {m.notes}.")
    lines += [
        "",
        "Traversability is a number between 0 and 1 for how easily this robot can drive over a "
        "surface: 1 is effortless, 0 is impassable. Reference terrains:",
    ]
    for t in profile.reference_terrains:
        note = f" ({t.note})" if t.note else ""
        lines.append(f"- {t.name}{note}: {_fmt_value(t.value)}")
    plural = "region" if n_regions == 1 else "regions"
    lines += [
        "",
        f"The image is divided into {n_regions} numbered {plural}, marked 1 to {n_regions}. "
        "For each region, estimate the traversability of the surface it shows for this robot, "
        "using the references above.",
        f"Answer with a Python list of exactly {n_regions} numbers between 0 and 1, where the "
        f"number at position i is the traversability of region i+1 (the first number is region 1, "
        f"the last is region {n_regions}). Reply with the list only, for example "
        f"[{', '.join(['0.5'] * min(n_regions, 3))}{', ...' if n_regions > 3 else ''}].",
    ]
    return "\n".join(lines)
