"""Hypothesis strategies for rule-language terms.

Not named strategies.py: tests/strategies.py already has that module name.
"""

from __future__ import annotations

from hypothesis import strategies as st

from situated.rules.terms import Atom, Compound, Term, Var, make_list, make_tuple

NAMES = st.from_regex(r"[a-z][a-z0-9_]{0,6}", fullmatch=True)
QUOTED = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=6)
VARS = st.from_regex(r"[A-Z_][A-Za-z0-9_]{0,5}", fullmatch=True).map(Var)
ATOMS = st.one_of(NAMES, QUOTED).map(Atom)
NUMBERS = st.one_of(
    st.integers(min_value=-(10**12), max_value=10**12),
    st.floats(allow_nan=False, allow_infinity=False),
)
OPERATORS = ("+", "-", "*", "/", "mod", "^", "**", "=", "\\=", "<", ">", "=<", ">=", "=:=", "=\\=", "is")


def terms(*, ground: bool = False) -> st.SearchStrategy[Term]:
    """Any term: atoms, numbers, variables (unless ground), compounds, lists, tuples, operators."""
    leaves = st.one_of(ATOMS, NUMBERS) if ground else st.one_of(ATOMS, NUMBERS, VARS)

    def extend(inner: st.SearchStrategy[Term]) -> st.SearchStrategy[Term]:
        return st.one_of(
            st.builds(lambda f, a: Compound(f, tuple(a)), NAMES, st.lists(inner, min_size=1, max_size=3)),
            st.lists(inner, max_size=3).map(make_list),
            st.lists(inner, min_size=2, max_size=3).map(lambda xs: make_tuple(tuple(xs))),
            st.builds(lambda f, a, b: Compound(f, (a, b)), st.sampled_from(OPERATORS), inner, inner),
            st.builds(lambda a: Compound("-", (a,)), inner),
        )

    return st.recursive(leaves, extend, max_leaves=8)


def python_values() -> st.SearchStrategy[object]:
    """Python values that :func:`to_term` accepts and :func:`from_term` gives back."""
    leaves = st.one_of(
        NAMES.filter(lambda s: s != "[]"),
        st.integers(),
        st.floats(allow_nan=False),
    )
    return st.recursive(
        leaves,
        lambda inner: st.one_of(
            st.lists(inner, max_size=3),
            st.lists(inner, min_size=2, max_size=3).map(tuple),
        ),
        max_leaves=8,
    )
