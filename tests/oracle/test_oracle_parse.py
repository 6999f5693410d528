"""parse_traversability: real-looking answers, the strict/lenient policy, and fuzzing."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zestnav.errors import InputError, ZestError
from zestnav.oracle import OracleParseError, OracleParseWarning, parse_traversability, parse_traversability_detailed

N = 4
NAN = math.nan

# (answer text, expected values for N=4, clean?)
REAL_ANSWERS = [
    ("[0.9, 0.6, 0.2, 0.0]", [0.9, 0.6, 0.2, 0.0], True),
    ("```python\n[0.9, 0.6, 0.2, 0.0]\n```", [0.9, 0.6, 0.2, 0.0], True),
    ("```\n[0.9,0.6,0.2,0]\n```", [0.9, 0.6, 0.2, 0.0], True),
    ("Here is the list of traversability values:\n\n[0.9, 0.6, 0.2, 0.0]\n\nRegion 4 is a tree.",
     [0.9, 0.6, 0.2, 0.0], True),
    ("Values are in [0, 1]. My answer: [0.9, 0.6, 0.2, 0.0]", [0.9, 0.6, 0.2, 0.0], True),
    ("traversability = [0.9, 0.6, 0.2, 0.0]  # regions 1-4", [0.9, 0.6, 0.2, 0.0], True),
    ("['0.9', '0.6', \"0.2\", '0']", [0.9, 0.6, 0.2, 0.0], True),
    ("[90%, 60%, 20%, 0%]", [0.9, 0.6, 0.2, 0.0], True),
    ("1: 0.9\n2: 0.6\n3: 0.2\n4: 0.0", [0.9, 0.6, 0.2, 0.0], True),
    ("Region 1 - 0.9\nRegion 2 - 0.6\nRegion 3 - 0.2\nRegion 4 - 0.0", [0.9, 0.6, 0.2, 0.0], True),
    ("- **Region 1** (pavement): 0.9\n- **Region 2** (grass): 0.6\n- **Region 3** (mud): 0.2\n"
     "- **Region 4** (tree): 0.0", [0.9, 0.6, 0.2, 0.0], True),
    ("1. 0.9\n2. 0.6\n3. 0.2\n4. 0.0", [0.9, 0.6, 0.2, 0.0], True),
    ("{1: 0.9, 2: 0.6, 3: 0.2, 4: 0.0}", [0.9, 0.6, 0.2, 0.0], True),
    ('{"region_1": 0.9, "region_2": 0.6, "region_3": 0.2, "region_4": 0.0}', [0.9, 0.6, 0.2, 0.0], True),
    ("0.9, 0.6, 0.2, 0.0", [0.9, 0.6, 0.2, 0.0], True),
    ("[[0.9, 0.6, 0.2, 0.0]]", [0.9, 0.6, 0.2, 0.0], True),
    ("[\n  0.9,  # flat pavement\n  0.6,  # grass, short\n  0.2,  # mud\n  0.0,  # trunk\n]",
     [0.9, 0.6, 0.2, 0.0], True),
    ("[0.9, 0.6 (grass), 0.2, 0.0]", [0.9, 0.6, 0.2, 0.0], True),
    ("[.9, 6e-1, +0.2, 0.]", [0.9, 0.6, 0.2, 0.0], True),
    ("Region 1: 0.9, Region 2: 0.6, Region 3 (mud): 0.2, Region 4: 0", [0.9, 0.6, 0.2, 0.0], True),
    ("Region 1 is 0.9; region 2 is 0.6; region 3 is 0.2; region 4 is 0.0", [0.9, 0.6, 0.2, 0.0], True),
    ("My analysis:\n1. Region 1 (path): 0.9\n2. Region 2 (grass): 0.6\n3. Region 3 (mud): 0.2\n"
     "4. Region 4 (tree): 0.0", [0.9, 0.6, 0.2, 0.0], True),
    ("```python\ntraversability = [\n    0.9,  # Region 1: path, dry\n    0.6,  # Region 2: grass\n"
     "    0.2,  # Region 3: mud\n    0.0,  # Region 4: tree\n]\n```", [0.9, 0.6, 0.2, 0.0], True),
    ('```json\n{"regions": [{"id": 1, "traversability": 0.9}, {"id": 2, "traversability": 0.6},\n'
     ' {"id": 3, "traversability": 0.2}, {"id": 4, "traversability": 0.0}]}\n```', [0.9, 0.6, 0.2, 0.0], True),
    ('[{"region": "1", "terrain": "path", "value": "0.9"}, {"region": 2, "terrain": "grass", "value": 0.6}, '
     '{"region": 3, "value": 0.2}, {"region": 4, "value": 0}]', [0.9, 0.6, 0.2, 0.0], True),
    ("[0.9 0.6 0.2 0.0]", [0.9, 0.6, 0.2, 0.0], True),  # NumPy's print style
    ("[0.9; 0.6; 0.2; 0.0]", [0.9, 0.6, 0.2, 0.0], True),
    # flawed answers
    ('[{"region": 1, "value": 0.9}, {"region": 2, "value": 0.6}, {"region": 4, "value": 0.0}]',
     [0.9, 0.6, NAN, 0.0], False),
    ("[0.9, 0.6, 0.2]", [0.9, 0.6, 0.2, NAN], False),
    ("[0.9, 0.6, 0.2, 0.0, 0.5]", [0.9, 0.6, 0.2, 0.0], False),
    ("[0.9, None, 0.2, null]", [0.9, NAN, 0.2, NAN], False),
    ("[0.9, 'N/A', 0.2, 0.0]", [0.9, NAN, 0.2, 0.0], False),
    ("[1.3, -0.2, 0.2, 0.0]", [1.0, 0.0, 0.2, 0.0], False),
    ("[0.9, high, 0.2, low]", [0.9, NAN, 0.2, NAN], False),
    ("Region 1: 0.9\nRegion 3: 0.2", [0.9, NAN, 0.2, NAN], False),
    ("Region 1: 0.9\nRegion 2: 0.6\nRegion 3: 0.2\nRegion 4: 0.0\nRegion 7: 0.5", [0.9, 0.6, 0.2, 0.0], False),
    ("I'm sorry, but I can't help with identifying terrain in this image.", [NAN] * 4, False),
    ("The image shows a forest path with some grass.", [NAN] * 4, False),
    ("", [NAN] * 4, False),
    ("[0.9, 0.6, 0.2,", [NAN] * 4, False),  # truncated: no closing bracket
    ("[1e999, 0.6, 0.2, 0.0]", [NAN, 0.6, 0.2, 0.0], False),
]


@pytest.mark.parametrize(("text", "expected", "clean"), REAL_ANSWERS)
def test_real_looking_answers_lenient(text, expected, clean):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        values = parse_traversability(text, N)
    assert values.shape == (N,)
    assert values.dtype == np.float64
    np.testing.assert_allclose(values, expected, equal_nan=True)
    repaired = [w for w in caught if issubclass(w.category, OracleParseWarning)]
    assert bool(repaired) == (not clean)


@pytest.mark.parametrize(("text", "expected", "clean"), REAL_ANSWERS)
def test_real_looking_answers_strict(text, expected, clean):
    if clean:
        np.testing.assert_allclose(parse_traversability(text, N, strict=True), expected)
    else:
        with pytest.raises(OracleParseError):
            parse_traversability(text, N, strict=True)


def test_error_hierarchy():
    assert issubclass(OracleParseError, ZestError)
    assert issubclass(OracleParseError, ValueError)


def test_refusal_is_flagged():
    res = parse_traversability_detailed("I'm sorry, I cannot assist with that request.", 3)
    assert res.refusal and res.source == "none"
    with pytest.raises(OracleParseError, match="refused"):
        parse_traversability("I'm sorry, I cannot assist with that request.", 3, strict=True)


def test_exact_length_list_preferred_over_prose_range():
    # the "[0, 1]" range in prose must not be taken for the answer
    text = "On a scale [0, 1], region 1 is grass.\n[0.7, 0.3]"
    np.testing.assert_allclose(parse_traversability(text, 2, strict=True), [0.7, 0.3])
    text2 = "[0.7, 0.3, 0.1]\nAll values are in [0, 1]."
    np.testing.assert_allclose(parse_traversability(text2, 3, strict=True), [0.7, 0.3, 0.1])


def test_fenced_list_preferred():
    text = "Draft: [0.1, 0.1]\n```python\n[0.8, 0.9]\n```"
    np.testing.assert_allclose(parse_traversability(text, 2, strict=True), [0.8, 0.9])


def test_non_str_and_bad_n():
    with pytest.raises(OracleParseError):
        parse_traversability(None, 3)  # type: ignore[arg-type]
    with pytest.raises(OracleParseError):
        parse_traversability(b"[0.1]", 1)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        parse_traversability("[0.1]", 0)
    with pytest.raises(InputError):
        parse_traversability("[0.1]", True)  # type: ignore[arg-type]
    # a bad n_regions is also an OracleParseError: the parser raises nothing else, ever
    for bad_n in (0, -3, 2.0, None, "3", 10**9):
        with pytest.raises(OracleParseError, match="n_regions"):
            parse_traversability("[0.1]", bad_n)  # type: ignore[arg-type]


# (text, n, lenient result, strict result or None when strict must raise)
ADVERSARIAL = [
    ("[[0.1, 0.2], [0.3]]", 3, [0.1, 0.2, NAN], None),  # nested lists: the inner one that fits best
    ("[[[[[[0.4, 0.6]]]]]]", 2, [0.4, 0.6], [0.4, 0.6]),
    ("[nan, inf, -inf]", 3, [NAN] * 3, None),
    ("[NaN, Infinity, 0.5]", 3, [NAN, NAN, 0.5], None),
    ("[float('nan'), 0.5]", 2, [NAN, 0.5], None),
    ("[-0.5, -1, 0.2]", 3, [0.0, 0.0, 0.2], None),
    ("[-0, +0.5]", 2, [0.0, 0.5], [0.0, 0.5]),
    ("[80%, 50 %, 120%]", 3, [0.8, 0.5, 1.0], None),
    ("[0x1, 0b1, 1_0]", 3, [NAN] * 3, None),  # Python literal syntax is not a number here
    ("[True, False]", 2, [NAN, NAN], None),
    ("[\uff10.\uff15, \u0661]", 2, [0.5, 1.0], [0.5, 1.0]),  # Unicode decimal digits, as float() reads them
    ('{"values": [0.8, 0.5]}', 2, [0.8, 0.5], [0.8, 0.5]),
    ('{"traversability": {"1": 0.8, "2": 0.5}}', 2, [0.8, 0.5], [0.8, 0.5]),
    ('{"1": 0.8, "3": 0.5}', 2, [0.8, NAN], None),
    ("__import__('os').getcwd()", 2, [NAN, NAN], None),
    ("[__import__('os').getcwd(), 0.5]", 2, [NAN, 0.5], None),
]


@pytest.mark.parametrize(("text", "n", "lenient", "strict"), ADVERSARIAL)
def test_adversarial_answers(text, n, lenient, strict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = parse_traversability(text, n)
    np.testing.assert_allclose(got, lenient, equal_nan=True)
    assert not np.signbit(got[np.isfinite(got)]).any()  # no -0.0
    if strict is None:
        with pytest.raises(OracleParseError):
            parse_traversability(text, n, strict=True)
    else:
        np.testing.assert_allclose(parse_traversability(text, n, strict=True), strict)


def test_deeply_nested_and_huge_inputs():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        np.testing.assert_allclose(parse_traversability("[" * 90_000 + "0.5" + "]" * 90_000, 1), [0.5])
        assert np.isnan(parse_traversability("{" * 150_000, 2)).all()
        np.testing.assert_allclose(parse_traversability("[0.5, 0.6]" * 15_000, 2), [0.5, 0.6])


def test_never_executes(tmp_path):
    marker = tmp_path / "pwned"
    payloads = [
        f"__import__('os').system('touch {marker}')",
        f"[__import__('os').system('touch {marker}'), 0.5]",
        f"```python\nimport os; os.system('touch {marker}')\n[0.5, 0.5]\n```",
        "[(lambda: 1)(), 0.5]",
        "{**{1: 0.5}}",
    ]
    for p in payloads:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            parse_traversability(p, 2)
    assert not marker.exists()


def test_oversized_input_is_bounded():
    huge = "[" * 300_000
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        values = parse_traversability(huge, 3)
    assert np.isnan(values).all()
    with pytest.raises(OracleParseError, match="characters long"):
        parse_traversability("[0.5]" + " " * 300_000, 1, strict=True)
    many = "[" + ", ".join(["0.5"] * 5000) + "]"
    np.testing.assert_allclose(parse_traversability(many, 5000, strict=True), 0.5)


def test_input_not_mutated_and_outputs_fresh():
    text = "[0.1, 0.2]"
    a = parse_traversability(text, 2)
    a[0] = 9
    np.testing.assert_allclose(parse_traversability(text, 2), [0.1, 0.2])


# ---------------------------------------------------------------- hypothesis fuzzing

@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=st.text(max_size=400), n=st.integers(1, 12), strict=st.booleans())
def test_fuzz_any_text_only_own_error(text, n, strict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            values = parse_traversability(text, n, strict=strict)
        except OracleParseError:
            return
    assert values.shape == (n,)
    finite = values[np.isfinite(values)]
    assert ((finite >= 0) & (finite <= 1)).all()


_ALPHABET = st.sampled_from(list("[]{}(),:;'\"`#%-+.eE0123456789 \n\tRegion NaNoneull*_"))


@settings(max_examples=300, deadline=None)
@given(text=st.text(alphabet=_ALPHABET, max_size=300), n=st.integers(1, 8), strict=st.booleans())
def test_fuzz_list_like_text_only_own_error(text, n, strict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            values = parse_traversability(text, n, strict=strict)
        except OracleParseError:
            return
    assert values.shape == (n,)
    finite = values[np.isfinite(values)]
    assert ((finite >= 0) & (finite <= 1)).all()


_VALUES = st.lists(st.floats(0, 1, allow_nan=False), min_size=1, max_size=30)


@settings(max_examples=200, deadline=None)
@given(values=_VALUES, style=st.integers(0, 7), prose=st.text(alphabet="abc xyz.,!\n", max_size=60))
def test_fuzz_round_trip_of_well_formed_answers(values, style, prose):
    items = [f"{v:.4f}" for v in values]
    n = len(values)
    if style == 0:
        text = "[" + ", ".join(items) + "]"
    elif style == 1:
        text = f"{prose}\n```python\n[{', '.join(items)}]\n```\n{prose}"
    elif style == 2:
        text = "\n".join(f"Region {i + 1}: {it}" for i, it in enumerate(items))
    elif style == 3:
        text = "[" + ", ".join(f"'{it}'" for it in items) + "]"
    elif style == 4:
        text = "{" + ", ".join(f"{i + 1}: {it}" for i, it in enumerate(items)) + "}"
    elif style == 6:
        text = "[" + ", ".join(f'{{"region": {i + 1}, "traversability": {it}}}' for i, it in enumerate(items)) + "]"
    elif style == 7:
        text = "[" + " ".join(items) + "]"
    else:
        text = f"{prose} [" + ", ".join(items) + "]"
    got = parse_traversability(text, n, strict=True)
    np.testing.assert_allclose(got, [float(it) for it in items])


PATHOLOGICAL = [
    " " * 150_000,
    "1" * 150_000,
    "1 " * 75_000 + "x",
    "[" + " " * 49_000 + "a" + " " * 900 + "(b)]",
    "Region " + "1" * 100_000,
    "- " * 75_000,
    "1: " + "9" * 150_000,
    "`" * 150_000,
    "```" + "\n" * 100_000,
    "{" + "1:" * 70_000 + "}",
    "[" + "1." * 70_000 + "]",
    "0" * 100 + "." + "0" * 100_000,
    "abc\n```python\n[" + ", ".join(["0.5"] * 30) + "]\n```\n" + " " * 50_000,
    "Region 1: " * 20_000,
    "region " + " " * 100_000 + "1 (" + "x" * 50_000,
    "1. Region 1. Region 1. " * 5_000,
]


@pytest.mark.timeout(30)
@pytest.mark.parametrize("text", PATHOLOGICAL, ids=[f"p{i}" for i in range(len(PATHOLOGICAL))])
def test_pathological_inputs_finish(text):
    """Regex-backtracking traps: each must finish (the timeout fails the test otherwise)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        values = parse_traversability(text, 5)
    assert values.shape == (5,)
