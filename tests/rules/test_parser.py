"""The parser: the seed's notation and Prolog's, printing back, precedence, error positions."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from term_strategies import terms

from situated.rules import RuleSyntaxError, parse_program, parse_query, parse_term
from situated.rules.terms import NIL, Atom, Call, Compound, Conj, DeclKind, Disj, Not, Var, make_list


@settings(deadline=None)  # a loaded machine must not fail it
@given(terms())
def test_terms_round_trip(term):
    """Printing any term and parsing it again gives the same term."""
    assert parse_term(str(term)) == term


@settings(deadline=None)
@given(terms())
def test_clauses_round_trip(body):
    """A clause prints as source that parses back to the same clause."""
    program = parse_program(f"p(X) <- q({body}), \\+ r ; s.")
    again = parse_program(str(program))
    assert again == program


def test_seed_and_prolog_notation_agree():
    """``<-`` with ``∧`` or ``&`` and ``:-`` with ``,`` read as the same clause."""
    texts = [
        "steer(D, T) <- whisker_sensor(off, T) ∧ goal_is(D, T).",
        "steer(D, T) <- whisker_sensor(off, T) & goal_is(D, T).",
        "steer(D, T) :- whisker_sensor(off, T), goal_is(D, T).",
        "steer(D, T) ← whisker_sensor(off, T), goal_is(D, T).",
    ]
    clauses = {parse_program(t).clauses[0] for t in texts}
    assert len(clauses) == 1


def test_negation_disjunction_and_facts():
    r"""``~`` and ``\+`` negate, ``;`` is or, and ``fact <- true.`` is a fact."""
    (a, b, c) = parse_program("a <- ~ p ; \\+ q.\nb <- true.\nc.").clauses
    assert a.body == Disj((Not(Call(Atom("p"))), Not(Call(Atom("q")))))
    assert b.is_fact
    assert c.is_fact


def test_comments_are_ignored():
    """``%`` line comments and ``/* */`` blocks are skipped."""
    program = parse_program("% a comment\na. /* block\ncomment */ b. % trailing\n")
    assert [str(c) for c in program.clauses] == ["a.", "b."]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1 + 2 * 3", "+(1, *(2, 3))"),
        ("1 - 2 - 3", "-(-(1, 2), 3)"),
        ("2 ^ 3 ^ 2", "^(2, ^(3, 2))"),
        ("-2 ^ 2", "^(-2, 2)"),
        ("- 2 ^ 2", "-(^(2, 2))"),
        ("- 1", "-(1)"),
        ("-(1)", "-(1)"),
        ("-(1, 2)", "-(1, 2)"),
        ("a-(1)", "-(a, 1)"),
        ("+(1, 2) * 3", "*(+(1, 2), 3)"),
        ("a * b mod c", "mod(*(a, b), c)"),
        ("(G - C + 540) mod 360 - 180 > 11", ">(-(mod(+(-(G, C), 540), 360), 180), 11)"),
        ("X is Y + 1", "is(X, +(Y, 1))"),
        ("x - -1", "-(x, -1)"),
    ],
)
def test_operator_precedence(text, expected):
    """Operators bind as in Prolog: ^ tighter than * / mod, tighter than + -, then comparisons.

    As in SWI-Prolog, "-" directly before a digit makes a negative number, and an
    operator directly before "(" is a functor.
    """

    def canonical(t):
        if isinstance(t, Compound):
            return f"{t.functor}({', '.join(canonical(a) for a in t.args)})"
        return str(t)

    assert canonical(parse_term(text)) == expected


def test_lists_tuples_and_underscored_names():
    """Lists with tails, tuples and the seed's underscored names all parse."""
    term = parse_term("assign(goal_pos, [goto(Loc)|R], (X0, Y0), Goal_Coords)")
    assert isinstance(term, Compound)
    assert term.args[1] == make_list([Compound("goto", (Var("Loc"),))], Var("R"))
    assert term.args[2] == Compound(",", (Var("X0"), Var("Y0")))
    assert term.args[3] == Var("Goal_Coords")
    assert parse_term("[]") == NIL


def test_numbers():
    """Integers and floats (with exponents) are numbers of the right type."""
    assert parse_term("[3, 3.0, 1e3, 2.5e-1]") == make_list([3, 3.0, 1000.0, 0.25])


def test_declarations():
    """``:- input``, ``:- output`` and ``:- external`` list predicates (name/arity) and fluents."""
    program = parse_program(":- input whisker_sensor/2, compass.\n:- output steer/2.\n:- external at/2.")
    got = [(d.kind, d.name, d.arity) for d in program.declarations]
    assert got == [
        (DeclKind.INPUT, "whisker_sensor", 2),
        (DeclKind.INPUT, "compass", None),
        (DeclKind.OUTPUT, "steer", 2),
        (DeclKind.EXTERNAL, "at", 2),
    ]


def test_positions_on_clauses_and_goals():
    """Each clause and goal records the file, line and column where it starts."""
    (clause,) = parse_program("\n  p(X) <-\n     q(X),\n     r.", source="f.pl").clauses
    assert (clause.source, clause.line, clause.column) == ("f.pl", 2, 3)
    assert isinstance(clause.body, Conj)
    assert [(g.line, g.column) for g in clause.body.goals] == [(3, 6), (4, 6)]


@pytest.mark.parametrize(
    ("text", "where", "fragment"),
    [
        ("p(a", "f.pl:1:4:", "end of input"),
        ("p(a) q.", "f.pl:1:6:", "at 'q': expected one of '.', '<-' or ':-'"),
        ("p <- q\n  r.", "f.pl:2:3:", "at 'r'"),
        ("p(@).", "f.pl:1:3:", "at '@'"),
        (":- inputs p/1.", "f.pl:1:4:", "unknown declaration 'inputs'"),
        (":- input 3.", "f.pl:1:10:", "expected name/arity"),
        ("p <- 3.", "f.pl:1:6:", "a number is not a goal"),
    ],
)
def test_syntax_errors_say_where_and_what(text, where, fragment):
    """A syntax error is one line: file:line:column, the offending text and what was expected."""
    with pytest.raises(RuleSyntaxError) as info:
        parse_program(text, source="f.pl")
    message = str(info.value)
    assert message.startswith(where)
    assert fragment in message
    assert "\n" not in message


def test_query():
    """A query is a goal, with or without the final full stop."""
    assert parse_query("steer(D, T)") == parse_query("steer(D, T).") == Call(parse_term("steer(D, T)"))  # type: ignore[arg-type]
