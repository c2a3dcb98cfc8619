"""The solver's own term representation, and the operations on it, none recursive.

- an atom is a Python ``str``; a number is an ``int`` or a ``float``;
- a compound term is a tuple ``(functor, arg1, ..., argN)``; a list is
  ``('.', Head, Tail)`` ending in ``'[]'``;
- a variable is a :class:`Ref`, bound by setting ``ref`` and recorded on a
  trail (a list) so that backtracking can unbind it.

The public :mod:`situated.rules.terms` classes are converted at the edges.
Every walk over a term uses an explicit stack, so a list of 100,000 items
or a term nested 100,000 deep costs no Python recursion; Python's own ``==``
and ``hash`` (recursive in C) are never applied to a whole term.
"""

from __future__ import annotations

from typing import Any

from situated.rules.errors import RuleRuntimeError
from situated.rules.terms import NIL, TUPLE, Atom, Compound, Term, Var

MAX_TERM_NODES = 1_000_000
"""A term copied, converted or printed with more nodes written out than this is an error.

A term that shares its parts (``X1 = f(X0, X0), X2 = f(X1, X1), ...``) may
have 2 ** n nodes written out; unifying and testing it walk each part once,
but an answer is written out in full.
"""


def _too_large() -> RuleRuntimeError:
    message = f"a term of more than {MAX_TERM_NODES:,} nodes written out: too large to copy or print"
    return RuleRuntimeError("<query>", 1, 1, message)


__all__ = [
    "CONS",
    "EMPTY",
    "CyclicTermError",
    "Ref",
    "deref",
    "from_python",
    "from_surface",
    "index_key",
    "is_ground",
    "resolve",
    "same",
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
        """``_G`` and a number, whether bound or not (a bound one may be deep)."""
        return f"_G{id(self) % 100000}"


def deref(t: Any) -> Any:
    """Follow bindings to an unbound :class:`Ref` or a non-variable term."""
    while type(t) is Ref:
        r = t.ref
        if r is None:
            return t
        t = r
    return t


def unify(a: Any, b: Any, trail: Trail) -> bool:  # noqa: C901, PLR0912 - one case per pair of kinds of term
    """Unify two terms, recording new bindings on ``trail``; no occurs check, like Prolog.

    Numbers unify only with numbers of the same type: ``1 = 1.0`` fails. On
    failure some bindings may have been made: the caller undoes them. Cyclic
    terms (``X = f(X)`` makes one) unify too: a pair of compound terms reached
    through variables is compared once.
    """
    stack = [(a, b)]
    pop, push = stack.pop, stack.append
    seen: set[tuple[int, int]] | None = None
    while stack:
        a, b = pop()
        through = False  # whether a variable was followed, so that the pair may recur
        while type(a) is Ref and a.ref is not None:
            a, through = a.ref, True
        while type(b) is Ref and b.ref is not None:
            b, through = b.ref, True
        if a is b:
            continue
        ta, tb = type(a), type(b)
        if ta is Ref:
            a.ref = b
            trail.append(a)
        elif tb is Ref:
            b.ref = a
            trail.append(b)
        elif ta is not tuple:
            if ta is not tb or a != b:
                return False
        elif tb is not tuple or len(a) != len(b) or a[0] != b[0]:
            return False
        else:
            # Pairs reached through variables, or sharing parts, are compared once.
            if through or len(a) > 2:
                seen = seen if seen is not None else set()
                pair = (id(a), id(b))
                if pair in seen:
                    continue
                seen.add(pair)
            for i in range(len(a) - 1, 0, -1):  # the first argument first, as Prolog does
                push((a[i], b[i]))
    return True


def undo(trail: Trail, mark: int) -> None:
    """Unbind the variables bound since the trail had length ``mark``."""
    while len(trail) > mark:
        trail.pop().ref = None


class CyclicTermError(ValueError):
    """A term contains itself (through a variable bound to a term containing it): it has no finite form."""


def _rebuild(t: Any) -> Any:  # noqa: C901 - one state of the walk a branch, and the size limit
    """``t`` with every bound variable replaced by its value; unchanged parts are shared."""
    # Post-order over an explicit stack of (term, state): 0 visit it, 1 build it from `out`,
    # 2 leave the variables followed to it. `active` holds the variables being expanded:
    # meeting one again inside its own value is a cycle.
    out: list[Any] = []
    active: set[int] = set()
    stack: list[tuple[Any, int]] = [(t, 0)]
    budget = MAX_TERM_NODES
    while stack:
        t, state = stack.pop()
        if state == 1:
            n = len(t) - 1
            args = out[len(out) - n :]
            del out[len(out) - n :]
            changed = False
            for x, y in zip(args, t[1:], strict=True):
                if x is not y:
                    changed = True
                    break
            out.append((t[0], *args) if changed else t)
            continue
        if state == 2:
            active.difference_update(t)
            continue
        followed = []
        while type(t) is Ref and t.ref is not None:
            if id(t) in active:
                raise CyclicTermError("a cyclic term (a variable bound to a term that contains it)")
            followed.append(id(t))
            t = t.ref
        if type(t) is tuple:
            budget -= len(t)
            if budget < 0:
                raise _too_large()
            if followed:
                active.update(followed)
                stack.append((followed, 2))
            stack.append((t, 1))
            stack.extend((a, 0) for a in reversed(t[1:]))
        else:
            out.append(t)
    return out[0]


def resolve(t: Any) -> Any:
    """``t`` with every bound variable replaced by its value (unbound ones stay).

    Raises :class:`CyclicTermError` for a cyclic term.
    """
    t = deref(t)
    if type(t) is not tuple:
        return t
    return _rebuild(t)


def is_ground(t: Any) -> bool:
    """Whether ``t`` contains no unbound variable."""
    stack = [t]
    # Variables followed and compound terms walked, each once: a cyclic term ends, and one
    # sharing its parts (X1 = f(X0, X0), X2 = f(X1, X1), ...) takes a step a part, not a path.
    seen: set[int] = set()
    while stack:
        t = stack.pop()
        while type(t) is Ref:
            if id(t) in seen:
                t = None
                break
            seen.add(id(t))
            t = t.ref
            if t is None:
                return False
        if type(t) is tuple and id(t) not in seen:
            seen.add(id(t))
            stack.extend(t[1:])
    return True


def same(a: Any, b: Any) -> bool:
    """Whether two ground terms are the same term (``1`` and ``1.0`` are not)."""
    stack = [(a, b)]
    seen: set[tuple[int, int]] = set()  # pairs of compound terms compared: shared parts once
    while stack:
        a, b = stack.pop()
        if a is b:
            continue
        ta = type(a)
        if ta is not type(b):
            return False
        if ta is tuple:
            if len(a) != len(b):
                return False
            pair = (id(a), id(b))
            if pair in seen:
                continue
            seen.add(pair)
            stack.extend(zip(a, b, strict=True))
        elif a != b:
            return False
    return True


def index_key(t: Any) -> Any:
    """The first-argument index key of a non-variable term; equal keys may unify.

    An atom or an integer is its own key, a float ``(None, value)`` (``1`` and
    ``1.0`` never unify), a compound term ``(functor, arity + 1)``.
    """
    tt = type(t)
    if tt is str or tt is int:
        return t
    if tt is tuple:
        return (t[0], len(t))
    return (None, t)


# -- conversions -------------------------------------------------------------


def from_surface(term: Term, variables: dict[str, Ref] | None = None) -> Any:
    """The runtime form of a public term; variables map to Refs shared by name."""
    out: list[Any] = []
    stack: list[tuple[Term, bool]] = [(term, False)]
    while stack:
        t, done = stack.pop()
        if done:
            assert isinstance(t, Compound)  # noqa: S101 - only compounds are revisited
            n = len(t.args)
            args = out[len(out) - n :]
            del out[len(out) - n :]
            out.append((t.functor, *args))
        elif isinstance(t, Compound):
            stack.append((t, True))
            stack.extend((a, False) for a in reversed(t.args))
        elif isinstance(t, Atom):
            out.append(t.name)
        elif isinstance(t, Var):
            if variables is None:
                raise ValueError(f"the term is not ground: variable {t.name}")
            if t.name == "_":
                out.append(Ref())
                continue
            ref = variables.get(t.name)
            if ref is None:
                ref = variables[t.name] = Ref()
            out.append(ref)
        else:
            out.append(t)
    return out[0]


def to_surface(t: Any) -> Term:
    """The public term for a runtime term; unbound variables become ``Var('_G…')``."""
    out: list[Any] = []
    stack: list[tuple[Any, bool]] = [(t, False)]
    budget = MAX_TERM_NODES
    while stack:
        t, done = stack.pop()
        if done:
            n = len(t) - 1
            args = out[len(out) - n :]
            del out[len(out) - n :]
            out.append(Compound(t[0], tuple(args)))
            continue
        t = deref(t)
        tt = type(t)
        if tt is tuple:
            budget -= len(t)
            if budget < 0:
                raise _too_large()
            stack.append((t, True))
            stack.extend((a, False) for a in reversed(t[1:]))
        elif tt is str:
            out.append(Atom(t))
        elif tt is Ref:
            out.append(Var(repr(t)))
        else:
            out.append(t)
    return out[0]  # type: ignore[no-any-return]


def from_python(value: object) -> Any:  # noqa: C901, PLR0912 - one case per kind of value
    """The runtime term of a Python value, as :func:`situated.rules.terms.to_term` would make it."""
    tv = type(value)
    if tv is str or tv is int or tv is float:
        return value
    out: list[Any] = []
    # Entries: (value, None) to convert, or (kind, count) to assemble from `out`.
    stack: list[tuple[Any, Any]] = [(value, None)]
    while stack:
        v, kind = stack.pop()
        if kind is not None:
            n = v
            items = out[len(out) - n :]
            del out[len(out) - n :]
            if kind == "tuple":
                out.append((TUPLE, *items))
            else:
                term: Any = EMPTY
                for item in reversed(items):
                    term = (CONS, item, term)
                out.append(term)
            continue
        tv = type(v)
        if tv is str or tv is int or tv is float:
            out.append(v)
        elif isinstance(v, tuple):
            if len(v) < 2:
                raise TypeError(f"a tuple term needs two or more items, got {v!r}")
            stack.append((len(v), "tuple"))
            stack.extend((x, None) for x in reversed(v))
        elif tv is list:
            stack.append((len(v), "list"))
            stack.extend((x, None) for x in reversed(v))
        elif isinstance(v, Atom | Compound | Var):
            out.append(from_surface(v, {}))
        elif isinstance(v, bool):
            raise TypeError("a bool is not a term; use the atoms true and false, or on and off")
        elif isinstance(v, int | float | str):
            out.append(v)
        else:
            raise TypeError(f"cannot make a term of {type(v).__name__} {v!r}")
    return out[0]


def _list_items(t: Any) -> list[Any] | None:
    """The items of a proper list term, or ``None``."""
    items = []
    t = deref(t)
    while type(t) is tuple and len(t) == 3 and t[0] == CONS:
        items.append(t[1])
        t = deref(t[2])
    return items if t == EMPTY else None


def to_python(t: Any) -> object:
    """The Python value of a runtime term, as :func:`situated.rules.terms.from_term` gives it.

    Tuple terms become tuples and proper lists lists; other compound terms
    become public terms. Unbound variables become ``Var`` terms rather than
    raising: an answer may leave a variable free.
    """
    t = deref(t)
    tt = type(t)
    if tt is float or tt is int:
        return t
    if tt is str:
        return [] if t == EMPTY else t
    t = resolve(t)  # no bound variables left, and a cyclic term is refused
    out: list[Any] = []
    stack: list[tuple[Any, Any]] = [(t, None)]
    budget = MAX_TERM_NODES
    while stack:
        t, kind = stack.pop()
        if kind is not None:
            done = out[len(out) - t :]
            del out[len(out) - t :]
            out.append(tuple(done) if kind == "tuple" else done)
            continue
        t = deref(t)
        tt = type(t)
        if tt is str:
            out.append([] if t == EMPTY else t)
        elif tt is tuple:
            items: Any = t[1:] if t[0] == TUPLE and len(t) >= 3 else _list_items(t) if t[0] == CONS else None
            if items is None:
                out.append(to_surface(t))
            else:
                budget -= len(items)
                if budget < 0:
                    raise _too_large()
                stack.append((len(items), "tuple" if t[0] == TUPLE else "list"))
                stack.extend((x, None) for x in reversed(items))
        elif tt is Ref:
            out.append(Var(repr(t)))
        else:
            out.append(t)
    return out[0]


assert NIL.name == EMPTY  # noqa: S101 - the two modules must agree on the empty list
