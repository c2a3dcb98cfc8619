"""Terms, goals, clauses and programs of the rule language, and their printed form.

Terms are Prolog's: atoms, numbers (Python ``int`` and ``float``), variables
and compound terms. Two conventions follow from that:

- a list is ``'.'(Head, Tail)`` ending in the atom ``[]``;
- a tuple ``(X, Y, Z)`` is one flat compound with functor ``','`` and two or
  more arguments (Prolog nests ``','/2`` instead; flat tuples read back as the
  Python tuples they came from).

``str()`` of any term, goal or clause is source text that parses back to an
equal value (positions aside).
"""

from __future__ import annotations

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


@dataclass(frozen=True, slots=True)
class Compound:
    """A functor applied to one or more arguments, e.g. ``goto(o109)``."""

    functor: str
    args: tuple[Term, ...]

    def __str__(self) -> str:
        """The term in source syntax, operators written infix."""
        return format_term(self)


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
    if isinstance(value, Atom | Var | Compound):
        return value
    if isinstance(value, bool):
        raise TypeError("a bool is not a term; use the atoms true and false, or on and off")
    if isinstance(value, int | float):
        return value
    if isinstance(value, str):
        return Atom(value)
    if isinstance(value, tuple):
        return make_tuple(tuple(to_term(v) for v in value))
    if isinstance(value, list):
        return make_list([to_term(v) for v in value])
    raise TypeError(f"cannot make a term of {type(value).__name__} {value!r}")


def from_term(term: Term) -> object:
    """The Python value of a ground term, the inverse of :func:`to_term`.

    Atoms become ``str`` (``[]`` becomes the empty list), tuple and list terms
    become tuples and lists; any other compound term is returned as it is.
    """
    if isinstance(term, Var):
        raise ValueError(f"the term is not ground: variable {term.name}")  # noqa: TRY004 - a Var is a term, just not a ground one
    if isinstance(term, Atom):
        return [] if term == NIL else term.name
    if isinstance(term, Compound):
        if term.functor == TUPLE and len(term.args) >= 2:
            return tuple(from_term(a) for a in term.args)
        items, tail = list_items(term)
        if items and tail == NIL:
            return [from_term(i) for i in items]
        for v in _variables(term):
            raise ValueError(f"the term is not ground: variable {v.name}")
        return term
    return term


def _variables(term: Term) -> Iterator[Var]:
    if isinstance(term, Var):
        yield term
    elif isinstance(term, Compound):
        for a in term.args:
            yield from _variables(a)


def variables(term: Term) -> Iterator[Var]:
    """Every variable occurrence in ``term``, left to right."""
    return _variables(term)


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
        if not self.goals:
            return "true"
        return ", ".join(_goal_text(g, 1000) for g in self.goals)


@dataclass(frozen=True, slots=True)
class Disj:
    """Any of ``goals``, tried left to right."""

    goals: tuple[Goal, ...]

    def __str__(self) -> str:
        """The disjunction, with ``;`` between goals."""
        return " ; ".join(_goal_text(g, 1099) for g in self.goals)


@dataclass(frozen=True, slots=True)
class Not:
    """Negation as failure: succeeds when ``goal`` has no solution, binding nothing."""

    goal: Goal
    line: int = field(default=0, compare=False)
    column: int = field(default=0, compare=False)

    def __str__(self) -> str:
        r"""The negation, written ``\+``."""
        return "\\+ " + _goal_text(self.goal, 900)


Goal: TypeAlias = Call | Conj | Disj | Not

_GOAL_PRIORITY = {Conj: 1000, Disj: 1100, Not: 900, Call: 0}


def _goal_text(goal: Goal, max_priority: int) -> str:
    text = str(goal)
    if isinstance(goal, Conj) and len(goal.goals) == 1:
        return _goal_text(goal.goals[0], max_priority)
    if isinstance(goal, Conj) and not goal.goals:
        return text
    if _GOAL_PRIORITY[type(goal)] > max_priority:
        return f"({text})"
    return text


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
        return 200 if term < 0 or repr(term).startswith("-") else 0
    if isinstance(term, Compound):
        n = len(term.args)
        if n == 2 and term.functor in _INFIX:
            return _INFIX[term.functor][0]
        if n == 1 and term.functor in _PREFIX and not isinstance(term.args[0], int | float):
            return _PREFIX[term.functor]
    return 0


def format_term(term: Term, max_priority: int = 999) -> str:
    """``term`` in source syntax, in parentheses if its priority exceeds ``max_priority``."""
    text = _format(term)
    if _priority(term) > max_priority:
        return f"({text})"
    return text


def _format(term: Term) -> str:  # noqa: PLR0911 - one return per kind of term
    if isinstance(term, Var):
        return term.name
    if isinstance(term, Atom):
        return _atom_text(term.name)
    if isinstance(term, int | float):
        return repr(term)  # inf and nan have no literal and print as atoms
    f, args = term.functor, term.args
    if f == TUPLE and len(args) >= 2:
        return "(" + ", ".join(format_term(a) for a in args) + ")"
    if f == _CONS and len(args) == 2:
        items, tail = list_items(term)
        inner = ", ".join(format_term(a) for a in items)
        return f"[{inner}]" if tail == NIL else f"[{inner} | {format_term(tail)}]"
    if len(args) == 2 and f in _INFIX:
        _, left, right = _INFIX[f]
        return f"{format_term(args[0], left)} {f} {format_term(args[1], right)}"
    if len(args) == 1 and f in _PREFIX and _priority(term):
        operand = format_term(args[0], _PREFIX[f])
        return f"-{operand}" if f == "-" else f"{f} {operand}"
    return _atom_text(f) + "(" + ", ".join(format_term(a) for a in args) + ")"
