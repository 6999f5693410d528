"""Configuration of the traversability oracle (prompt, backends, parsing, async queries)."""

from __future__ import annotations

from typing import Literal

from zestnav.config_base import ConfigModel, field, paper

__all__ = ["OracleConfig"]


class OracleConfig(ConfigModel):
    """Backend choice and request parameters."""

    backend: Literal["openai", "sim", "replay"] = field("sim", "Which oracle backend answers")
    model: str = paper("gpt-4o", "Model name for the OpenAI-compatible backend (the paper: GPT-4o)")
