"""``zest demo``: runnable demonstrations.

``zest demo --out DIR`` (default ``--kind nav``) runs one simulated outdoor episode of the full
ZeST loop with the simulated oracle (:func:`zestnav.navigation.demo.run_demo`), prints the
outcome and writes ``DIR/episode.png`` (marked camera image, CVaR and count layers with the
planned path and the driven trajectory, true terrain). It exits 0 when the robot reached the
goal, 1 otherwise.

``zest demo --kind map`` builds a voxel map from a synthetic labelled scene
(:mod:`zestnav.cli.demo_map`), prints a summary and writes ``DIR/map_layers.png`` (the grid
layers) and ``DIR/voxel_map.npz`` (the map).
"""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register", "DEMO_KINDS"]

#: Demo kinds accepted by ``--kind``.
DEMO_KINDS = ("nav", "map")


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


def _run_nav_demo(out: Path, seed: int, episode: int, scenario: str, method: str, config: Path | None,
                  backend: str | None, animation: bool) -> int:
    import time

    from rich.console import Console
    from rich.table import Table

    from zestnav.config import load_config
    from zestnav.errors import ConfigError, ZestError
    from zestnav.navigation.demo import run_demo

    console = Console()
    try:
        cfg = load_config(config)
        console.print(f"[bold]ZeST-Nav demo[/bold]: one simulated [bold]{scenario}[/bold] episode, method "
                      f"[bold]{method}[/bold], oracle backend [bold]{backend or cfg.oracle.backend}[/bold], "
                      f"seed {seed}, episode {episode}")
        t0 = time.perf_counter()
        result, files = run_demo(out, scenario=scenario, method=method, seed=seed, episode=episode, config=cfg,
                                 backend=backend, animation=animation)
        wall = time.perf_counter() - t0
    except (ConfigError, ZestError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    t = Table(show_header=False, title="episode")
    t.add_column("item")
    t.add_column("value", justify="right")
    colour = "green" if result.success else "red"
    t.add_row("outcome", f"[{colour}]{result.outcome}[/{colour}]" + (f" ({result.message})" if result.message else ""))
    t.add_row("simulated time", f"{result.time_s:.1f} s")
    t.add_row("distance driven", f"{result.path_length_m:.1f} m")
    t.add_row("oracle queries / answers", f"{result.n_queries} / {result.n_answers}")
    t.add_row("tokens (estimated where the backend reports none)", f"{result.tokens:,}")
    t.add_row("replans", str(result.n_replans))
    t.add_row("wall time", f"{wall:.1f} s")
    console.print(t)
    for f in files:
        console.print(f"wrote [bold]{f}[/bold]")
    return 0 if result.success else 1


def register(app: typer.Typer) -> None:
    """Attach ``zest demo`` to ``app``."""

    @app.command("demo")
    def demo(
        out: Path = typer.Option(Path("out/demo"), "--out", "-o", help="Output directory (created if missing)."),
        kind: str = typer.Option("nav", "--kind", help="Which demo: 'nav' (a simulated episode of the full loop) "
                                 "or 'map' (synthetic scene -> voxel map -> grid PNG)."),
        seed: int = typer.Option(0, "--seed", help="Seed: picks the world and every random stream."),
        episode: int = typer.Option(2, "--episode", min=0, help="nav demo: episode index under the seed (the "
                                    "default, seed 0 episode 2, is an outdoor world with a stream and a ford; "
                                    "`zest bench nav` reports the success rate over many)."),
        scenario: str = typer.Option("outdoor", "--scenario", help="nav demo: world kind (outdoor, indoor, "
                                     "mud_trap, grass_passage, easy)."),
        method: str = typer.Option("zest", "--method", help="nav demo: zest, geometric, convoi, ground_truth, "
                                   "zest_last_value, zest_no_count, zest_no_speed, zest_gt_masks."),
        backend: str | None = typer.Option(None, "--backend", help="nav demo: oracle backend (sim, openai, replay); "
                                           "default from the config (sim)."),
        config: Path | None = typer.Option(None, "--config", "-c", help="nav demo: YAML config over the defaults."),
        animation: bool = typer.Option(False, "--animation", help="nav demo: also write episode.gif."),
        poses: int = typer.Option(6, "--poses", min=1, max=50, help="Map demo: number of scan poses along the path."),
    ) -> None:
        """Run a demo and write its outputs into OUT (nav: exit 0 when the goal was reached)."""
        if kind not in DEMO_KINDS:
            raise typer.BadParameter(f"unknown demo kind {kind!r}; choose from {', '.join(DEMO_KINDS)}",
                                     param_hint="--kind")
        if kind == "nav":
            code = _run_nav_demo(out, seed, episode, scenario, method, config, backend, animation)
            if code:
                raise typer.Exit(code)
            return
        from zestnav.cli.demo_map import run_map_demo

        summary = run_map_demo(out, seed=seed, n_poses=poses)
        _print_map_summary(summary)
