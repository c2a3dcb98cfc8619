"""Generated code gives the closures' answers, in order, and their errors, on random and shipped programs."""

from __future__ import annotations

import re
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated.rules import Engine, RuleError, parse_program
from situated.rules.errors import RuleRuntimeError

CONSTANTS = ("a", "b", "1", "2", "2.0", "(1, a)", "[a, b]", "f(a)")
HEADS = ("r(X, Y)", "r(X, X)", "r(a, Y)", "r(X, f(Y))")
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
    "was(f, Y, _T0, T)",
    "assign(f, Y, T)",
    "true",
    "fail",
)
QUERIES = ("r(X, Y)", "r(a, Y)", "r(X, 2)", "s(X, Y)", "t(X)", "r(X, Y), in(X)", "~ r(a, _)")


def _program(facts: list[tuple[str, str]], rules: list[tuple[str, list[str]]]) -> str:
    lines = [":- input in/1."]
    lines += [f"p({x}, {y})." for x, y in facts] or ["p(z, z)."]
    for head, body in rules:
        lines.append(f"{head} <- {' ∧ '.join(['t(T)', *body])}.")
    lines.append("r(z, z).")
    lines.append("s(X, Y) <- r(X, Y) ∧ p(Y, _).")
    lines.append("s(X, Y) <- in(X) ∧ Y = X.")
    lines.append("t(1).")
    lines.append("assign(f, 1, 0).")
    lines.append("assign(f, V, T) <- in(V) ∧ t(T).")
    lines.append("assign(g, X, T) <- r(X, _) ∧ T > 0.")
    return "\n".join(lines)


def _python(value: object) -> object:
    return re.sub(r"_G\d+", "_G", repr(value))


def _outcome(engine: Engine, goal: str, bindings: dict[str, Any], kind: str) -> object:
    try:
        q = engine.compile_query(goal)
        if kind == "holds":
            return q.holds(**bindings)
        if kind == "first":
            return q.first(**bindings)
        return q.all(**bindings)
    except RuleError as e:
        return ("error", type(e).__name__, re.sub(r"_G\d+", "_G", str(e)))


def _positional(engine: Engine, value: object) -> object:
    try:
        q = engine.compile_query("r(X, Y)")
        return (q.first_fn("X")(value), q.holds_fn("X")(value))
    except RuleError as e:
        return ("error", type(e).__name__, re.sub(r"_G\d+", "_G", str(e)))


# Random programs can search exponentially; a small step budget ends most such
# searches quickly, with the same error from both paths.
STEPS = 3000


# s/2 calls r/2, so rules calling s/2 make the programs mutually recursive.
@settings(max_examples=150, deadline=None)
@given(
    facts=st.lists(st.tuples(st.sampled_from(CONSTANTS), st.sampled_from(CONSTANTS)), max_size=5),
    rules=st.lists(
        st.tuples(st.sampled_from(HEADS), st.lists(st.sampled_from(GOALS), min_size=1, max_size=4)),
        min_size=1,
        max_size=4,
    ),
    inputs=st.lists(st.sampled_from(CONSTANTS), max_size=3),
    goal=st.sampled_from(QUERIES),
    kind=st.sampled_from(("holds", "first", "all")),
)
def test_generated_code_agrees_with_the_closures(
    facts: list[tuple[str, str]], rules: list[tuple[str, list[str]]], inputs: list[str], goal: str, kind: str
) -> None:
    """On random programs, each query has the same answers (or error) with and without generated code."""
    text = _program(facts, rules)
    program = parse_program(text)
    try:
        reference = Engine(program, codegen=False, max_steps=STEPS)
    except RuleError as e:
        with pytest.raises(type(e), match=r"."):
            Engine(program, max_steps=STEPS)
        return
    fast = Engine(program, max_steps=STEPS)
    for e in (reference, fast):
        e.begin_tick(1)
        for v in inputs:
            e.add_fact("in", (parse_program(f"x({v}).").clauses[0].head.args[0],))  # type: ignore[union-attr]
    # Derived first: a query that reads no assignment of this tick runs before deriving, so a
    # derivation's error would come at the next derivation instead of at that query.
    derived = []
    for e in (reference, fast):
        try:
            derived.append(e.derive_assignments())
        except RuleError as error:
            derived.append(re.sub(r"_G\d+", "_G", str(error)))
    assert derived[0] == derived[1]
    if isinstance(derived[0], str):
        return
    assert _python(_outcome(fast, goal, {}, kind)) == _python(_outcome(reference, goal, {}, kind))
    # Positionally, with an int (the generated entry) and an atom (the general wrapper).
    for value in (1, "a"):
        assert _python(_positional(fast, value)) == _python(_positional(reference, value))
    show = "val(g, X, T)"
    assert _python(_outcome(fast, show, {"T": 1}, "all")) == _python(
        _outcome(reference, show, {"T": 1}, "all")
    )
    assert fast.fluents.assignments("f") == reference.fluents.assignments("f")


def test_the_shipped_layers_run_on_generated_code() -> None:
    """Every query and assignment of the delivery robot's layers has generated code, none falls back."""
    from situated import Runner
    from situated.delivery import plan_finished
    from situated.delivery.rules import rule_robot
    from situated.scenario import load_scenario

    sc = load_scenario("default")
    top = rule_robot(sc.world, sc.plan)
    runner = Runner(top)
    runner.reset()
    runner.run(50, plan_finished)
    for layer in (top, top.below):
        engine = layer.initial_state().engine  # type: ignore[attr-defined]
        assert all(fast is not None for _, _, fast in engine._assign)
        assert engine._closures is None  # a reset's engine never built the closures
        assert all(q._fast[q._fast.index(f)] is f for q in engine._queries.values() for f in q._fast if f)


def test_a_query_reading_this_ticks_fluents_derives_first() -> None:
    """``val`` at the current tick sees the tick's assignments; ``was`` answers without deriving."""
    program = parse_program(":- input in/1.\nassign(n, 0, 0).\nassign(n, V, T) <- in(V) ∧ T > 0.")
    for codegen in (True, False):
        e = Engine(program, codegen=codegen)
        e.begin_tick(1)
        e.add_fact("in", (5,))
        assert e.query("was(n, V, T0, T)", T=1) == [{"V": 0, "T0": 0, "T": 1}]
        assert e.query("val(n, V, T)", T=1) == [{"V": 5, "T": 1}]
        assert e.fluents.latest("n") == 5


def test_generated_code_keeps_the_errors() -> None:
    """Bad arithmetic, a bad time and runaway recursion raise the closures' messages."""
    cases = [
        ("p(X) <- X is Y + 1.", "p(X)", "arithmetic error: Y is unbound"),
        ("p(X) <- q(Y) ∧ X is Y + 1.\nq(a).", "p(X)", "arithmetic error: expected a number"),
        ("p(X) <- val(f, X, a).", "p(X)", "the time must be an integer"),
        ("p(X) <- q(X).\nq(X) <- p(X).", "p(X)", "recursion deeper than 200 calls in"),
        ("n(0).\nn(X) <- n(Y) ∧ X is Y + 1.", "n(-1)", "runaway search|recursion"),
    ]
    for text, goal, message in cases:
        messages = []
        for codegen in (True, False):
            e = Engine(parse_program(text), codegen=codegen, max_steps=5000)
            with pytest.raises(RuleRuntimeError, match=message) as info:
                e.query(goal)
            messages.append(str(info.value))
        assert messages[0] == messages[1]


# Mutually recursive, several facts at every level: each answer from below is
# tried against every fact above it, so the answers multiply level by level
# while the calls do not. Only charging the fact goals bounds the search.
EXPONENTIAL = """
p(a). p(b). p(c).
r(X) <- p(X).
r(X) <- s(X) ∧ p(_).
s(X) <- r(X) ∧ p(_).
"""


@pytest.mark.parametrize("codegen", [True, False])
def test_backtracking_over_facts_is_charged(codegen: bool) -> None:
    """An exponential search over facts stops at max_steps, naming a fact predicate, on both paths."""
    e = Engine(parse_program(EXPONENTIAL), codegen=codegen, max_steps=10_000)
    with pytest.raises(RuleRuntimeError, match=r"more than 10000 calls in one query, the last to p/1"):
        e.query("r(X)")
    assert e.compile_query("r(X)").holds_fn("X")("a")  # an answer at the first level: no search


def test_fact_goals_and_table_answers_take_one_step_each() -> None:
    """The step budget counts a fact goal, and a call answered from a table, as one call each."""
    program = parse_program("q(1). q(2).\nt(X) <- q(X).\np(X) <- q(X) ∧ t(X) ∧ t(X).")
    for codegen in (True, False):
        # The query's own step, p and q; then for each X, t computed (t and q) and t from the table.
        assert Engine(program, codegen=codegen, max_steps=9).query("p(X)") == [{"X": 1}, {"X": 2}]
        with pytest.raises(RuleRuntimeError, match="more than 8 calls in one query, the last to t/1"):
            Engine(program, codegen=codegen, max_steps=8).query("p(X)")
