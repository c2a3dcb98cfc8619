"""Load-time checks of a rule program: undefined predicates, singletons, unused outputs."""

from __future__ import annotations

import difflib
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Literal

from situated.rules._arith import function_names
from situated.rules._builtins import builtin_indicators
from situated.rules.terms import (
    Atom,
    Call,
    Clause,
    Compound,
    Conj,
    DeclKind,
    Disj,
    Goal,
    Program,
    Term,
    Var,
    variables,
)

__all__ = ["Diagnostic", "check_program"]


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One problem found in a program; ``str()`` is ``file:line:column: severity: message``."""

    severity: Literal["error", "warning"]
    source: str
    line: int
    column: int
    message: str
    code: str = "error"
    """A short name of the kind of problem, e.g. ``undefined-predicate`` or ``singleton``."""

    def __str__(self) -> str:
        """The one-line report."""
        return f"{self.source}:{self.line}:{self.column}: {self.severity}: {self.message}"


def _goals(goal: Goal) -> Iterator[Call]:
    if isinstance(goal, Call):
        yield goal
    elif isinstance(goal, Conj | Disj):
        for g in goal.goals:
            yield from _goals(g)
    else:
        yield from _goals(goal.goal)


def _goal_terms(goal: Goal) -> Iterator[Term]:
    for call in _goals(goal):
        yield call.term


_ARITH_PREDICATES = frozenset({"is/2", "</2", ">/2", "=</2", ">=/2", "=:=/2", "=\\=/2"})


def _bad_expression(term: Term, functions: frozenset[str]) -> str | None:
    """Why ``term`` cannot be evaluated, or ``None`` if it may be (variables may be bound)."""
    stack = [term]  # not recursive: expressions may be nested any depth
    while stack:
        t = stack.pop()
        if isinstance(t, Atom):
            if f"{t.name}/0" not in functions:
                return f"{t} is not a number or an arithmetic constant"
        elif isinstance(t, Compound):
            ind = f"{t.functor}/{len(t.args)}"
            if ind not in functions:
                return f"unknown arithmetic function {ind}"
            stack.extend(reversed(t.args))
    return None


def check_program(program: Program, externals: Iterable[str] = ()) -> list[Diagnostic]:
    """Every error and warning in ``program``, in source order.

    ``externals`` are ``name/arity`` of predicates supplied in Python; they
    count as defined, as do predicates declared ``:- external``.
    """
    builtins = builtin_indicators()
    functions = function_names()
    out: list[Diagnostic] = []
    heads = {c.indicator for c in program.clauses}
    inputs = {d.indicator for d in program.declared(DeclKind.INPUT) if d.arity is not None}
    declared_external = {d.indicator for d in program.declared(DeclKind.EXTERNAL)}
    defined = heads | inputs | declared_external | set(externals) | builtins
    by_name: dict[str, set[int]] = {}
    for ind in defined:
        name, _, arity = ind.rpartition("/")
        by_name.setdefault(name, set()).add(int(arity))

    for clause in program.clauses:
        ind = clause.indicator
        if ind in builtins and ind != "assign/3":
            out.append(_at(clause, "error", f"cannot redefine the built-in {ind}", "builtin"))
        out.extend(_check_body(clause, defined, by_name, functions))
        out.extend(_singletons(clause))

    assigned = {
        c.head.args[0].name
        for c in program.clauses
        if c.indicator == "assign/3" and isinstance(c.head, Compound) and isinstance(c.head.args[0], Atom)
    }
    input_fluents = {d.name for d in program.declared(DeclKind.INPUT) if d.arity is None}
    for d in program.declared(DeclKind.OUTPUT):
        if d.arity is None:
            missing = d.name not in assigned and d.name not in input_fluents
        else:
            missing = d.indicator not in heads | inputs | declared_external | set(externals)
        if missing:
            what = "fluent" if d.arity is None else "predicate"
            out.append(
                Diagnostic(
                    "warning",
                    d.source,
                    d.line,
                    d.column,
                    f"output {what} {d.indicator} is never defined",
                    "undefined-output",
                )
            )
    out.extend(
        Diagnostic(
            "warning",
            d.source,
            d.line,
            d.column,
            f"external {d.indicator} is also defined by clauses; the clauses come first",
            "external-clauses",
        )
        for d in program.declared(DeclKind.EXTERNAL)
        if d.indicator in heads
    )
    return sorted(out, key=lambda d: (d.source, d.line, d.column))


def _at(clause: Clause, severity: Literal["error", "warning"], message: str, code: str) -> Diagnostic:
    return Diagnostic(severity, clause.source, clause.line, clause.column, message, code)


def _check_body(
    clause: Clause, defined: set[str], by_name: dict[str, set[int]], functions: frozenset[str]
) -> Iterator[Diagnostic]:
    for call in _goals(clause.body):
        line, column = (call.line, call.column) if call.line else (clause.line, clause.column)
        where = f"called in {clause.indicator} (clause at {clause.where})"
        term = call.term
        if isinstance(term, Var):
            message = f"cannot call the variable {term.name} as a goal, {where}"
            yield Diagnostic("error", clause.source, line, column, message, "variable-goal")
            continue
        ind = call.indicator
        if ind not in defined:
            message = f"undefined predicate {ind}, {where}{_suggestion(term, by_name)}"
            yield Diagnostic("error", clause.source, line, column, message, "undefined-predicate")
        elif ind in _ARITH_PREDICATES and isinstance(term, Compound):
            sides = term.args[1:] if ind == "is/2" else term.args
            for side in sides:
                why = _bad_expression(side, functions)
                if why is not None:
                    message = f"{why} in {ind}, {where}"
                    yield Diagnostic("error", clause.source, line, column, message, "arithmetic")


def _suggestion(term: Atom | Compound, by_name: dict[str, set[int]]) -> str:
    name = term.name if isinstance(term, Atom) else term.functor
    arity = len(term.args) if isinstance(term, Compound) else 0
    if name in by_name:
        arities = ", ".join(f"{name}/{a}" for a in sorted(by_name[name]))
        return f"; defined are {arities}"
    same_arity = [n for n, arities in by_name.items() if arity in arities]
    close = difflib.get_close_matches(name, same_arity, n=1, cutoff=0.6)
    return f"; did you mean {close[0]}/{arity}?" if close else ""


def _singletons(clause: Clause) -> Iterator[Diagnostic]:
    counts: Counter[str] = Counter()
    for term in (clause.head, *_goal_terms(clause.body)):
        counts.update(v.name for v in variables(term))
    for name, n in counts.items():
        if n == 1 and not name.startswith("_"):
            yield _at(
                clause,
                "warning",
                f"singleton variable {name} in a clause of {clause.indicator} (write _{name} if it is meant)",
                "singleton",
            )
