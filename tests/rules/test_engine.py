"""The engine: the tick order, inputs, derived assignments, externals, errors that never hang."""

from __future__ import annotations

import pytest

from situated.rules import (
    Engine,
    RuleLoadError,
    RuleRuntimeError,
    UndefinedPredicateError,
    check_program,
    parse_program,
)

COUNTER = """
:- input bump/1, step.
:- output count.
assign(count, 0, 0).
assign(count, N, T) <- bump(T) ∧ was(count, M, _, T) ∧ val(step, S, T) ∧ N is M + S.
"""


def test_input_facts_last_one_tick():
    """An input fact holds at its tick and is gone at the next one."""
    e = Engine(parse_program(":- input seen/1.\nany <- seen(_)."))
    e.begin_tick(1)
    e.add_fact("seen", (1,))
    assert e.query("any") == [{}]
    e.begin_tick(2)
    assert e.query("any") == []


def test_program_facts_of_an_input_predicate_stay():
    """Facts in the program of a declared input predicate combine with the tick's inputs."""
    e = Engine(parse_program(":- input arrived/1.\narrived(1)."))
    e.begin_tick(1)
    assert e.query("arrived(T)") == [{"T": 1}]
    e.begin_tick(2)
    e.add_fact("arrived", (2,))
    assert e.query("arrived(T)") == [{"T": 1}, {"T": 2}]


def test_assignments_are_derived_from_inputs_and_history():
    """Assign rules for tick T see T's inputs and the history before T."""
    e = Engine(parse_program(COUNTER))
    assert e.fluents.latest("count") == 0
    e.begin_tick(1)
    e.assign_input("step", 5)
    e.add_fact("bump", (1,))
    assert e.derive_assignments() == [("count", 5)]
    e.begin_tick(2)
    e.assign_input("step", 2)
    e.add_fact("bump", (2,))
    assert e.query("val(count, N, 2)") == [{"N": 7}]
    e.begin_tick(3)
    assert e.query("val(count, N, 3)") == [{"N": 7}]


def test_inputs_in_two_phases_rederive():
    """An input added after a query invalidates what was derived and answered before it."""
    e = Engine(parse_program(COUNTER))
    e.begin_tick(1)
    e.assign_input("step", 5)
    assert e.query("val(count, N, 1)") == [{"N": 0}]
    e.add_fact("bump", (1,))
    assert e.query("val(count, N, 1)") == [{"N": 5}]
    e.assign_input("step", 6)
    assert e.query("val(count, N, 1)") == [{"N": 5}, {"N": 6}]


def test_a_tick_is_derived_before_the_next_begins():
    """Moving on to the next tick first stores the assignments nobody asked for."""
    e = Engine(parse_program(COUNTER))
    e.begin_tick(1)
    e.assign_input("step", 3)
    e.add_fact("bump", (1,))
    e.begin_tick(2)
    assert e.fluents.assignments("count") == [(0, 0), (1, 3)]


def test_val_sees_other_fluents_assigned_at_the_same_tick():
    """val(F, V, T) reads F's assignments at T when there are any, whichever order the clauses are in."""
    text = "assign(b, X, T) <- T > 0 ∧ val(a, X, T).\nassign(a, T, T) <- T > 0.\nassign(a, 0, 0)."
    e = Engine(parse_program(text))
    e.begin_tick(1)
    assert e.query("val(b, X, 1)") == [{"X": 1}]
    assert e.query("was(b, X, _, 2)") == [{"X": 1}]
    e.begin_tick(2)
    assert e.derive_assignments() == [("b", 2), ("a", 2)]


def test_was_reads_strictly_before_the_tick():
    """was(F, V, T1, T) is the latest assignment before T, even when F is assigned at T itself."""
    e = Engine(parse_program("assign(n, T, T) <- T > 0.\nbefore(V, T) <- was(n, V, _, T)."))
    e.begin_tick(3)
    assert e.query("before(V, 3)") == []
    e.begin_tick(4)
    assert e.query("before(V, 4), val(n, N, 4)") == [{"V": 3, "N": 4}]


def test_a_fluent_depending_on_itself_at_one_tick_is_refused_at_load():
    """A cycle through val and predicates is one load error naming the fluents, the path and was/4."""
    text = (
        "assign(goal_pos, C, T) <- arrived(T) ∧ C = (1, 2).\n"
        "arrived(T) <- robot_pos(P, T) ∧ P = (0, 0).\n"
        "robot_pos(P, T) <- val(pose, P, T).\n"
        "assign(pose, P, T) <- val(goal_pos, P, T).\n"
    )
    with pytest.raises(RuleLoadError) as info:
        Engine(parse_program(text, source="prog.pl"))
    assert str(info.value) == (
        "prog.pl:1:1: goal_pos at T depends on itself at T"
        " (goal_pos -> arrived -> robot_pos -> pose -> goal_pos); read it with was/4"
    )


def test_reading_the_previous_tick_is_no_cycle():
    """T - 1, and was, read the history: a fluent may be computed from its own past."""
    text = "assign(n, 0, 0).\nassign(n, M, T) <- T0 is T - 1 ∧ val(n, N, T0) ∧ M is N + 1.\n"
    e = Engine(parse_program(text))
    for t in range(1, 4):
        e.begin_tick(t)
    assert e.query("val(n, N, 3)") == [{"N": 3}]


def test_a_cycle_found_only_when_running_stops_with_the_same_message():
    """A cycle the load-time check cannot see (a time from a fact) is stopped when reached, in one line."""
    text = ":- input now/1.\nassign(a, X, T) <- now(N) ∧ val(a, X, N) ∧ T > 0.\n"
    e = Engine(parse_program(text, source="r.pl"))
    e.begin_tick(1)
    e.add_fact("now", (1,))
    with pytest.raises(RuleRuntimeError, match=r"^r.pl:2:1: a at T depends on itself at T \(a -> a\)"):
        e.derive()


def test_ticks_only_move_forward():
    """A tick before the current one is refused."""
    e = Engine(parse_program("x."))
    e.begin_tick(3)
    with pytest.raises(ValueError, match="after the current tick 3"):
        e.begin_tick(3)


def test_only_declared_inputs_are_accepted():
    """Adding an undeclared input says which declaration is missing."""
    e = Engine(parse_program("x."))
    with pytest.raises(ValueError, match=r":- input whisker/2"):
        e.add_fact("whisker", ("on", 1))
    with pytest.raises(ValueError, match=r":- input compass"):
        e.assign_input("compass", 90.0)


def test_externals_are_read_live_each_tick():
    """An external predicate's facts come from Python, read again at every tick."""
    places = {"o109": (100.0, 10.0)}
    program = parse_program(":- external at/2.\ngoal(C) <- at(o109, C).")
    e = Engine(program, externals={"at/2": places.items})
    assert e.query("goal(C)") == [{"C": (100.0, 10.0)}]
    places["o109"] = (90.0, 5.0)
    e.begin_tick(1)
    assert e.query("goal(C)") == [{"C": (90.0, 5.0)}]


def test_a_declared_external_must_be_supplied():
    """Building an engine without a declared external is a load error naming it."""
    with pytest.raises(RuleLoadError, match="external at/2 is declared but not supplied"):
        Engine(parse_program(":- external at/2.\ngoal(C) <- at(o109, C)."))


def test_a_predicate_called_from_several_places_answers_per_input_and_tick():
    """A predicate called from several places answers for each tick's inputs."""
    e = Engine(
        parse_program(
            ":- input x.\nsq(Y, T) <- val(x, X, T) ∧ Y is X * X.\na(Y, T) <- sq(Y, T).\nb(Y, T) <- sq(Y, T)."
        )
    )
    e.begin_tick(1)
    e.assign_input("x", 3)
    assert e.query("a(Y, 1), b(Z, 1)") == [{"Y": 9, "Z": 9}]
    e.begin_tick(2)
    e.assign_input("x", 4)
    assert e.query("a(Y, 2), b(Z, 1)") == [{"Y": 16, "Z": 9}]


def test_disjunction_negation_and_backtracking():
    r"""Solutions come in order, ; tries each branch, \+ binds nothing."""
    e = Engine(
        parse_program(
            "n(1). n(2). n(3).\n"
            "odd(X) <- n(X) ∧ X mod 2 =:= 1.\n"
            "p(X) <- (X = a ; X = b).\n"
            "q(X) <- n(X) ∧ \\+ odd(X)."
        )
    )
    assert e.query("odd(X)") == [{"X": 1}, {"X": 3}]
    assert e.query("p(X)") == [{"X": "a"}, {"X": "b"}]
    assert e.query("q(X)") == [{"X": 2}]
    assert e.query("n(X), n(Y), X + Y =:= 4") == [{"X": 1, "Y": 3}, {"X": 2, "Y": 2}, {"X": 3, "Y": 1}]


def test_lists_and_recursion():
    """Recursive list predicates work, with first-argument indexing."""
    e = Engine(
        parse_program(
            "len([], 0).\nlen([_|T], N) <- len(T, M) ∧ N is M + 1.\n"
            "member(X, [X|_]).\nmember(X, [_|T]) <- member(X, T)."
        )
    )
    assert e.query("len([a, b, c], N)") == [{"N": 3}]
    assert e.query("member(X, [a, b])") == [{"X": "a"}, {"X": "b"}]


def test_undefined_predicate_is_reported_at_load():
    """The book's misspelt fronsensor(on,T) is an error naming it and where it is called."""
    text = "steer(left, T) <- frontsensor(on, T).\nsteer(right, T) <-\n    fronsensor(on, T).\n"
    program = parse_program(":- input frontsensor/2.\n" + text, source="middle.pl")
    with pytest.raises(UndefinedPredicateError) as info:
        Engine(program)
    message = str(info.value)
    assert message.startswith("middle.pl:4:5: undefined predicate fronsensor/2")
    assert "middle.pl:3:1" in message
    assert "did you mean frontsensor/2?" in message
    assert "\n" not in message


def test_check_program_reports_errors_and_warnings():
    """check_program lists undefined predicates, singletons and outputs never defined."""
    program = parse_program(":- output steer/2, goal_pos.\np(X, Y) <- q(X).", source="c.pl")
    found = {(d.severity, d.code) for d in check_program(program)}
    assert found == {
        ("error", "undefined-predicate"),
        ("warning", "singleton"),
        ("warning", "undefined-output"),
    }
    assert check_program(parse_program(":- external q/1.\np(X) <- q(X).")) == []


def test_runaway_recursion_stops_with_an_error_naming_the_predicate():
    """p(X) <- p(X) stops with a RuleRuntimeError naming p/1, not a hang or a RecursionError."""
    e = Engine(parse_program("p(X) <- p(X).", source="r.pl"))
    with pytest.raises(RuleRuntimeError, match=r"r.pl:1:1: recursion deeper than 200 calls in p/1"):
        e.query("p(1)")
    e = Engine(parse_program("a(X) <- b(X).\nb(X) <- a(X)."))
    with pytest.raises(RuleRuntimeError, match="recursion deeper"):
        e.query("a(1)")


def test_a_runaway_search_stops():
    """A search that would take very long stops at the step budget, naming a predicate."""
    e = Engine(parse_program("p(0).\np(N) <- N > 0 ∧ M is N - 1 ∧ p(M) ∧ p(M)."), max_steps=10_000)
    with pytest.raises(RuleRuntimeError, match=r"more than 10000 calls in one query, the last to p/1"):
        e.query("p(40), fail")


def test_python_stack_exhaustion_is_an_error_naming_the_predicate():
    """With max_depth beyond Python's stack, recursion still ends in a RuleRuntimeError."""
    e = Engine(parse_program("n(0).\nn(X) <- n(Y) ∧ X is Y + 1."), max_depth=10**9)
    with pytest.raises(RuleRuntimeError, match=r"too deep for Python's stack in n/1"):
        e.query("n(X), X < 0")


def test_the_engine_works_after_an_error():
    """After a runtime error the engine answers the next query correctly."""
    e = Engine(parse_program("p(X) <- p(X).\nq(1)."))
    with pytest.raises(RuleRuntimeError):
        e.query("p(1)")
    assert e.query("q(X)") == [{"X": 1}]


def test_non_ground_assignment_is_an_error():
    """An assignment with a free variable is reported with the assign rule's position."""
    with pytest.raises(RuleRuntimeError, match="is not ground"):
        Engine(parse_program("assign(f, _, 0).", source="g.pl"))


def test_query_bindings_and_first():
    """Keyword arguments bind a query's variables; first gives the first answer or None."""
    e = Engine(parse_program("n(1). n(2)."))
    q = e.compile_query("n(X)")
    assert q.first() == {"X": 1}
    assert q.first(X=2) == {"X": 2}
    assert q.first(X=3) is None
    with pytest.raises(ValueError, match="not variables"):
        q.first(Y=1)


def test_a_clause_of_thousands_of_goals_compiles_and_runs():
    """A long clause is written as several functions: no limit of Python's on nesting or recursion is met."""
    n = 2000
    body = ", ".join(["X0 = 0", *(f"X{i} is X{i - 1} + 1" for i in range(1, n + 1)), f"X = X{n}"])
    e = Engine(parse_program(f"p(X) <- {body}.\nnot_big <- \\+ ({body}, X > {n})."))
    assert e.query("p(X)") == [{"X": n}]
    assert e.compile_query("p(X)").first() == {"X": n}
    assert e.compile_query("not_big").holds()


def test_an_expression_nested_deep_is_evaluated():
    """An arithmetic expression nested deeper than the compiler writes out is evaluated when run."""
    deep = " + ".join(["Y"] * 200)
    e = Engine(parse_program(f"q(X, Y) <- X is {deep}.\nr <- {deep.replace('Y', '1')} > 199."))
    assert e.query("q(X, 2)") == [{"X": 400}]
    assert e.query("r") == [{}]
    with pytest.raises(RuleRuntimeError, match="arithmetic error"):
        e.query("q(X, _)")


def test_an_engine_adopting_another_history_reads_it_as_its_own():
    """A program replacing another keeps its fluents: val and was read the old engine's history at once."""
    old = Engine(
        parse_program("assign(n, 0, 0).\nassign(n, M, T) <- T0 is T - 1 ∧ val(n, N, T0) ∧ M is N + 1.\n")
    )
    for t in range(1, 4):
        old.begin_tick(t)
    old.derive()
    new = Engine(parse_program("assign(n, M, T) <- T0 is T - 1 ∧ val(n, N, T0) ∧ M is N + 10.\n"))
    new.query("val(n, N, 0)")  # the new engine's code is generated, its own histories bound
    new.adopt_history(old)
    assert new.query("val(n, N, 3)") == [{"N": 3}]
    new.begin_tick(4)
    assert new.query("val(n, N, 4), was(n, P, _, 4)") == [{"N": 13, "P": 3}]
