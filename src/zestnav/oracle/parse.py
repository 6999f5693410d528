"""Turning a model's text into per-region traversability values.

The prompt asks for a Python list of exactly N numbers in [0, 1] (position i = region i+1),
but real models wrap it in prose or code fences, answer ``Region 1: 0.8`` line by line, quote
numbers, write percentages, leave regions out or refuse. :func:`parse_traversability` accepts
all of these **without ever evaluating the text**: it finds candidate literals with bounded
regular expressions and converts each element with its own small tokenizer (no ``eval``, no
``ast``), so no input can execute anything; the only exception it raises on any text is
:class:`~zestnav.oracle.OracleParseError`.

Policy
------
Interpretations found in the text (in order of preference when several exist): a bracketed
list of exactly N elements (the last one; one inside a code fence wins over one in prose;
``[0.8 0.2]`` and ``[0.8; 0.2]`` count as lists when every piece is a number), a
``{region: value}`` dict, JSON records ``[{"region": 1, "traversability": 0.8}, ...]``,
``Region k: value`` lines or ``Region 1: 0.8, Region 2: 0.5`` runs
covering exactly regions 1..N, then the
interpretation giving the most numbers (a list of the wrong length, partial keyed answers, a
bare comma-separated run of numbers).

* ``strict=True``: raise :class:`OracleParseError` unless the answer is exactly N numbers in
  [0, 1] (wrong length, missing or duplicate regions, ``None``/``N/A`` entries, non-numbers,
  out-of-range values, a refusal or no list at all).
* ``strict=False`` (lenient): NaN for every region the answer does not give a number for,
  values outside [0, 1] clipped, extra elements ignored; a refusal or an answer with no list
  gives all NaN. Every repair is reported with one :class:`OracleParseWarning`.

Percentages (``80%``) are divided by 100. Numbers above 1 without a ``%`` are *not* rescaled
(they are out of range, so clipped in lenient mode): a model answering on a 0-10 scale is
broken and should be told so by the strict policy, not silently re-interpreted.
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.oracle.errors import OracleParseError

__all__ = [
    "parse_traversability",
    "parse_traversability_detailed",
    "ParseResult",
    "OracleParseWarning",
    "MAX_TEXT_CHARS",
    "MAX_REGIONS",
]

MAX_TEXT_CHARS = 200_000
"""Longer answers are cut to this many characters (lenient) or rejected (strict)."""
MAX_REGIONS = 100_000
"""Upper bound of ``n_regions`` accepted by the parser."""

_MAX_LITERAL_CHARS = 50_000

# Every pattern is linear-time on any input: possessive quantifiers in numbers, no adjacent
# optional whitespace runs (line and bare-number forms are split by hand instead).
_NUM = r"[+-]?+(?:\d++(?:\.\d*+)?+|\.\d++)(?:[eE][+-]?+\d++)?+"
_RE_NUMBER_TOKEN = re.compile(rf"({_NUM})[ \t]*+(%?)")
_RE_FENCE = re.compile(r"```[^\n`]{0,40}\n?(.*?)```", re.S)
_RE_LIST = re.compile(r"\[([^\[\]]{0,%d})\]" % _MAX_LITERAL_CHARS)
_RE_DICT = re.compile(r"\{([^{}]{0,%d})\}" % _MAX_LITERAL_CHARS)
_RE_COMMENT = re.compile(r"#[^\n]*+")
_RE_KEY = re.compile(r"(?:region|segment|area|mask|zone|id|r)?+[\s_#-]*+(\d{1,7})", re.I)
_RE_LINE_HEAD = re.compile(r"(?:region|segment|area|mask|zone|id)?+[ \t]*+#?+[ \t]*+(\d{1,7})(?!\d)", re.I)
_RE_INLINE = re.compile(
    rf"\b(?:region|segment|area|mask|zone)[ \t]*+#?+[ \t]*+(\d{{1,7}})(?!\d)[ \t*_]*+"
    rf"(?:\([^()\n]{{0,80}}\)[ \t*_]*+)?(?:[:=\u2013\u2014-]|is\b)[ \t*_]*+({_NUM})[ \t]*+(%?)(?![\d.])",
    re.I,
)
_RE_FIRST_VALUE = re.compile(rf"({_NUM})[ \t]*+(%?)(?![\d.])")
_RE_BARE_SPLIT = re.compile(r"[,;\s]++")
_RE_REFUSAL = re.compile(
    r"\b(?:i['\u2019]?m sorry|i am sorry|i can(?:no|['\u2019])t|cannot (?:help|assist|provide|"
    r"determine|analy[sz]e|see|view)|unable to|as an ai\b|i won['\u2019]t)",
    re.I,
)
_LINE_SEPARATORS = ":=)]\u2013\u2014-"
_MISSING_WORDS = frozenset({"none", "null", "nan", "n/a", "na", "unknown", "?", "-", "", "nil", "undefined"})
_QUOTES = "'\"`\u2018\u2019\u201c\u201d"
_INFINITY_WORDS = frozenset({"inf", "infinity", "\u221e"})
_RECORD_ID_KEYS = frozenset({"region", "id", "region_id", "regionid", "region_number", "segment", "segment_id",
                             "number", "label", "mask", "zone", "area"})
_RECORD_VALUE_KEYS = frozenset({"traversability", "value", "score", "traversability_score",
                                "traversability_value", "rating", "trav"})


class OracleParseWarning(UserWarning):
    """Emitted by the lenient parser when it had to repair an answer."""


class _RegionCountError(InputError, OracleParseError):
    """A bad ``n_regions``: an :class:`InputError` that is also an :class:`OracleParseError`.

    The parser's guarantee "it raises nothing but :class:`OracleParseError`" then holds for
    every argument, while callers catching :class:`InputError` still see a caller bug.
    """


@dataclasses.dataclass(frozen=True)
class ParseResult:
    """Outcome of :func:`parse_traversability_detailed`.

    Attributes
    ----------
    values : ndarray, (n_regions,) float
        Values in [0, 1], NaN where the answer gave none.
    issues : tuple of str
        Human-readable problems found (empty for a clean answer).
    source : str
        Which interpretation was used: ``"list"``, ``"dict"``, ``"records"``, ``"lines"``,
        ``"inline"``, ``"bare"`` or ``"none"``.
    refusal : bool
        True when the text reads like a refusal and holds no usable list.
    """

    values: NDArray[np.float64]
    issues: tuple[str, ...]
    source: str
    refusal: bool = False

    @property
    def ok(self) -> bool:
        """True when the answer was exactly N numbers in [0, 1] (no issue)."""
        return not self.issues


@dataclasses.dataclass
class _Interp:
    kind: str
    tokens: list[tuple[int | None, float, str]]  # (key or None for positional, value, status)
    fenced: bool
    pos: int


def _parse_token(tok: str) -> tuple[float, str]:
    """One element -> (value, status) with status in {"ok", "missing", "bad", "nonfinite"}.

    Numbers are ASCII or any Unicode decimal digits (``float`` accepts both, e.g. full-width
    ``\uff10.\uff15``); ``inf``/``infinity`` and numbers overflowing float64 are "nonfinite".
    """
    t = tok.strip().strip(_QUOTES).strip()
    if t.endswith(")"):  # "0.6 (grass)": drop a trailing note
        i = t.rfind("(")
        if i >= 0 and "(" not in t[i + 1 : -1]:
            t = t[:i].strip().strip(_QUOTES).strip()
    if t.lower() in _MISSING_WORDS:
        return math.nan, "missing"
    if t.lower().lstrip("+-") in _INFINITY_WORDS:
        return math.nan, "nonfinite"
    m = _RE_NUMBER_TOKEN.fullmatch(t)
    if m is None:
        return math.nan, "bad"
    try:
        v = float(m.group(1))
    except (ValueError, OverflowError):  # pragma: no cover - the regex only admits floats
        return math.nan, "bad"
    if m.group(2):
        v /= 100.0
    if not math.isfinite(v):
        return math.nan, "nonfinite"
    return v, "ok"


def _split_elements(content: str) -> list[str]:
    content = _RE_COMMENT.sub("", content)
    parts = content.split(",")
    if parts and not parts[-1].strip():  # trailing comma
        parts = parts[:-1]
    return parts


def _list_interps(text: str, fenced: bool, offset: int) -> list[_Interp]:
    out = []
    for m in _RE_LIST.finditer(text):
        parts = _split_elements(m.group(1))
        if not parts:
            continue
        toks = [(None, *_parse_token(p)) for p in parts]
        if len(parts) == 1:  # "[0.8 0.2]" (NumPy style) or "[0.8; 0.2]": only if every piece is a number
            pieces = [q for q in _RE_BARE_SPLIT.split(parts[0]) if q]
            if len(pieces) > 1:
                alt = [(None, *_parse_token(q)) for q in pieces]
                if all(st == "ok" for _, _, st in alt):
                    toks = alt
        if not any(s in ("ok", "nonfinite") for _, _, s in toks):
            continue
        out.append(_Interp("list", toks, fenced, offset + m.start()))
    return out


def _dict_interps(text: str, fenced: bool, offset: int) -> list[_Interp]:
    out = []
    for m in _RE_DICT.finditer(text):
        toks: list[tuple[int | None, float, str]] = []
        for part in _split_elements(m.group(1)):
            if ":" not in part:
                continue
            key_s, _, val_s = part.partition(":")
            km = _RE_KEY.fullmatch(key_s.strip().strip(_QUOTES).strip())
            if km is None:
                continue
            toks.append((int(km.group(1)), *_parse_token(val_s)))
        if toks and any(s == "ok" for _, _, s in toks):
            out.append(_Interp("dict", toks, fenced, offset + m.start()))
    return out


def _record_interp(text: str, fenced: bool, offset: int) -> list[_Interp]:
    """JSON-mode records: ``[{"region": 1, "traversability": 0.8}, {"id": 2, "value": 0.5}]``.

    Every innermost ``{...}`` holding exactly one region-id field (``_RECORD_ID_KEYS``) and
    one value field (``_RECORD_VALUE_KEYS``) is one keyed token.
    """
    toks: list[tuple[int | None, float, str]] = []
    first = None
    for m in _RE_DICT.finditer(text):
        ids: list[int] = []
        vals: list[tuple[float, str]] = []
        for part in _split_elements(m.group(1)):
            key_s, sep, val_s = part.partition(":")
            if not sep:
                continue
            name = key_s.strip().strip(_QUOTES).strip().lower()
            if name in _RECORD_ID_KEYS:
                km = _RE_KEY.fullmatch(val_s.strip().strip(_QUOTES).strip())
                if km is not None:
                    ids.append(int(km.group(1)))
            elif name in _RECORD_VALUE_KEYS:
                vals.append(_parse_token(val_s))
        if len(ids) == 1 and len(vals) == 1:
            toks.append((ids[0], *vals[0]))
            if first is None:
                first = m.start()
    if not toks or not any(st == "ok" for _, _, st in toks):
        return []
    return [_Interp("records", toks, fenced, offset + (first or 0))]


def _line_rest(line: str) -> tuple[int, str] | None:
    """``"- **Region 3** (mud): 0.2"`` -> ``(3, "0.2")``; None if the line is not keyed."""
    head = line.lstrip(" \t-*+>\u2022_")
    m = _RE_LINE_HEAD.match(head)
    if m is None:
        return None
    rest = head[m.end():].lstrip(" \t*_")
    if rest.startswith("("):
        close = rest.find(")")
        if close < 0 or close > 80:
            return None
        rest = rest[close + 1 :].lstrip(" \t*_")
    if rest[:1] and rest[0] in _LINE_SEPARATORS:
        rest = rest[1:]
    elif rest.startswith(". ") or rest.startswith(".\t"):
        rest = rest[2:]
    elif rest[:3].lower() == "is " :
        rest = rest[3:]
    else:
        return None
    return int(m.group(1)), rest.replace("**", "").replace("__", "")


def _line_interp(text: str, fenced: bool, offset: int) -> list[_Interp]:
    toks: list[tuple[int | None, float, str]] = []
    first = None
    pos = 0
    for line in text.split("\n"):
        start, pos = pos, pos + len(line) + 1
        keyed = _line_rest(line)
        if keyed is None:
            continue
        key, rest = keyed
        inner = _line_rest(rest)  # "1. Region 1 (sky): 0.0": the list number, then the key
        if inner is not None and _RE_LINE_HEAD.match(rest.lstrip(" \t-*+>\u2022_")) and rest.lstrip(
            " \t-*+>\u2022_"
        )[:1].isalpha():
            key, rest = inner
        vm = _RE_FIRST_VALUE.search(rest)
        if vm is not None:
            val, status = _parse_token(vm.group(1) + vm.group(2))
        else:
            word = rest.strip().strip(".,;").strip()
            if word.lower() not in _MISSING_WORDS:
                continue
            val, status = math.nan, "missing"
        toks.append((key, val, status))
        if first is None:
            first = start
    if not toks or not any(s == "ok" for _, _, s in toks):
        return []
    return [_Interp("lines", toks, fenced, offset + (first or 0))]


def _inline_interp(text: str, fenced: bool, offset: int) -> list[_Interp]:
    """``Region 1: 0.8, Region 2: 0.5`` on one line (needs the word "region" or similar)."""
    toks: list[tuple[int | None, float, str]] = []
    first = None
    for m in _RE_INLINE.finditer(text):
        toks.append((int(m.group(1)), *_parse_token(m.group(2) + m.group(3))))
        if first is None:
            first = m.start()
    if len(toks) < 2:
        return []
    return [_Interp("inline", toks, fenced, offset + (first or 0))]


def _bare_interp(text: str) -> list[_Interp]:
    body = _RE_FENCE.sub(lambda m: m.group(1), text).strip()
    if len(body) > _MAX_LITERAL_CHARS:
        return []
    parts = [p for p in _RE_BARE_SPLIT.split(body) if p]
    if len(parts) < 2:
        return []
    toks = [(None, *_parse_token(p)) for p in parts]
    if any(s != "ok" for _, _, s in toks):
        return []
    return [_Interp("bare", toks, False, 0)]


def _score(it: _Interp, n: int) -> tuple[int, int, int, int]:
    if it.kind in ("list", "bare"):
        exact = len(it.tokens) == n
        numeric = sum(1 for _, _, s in it.tokens[:n] if s == "ok")
    else:
        keys = [k for k, _, _ in it.tokens]
        exact = sorted(keys) == list(range(1, n + 1))
        numeric = len({k for k, _, s in it.tokens if s == "ok" and k is not None and 1 <= k <= n})
    return (int(exact), numeric, int(it.fenced), it.pos)


def parse_traversability_detailed(text: Any, n_regions: int, strict: bool = False) -> ParseResult:
    """Parse ``text`` like :func:`parse_traversability` but return the issues instead of warning.

    Parameters
    ----------
    text : str
        The model's answer.
    n_regions : int
        N, the number of regions asked for (1 <= N <= :data:`MAX_REGIONS`).
    strict : bool
        Raise on any flaw instead of repairing it.

    Returns
    -------
    ParseResult

    Raises
    ------
    OracleParseError
        ``text`` is not a str; or, with ``strict=True``, the answer is not exactly N numbers in
        [0, 1].
    InputError
        ``n_regions`` is not an int in [1, MAX_REGIONS] (a caller bug, not a model answer);
        the exception is also an :class:`OracleParseError`, so nothing else is ever raised.
    """
    if isinstance(n_regions, bool) or not isinstance(n_regions, int | np.integer):
        raise _RegionCountError(f"n_regions: expected an int, got {type(n_regions).__name__}")
    n = int(n_regions)
    if not 1 <= n <= MAX_REGIONS:
        raise _RegionCountError(f"n_regions: must be in [1, {MAX_REGIONS}], got {n}")
    if not isinstance(text, str):
        raise OracleParseError(f"answer: expected text (str), got {type(text).__name__}")

    issues: list[str] = []

    def fail(msg: str) -> None:
        if strict:
            raise OracleParseError(msg)
        issues.append(msg)

    if len(text) > MAX_TEXT_CHARS:
        fail(f"answer is {len(text)} characters long; only the first {MAX_TEXT_CHARS} are read")
        text = text[:MAX_TEXT_CHARS]

    interps: list[_Interp] = []
    fences = list(_RE_FENCE.finditer(text))
    for fm in fences:
        body, off = fm.group(1), fm.start(1)
        interps += (_list_interps(body, True, off) + _dict_interps(body, True, off)
                    + _record_interp(body, True, off)
                    + _line_interp(body, True, off) + _inline_interp(body, True, off))
    outside = _RE_FENCE.sub(lambda m: " " * len(m.group(0)), text) if fences else text
    interps += (_list_interps(outside, False, 0) + _dict_interps(outside, False, 0)
                + _record_interp(outside, False, 0)
                + _line_interp(outside, False, 0) + _inline_interp(outside, False, 0))
    if not interps:
        interps = _bare_interp(text)

    values = np.full(n, np.nan, dtype=np.float64)
    if not interps:
        refusal = _RE_REFUSAL.search(text) is not None
        msg = (
            "the model refused or could not answer (no list of values in its answer)"
            if refusal
            else f"no list of {n} values found in the answer"
        )
        if strict:
            raise OracleParseError(f"{msg}: {text[:120]!r}")
        return ParseResult(values, (msg,), "none", refusal)

    best = max(interps, key=lambda it: _score(it, n))
    n_bad = n_missing = n_nonfinite = 0
    if best.kind in ("list", "bare"):
        if len(best.tokens) != n:
            fail(f"expected {n} values, the answer's list has {len(best.tokens)}")
        for i, (_, v, s) in enumerate(best.tokens[:n]):
            values[i] = v
            n_bad += s == "bad"
            n_missing += s == "missing"
            n_nonfinite += s == "nonfinite"
    else:
        seen: set[int] = set()
        out_of_range: list[int] = []
        duplicates: list[int] = []
        for k, v, s in best.tokens:
            assert k is not None
            if not 1 <= k <= n:
                out_of_range.append(k)
                continue
            if k in seen:
                duplicates.append(k)
                continue
            seen.add(k)
            values[k - 1] = v
            n_bad += s == "bad"
            n_missing += s == "missing"
            n_nonfinite += s == "nonfinite"
        if out_of_range:
            fail(f"the answer names regions outside 1..{n}: {sorted(set(out_of_range))[:10]}")
        if duplicates:
            fail(f"the answer gives regions more than once (first kept): {sorted(set(duplicates))[:10]}")
        absent = n - len(seen)
        if absent:
            fail(f"the answer gives no value for {absent} of {n} regions")
    if n_bad:
        fail(f"{n_bad} element(s) of the answer are not numbers")
    if n_missing:
        fail(f"{n_missing} element(s) of the answer are None/N/A (region left out)")
    if n_nonfinite:
        fail(f"{n_nonfinite} element(s) of the answer are infinite (or overflow float64)")
    finite = np.isfinite(values)
    outside_mask = finite & ((values < 0.0) | (values > 1.0))
    if outside_mask.any():
        bad = values[outside_mask]
        fail(
            f"{int(outside_mask.sum())} value(s) outside [0, 1] (e.g. {float(bad[0]):g}); clipped"
        )
        values = np.where(finite, np.clip(values, 0.0, 1.0), np.nan)
    values += 0.0  # "-0" -> +0.0
    return ParseResult(values, tuple(issues), best.kind, False)


def parse_traversability(text: str, n_regions: int, strict: bool = False) -> NDArray[np.float64]:
    """Extract N traversability values from a model's answer (never evaluates the text).

    Parameters
    ----------
    text : str
        The model's answer: a Python list, possibly in a code fence or prose; ``{1: 0.8}``
        dicts; ``Region 1: 0.8`` / ``1 - 0.8`` lines; numbers may be quoted or percentages.
    n_regions : int
        N, the number of numbered regions in the image.
    strict : bool, default False
        See the module docstring: strict raises on any flaw; lenient repairs it (NaN for
        missing, clip out-of-range, ignore extras) and warns with :class:`OracleParseWarning`.

    Returns
    -------
    ndarray, (n_regions,) float64
        Value of region i+1 at index i, in [0, 1]; NaN where the answer gave none.

    Raises
    ------
    OracleParseError
        ``text`` is not a str, or (``strict=True``) the answer is not exactly N numbers in [0, 1].
    InputError
        ``n_regions`` is not an int in [1, MAX_REGIONS] (also an :class:`OracleParseError`).

    Examples
    --------
    >>> parse_traversability("Here you go: [0.9, '0.5', 20%]", 3)
    array([0.9, 0.5, 0.2])
    """
    result = parse_traversability_detailed(text, n_regions, strict=strict)
    if result.issues:
        warnings.warn("oracle answer repaired: " + "; ".join(result.issues), OracleParseWarning, stacklevel=2)
    return result.values
