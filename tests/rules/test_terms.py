"""Terms and Python values: to_term, from_term, and the printed form."""

from __future__ import annotations

import pytest
from hypothesis import given
from term_strategies import python_values

from situated.rules.terms import NIL, Atom, Compound, Var, from_term, make_list, to_term


@given(python_values())
def test_python_values_round_trip(value):
    """from_term(to_term(v)) gives v back for atoms, numbers, tuples and lists."""
    assert from_term(to_term(value)) == value


def test_conversions():
    """Strings are atoms, tuples are tuple terms, lists are '.'/2 chains ending in []."""
    assert to_term("o109") == Atom("o109")
    assert to_term((3.0, 4.5)) == Compound(",", (3.0, 4.5))
    assert to_term(["a"]) == Compound(".", (Atom("a"), NIL))
    assert from_term(make_list([Compound("goto", (Atom("o109"),))])) == [Compound("goto", (Atom("o109"),))]


def test_bool_and_non_ground_are_refused():
    """A bool is not silently a number, and a term with a variable has no Python value."""
    with pytest.raises(TypeError):
        to_term(True)
    with pytest.raises(ValueError, match="not ground"):
        from_term(Compound("f", (Var("X"),)))


def test_printing_quotes_where_needed():
    """Atoms that are not plain names are quoted, operators are printed infix."""
    assert str(Atom("hello world")) == "'hello world'"
    assert str(Atom("is")) == "'is'"
    assert str(to_term([1, (2, "x")])) == "[1, (2, x)]"
    assert str(Compound("-", (Compound("-", (1, 2)), Compound("-", (3, 4))))) == "1 - 2 - (3 - 4)"
