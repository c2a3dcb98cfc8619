"""Arithmetic and comparison, as in Prolog; mod on floats takes the divisor's sign."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated.rules import Engine, RuleLoadError, RuleRuntimeError, RuleSyntaxError, parse_program

ENGINE = Engine(parse_program("x."))
FINITE = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


def value(expr: str) -> object:
    (answer,) = ENGINE.query(f"X is {expr}")
    return answer["X"]


@pytest.mark.parametrize(
    ("expr", "expected"),
    [
        ("1 + 2 * 3", 7),
        ("2 ^ 3 ^ 2", 512),
        ("-2 ^ 2", 4),
        ("- 2 ^ 2", -4),
        ("7 / 2", 3.5),
        ("6 / 2", 3),
        ("-1 mod 360", 359),
        ("370.5 mod 360", 10.5),
        ("1 mod -3", -2),
        ("(10.0 - 100.0 + 540) mod 360 - 180", -90.0),
        ("sqrt((4.0 - 1.0)^2 + (5.0 - 1.0)^2)", 5.0),
        ("max(1, 2.5) + min(3, 4) + abs(-2)", 7.5),
        ("integer(2.5) + round(-2.5) + truncate(-2.7)", -2),
        ("float(3)", 3.0),
        ("2 ** -1", 0.5),
        ("atan2(1.0, 1.0) * 4", math.pi),
    ],
)
def test_values(expr, expected):
    """Operators, functions and constants compute Prolog's values."""
    got = value(expr)
    assert got == expected
    assert type(got) is type(expected)


@given(FINITE, st.floats(min_value=1e-3, max_value=1e3) | st.floats(min_value=-1e3, max_value=-1e-3))
def test_mod_has_the_sign_of_the_divisor(a, b):
    """A mod B lies between 0 and B (B itself only by rounding), whatever the sign of A."""
    r = value(f"{a!r} mod {b!r}")
    assert r == a % b
    assert (0 <= r <= b) if b > 0 else (b <= r <= 0)


@settings(deadline=None)  # its first example compiles the expressions: slow on a loaded machine
@given(FINITE, FINITE, FINITE)
def test_expressions_match_python(a, b, c):
    """Rule arithmetic computes exactly the floats Python computes, in the same order."""
    assert value(f"({a!r} - {b!r} + {c!r}) * {a!r}") == (a - b + c) * a
    assert value(f"sqrt(({a!r} - {b!r})^2 + ({c!r} - {b!r})^2)") == math.sqrt(
        (a - b) * (a - b) + (c - b) * (c - b)
    )


@given(FINITE, FINITE)
def test_both_sides_of_a_comparison_are_evaluated(a, b):
    """A comparison evaluates both sides before comparing them."""
    assert bool(ENGINE.query(f"{a!r} + 1 < {b!r} * 2")) == (a + 1 < b * 2)
    assert bool(ENGINE.query(f"{a!r} * 2 =:= {a!r} + {a!r}"))


def test_unification_is_not_arithmetic():
    """= unifies terms, so 1 = 1.0 fails while 1 =:= 1.0 holds."""
    assert ENGINE.query("1 = 1.0") == []
    assert ENGINE.query("1 =:= 1.0") == [{}]
    assert ENGINE.query("X = 1 + 2, Y is X") == [{"X": ENGINE.query("X = 1 + 2")[0]["X"], "Y": 3}]
    assert ENGINE.query("a \\= b") == [{}]


def test_bad_arithmetic_names_the_predicate_the_rule_and_its_line():
    """Arithmetic on an unbound variable or an atom is a one-line error naming the rule."""
    engine = Engine(parse_program("p(X) <- q(Y),\n    X is Y + 1.\nq(a).", source="a.pl"))
    with pytest.raises(RuleRuntimeError) as info:
        engine.query("p(X)")
    message = str(info.value)
    assert message.startswith("a.pl:2:5:")
    assert "is/2" in message
    assert "p(X)" in message
    assert "line 1" in message
    engine = Engine(parse_program("p(X) <- X < 3.", source="b.pl"))
    with pytest.raises(RuleRuntimeError, match=r"b.pl:1:9: arithmetic error: X is unbound in </2"):
        engine.query("p(_)")


def test_division_by_zero_is_an_error():
    """Dividing by zero is reported, not a Python traceback."""
    with pytest.raises(RuleRuntimeError, match="division by zero"):
        value("1 / 0")
    with pytest.raises(RuleRuntimeError, match="division by zero"):
        value("1.5 mod 0")


def test_unknown_functions_are_load_errors():
    """An unknown arithmetic function is reported when the program loads."""
    with pytest.raises(RuleLoadError, match="unknown arithmetic function sqr/1"):
        Engine(parse_program("p(X) <- X is sqr(2)."))


@pytest.mark.parametrize(
    ("expr", "expected"),
    [
        ("2 ^ -1", 0.5),
        ("1 ^ -2", 1),
        ("-1 ^ -3", -1),
        ("2 ^ 2.0", 4.0),
        ("max(1, 1.0)", 1.0),
        ("max(1.0, 1)", 1.0),
        ("min(1, 1.0)", 1.0),
        ("min(2, 3.0)", 2),
        ("3 ^ 5000 mod 7", pow(3, 5000, 7)),
        ("0 ^ 0", 1),
        ("0 ** 0", 1),
        ("0.0 ** 0", 1),
        ("0.0 ^ 0.0", 1),
        ("2.5 ^ 0", 1),
        ("0 ^ 0.0", 1),
        ("1 ^ 2.5", 1),
        ("1 ** -2.0", 1),
        ("0 ^ 2.0", 0),
        ("0.0 ^ 2", 0.0),
        ("1.0 ^ 2", 1.0),
        ("[5]", 5),
        ("[0]", 0),
        ("[c]", 99),
        ("[a] + 1", 98),
        ("[1114111]", 1114111),
        ("2 * [3] - [1]", 5),
    ],
)
def test_values_agree_with_swi_prolog(expr, expected):
    """Where the seed says nothing, values are SWI-Prolog's (checked against swipl 9)."""
    got = value(expr)
    assert got == expected
    assert type(got) is type(expected)


@pytest.mark.parametrize(
    "expr", ["[1, 2]", "[2.5]", "[ab]", "[-1]", "[1114112]", "[1 + 2]", "[c | d]", "[f(a)]"]
)
def test_lists_other_than_one_character_are_not_expressions(expr):
    """As in SWI-Prolog, a list evaluates only when it holds one character (a code or a one-letter atom)."""
    engine = Engine(parse_program(f"p(X) <- X is {expr}.\nq(X) <- Y = {expr} ∧ X is Y + 1.", "r.pl"))
    for goal in ("p(X)", "q(X)"):
        with pytest.raises(RuleRuntimeError, match="arithmetic error") as info:
            engine.query(goal)
        assert str(info.value).startswith("r.pl:")


@given(st.integers(min_value=0, max_value=0x10FFFF) | st.characters(codec="utf-8").map(ord))
def test_a_one_element_list_evaluates_as_its_character_code(code):
    """``[C]`` is C for a code, ``[a]`` is a's code, whether written out or bound to a variable."""
    engine = Engine(parse_program(f"p(X) <- X is [{code}].\nq(X) <- Y = [{code}] ∧ X is Y * 2.", "r.pl"))
    assert engine.query("p(X)") == [{"X": code}]
    assert engine.query("q(X)") == [{"X": 2 * code}]
    letter = chr(code)
    if letter.isascii() and letter.isalpha() and letter.islower():
        assert engine.query(f"X is [{letter}] + 0") == [{"X": code}]


@pytest.mark.parametrize(
    ("expr", "fragment"),
    [
        ("2 ^ 1000000", "integer overflow"),
        ("2 ** 100000", "integer overflow"),
        ("(2 ^ 5000) * (2 ^ 5000)", "integer overflow"),
        ("10.0 ** 400", "float overflow"),
        ("1.0e308 * 10", "float overflow"),
        ("2.0 ^ 2000", "float overflow"),
        ("0 ^ -1", "division by zero"),
        ("sqrt(-1.0)", "undefined"),
        ("2 ^ 8000 + 0.5", "float"),
    ],
)
def test_results_out_of_range_are_errors(expr, fragment):
    """Integers past MAX_INT_BITS and floats that overflow are one-line errors, never inf or a hang."""
    engine = Engine(parse_program(f"p(X) <- X is {expr}.\nq <- 1 < {expr}.", "r.pl"))
    for goal in ("p(X)", "q"):
        with pytest.raises(RuleRuntimeError, match=fragment) as info:
            engine.query(goal)
        assert str(info.value).startswith("r.pl:")


def test_integer_literals_are_bounded_too():
    """An integer literal past the bound, or a float literal that overflows, is a syntax error."""
    with pytest.raises(RuleSyntaxError, match="integers are limited to 8192 bits"):
        parse_program("p(" + "9" * 3000 + ").")
    with pytest.raises(RuleSyntaxError, match="too large"):
        parse_program("p(1.0e400).")
    assert value("2 ^ 8000 - 2 ^ 8000") == 0
