"""``zest demo``. (Being written; see the issue tracker.)"""

from __future__ import annotations

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Attach ``zest demo`` to ``app``."""
