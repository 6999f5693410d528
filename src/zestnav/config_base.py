"""Base class and helpers for the typed, frozen configuration models.

Every stage defines its own section model (``zestnav.<stage>.config``) deriving from
:class:`ConfigModel`; :mod:`zestnav.config` composes them into :class:`~zestnav.config.ZestConfig`
and parses YAML at the edge.

Use :func:`paper` for a default taken from the ZeST paper, so that the generated
``configs/default.yaml`` marks it as such::

    class RRTConfig(ConfigModel):
        step_m: float = paper(0.5, "Steer step delta of Algorithm 1, metres", gt=0)
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ConfigModel", "paper", "field"]


class ConfigModel(BaseModel):
    """Frozen pydantic model that rejects unknown keys (typos fail at load time)."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)

    def replace(self, **changes: Any) -> "ConfigModel":
        """Return a validated copy with some fields changed (the model is frozen)."""
        data = self.model_dump()
        data.update(changes)
        return type(self).model_validate(data)


def field(default: Any, description: str, **constraints: Any) -> Any:
    """A documented config field with pydantic constraints (``gt``, ``ge``, ``le`` ...)."""
    return Field(default, description=description, **constraints)


def paper(default: Any, description: str, **constraints: Any) -> Any:
    """Like :func:`field` but marks the default as taken from the ZeST paper."""
    return Field(default, description=description, json_schema_extra={"paper": True}, **constraints)
