"""Terms of any size: long lists and deep nesting load, unify, compute and print without recursion."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated.rules import Engine, RuleRuntimeError, parse_program, parse_term
from situated.rules._runtime import from_python, to_python, unify
from situated.rules.terms import Atom, Compound, Var, from_term, list_items, make_list, to_term

N = 100_000  # what the issue asks for: a list this long, a term nested this deep


def nested(depth: int, inner: str = "a") -> str:
    return "f(" * depth + inner + ")" * depth


def depth_of(term: object) -> int:
    depth = 0
    while isinstance(term, Compound):
        term, depth = term.args[0], depth + 1
    return depth


def test_a_long_list_loads_unifies_and_prints():
    """A fact holding 100,000 items is split by [H | T], matched by a fluent, and printed back."""
    items = ", ".join(f"a{i}" for i in range(N))
    engine = Engine(
        parse_program(
            f"p([{items}]).\n"
            "second(X) <- p([_, X | _]).\n"
            "last_two(R) <- p(L), L = [_, _ | R0], R0 = R.\n"
            f"assign(plan, [{items}], 0).\n"
            "next(X, T) <- val(plan, [X | _], T).\n"
        ),
    )
    assert engine.query("second(X)") == [{"X": "a1"}]
    (answer,) = engine.query("last_two(R)")
    rest = answer["R"]
    assert isinstance(rest, list)
    assert len(rest) == N - 2
    assert rest[-1] == f"a{N - 1}"
    assert engine.query("next(X, 0)") == [{"X": "a0"}]
    text = str(to_term(rest))
    assert parse_term(text) == to_term(rest)


def test_a_deep_term_loads_unifies_and_prints():
    """Terms nested 100,000 deep unify with patterns and with each other, and print back."""
    engine = Engine(
        parse_program(
            ":- input q/1.\n"
            f"p({nested(N)}).\n"
            "same <- p(X), q(Y), X = Y.\n"
            "inside(Z) <- p(f(f(Z))).\n"
            f"built(X, Y) <- X = {nested(N, 'Y')}.\n"
        ),
    )
    (answer,) = engine.query("inside(Z)")
    assert depth_of(answer["Z"]) == N - 2
    (built,) = engine.query("built(X, a)")
    term = built["X"]
    assert depth_of(term) == N
    assert parse_term(str(term)) == term
    engine.begin_tick(1)
    engine.add_fact("q", (term,))
    assert engine.query("same") == [{}]
    engine.begin_tick(2)
    (other,) = engine.query("built(X, b)")
    engine.add_fact("q", (other["X"],))
    assert engine.query("same") == []


def test_deep_arithmetic_evaluates():
    """Expressions 100,000 deep evaluate, from the clause and from a variable bound to one."""
    sum_of_ones = " + ".join(["1"] * N)
    engine = Engine(
        parse_program(
            f"direct(X) <- X is {sum_of_ones}.\n"
            f"via(X) <- E = {' - '.join(['Y'] * 1000)}, Y = 2, X is E.\n"
            f"negated(X) <- X is {'- ' * 1001}(1 + 0).\n"
        ),
    )
    assert engine.query("direct(X)") == [{"X": N}]
    assert engine.query("via(X)") == [{"X": 2 - 2 * 999}]
    assert engine.query("negated(X)") == [{"X": -1}]


def test_python_values_of_any_size_convert_compare_and_hash():
    """Deep and long terms convert to and from Python, compare, hash and repr without recursion."""
    deep: object = "a"
    for _ in range(N):
        deep = [deep]
    term = to_term(deep)
    # Python's own == recurses on nested lists: compared as terms instead.
    assert to_term(from_term(term)) == term
    assert to_term(to_python(from_python(deep))) == term
    again = to_term(deep)
    assert again == term
    assert hash(again) == hash(term)
    assert again != to_term([deep])
    assert repr(term).startswith("Compound(functor='.', args=(Compound(functor='.'")
    long = list(range(N))
    assert from_term(to_term(long)) == long
    items, tail = list_items(to_term(long))
    assert len(items) == N
    assert tail == Atom("[]")


def test_unifying_deep_runtime_terms_binds_the_variable_at_the_bottom():
    """Unification walks 100,000 levels and binds a variable found there."""
    x = from_python(Var("X"))
    left: object = x
    right: object = "bottom"
    for _ in range(N):
        left, right = ("f", left), ("f", right)
    assert unify(left, right, [])
    assert to_python(x) == "bottom"


def test_runaway_recursion_is_stopped_by_the_engines_limit():
    """A predicate recursing down a 100,000-item list stops at max_depth with its one-line error."""
    items = ", ".join("x" for _ in range(N))
    engine = Engine(
        parse_program(
            f"p([{items}]).\nlength([], 0).\nlength([_ | T], N) <- length(T, M), N is M + 1.\n", "l.pl"
        )
    )
    with pytest.raises(RuleRuntimeError) as info:
        engine.query("p(L), length(L, N)")
    message = str(info.value)
    assert "recursion deeper than 200 calls in length/2" in message
    assert message.startswith("l.pl:")
    assert "\n" not in message


def test_cyclic_terms_unify_and_are_reported_in_one_line():
    """X = f(X) is allowed (as in SWI-Prolog); unifying two such terms ends; printing one is an error."""
    engine = Engine(
        parse_program(
            "same <- X = f(X), Y = f(Y), X = Y.\n"
            "loop(X) <- X = f(X).\n"
            "count(N) <- X = X + 1, N is X.\n"
            "shared(A) <- p(A, f(A)).\n"
            "p(X, X).\n",
            "c.pl",
        ),
    )
    assert engine.query("same") == [{}]
    assert engine.query("loop(_)") == [{}]
    for goal in ["loop(X)", "shared(A)", "count(N)"]:
        with pytest.raises(RuleRuntimeError, match="cyclic term") as info:
            engine.query(goal)
        assert "\n" not in str(info.value)


def test_a_cyclic_assignment_is_one_error_naming_the_clause():
    """An assignment of a cyclic term stops the derivation with the clause's position."""
    with pytest.raises(RuleRuntimeError, match=r"^c\.pl:1:1: .*cyclic term"):
        Engine(parse_program("assign(c, X, 0) <- X = [a | X].\n", "c.pl"))


OPERATOR_STEPS = st.sampled_from(
    [
        "f({})",
        "[{}]",
        "[a, {} | b]",
        "({}, x)",
        "- ({})",
        "-(-({}))",
        "-({}, 1)",
        "1 - ({})",
        "({}) - 1",
        "2 ^ ({})",
        "{} * 3",
        "\\+ {}",
        "({}) = y",
        "'q q'({}, {})",
    ]
)


@settings(max_examples=25, deadline=None)
@given(st.lists(OPERATOR_STEPS, min_size=1, max_size=40), st.integers(min_value=1, max_value=1500))
def test_deep_operator_chains_print_and_read_back(steps, repeats):
    """Any nesting of operators, lists, tuples and compounds, thousands deep, reads back as printed."""
    text = "z"
    for i in range(repeats):
        text = steps[i % len(steps)].format(text, "w")
    term = parse_term(text)
    assert parse_term(str(term)) == term


def test_a_long_program_of_long_clauses_reads():
    """A program of many clauses, each with a long body and a long list, reads in one pass."""
    calls = ", ".join(f"q{i}(X)" for i in range(200))
    clause = f"p(X) <- {calls}, X = [{', '.join(['1'] * 200)}].\n"
    program = parse_program(clause * 500)
    assert len(program.clauses) == 500
    body = program.clauses[-1].body
    assert len(body.goals) == 201  # type: ignore[union-attr]
    assert body.goals[-1].term.args[1] == make_list([1] * 200)  # type: ignore[union-attr]


def test_a_long_body_of_calls_with_several_answers_runs():
    """A body of 300 calls, each with two answers, runs (generated code nests no more than Python allows)."""
    calls = ", ".join("p(X)" for _ in range(300))
    engine = Engine(parse_program(f"q(X) <- X = 1, {calls}.\np(_).\np(1).\n"))
    assert engine.compile_query("q(X)").first() == {"X": 1}


SHARED_SHAPES = ["f({x}, {x})", "g({x}, h({x}), {x})", "[{x}, {x}]", "({x}, {x})"]


def _shared_program(shape: str, depth: int) -> str:
    """``b`` and ``c`` each build, apart, a term of 2 ** depth nodes sharing its parts."""

    def chain(v: str) -> str:
        goals = [f"{v}0 = a"] + [f"{v}{i + 1} = {shape.format(x=f'{v}{i}')}" for i in range(depth)]
        return " ∧ ".join([*goals, f"Y = {v}{depth}"])

    return (
        f"b(Y) <- {chain('X')}.\nc(Y) <- {chain('Z')}.\n"
        "assign(big, Y, T) <- T >= 0 ∧ b(Y).\n"
        "same <- b(X) ∧ c(Y) ∧ X = Y.\n"
        "differ <- b(X) ∧ c(Y) ∧ X \\= Y.\n"
        "stored <- val(big, X, 0) ∧ c(Y) ∧ X = Y.\n"
        "other <- b(X) ∧ c(Y) ∧ X = f(Y, a).\n"
    )


@settings(max_examples=12, deadline=None)
@given(st.sampled_from(SHARED_SHAPES), st.integers(min_value=1, max_value=40))
def test_terms_sharing_their_parts_compile_unify_and_test_ground_in_steps_per_part(shape, depth):
    """X1 = f(X0, X0), X2 = f(X1, X1), ...: compiling, unifying, storing such a term walk each part once."""
    engine = Engine(parse_program(_shared_program(shape, depth)))
    assert engine.query("same") == [{}]
    assert engine.query("differ") == []
    assert engine.query("stored") == [{}]
    assert engine.query("b(_)") == [{}]
    assert engine.query("other") == []


@settings(max_examples=4, deadline=None)
@given(st.sampled_from(SHARED_SHAPES), st.integers(min_value=21, max_value=30))
def test_an_answer_too_large_to_write_out_is_one_line_error(shape, depth):
    """An answer of 2 ** depth nodes written out is stopped by the engine's size limit, in one line."""
    engine = Engine(parse_program(_shared_program(shape, depth)))
    for goal in ("b(Y)", "val(big, Y, 0)"):
        with pytest.raises(RuleRuntimeError, match="more than 1,000,000 nodes") as info:
            engine.query(goal)
        assert "\n" not in str(info.value)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 3000), st.integers(0, 2999))
def test_heads_and_structures_of_thousands_of_arguments_compile_and_unify(n, k):
    """A clause head or a structure of n arguments is compiled without deep recursion and unifies right."""
    k %= n
    args = ", ".join(f"X{i}" for i in range(n))
    wanted = ", ".join(str(i) for i in range(n))
    other = ", ".join(str(i + (i == k)) for i in range(n))
    text = (
        f"p({args}) <- X{k} = {k}.\n"
        f"r(g({wanted})).\n"
        f"yes1 <- p({wanted}).\n"
        f"no1 <- p({other}).\n"
        f"yes2 <- r(g({args})) ∧ X{k} = {k}.\n"
        f"no2 <- r(g({other})).\n"
    )
    engine = Engine(parse_program(text))
    assert engine.query("yes1") == [{}]
    assert engine.query("yes2") == [{}]
    assert engine.query("no1") == []
    assert engine.query("no2") == []
