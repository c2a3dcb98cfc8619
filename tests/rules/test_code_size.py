"""The code generated for a program grows with the program, never exponentially, and answers as before."""

from __future__ import annotations

import re

from hypothesis import given, settings
from hypothesis import strategies as st
from reference_solver import Reference

from situated.rules import Engine, parse_program, parse_query
from situated.rules.terms import Term, to_term


def _head(n: int, *, named: bool) -> str:
    return f"p({', '.join(f'X{i}' for i in range(n))})" if named else "p"


def _conjunction(n: int, rows: int, *, named: bool) -> str:
    """``p`` a conjunction of ``n`` calls to a predicate of ``rows`` facts."""
    facts = " ".join(f"q({r})." for r in range(1, rows + 1))
    return f"{facts}\n{_head(n, named=named)} <- {' ∧ '.join(f'q(X{i})' for i in range(n))}."


def _disjunctions(n: int, rows: int, *, named: bool) -> str:
    """``p`` a conjunction of ``n`` disjunctions of ``rows`` branches each, two of them nested."""
    goals = []
    for i in range(n):
        branches = [f"X{i} = {r}" for r in range(1, rows + 1)]
        if rows > 1:
            branches[-1] = f"({branches[-1]} ; X{i} = b)"
        goals.append(f"({' ; '.join(branches)})")
    return f"c.\n{_head(n, named=named)} <- {' ∧ '.join(goals)}."


def _clauses(n: int, rows: int, *, named: bool) -> str:
    """``p`` calls ``n`` times a predicate of two clauses, each calling others of two clauses."""
    facts = " ".join(f"r({r})." for r in range(1, rows + 1))
    chain = [
        "s1(X) <- r(X).",
        "s1(X) <- X = 0.",
        "s2(X) <- s1(X) ∧ X \\= 1.",
        "s2(X) <- X = t.",
    ]
    body = " ∧ ".join(f"s2(X{i})" for i in range(n))
    return f"{facts}\n{chr(10).join(chain)}\n{_head(n, named=named)} <- {body}."


SHAPES = {"conjunction": _conjunction, "disjunctions": _disjunctions, "clauses": _clauses}


def _lines(engine: Engine) -> int:
    return sum(source.count("\n") + 1 for source in engine.compiled.code.sources)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(sorted(SHAPES)), st.integers(min_value=1, max_value=200), st.integers(1, 4))
def test_generated_code_grows_at_most_linearly(shape: str, n: int, rows: int) -> None:
    """A conjunction of n goals that each have a few solutions compiles to code linear in n."""
    engine = Engine(parse_program(SHAPES[shape](n, rows, named=False)))
    assert engine.compile_query("p").first() is not None
    assert _lines(engine) <= 150 * (n + 4)


def _text(value: Term) -> str:
    return re.sub(r"\b_G\d+\b|\b[A-Z_][A-Za-z0-9_]*#\d+\b", "_", str(value))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(sorted(SHAPES)), st.integers(min_value=1, max_value=5), st.integers(1, 3))
def test_bounded_code_gives_the_reference_answers_in_order(shape: str, n: int, rows: int) -> None:
    """Past the bound (calls and loops, not code per branch) the answers and their order are unchanged."""
    text = SHAPES[shape](n, rows, named=True)
    engine, reference = Engine(parse_program(text)), Reference(parse_program(text))
    for e in (engine, reference):
        e.begin_tick(1)
    goal = _head(n, named=True)
    got = [{k: _text(to_term(v)) for k, v in a.items()} for a in engine.query(goal)]
    want = [{k: _text(v) for k, v in a.items()} for a in reference.query(parse_query(goal))]
    assert got == want
