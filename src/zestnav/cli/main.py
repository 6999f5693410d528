"""The ``zest`` command line.

Each sub-command lives in its own module, which exposes ``register(app)``; this module only
assembles them, so the command groups stay independent.
"""

from __future__ import annotations

import typer

from zestnav import __version__
from zestnav.cli import bench_cmd, config_cmd, demo_cmd, label_cmd

__all__ = ["app", "main"]


def _make_app() -> typer.Typer:
    app = typer.Typer(
        name="zest",
        help=(
            "ZeST-Nav: zero-shot LLM traversability navigation.\n\n"
            "A multimodal LLM rates numbered image regions; the answers are fused into a "
            "Bayesian (NIG) voxel map; planning (RRT*) and control (MPPI) use the map's CVaR."
        ),
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        context_settings={"help_option_names": ["-h", "--help"]},
    )

    def _version(value: bool) -> None:
        if value:
            typer.echo(f"zest {__version__}")
            raise typer.Exit()

    @app.callback()
    def _root(
        version: bool = typer.Option(
            False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ) -> None:
        """ZeST-Nav command line."""

    for module in (demo_cmd, label_cmd, bench_cmd, config_cmd):
        module.register(app)
    return app


app = _make_app()


def main() -> None:
    """Console-script entry point."""
    app()
