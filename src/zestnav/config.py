"""Top-level configuration: composes every stage's section and parses YAML at the edge.

``configs/default.yaml`` in the repository is generated from these models
(``zest config dump``) and a test keeps the two identical, so each key there is documented by
its model's field description, and defaults taken from the paper are marked ``[paper]``.

Examples
--------
>>> from zestnav.config import load_config
>>> cfg = load_config()                       # all defaults
>>> cfg.mapping.resolution_m
0.1
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from zestnav.config_base import ConfigModel
from zestnav.control.config import MPPIConfig
from zestnav.errors import ConfigError
from zestnav.io import read_yaml
from zestnav.mapping.config import MapConfig
from zestnav.navigation.config import NavigatorConfig
from zestnav.oracle.config import OracleConfig
from zestnav.perception.config import SegmentationConfig
from zestnav.planning.config import PlannerConfig
from zestnav.risk.config import RiskConfig
from zestnav.robot import RobotConfig
from zestnav.sim.config import SimConfig

__all__ = ["ZestConfig", "load_config", "config_from_dict", "dump_config_yaml", "format_validation_error"]


class ZestConfig(ConfigModel):
    """The whole system's configuration, one section per pipeline stage."""

    robot: RobotConfig = RobotConfig()
    segmentation: SegmentationConfig = SegmentationConfig()
    oracle: OracleConfig = OracleConfig()
    mapping: MapConfig = MapConfig()
    risk: RiskConfig = RiskConfig()
    planning: PlannerConfig = PlannerConfig()
    control: MPPIConfig = MPPIConfig()
    sim: SimConfig = SimConfig()
    navigation: NavigatorConfig = NavigatorConfig()


def format_validation_error(exc: ValidationError, prefix: str = "") -> str:
    """Turn a pydantic error into lines ``config field 'a.b': message (got value)``."""
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err.get("loc", ()))
        loc = f"{prefix}.{loc}" if prefix and loc else (prefix or loc or "<root>")
        msg = err.get("msg", "invalid value")
        if err.get("type") == "extra_forbidden":
            msg = "unknown key (typo?)"
        got = err.get("input")
        got_s = "" if isinstance(got, dict) or err.get("type") == "missing" else f" (got {got!r})"
        lines.append(f"config field '{loc}': {msg}{got_s}")
    return "; ".join(lines)


def config_from_dict(data: dict[str, Any] | None, model: type[BaseModel] = ZestConfig) -> Any:
    """Validate a plain dict (e.g. parsed YAML) into ``model``.

    Raises
    ------
    ConfigError
        Naming every invalid or unknown field.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"config: expected a mapping at the top level, got {type(data).__name__}")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from None


def load_config(path: str | os.PathLike[str] | None = None, **overrides: Any) -> ZestConfig:
    """Load a YAML config file (missing keys take their defaults).

    Parameters
    ----------
    path : path-like, optional
        YAML file. ``None`` gives the defaults.
    **overrides
        Top-level sections to merge over the file, e.g. ``mapping={"resolution_m": 0.2}``.

    Raises
    ------
    ConfigError
        The file is missing, is not valid YAML, or holds an invalid or unknown field.
    """
    data: dict[str, Any] = {}
    if path is not None:
        p = Path(path)
        loaded = read_yaml(p, "config file", ConfigError, where=f"config file {p}")
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError(f"config file {p}: expected a mapping at the top level")
        data = loaded or {}
    for key, value in overrides.items():
        if isinstance(value, BaseModel):
            value = value.model_dump()
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data = {**data, key: {**data[key], **value}}
        else:
            data = {**data, key: value}
    try:
        return config_from_dict(data)
    except ConfigError as exc:
        where = f"config file {path}: " if path is not None else ""
        raise ConfigError(f"{where}{exc}") from None


def _yaml_scalar(value: Any) -> str:
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=10**9).strip()
    if text.endswith("\n..."):
        text = text[: -len("\n...")]
    return text.removesuffix("...").strip()


def _dump_model(model: BaseModel, indent: int, out: list[str]) -> None:
    pad = "  " * indent
    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        desc = info.description or ""
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        tag = " [paper]" if extra.get("paper") else ""
        if isinstance(value, BaseModel):
            doc = (type(value).__doc__ or "").strip().splitlines()
            if doc:
                out.append(f"{pad}# {doc[0]}")
            out.append(f"{pad}{name}:")
            _dump_model(value, indent + 1, out)
            continue
        if desc or tag:
            text = " ".join(desc.split()) + tag
            out.append(f"{pad}# {text.strip()}")
        if isinstance(value, BaseModel | dict) or (
            isinstance(value, list | tuple) and value and isinstance(value[0], BaseModel | dict)
        ):
            plain = value.model_dump() if isinstance(value, BaseModel) else value
            if isinstance(plain, list | tuple):
                plain = [v.model_dump() if isinstance(v, BaseModel) else v for v in plain]
            block = yaml.safe_dump({name: plain}, sort_keys=False, default_flow_style=False, width=10**9)
            out.extend(pad + line for line in block.rstrip("\n").splitlines())
        else:
            if isinstance(value, tuple):
                value = list(value)
            out.append(f"{pad}{name}: {_yaml_scalar(value)}")


def dump_config_yaml(cfg: ZestConfig | None = None) -> str:
    """Render a config as commented YAML (the source of ``configs/default.yaml``)."""
    cfg = cfg or ZestConfig()
    out = [
        "# ZeST-Nav configuration. Generated by `zest config dump`; every key is optional.",
        "# Keys marked [paper] take their default from the ZeST paper.",
        "",
    ]
    for name in type(cfg).model_fields:
        section = getattr(cfg, name)
        doc = (type(section).__doc__ or "").strip().splitlines()
        if doc:
            out.append(f"# {doc[0]}")
        out.append(f"{name}:")
        _dump_model(section, 1, out)
        out.append("")
    return "\n".join(out)
