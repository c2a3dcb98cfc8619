"""Load-time checks of a rule program: undefined predicates, cycles of fluents, singletons, unused outputs."""

from __future__ import annotations

import difflib
import re
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from situated.rules._arith import function_names
from situated.rules._compile import BUILTINS, term_variables
from situated.rules.terms import (
    Atom,
    Call,
    Clause,
    Compound,
    Conj,
    DeclKind,
    Disj,
    Goal,
    Not,
    Program,
    Term,
    Var,
)

__all__ = ["Diagnostic", "check_program", "companions"]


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


_GOES_WITH = re.compile(r"%\s*Goes with:\s*(.+?)\.?\s*$", re.IGNORECASE)


def companions(path: str | Path) -> list[Path]:
    """The files a rule file's header says it goes with (``% Goes with: a.pl, b.pl.``), beside it.

    The header is the comment lines at the top of the file. A file that is
    only a part of a program (one that calls predicates another file defines)
    says so there, and ``situated rules check`` checks them together.
    """
    from situated._files import read_input
    from situated.errors import SituatedError
    from situated.rules.parser import MAX_FILE_BYTES

    path = Path(path)
    try:
        # Read as the parser reads it: a regular file only (a FIFO would block), bounded.
        data = read_input(path, what="rule file", limit=MAX_FILE_BYTES, decode=False)
        lines = data.decode("utf-8").splitlines()
    except (SituatedError, UnicodeDecodeError):
        return []  # reading it is load_program's to report
    out = []
    for line in lines:
        if not line.startswith("%"):
            break
        found = _GOES_WITH.match(line)
        if found:
            out += [path.parent / name.strip() for name in found.group(1).split(",") if name.strip()]
    return out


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
    stack = [term]
    while stack:  # left to right, without recursion: an expression may be nested deep
        t = stack.pop()
        if isinstance(t, Atom) and f"{t.name}/0" not in functions:
            return f"{t} is not a number or an arithmetic constant"
        if isinstance(t, Compound):
            ind = f"{t.functor}/{len(t.args)}"
            if ind == "./2":
                continue  # a list: one character evaluates, anything else fails at run time (see _arith)
            if ind not in functions:
                return f"unknown arithmetic function {ind}"
            stack.extend(reversed(t.args))
    return None


def check_program(program: Program, externals: Iterable[str] = ()) -> list[Diagnostic]:
    """Every error and warning in ``program``, in source order.

    ``externals`` are ``name/arity`` of predicates supplied in Python; they
    count as defined, as do predicates declared ``:- external``.
    """
    builtins = BUILTINS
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
        if ind == "assign/3" and isinstance(clause.head, Compound) and _has_vars(clause.head.args[0]):
            fluent = clause.head.args[0]
            message = (
                f"assign/3: a clause must name the fluent it assigns (an atom or a ground term), not {fluent}"
            )
            message = message.replace("(an atom or a ground term), ", "")
            out.append(_at(clause, "error", message, "assign-fluent"))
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
    out.extend(_fluent_cycles(program))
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
        counts.update(term_variables(term))
    for name, n in counts.items():
        if n == 1 and not name.startswith("_"):
            yield _at(
                clause,
                "warning",
                f"singleton variable {name} in a clause of {clause.indicator} (write _{name} if it is meant)",
                "singleton",
            )


def _has_vars(term: Term) -> bool:
    return any(True for _ in term_variables(term))


# -- fluents that depend on themselves at one tick ---------------------------------
#
# The time arguments are followed through the clauses: the head's T of an
# assign clause is "now"; T - 1 (T minus a positive number), and the T1 of
# was(F, V, T1, T), are "before". val(F, V, T) and assign(F, V, T) with T now
# read F's assignments at this tick, so F must be derived first; was never
# does. A predicate is followed with what is known of each argument's time.

_NOW, _BEFORE = "now", "before"
#: A predicate called with what is known of its arguments' times.
_Key = tuple[str, tuple[str | None, ...]]
#: How a fluent is reached from a call: not through a predicate (None), or through the call of
#: ``functor`` to the key whose reads hold the rest of the way.
_Via = tuple[str, _Key] | None
#: What a clause body reads at "now", in its order: a fluent read directly, or a predicate called.
_Read = tuple[str, _Key | None]


class _Times:
    """Which fluents each predicate reads at "now", given what its arguments' times are.

    The predicates are a graph (a call is an edge), worked out without
    recursion: first every call reachable from the assignments, then what
    each reads, passed back to its callers until nothing changes. Each fluent
    a predicate reads remembers the call it came through, so a path is put
    together only for a cycle reported.
    """

    def __init__(self, program: Program) -> None:
        self.groups: dict[str, list[Clause]] = {}
        for c in program.clauses:
            self.groups.setdefault(c.indicator, []).append(c)
        self.reads: dict[_Key, dict[str, _Via]] = {}

    def solve(self, roots: Iterable[_Key]) -> None:
        """Work out :attr:`reads` for ``roots`` and every predicate they call."""
        callers = self._discover(roots)
        work = [k for k, r in self.reads.items() if r]
        while work:  # each fluent a predicate reads, passed to its callers
            key = work.pop()
            found = self.reads[key]
            for functor, caller in callers.get(key, ()):
                theirs = self.reads[caller]
                fresh = [fluent for fluent in found if fluent not in theirs]
                for fluent in fresh:
                    theirs[fluent] = (functor, key)
                if fresh:
                    work.append(caller)

    def _discover(self, roots: Iterable[_Key]) -> dict[_Key, list[tuple[str, _Key]]]:
        """Every call reachable from ``roots``, with the fluents each reads directly; who calls each."""
        callers: dict[_Key, list[tuple[str, _Key]]] = {}
        todo = list(roots)
        while todo:
            key = todo.pop()
            if key in self.reads:
                continue
            own: dict[str, _Via] = {}
            self.reads[key] = own
            indicator, times = key
            for c in self.groups.get(indicator, []):
                env: dict[str, str] = {}
                for arg, t in zip(c.head.args if isinstance(c.head, Compound) else (), times, strict=True):
                    if isinstance(arg, Var) and t is not None:
                        env.setdefault(arg.name, t)
                for name, callee in self.body(c.body, env):
                    if callee is None:
                        own.setdefault(name, None)
                    else:
                        callers.setdefault(callee, []).append((name, key))
                        todo.append(callee)
        return callers

    def path(self, via: _Via, fluent: str) -> tuple[str, ...]:
        """The predicates on the way to ``fluent`` from a read that came ``via`` a call."""
        out: list[str] = []
        while via is not None:
            functor, key = via
            out.append(functor)
            via = self.reads[key][fluent]
        return tuple(out)

    def body(self, goal: Goal, env: dict[str, str]) -> list[_Read]:
        """What ``goal`` reads at "now" (``env``: the times known of its variables), in its order."""
        out: list[_Read] = []
        stack: list[tuple[Goal, dict[str, str]]] = [(goal, env)]
        while stack:
            g, e = stack.pop()
            if isinstance(g, Conj):  # in order, sharing what each goal learns of the times
                stack.extend((sub, e) for sub in reversed(g.goals))
            elif isinstance(g, Disj | Not):
                stack.extend((sub, dict(e)) for sub in (g.goals if isinstance(g, Disj) else (g.goal,)))
            elif isinstance(g.term, Compound):
                read = self.call(g.term, e)
                if read is not None:
                    out.append(read)
        return out

    def call(self, term: Compound, env: dict[str, str]) -> _Read | None:  # noqa: C901 - one case per kind of goal
        """What one call reads at "now", if anything; a time it binds goes into ``env``."""
        ind, args = f"{term.functor}/{len(term.args)}", term.args

        def time(t: Term) -> str | None:
            return env.get(t.name) if isinstance(t, Var) else None

        if ind == "is/2" and isinstance(args[0], Var):
            value = args[1]
            if isinstance(value, Var) and time(value):
                env.setdefault(args[0].name, time(value))  # type: ignore[arg-type]
            elif (
                isinstance(value, Compound)
                and value.functor == "-"
                and len(value.args) == 2
                and time(value.args[0])
                and isinstance(value.args[1], int | float)
                and value.args[1] > 0
            ):
                env.setdefault(args[0].name, _BEFORE)
        elif ind == "=/2":
            for a, b in ((args[0], args[1]), (args[1], args[0])):
                if isinstance(a, Var) and time(b):
                    env.setdefault(a.name, time(b))  # type: ignore[arg-type]
        elif ind == "was/4":
            if time(args[3]) and isinstance(args[2], Var):
                env.setdefault(args[2].name, _BEFORE)
        elif ind in {"val/3", "assign/3"}:
            if time(args[-1]) == _NOW and not _has_vars(args[0]):
                return (str(args[0]), None)
        elif ind in self.groups:
            times = tuple(time(a) for a in args)
            if _NOW in times:
                return (term.functor, (ind, times))
        return None


_Edges = dict[str, list[tuple[str, _Via, Clause]]]


def _fluent_edges(program: Program, times: _Times) -> _Edges:
    """For each assigned fluent, the fluents its clauses read at the same tick."""
    bodies: list[tuple[str, Clause, list[_Read]]] = []
    for c in program.clauses:
        head = c.head
        if c.indicator != "assign/3" or not isinstance(head, Compound) or _has_vars(head.args[0]):
            continue
        reads = times.body(c.body, {head.args[2].name: _NOW}) if isinstance(head.args[2], Var) else []
        bodies.append((str(head.args[0]), c, reads))
    times.solve(callee for _, _, reads in bodies for _, callee in reads if callee is not None)
    edges: _Edges = {}
    for fluent, c, reads in bodies:
        found: dict[str, _Via] = {}
        for name, callee in reads:
            if callee is None:
                found.setdefault(name, None)
            else:
                for target in times.reads[callee]:
                    found.setdefault(target, (name, callee))
        edges.setdefault(fluent, []).extend((target, via, c) for target, via in found.items())
    return edges


def derivation_order(program: Program) -> list[str]:
    """The assigned fluents (as written), each after the fluents it reads at the same tick.

    Deriving them in this order, each one's reads at T find their fluents
    done: no derivation waits on another, however long the chain (a cycle,
    refused at load, is broken where it is met). Otherwise program order.
    """
    edges = _fluent_edges(program, _Times(program))
    out: list[str] = []
    seen: set[str] = set()
    for root in edges:
        if root in seen:
            continue
        seen.add(root)
        work = [(root, iter(edges[root]))]
        while work:  # depth first, each fluent put out after everything it reads
            fluent, todo = work[-1]
            step = next(todo, None)
            if step is None:
                work.pop()
                out.append(fluent)
            elif step[0] not in seen and step[0] in edges:
                seen.add(step[0])
                work.append((step[0], iter(edges[step[0]])))
    return out


def _fluent_cycles(program: Program) -> list[Diagnostic]:
    """A cycle of fluents that need each other's assignments at the same tick, reported once."""
    times = _Times(program)
    edges = _fluent_edges(program, times)
    out = []
    reported: set[int] = set()
    component = _components(edges)
    for start in edges:  # in the program's order, so the first clause of a cycle is the one named
        group = component[start]
        if group in reported:
            continue
        cycle = _cycle_from(start, edges, component)
        if cycle is None:
            continue
        reported.add(group)  # one cycle a component: the others show once it is broken
        chain = []
        for f, via, target, _ in cycle:
            chain.append(f)
            chain.extend(times.path(via, target))
        chain.append(start)
        clause = cycle[0][3]
        message = f"{start} at T depends on itself at T ({' -> '.join(chain)}); read it with was/4"
        out.append(_at(clause, "error", message, "cycle"))
    return out


def _components(edges: _Edges) -> dict[str, int]:
    """Each fluent's strongly connected component, numbered (Tarjan's algorithm, with a stack of its own).

    Linear in the edges: a cycle can only join fluents of one component, so
    each is searched once (a search from every fluent took minutes on a
    chain of a few thousand).
    """
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    component: dict[str, int] = {}
    for root in edges:
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(edges.get(root, ())))]
        while work:
            fluent, todo = work[-1]
            step = next(todo, None)
            if step is not None:
                target = step[0]
                if target not in index:
                    index[target] = low[target] = len(index)
                    stack.append(target)
                    on_stack.add(target)
                    work.append((target, iter(edges.get(target, ()))))
                elif target in on_stack:
                    low[fluent] = min(low[fluent], index[target])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[fluent])
            if low[fluent] == index[fluent]:  # fluent is its component's root: the stack above it is the rest
                _pop_component(fluent, index[fluent], stack, on_stack, component)
    return component


def _pop_component(root: str, number: int, stack: list[str], on_stack: set[str], out: dict[str, int]) -> None:
    """Number ``root``'s component: the fluents on the stack down to ``root``."""
    while True:
        member = stack.pop()
        on_stack.discard(member)
        out[member] = number
        if member == root:
            return


def _cycle_from(
    start: str, edges: _Edges, component: dict[str, int]
) -> list[tuple[str, _Via, str, Clause]] | None:
    """A shortest cycle through ``start``, each edge as: fluent, how it reads the next, the next, clause."""
    # Breadth first inside start's component, each fluent reached remembering the edge it came by.
    group = component[start]
    came: dict[str, tuple[str, _Via, str, Clause]] = {}
    frontier = [start]
    while frontier:
        ahead = []
        for fluent in frontier:
            for target, via, clause in edges.get(fluent, []):
                if component.get(target) != group:
                    continue
                if target == start:
                    step = [(fluent, via, target, clause)]
                    back = fluent
                    while back != start:
                        step.append(came[back])
                        back = came[back][0]
                    return step[::-1]
                if target not in came:
                    came[target] = (fluent, via, target, clause)
                    ahead.append(target)
        frontier = ahead
    return None
