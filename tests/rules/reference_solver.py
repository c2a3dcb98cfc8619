"""A plain interpreter of the rule language, written straight from its definitions.

It is the reference the compiled engine is tested against: substitutions in
a dict, clauses renamed apart, depth-first search in clause order, and the
seed's fluents as the seed defines them:

- ``assign(F, V, T)``: a clause proves it, or ``V`` was entered for ``F`` at ``T``;
- ``was(F, V, T1, T)``: the latest assignment strictly before ``T``;
- ``val(F, V, T)``: ``F``'s assignments at ``T`` if there are any, else ``was``.

At the current tick a fluent's assignments are all the solutions of its
``assign`` clauses, worked out once, when first read. Slow, and only for
small programs; nothing here is shared with the engine but the parser's terms
and the arithmetic functions.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

from situated.rules import _arith
from situated.rules._runtime import from_surface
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

Subst = dict[str, Term]


class Failed(Exception):  # noqa: N818 - what a query did, as the reference sees it
    """A query raised an error; ``kind`` is what went wrong: arith, time, ground, cycle or limit."""

    def __init__(self, kind: str) -> None:
        super().__init__(kind)
        self.kind = kind


def walk(t: Term, s: Subst) -> Term:
    while isinstance(t, Var) and t.name in s:
        t = s[t.name]
    return t


def resolve(t: Term, s: Subst) -> Term:
    t = walk(t, s)
    if isinstance(t, Compound):
        return Compound(t.functor, tuple(resolve(a, s) for a in t.args))
    return t


def same(a: Term, b: Term) -> bool:
    """Identity of ground terms: 1 and 1.0 differ."""
    if isinstance(a, Compound) and isinstance(b, Compound):
        return (
            a.functor == b.functor
            and len(a.args) == len(b.args)
            and all(same(x, y) for x, y in zip(a.args, b.args, strict=True))
        )
    return type(a) is type(b) and a == b


def unify(a: Term, b: Term, s: Subst) -> Subst | None:  # noqa: PLR0911 - one case per pair of kinds
    a, b = walk(a, s), walk(b, s)
    if isinstance(a, Var) and isinstance(b, Var) and a.name == b.name:
        return s
    if isinstance(a, Var):
        return {**s, a.name: b}
    if isinstance(b, Var):
        return {**s, b.name: a}
    if isinstance(a, Compound) and isinstance(b, Compound):
        if a.functor != b.functor or len(a.args) != len(b.args):
            return None
        for x, y in zip(a.args, b.args, strict=True):
            got = unify(x, y, s)
            if got is None:
                return None
            s = got
        return s
    return s if type(a) is type(b) and a == b else None


def ground(t: Term) -> bool:
    if isinstance(t, Var):
        return False
    if isinstance(t, Compound):
        return all(ground(a) for a in t.args)
    return True


_COUNTER = itertools.count()


def rename(c: Clause) -> Clause:
    n = next(_COUNTER)
    names: dict[str, Var] = {}

    def term(t: Term) -> Any:
        if isinstance(t, Var):
            if t.name == "_":
                return Var(f"_#{next(_COUNTER)}")
            return names.setdefault(t.name, Var(f"{t.name}#{n}"))
        if isinstance(t, Compound):
            return Compound(t.functor, tuple(term(a) for a in t.args))
        return t

    def goal(g: Goal) -> Goal:
        if isinstance(g, Call):
            return Call(term(g.term))
        if isinstance(g, Conj | Disj):
            return type(g)(tuple(goal(x) for x in g.goals))
        return Not(goal(g.goal))

    return Clause(term(c.head), goal(c.body))


def evaluate(t: Term, s: Subst) -> Any:
    t = resolve(t, s)
    if not ground(t):
        raise Failed("arith")
    try:
        return _arith.evaluate(from_surface(t))
    except (_arith.ArithError, ArithmeticError, ValueError):
        raise Failed("arith") from None


_COMPARE = {
    "<": lambda a, b: a < b,
    ">": lambda a, b: a > b,
    "=<": lambda a, b: a <= b,
    ">=": lambda a, b: a >= b,
    "=:=": lambda a, b: a == b,
    "=\\=": lambda a, b: a != b,
}


class Reference:
    """A rule program run tick by tick, the plain way."""

    def __init__(self, program: Program, *, max_depth: int = 40, max_steps: int = 20000) -> None:
        self.rules: dict[str, list[Clause]] = {}
        self.assigns: list[Clause] = []
        for c in program.clauses:
            (self.assigns if c.indicator == "assign/3" else self.rules.setdefault(c.indicator, [])).append(c)
        self.inputs = {d.indicator for d in program.declared(DeclKind.INPUT) if d.arity is not None}
        self.history: dict[str, list[tuple[int, Term]]] = {}
        self.facts: dict[str, list[Compound | Atom]] = {}
        self.tick = 0
        self.done: dict[str, bool] = {}  # fluents derived at this tick; False while being derived
        self.max_depth = max_depth
        self.max_steps = max_steps
        self.steps = 0
        self.derive()

    # ticks and inputs

    def derive(self) -> None:
        self.steps = 0
        for c in self.assigns:
            assert isinstance(c.head, Compound)
            self.ensure(str(c.head.args[0]))

    def begin_tick(self, tick: int) -> None:
        self.derive()
        self.tick = tick
        self.facts = {}
        self.done = {}

    def add_fact(self, fact: Compound) -> None:
        self.facts.setdefault(f"{fact.functor}/{len(fact.args)}", []).append(fact)

    def store(self, fluent: str, value: Term, t: int) -> None:
        h = self.history.setdefault(fluent, [])
        if not any(ti == t and same(v, value) for ti, v in h):
            h.append((t, value))

    # the seed's fluents

    def ensure(self, fluent: str) -> None:
        state = self.done.get(fluent)
        if state:
            return
        if state is False:
            raise Failed("cycle")
        self.done[fluent] = False
        values = []
        for clause in self.assigns:
            c = rename(clause)
            assert isinstance(c.head, Compound)
            if str(c.head.args[0]) != fluent:
                continue
            s = unify(c.head.args[2], self.tick, {})
            if s is None:
                continue
            for s2 in self.solve([c.body], s, 0):
                v = resolve(c.head.args[1], s2)
                if not ground(v):
                    raise Failed("ground")
                values.append(v)
        for v in values:
            self.store(fluent, v, self.tick)
        self.done[fluent] = True

    def fluent_goal(self, name: str, args: tuple[Term, ...], s: Subst) -> Iterator[Subst]:  # noqa: C901, PLR0912
        t = walk(args[-1], s)
        if name != "assign" and type(t) is not int:
            raise Failed("time")
        if name == "assign" and not isinstance(t, Var) and type(t) is not int:
            return
        f = resolve(args[0], s)
        if ground(f):
            keys = [str(f)]
        else:
            for c in self.assigns:
                assert isinstance(c.head, Compound)
                self.ensure(str(c.head.args[0]))
            keys = list(self.history)
        for key in keys:
            now = isinstance(t, Var) or (t >= self.tick if name != "was" else t > self.tick)
            if now and any(isinstance(c.head, Compound) and str(c.head.args[0]) == key for c in self.assigns):
                self.ensure(key)
            h = self.history.get(key, [])
            if name == "assign":
                pairs = [(ti, v) for ti, v in h if isinstance(t, Var) or ti == t]
            else:
                times = [ti for ti, _ in h if (ti <= t if name == "val" else ti < t)]
                pairs = [(ti, v) for ti, v in h if times and ti == max(times)]
            fterm = _key_term(key, f)
            for ti, v in pairs:
                s2 = unify(args[0], fterm, s)
                s2 = s2 if s2 is None else unify(args[1], v, s2)
                if name == "was" and s2 is not None:
                    s2 = unify(args[2], ti, s2)
                if name == "assign" and s2 is not None:
                    s2 = unify(args[2], ti, s2)
                if s2 is not None:
                    yield s2

    # solving

    def solve(self, goals: list[Goal], s: Subst, depth: int) -> Iterator[Subst]:  # noqa: C901, PLR0912
        if not goals:
            yield s
            return
        g, rest = goals[0], goals[1:]
        if isinstance(g, Conj):
            yield from self.solve([*g.goals, *rest], s, depth)
            return
        if isinstance(g, Disj):
            for branch in g.goals:
                yield from self.solve([branch, *rest], s, depth)
            return
        if isinstance(g, Not):
            for _ in self.solve([g.goal], s, depth):
                return
            yield from self.solve(rest, s, depth)
            return
        term = g.term
        assert not isinstance(term, Var)
        ind = g.indicator
        args = term.args if isinstance(term, Compound) else ()
        name = term.functor if isinstance(term, Compound) else term.name
        if ind == "true/0":
            yield from self.solve(rest, s, depth)
        elif ind in {"fail/0", "false/0"}:
            return
        elif ind == "=/2":
            s2 = unify(args[0], args[1], s)
            if s2 is not None:
                yield from self.solve(rest, s2, depth)
        elif ind == "\\=/2":
            if unify(args[0], args[1], s) is None:
                yield from self.solve(rest, s, depth)
        elif ind == "is/2":
            s2 = unify(args[0], evaluate(args[1], s), s)
            if s2 is not None:
                yield from self.solve(rest, s2, depth)
        elif name in _COMPARE and len(args) == 2:
            if _COMPARE[name](evaluate(args[0], s), evaluate(args[1], s)):
                yield from self.solve(rest, s, depth)
        elif ind in {"val/3", "was/4", "assign/3"}:
            for s2 in self.fluent_goal(name, args, s):
                yield from self.solve(rest, s2, depth)
        else:
            self.steps += 1
            if depth > self.max_depth or self.steps > self.max_steps:
                raise Failed("limit")
            for clause in self.rules.get(ind, []):
                c = rename(clause)
                s2 = unify(c.head, term, s)
                if s2 is not None:
                    yield from self.solve([c.body, *rest], s2, depth + 1)
            for fact in self.facts.get(ind, []):
                s2 = unify(fact, term, s)
                if s2 is not None:
                    yield from self.solve(rest, s2, depth)

    def query(self, goal: Goal) -> list[dict[str, Term]]:
        """Every answer: each named variable not starting with ``_``, resolved."""
        names = []
        for call in _calls(goal):
            for v in _vars(call.term):
                if not v.startswith("_") and v not in names:
                    names.append(v)
        self.steps = 0
        head = Compound("q", tuple(Var(n) for n in names)) if names else Atom("q")
        renamed = rename(Clause(head, goal))  # unbound variables in answers have the clauses' kind of name
        outs = renamed.head.args if isinstance(renamed.head, Compound) else ()
        return [
            {n: resolve(v, s) for n, v in zip(names, outs, strict=True)}
            for s in self.solve([renamed.body], {}, 0)
        ]


def _key_term(key: str, pattern: Term) -> Term:
    from situated.rules import parse_term

    del pattern
    return parse_term(key)


def _calls(goal: Goal) -> Iterator[Call]:
    if isinstance(goal, Call):
        yield goal
    elif isinstance(goal, Conj | Disj):
        for g in goal.goals:
            yield from _calls(g)
    elif isinstance(goal, Not):
        yield from _calls(goal.goal)


def _vars(t: Term) -> Iterator[str]:
    if isinstance(t, Var):
        yield t.name
    elif isinstance(t, Compound):
        for a in t.args:
            yield from _vars(a)
