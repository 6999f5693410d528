"""``zest demo``: runnable demonstrations.

``zest demo --out DIR`` (``--kind map``, the default for now) builds a voxel map from a
synthetic labelled scene (:mod:`zestnav.cli.demo_map`), prints a summary and writes
``DIR/map_layers.png`` (the grid layers) and ``DIR/voxel_map.npz`` (the map).
"""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register", "DEMO_KINDS"]

#: Demo kinds accepted by ``--kind``.
DEMO_KINDS = ("map",)


def _print_map_summary(summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    t = Table(title="ZeST-Nav map demo", show_header=False)
    t.add_column("item")
    t.add_column("value", justify="right")
    t.add_row("poses (LiDAR 16 x 1800 rays + depth camera)", str(summary["scans"]))
    t.add_row("points inserted", f"{summary['points']:,}")
    t.add_row("insertion time", f"{summary['insert_s'] * 1e3:.0f} ms ({summary['points_per_s'] / 1e3:,.0f} k points/s)")
    t.add_row("voxels stored / occupied / with traversability",
              f"{summary['voxels']:,} / {summary['occupied_voxels']:,} / {summary['observed_voxels']:,}")
    h, w = summary["grid_shape"]
    t.add_row("grid (0.1 m cells)", f"{h} x {w}, compressed in {summary['grid_s'] * 1e3:.0f} ms")
    t.add_row("cells known / labelled / geometric veto",
              f"{summary['known_cells']:,} / {summary['labelled_cells']:,} / {summary['veto_cells']:,}")
    console.print(t)
    p = Table(title="Traversability per patch (cells with observations)")
    for col in ("patch", "true", "cells", "mean", "CVaR 0.9"):
        p.add_column(col, justify="right" if col != "patch" else "left")
    for row in summary["patches"]:
        p.add_row(row["name"], f"{row['true']:.2f}", f"{row['cells_observed']:,}", f"{row['mean']:.2f}",
                  f"{row['cvar']:.2f}")
    console.print(p)
    console.print(f"wrote [bold]{summary['png']}[/bold] and [bold]{summary['npz']}[/bold]")


def register(app: typer.Typer) -> None:
    """Attach ``zest demo`` to ``app``."""

    @app.command("demo")
    def demo(
        out: Path = typer.Option(Path("out/demo"), "--out", "-o", help="Output directory (created if missing)."),
        kind: str = typer.Option("map", "--kind", help="Which demo: 'map' (synthetic scene -> voxel map -> grid PNG)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the synthetic sensor noise."),
        poses: int = typer.Option(6, "--poses", min=1, max=50, help="Map demo: number of scan poses along the path."),
    ) -> None:
        """Run a demo and write its outputs into OUT."""
        if kind not in DEMO_KINDS:
            raise typer.BadParameter(f"unknown demo kind {kind!r}; choose from {', '.join(DEMO_KINDS)}",
                                     param_hint="--kind")
        from zestnav.cli.demo_map import run_map_demo

        summary = run_map_demo(out, seed=seed, n_poses=poses)
        _print_map_summary(summary)
