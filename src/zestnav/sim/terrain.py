"""Terrain classes of the simulator, loaded from YAML (``zestnav/data/terrains.yaml``).

A terrain class fixes how a cell of a world looks (base colour and texture noise), its geometry
(a column of ``height_m`` above the ground plane z = 0), its true traversability distribution
(``trav_mean``, ``trav_std`` in [0, 1], what a perfect oracle would answer) and its effect on the
robot (``speed_factor`` multiplies the commanded speed; ``hazard``: the robot is stuck once its
footprint enters; ``solid``: the footprint may not overlap it, a collision).

Class id 0 is reserved for "sky / nothing" in rendered class images; ids run 1..255.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from zestnav.errors import ConfigError
from zestnav.io import read_yaml

__all__ = [
    "TerrainClass",
    "TerrainSet",
    "default_terrains",
    "load_terrains",
    "parse_terrains",
    "terrain_from_dict",
]

_REQUIRED = ("id", "name", "color", "height_m", "traversability")
_ALLOWED = set(_REQUIRED) | {"texture", "speed_factor", "hazard", "solid", "description"}


@dataclass(frozen=True)
class TerrainClass:
    """One terrain class.

    Attributes
    ----------
    id : int
        Class id, 1..255 (0 = sky/none in rendered class images).
    name : str
        Unique name, e.g. ``"tall_grass"``.
    color : tuple of 3 int
        Base RGB colour, 0..255.
    texture : tuple of 2 float
        ``(amplitude, scale_m)``: relative brightness noise amplitude in [0, 1] and the
        feature size of the noise in metres.
    height_m : float
        Column height above the ground plane, metres (0 = flat).
    trav_mean, trav_std : float
        True traversability distribution: mean in [0, 1], std >= 0.
    speed_factor : float
        Multiplies the commanded speed while the robot is on this terrain, in [0, 1].
    hazard : bool
        Entering it (footprint overlap) gets the robot stuck.
    solid : bool
        The footprint may not overlap it (collision).
    """

    id: int
    name: str
    color: tuple[int, int, int]
    texture: tuple[float, float]
    height_m: float
    trav_mean: float
    trav_std: float
    speed_factor: float
    hazard: bool
    solid: bool

    @property
    def passable(self) -> bool:
        """True when the robot may drive onto it safely (neither solid nor a hazard)."""
        return not (self.solid or self.hazard)


def _num(value: Any, where: str, *, lo: float | None = None, hi: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    if lo is not None and v < lo:
        raise ConfigError(f"{where}: must be >= {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise ConfigError(f"{where}: must be <= {hi:g}, got {v:g}")
    return v


def _bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where}: expected true or false, got {value!r}")
    return value


def terrain_from_dict(data: Any, where: str = "terrain") -> TerrainClass:
    """Validate one class entry of a terrain YAML file.

    Parameters
    ----------
    data : mapping
        Keys ``id, name, color, height_m, traversability {mean, std}`` (required) and
        ``texture {amplitude, scale_m}, speed_factor, hazard, solid, description`` (optional).
    where : str
        Prefix for error messages (e.g. ``"terrains.yaml: classes[3]"``).

    Raises
    ------
    ConfigError
        Naming the entry and the field that is missing or invalid.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise ConfigError(f"{where}: missing key(s) {missing}")
    unknown = sorted(set(data) - _ALLOWED)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown} (allowed: {sorted(_ALLOWED)})")
    cid = data["id"]
    if isinstance(cid, bool) or not isinstance(cid, int) or not 1 <= cid <= 255:
        raise ConfigError(f"{where}.id: expected an integer in 1..255 (0 is sky/none), got {cid!r}")
    name = data["name"]
    if not isinstance(name, str) or not name.strip() or any(c.isspace() for c in name):
        raise ConfigError(f"{where}.name: expected a non-empty name without spaces, got {name!r}")
    where = f"{where} ({name})"
    color = data["color"]
    if (not isinstance(color, (list, tuple)) or len(color) != 3
            or any(isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 255 for c in color)):
        raise ConfigError(f"{where}.color: expected [R, G, B] integers 0..255, got {color!r}")
    tex = data.get("texture", {"amplitude": 0.0, "scale_m": 1.0})
    if not isinstance(tex, Mapping) or set(tex) - {"amplitude", "scale_m"}:
        raise ConfigError(f"{where}.texture: expected {{amplitude, scale_m}}, got {tex!r}")
    amp = _num(tex.get("amplitude", 0.0), f"{where}.texture.amplitude", lo=0.0, hi=1.0)
    scale = _num(tex.get("scale_m", 1.0), f"{where}.texture.scale_m", lo=1e-3)
    height = _num(data["height_m"], f"{where}.height_m", lo=0.0, hi=100.0)
    trav = data["traversability"]
    if not isinstance(trav, Mapping) or set(trav) != {"mean", "std"}:
        raise ConfigError(f"{where}.traversability: expected {{mean, std}}, got {trav!r}")
    mean = _num(trav["mean"], f"{where}.traversability.mean", lo=0.0, hi=1.0)
    std = _num(trav["std"], f"{where}.traversability.std", lo=0.0, hi=1.0)
    solid = _bool(data.get("solid", False), f"{where}.solid")
    hazard = _bool(data.get("hazard", False), f"{where}.hazard")
    speed = _num(data.get("speed_factor", 0.0 if solid else 1.0), f"{where}.speed_factor", lo=0.0, hi=1.0)
    if not solid and not hazard and speed <= 0.0:
        raise ConfigError(f"{where}.speed_factor: a passable class needs a speed factor > 0, got {speed:g}")
    return TerrainClass(
        id=int(cid), name=name, color=(int(color[0]), int(color[1]), int(color[2])),
        texture=(amp, scale), height_m=height, trav_mean=mean, trav_std=std,
        speed_factor=speed, hazard=hazard, solid=solid,
    )


class TerrainSet(Mapping[int, TerrainClass]):
    """An immutable collection of terrain classes keyed by id, with lookup tables.

    Parameters
    ----------
    classes : iterable of TerrainClass
        Distinct ids and names.

    Raises
    ------
    ConfigError
        Empty set, duplicate id or duplicate name.
    """

    def __init__(self, classes: Any) -> None:
        items = list(classes)
        if not items:
            raise ConfigError("terrains: need at least one class")
        by_id: dict[int, TerrainClass] = {}
        by_name: dict[str, TerrainClass] = {}
        for t in items:
            if not isinstance(t, TerrainClass):
                raise ConfigError(f"terrains: expected TerrainClass entries, got {type(t).__name__}")
            if t.id in by_id:
                raise ConfigError(f"terrains: duplicate id {t.id} ({by_id[t.id].name!r} and {t.name!r})")
            if t.name in by_name:
                raise ConfigError(f"terrains: duplicate name {t.name!r}")
            by_id[t.id] = t
            by_name[t.name] = t
        self._by_id = dict(sorted(by_id.items()))
        self._by_name = by_name
        n = 256
        self._lut: dict[str, NDArray[Any]] = {
            "height": np.zeros(n), "mean": np.full(n, np.nan), "std": np.full(n, np.nan),
            "speed": np.zeros(n), "hazard": np.zeros(n, np.bool_), "solid": np.zeros(n, np.bool_),
            "valid": np.zeros(n, np.bool_), "color": np.zeros((n, 3)), "tex_amp": np.zeros(n),
            "tex_scale": np.ones(n),
        }
        for t in self._by_id.values():
            lut = self._lut
            lut["height"][t.id] = t.height_m
            lut["mean"][t.id] = t.trav_mean
            lut["std"][t.id] = t.trav_std
            lut["speed"][t.id] = t.speed_factor
            lut["hazard"][t.id] = t.hazard
            lut["solid"][t.id] = t.solid
            lut["valid"][t.id] = True
            lut["color"][t.id] = t.color
            lut["tex_amp"][t.id] = t.texture[0]
            lut["tex_scale"][t.id] = t.texture[1]
        for a in self._lut.values():
            a.setflags(write=False)

    # Mapping protocol
    def __getitem__(self, class_id: int) -> TerrainClass:
        try:
            return self._by_id[int(class_id)]
        except (KeyError, TypeError, ValueError):
            raise KeyError(f"no terrain class with id {class_id!r}; ids: {list(self._by_id)}") from None

    def __iter__(self) -> Iterator[int]:
        return iter(self._by_id)

    def __len__(self) -> int:
        return len(self._by_id)

    def __repr__(self) -> str:
        return "TerrainSet(" + ", ".join(f"{i}:{t.name}" for i, t in self._by_id.items()) + ")"

    @property
    def names(self) -> tuple[str, ...]:
        """Class names in id order."""
        return tuple(t.name for t in self._by_id.values())

    def by_name(self, name: str) -> TerrainClass:
        """The class called ``name``.

        Raises
        ------
        KeyError
            Unknown name (the message lists the known ones).
        """
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"unknown terrain class {name!r}; known: {sorted(self._by_name)}") from None

    def id_of(self, name: str) -> int:
        """Id of the class called ``name`` (KeyError if unknown)."""
        return self.by_name(name).id

    def lut(self, key: str) -> NDArray[Any]:
        """Read-only lookup table indexed by class id (length 256).

        ``key`` in ``height, mean, std, speed, hazard, solid, valid, color (256, 3), tex_amp,
        tex_scale``. Unknown ids hold height 0, NaN traversability, speed 0.
        """
        return self._lut[key]

    def with_overrides(
        self, overrides: Mapping[str, Mapping[str, Any]], where: str = "terrain_overrides"
    ) -> TerrainSet:
        """A new set where some classes' fields are replaced.

        Parameters
        ----------
        overrides : mapping of class name to mapping of field -> value
            Fields as in the YAML format (``color``, ``texture``, ``height_m``,
            ``traversability``, ``speed_factor``, ``hazard``, ``solid``); ``id`` and ``name``
            cannot be changed.

        Raises
        ------
        ConfigError
            Unknown class name, unknown field or invalid value.
        """
        if not isinstance(overrides, Mapping):
            raise ConfigError(f"{where}: expected a mapping of class name -> fields")
        classes = dict(self._by_id)
        for name, fields in overrides.items():
            if name not in self._by_name:
                raise ConfigError(f"{where}: unknown terrain class {name!r}; known: {sorted(self._by_name)}")
            if not isinstance(fields, Mapping):
                raise ConfigError(f"{where}.{name}: expected a mapping of fields")
            if "id" in fields or "name" in fields:
                raise ConfigError(f"{where}.{name}: 'id' and 'name' cannot be overridden")
            base = self._by_name[name]
            merged = _terrain_to_dict(base)
            merged.update(fields)
            classes[base.id] = terrain_from_dict(merged, f"{where}.{name}")
        return TerrainSet(classes.values())

    def to_dicts(self) -> list[dict[str, Any]]:
        """Plain-data form (the YAML ``classes`` list)."""
        return [_terrain_to_dict(t) for t in self._by_id.values()]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TerrainSet):
            return NotImplemented
        return self._by_id == other._by_id

    __hash__ = None  # type: ignore[assignment]


def _terrain_to_dict(t: TerrainClass) -> dict[str, Any]:
    return {
        "id": t.id, "name": t.name, "color": list(t.color),
        "texture": {"amplitude": t.texture[0], "scale_m": t.texture[1]},
        "height_m": t.height_m, "traversability": {"mean": t.trav_mean, "std": t.trav_std},
        "speed_factor": t.speed_factor, "hazard": t.hazard, "solid": t.solid,
    }


def parse_terrains(data: Any, source: str = "terrains") -> TerrainSet:
    """Validate parsed terrain YAML (``{version: 1, classes: [...]}``) into a :class:`TerrainSet`.

    Raises
    ------
    ConfigError
        Naming the file/entry and what is wrong.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping with a 'classes' list at the top level")
    unknown = sorted(set(data) - {"version", "classes"})
    if unknown:
        raise ConfigError(f"{source}: unknown top-level key(s) {unknown}")
    if data.get("version", 1) != 1:
        raise ConfigError(f"{source}: unsupported version {data.get('version')!r} (expected 1)")
    classes = data.get("classes")
    if not isinstance(classes, list) or not classes:
        raise ConfigError(f"{source}: 'classes' must be a non-empty list")
    parsed = [terrain_from_dict(c, f"{source}: classes[{i}]") for i, c in enumerate(classes)]
    try:
        return TerrainSet(parsed)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_terrains(path: str | os.PathLike[str] | None = None) -> TerrainSet:
    """Load terrain classes from a YAML file (default: the built-in ``terrains.yaml``).

    Raises
    ------
    ConfigError
        Missing file, YAML syntax error, or invalid content (the message names the field).
    """
    if path is None:
        return default_terrains()
    p = Path(path)
    return parse_terrains(read_yaml(p, "terrain file", ConfigError), str(p))


@lru_cache(maxsize=1)
def default_terrains() -> TerrainSet:
    """The built-in terrain classes (``zestnav/data/terrains.yaml``), cached (immutable)."""
    text = resources.files("zestnav").joinpath("data/terrains.yaml").read_text(encoding="utf-8")
    return parse_terrains(yaml.safe_load(text), "zestnav/data/terrains.yaml")
