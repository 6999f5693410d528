"""``zest bench``: closed-loop navigation benchmarks (``zest bench nav``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NoReturn

import typer

__all__ = ["register"]

_DEFAULT_SCENARIOS = "outdoor,indoor,mud_trap,grass_passage"
_DEFAULT_METHODS = "zest,geometric,convoi,ground_truth"


def _split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _expand(paths: list[Path]) -> list[Path]:
    """Each path, or the sorted files a glob pattern in it matches (``'runs/seed*.json'``, quoted so that the
    shell leaves it to us: one ``--base`` then takes every seed).

    Raises
    ------
    InputError
        A pattern matches no file.
    """
    import glob

    from zestnav.errors import InputError

    out: list[Path] = []
    for p in paths:
        text = str(p)
        if any(ch in text for ch in "*?["):
            hits = sorted(glob.glob(text))
            if not hits:
                raise InputError(f"{text}: the pattern matches no file")
            out.extend(Path(h) for h in hits)
        else:
            out.append(p)
    return out


def _fail(exc: Exception) -> NoReturn:
    """Print ``error: <exc>`` on stderr and exit with code 2 (bad input, not a crash)."""
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(2) from None


def _write_json(path: Path | None, doc: Any) -> None:
    """Write ``doc`` as indented JSON to ``path`` (atomically), when a path is given."""
    if path is not None:
        from zestnav.io import atomic_write_text

        atomic_write_text(path, json.dumps(doc, indent=2) + "\n")


def register(app: typer.Typer) -> None:
    """Attach the ``bench`` command group to ``app``."""
    group = typer.Typer(help="Benchmarks (closed-loop navigation).", no_args_is_help=True)

    @group.command("nav")
    def nav(
        scenarios: str = typer.Option(_DEFAULT_SCENARIOS, "--scenarios", help="Comma-separated world kinds: "
                                      "outdoor, indoor, mud_trap, grass_passage, easy."),
        methods: str = typer.Option(_DEFAULT_METHODS, "--methods", help="Comma-separated methods: zest, geometric, "
                                    "convoi, ground_truth, zest_last_value, zest_no_count, zest_no_speed, "
                                    "zest_gt_masks."),
        episodes: int = typer.Option(20, "--episodes", "-n", min=1, help="Episodes per scenario and method."),
        seed: int = typer.Option(0, "--seed", help="Picks the worlds and every random stream (same seed, "
                                 "same results)."),
        workers: int = typer.Option(1, "--workers", "-w", min=1, help="Parallel worker processes."),
        out: Path | None = typer.Option(None, "--out", help="Directory for table.md, results.csv, episodes.csv, "
                                        "results.json (and episodes.jsonl, written as episodes finish)."),
        json_path: Path | None = typer.Option(None, "--json", help="Also write the JSON document here."),
        config: Path | None = typer.Option(None, "--config", "-c", help="YAML config merged over the defaults."),
        query_policy: str | None = typer.Option(None, "--query-policy", help="Override navigation.query_policy.kind: "
                                                "every_image or information."),
        backend: str | None = typer.Option(None, "--backend", help="Oracle backend: sim, openai or replay "
                                           "(default: the config's, 'sim'); the convoi method sends its drawn "
                                           "paths to it too (no replay)."),
        no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar; one line per episode "
                                         "on stderr."),
        noise_replicate: int = typer.Option(0, "--noise-replicate", min=0, help="0: the seed's random streams; "
                                            "R > 0: the same worlds with independent sensor, oracle and planner "
                                            "noise (compare with the run at 0 to see what chance alone changes)."),
    ) -> None:
        """Run seeded episodes of every scenario x method and print the paper's Table I (successes/runs)."""
        from zestnav.config import load_config
        from zestnav.errors import ConfigError, ZestError
        from zestnav.navigation.bench import run_benchmark, write_outputs

        try:
            cfg = load_config(config)
            if query_policy is not None:
                qp = cfg.navigation.query_policy.replace(kind=query_policy)
                cfg = cfg.replace(navigation=cfg.navigation.replace(query_policy=qp))
            sc, me = _split(scenarios), _split(methods)

            def log(r) -> None:
                typer.echo(f"{r.scenario}/{r.method}#{r.episode}: {r.outcome} t={r.time_s:.1f}s "
                           f"q={r.n_queries} wall={r.wall_s:.1f}s {r.message}", err=True)

            results = run_benchmark(sc, me, episodes, seed, workers=workers, config=cfg, oracle_backend=backend,
                                    progress=not no_progress, on_result=log if no_progress else None,
                                    journal=None if out is None else out / "episodes.jsonl",
                                    noise_replicate=noise_replicate)
            meta = {"scenarios": sc, "methods": me, "episodes": episodes, "seed": seed, "workers": workers,
                    "backend": backend or cfg.oracle.backend, "query_policy": cfg.navigation.query_policy.kind}
            if noise_replicate:
                meta["noise_replicate"] = noise_replicate
            _, md = write_outputs(results, cfg, meta, out, json_path)
        except (ConfigError, ZestError, ValueError) as exc:
            _fail(exc)
        typer.echo(md, nl=False)
        wall = sum(r.wall_s for r in results)
        typer.echo(f"{len(results)} episodes, {wall:.1f} s of episode CPU time"
                   + (f"; wrote {out}/table.md, results.csv, episodes.csv, results.json" if out else "")
                   + (f"; JSON {json_path}" if json_path else ""))

    @group.command("table")
    def table(
        files: list[Path] = typer.Argument(..., help="JSON documents written by `zest bench nav --json` (e.g. "
                                           "one per seed; a quoted glob pattern takes every file it matches); "
                                           "their episodes are pooled."),
        out: Path | None = typer.Option(None, "--out", "-o", help="Also write the Markdown here."),
    ) -> None:
        """Pool the episodes of several `zest bench nav` runs (e.g. three seeds) into one Table I, with each
        success rate's Wilson 95 % interval."""
        from zestnav.errors import ZestError
        from zestnav.io import atomic_write_text
        from zestnav.navigation.bench import aggregate, load_results, table_markdown

        try:
            md = table_markdown(aggregate(load_results(_expand(files))))
            if out is not None:
                atomic_write_text(out, md)
        except (ZestError, OSError) as exc:
            _fail(exc)
        typer.echo(md, nl=False)

    @group.command("compare")
    def compare(
        base: list[Path] = typer.Option(..., "--base", "-b", help="JSON of the base run (`zest bench nav "
                                        "--json`); repeat for several seeds or noise replicates, or give a "
                                        "quoted glob pattern ('old/seed*.json')."),
        new: list[Path] = typer.Option(..., "--new", "-n", help="JSON of the run to compare; repeat for "
                                       "several seeds, or give a quoted glob pattern."),
        json_path: Path | None = typer.Option(None, "--json", help="Also write the comparison as JSON here."),
        max_changed: int = typer.Option(50, "--max-changed", min=0, help="Changed episodes listed in the "
                                        "Markdown (all of them are in --json)."),
        pair_methods: list[str] = typer.Option([], "--pair-methods", help="NEW=BASE: pair the new run's method "
                                               "NEW with the base run's BASE on the same worlds (e.g. "
                                               "zest_gt_masks=zest); repeatable."),
    ) -> None:
        """Compare two runs world by world: the same (scenario, method, seed, episode) plays the same world
        in both, so each row counts the episodes a change gained and lost, with the exact McNemar p-value.
        Runs with noise replicates (`--noise-replicate`, several files per seed) pair each world's success
        rate over its replicates and test the changes with the exact paired sign-flip test."""
        from zestnav.errors import InputError, ZestError
        from zestnav.navigation.compare import compare_runs, comparison_markdown, load_episodes

        try:
            methods = {}
            for item in pair_methods:
                k, sep, v = item.partition("=")
                if not sep or not k.strip() or not v.strip():
                    raise InputError(f"--pair-methods: expected NEW=BASE (e.g. zest_gt_masks=zest), got {item!r}")
                methods[k.strip()] = v.strip()
            cmp = compare_runs(load_episodes(_expand(base)), load_episodes(_expand(new)), methods=methods)
            _write_json(json_path, cmp)
        except (ZestError, OSError) as exc:
            _fail(exc)
        typer.echo(comparison_markdown(cmp, max_changed=max_changed), nl=False)

    @group.command("replicates")
    def replicates(
        files: list[Path] = typer.Argument(..., help="JSON documents written by `zest bench nav --json` on the same "
                                           "seeds with different --noise-replicate values (a quoted glob pattern "
                                           "takes every file it matches)."),
        json_path: Path | None = typer.Option(None, "--json", help="Also write the summary as JSON here."),
        max_worlds: int = typer.Option(50, "--max-worlds", min=0, help="Worlds listed in the Markdown (all of "
                                       "them are in --json)."),
    ) -> None:
        """Which failures are the world's and which are chance: each world's outcomes over its noise replicates
        (always, never or sometimes a success), and the share of episodes two runs that differ only by noise
        disagree on (the yardstick of `zest bench compare`)."""
        from zestnav.errors import ZestError
        from zestnav.navigation.compare import load_episodes, replicate_summary, replicates_markdown

        try:
            summary = replicate_summary(load_episodes(_expand(files)))
            _write_json(json_path, summary)
        except (ZestError, OSError) as exc:
            _fail(exc)
        typer.echo(replicates_markdown(summary, max_worlds=max_worlds), nl=False)

    @group.command("budget")
    def budget(
        files: list[Path] = typer.Argument(..., help="JSON documents written by `zest bench nav --json`, best run "
                                           "with a long limit (`sim: {episode_timeout_s: 300}` in --config); a "
                                           "quoted glob pattern takes every file it matches."),
        budgets: str = typer.Option("", "--budgets", help="Comma-separated budgets in seconds (default: every "
                                    "30 s up to the runs' episode limit); none may exceed that limit."),
        figure: Path | None = typer.Option(None, "--figure", help="Also write the success-by-budget curves "
                                           "as PNG here."),
        json_path: Path | None = typer.Option(None, "--json", help="Also write the summary as JSON here."),
    ) -> None:
        """How many episodes each time budget would have let reach the goal: the episode limit only ends
        the loop, so one run with a long limit gives every shorter budget's successes exactly."""
        from zestnav.errors import InputError, ZestError
        from zestnav.navigation.compare import budget_markdown, load_episodes, run_timeout_s, success_by_budget
        from zestnav.navigation.figures import budget_figure

        try:
            paths = _expand(files)
            limit = run_timeout_s(paths)
            try:
                bs = [float(b) for b in _split(budgets)]
            except ValueError:
                raise InputError(f"--budgets: expected comma-separated seconds, got {budgets!r}") from None
            if not bs:
                bs = [30.0 * k for k in range(1, int(limit // 30) + 1)] or [limit]
                if bs[-1] < limit:
                    bs.append(limit)
            summary = success_by_budget(load_episodes(paths), bs, limit)
            _write_json(json_path, summary)
            if figure is not None:
                budget_figure(summary, figure)
        except (ZestError, OSError) as exc:
            _fail(exc)
        typer.echo(budget_markdown(summary), nl=False)
        if figure is not None:
            typer.echo(f"figure: {figure}")

    @group.command("failures")
    def failures(
        files: list[Path] = typer.Argument(..., help="JSON documents written by `zest bench nav --json` (a quoted "
                                           "glob pattern takes every file it matches)."),
        near_m: float = typer.Option(3.0, "--near-m", help="A time-limit failure that came within this many "
                                     "metres of the goal counts as 'near the goal'."),
        json_path: Path | None = typer.Option(None, "--json", help="Also write the summary as JSON here."),
    ) -> None:
        """Why the episodes failed, per scenario and method: collisions, hazard entries by terrain, no-progress
        stalls, and the episode time limit reached near the goal or far from it."""
        from zestnav.errors import ZestError
        from zestnav.navigation.compare import failure_summary, failures_markdown, load_episodes

        try:
            summary = failure_summary(load_episodes(_expand(files)), near_m=near_m)
            _write_json(json_path, summary)
        except (ZestError, OSError) as exc:
            _fail(exc)
        typer.echo(failures_markdown(summary), nl=False)

    @group.command("time")
    def time_shares(
        files: list[Path] = typer.Argument(..., help="JSON documents written by `zest bench nav --json` since "
                                           "session 39 (their episodes carry status_s and tier_s; a quoted glob "
                                           "pattern takes every file it matches)."),
        json_path: Path | None = typer.Option(None, "--json", help="Also write the summary as JSON here."),
    ) -> None:
        """Where the simulated time went, per scenario, method and outcome (success or failure): mean time and
        speed, and the share of time under each navigator status (tracking, no_path, vetoed, looking, ...) and
        each planning tier (strict, relaxed, tight, ...)."""
        from zestnav.errors import ZestError
        from zestnav.navigation.compare import load_episodes, time_markdown, time_summary

        try:
            summary = time_summary(load_episodes(_expand(files)))
            _write_json(json_path, summary)
        except (ZestError, OSError) as exc:
            _fail(exc)
        typer.echo(time_markdown(summary), nl=False)

    app.add_typer(group, name="bench")
