"""World files: a YAML description plus a PNG class map, so that anyone can draw a world.

Format (version 1)::

    version: 1
    name: courtyard
    resolution_m: 0.05          # metres per PNG pixel
    origin_xy: [0.0, 0.0]       # map-frame corner of the PNG's bottom-left pixel
    start: [1.0, 2.0, 0.0]      # x, y, psi (m, m, rad)   (or {x:, y:, psi:})
    goal: [9.0, 2.5, 0.6]       # x, y, radius_m          (or {x:, y:, radius_m:})
    class_map: courtyard.png    # path relative to the YAML file
    legend:                     # PNG value -> terrain class name (optional, see below)
      "#808080": pavement       #   RGB colour as "#rrggbb"
      3: tall_grass             #   or an integer: palette index (mode P) or gray level (mode L)
    terrains: my_terrains.yaml  # optional: a terrain file (relative path) or an inline
                                #   {version: 1, classes: [...]} mapping (default: built-in)
    terrain_overrides:          # optional per-class field overrides
      tall_grass: {speed_factor: 0.4}
    meta: {author: me}          # optional free-form mapping

The PNG is drawn north-up: its top row is the largest y. Without a legend, RGB pixels are
matched to the terrain classes' base colours and palette/gray images are read as class ids.
Every pixel must match the legend exactly.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image

from zestnav.errors import ConfigError, InputError, MapFileError
from zestnav.io import atomic_write_bytes, atomic_write_text, read_yaml
from zestnav.sim.terrain import TerrainSet, default_terrains, load_terrains, parse_terrains
from zestnav.sim.world import World

__all__ = ["WorldFileError", "load_world", "save_world", "example_world", "example_world_path"]

_KEYS_REQUIRED = ("resolution_m", "start", "goal", "class_map")
_KEYS_ALLOWED = set(_KEYS_REQUIRED) | {"version", "name", "origin_xy", "legend", "terrains",
                                       "terrain_overrides", "meta"}


class WorldFileError(MapFileError):
    """A world file (YAML or its PNG) is missing, malformed or inconsistent; the message names
    the file, the key and the problem."""


def _vec(value: Any, names: tuple[str, ...], where: str) -> NDArray[np.float64]:
    if isinstance(value, Mapping):
        missing = [n for n in names if n not in value]
        extra = sorted(set(value) - set(names))
        if missing or extra:
            raise WorldFileError(f"{where}: expected keys {list(names)}"
                                 + (f", missing {missing}" if missing else "")
                                 + (f", unknown {extra}" if extra else ""))
        value = [value[n] for n in names]
    if (not isinstance(value, (list, tuple)) or len(value) != len(names)
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
        raise WorldFileError(f"{where}: expected {len(names)} numbers [{', '.join(names)}], got {value!r}")
    arr = np.asarray(value, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise WorldFileError(f"{where}: values must be finite, got {value!r}")
    return arr


def _parse_color_key(key: Any, where: str) -> tuple[str, Any]:
    if isinstance(key, bool):
        raise WorldFileError(f"{where}: invalid legend key {key!r}")
    if isinstance(key, int):
        if not 0 <= key <= 255:
            raise WorldFileError(f"{where}: legend index {key} outside 0..255")
        return "index", key
    if isinstance(key, str):
        s = key.strip()
        if len(s) == 7 and s[0] == "#":
            try:
                return "rgb", (int(s[1:3], 16), int(s[3:5], 16), int(s[5:7], 16))
            except ValueError:
                pass
    raise WorldFileError(f"{where}: legend key {key!r} is neither '#rrggbb' nor an integer 0..255")


def _read_png(path: Path, where: str) -> tuple[str, NDArray[Any]]:
    """``("rgb", (H, W, 3) uint8)`` or ``("index", (H, W) uint8)``."""
    if not path.is_file():
        raise WorldFileError(f"{where}: class map PNG {str(path)!r} does not exist")
    try:
        with Image.open(path) as im:
            im.load()
            fmt = im.format
            mode = im.mode
            if fmt != "PNG":
                raise WorldFileError(f"{where}: {str(path)!r} is not a PNG (format {fmt})")
            if mode in ("P", "L"):
                return "index", np.asarray(im, dtype=np.uint8)
            if mode in ("RGB", "RGBA"):
                return "rgb", np.asarray(im.convert("RGB"), dtype=np.uint8)
            if mode in ("I;16", "I", "1", "LA", "PA"):
                raise WorldFileError(f"{where}: unsupported PNG mode {mode!r} (use RGB, 8-bit gray or palette)")
            return "rgb", np.asarray(im.convert("RGB"), dtype=np.uint8)
    except WorldFileError:
        raise
    except Exception as exc:  # PIL raises many types on corrupt data
        raise WorldFileError(f"{where}: cannot read PNG {str(path)!r} ({exc})") from None


def _classify(kind: str, pixels: NDArray[Any], legend: dict[Any, int], where: str) -> NDArray[np.int32]:
    h, w = pixels.shape[:2]
    out = np.zeros((h, w), dtype=np.int32)
    if kind == "rgb":
        code = (pixels[..., 0].astype(np.int64) << 16) | (pixels[..., 1].astype(np.int64) << 8) | pixels[..., 2]
        lut_keys = np.array([(r << 16) | (g << 8) | b for (r, g, b) in legend], dtype=np.int64)
    else:
        code = pixels.astype(np.int64)
        lut_keys = np.array(list(legend), dtype=np.int64)
    lut_vals = np.array(list(legend.values()), dtype=np.int32)
    order = np.argsort(lut_keys)
    sk, sv = lut_keys[order], lut_vals[order]
    pos = np.clip(np.searchsorted(sk, code), 0, max(len(sk) - 1, 0))
    ok = sk[pos] == code if len(sk) else np.zeros(code.shape, bool)
    if not ok.all():
        bad_codes, counts = np.unique(code[~ok], return_counts=True)
        first = np.argwhere(~ok)[0]
        if kind == "rgb":
            names = [f"#{int(c):06x}" for c in bad_codes[:5]]
        else:
            names = [str(int(c)) for c in bad_codes[:5]]
        raise WorldFileError(
            f"{where}: {int((~ok).sum())} pixel(s) match no legend entry, e.g. value(s) {names} "
            f"({', '.join(str(int(c)) for c in counts[:5])} pixels; first at row {first[0]}, column {first[1]}); "
            f"legend has {len(legend)} entr{'y' if len(legend) == 1 else 'ies'}"
        )
    out[:] = sv[pos]
    return out[::-1].copy()  # PNG top row = largest y


def load_world(path: str | os.PathLike[str]) -> World:
    """Load a world from its YAML file (and the PNG it names).

    Parameters
    ----------
    path : path-like
        The YAML file.

    Returns
    -------
    World

    Raises
    ------
    WorldFileError
        Missing file or key, unknown key, YAML syntax, missing/unreadable PNG, a pixel that
        matches no legend entry, an unknown class name, start/goal outside the world, bad
        numbers or a bad terrain file; the message names the file and what is wrong.
    """
    p = Path(path)
    where = str(p)
    data = read_yaml(p, "world file", WorldFileError)
    if not isinstance(data, Mapping):
        raise WorldFileError(f"{where}: expected a mapping at the top level")
    missing = [k for k in _KEYS_REQUIRED if k not in data]
    if missing:
        raise WorldFileError(f"{where}: missing key(s) {missing}")
    unknown = sorted(str(k) for k in set(data) - _KEYS_ALLOWED)
    if unknown:
        raise WorldFileError(f"{where}: unknown key(s) {unknown} (allowed: {sorted(_KEYS_ALLOWED)})")
    if data.get("version", 1) != 1:
        raise WorldFileError(f"{where}: unsupported version {data.get('version')!r} (expected 1)")
    res = data["resolution_m"]
    if isinstance(res, bool) or not isinstance(res, (int, float)) or not np.isfinite(res) or res <= 0:
        raise WorldFileError(f"{where}: resolution_m must be a positive number, got {res!r}")
    origin = _vec(data.get("origin_xy", [0.0, 0.0]), ("x", "y"), f"{where}: origin_xy")
    start = _vec(data["start"], ("x", "y", "psi"), f"{where}: start")
    goal = _vec(data["goal"], ("x", "y", "radius_m"), f"{where}: goal")
    name = data.get("name", p.stem)
    if not isinstance(name, str):
        raise WorldFileError(f"{where}: name must be a string, got {name!r}")
    meta = data.get("meta", {}) or {}
    if not isinstance(meta, Mapping):
        raise WorldFileError(f"{where}: meta must be a mapping")

    # terrains
    try:
        tspec = data.get("terrains")
        if tspec is None:
            terrains: TerrainSet = default_terrains()
        elif isinstance(tspec, str):
            tp = Path(tspec)
            terrains = load_terrains(tp if tp.is_absolute() else p.parent / tp)
        elif isinstance(tspec, Mapping):
            terrains = parse_terrains(tspec, f"{where}: terrains")
        else:
            raise WorldFileError(f"{where}: terrains must be a file path or an inline mapping")
        if data.get("terrain_overrides"):
            terrains = terrains.with_overrides(data["terrain_overrides"], f"{where}: terrain_overrides")
    except ConfigError as exc:
        raise WorldFileError(str(exc)) from None

    # class map
    cm_path = data["class_map"]
    if not isinstance(cm_path, str) or not cm_path:
        raise WorldFileError(f"{where}: class_map must be a PNG file name, got {cm_path!r}")
    png = Path(cm_path)
    png = png if png.is_absolute() else p.parent / png
    kind, pixels = _read_png(png, f"{where}: class_map")
    legend_raw = data.get("legend")
    legend: dict[Any, int] = {}
    if legend_raw is None:
        if kind == "rgb":
            for t in terrains.values():
                if t.color in legend:
                    raise WorldFileError(
                        f"{where}: no legend and classes {terrains[legend[t.color]].name!r} and {t.name!r} "
                        "share a base colour; add a legend"
                    )
                legend[t.color] = t.id
        else:
            legend = {cid: cid for cid in terrains}
    else:
        if not isinstance(legend_raw, Mapping) or not legend_raw:
            raise WorldFileError(f"{where}: legend must be a non-empty mapping of PNG value -> class name")
        for key, cname in legend_raw.items():
            lk, val = _parse_color_key(key, f"{where}: legend")
            if lk != kind:
                want = "'#rrggbb' colours" if kind == "rgb" else "integer indices"
                raise WorldFileError(f"{where}: legend key {key!r} does not fit the {kind} PNG (use {want})")
            if not isinstance(cname, str) or cname not in terrains.names:
                raise WorldFileError(
                    f"{where}: legend {key!r} -> unknown terrain class {cname!r}; known: {list(terrains.names)}"
                )
            if val in legend:
                raise WorldFileError(f"{where}: legend value {key!r} listed twice")
            legend[val] = terrains.id_of(cname)
    class_map = _classify(kind, pixels, legend, f"{where}: class_map {png.name}")
    try:
        return World(class_map=class_map, resolution_m=float(res), origin_xy=origin, start=start, goal=goal,
                     terrains=terrains, name=name, meta=dict(meta))
    except InputError as exc:
        raise WorldFileError(f"{where}: {exc}") from None


def example_world_path(name: str = "courtyard") -> Path:
    """Path of a world file shipped in ``zestnav/data/worlds`` (e.g. ``"courtyard"``).

    Raises
    ------
    WorldFileError
        No such example (the message lists the available ones).
    """
    from importlib import resources

    base = Path(str(resources.files("zestnav").joinpath("data/worlds")))
    p = base / f"{name}.yaml"
    if not p.is_file():
        avail = sorted(q.stem for q in base.glob("*.yaml")) if base.is_dir() else []
        raise WorldFileError(f"example world {name!r} not found; available: {avail}")
    return p


def example_world(name: str = "courtyard") -> World:
    """Load a shipped example world (see :func:`example_world_path`)."""
    return load_world(example_world_path(name))


def save_world(world: World, path: str | os.PathLike[str], *, png_name: str | None = None) -> Path:
    """Write ``world`` as YAML plus PNG (atomic writes); returns the YAML path.

    The PNG is RGB in the classes' base colours when those are distinct, otherwise an 8-bit
    palette image of class ids; the legend is always written. Non-default terrains are
    embedded inline. ``load_world(save_world(w, p))`` reproduces ``w``.

    Raises
    ------
    InputError
        If ``path`` does not end in ``.yaml``/``.yml``.
    """
    p = Path(path)
    if p.suffix not in (".yaml", ".yml"):
        raise InputError(f"path: world files end in .yaml or .yml, got {str(p)!r}")
    png = png_name or (p.stem + ".png")
    T = world.terrains
    present = [int(c) for c in np.unique(world.class_map)]
    colors = [T[c].color for c in T]
    flipped = world.class_map[::-1]
    buf = io.BytesIO()
    if len(set(colors)) == len(colors):
        rgb = np.asarray(T.lut("color"), dtype=np.uint8)[flipped]
        Image.fromarray(np.ascontiguousarray(rgb)).save(buf, format="PNG", optimize=True)
        legend: dict[Any, str] = {"#%02x%02x%02x" % T[c].color: T[c].name for c in present}
    else:
        Image.fromarray(np.ascontiguousarray(flipped.astype(np.uint8))).save(buf, format="PNG", optimize=True)
        legend = {c: T[c].name for c in present}
    doc: dict[str, Any] = {
        "version": 1,
        "name": world.name,
        "resolution_m": float(world.resolution_m),
        "origin_xy": [float(v) for v in world.origin_xy],
        "start": [float(v) for v in world.start],
        "goal": [float(v) for v in world.goal],
        "class_map": png,
        "legend": legend,
    }
    if T != default_terrains():
        doc["terrains"] = {"version": 1, "classes": T.to_dicts()}
    if world.meta:
        doc["meta"] = _plain(dict(world.meta))
    atomic_write_bytes(p.parent / png, buf.getvalue())
    atomic_write_text(p, yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return p


def _plain(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
