"""The compiler's shortcuts (indexes, facts matched when compiling, shared code) change no answer or error."""

from __future__ import annotations

import pytest

from situated.rules import Engine, RuleRuntimeError, parse_program

GUARDED = """
:- input on/1, mode/2.
p(T, a) <- on(T).
p(T, b) <- mode(fast, T) ∧ X is T * 2 ∧ X > 0.
p(T, c) <- mode(slow, T).
bad(T) <- on(T) ∧ X is Y + 1 ∧ X > Y.
assign(seen, T, T) <- on(T).
assign(f, start, 0).
assign(f, two, 2).
"""


def test_clauses_whose_first_fact_is_absent_give_the_same_answers():
    """Clauses starting with an input fact are tried exactly when a fact can match, in program order."""
    e = Engine(parse_program(GUARDED))
    e.begin_tick(1)
    assert e.query("p(T, W)", T=1) == []
    e.add_fact("mode", ("fast", 1))
    assert [a["W"] for a in e.query("p(T, W)", T=1)] == ["b"]
    e.add_fact("on", (1,))
    e.add_fact("mode", ("slow", 1))
    assert [a["W"] for a in e.query("p(T, W)", T=1)] == ["a", "b", "c"]
    assert e.query("p(T, W)", T=2) == []
    assert e.query("p(1, W), W \\= a") == [{"W": "b"}, {"W": "c"}]


def test_a_skipped_clause_raises_nothing_and_a_tried_one_still_raises():
    """The arithmetic error after an absent first fact is never reached; with the fact it is raised."""
    e = Engine(parse_program(GUARDED))
    e.begin_tick(1)
    assert not e.compile_query("bad(T)").holds(T=1)
    e.add_fact("on", (1,))
    with pytest.raises(RuleRuntimeError, match="arithmetic error"):
        e.compile_query("bad(T)").holds(T=1)


def test_assignments_with_a_fixed_time_and_guarded_assignments():
    """An assign clause with a time in its head holds only then; a guarded one only with its fact."""
    e = Engine(parse_program(GUARDED))
    assert e.fluents.latest("f") == "start"
    e.begin_tick(1)
    assert e.derive_assignments() == []
    e.begin_tick(2)
    e.add_fact("on", (2,))
    assert e.derive_assignments() == [("seen", 2), ("f", "two")]
    e.begin_tick(3)
    assert [a["V"] for a in e.query("val(f, V, T)", T=3)] == ["two"]


def test_depth_and_step_limits_name_the_predicate():
    """Recursion past max_depth, and more than max_steps calls, stop naming the predicate."""
    facts = "".join(f"q({i}).\n" for i in range(1, 7))  # more than the compiler writes out
    program = parse_program(f"p(X) <- q(X).\n{facts}n(0).\nn(X) <- n(Y) ∧ X is Y + 1.")
    assert Engine(program).query("p(X)") == [{"X": i} for i in range(1, 7)]
    with pytest.raises(RuleRuntimeError, match="recursion deeper than 3 calls in n/1"):
        Engine(program, max_depth=3).query("n(5)")
    with pytest.raises(RuleRuntimeError, match="more than 1 calls in one query, the last to q/1"):
        Engine(program, max_steps=1).query("p(X)")
    with pytest.raises(RuleRuntimeError, match=r"more than 0 calls in one query"):
        Engine(program, max_steps=0).query("p(X)")


def test_facts_of_the_program_are_matched_when_compiling():
    """A predicate of a few facts answers as facts do: in order, each once, tested against the call."""
    e = Engine(parse_program("c(1). c(2.0). c(a). c(f(b)).\np(X) <- c(X).\nq <- c(2).\nr <- c(2.0)."))
    values = [a["X"] for a in e.query("p(X)")]
    assert values[:3] == [1, 2.0, "a"]
    assert [type(v) for v in values[:2]] == [int, float]
    assert str(values[3]) == "f(b)"
    assert e.query("q") == []
    assert e.query("r") == [{}]
    assert e.query("c(f(Y))") == [{"Y": "b"}]


def test_shared_arithmetic_tells_integers_from_floats():
    """Engines share compiled arithmetic, yet 1 + 1 stays an integer and 1.0 + 1 a float."""
    e = Engine(parse_program("i(X) <- X is 1 + 1.\nf(X) <- X is 1.0 + 1."))
    assert e.query("i(X)") == [{"X": 2}]
    (answer,) = e.query("f(X)")
    assert type(answer["X"]) is float
    again = Engine(parse_program("f(X) <- X is 1.0 + 1.\ni(X) <- X is 1 + 1."))
    assert type(again.query("i(X)")[0]["X"]) is int


def test_fresh_engines_from_one_program_are_independent():
    """A second engine built from the same program (as a reset does) starts from time 0 again."""
    program = parse_program(":- input on/1.\nassign(n, 0, 0).\nassign(n, T, T) <- on(T).")
    first = Engine(program)
    first.begin_tick(1)
    first.add_fact("on", (1,))
    first.derive_assignments()
    second = Engine(program)
    assert first.fluents.latest("n") == 1
    assert second.fluents.latest("n") == 0
    assert second.diagnostics == first.diagnostics


POSITIONAL = """
:- input on/1, at/2.
p(T, a) <- on(T).
p(T, b) <- at(T, (1.5, 2.5)).
q(T) <- on(T).
assign(f, X, T) <- at(T, X).
"""


def test_positional_queries_answer_as_the_keyword_ones() -> None:
    """holds_fn and first_fn give what holds and first give, tick after tick, for times and other values."""
    e = Engine(parse_program(POSITIONAL))
    p, q = e.compile_query("p(T, X)"), e.compile_query("q(T)")
    first, holds = p.first_fn("T"), q.holds_fn("T")
    assert p.shown == ("T", "X")
    for t in range(1, 6):
        e.begin_tick(t)
        if t % 2:
            e.add_fact("on", (t,))
        if t % 3:
            e.add_fact("at", (t, (1.5, 2.5)))
        answer = p.first(T=t)
        assert first(t) == (None if answer is None else tuple(answer.values()))
        assert holds(t) is q.holds(T=t)
        e.derive_assignments()
        assert e.fluents.assigned("f", t) == ([(1.5, 2.5)] if t % 3 else [])
    assert first("x") is None  # not an integer tick: no answer, as with first(T="x")
    with pytest.raises(ValueError, match="not variables"):
        p.first_fn("Z")


def test_input_functions_enter_what_add_fact_and_assign_input_do() -> None:
    """fact_adder and fluent_setter, given the same pair again or a new one, store the same as the others."""
    text = ":- input at/2, goal.\nassign(seen, P, T) <- at(P, T).\nassign(g, G, T) <- val(goal, G, T)."
    slow, fast = Engine(parse_program(text)), Engine(parse_program(text))
    add, setter = fast.fact_adder("at", 2), fast.fluent_setter("goal")
    pairs = [(1.0, 2.0), (1.0, 2.0), (3.0, 4.0), ("a", [1]), (5, 6)]
    same = pairs[0]
    for t, pair in enumerate([same, same, *pairs[2:]], start=1):
        for e in (slow, fast):
            e.begin_tick(t)
        slow.add_fact("at", (pair, t))
        slow.assign_input("goal", pair)
        add(pair, t)
        setter(pair)
        slow.derive_assignments()
        fast.derive_assignments()
    for f in ("seen", "g", "goal"):
        assert fast.fluents.assignments(f) == slow.fluents.assignments(f)
    with pytest.raises(ValueError, match="not declared"):
        fast.fact_adder("nope", 2)
    with pytest.raises(ValueError, match="not declared"):
        fast.fluent_setter("nope")


def test_an_external_is_read_again_every_tick() -> None:
    """Rows returned again as the same objects keep the facts; new or changed rows replace them."""
    rows: list[tuple[object, ...]] = [("a", 1)]
    e = Engine(parse_program(":- external at/2.\np(X) <- at(a, X)."), {"at/2": lambda: rows})
    seen = []
    for t, change in enumerate([None, None, ("a", 2), None, ("a", 2.5)], start=1):
        if change is not None:
            rows[0] = change
        e.begin_tick(t)
        seen.append(e.compile_query("p(X)").first())
    assert seen == [{"X": 1}, {"X": 1}, {"X": 2}, {"X": 2}, {"X": 2.5}]


SHARED = """
p(a). p(b). p(c). p(d). p(e).
q(X, one) <- p(X) ∧ X \\= c.
q(X, two) <- p(X) ∧ X \\= a.
n(1). n(2). n(0). n(4). n(5).
r(X, one) <- n(X) ∧ Y is 10 / X ∧ Y > 3.
r(X, two) <- n(X) ∧ Y is 10 / X ∧ Y > 1.
"""


def test_clauses_beginning_alike_solve_their_first_goals_once_with_the_same_answers():
    """Clauses sharing their first goals answer in Prolog's order, with errors where Prolog meets them."""
    e = Engine(parse_program(SHARED))
    assert [(a["X"], a["Y"]) for a in e.query("q(X, Y)")] == [
        ("a", "one"),
        ("b", "one"),
        ("d", "one"),
        ("e", "one"),
        ("b", "two"),
        ("c", "two"),
        ("d", "two"),
        ("e", "two"),
    ]
    assert e.compile_query("r(X, W)").first() == {"X": 1, "W": "one"}  # before 10 / 0 is reached
    with pytest.raises(RuleRuntimeError, match="arithmetic error: division by zero"):
        e.query("r(X, W)")
    assert e.compile_query("r(X, two)").first() == {"X": 1}
