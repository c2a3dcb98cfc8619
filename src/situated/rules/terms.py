"""Terms, goals, clauses and programs of the rule language, and their printed form.

Terms are Prolog's: atoms, numbers (Python ``int`` and ``float``), variables
and compound terms. Two conventions follow from that:

- a list is ``'.'(Head, Tail)`` ending in the atom ``[]``;
- a tuple ``(X, Y, Z)`` is one flat compound with functor ``','`` and two or
  more arguments (Prolog nests ``','/2`` instead; flat tuples read back as the
  Python tuples they came from).

``str()`` of any term, goal or clause is source text that parses back to an
equal value (positions aside).

Terms may be of any size: a list of a million items, a term nested a million
deep. So nothing here recurses on the Python stack: every walk over a term
(printing, comparing, hashing, converting, listing its variables) keeps its
own stack.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import Enum
from typing import TypeAlias

__all__ = [
    "NIL",
    "TUPLE",
    "Atom",
    "Call",
    "Clause",
    "Compound",
    "Conj",
    "DeclKind",
    "Declaration",
    "Disj",
    "Goal",
    "Not",
    "Program",
    "Term",
    "Var",
    "format_term",
    "from_term",
    "make_list",
    "make_tuple",
    "to_term",
    "variables",
]


@dataclass(frozen=True, slots=True)
class Atom:
    """A constant symbol such as ``goal_pos`` or ``'hello world'``."""

    name: str

    def __str__(self) -> str:
        """The atom in source syntax, quoted where needed."""
        return format_term(self)


@dataclass(frozen=True, slots=True)
class Var:
    """A logic variable; ``_`` alone is anonymous (each occurrence is a new variable)."""

    name: str

    def __str__(self) -> str:
        """The variable's name."""
        return self.name


@dataclass(frozen=True, slots=True, eq=False)
class Compound:
    """A functor applied to one or more arguments, e.g. ``goto(o109)``.

    Equality, hashing and ``repr`` are written out (not the dataclass's own,
    which recurse) so that terms of any depth compare, hash and print.
    """

    functor: str
    args: tuple[Term, ...]

    def __str__(self) -> str:
        """The term in source syntax, operators written infix."""
        return format_term(self)

    def __eq__(self, other: object) -> bool:
        """Same functor and equal arguments (numbers compare as Python numbers do)."""
        if self is other:
            return True
        if type(other) is not Compound:
            return NotImplemented
        return _equal(self, other)

    def __hash__(self) -> int:
        """A hash consistent with ``==``."""
        return _hash(self)

    def __repr__(self) -> str:
        """``Compound(functor='f', args=(...))``, as the dataclass would write it."""
        return _repr(self)


Term: TypeAlias = Atom | Var | Compound | int | float

TUPLE = ","
"""The functor of tuple terms ``(X, Y, ...)``."""
NIL = Atom("[]")
"""The empty list."""
_CONS = "."


def make_list(items: list[Term] | tuple[Term, ...], tail: Term = NIL) -> Term:
    """The list term ``[items... | tail]``."""
    out = tail
    for item in reversed(items):
        out = Compound(_CONS, (item, out))
    return out


def make_tuple(items: tuple[Term, ...]) -> Compound:
    """The tuple term ``(items...)``; it needs two or more items."""
    if len(items) < 2:
        raise TypeError(f"a tuple term needs two or more items, got {len(items)}")
    return Compound(TUPLE, items)


def list_items(term: Term) -> tuple[list[Term], Term]:
    """The items of a list term and what ends it (``[]`` for a proper list)."""
    items: list[Term] = []
    while isinstance(term, Compound) and term.functor == _CONS and len(term.args) == 2:
        items.append(term.args[0])
        term = term.args[1]
    return items, term


def to_term(value: object) -> Term:
    """The term for a Python value: str → atom, int/float → number, tuple → tuple, list → list.

    Terms pass through unchanged, and containers convert item by item. ``bool``
    is refused, because ``True`` would silently become the number 1.
    """
    # Post-order with an explicit stack; ``path`` holds the containers being
    # converted, so that a list containing itself is refused rather than followed forever.
    done: list[Term] = []
    path: set[int] = set()
    stack: list[tuple[object, int]] = [(value, -1)]
    while stack:
        v, mark = stack.pop()
        if mark >= 0:
            path.discard(id(v))
            items = done[mark:]
            del done[mark:]
            done.append(make_tuple(tuple(items)) if isinstance(v, tuple) else make_list(items))
        elif isinstance(v, Atom | Var | Compound):
            done.append(v)
        elif isinstance(v, bool):
            raise TypeError("a bool is not a term; use the atoms true and false, or on and off")
        elif isinstance(v, int | float):
            done.append(v)
        elif isinstance(v, str):
            done.append(Atom(v))
        elif isinstance(v, tuple | list):
            if isinstance(v, tuple) and len(v) < 2:
                raise TypeError(f"a tuple term needs two or more items, got {len(v)}")
            if id(v) in path:
                raise TypeError("cannot make a term of a list or tuple that contains itself")
            path.add(id(v))
            stack.append((v, len(done)))
            stack.extend((x, -1) for x in reversed(v))
        else:
            raise TypeError(f"cannot make a term of {type(v).__name__} {v!r}")
    return done[0]


def from_term(term: Term) -> object:
    """The Python value of a ground term, the inverse of :func:`to_term`.

    Atoms become ``str`` (``[]`` becomes the empty list), tuple and list terms
    become tuples and lists; any other compound term is returned as it is.
    """
    for v in variables(term):
        raise ValueError(f"the term is not ground: variable {v.name}")
    # Post-order with an explicit stack: (term, converted children so far or None).
    done: list[object] = []
    stack: list[tuple[Term, int]] = [(term, -1)]
    while stack:
        t, mark = stack.pop()
        if mark < 0:
            if isinstance(t, Atom):
                done.append([] if t.name == "[]" else t.name)
            elif not isinstance(t, Compound):
                done.append(t)
            elif t.functor == TUPLE and len(t.args) >= 2:
                stack.append((t, len(done)))
                stack.extend((a, -1) for a in reversed(t.args))
            else:
                items, tail = list_items(t)
                if items and tail == NIL:
                    stack.append((t, len(done)))
                    stack.extend((a, -1) for a in reversed(items))
                else:
                    done.append(t)
        else:
            children = done[mark:]
            del done[mark:]
            done.append(tuple(children) if isinstance(t, Compound) and t.functor == TUPLE else children)
    return done[0]


def variables(term: Term) -> Iterator[Var]:
    """Every variable occurrence in ``term``, left to right."""
    stack = [term]
    while stack:
        t = stack.pop()
        if type(t) is Compound:
            stack.extend(reversed(t.args))
        elif type(t) is Var:
            yield t


def is_ground(term: Term) -> bool:
    """Whether ``term`` has no variable."""
    for _ in variables(term):
        return False
    return True


def deeper_than(term: Term, limit: int) -> bool:
    """Whether ``term`` nests compound terms more than ``limit`` deep (a list of n items is n deep).

    It stops looking as soon as it knows, so it is cheap on small terms.
    """
    stack: list[tuple[Term, int]] = [(term, 0)]
    while stack:
        t, depth = stack.pop()
        if type(t) is Compound:
            if depth >= limit:
                return True
            stack.extend((a, depth + 1) for a in t.args)
    return False


def _equal(a: Compound, b: Compound) -> bool:
    stack: list[tuple[Term, Term]] = [(a, b)]
    while stack:
        x, y = stack.pop()
        if x is y:
            continue
        if type(x) is Compound:
            if type(y) is not Compound or x.functor != y.functor or len(x.args) != len(y.args):
                return False
            stack.extend(zip(x.args, y.args, strict=True))
        elif type(y) is Compound or x != y:
            return False
    return True


def _hash(term: Compound) -> int:
    # Post-order: a compound's hash combines its functor's and its arguments' hashes.
    hashes: list[int] = []
    stack: list[tuple[Term, int]] = [(term, -1)]
    while stack:
        t, mark = stack.pop()
        if type(t) is not Compound:
            hashes.append(hash(t))
        elif mark < 0:
            stack.append((t, len(hashes)))
            stack.extend((a, -1) for a in reversed(t.args))
        else:
            h = hash((t.functor, *hashes[mark:]))
            del hashes[mark:]
            hashes.append(h)
    return hashes[0]


def _repr(term: Compound) -> str:
    out: list[str] = []
    stack: list[object] = [term]
    while stack:
        t = stack.pop()
        if type(t) is str:
            out.append(t)
        elif type(t) is Compound:
            parts: list[object] = [f"Compound(functor={t.functor!r}, args=("]
            for a in t.args:
                parts += [a, ", "]
            if len(t.args) > 1:
                parts.pop()
            parts.append("))")
            stack.extend(reversed(parts))
        else:
            out.append(repr(t))
    return "".join(out)


# -- goals -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Call:
    """A goal calling a predicate (or a built-in) with a term."""

    term: Atom | Compound | Var
    line: int = field(default=0, compare=False)
    column: int = field(default=0, compare=False)

    @property
    def indicator(self) -> str:
        """``name/arity`` of the predicate called."""
        return indicator(self.term)

    def __str__(self) -> str:
        """The goal in source syntax."""
        return format_term(self.term, 999)


@dataclass(frozen=True, slots=True)
class Conj:
    """All of ``goals``, left to right; no goals means ``true``."""

    goals: tuple[Goal, ...]

    def __str__(self) -> str:
        """The conjunction, with ``,`` between goals."""
        return _goal_text(self, 1200)


@dataclass(frozen=True, slots=True)
class Disj:
    """Any of ``goals``, tried left to right."""

    goals: tuple[Goal, ...]

    def __str__(self) -> str:
        """The disjunction, with ``;`` between goals."""
        return _goal_text(self, 1200)


@dataclass(frozen=True, slots=True)
class Not:
    """Negation as failure: succeeds when ``goal`` has no solution, binding nothing."""

    goal: Goal
    line: int = field(default=0, compare=False)
    column: int = field(default=0, compare=False)

    def __str__(self) -> str:
        r"""The negation, written ``\+``."""
        return _goal_text(self, 1200)


Goal: TypeAlias = Call | Conj | Disj | Not

_GOAL_PRIORITY = {Conj: 1000, Disj: 1100, Not: 900, Call: 0}


def _goal_text(goal: Goal, max_priority: int) -> str:
    out: list[str] = []
    stack: list[str | tuple[Goal, int]] = [(goal, max_priority)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        g, limit = item
        while isinstance(g, Conj) and len(g.goals) == 1:
            g = g.goals[0]
        parts: list[str | tuple[Goal, int]]
        if isinstance(g, Call):
            out.append(format_term(g.term, 999))
            continue
        if isinstance(g, Conj):
            if not g.goals:
                out.append("true")
                continue
            parts = [x for sub in g.goals for x in (", ", (sub, 1000))][1:]
        elif isinstance(g, Disj):
            parts = [x for sub in g.goals for x in (" ; ", (sub, 1099))][1:]
        else:
            parts = ["\\+ ", (g.goal, 900)]
        if _GOAL_PRIORITY[type(g)] > limit:
            parts = ["(", *parts, ")"]
        stack.extend(reversed(parts))
    return "".join(out)


def indicator(term: Term) -> str:
    """``name/arity`` of a callable term."""
    if isinstance(term, Compound):
        return f"{term.functor}/{len(term.args)}"
    if isinstance(term, Atom):
        return f"{term.name}/0"
    return str(term)


# -- clauses and programs ----------------------------------------------------


@dataclass(frozen=True, slots=True)
class Clause:
    """``head <- body.``, or a fact (``body`` is the empty conjunction), with its position."""

    head: Atom | Compound
    body: Goal = Conj(())
    source: str = field(default="<string>", compare=False)
    line: int = field(default=0, compare=False)
    column: int = field(default=0, compare=False)

    @property
    def indicator(self) -> str:
        """``name/arity`` of the predicate the clause defines."""
        return indicator(self.head)

    @property
    def is_fact(self) -> bool:
        """Whether the body is empty or ``true``."""
        return self.body in {Conj(()), Call(Atom("true"))}

    @property
    def where(self) -> str:
        """``file:line:column`` of the clause."""
        return f"{self.source}:{self.line}:{self.column}"

    def __str__(self) -> str:
        """The clause in source syntax."""
        head = format_term(self.head, 999)
        if self.body == Conj(()):
            return f"{head}."
        return f"{head} <- {_goal_text(self.body, 1200)}."


class DeclKind(Enum):
    """What a declaration says about a predicate or a fluent."""

    INPUT = "input"
    """Facts (``name/arity``) or assignments (bare ``name``) that the caller adds each tick."""
    OUTPUT = "output"
    """Predicates or fluents the caller queries; declaring them lets the checker warn."""
    EXTERNAL = "external"
    """A predicate implemented in Python and supplied when the engine is built."""


@dataclass(frozen=True, slots=True)
class Declaration:
    """One item of ``:- input ...``, ``:- output ...`` or ``:- external ...``.

    ``arity`` is ``None`` for a fluent (a bare name).
    """

    kind: DeclKind
    name: str
    arity: int | None
    source: str = field(default="<string>", compare=False)
    line: int = field(default=0, compare=False)
    column: int = field(default=0, compare=False)

    @property
    def indicator(self) -> str:
        """``name/arity``, or the bare name of a fluent."""
        name = format_term(Atom(self.name))
        return name if self.arity is None else f"{name}/{self.arity}"

    def __str__(self) -> str:
        """The declaration in source syntax."""
        return f":- {self.kind.value} {self.indicator}."


@dataclass(frozen=True, slots=True)
class Program:
    """Clauses and declarations, possibly read from several files, in order."""

    clauses: tuple[Clause, ...] = ()
    declarations: tuple[Declaration, ...] = ()

    def __add__(self, other: Program) -> Program:
        """Both programs, this one first."""
        return Program(self.clauses + other.clauses, self.declarations + other.declarations)

    def declared(self, kind: DeclKind) -> tuple[Declaration, ...]:
        """The declarations of one kind."""
        return tuple(d for d in self.declarations if d.kind is kind)

    def __str__(self) -> str:
        """Declarations, then clauses, one a line."""
        return "".join(f"{item}\n" for item in (*self.declarations, *self.clauses))


# -- printing ----------------------------------------------------------------

# functor: (priority, max priority of the left operand, of the right operand).
# The left operand of ^ and ** must be a primary in the grammar, hence 199.
_INFIX: dict[str, tuple[int, int, int]] = {
    ";": (1100, 1099, 1100),
    **dict.fromkeys(
        ("=", "\\=", "is", "<", ">", "=<", ">=", "=:=", "=\\="),
        (700, 699, 699),
    ),
    "+": (500, 500, 499),
    "-": (500, 500, 499),
    "*": (400, 400, 399),
    "/": (400, 400, 399),
    "mod": (400, 400, 399),
    "^": (200, 199, 200),
    "**": (200, 199, 200),
}
_PREFIX: dict[str, int] = {"-": 200, "\\+": 900}
_WORD_OPERATORS = frozenset({"is", "mod"})
_PLAIN_ATOM = re.compile(r"[a-z][A-Za-z0-9_]*\Z")


def _atom_text(name: str) -> str:
    if name == "[]" or (_PLAIN_ATOM.match(name) and name not in _WORD_OPERATORS):
        return name
    escaped = name.replace("\\", "\\\\").replace("'", "\\'").replace("\n", "\\n").replace("\t", "\\t")
    return f"'{escaped}'"


def _priority(term: Term) -> int:
    if isinstance(term, int | float):
        return 200 if term < 0 or (type(term) is float and math.copysign(1.0, term) < 0) else 0
    if isinstance(term, Compound):
        n = len(term.args)
        if n == 2 and term.functor in _INFIX:
            return _INFIX[term.functor][0]
        if n == 1 and term.functor in _PREFIX and not isinstance(term.args[0], int | float):
            return _PREFIX[term.functor]
    return 0


def _number_text(n: float) -> str:
    try:
        return repr(n)  # inf and nan have no literal and print as atoms
    except ValueError:
        # More digits than Python converts at once (its guard against slow
        # conversions): written out a thousand digits at a time.
        return _long_int_text(int(n))


def _long_int_text(n: int) -> str:
    sign, n = ("-", -n) if n < 0 else ("", n)
    chunks: list[int] = []
    while n:
        n, chunk = divmod(n, 10**1000)
        chunks.append(chunk)
    return sign + str(chunks[-1]) + "".join(f"{c:01000d}" for c in reversed(chunks[:-1]))


def format_term(term: Term, max_priority: int = 999) -> str:
    """``term`` in source syntax, in parentheses if its priority exceeds ``max_priority``."""
    out: list[str] = []
    # Work items: text to write, or a term to write at a maximum priority.
    stack: list[str | tuple[Term, int]] = [(term, max_priority)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        t, limit = item
        if isinstance(t, Var):
            out.append(t.name)
        elif isinstance(t, Atom):
            out.append(_atom_text(t.name))
        elif not isinstance(t, Compound):
            out.append(_number_text(t) if _priority(t) <= limit else f"({_number_text(t)})")
        else:
            parts = _parts(t)
            if _priority(t) > limit:
                parts = ["(", *parts, ")"]
            stack.extend(reversed(parts))
    return "".join(out)


def _parts(term: Compound) -> list[str | tuple[Term, int]]:
    """A compound term's text: its own text, and its arguments with their maximum priorities."""
    f, args = term.functor, term.args
    parts: list[str | tuple[Term, int]] = []
    if f == TUPLE and len(args) >= 2:
        parts.append("(")
        for a in args:
            parts += [(a, 999), ", "]
        parts[-1] = ")"
        return parts
    if f == _CONS and len(args) == 2:
        items, tail = list_items(term)
        parts.append("[")
        for a in items:
            parts += [(a, 999), ", "]
        parts.pop()
        if tail != NIL:
            parts += [" | ", (tail, 999)]
        parts.append("]")
        return parts
    if len(args) == 2 and f in _INFIX:
        _, left, right = _INFIX[f]
        return [(args[0], left), f" {f} ", (args[1], right)]
    if len(args) == 1 and f in _PREFIX and _priority(term):
        # Always with a space: "-(" would read as a functor, "-1" as a number.
        return [f"{f} ", (args[0], _PREFIX[f])]
    parts += [_atom_text(f), "("]
    for a in args:
        parts += [(a, 999), ", "]
    parts[-1] = ")"
    return parts
