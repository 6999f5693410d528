"""Comparing benchmark runs: success intervals, and paired episode-by-episode comparison of two runs.

Two runs of ``zest bench nav`` on the same seeds play the same worlds episode by episode
(``(scenario, seed, episode)`` fixes the world and, with the same ``--noise-replicate``, every random
stream), so a change is best judged
on the *pairs*: how many episodes it turned from failure into success and back. With ``b`` episodes
gained and ``c`` lost, the exact McNemar test asks how likely a split at least that uneven is if the
change did nothing (each discordant pair equally likely to go either way): the two-sided binomial
tail of ``min(b, c)`` in ``b + c`` fair trials. The closed loop is chaotic (a change of timing
changes many outcomes both ways), so the discordant pairs, not the totals, are what carry the
evidence, and :func:`replicate_summary` measures how many of them chance alone makes (runs of the same
worlds with other noise).

With noise replicates (``--noise-replicate``) in either run, :func:`compare_runs` pairs *worlds*: each
world's success rate over its replicates in one run against the other, tested by the exact paired
sign-flip (permutation) test on the per-world differences (:func:`sign_flip_exact_p`). The world is
the unit that the two runs share; its replicates are not independent of each other (a world that is
hard stays hard), so pooling them into McNemar's pairs would overstate the evidence. With one episode
per world in each run the sign-flip test is McNemar's test exactly.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from fractions import Fraction
from numbers import Rational
from pathlib import Path
from typing import Any

import numpy as np

from zestnav.errors import InputError

__all__ = ["wilson_interval", "mcnemar_exact_p", "sign_flip_exact_p", "load_episodes", "pair_episodes",
           "compare_runs", "comparison_markdown", "interval_text", "replicate_summary", "replicates_markdown",
           "run_timeout_s", "success_by_budget", "budget_markdown", "failure_cause", "failure_summary",
           "failures_markdown", "time_summary", "time_markdown", "FAILURE_CAUSES", "OUTCOMES"]

#: Episode outcomes, in the order the tables list them.
OUTCOMES = ("success", "collision", "hazard", "timeout")
_KEY = ("scenario", "method", "seed", "episode")
#: Failure causes of :func:`failure_cause`, in the order :func:`failures_markdown` lists them (a hazard entry
#: is ``"hazard"`` plus the terrain, e.g. ``"hazard: water"``, listed after ``"collision"``).
FAILURE_CAUSES = ("collision", "stall", "time limit, near the goal", "time limit, far from the goal")
_HAZARD_RE = re.compile(r"^stuck in (?P<terrain>[\w/ -]+?) at \(")


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for the default ``z``).

    Parameters
    ----------
    successes, n : int
        Successes and trials, ``0 <= successes <= n``.
    z : float
        Standard-normal quantile of the interval (1.96: 95 %).

    Returns
    -------
    (low, high) : tuple of float
        In [0, 1]; ``(0.0, 1.0)`` when ``n == 0``.

    Raises
    ------
    InputError
        Negative counts, ``successes > n``, or a non-positive or non-finite ``z``.
    """
    if isinstance(successes, bool) or isinstance(n, bool) or int(successes) != successes or int(n) != n:
        raise InputError(f"successes, n: expected integers, got {successes!r}, {n!r}")
    if n < 0 or successes < 0 or successes > n:
        raise InputError(f"successes, n: expected 0 <= successes <= n, got {successes}, {n}")
    if not (math.isfinite(z) and z > 0):
        raise InputError(f"z: expected a positive finite number, got {z!r}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def mcnemar_exact_p(gained: int, lost: int) -> float:
    """Two-sided exact McNemar p-value for ``gained`` and ``lost`` discordant pairs.

    ``min(1, 2 * P[X <= min(gained, lost)])`` with ``X ~ Binomial(gained + lost, 1/2)``; 1.0 when
    there is no discordant pair.

    Raises
    ------
    InputError
        Negative or non-integer counts.
    """
    if isinstance(gained, bool) or isinstance(lost, bool) or int(gained) != gained or int(lost) != lost:
        raise InputError(f"gained, lost: expected integers, got {gained!r}, {lost!r}")
    if gained < 0 or lost < 0:
        raise InputError(f"gained, lost: expected counts >= 0, got {gained}, {lost}")
    n = int(gained + lost)
    if n == 0:
        return 1.0
    k = int(min(gained, lost))
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def sign_flip_exact_p(differences: Sequence[Rational]) -> float:
    """Two-sided exact p-value of the paired sign-flip (permutation) test on per-world differences.

    Under the null hypothesis that a change does nothing, each world's difference ``d_i`` (its success
    rate in the new run minus that in the base run) is as likely to have either sign, so the observed
    sum ``T = sum d_i`` is compared with the distribution of ``S = sum e_i |d_i|`` over the ``2^n``
    equally likely sign vectors ``e``: ``p = P(|S| >= |T|)``, computed exactly (the differences are
    scaled to integers by the least common multiple of their denominators and the distribution of
    ``S`` is built by convolution). With every ``d_i`` in ``{-1, 0, 1}`` (one episode per world in each
    run) this is the exact McNemar test (:func:`mcnemar_exact_p`).

    Parameters
    ----------
    differences : sequence of rational numbers
        Per-world differences, e.g. ``Fraction(2, 3) - Fraction(1, 3)`` or integers; floats are
        refused (their rounding would make the exact test inexact).

    Returns
    -------
    float
        In (0, 1]; 1.0 when every difference is 0 or the sequence is empty.

    Raises
    ------
    InputError
        A difference that is not a rational number (a float, a bool, a string).
    """
    vals: list[Fraction] = []
    for d in differences:
        if isinstance(d, bool) or not isinstance(d, Rational):
            raise InputError(f"differences: expected rational numbers (int or Fraction), got {d!r}")
        if d != 0:
            vals.append(Fraction(d))
    if not vals:
        return 1.0
    scale = math.lcm(*(v.denominator for v in vals))
    a = [abs(int(v * scale)) for v in vals]
    t = abs(sum(int(v * scale) for v in vals))
    if t == 0:
        return 1.0
    total = sum(a)
    dist = np.zeros(2 * total + 1)  # P(S = s) at index s + total
    dist[total] = 1.0
    for ai in a:
        nxt = np.zeros_like(dist)
        nxt[ai:] += 0.5 * dist[:dist.size - ai]
        nxt[:dist.size - ai] += 0.5 * dist[ai:]
        dist = nxt
    return float(min(1.0, 2.0 * dist[total + t:].sum()))


def _finite_number(x: Any) -> bool:
    """Whether ``x`` is a finite int or float (a bool is not a number here)."""
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)


def _check_episode(d: Any, where: str) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected an episode object, got {type(d).__name__}")
    missing = [k for k in (*_KEY, "outcome") if k not in d]
    if missing:
        raise InputError(f"{where}: episode lacks {', '.join(missing)}")
    if d["outcome"] not in OUTCOMES:
        raise InputError(f"{where}: unknown outcome {d['outcome']!r} (expected one of {', '.join(OUTCOMES)})")
    for k in ("seed", "episode"):
        if isinstance(d[k], bool) or not isinstance(d[k], int):
            raise InputError(f"{where}: {k} must be an integer, got {d[k]!r}")
    rep = d.get("noise_replicate", 0)
    if isinstance(rep, bool) or not isinstance(rep, int) or rep < 0:
        raise InputError(f"{where}: noise_replicate must be an integer >= 0, got {rep!r}")
    return d


def _replicate(d: dict[str, Any]) -> int:
    """An episode's noise replicate (``zest bench nav --noise-replicate``; 0 when the record has none)."""
    return int(d.get("noise_replicate", 0))


def _read_json(p: Path) -> Any:
    """The JSON document in ``p``.

    Raises
    ------
    InputError
        The file cannot be read or is not JSON.
    """
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p}: not a JSON document ({exc})") from None


def load_episodes(paths: Iterable[str | Path]) -> list[dict[str, Any]]:
    """The ``episodes`` of one or more ``zest bench nav --json`` documents, concatenated.

    Episodes of the same world with different noise replicates (``noise_replicate``) are different
    episodes.

    Raises
    ------
    InputError
        A file that cannot be read or is not JSON, a document with no ``episodes`` list, an
        episode lacking ``scenario``, ``method``, ``seed``, ``episode`` or ``outcome`` or with an
        unknown outcome or a bad ``noise_replicate``, or the same episode twice.
    """
    out: list[dict[str, Any]] = []
    seen: dict[tuple[Any, ...], str] = {}
    for path in paths:
        p = Path(path)
        doc = _read_json(p)
        eps = doc.get("episodes") if isinstance(doc, dict) else None
        if not isinstance(eps, list):
            raise InputError(f"{p}: no 'episodes' list (expected the output of `zest bench nav --json`)")
        for i, d in enumerate(eps):
            d = _check_episode(d, f"{p}: episodes[{i}]")
            key = (*(d[k] for k in _KEY), _replicate(d))
            if key in seen:
                rep = f", noise replicate {key[-1]}" if key[-1] else ""
                raise InputError(f"{p}: episodes[{i}] ({_label(key[:-1])}{rep}) also appears in {seen[key]}")
            seen[key] = str(p)
            out.append(d)
    return out


def _label(key: tuple[Any, ...]) -> str:
    s, m, seed, ep = key
    return f"{s}/{m} seed {seed} #{ep}"


def pair_episodes(base: Sequence[dict[str, Any]], new: Sequence[dict[str, Any]]
                  ) -> tuple[list[tuple[dict[str, Any], dict[str, Any]]], int, int]:
    """Pairs of the same ``(scenario, method, seed, episode)`` in both runs, in ``base``'s order.

    Returns
    -------
    pairs : list of (base episode, new episode)
    only_base, only_new : int
        Episodes with no partner (left out of every paired figure).

    Raises
    ------
    InputError
        The same world twice in one run (two noise replicates of it included: :func:`compare_runs` pairs those).
    """
    wb, wn = _worlds(base, "base"), _worlds(new, "new")
    for name, worlds in (("base", wb), ("new", wn)):
        dup = next((k for k, eps in worlds.items() if len(eps) > 1), None)
        if dup is not None:  # two replicates of one world: not one episode per world
            raise InputError(f"{name} run: {_label(dup)} appears more than once")
    pairs = [(eps[0], wn[k][0]) for k, eps in wb.items() if k in wn]
    return pairs, len(wb) - len(pairs), len(wn) - len(pairs)


def _renamed(new: Sequence[dict[str, Any]], methods: Mapping[str, str]) -> list[dict[str, Any]]:
    """``new`` with each method ``k`` of ``methods`` named ``methods[k]`` (its own name kept as ``new_method``)."""
    for k, v in methods.items():
        if not isinstance(k, str) or not isinstance(v, str) or not k or not v:
            raise InputError(f"methods: expected method names, got {k!r} -> {v!r}")
        if v in {d["method"] for d in new} and v not in methods:
            raise InputError(f"methods: the new run's {k!r} is paired with {v!r}, which the new run holds "
                             "as well (compare one of the two)")
    return [{**d, "method": methods.get(d["method"], d["method"]), "new_method": d["method"]} for d in new]


def _worlds(run: Sequence[dict[str, Any]], name: str) -> dict[tuple[Any, ...], list[dict[str, Any]]]:
    """``run``'s episodes grouped by world ``(scenario, method, seed, episode)`` in first-seen order, each
    world's episodes sorted by noise replicate.

    Raises
    ------
    InputError
        The same world and noise replicate twice.
    """
    worlds: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for d in run:
        key = tuple(d[k] for k in _KEY)
        got = worlds.setdefault(key, [])
        if any(_replicate(e) == _replicate(d) for e in got):
            rep = f" (noise replicate {_replicate(d)})" if _replicate(d) else ""
            raise InputError(f"{name} run: {_label(key)}{rep} appears more than once")
        got.append(d)
    for eps in worlds.values():
        eps.sort(key=_replicate)
    return worlds


def _rate(eps: Sequence[dict[str, Any]]) -> Fraction:
    return Fraction(sum(e["outcome"] == "success" for e in eps), len(eps))


def _shares(eps: Sequence[dict[str, Any]]) -> dict[str, Fraction]:
    """The share of each outcome among a world's episodes (two runs with different numbers of replicates
    changed a world when these differ)."""
    return {o: Fraction(sum(e["outcome"] == o for e in eps), len(eps)) for o in OUTCOMES}


def compare_runs(base: Sequence[dict[str, Any]], new: Sequence[dict[str, Any]],
                 methods: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Paired comparison of two runs, world by world, per (scenario, method) and over all pairs.

    A world is ``(scenario, method, seed, episode)``. Without noise replicates each run holds one
    episode of it and a pair is two episodes: ``gained`` / ``lost`` count the episodes a change turned
    from failure into success and back, tested by the exact McNemar test. With noise replicates
    (``zest bench nav --noise-replicate``, any number per world in either run) a pair is a world:
    ``gained`` / ``lost`` count the worlds whose success rate over their replicates rose or fell, tested by
    the exact paired sign-flip test on the rate differences (:func:`sign_flip_exact_p`), which reduces to
    McNemar's with one episode each.

    Parameters
    ----------
    base, new : sequence of dict
        Episode records (:func:`load_episodes`).
    methods : mapping of str to str, optional
        Pair the new run's method ``k`` with the base run's method ``methods[k]`` (e.g.
        ``{"zest_gt_masks": "zest"}``: the same worlds under two methods); the rows keep the base
        run's name, with the new run's as ``new_method``. Default: each method with itself.

    Returns
    -------
    dict
        ``{"rows": [...], "method_totals": [...], "total": {...}, "changed": [...], "only_base": int,
        "only_new": int, "replicated": bool}``. ``rows``: one per (scenario, method); ``method_totals``:
        one per method over its scenarios (``scenario`` = ``"all"``); ``total``: every pair (both
        ``"all"``). Each holds ``scenario``, ``method`` (the base run's), ``new_method`` (the new
        run's), ``pairs`` (worlds in both runs), ``base_episodes`` / ``new_episodes``,
        ``base_successes`` / ``new_successes`` (episodes) with their Wilson 95 % intervals,
        ``gained`` / ``lost`` (worlds whose success rate rose / fell), ``rate_change`` (the mean
        per-world change of the success rate), ``p`` with ``test`` (``"mcnemar"`` when every pair is
        one episode each, also given as ``mcnemar_p``; else ``"sign-flip"``), and ``base_<outcome>``
        / ``new_<outcome>`` episode counts of every outcome. ``changed`` lists every world whose
        outcomes differ, i.e. the share of some outcome among its episodes (``scenario``, ``method``,
        ``new_method``, ``seed``, ``episode``, ``base`` and ``new`` as text, ``base_outcomes`` /
        ``new_outcomes`` by replicate, ``rate_change``: the change of its success rate, 0 when only the
        kind of failure changed). ``only_base`` / ``only_new`` count the episodes of worlds the
        other run lacks; ``replicated`` says whether any paired world has more than one episode in a
        run.

    Raises
    ------
    InputError
        No world of ``base`` is in ``new``, the same world and replicate twice in one run, or
        ``methods`` pairs a method with one the new run also holds.
    """
    if methods:
        new = _renamed(new, methods)
    wb, wn = _worlds(base, "base"), _worlds(new, "new")
    pairs = [(wb[k], wn[k]) for k in wb if k in wn]
    if not pairs:
        raise InputError("no episode of the base run is in the new run (compare runs of the same seeds, "
                         "scenarios and methods)")
    only_base = sum(len(v) for k, v in wb.items() if k not in wn)
    only_new = sum(len(v) for k, v in wn.items() if k not in wb)
    replicated = any(len(b) > 1 or len(n) > 1 for b, n in pairs)
    Pair = tuple[list[dict[str, Any]], list[dict[str, Any]]]
    groups: dict[tuple[str, str], list[Pair]] = {}
    for b, n in pairs:
        groups.setdefault((b[0]["scenario"], b[0]["method"]), []).append((b, n))

    def summary(scenario: str, method: str, ps: list[Pair]) -> dict[str, Any]:
        be = [e for b, _ in ps for e in b]
        ne = [e for _, n in ps for e in n]
        bs = sum(e["outcome"] == "success" for e in be)
        ns = sum(e["outcome"] == "success" for e in ne)
        diffs = [_rate(n) - _rate(b) for b, n in ps]
        gained, lost = sum(d > 0 for d in diffs), sum(d < 0 for d in diffs)
        single = all(len(b) == 1 and len(n) == 1 for b, n in ps)
        p = mcnemar_exact_p(gained, lost) if single else sign_flip_exact_p(diffs)
        row: dict[str, Any] = {"scenario": scenario, "method": method,
                               "new_method": "/".join(sorted({e.get("new_method", e["method"]) for e in ne})),
                               "pairs": len(ps), "base_episodes": len(be), "new_episodes": len(ne),
                               "base_successes": bs, "new_successes": ns,
                               "base_success_ci95": [round(x, 4) for x in wilson_interval(bs, len(be))],
                               "new_success_ci95": [round(x, 4) for x in wilson_interval(ns, len(ne))],
                               "gained": gained, "lost": lost,
                               "rate_change": round(float(sum(diffs) / len(diffs)), 4),
                               "test": "mcnemar" if single else "sign-flip", "p": round(p, 4)}
        if single:
            row["mcnemar_p"] = row["p"]
        for o in OUTCOMES[1:]:
            row[f"base_{o}"] = sum(e["outcome"] == o for e in be)
            row[f"new_{o}"] = sum(e["outcome"] == o for e in ne)
        return row

    rows = [summary(s, m, ps) for (s, m), ps in groups.items()]
    by_method: dict[str, list[Pair]] = {}
    for b, n in pairs:
        by_method.setdefault(b[0]["method"], []).append((b, n))
    method_totals = [summary("all", m, ps) for m, ps in by_method.items()]

    def text(eps: list[dict[str, Any]]) -> str:
        if len(eps) == 1:
            return eps[0]["outcome"]
        succ = sum(e["outcome"] == "success" for e in eps)
        return f"{succ}/{len(eps)} ({', '.join(e['outcome'] for e in eps)})"

    changed = [{"scenario": b[0]["scenario"], "method": b[0]["method"],
                "new_method": n[0].get("new_method", n[0]["method"]), "seed": b[0]["seed"],
                "episode": b[0]["episode"], "base": text(b), "new": text(n),
                "base_outcomes": [e["outcome"] for e in b], "new_outcomes": [e["outcome"] for e in n],
                "rate_change": round(float(_rate(n) - _rate(b)), 4)}
               for b, n in pairs
               if _shares(b) != _shares(n)]
    return {"rows": rows, "method_totals": method_totals, "total": summary("all", "all", pairs),
            "changed": changed, "only_base": only_base, "only_new": only_new, "replicated": replicated}


def interval_text(ci: Sequence[float]) -> str:
    """A ``(low, high)`` proportion interval as whole percentages, e.g. ``"38-62 %"``."""
    return f"{100 * ci[0]:.0f}-{100 * ci[1]:.0f} %"


def _method_label(row: dict[str, Any]) -> str:
    """A row's method as printed: ``base`` alone, or ``base → new`` when ``--pair-methods`` paired two."""
    new = row.get("new_method", row["method"])
    return row["method"] if new == row["method"] else f"{row['method']} → {new}"


def _worlds_text(n: int) -> str:
    return f"{n} world" if n == 1 else f"{n} worlds"


def comparison_markdown(cmp: dict[str, Any], max_changed: int = 50) -> str:
    """Markdown of :func:`compare_runs`: the per-row table, the total, and the changed episodes."""
    rep = bool(cmp.get("replicated"))
    head = (f"| scenario | method | {'worlds' if rep else 'pairs'} | base | new | gained | lost | "
            f"{'p' if rep else 'McNemar p'} | collisions | hazards | timeouts |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|---|"]
    totals = [*cmp["method_totals"], *([cmp["total"]] if len(cmp["method_totals"]) > 1 else [])]

    def succ(r: dict[str, Any], run: str) -> str:
        n = f"/{r[f'{run}_episodes']}" if rep else ""
        return f"{r[f'{run}_successes']}{n} ({interval_text(r[f'{run}_success_ci95'])})"

    for r in [*cmp["rows"], *totals]:
        m = _method_label(r)
        name = (f"**{r['scenario']}**", "**every method**" if r["method"] == "all" else f"**{m}**") \
            if r["scenario"] == "all" else (r["scenario"], m)
        lines.append(
            f"| {name[0]} | {name[1]} | {r['pairs']} | "
            f"{succ(r, 'base')} | {succ(r, 'new')} | {r['gained']} | {r['lost']} | "
            f"{r['p']:.3f}{'' if r['test'] == 'mcnemar' or not rep else ' (sign-flip)'} | "
            f"{r['base_collision']} → {r['new_collision']} | "
            f"{r['base_hazard']} → {r['new_hazard']} | {r['base_timeout']} → {r['new_timeout']} |")
    lines.append("")
    if rep:
        lines.append("Worlds = (scenario, method, seed, episode) in both runs; successes/episodes over every noise "
                     "replicate, with their Wilson 95 % intervals; gained / lost = worlds whose success rate over "
                     "their replicates rose / fell; p = exact two-sided paired sign-flip test on the per-world rate "
                     "changes (McNemar's where each world has one episode in each run).")
    else:
        lines.append("Successes with their Wilson 95 % intervals; gained = failure → success, lost = success → "
                     "failure; McNemar p = exact two-sided test on the gained and lost pairs.")
    if cmp["only_base"] or cmp["only_new"]:
        lines.append(f"Unpaired episodes left out: {cmp['only_base']} only in the base run, "
                     f"{cmp['only_new']} only in the new run.")
    ch = cmp["changed"]
    kind_only = 0
    if rep:
        # with replicates, the worlds whose success rate moved, largest change first; a world whose failures
        # only changed kind (a timeout for a hazard entry) is counted, not listed
        moved = [c for c in ch if c.get("rate_change", 1.0) != 0]
        kind_only = len(ch) - len(moved)
        ch = sorted(moved, key=lambda c: -abs(c.get("rate_change", 0.0)))
    if ch or kind_only:
        lines.append("")
        lines.append(f"Changed success rates ({_worlds_text(len(ch))}):" if rep else f"Changed outcomes ({len(ch)}):")
        for c in ch[:max_changed]:
            m = _method_label(c)
            lines.append(f"- {c['scenario']}/{m} seed {c['seed']} #{c['episode']}: {c['base']} → {c['new']}")
        if len(ch) > max_changed:
            lines.append(f"- ... and {len(ch) - max_changed} more (see --json)")
        if kind_only:
            lines.append(f"- and {_worlds_text(kind_only)} whose failures only changed kind, at the same success rate "
                         "(see --json)")
    return "\n".join(lines) + "\n"


def replicate_summary(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """How much of the outcome is the world and how much chance: runs of the same worlds with other noise.

    The episodes of one world (``scenario``, ``method``, ``seed``, ``episode``) in different noise
    replicates (``zest bench nav --noise-replicate R``) differ only by sensor, oracle and planner noise. A
    world that fails in every replicate is a systematic failure; one that both succeeds and fails is
    decided by chance. For a world with ``s`` successes in ``k >= 2`` replicates,
    ``2 s (k - s) / (k (k - 1))`` is an unbiased estimate of the probability that two independent runs
    disagree on its success; its mean over the worlds is the share of discordant pairs that
    ``zest bench compare`` shows between two runs that differ by chance alone (the yardstick of any
    other comparison of those scenarios).

    Parameters
    ----------
    episodes : sequence of dict
        Episode records (:func:`load_episodes`), e.g. the same seeds run with ``--noise-replicate`` 0, 1, 2.

    Returns
    -------
    dict
        ``{"rows": [...], "total": {...}, "worlds": [...]}``. Each row (one per (scenario, method); the
        total over every world, both ``"all"``) holds ``worlds``, ``episodes``, ``successes``, its
        Wilson 95 % interval ``success_ci95``, ``min_replicates`` / ``max_replicates`` per world,
        ``always`` / ``never`` / ``mixed`` (worlds that succeeded in every, no, or some of their
        replicates; worlds with one replicate count in ``always`` or ``never``),
        ``replicated_worlds`` (those with >= 2) and ``chance_discordance`` (the mean disagreement
        estimate over them; None without any). ``worlds`` lists every world that is not ``always``:
        ``scenario``, ``method``, ``seed``, ``episode`` and its outcomes by replicate.

    Raises
    ------
    InputError
        No episode, or the same world and replicate twice.
    """
    if not episodes:
        raise InputError("no episodes to summarise")
    worlds: dict[tuple[Any, ...], dict[int, str]] = {}
    for d in episodes:
        key = tuple(d[k] for k in _KEY)
        rep = _replicate(d)
        got = worlds.setdefault(key, {})
        if rep in got:
            raise InputError(f"{_label(key)}: noise replicate {rep} appears more than once")
        got[rep] = d["outcome"]

    def summary(scenario: str, method: str, keys: list[tuple[Any, ...]]) -> dict[str, Any]:
        ks = [len(worlds[k]) for k in keys]
        succ = [sum(o == "success" for o in worlds[k].values()) for k in keys]
        n_ep = sum(ks)
        dis = [2.0 * s * (k - s) / (k * (k - 1)) for s, k in zip(succ, ks) if k >= 2]
        return {"scenario": scenario, "method": method, "worlds": len(keys), "episodes": n_ep,
                "successes": sum(succ),
                "success_ci95": [round(x, 4) for x in wilson_interval(sum(succ), n_ep)],
                "min_replicates": min(ks), "max_replicates": max(ks),
                "always": sum(s == k for s, k in zip(succ, ks)), "never": sum(s == 0 for s in succ),
                "mixed": sum(0 < s < k for s, k in zip(succ, ks)), "replicated_worlds": len(dis),
                "chance_discordance": round(sum(dis) / len(dis), 4) if dis else None}

    groups: dict[tuple[str, str], list[tuple[Any, ...]]] = {}
    for key in worlds:
        groups.setdefault((key[0], key[1]), []).append(key)
    rows = [summary(s, m, ks) for (s, m), ks in groups.items()]
    listed = [{"scenario": k[0], "method": k[1], "seed": k[2], "episode": k[3],
               "outcomes": {str(r): worlds[k][r] for r in sorted(worlds[k])}}
              for k in worlds if any(o != "success" for o in worlds[k].values())]
    return {"rows": rows, "total": summary("all", "all", list(worlds)), "worlds": listed}


def _summary_rows(summary: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """A summary's rows as ``(scenario, method, row)`` to print, with the total (bold ``all``) when it has several."""
    rows = [*summary["rows"], *([summary["total"]] if len(summary["rows"]) > 1 else [])]
    return [("**all**", "**all**", r) if r["scenario"] == "all" else (r["scenario"], r["method"], r) for r in rows]


def replicates_markdown(summary: dict[str, Any], max_worlds: int = 50) -> str:
    """Markdown of :func:`replicate_summary`: the per-row table and the worlds that failed at least once."""
    lines = [("| scenario | method | worlds | replicates per world | successes | always | never | mixed | "
              "chance discordance |"), "|---|---|---|---|---|---|---|---|---|"]
    for scenario, method, r in _summary_rows(summary):
        reps = (str(r["min_replicates"]) if r["min_replicates"] == r["max_replicates"]
                else f"{r['min_replicates']}-{r['max_replicates']}")
        dis = "n/a" if r["chance_discordance"] is None else f"{100 * r['chance_discordance']:.1f} %"
        lines.append(f"| {scenario} | {method} | {r['worlds']} | {reps} | {r['successes']}/{r['episodes']} "
                     f"({interval_text(r['success_ci95'])}) | {r['always']} | {r['never']} | {r['mixed']} | {dis} |")
    lines.append("")
    lines.append("always / never / mixed = worlds that succeeded in every, none or some of their noise replicates; "
                 "chance discordance = the share of episodes on which two runs that differ only by noise disagree "
                 "about success (mean over the worlds with >= 2 replicates).")
    ws = summary["worlds"]
    if ws:
        lines.append("")
        lines.append(f"Worlds that failed at least once ({len(ws)}):")
        for w in ws[:max_worlds]:
            outs = ", ".join(f"{r}: {o}" for r, o in w["outcomes"].items())
            lines.append(f"- {w['scenario']}/{w['method']} seed {w['seed']} #{w['episode']}: {outs}")
        if len(ws) > max_worlds:
            lines.append(f"- ... and {len(ws) - max_worlds} more (see --json)")
    return "\n".join(lines) + "\n"


def run_timeout_s(paths: Iterable[str | Path]) -> float:
    """The episode time limit the ``zest bench nav --json`` documents ran with: the smallest
    ``config.zest.sim.episode_timeout_s`` among them, seconds.

    Raises
    ------
    InputError
        No path, a file that cannot be read or is not JSON, or a document without that key (not
        written by ``zest bench nav``).
    """
    out: list[float] = []
    for path in paths:
        p = Path(path)
        doc = _read_json(p)
        try:
            t = doc["config"]["zest"]["sim"]["episode_timeout_s"]
        except (KeyError, TypeError):
            raise InputError(f"{p}: no config.zest.sim.episode_timeout_s (expected the output of "
                             "`zest bench nav --json`)") from None
        if not _finite_number(t) or t <= 0:
            raise InputError(f"{p}: config.zest.sim.episode_timeout_s must be a positive number, got {t!r}")
        out.append(float(t))
    if not out:
        raise InputError("no documents given")
    return min(out)


def success_by_budget(episodes: Sequence[dict[str, Any]], budgets_s: Sequence[float],
                      timeout_s: float) -> dict[str, Any]:
    """Successes each time budget would have given, from runs with a longer episode time limit.

    The time limit (``sim.episode_timeout_s``) only ends the loop: nothing the navigator does depends
    on it. So a run with limit ``timeout_s`` tells exactly what any budget ``B <= timeout_s`` gives:
    an episode succeeds within ``B`` when it succeeded at ``time_s <= B``; every other episode
    (collision, hazard entry, a no-progress stall, a success after ``B``) is a failure at ``B``.

    Parameters
    ----------
    episodes : sequence of dict
        Episode records (:func:`load_episodes`) with ``time_s``.
    budgets_s : sequence of float
        Budgets, seconds, each in ``(0, timeout_s]``; sorted and deduplicated.
    timeout_s : float
        The runs' episode time limit (:func:`run_timeout_s`).

    Returns
    -------
    dict
        ``{"budgets_s": [...], "timeout_s": float, "rows": [...], "total": {...}}``; each row (per
        (scenario, method); ``total`` over every episode, both ``"all"``) holds ``episodes``,
        ``successes`` (one count per budget) and ``success_times_s`` (sorted).

    Raises
    ------
    InputError
        No episode, an episode without a finite ``time_s``, or a budget outside ``(0, timeout_s]``
        (a longer budget needs a run with a longer limit).
    """
    if not episodes:
        raise InputError("no episodes to summarise")
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
        raise InputError(f"timeout_s: expected a positive number, got {timeout_s!r}")
    bs = sorted({float(b) for b in budgets_s})
    if not bs:
        raise InputError("budgets_s: give at least one budget")
    for b in bs:
        if not (math.isfinite(b) and 0 < b <= timeout_s + 1e-9):
            raise InputError(f"budget {b:g} s: outside (0, {timeout_s:g}] s, the runs' episode time limit "
                             f"(a longer budget needs runs with sim.episode_timeout_s >= {b:g})")
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for d in episodes:
        t = d.get("time_s")
        if not _finite_number(t):
            raise InputError(f"{_label(tuple(d[k] for k in _KEY))}: time_s must be a finite number, got {t!r}")
        groups.setdefault((d["scenario"], d["method"]), []).append(d)

    def row(scenario: str, method: str, eps: list[dict[str, Any]]) -> dict[str, Any]:
        times = sorted(float(d["time_s"]) for d in eps if d["outcome"] == "success")
        return {"scenario": scenario, "method": method, "episodes": len(eps),
                "successes": [sum(t <= b + 1e-9 for t in times) for b in bs], "success_times_s": times}

    return {"budgets_s": bs, "timeout_s": float(timeout_s),
            "rows": [row(s, m, eps) for (s, m), eps in groups.items()],
            "total": row("all", "all", list(episodes))}


def budget_markdown(summary: dict[str, Any]) -> str:
    """Markdown of :func:`success_by_budget`: successes/episodes (and %) per budget."""
    bs = summary["budgets_s"]
    lines = ["| scenario | method | " + " | ".join(f"{b:g} s" for b in bs) + " |",
             "|---|---|" + "---|" * len(bs)]
    for scenario, method, r in _summary_rows(summary):
        n = r["episodes"]
        cells = " | ".join(f"{s}/{n} ({100 * s / n:.0f} %)" for s in r["successes"])
        lines.append(f"| {scenario} | {method} | {cells} |")
    lines.append("")
    lines.append(f"Successes within each time budget, read from runs with a {summary['timeout_s']:g} s episode "
                 "limit: an episode counts when it reached the goal by then (the limit only ends the loop).")
    return "\n".join(lines) + "\n"


def failure_cause(episode: dict[str, Any], near_m: float = 3.0) -> str | None:
    """Why an episode failed, from its record: None for a success.

    ``"collision"``; ``"hazard: <terrain>"`` (the record's ``hazard_terrain``, or in a record written before
    session 39 the terrain named in its message, e.g. ``"stuck in water at (...)"``; ``"hazard: unknown"``
    without one); for a timeout, ``"stall"`` when the episode ended on no progress (``stalled``, or a message
    ``"no progress for ..."``), else the episode's time limit, split by
    whether the robot ever came within ``near_m`` of the goal (``min_goal_distance_m``): ``"time limit,
    near the goal"`` (it was on its way and ran out of time) or ``"time limit, far from the goal"`` (it
    never got there: a search, a detour). A timeout record without ``min_goal_distance_m`` counts as far.

    Raises
    ------
    InputError
        An unknown outcome, or ``near_m`` not a positive number.
    """
    if not _finite_number(near_m) or near_m <= 0:
        raise InputError(f"near_m: expected a positive number of metres, got {near_m!r}")
    outcome = episode.get("outcome")
    if outcome not in OUTCOMES:
        raise InputError(f"outcome: expected one of {', '.join(OUTCOMES)}, got {outcome!r}")
    message = str(episode.get("message") or "")
    if outcome == "success":
        return None
    if outcome == "collision":
        return "collision"
    if outcome == "hazard":
        terrain = episode.get("hazard_terrain")
        if not (isinstance(terrain, str) and terrain):
            m = _HAZARD_RE.match(message)  # a record written before session 39
            terrain = m.group("terrain") if m else "unknown"
        return f"hazard: {terrain}"
    if episode.get("stalled") is True or message.startswith("no progress"):
        return "stall"
    d = episode.get("min_goal_distance_m")
    near = _finite_number(d) and d <= near_m
    return FAILURE_CAUSES[2] if near else FAILURE_CAUSES[3]


def failure_summary(episodes: Sequence[dict[str, Any]], near_m: float = 3.0) -> dict[str, Any]:
    """Failures by cause (:func:`failure_cause`) per (scenario, method) and over all episodes.

    Parameters
    ----------
    episodes : sequence of dict
        Episode records (:func:`load_episodes`).
    near_m : float
        The distance to the goal that splits the time-limit failures, metres.

    Returns
    -------
    dict
        ``{"near_m": float, "causes": [...], "rows": [...], "total": {...}}``. ``causes``: every cause
        present, in :data:`FAILURE_CAUSES` order with the hazard terrains after ``"collision"``; each row
        (``total``: scenario and method ``"all"``) holds ``episodes``, ``successes`` and ``failures``
        (cause → count, every cause of ``causes``, zeros included).

    Raises
    ------
    InputError
        No episode, an unknown outcome or a bad ``near_m``.
    """
    if not episodes:
        raise InputError("no episodes to summarise")
    causes = [failure_cause(d, near_m) for d in episodes]
    hazards = sorted({c for c in causes if c is not None and c.startswith("hazard: ")})
    present = {c for c in causes if c is not None}
    order = [c for c in (FAILURE_CAUSES[0], *hazards, *FAILURE_CAUSES[1:]) if c in present]
    groups: dict[tuple[str, str], list[str | None]] = {}
    for d, c in zip(episodes, causes):
        groups.setdefault((d["scenario"], d["method"]), []).append(c)

    def row(scenario: str, method: str, cs: list[str | None]) -> dict[str, Any]:
        return {"scenario": scenario, "method": method, "episodes": len(cs),
                "successes": sum(c is None for c in cs), "failures": {k: cs.count(k) for k in order}}

    return {"near_m": float(near_m), "causes": order,
            "rows": [row(s, m, cs) for (s, m), cs in groups.items()], "total": row("all", "all", causes)}


def failures_markdown(summary: dict[str, Any]) -> str:
    """Markdown of :func:`failure_summary`: successes and each failure cause per (scenario, method)."""
    causes = summary["causes"]
    lines = ["| scenario | method | episodes | success | " + " | ".join(causes) + " |",
             "|---|---|---|---|" + "---|" * len(causes)]
    for scenario, method, r in _summary_rows(summary):
        cells = "".join(f" {r['failures'][c]} |" for c in causes)
        lines.append(f"| {scenario} | {method} | {r['episodes']} | {r['successes']} |{cells}")
    lines.append("")
    lines.append("stall = the navigator's no-progress limit; time limit = the episode limit, split by whether the "
                 f"robot ever came within {summary['near_m']:g} m of the goal.")
    return "\n".join(lines) + "\n"


def _seconds_by_key(d: dict[str, Any], field: str, where: str) -> dict[str, float]:
    """An episode record's ``status_s`` or ``tier_s``: name → finite seconds >= 0 (InputError otherwise)."""
    v = d.get(field)
    if not isinstance(v, dict) or not v:
        raise InputError(f"{where}: '{field}' must be a non-empty mapping of names to seconds")
    out: dict[str, float] = {}
    for k, s in v.items():
        if not _finite_number(s) or s < 0:
            raise InputError(f"{where}: {field}[{k!r}] must be a finite number of seconds >= 0, got {s!r}")
        out[str(k)] = float(s)
    return out


def time_summary(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Where the simulated time went, per (scenario, method) and outcome: shares of each navigator status and tier.

    Reads each record's ``status_s`` and ``tier_s`` (written by ``zest bench nav`` since session 39); records
    without them (older runs) are skipped and counted.

    Parameters
    ----------
    episodes : sequence of dict
        Episode records (:func:`load_episodes`).

    Returns
    -------
    dict
        ``{"statuses": [...], "tiers": [...], "skipped": int, "rows": [...], "total": {...}}``. ``statuses`` and
        ``tiers``: every name present, the largest share first; each row (``scenario``, ``method``, ``outcome``:
        ``"success"`` or ``"failure"``; ``total`` has ``"all"`` in all three) holds ``episodes``, ``time_s`` (the
        sum of the status times), ``mean_time_s`` (of the records' ``time_s``), ``mean_speed_mps`` (distance driven
        over the records' time), and ``status_share`` and ``tier_share`` (name → share of ``time_s``, every name
        of ``statuses`` / ``tiers``, zeros included).

    Raises
    ------
    InputError
        No episode, no episode with the times, or malformed times.
    """
    if not episodes:
        raise InputError("no episodes to summarise")
    timed: list[tuple[dict[str, Any], dict[str, float], dict[str, float]]] = []
    for i, d in enumerate(episodes):
        if "status_s" not in d and "tier_s" not in d:
            continue
        where = f"episodes[{i}] ({_label(tuple(d.get(k) for k in _KEY))})"
        timed.append((d, _seconds_by_key(d, "status_s", where), _seconds_by_key(d, "tier_s", where)))
    if not timed:
        raise InputError("no episode carries status_s / tier_s (records written by `zest bench nav` before "
                         "session 39 lack them: re-run the episodes)")

    def names(k: int) -> list[str]:
        tot: dict[str, float] = {}
        for item in timed:
            for n, s in item[k].items():
                tot[n] = tot.get(n, 0.0) + s
        return sorted(tot, key=lambda n: (-tot[n], n))

    statuses, tiers = names(1), names(2)

    def row(scenario: str, method: str, outcome: str, items: list[Any]) -> dict[str, Any]:
        t = sum(sum(st.values()) for _, st, _ in items)
        t_episodes = sum(float(d.get("time_s") or 0.0) for d, _, _ in items)
        dist = sum(float(d.get("path_length_m") or 0.0) for d, _, _ in items)

        def share(k: int, keys: list[str]) -> dict[str, float]:
            return {n: (sum(item[k].get(n, 0.0) for item in items) / t if t > 0 else 0.0) for n in keys}

        return {"scenario": scenario, "method": method, "outcome": outcome, "episodes": len(items), "time_s": t,
                "mean_time_s": t_episodes / len(items), "mean_speed_mps": dist / t_episodes if t_episodes > 0 else 0.0,
                "status_share": share(1, statuses), "tier_share": share(2, tiers)}

    groups: dict[tuple[str, str, str], list[Any]] = {}
    for item in timed:
        d = item[0]
        groups.setdefault((d["scenario"], d["method"], "success" if d["outcome"] == "success" else "failure"),
                          []).append(item)
    # in the order the records come, successes before failures
    order = {k: i for i, k in enumerate(dict.fromkeys(k[:2] for k in groups))}
    rows = [row(*key, items) for key, items in sorted(groups.items(),
                                                      key=lambda kv: (order[kv[0][:2]], kv[0][2] != "success"))]
    return {"statuses": statuses, "tiers": tiers, "skipped": len(episodes) - len(timed), "rows": rows,
            "total": row("all", "all", "all", timed)}


def time_markdown(summary: dict[str, Any]) -> str:
    """Markdown of :func:`time_summary`: per row, mean time and speed, then the share of each status and tier."""
    statuses, tiers = summary["statuses"], summary["tiers"]
    lines = ["| scenario | method | outcome | episodes | mean time s | speed m/s | "
             + " | ".join([*statuses, *(f"tier {t}" for t in tiers)]) + " |",
             "|---|---|---|---|---|---|" + "---|" * (len(statuses) + len(tiers))]
    for scenario, method, r in _summary_rows(summary):
        label = (scenario, method, "**all**" if r["scenario"] == "all" else r["outcome"])
        shares = "".join(f" {100 * r['status_share'][s]:.1f} % |" for s in statuses)
        shares += "".join(f" {100 * r['tier_share'][t]:.1f} % |" for t in tiers)
        lines.append(f"| {' | '.join(label)} | {r['episodes']} | {r['mean_time_s']:.1f} | "
                     f"{r['mean_speed_mps']:.2f} |{shares}")
    lines.append("")
    lines.append("Shares of the simulated time under each navigator status (tracking = driving a path; no_path, "
                 "vetoed, looking, ... = turning or standing) and each planning tier; speed = distance driven over "
                 "time.")
    if summary["skipped"]:
        lines.append(f"{summary['skipped']} episode(s) without status times (written before session 39) skipped.")
    return "\n".join(lines) + "\n"
