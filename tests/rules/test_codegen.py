"""The compiled engine gives the plain reference interpreter's answers, in order, and its errors."""

from __future__ import annotations

import re

from hypothesis import assume, given, settings
from hypothesis import strategies as st
from reference_solver import Failed, Reference

from situated.rules import Engine, RuleError, RuleLoadError, parse_program, parse_query, parse_term
from situated.rules.terms import Term, to_term

CONSTANTS = ("a", "b", "1", "2", "2.0", "(1, a)", "[a, b]", "f(a)", "[a | b]")
HEADS = ("r(X, Y)", "r(X, X)", "r(a, Y)", "r(X, f(Y))", "r([X | Y], Y)")
GOALS = (
    "p(X, Y)",
    "p(Y, X)",
    "p(X, _)",
    "in(X)",
    "in(Y)",
    "s(X, Y)",
    "X = Y",
    "X = a",
    "Y = f(X)",
    "X \\= Y",
    "Y is X + 1",
    "X < 2",
    "X >= Y",
    "~ p(X, Y)",
    "~ in(X)",
    "(p(X, Y) ; in(Y))",
    "(X = 1 ; X = 2.0)",
    "val(f, Y, T)",
    "val(h, X, T)",
    "was(f, Y, _T0, T)",
    "was(h, X, _T1, T)",
    "assign(f, Y, T)",
    "val(F, Y, T)",
    "true",
    "fail",
)
ASSIGNS = (
    "assign(h, X, T) <- r(X, _) ∧ T > 0",
    "assign(h, Y, T) <- val(f, Y, T)",
    "assign(h, X, T) <- T0 is T - 1 ∧ val(h, X, T0)",
    "assign(g, Y, T) <- val(h, Y, T) ∧ Y \\= b",
    "assign(g, (X, Y), T) <- in(X) ∧ was(g, Y, _, T)",
)
QUERIES = (
    "r(X, Y)",
    "r(a, Y)",
    "r(X, 2)",
    "s(X, Y)",
    "t(X)",
    "r(X, Y), in(X)",
    "~ r(a, _)",
    "val(g, X, 1)",
    "val(h, X, 1), was(f, Y, T0, 1)",
    "assign(F, V, T)",
)


def _program(facts: list[tuple[str, str]], rules: list[tuple[str, list[str]]], assigns: list[str]) -> str:
    lines = [":- input in/1."]
    lines += [f"p({x}, {y})." for x, y in facts] or ["p(z, z)."]
    lines += [f"{head} <- {' ∧ '.join(['t(T)', *body])}." for head, body in rules]
    lines += [
        "r(z, z).",
        "s(X, Y) <- r(X, Y) ∧ p(Y, _).",  # rules calling s/2 make the program recursive
        "s(X, Y) <- in(X) ∧ Y = X.",
        "t(1).",
        "assign(f, 1, 0).",
        "assign(f, V, T) <- in(V) ∧ t(T).",
        "assign(g, X, T) <- r(X, _) ∧ T > 0.",
    ]
    lines += [f"{a}." for a in assigns]
    return "\n".join(lines)


def _text(value: Term) -> str:
    """A term's text, each variable written _ (their names differ between the two)."""
    return re.sub(r"\b_G\d+\b|\b[A-Z_][A-Za-z0-9_]*#\d+\b", "_", str(value))


def _kind(error: RuleError) -> str:
    message = str(error)
    for pattern, kind in (
        ("arithmetic error", "arith"),
        ("time must be an integer", "time"),
        ("not ground", "ground"),
        ("depends on itself", "cycle"),
        ("recursion|more than|cyclic term", "limit"),
    ):
        if re.search(pattern, message):
            return kind
    return message


def _engine(engine: Engine, goal: str) -> object:
    try:
        return [{k: _text(to_term(v)) for k, v in a.items()} for a in engine.query(goal)]
    except RuleError as e:
        return ("error", _kind(e))


def _reference(reference: Reference, goal: str) -> object:
    try:
        return [{k: _text(v) for k, v in a.items()} for a in reference.query(parse_query(goal))]
    except Failed as e:
        return ("error", e.kind)
    except RecursionError:  # a cyclic term, which the reference cannot follow
        return ("error", "limit")


# Random programs can search exponentially; small limits end most such searches quickly.
@settings(max_examples=150, deadline=None)
@given(
    facts=st.lists(st.tuples(st.sampled_from(CONSTANTS), st.sampled_from(CONSTANTS)), max_size=5),
    rules=st.lists(
        st.tuples(st.sampled_from(HEADS), st.lists(st.sampled_from(GOALS), min_size=1, max_size=4)),
        min_size=1,
        max_size=4,
    ),
    assigns=st.lists(st.sampled_from(ASSIGNS), max_size=3, unique=True),
    inputs=st.lists(st.sampled_from(CONSTANTS), max_size=3),
    goal=st.sampled_from(QUERIES),
)
def test_the_engine_agrees_with_the_reference_interpreter(
    facts: list[tuple[str, str]],
    rules: list[tuple[str, list[str]]],
    assigns: list[str],
    inputs: list[str],
    goal: str,
) -> None:
    """On random programs, recursive ones included, every query has the reference's answers or error."""
    program = parse_program(_program(facts, rules, assigns))
    try:
        engine = Engine(program, max_depth=25, max_steps=3000)
    except RuleLoadError as e:
        assume("depends on itself" not in str(e))  # the check refuses some cycles that never run
        raise
    except RuleError:
        assume(False)  # a time-0 assignment failed: the reference is asked nothing
        raise
    try:
        reference = Reference(program, max_depth=25, max_steps=3000)
        reference.begin_tick(1)
        for v in inputs:
            reference.add_fact(parse_term(f"in({v})"))  # type: ignore[arg-type]
    except (Failed, RecursionError):  # RecursionError: a cyclic term, which the reference cannot follow
        assume(False)
        raise
    engine.begin_tick(1)
    for v in inputs:
        engine.add_fact("in", (parse_term(v),))
    got, want = _engine(engine, goal), _reference(reference, goal)
    assume(("error", "limit") not in (got, want))
    assert got == want
