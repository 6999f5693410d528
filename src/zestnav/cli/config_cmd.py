"""``zest config``: print the default configuration, validate a file."""

from __future__ import annotations

from pathlib import Path

import typer

from zestnav.config import dump_config_yaml, load_config
from zestnav.errors import ConfigError

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Attach the ``config`` command group to ``app``."""
    group = typer.Typer(help="Show or check configuration files.", no_args_is_help=True)

    @group.command("dump")
    def dump(
        config: Path | None = typer.Option(
            None, "--config", "-c", help="YAML file to merge over the defaults before printing."
        ),
        out: Path | None = typer.Option(None, "--out", "-o", help="Write to this file instead of stdout."),
    ) -> None:
        """Print the full configuration as commented YAML (keys marked [paper] come from the paper)."""
        try:
            cfg = load_config(config)
        except ConfigError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        text = dump_config_yaml(cfg)
        if out is None:
            typer.echo(text, nl=False)
        else:
            from zestnav.io import atomic_write_text

            atomic_write_text(out, text)
            typer.echo(f"wrote {out}")

    @group.command("check")
    def check(path: Path = typer.Argument(..., help="YAML config file to validate.")) -> None:
        """Validate a config file; exit 2 with the offending field named if it is invalid."""
        try:
            load_config(path)
        except ConfigError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        typer.echo(f"{path}: ok")

    app.add_typer(group, name="config")
