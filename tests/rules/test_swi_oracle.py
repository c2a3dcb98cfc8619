"""SWI-Prolog as an oracle: random pure-Prolog programs give the same answers, in order, and the same errors.

Each hypothesis example is a batch of programs, run through the engine and
through one ``swipl`` process (Debian's swi-prolog-nox, installed by CI).
Programs are stratified (a predicate calls only those defined before it, and
the list predicates ``mem/2`` and ``app/3`` recurse on a given list), so both
systems end. Answers are compared as printed terms with variables numbered
in order of appearance, so ``1`` and ``1.0`` differ.

One difference is the seed's and is allowed: ``mod`` takes floats
(``(G - C + 540) mod 360``); SWI-Prolog raises a type error there.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from situated.rules import Engine, RuleError, parse_program, parse_term
from situated.rules.terms import Atom, Compound, Term, Var, format_term, make_list, to_term

SWIPL = shutil.which("swipl")
pytestmark = pytest.mark.skipif(
    SWIPL is None, reason="swipl not found: install Debian's swi-prolog-nox (CI does, in .ci/run)"
)

LIBRARY = """\
mem(X, [X | _]).
mem(X, [_ | T]) :- mem(X, T).
app([], L, L).
app([H | T], L, [H | R]) :- app(T, L, R).
"""

# Runs each query of each program, printing one line an answer, then "D", or "E kind" on an error.
DRIVER = """\
:- initialization(main, main).
answer(V) :- write('A '), write_term(V, [quoted(true), ignore_ops(true)]), nl.
kind(error(F, _), K) :- !, functor(F, K, _).
kind(_, other).
run(M, G, V) :-
    catch((forall(M:G, answer(V)), writeln('D')), E, (kind(E, K), format("E ~w~n", [K]))).
main :- forall(job(File, M), M:load_files(File, [silent(true)])),
    forall(query(M, G, V), run(M, G, V)).
"""


@dataclass
class Outcome:
    """A query's answers as canonical text, in order, and whether it ended in an error."""

    answers: list[str] = field(default_factory=list)
    error: str | None = None


def canonical(values: list[Term]) -> str:
    """The terms as one printed list, variables renamed _0, _1, ... by first appearance."""
    names: dict[str, str] = {}

    def rename(t: Term) -> Term:
        if isinstance(t, Var):
            return Var(names.setdefault(t.name, f"_{len(names)}"))
        if isinstance(t, Compound):
            return Compound(t.functor, tuple(rename(a) for a in t.args))
        return t

    return format_term(make_list([rename(v) for v in values]))


def swi_outcomes(tmp: Path, programs: list[str], queries: list[list[tuple[str, list[str]]]]) -> list[Outcome]:
    """Every query's outcome under SWI-Prolog, in one swipl run."""
    lines = []
    for i, program in enumerate(programs):
        path = tmp / f"p{i}.pl"
        path.write_text(program + LIBRARY)
        lines.append(f"job({format_term(Atom(str(path)))}, m{i}).")
    for i, qs in enumerate(queries):
        lines.extend(f"query(m{i}, ({goal}), [{', '.join(names)}])." for goal, names in qs)
    driver = tmp / "driver.pl"
    driver.write_text(DRIVER + "\n".join(lines) + "\n")
    assert SWIPL is not None
    command = [SWIPL, "-q", str(driver)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)  # noqa: S603 - swipl and a file written here
    outcomes: list[Outcome] = []
    current = Outcome()
    for line in done.stdout.splitlines():
        if line.startswith("A "):
            term = parse_term(line[2:])
            assert isinstance(term, Compound | Atom)
            current.answers.append(canonical(_items(term)))
        else:
            current.error = line[2:] if line.startswith("E ") else None
            outcomes.append(current)
            current = Outcome()
    expected = sum(len(qs) for qs in queries)
    assert len(outcomes) == expected, (done.stdout[-2000:], done.stderr[-2000:])
    return outcomes


def _items(term: Term) -> list[Term]:
    items: list[Term] = []
    while isinstance(term, Compound) and term.functor == "." and len(term.args) == 2:
        items.append(term.args[0])
        term = term.args[1]
    return items


def engine_outcome(engine: Engine | RuleError, goal: str, names: list[str]) -> Outcome:
    if isinstance(engine, RuleError):
        return Outcome(error=str(engine))
    try:
        answers = engine.query(goal)
    except RuleError as e:
        return Outcome(error=str(e))
    return Outcome([canonical([to_term(a.get(n, Var(n))) for n in names]) for a in answers])


def agree(programs: list[str], queries: list[list[tuple[str, list[str]]]], tmp: Path) -> None:
    """Both systems give the same answers in order, or both raise."""
    swi = iter(swi_outcomes(tmp, programs, queries))
    for program, qs in zip(programs, queries, strict=True):
        engine: Engine | RuleError
        try:
            engine = Engine(parse_program(program + LIBRARY, "p.pl"))
        except RuleError as e:
            engine = e
        for goal, names in qs:
            theirs = next(swi)
            ours = engine_outcome(engine, goal, names)
            where = f"\n{program}\n?- {goal}.\nSWI: {theirs}\nours: {ours}"
            if theirs.error == "type_error" and ours.error is None and " mod " in program:
                continue  # the seed's mod takes floats; SWI-Prolog's does not
            if theirs.error is not None:
                assert ours.error is not None, where
            else:
                assert ours.error is None, where
                assert ours.answers == theirs.answers, where


# -- random programs -------------------------------------------------------------

VARIABLES = ["X", "Y", "Z", "W"]
ATOMS = st.sampled_from(["a", "b", "c", "'x y'"])
INTS = st.integers(min_value=-3, max_value=6).map(str)
FLOATS = st.sampled_from(["0.5", "1.5", "2.0", "-0.25", "3.0e2"])


def constants() -> st.SearchStrategy[str]:
    scalars = st.one_of(ATOMS, INTS, FLOATS)
    return st.recursive(
        scalars,
        lambda inner: st.one_of(
            st.lists(inner, max_size=3).map(lambda xs: f"[{', '.join(xs)}]"),
            st.tuples(inner, inner).map(lambda p: f"({p[0]}, {p[1]})"),
            st.tuples(st.sampled_from(["f", "g"]), inner).map(lambda p: f"{p[0]}({p[1]})"),
        ),
        max_leaves=4,
    )


def args_of(draw: st.DrawFn, n: int) -> list[str]:
    return [draw(st.one_of(st.sampled_from(VARIABLES), constants(), st.just("_"))) for _ in range(n)]


def expression(draw: st.DrawFn, depth: int = 0) -> str:
    leaf = st.one_of(st.sampled_from(VARIABLES), INTS, FLOATS)
    if depth >= 2 or draw(st.booleans()):
        return draw(leaf)
    kind = draw(st.sampled_from(["+", "-", "*", "/", "mod", "min", "max", "abs", "^", "float", "integer"]))
    a, b = expression(draw, depth + 1), expression(draw, depth + 1)
    if kind in {"min", "max"}:
        return f"{kind}({a}, {b})"
    if kind in {"abs", "float", "integer"}:
        return f"{kind}({a})"
    if kind == "^":
        return f"({a}) ^ {draw(st.integers(min_value=0, max_value=3))}"
    return f"({a}) {kind} ({b})"


LISTS = st.lists(constants(), max_size=3).map(lambda xs: f"[{', '.join(xs)}]")


def literal(draw: st.DrawFn, arities: list[int], depth: int = 0) -> str:  # noqa: PLR0911 - one return per kind
    choices = ["compare", "is", "unify", "differ", "mem", "app"]
    if arities:
        choices += ["call", "call", "not"]
    if depth == 0:
        choices.append("or")
    kind = draw(st.sampled_from(choices))
    if kind in {"call", "not"}:
        j = draw(st.integers(min_value=0, max_value=len(arities) - 1))
        call = f"p{j}({', '.join(args_of(draw, arities[j]))})" if arities[j] else f"p{j}"
        return call if kind == "call" else f"\\+ {call}"
    v = draw(st.sampled_from(VARIABLES))
    if kind == "compare":
        op = draw(st.sampled_from(["<", ">", "=<", ">=", "=:=", "=\\="]))
        return f"{expression(draw)} {op} {expression(draw)}"
    if kind == "is":
        return f"{v} is {expression(draw)}"
    if kind in {"unify", "differ"}:
        other = draw(st.one_of(st.sampled_from(VARIABLES), constants()))
        return f"{v} {'=' if kind == 'unify' else chr(92) + '='} {other}"
    if kind == "mem":
        return f"mem({v}, {draw(LISTS)})"
    if kind == "app":
        return f"app({v}, {draw(st.sampled_from(VARIABLES))}, {draw(LISTS)})"
    return f"({literal(draw, arities, 1)} ; {literal(draw, arities, 1)})"


@st.composite
def programs(draw: st.DrawFn) -> tuple[str, list[tuple[str, list[str]]]]:
    """A stratified program (p_i calls only p_j, j < i) and a query of each predicate."""
    arities = draw(st.lists(st.integers(min_value=0, max_value=3), min_size=1, max_size=4))
    clauses = []
    for i, arity in enumerate(arities):
        for _ in range(draw(st.integers(min_value=1, max_value=3))):
            head = f"p{i}({', '.join(args_of(draw, arity))})" if arity else f"p{i}"
            if draw(st.booleans()):
                clauses.append(f"{head}.")
            else:
                body = [
                    literal(draw, arities[:i]) for _ in range(draw(st.integers(min_value=1, max_value=3)))
                ]
                clauses.append(f"{head} :- {', '.join(body)}.")
    queries = []
    for i, arity in enumerate(arities):
        names = [f"Q{k}" for k in range(arity)]
        queries.append((f"p{i}({', '.join(names)})" if arity else f"p{i}", names))
        if arity:  # and once with an argument given
            given = [draw(constants()), *names[1:]]
            queries.append((f"p{i}({', '.join(given)})", names[1:]))
    return "\n".join(clauses) + "\n", queries


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(batch=st.lists(programs(), min_size=1, max_size=8))
def test_random_programs_agree_with_swi_prolog(batch, tmp_path):
    """Facts, rules, arithmetic, comparisons, negation, lists and tuples: SWI-Prolog's answers, in order."""
    agree([p for p, _ in batch], [q for _, q in batch], tmp_path)


ARITHMETIC = [
    "1 + 2 * 3",
    "7 / 2",
    "6 / 2",
    "-7 / 2",
    "2 ** 3",
    "2 ** -1",
    "2 ^ 3",
    "2 ^ -1",
    "1 ^ -3",
    "2 ^ 3.0",
    "2.0 ** 0.5",
    "-1 mod 360",
    "1 mod -3",
    "7 mod 2",
    "integer(2.5)",
    "integer(-2.5)",
    "round(-0.5)",
    "truncate(-2.7)",
    "floor(-2.1)",
    "ceiling(2.1)",
    "float(3)",
    "abs(-3)",
    "abs(-3.5)",
    "min(1, 1.0)",
    "max(1, 1.0)",
    "max(2, 3.5)",
    "min(2, 3.5)",
    "sqrt(16)",
    "sqrt(2.0)",
    "sin(1.0)",
    "cos(0.5)",
    "tan(0.25)",
    "asin(0.5)",
    "acos(0.5)",
    "atan(1.0)",
    "atan2(1, 2)",
    "atan(1, 2)",
    "pi",
    "e",
    "- (3)",
    "3 - -3",
    "9007199254740993 + 0.0",
    "2 ** 64 / 3",
    "10 ^ 20 / 10 ^ 10",
    "3 ^ 100",
    "-(2) ^ 2",
    "0 ^ 0",
    "0.0 ** 0",
    "2.5 ^ 0.0",
    "1 ^ 2.5",
    "0 ^ 2.0",
    "[5]",
    "[c]",
    "[5] + 1",
    # errors in both
    "[1, 2]",
    "[2.5]",
    "[]",
    "[ab]",
    "1 / 0",
    "1 / 0.0",
    "0 ^ -1",
    "5 mod 0",
    "sqrt(-1)",
    "asin(2)",
    "foo + 1",
    "Y + 1",
    "10.0 ** 400",
    "1.0e308 * 10",
    "2.0 ^ 5000",
]


def test_arithmetic_agrees_with_swi_prolog(tmp_path):
    """Each operator and function gives SWI-Prolog's value and type, or an error where SWI raises one."""
    program = "v(X, Y) :- Y = Y, X is 0.\n"  # Y is always left unbound
    queries = [(f"(R is {expr})", ["R"]) for expr in ARITHMETIC]
    agree([program], [queries], tmp_path)


COMPARISONS = [
    "1 < 2.0",
    "1 =:= 1.0",
    "2 =\\= 2",
    "0.1 + 0.2 =:= 0.3",
    "-0.0 =:= 0.0",
    "X < 1",
    "a < 1",
    "3 >= 3",
]


def test_comparisons_agree_with_swi_prolog(tmp_path):
    """Comparisons evaluate both sides as SWI-Prolog does, and fail, succeed or raise as it does."""
    agree(["c.\n"], [[(goal, []) for goal in COMPARISONS]], tmp_path)


def test_unification_and_negation_agree_with_swi_prolog(tmp_path):
    r"""Unification (no occurs check), \= and \+ on partly bound terms give SWI-Prolog's answers."""
    program = "p(1).\np(2.0).\np(a).\np([a | T]) :- T = [b].\np((x, y)).\nq(X) :- \\+ p(X).\n"
    queries = [
        ("p(X)", ["X"]),
        ("p(X), X = [H | T]", ["X", "H", "T"]),
        ("X = f(Y, Z), Y = Z, Z = g(W)", ["X", "W"]),
        ("X = f(Y), \\+ X = f(a)", ["X"]),
        ("f(X, b) \\= f(a, Y)", ["X", "Y"]),
        ("q(3)", []),
        ("q(X)", ["X"]),
        ("(X = 1 ; X = 2 ; X = a), \\+ X = 2", ["X"]),
        ("X = -(1), Y is X, Z = - 1, W = -(a)", ["X", "Y", "Z", "W"]),
        ("X = +(1, 2), Y is X, Z = mod(7, 2), V is Z", ["X", "Y", "Z", "V"]),
    ]
    agree([program], [queries], tmp_path)


# -- fluents: the seed's assign, was and val ----------------------------------------

REFERENCE = Path(__file__).with_name("fluents_reference.pl")
TICKS = 50


FLUENT_TESTS = ["<", ">=", "=:=", "=\\="]


@st.composite
def fluent_programs(draw: st.DrawFn) -> str:  # noqa: C901, PLR0912 - one branch per kind of literal
    """A whole-system program: fluents f0.. whose assignments at T read earlier fluents at T.

    ``f_i`` reads ``f_j`` at the same tick (``val``, ``assign``, or a helper
    predicate ``h_j`` that reads it) only for ``j < i``, so nothing depends on
    itself at its own tick; ``was`` and ``val`` before the tick read any fluent.
    Every variable is bound before arithmetic uses it.
    """
    n = draw(st.integers(min_value=1, max_value=4))
    clauses = [f"h{j}(X, T) :- val(f{j}, Y, T), X is (Y * 2 + 1) mod 7." for j in range(n)]
    for i in range(n):
        if draw(st.booleans()) or i == 0:
            clauses.append(f"assign(f{i}, {draw(st.integers(min_value=0, max_value=6))}, 0).")
        for _ in range(draw(st.integers(min_value=1, max_value=3))):
            bound: list[str] = []
            body = ["T > 0"]
            for _ in range(draw(st.integers(min_value=1, max_value=4))):
                x = f"X{len(bound)}"
                earlier = draw(st.integers(min_value=0, max_value=i - 1)) if i else None
                anyone = draw(st.integers(min_value=0, max_value=n - 1))
                kinds = ["was", "past", "every"]
                if earlier is not None:
                    kinds += ["val", "val", "assign", "helper", "not"]
                if bound:
                    kinds += ["compare"]
                kind = draw(st.sampled_from(kinds))
                if kind == "val":
                    body.append(f"val(f{earlier}, {x}, T)")
                elif kind == "assign":
                    body.append(f"assign(f{earlier}, {x}, T)")
                elif kind == "helper":
                    body.append(f"h{earlier}({x}, T)")
                elif kind == "not":
                    body.append(f"\\+ val(f{earlier}, {draw(st.integers(min_value=0, max_value=6))}, T)")
                    continue
                elif kind == "was":
                    body.append(f"was(f{anyone}, {x}, _, T)")
                elif kind == "past":
                    body.append(f"T0 is T - 1, val(f{anyone}, {x}, T0)")
                elif kind == "every":
                    body.append(f"T mod {draw(st.integers(min_value=2, max_value=5))} =:= 0")
                    continue
                else:
                    a, b = draw(st.sampled_from(bound)), draw(st.sampled_from([*bound, "3"]))
                    body.append(f"{a} {draw(st.sampled_from(FLUENT_TESTS))} {b}")
                    continue
                bound.append(x)
            total = " + ".join([*bound, str(draw(st.integers(min_value=0, max_value=6)))])
            body.append(f"V is ({total}) mod 7")
            clauses.append(f"assign(f{i}, V, T) :- {', '.join(body)}.")
    return "\n".join(clauses) + "\n"


def reference_history(tmp: Path, programs: list[str]) -> list[dict[tuple[int, str], list[str]]]:
    """Each program's assignments per (tick, fluent), from the reference meta-interpreter."""
    lines = [f":- use_module({format_term(Atom(str(REFERENCE)))})."]
    for i, program in enumerate(programs):
        path = tmp / f"f{i}.pl"
        path.write_text(program)
        lines.append(f":- m{i}:load_files({format_term(Atom(str(path)))}, [silent(true)]).")
        lines.append(f":- writeln(program), run(m{i}, {TICKS}).")
    driver = tmp / "fluents.pl"
    driver.write_text("\n".join(lines) + "\n:- halt.\n")
    assert SWIPL is not None
    command = [SWIPL, "-q", str(driver)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)  # noqa: S603 - swipl and a file written here
    histories: list[dict[tuple[int, str], list[str]]] = []
    for line in done.stdout.splitlines():
        if line == "program":
            histories.append({})
            continue
        term = parse_term(line)
        assert isinstance(term, Compound), line
        tick, fluent, values = term.args
        assert isinstance(tick, int) and isinstance(fluent, Atom), line
        histories[-1][tick, fluent.name] = sorted(format_term(v) for v in _items(values))
    assert len(histories) == len(programs), done.stderr[-3000:]
    return histories


def engine_history(program: str) -> dict[tuple[int, str], list[str]]:
    """The engine's assignments per (tick, fluent), running the program for the same ticks."""
    engine = Engine(parse_program(program, "f.pl"))
    for t in range(1, TICKS + 1):
        engine.begin_tick(t)
        engine.derive_assignments()
    out: dict[tuple[int, str], list[str]] = {}
    for fluent in engine.fluents.fluents():
        for t, value in engine.fluents.assignments(fluent):
            out.setdefault((t, str(fluent)), []).append(format_term(to_term(value)))
    return {k: sorted(v) for k, v in out.items()}


@settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(batch=st.lists(fluent_programs(), min_size=1, max_size=6))
def test_fluents_agree_with_the_reference_meta_interpreter(batch, tmp_path):
    """Random whole-system programs assign the same values at every tick for 50 ticks as the reference."""
    for program, theirs in zip(batch, reference_history(tmp_path, batch), strict=True):
        assert engine_history(program) == theirs, program


def test_the_reference_meta_interpreter_follows_the_seed(tmp_path):
    """The reference itself: val reads the tick's own assignment, was the latest one before the tick."""
    program = (
        "assign(a, 1, 0).\n"
        "assign(a, V, T) :- T > 0, was(a, X, _, T), V is X + 1.\n"
        "assign(b, V, T) :- T > 0, val(a, X, T), V is X * 10.\n"
        "assign(c, V, T) :- T > 0, was(b, V, T1, T), T1 >= 0.\n"
    )
    (history,) = reference_history(tmp_path, [program])
    assert history[0, "a"] == ["1"]
    assert history[3, "a"] == ["4"]
    assert history[3, "b"] == ["40"]  # a's value at 3 itself
    assert history[3, "c"] == ["30"]  # b's latest value before 3
    assert (1, "c") not in history  # b was never assigned before 1
