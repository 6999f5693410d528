"""``zest bench nav``: episodes of every (scenario, method) in parallel, aggregated like the paper's Table I.

Episodes are independent tasks run in a process pool (``spawn`` context, so it is safe on every
platform and with numba). Each task re-creates its configuration from a plain dict and its
world and random streams from ``(seed, scenario, episode)`` (:func:`~zestnav.navigation.episode.episode_seeds`),
so the results do not depend on the number of workers, the machine, or the order tasks finish.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import multiprocessing
import platform
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zestnav.errors import InputError
from zestnav.navigation.compare import interval_text, load_episodes, wilson_interval
from zestnav.navigation.episode import SCENARIOS, EpisodeResult, check_noise_replicate, run_episode
from zestnav.navigation.methods import get_method

__all__ = ["BenchTask", "run_benchmark", "aggregate", "table_markdown", "rows_csv", "episodes_csv",
           "results_json", "write_outputs", "load_journal", "load_results", "RESULT_KEYS"]

#: Keys of each row of ``results`` in the JSON output (the public interface).
RESULT_KEYS = ("scenario", "method", "episodes", "successes", "collisions", "hazard_entries", "timeouts",
               "mean_path_length_m", "mean_time_s", "mean_queries")


@dataclass(frozen=True)
class BenchTask:
    """One episode to run."""

    scenario: str
    method: str
    episode: int
    seed: int
    noise_replicate: int = 0


def _run_task(task: BenchTask, config_data: dict[str, Any], oracle_backend: str | None) -> dict[str, Any]:
    from zestnav.config import config_from_dict

    cfg = config_from_dict(config_data)
    res, _ = run_episode(task.scenario, task.method, seed=task.seed, episode=task.episode, config=cfg,
                         oracle_backend=oracle_backend, noise_replicate=task.noise_replicate)
    d = res.to_dict(include_wall=True)
    return d


def _result_from_dict(d: dict[str, Any]) -> EpisodeResult:
    keys = EpisodeResult.__dataclass_fields__
    return EpisodeResult(**{k: d[k] for k in keys if k in d} | {"wall_s": d.get("wall_s", 0.0)})


def run_benchmark(
    scenarios: Sequence[str],
    methods: Sequence[str],
    episodes: int,
    seed: int = 0,
    *,
    workers: int = 1,
    config: Any = None,
    oracle_backend: str | None = None,
    progress: bool = True,
    on_result: Callable[[EpisodeResult], None] | None = None,
    journal: Path | None = None,
    noise_replicate: int = 0,
) -> list[EpisodeResult]:
    """Run ``episodes`` episodes of each scenario x method; returns results sorted by (scenario, method, episode).

    ``noise_replicate`` > 0 plays the same worlds with independent sensor, oracle and planner noise
    (:func:`~zestnav.navigation.episode.episode_seeds`): compared with ``zest bench compare`` against the
    run with 0, the changed outcomes are what chance alone changes.

    Tasks are submitted episode-major. With ``progress``, a live bar on a terminal, or one plain line per
    finished episode when stdout is not one (a log file). With ``journal``, each finished episode is appended to that
    JSON-lines file as it completes (``load_journal`` reads it back), so a run that is stopped
    early still leaves its finished episodes.

    Raises
    ------
    InputError
        Unknown scenario or method, ``episodes < 1``, ``workers < 1`` or ``noise_replicate < 0``.
    ConfigError
        The oracle backend cannot serve a method (``convoi`` with ``replay``); checked before any episode runs.
    """
    from zestnav.config import ZestConfig
    from zestnav.navigation.convoi import check_path_choice_backend

    for s in scenarios:
        if s not in SCENARIOS:
            raise InputError(f"scenarios: unknown scenario {s!r}; known: {', '.join(SCENARIOS)}")
    for m in methods:
        get_method(m)
    if episodes < 1:
        raise InputError(f"episodes: need at least 1, got {episodes}")
    if workers < 1:
        raise InputError(f"workers: need at least 1, got {workers}")
    noise_replicate = check_noise_replicate(noise_replicate)
    cfg = config if config is not None else ZestConfig()
    if any(get_method(m).grid == "convoi" for m in methods):
        check_path_choice_backend(oracle_backend or cfg.oracle.backend)
    data = cfg.model_dump(mode="json")
    # episode-major order: a run stopped early still covers every (scenario, method) cell evenly
    tasks = [BenchTask(s, m, e, int(seed), int(noise_replicate))
             for e in range(episodes) for s in scenarios for m in methods]
    out: list[EpisodeResult] = []

    bar = None
    lines = False  # progress as one plain line per episode (stdout is a log file, not a terminal)
    if progress:
        from rich.console import Console

        if Console().is_terminal:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
                TimeRemainingColumn

            bar = Progress(TextColumn("[bold]bench nav[/]"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                           TimeRemainingColumn(), TextColumn("{task.description}"), transient=False)
            bar.start()
            tid = bar.add_task("", total=len(tasks))
        else:
            lines = True
    t0 = time.monotonic()

    jf = None
    if journal is not None:
        Path(journal).parent.mkdir(parents=True, exist_ok=True)
        jf = open(journal, "w", encoding="utf-8")  # noqa: SIM115 - closed in the finally below

    def done(d: dict[str, Any]) -> None:
        r = _result_from_dict(d)
        out.append(r)
        if jf is not None:
            jf.write(json.dumps(d) + "\n")
            jf.flush()
        if on_result is not None:
            on_result(r)
        ok = sum(x.success for x in out)
        if bar is not None:
            bar.update(tid, advance=1,
                       description=f"{r.scenario}/{r.method}#{r.episode}: {r.outcome}  ({ok}/{len(out)} ok)")
        elif lines:
            print(f"bench nav {len(out)}/{len(tasks)} [{time.monotonic() - t0:.0f} s] {r.scenario}/{r.method}"
                  f"#{r.episode}: {r.outcome} at {r.time_s:.1f} s ({ok}/{len(out)} ok)", flush=True)

    try:
        if workers == 1:
            for t in tasks:
                done(_run_task(t, data, oracle_backend))
        else:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futs = [pool.submit(_run_task, t, data, oracle_backend) for t in tasks]
                for f in as_completed(futs):
                    done(f.result())
    finally:
        if bar is not None:
            bar.stop()
        if jf is not None:
            jf.close()
    order_s = {s: i for i, s in enumerate(scenarios)}
    order_m = {m: i for i, m in enumerate(methods)}
    out.sort(key=lambda r: (order_s[r.scenario], order_m[r.method], r.episode))
    return out


def load_journal(path: str | Path) -> list[EpisodeResult]:
    """Episodes written by ``run_benchmark(..., journal=path)`` (complete lines only)."""
    out = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line:
            try:
                out.append(_result_from_dict(json.loads(line)))
            except (ValueError, KeyError):
                continue
    return out


def load_results(paths: Sequence[str | Path]) -> list[EpisodeResult]:
    """The episodes of one or more ``zest bench nav --json`` documents as :class:`EpisodeResult` (to pool
    several seeds' runs into one table with :func:`aggregate`).

    Raises
    ------
    InputError
        What :func:`~zestnav.navigation.compare.load_episodes` rejects, or an episode lacking one of
        the metrics the tables need.
    """
    out = []
    required = [k for k, f in EpisodeResult.__dataclass_fields__.items() if k != "wall_s"
                and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    for i, d in enumerate(load_episodes(paths)):
        missing = [k for k in required if k not in d]
        if missing:
            raise InputError(f"episode {i} ({d['scenario']}/{d['method']} seed {d['seed']} #{d['episode']}) "
                             f"lacks {', '.join(missing)}")
        out.append(_result_from_dict(d))
    return out


def _mean(xs: Sequence[float]) -> float | None:
    return float(np.mean(xs)) if len(xs) else None


def _r(x: float | None, nd: int = 4) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def aggregate(results: Sequence[EpisodeResult]) -> list[dict[str, Any]]:
    """One row per (scenario, method), in first-appearance order.

    ``mean_path_length_m`` and ``mean_time_s`` average over *all* episodes of the row (distance
    driven and simulated time until the episode ended); ``mean_time_to_goal_s`` and
    ``mean_path_length_success_m`` over the successful ones only (None when there are none).
    ``success_ci95_low`` / ``success_ci95_high``: the success rate's Wilson 95 % interval
    (:func:`~zestnav.navigation.compare.wilson_interval`).
    """
    rows: dict[tuple[str, str], list[EpisodeResult]] = {}
    for r in results:
        rows.setdefault((r.scenario, r.method), []).append(r)
    out = []
    for (s, m), rs in rows.items():
        succ = [r for r in rs if r.success]
        ci = wilson_interval(len(succ), len(rs))
        out.append({
            "scenario": s,
            "method": m,
            "episodes": len(rs),
            "successes": len(succ),
            "collisions": sum(r.outcome == "collision" for r in rs),
            "hazard_entries": sum(r.outcome == "hazard" for r in rs),
            "timeouts": sum(r.outcome == "timeout" for r in rs),
            "mean_path_length_m": _r(_mean([r.path_length_m for r in rs])),
            "mean_time_s": _r(_mean([r.time_s for r in rs])),
            "mean_queries": _r(_mean([r.n_queries for r in rs])),
            "mean_tokens": _r(_mean([r.tokens for r in rs]), 1),
            "success_rate": _r(len(succ) / len(rs)),
            "success_ci95_low": _r(ci[0]),
            "success_ci95_high": _r(ci[1]),
            "mean_time_to_goal_s": _r(_mean([r.time_s for r in succ])),
            "mean_path_length_success_m": _r(_mean([r.path_length_m for r in succ])),
            "mean_replans": _r(_mean([r.n_replans for r in rs]), 2),
        })
    return out


def table_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The paper's Table I (successes/runs, methods x scenarios) followed by the detail table (``rows`` as
    :func:`aggregate` returns them)."""
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    meth = list(dict.fromkeys(r["method"] for r in rows))
    by = {(r["scenario"], r["method"]): r for r in rows}
    lines = ["| method | " + " | ".join(scen) + " |", "|---|" + "---|" * len(scen)]
    for m in meth:
        cells = []
        for s in scen:
            r = by.get((s, m))
            cells.append("-" if r is None else f"{r['successes']}/{r['episodes']}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines.append("")

    def f(x: Any, nd: int = 1) -> str:
        return "-" if x is None else f"{x:.{nd}f}"

    lines.append("| scenario | method | success | 95 % interval | collisions | hazard entries | timeouts | "
                 "path length m | time to goal s | mean time s | queries/ep | tokens/ep |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['method']} | {r['successes']}/{r['episodes']} | "
                     f"{interval_text((r['success_ci95_low'], r['success_ci95_high']))} | {r['collisions']} | "
                     f"{r['hazard_entries']} | {r['timeouts']} | {f(r['mean_path_length_m'])} | "
                     f"{f(r['mean_time_to_goal_s'])} | {f(r['mean_time_s'])} | {f(r['mean_queries'])} | "
                     f"{f(r['mean_tokens'], 0)} |")
    return "\n".join(lines) + "\n"


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    """CSV of ``rows``: the columns are every key in the order first seen (a row without one leaves it empty);
    a nested mapping becomes one column per name (``status_s.tracking``)."""
    flat = [{f"{k}.{n}" if isinstance(v, dict) else k: x
             for k, v in r.items() for n, x in (v.items() if isinstance(v, dict) else [(None, v)])} for r in rows]
    buf = io.StringIO()
    if flat:
        w = csv.DictWriter(buf, fieldnames=list(dict.fromkeys(k for r in flat for k in r)), lineterminator="\n",
                           restval="")
        w.writeheader()
        for r in flat:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return buf.getvalue()


def rows_csv(rows: Sequence[dict[str, Any]]) -> str:
    """The aggregated rows as CSV."""
    return _csv(rows)


def episodes_csv(results: Sequence[EpisodeResult]) -> str:
    """Every episode as CSV (with its wall time)."""
    return _csv([r.to_dict(include_wall=True) for r in results])


def results_json(rows: Sequence[dict[str, Any]], results: Sequence[EpisodeResult], config: Any,
                 meta: dict[str, Any]) -> dict[str, Any]:
    """The JSON document: ``{"results": rows, "episodes": [...], "config": {...}, "timing": {...}}``.

    ``results`` and ``episodes`` are reproducible for a seed; ``timing`` (wall times, machine)
    is not.
    """
    walls = [r.wall_s for r in results]
    return {
        "results": list(rows),
        "episodes": [r.to_dict() for r in results],
        "config": {**meta, "zest": config.model_dump(mode="json")},
        "timing": {"total_episode_wall_s": round(float(sum(walls)), 2),
                   "mean_episode_wall_s": round(float(np.mean(walls)), 3) if walls else None,
                   "max_episode_wall_s": round(float(max(walls)), 3) if walls else None,
                   "machine": platform.platform(), "python": platform.python_version()},
    }


def write_outputs(results: Sequence[EpisodeResult], config: Any, meta: dict[str, Any], out_dir: Path | None,
                  json_path: Path | None) -> tuple[list[dict[str, Any]], str]:
    """Write ``table.md``, ``results.csv``, ``episodes.csv``, ``results.json`` into ``out_dir`` and
    the JSON to ``json_path`` (atomically). Returns the rows and the Markdown."""
    from zestnav.io import atomic_write_text

    rows = aggregate(results)
    md = table_markdown(rows)
    doc = results_json(rows, results, config, meta)
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out_dir / "table.md", md)
        atomic_write_text(out_dir / "results.csv", rows_csv(rows))
        atomic_write_text(out_dir / "episodes.csv", episodes_csv(results))
        atomic_write_text(out_dir / "results.json", text)
    if json_path is not None:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(json_path), text)
    return rows, md
