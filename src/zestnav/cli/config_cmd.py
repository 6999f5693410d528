"""``zest config``: print the default configuration, validate a file."""

from __future__ import annotations

from pathlib import Path

import typer

from zestnav.config import dump_config_yaml, load_config
from zestnav.errors import ConfigError

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Attach the ``config`` command group to ``app``."""
    group = typer.Typer(
        help=(
            "Show or check configuration files (YAML, one section per stage: robot, segmentation, "
            "oracle, mapping, risk, planning, control, sim, navigation; every key is optional)."
        ),
        no_args_is_help=True,
    )

    # Help texts are rich markup: "\[paper]" prints a literal "[paper]".
    @group.command("dump")
    def dump(
        config: Path | None = typer.Option(
            None, "--config", "-c", help="YAML file to merge over the defaults before printing."
        ),
        out: Path | None = typer.Option(
            None, "--out", "-o", help="Write to this file (atomically) instead of stdout."
        ),
    ) -> None:
        """Print the full configuration as commented YAML.

        Every key has a comment; keys marked \\[paper] take their default from the ZeST paper.

        Without --config this is the shipped default: configs/default.yaml is generated with \
`zest config dump -o configs/default.yaml`.

        Exit code 2 on an invalid --config file or an unwritable --out.
        """
        try:
            cfg = load_config(config)
        except ConfigError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        text = dump_config_yaml(cfg)
        if out is None:
            typer.echo(text, nl=False)
            return
        from zestnav.io import atomic_write_text

        try:
            atomic_write_text(out, text)
        except OSError as exc:
            typer.echo(f"error: --out {out}: cannot write ({exc.strerror or exc})", err=True)
            raise typer.Exit(2) from None
        typer.echo(f"wrote {out}")

    @group.command("check")
    def check(path: Path = typer.Argument(..., help="YAML config file to validate.")) -> None:
        """Validate a config file against the typed models.

        Checks YAML syntax, unknown keys (typos) and every value's type and range.

        Prints 'PATH: ok' and exits 0 when valid; otherwise prints each offending field (e.g. config field \
'mapping.resolution_m': Input should be greater than 0) and exits 2.
        """
        try:
            load_config(path)
        except ConfigError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        typer.echo(f"{path}: ok")

    app.add_typer(group, name="config")
