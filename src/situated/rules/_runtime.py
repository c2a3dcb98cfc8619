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
    "CyclicTermError",
    "Ref",
    "Slot",
    "deref",
    "from_python",
    "from_surface",
    "identical",
    "index_key",
    "instantiate",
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


# After this many compound pairs in one unification, pairs already met are
# remembered: only a cyclic term (a variable bound to a term containing
# itself, which unification without the occurs check can make) gets there
# without being very large, and remembering makes unifying it finish.
_MEMO_AFTER = 10_000


class CyclicTermError(ValueError):
    """A term contains itself (``X = f(X)``), so it has no finite form."""

    def __init__(self) -> None:
        """The one message for every cyclic term."""
        super().__init__("a cyclic term (a variable bound to a term containing it) has no finite value")


def unify(a: Any, b: Any, trail: Trail) -> bool:
    """Unify two terms, recording new bindings on ``trail``; no occurs check, like Prolog.

    Numbers unify only with numbers of the same type: ``1 = 1.0`` fails.
    Arguments wait on a list, not on Python's stack, so terms of any depth
    unify; cyclic terms unify as rational trees (as in SWI-Prolog).
    """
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
    if type(b) is Ref:
        b.ref = a
        trail.append(b)
        return True
    if ta is not tuple:
        return ta is type(b) and a == b
    return _unify_compound(a, b, trail)


def _unify_compound(a: Any, b: Any, trail: Trail) -> bool:  # noqa: C901, PLR0912 - unify's loop, inlined
    stack: list[Any] = []
    pairs = 0
    seen: set[tuple[int, int]] | None = None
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
        if a is not b:
            ta = type(a)
            if ta is Ref:
                a.ref = b
                trail.append(a)
            elif type(b) is Ref:
                b.ref = a
                trail.append(b)
            elif ta is not tuple:
                if ta is not type(b) or a != b:
                    return False
            else:
                n = len(a)
                if type(b) is not tuple or len(b) != n or a[0] != b[0]:
                    return False
                if n > 1:
                    pairs += 1
                    if pairs > _MEMO_AFTER:
                        if seen is None:
                            seen = set()
                        key = (id(a), id(b))
                        if key in seen:
                            n = 1  # met before: it unifies, or the first meeting fails
                        else:
                            seen.add(key)
                if n > 1:
                    for i in range(n - 1, 1, -1):
                        stack.append(a[i])
                        stack.append(b[i])
                    a = a[1]
                    b = b[1]
                    continue
        if not stack:
            return True
        b = stack.pop()
        a = stack.pop()


def undo(trail: Trail, mark: int) -> None:
    """Unbind the variables bound since the trail had length ``mark``."""
    while len(trail) > mark:
        trail.pop().ref = None


class _Exit:
    """A step of the walks below: the arguments of ``node`` are done."""

    __slots__ = ("mark", "node", "ref")

    def __init__(self, node: Any, mark: int, ref: Any) -> None:
        self.node = node
        self.mark = mark
        self.ref = ref


def resolve(t: Any) -> Any:  # noqa: C901, PLR0912 - one loop, one branch per kind of step
    """``t`` with every bound variable replaced by its value (unbound ones stay).

    Parts with nothing to replace are returned as they are. Raises
    :class:`CyclicTermError` for a cyclic term.
    """
    t = deref(t)
    if type(t) is not tuple:
        return t
    done: list[Any] = []
    inside: set[int] = set()  # the variables whose values are being resolved
    memo: dict[int, Any] = {}  # a variable's resolved value, when met again
    work: list[Any] = [t]
    while work:
        x = work.pop()
        tx = type(x)
        if tx is _Exit:
            node = x.node
            args = done[x.mark :]
            del done[x.mark :]
            for i, arg in enumerate(args, 1):
                if arg is not node[i]:
                    node = (node[0], *args)
                    break
            if x.ref is not None:
                inside.discard(id(x.ref))
                memo[id(x.ref)] = node
            done.append(node)
            continue
        ref = None
        while tx is Ref:
            if x.ref is None:
                break
            ref = x
            x = x.ref
            tx = type(x)
        if tx is not tuple:
            done.append(x)
        elif ref is not None and id(ref) in memo:
            done.append(memo[id(ref)])
        else:
            if ref is not None:
                if id(ref) in inside:
                    raise CyclicTermError
                inside.add(id(ref))
            work.append(_Exit(x, len(done), ref))
            work.extend(reversed(x[1:]))
    return done[0]


def is_ground(t: Any) -> bool:
    """Whether ``t`` contains no unbound variable (a cyclic term may be ground)."""
    t = deref(t)
    if type(t) is not tuple:
        return type(t) is not Ref
    seen: set[int] = set()  # variables whose values are checked or being checked
    work: list[Any] = [t]
    while work:
        x = work.pop()
        tx = type(x)
        if tx is Ref:
            while tx is Ref:
                r = x.ref
                if r is None:
                    return False
                if id(x) in seen:
                    break
                seen.add(id(x))
                x = r
                tx = type(x)
            else:
                if tx is tuple:
                    work.extend(x[1:])
        elif tx is tuple:
            work.extend(x[1:])
    return True


def identical(a: Any, b: Any) -> bool:
    """Whether two ground terms are the same term (``1`` and ``1.0`` are not)."""
    work = [(a, b)]
    while work:
        x, y = work.pop()
        if x is y:
            continue
        if type(x) is not type(y):
            return False
        if type(x) is tuple:
            if len(x) != len(y):
                return False
            work.extend(zip(x, y, strict=True))
        elif x != y:
            return False
    return True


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


def from_surface(term: Term, variables: dict[str, Any] | None = None) -> Any:  # noqa: C901 - one branch per kind of term
    """The runtime form of a public term; variables map to Refs shared by name."""
    if isinstance(term, Atom):
        return term.name
    if not isinstance(term, Compound | Var):
        return term
    done: list[Any] = []
    work: list[Any] = [term]
    while work:
        x = work.pop()
        tx = type(x)
        if tx is _Exit:
            args = done[x.mark :]
            del done[x.mark :]
            done.append((x.node.functor, *args))
        elif tx is Compound:
            work.append(_Exit(x, len(done), None))
            work.extend(reversed(x.args))
        elif tx is Atom:
            done.append(x.name)
        elif tx is Var:
            if variables is None:
                raise ValueError(f"the term is not ground: variable {x.name}")
            if x.name == "_":
                done.append(Ref())
                continue
            ref = variables.get(x.name)
            if ref is None:
                ref = variables[x.name] = Ref()
            done.append(ref)
        else:
            done.append(x)
    return done[0]


class Slot:
    """In a template (see :func:`instantiate`): the value of a clause variable's slot."""

    __slots__ = ("index",)

    def __init__(self, index: int) -> None:
        """The slot ``index`` of the clause's environment."""
        self.index = index


def instantiate(template: Any, env: list[Any]) -> Any:
    """A copy of ``template`` with each :class:`Slot` replaced by its value in ``env``.

    A :class:`Ref` in the template stands for a fresh variable each time
    (``_``). Parts without either are shared, not copied. Not recursive, for
    clauses that write out terms too deep for the closures' nested builders.
    """
    done: list[Any] = []
    work: list[Any] = [template]
    while work:
        x = work.pop()
        tx = type(x)
        if tx is _Exit:
            node = x.node
            args = done[x.mark :]
            del done[x.mark :]
            for i, arg in enumerate(args, 1):
                if arg is not node[i]:
                    node = (node[0], *args)
                    break
            done.append(node)
        elif tx is Slot:
            done.append(env[x.index])
        elif tx is Ref:
            done.append(Ref())
        elif tx is tuple:
            work.append(_Exit(x, len(done), None))
            work.extend(reversed(x[1:]))
        else:
            done.append(x)
    return done[0]


def _walk_up(t: Any, leaf: Any, node: Any) -> Any:
    """Rebuild a runtime term bottom up: ``leaf(x)`` for non-tuples, ``node(tuple, parts)`` for tuples.

    Bound variables are followed; a cyclic term raises :class:`CyclicTermError`.
    """
    done: list[Any] = []
    inside: set[int] = set()
    work: list[Any] = [t]
    while work:
        x = work.pop()
        tx = type(x)
        if tx is _Exit:
            parts = done[x.mark :]
            del done[x.mark :]
            done.append(node(x.node, parts))
            if x.ref is not None:
                inside.discard(id(x.ref))
            continue
        ref = None
        while tx is Ref:
            if x.ref is None:
                break
            ref = x
            x = x.ref
            tx = type(x)
        if tx is not tuple:
            done.append(leaf(x))
            continue
        if ref is not None:
            if id(ref) in inside:
                raise CyclicTermError
            inside.add(id(ref))
        work.append(_Exit(x, len(done), ref))
        work.extend(reversed(x[1:]))
    return done[0]


def _surface_leaf(x: Any) -> Term:
    tx = type(x)
    if tx is str:
        return Atom(x)
    if tx is Ref:
        return Var(repr(x))
    return x  # type: ignore[no-any-return]


def _surface_node(t: tuple[Any, ...], parts: list[Term]) -> Term:
    return Compound(t[0], tuple(parts))


def to_surface(t: Any) -> Term:
    """The public term for a runtime term; unbound variables become ``Var('_G…')``."""
    t = deref(t)
    if type(t) is not tuple:
        return _surface_leaf(t)
    return _walk_up(t, _surface_leaf, _surface_node)  # type: ignore[no-any-return]


def from_python(value: object) -> Any:  # noqa: C901, PLR0912 - one branch per kind of value
    """The runtime term of a Python value, as :func:`situated.rules.terms.to_term` would make it."""
    tv = type(value)
    if tv is str or tv is int or tv is float:
        return value
    if tv is tuple and len(value) >= 2:  # type: ignore[arg-type]
        for x in value:  # type: ignore[attr-defined]
            tx = type(x)
            if tx is not str and tx is not int and tx is not float:
                break
        else:  # the usual case, a tuple of numbers and atoms (a position)
            return (TUPLE, *value)  # type: ignore[misc]
    done: list[Any] = []
    inside: set[int] = set()  # the containers being converted: one containing itself is refused
    work: list[Any] = [value]
    while work:
        v = work.pop()
        tv = type(v)
        if tv is _Exit:
            items = done[v.mark :]
            del done[v.mark :]
            inside.discard(id(v.node))
            if isinstance(v.node, tuple):
                done.append((TUPLE, *items))
            else:
                out: Any = EMPTY
                for item in reversed(items):
                    out = (CONS, item, out)
                done.append(out)
        elif tv is str or tv is int or tv is float:
            done.append(v)
        elif isinstance(v, tuple | list):
            if isinstance(v, tuple) and len(v) < 2:
                raise TypeError(f"a tuple term needs two or more items, got {v!r}")
            if id(v) in inside:
                raise TypeError("cannot make a term of a list or tuple that contains itself")
            inside.add(id(v))
            work.append(_Exit(v, len(done), None))
            work.extend(reversed(v))
        elif isinstance(v, Atom | Compound | Var):
            done.append(from_surface(v, {}))
        elif isinstance(v, bool):
            raise TypeError("a bool is not a term; use the atoms true and false, or on and off")
        elif isinstance(v, int | float | str):
            done.append(v)
        else:
            raise TypeError(f"cannot make a term of {type(v).__name__} {v!r}")
    return done[0]


def _python_leaf(x: Any) -> object:
    tx = type(x)
    if tx is str:
        return [] if x == EMPTY else x
    if tx is Ref:
        return Var(repr(x))
    return x


def to_python(t: Any) -> object:  # noqa: C901, PLR0912 - one branch per kind of term
    """The Python value of a runtime term, as :func:`situated.rules.terms.from_term` gives it.

    Unbound variables become ``Var`` terms rather than raising: an answer may
    leave a variable free. A cyclic term raises :class:`CyclicTermError`.
    """
    t = deref(t)
    if type(t) is not tuple:
        return _python_leaf(t)
    done: list[Any] = []
    inside: set[int] = set()  # the variables whose values are being converted
    work: list[Any] = [t]
    while work:
        x = work.pop()
        tx = type(x)
        if tx is _Exit:
            items = done[x.mark :]
            del done[x.mark :]
            done.append(tuple(items) if x.node == TUPLE else items)
            for r in x.ref:
                inside.discard(r)
            continue
        refs: list[int] = []
        while tx is Ref:
            if x.ref is None:
                break
            refs.append(id(x))
            x = x.ref
            tx = type(x)
        if tx is not tuple:
            done.append(_python_leaf(x))
            continue
        if x[0] == TUPLE and len(x) >= 3:
            args = x[1:]
        elif x[0] == CONS and len(x) == 3:
            # A list is converted as one node: its items, if its spine ends in [].
            items = []
            rest: Any = x
            while type(rest) is tuple and len(rest) == 3 and rest[0] == CONS:
                items.append(rest[1])
                rest = rest[2]
                while type(rest) is Ref and rest.ref is not None:
                    if id(rest) in inside or id(rest) in refs:
                        raise CyclicTermError
                    refs.append(id(rest))
                    rest = rest.ref
            if rest != EMPTY:
                done.append(to_surface(x))
                continue
            args = tuple(items)
        else:
            done.append(to_surface(x))
            continue
        for r in refs:
            if r in inside:
                raise CyclicTermError
            inside.add(r)
        work.append(_Exit(x[0], len(done), refs))
        work.extend(reversed(args))
    return done[0]


assert NIL.name == EMPTY  # noqa: S101 - the two modules must agree on the empty list
