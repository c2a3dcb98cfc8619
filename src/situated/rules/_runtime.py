"""The solver's own term representation, chosen for speed.

- an atom is a Python ``str``; a number is an ``int`` or a ``float``;
- a compound term is a tuple ``(functor, arg1, ..., argN)``;
- a variable is a :class:`Ref`, bound by setting ``ref`` and recorded on a
  trail (a list) so that backtracking can unbind it.

The public :mod:`situated.rules.terms` classes are converted at the edges.
"""

from __future__ import annotations

from typing import Any

from situated.rules.terms import NIL, TUPLE, Atom, Compound, Term, Var

__all__ = [
    "CONS",
    "Ref",
    "deref",
    "from_python",
    "from_surface",
    "identical",
    "index_key",
    "is_ground",
    "resolve",
    "to_python",
    "to_surface",
    "undo",
    "unify",
]

CONS = "."
EMPTY = "[]"

Trail = list["Ref"]


class Ref:
    """An unbound variable (``ref is None``) or a binding to a term."""

    __slots__ = ("ref",)

    def __init__(self) -> None:
        """A fresh unbound variable."""
        self.ref: Any = None

    def __repr__(self) -> str:
        """``_G`` and the object's id, or what it is bound to."""
        return f"_G{id(self) % 100000}" if self.ref is None else repr(self.ref)


def deref(t: Any) -> Any:
    """Follow bindings to an unbound :class:`Ref` or a non-variable term."""
    while type(t) is Ref:
        r = t.ref
        if r is None:
            return t
        t = r
    return t


def unify(a: Any, b: Any, trail: Trail) -> bool:  # noqa: C901 - a compiler of specialised closures branches on every case
    """Unify two terms, recording new bindings on ``trail``; no occurs check, like Prolog.

    Numbers unify only with numbers of the same type: ``1 = 1.0`` fails.
    """
    while True:
        while type(a) is Ref:
            r = a.ref
            if r is None:
                break
            a = r
        while type(b) is Ref:
            r = b.ref
            if r is None:
                break
            b = r
        if a is b:
            return True
        ta = type(a)
        if ta is Ref:
            a.ref = b
            trail.append(a)
            return True
        tb = type(b)
        if tb is Ref:
            b.ref = a
            trail.append(b)
            return True
        if ta is not tuple:
            return ta is tb and a == b
        n = len(a)
        if tb is not tuple or len(b) != n or a[0] != b[0]:
            return False
        for i in range(1, n - 1):
            if not unify(a[i], b[i], trail):
                return False
        # The last argument is a loop, not a call: long lists recurse no deeper.
        a = a[n - 1]
        b = b[n - 1]


def undo(trail: Trail, mark: int) -> None:
    """Unbind the variables bound since the trail had length ``mark``."""
    while len(trail) > mark:
        trail.pop().ref = None


def resolve(t: Any) -> Any:
    """``t`` with every bound variable replaced by its value (unbound ones stay)."""
    t = deref(t)
    if type(t) is not tuple:
        return t
    args = [resolve(a) for a in t[1:]]
    if all(x is y for x, y in zip(args, t[1:], strict=True)):
        return t
    return (t[0], *args)


def is_ground(t: Any) -> bool:
    """Whether ``t`` contains no unbound variable."""
    t = deref(t)
    if type(t) is Ref:
        return False
    if type(t) is tuple:
        return all(is_ground(a) for a in t[1:])
    return True


def identical(a: Any, b: Any) -> bool:
    """Whether two ground terms are the same term (``1`` and ``1.0`` are not)."""
    if type(a) is not type(b):
        return False
    if type(a) is tuple:
        return len(a) == len(b) and all(identical(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def index_key(t: Any) -> Any:
    """The first-argument index key of a non-variable term; equal keys may unify."""
    tt = type(t)
    if tt is str:
        return t
    if tt is tuple:
        return (t[0], len(t))
    # Numbers are tagged: 1 and 1.0 are different keys (and different terms).
    return (tt is float, t)


# -- conversions -------------------------------------------------------------


def from_surface(term: Term, variables: dict[str, Ref] | None = None) -> Any:
    """The runtime form of a public term; variables map to Refs shared by name."""
    if isinstance(term, Atom):
        return term.name
    if isinstance(term, Compound):
        return (term.functor, *(from_surface(a, variables) for a in term.args))
    if isinstance(term, Var):
        if variables is None:
            raise ValueError(f"the term is not ground: variable {term.name}")
        if term.name == "_":
            return Ref()
        ref = variables.get(term.name)
        if ref is None:
            ref = variables[term.name] = Ref()
        return ref
    return term


def to_surface(t: Any) -> Term:
    """The public term for a runtime term; unbound variables become ``Var('_G…')``."""
    t = deref(t)
    tt = type(t)
    if tt is str:
        return Atom(t)
    if tt is tuple:
        return Compound(t[0], tuple(to_surface(a) for a in t[1:]))
    if tt is Ref:
        return Var(repr(t))
    return t  # type: ignore[no-any-return]


def from_python(value: object) -> Any:
    """The runtime term of a Python value, as :func:`situated.rules.terms.to_term` would make it."""
    tv = type(value)
    if tv is str:
        return value
    if tv is int or tv is float:
        return value
    if isinstance(value, tuple):
        items = value
        if len(items) < 2:
            raise TypeError(f"a tuple term needs two or more items, got {value!r}")
        return (TUPLE, *(from_python(v) for v in items))
    if tv is list:
        out: Any = EMPTY
        for v in reversed(value):  # type: ignore[call-overload]
            out = (CONS, from_python(v), out)
        return out
    if isinstance(value, Atom | Compound | Var):
        return from_surface(value, {})
    if isinstance(value, bool):
        raise TypeError("a bool is not a term; use the atoms true and false, or on and off")
    if isinstance(value, int | float | str):
        return value
    raise TypeError(f"cannot make a term of {type(value).__name__} {value!r}")


def to_python(t: Any) -> object:
    """The Python value of a runtime term, as :func:`situated.rules.terms.from_term` gives it.

    Unbound variables become ``Var`` terms rather than raising: an answer may
    leave a variable free.
    """
    t = deref(t)
    tt = type(t)
    if tt is str:
        return [] if t == EMPTY else t
    if tt is tuple:
        f = t[0]
        if f == TUPLE and len(t) >= 3:
            return tuple(to_python(a) for a in t[1:])
        if f == CONS and len(t) == 3:
            items: list[object] = []
            rest = t
            while type(rest) is tuple and len(rest) == 3 and rest[0] == CONS:
                items.append(to_python(rest[1]))
                rest = deref(rest[2])
            if rest == EMPTY:
                return items
        return to_surface(t)
    if tt is Ref:
        return Var(repr(t))
    return t


assert NIL.name == EMPTY  # noqa: S101 - the two modules must agree on the empty list
