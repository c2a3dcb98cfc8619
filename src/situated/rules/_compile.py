"""Compiling clauses to Python closures, once, when an engine is built.

A compiled goal is one of two kinds:

- *deterministic*, ``det(env) -> bool``: built-ins such as ``is``, ``<``,
  ``=`` and negation, which succeed at most once;
- *general*, ``goal(env, depth) -> Result``: ``True`` or ``False`` when the
  goal turned out to have at most one solution (the common case, and no
  generator is made), else an iterator whose items are the solutions.

A clause's variables live in a list, its environment. A variable's first
occurrence in the head, or in a value matched from a fact, a table or a
fluent (outside any disjunction or negation), stores the value in its slot
without making a variable at all. Other bindings go on a trail: every
iterator undoes what was bound since it started before it tries its next
solution, and whoever starts a query undoes the rest.

Facts (the program's ground facts, the tick's inputs, externals) are matched
against the call's argument patterns directly. A non-recursive predicate
called from several places is *tabled*: its solutions for one pattern of
input arguments are computed once per engine version (a tick, or a change of
inputs) and then matched like facts.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from operator import itemgetter
from typing import Any, TypeAlias

from situated.rules._runtime import (
    Ref,
    Slot,
    deref,
    from_surface,
    index_key,
    instantiate,
    is_ground,
    resolve,
    undo,
    unify,
)
from situated.rules.errors import RuleRuntimeError
from situated.rules.fluents import FluentStore
from situated.rules.terms import (
    Atom,
    Call,
    Clause,
    Compound,
    Conj,
    Disj,
    Goal,
    Not,
    Term,
    Var,
    deeper_than,
    format_term,
    variables,
)

__all__ = ["SAME_ROWS", "Machine", "Pred", "compile_clause", "finalize", "ground_fact"]

Env: TypeAlias = list[Any]
Result: TypeAlias = "bool | Iterator[None]"
Det: TypeAlias = Callable[[Env], bool]
Gen: TypeAlias = Callable[[Env, int], Any]  # returns a Result
Matcher: TypeAlias = Callable[[Any, Env], bool]
Runner: TypeAlias = Callable[[tuple[Any, ...], int], Any]  # returns a Result
Guard: TypeAlias = Callable[[tuple[Any, ...]], bool]  # False: the clause cannot succeed on these arguments
Compiled: TypeAlias = tuple[str, Any]  # ("det", Det) or ("gen", Gen)
Builtin: TypeAlias = Callable[["ClauseCompiler", Call, "Status"], Compiled]

_PLAIN = object()  # a table entry: these solutions are not ground, so call the predicate


def _true(env: Env) -> bool:
    del env
    return True


def _false(env: Env) -> bool:
    del env
    return False


def each(r: Any) -> Iterator[None]:
    """The solutions of a Result, as an iterator (``True`` is one, ``False`` none)."""
    if r is True:
        return iter((None,))
    if r is False:
        return iter(())
    return r  # type: ignore[no-any-return]


class Machine:
    """The mutable state every compiled closure of one engine shares."""

    __slots__ = ("budget", "derived", "max_depth", "max_steps", "store", "tick", "trail", "version")

    def __init__(self, store: FluentStore, max_depth: int, max_steps: int) -> None:
        """A machine with an empty trail at tick 0."""
        self.trail: list[Ref] = []
        self.store = store
        self.max_depth = max_depth
        self.max_steps = max_steps
        self.budget = max_steps
        self.tick = 0
        self.version = 0
        self.derived = -1  # the version this tick's assignments were derived at


class Pred:
    """A predicate: its compiled clauses and facts, and ``solve(args, depth) -> Result``."""

    __slots__ = (
        "arity",
        "call_sites",
        "column",
        "external",
        "external_tick",
        "fact_index",
        "facts",
        "has_rules",
        "indicator",
        "line",
        "name",
        "recursive",
        "runners",
        "solve",
        "source",
        "static_facts",
        "table",
        "table_version",
    )

    def __init__(self, name: str, arity: int) -> None:
        """An empty predicate (no clauses, no facts)."""
        self.name = name
        self.arity = arity
        self.indicator = f"{format_term(Atom(name))}/{arity}"
        # (first-argument key or None for a variable, runner, guard or None), in program order;
        # the runner does not test the guard itself
        self.runners: list[tuple[Any, Runner, Guard | None]] = []
        self.static_facts: list[tuple[Any, ...]] = []
        self.facts: list[tuple[Any, ...]] = []
        self.fact_index: dict[Any, list[tuple[Any, ...]]] = {}
        self.external: Callable[[], Iterator[tuple[Any, ...]]] | None = None
        self.external_tick = -1
        self.has_rules = False  # set before any clause is compiled, unlike runners
        self.call_sites = 0
        self.recursive = False
        self.table: dict[Any, Any] = {}
        self.table_version = -1
        self.solve: Runner = _no_solutions
        self.source, self.line, self.column = "<engine>", 0, 0

    @property
    def fact_only(self) -> bool:
        """Whether the predicate is only facts (of the program, the tick, or Python)."""
        return not self.has_rules

    @property
    def tabled(self) -> bool:
        """Whether calls are answered from a table computed once per engine version."""
        return self.has_rules and self.call_sites > 1 and not self.recursive

    def reset_facts(self) -> None:
        """Back to the program's own facts (a new tick drops the last tick's inputs)."""
        self.facts[:] = self.static_facts  # the same list: compiled calls hold it
        self.fact_index.clear()
        for f in self.static_facts:
            self._index(f)

    def add_fact(self, fact: tuple[Any, ...]) -> None:
        """Add a ground fact (an input, or one the program states)."""
        self.facts.append(fact)
        self._index(fact)

    def _index(self, fact: tuple[Any, ...]) -> None:
        if fact:
            self.fact_index.setdefault(index_key(fact[0]), []).append(fact)

    def refresh(self, m: Machine) -> None:
        """Read an external predicate's facts, once a tick; the same rows as last time are kept."""
        if self.external is not None and self.external_tick != m.tick:
            self.external_tick = m.tick
            rows = self.external()
            if rows is SAME_ROWS:
                return
            self.reset_facts()
            for row in rows:
                self.add_fact(row)


#: What an external's reader returns when its rows are the very objects it returned last time.
SAME_ROWS: Any = object()


def _no_solutions(args: tuple[Any, ...], depth: int) -> bool:
    del args, depth
    return False


# -- predicate solvers -------------------------------------------------------


def too_deep(m: Machine, p: Pred) -> RuleRuntimeError:
    """The error for recursion past ``max_depth``."""
    return RuleRuntimeError(
        p.source,
        p.line,
        p.column,
        f"recursion deeper than {m.max_depth} calls in {p.indicator}: runaway recursion?",
    )


def too_long(m: Machine, p: Pred) -> RuleRuntimeError:
    """The error for more than ``max_steps`` calls."""
    return RuleRuntimeError(
        p.source,
        p.line,
        p.column,
        f"more than {m.max_steps} calls in one query, the last to {p.indicator}: runaway search?",
    )


def _unifier(n: int, trail: list[Ref]) -> Callable[[tuple[Any, ...], tuple[Any, ...]], bool]:
    if n == 0:
        return lambda a, f: True  # noqa: ARG005 - every closure of this kind takes the same arguments
    if n == 1:
        return lambda a, f: unify(a[0], f[0], trail)
    if n == 2:
        return lambda a, f: unify(a[0], f[0], trail) and unify(a[1], f[1], trail)
    return lambda a, f: all(unify(x, y, trail) for x, y in zip(a, f, strict=True))


def finalize(p: Pred, m: Machine) -> None:  # noqa: C901, PLR0915 - a compiler of specialised closures branches on every case
    """Build ``p.solve`` from its runners and facts."""
    trail = m.trail
    unify_all = _unifier(p.arity, trail)
    runners = [(g, r) for _, r, g in p.runners]
    facts = p.facts
    fact_index = p.fact_index
    external = p.external

    # First-argument index of the clauses: for each key, the clauses that may match.
    clause_index: dict[Any, list[tuple[Guard | None, Runner]]] = {}
    for k, _, _ in p.runners:
        if k is not None and k not in clause_index:
            clause_index[k] = [(g, r) for k2, r, g in p.runners if k2 is None or k2 == k]
    var_first = [(g, r) for k, r, g in p.runners if k is None]
    use_index = p.arity > 0 and len(runners) > 1 and bool(clause_index)

    def fact_candidates(args: tuple[Any, ...]) -> list[tuple[Any, ...]]:
        if not args:
            return facts
        a0 = deref(args[0])
        if type(a0) is Ref:
            return facts
        return fact_index.get(index_key(a0), [])

    def facts_from(candidates: list[tuple[Any, ...]], args: tuple[Any, ...]) -> Iterator[None]:
        mark = len(trail)
        for f in candidates:
            if unify_all(args, f):
                yield
            undo(trail, mark)

    if not runners:

        def solve_facts(args: tuple[Any, ...], depth: int) -> Any:
            # One step, as the fact goal in a query's own clause would take.
            del depth
            m.budget -= 1
            if m.budget < 0:
                raise too_long(m, p)
            if external is not None:
                p.refresh(m)
            candidates = fact_candidates(args)
            if len(candidates) == 1:
                return unify_all(args, candidates[0])
            if not candidates:
                return False
            return facts_from(candidates, args)

        p.solve = solve_facts
        return

    def many(
        candidates: list[tuple[Guard | None, Runner]], args: tuple[Any, ...], depth: int
    ) -> Iterator[None]:
        mark = len(trail)
        for guard, run in candidates:
            # Guards are tested in clause order: a failing one charges its fact goal's step.
            if guard is not None and not guard(args):
                continue
            r = run(args, depth)
            if r is True:
                yield
            elif r is not False:
                yield from r
            undo(trail, mark)
        if facts:
            yield from facts_from(fact_candidates(args), args)

    max_depth = m.max_depth  # fixed when the engine is built
    if len(runners) == 1 and external is None:
        ((only_guard, only_run),) = runners

        def solve_one(args: tuple[Any, ...], depth: int) -> Any:
            # The usual predicate: one clause. As solve_rules, with nothing to choose.
            if depth > max_depth:
                raise too_deep(m, p)
            m.budget -= 1
            if m.budget < 0:
                raise too_long(m, p)
            if facts:
                return many(runners, args, depth + 1)
            if only_guard is not None and not only_guard(args):
                return False
            return only_run(args, depth + 1)

        p.solve = solve_one
        return

    def solve_rules(args: tuple[Any, ...], depth: int) -> Any:
        if depth > max_depth:
            raise too_deep(m, p)
        m.budget -= 1
        if m.budget < 0:
            raise too_long(m, p)
        if external is not None:
            p.refresh(m)
        candidates = runners
        if use_index:
            a0 = deref(args[0])
            if type(a0) is not Ref:
                candidates = clause_index.get(index_key(a0), var_first)
        if facts:
            return many(candidates, args, depth + 1)
        # Leading clauses whose first goal finds no fact cannot succeed: they are
        # passed over in order (each charging its fact goal's step) before any runs.
        i, n = 0, len(candidates)
        while i < n:
            guard, run = candidates[i]
            if guard is not None and not guard(args):
                i += 1
                continue
            if i == n - 1:
                return run(args, depth + 1)
            return many([(None, run), *candidates[i + 1 :]], args, depth + 1)
        return False

    p.solve = solve_rules


# -- clauses -----------------------------------------------------------------


class Status:
    """What is known at a point in a clause body about each variable's slot."""

    __slots__ = ("known", "maybe", "top")

    def __init__(self, known: set[str], maybe: set[str], *, top: bool) -> None:
        """``known``: set to a value or a Ref; ``maybe``: possibly still ``None``."""
        self.known = known
        self.maybe = maybe
        # Outside any disjunction or negation, a variable's first value may be
        # stored in its slot: backtracking to before it re-runs that goal.
        self.top = top

    def branch(self) -> Status:
        """The status inside a disjunction's branch or a negation."""
        return Status(set(self.known), set(self.maybe), top=False)

    def copy(self) -> Status:
        """An independent copy."""
        return Status(set(self.known), set(self.maybe), top=self.top)

    def is_fresh(self, name: str) -> bool:
        """Whether ``name`` has no slot value on any path to here."""
        return name != "_" and name not in self.known and name not in self.maybe


def _has_vars(term: Term) -> bool:
    return any(True for _ in variables(term))


# Terms nested deeper than this are built and matched by one loop over a
# template (instantiate, unify) rather than by nested closures, which would
# recurse once per level when they run.
_DEEP = 32


class ClauseCompiler:
    """Compiles one clause (or query) against the engine's predicates."""

    def __init__(
        self, clause: Clause, preds: dict[str, Pred], m: Machine, builtins: dict[str, Builtin]
    ) -> None:
        """Prepare to compile ``clause``; nothing is compiled yet."""
        self.clause = clause
        self.preds = preds
        self.m = m
        self.trail = m.trail
        self.builtins = builtins
        self.slots: dict[str, int] = {}
        self.template: list[Any] = []

    @property
    def context(self) -> str:
        """Where an error happened: the rule and its line (made only for an error)."""
        return f"in rule {format_term(self.clause.head)} at line {self.clause.line}"

    # slots

    def slot(self, name: str) -> int:
        """The slot of variable ``name``, made on first use."""
        s = self.slots.get(name)
        if s is None:
            s = self.slots[name] = self.new_slot()
        return s

    def new_slot(self, value: Any = None) -> int:
        """A new slot holding ``value`` when the clause starts."""
        self.template.append(value)
        return len(self.template) - 1

    def error(self, goal: Call | None, message: str) -> RuleRuntimeError:
        """A runtime error at ``goal`` (or the clause), naming the rule."""
        line = goal.line if goal is not None and goal.line else self.clause.line
        column = goal.column if goal is not None and goal.line else self.clause.column
        return RuleRuntimeError(self.clause.source, line, column, f"{message}, {self.context}")

    # head

    def head_matcher(self, pattern: Term, seen: set[str]) -> Matcher | None:
        """A matcher of one head argument; ``None`` when anything matches (``_``)."""
        trail = self.trail
        if isinstance(pattern, Var):
            if pattern.name == "_":
                return None
            first = pattern.name not in seen
            seen.add(pattern.name)
            s = self.slot(pattern.name)
            if first:
                return _storer(s)
            return lambda a, env: unify(env[s], a, trail)
        if not isinstance(pattern, Compound) or not _has_vars(pattern):
            return _const_matcher(from_surface(pattern), trail)
        new = [v.name for v in variables(pattern) if v.name != "_" and v.name not in seen]
        new_slots = [self.slot(n) for n in dict.fromkeys(new)]
        if deeper_than(pattern, _DEEP):
            seen.update(new)
            return self._deep_matcher(pattern, new_slots)
        subs = [self.head_matcher(a, seen) for a in pattern.args]
        build = self.builder(pattern)
        return _struct_matcher(pattern.functor, subs, build, new_slots, trail)

    def _deep_matcher(self, pattern: Term, new_slots: list[int]) -> Matcher:
        """A matcher of a head argument too deep for nested matchers: unification with its copy."""
        trail, build = self.trail, self.builder(pattern)

        def deep(a: Any, env: Env) -> bool:
            for s in new_slots:
                env[s] = Ref()
            return unify(a, build(env), trail)

        return deep

    def compile_head(self) -> tuple[Any, Callable[[tuple[Any, ...], Env], bool] | None]:
        """(first-argument key, head matcher); no matcher when the head is distinct variables.

        Then the variables' slots are 0..n-1, in argument order.
        """
        head = self.clause.head
        args = head.args if isinstance(head, Compound) else ()
        names = [a.name for a in args if isinstance(a, Var)]
        if len(names) == len(args) and len(set(names)) == len(names) and "_" not in names:
            for n in names:
                self.slot(n)
            return None, None
        seen: set[str] = set()
        active = [(i, mt) for i, a in enumerate(args) if (mt := self.head_matcher(a, seen)) is not None]
        key = None
        if args and not isinstance(args[0], Var):
            key = index_key(from_surface(args[0], {}))
        return key, _all_match(active)

    # building terms from the environment

    def builder(self, term: Term) -> Callable[[Env], Any]:  # noqa: PLR0911 - one return per kind of term
        """A closure building ``term`` from slots already set (a fresh Ref for each ``_``)."""
        if isinstance(term, Var):
            if term.name == "_":
                return lambda env: Ref()  # noqa: ARG005 - every closure of this kind takes the same arguments
            return itemgetter(self.slot(term.name))
        if not isinstance(term, Compound) or not _has_vars(term):
            c = from_surface(term)
            return lambda env: c  # noqa: ARG005 - every closure of this kind takes the same arguments
        if deeper_than(term, _DEEP):
            slots = {v.name: Slot(self.slot(v.name)) for v in variables(term) if v.name != "_"}
            template = from_surface(term, slots)
            return lambda env: instantiate(template, env)
        f = term.functor
        subs = [self.builder(a) for a in term.args]
        if len(subs) == 1:
            (b0,) = subs
            return lambda env: (f, b0(env))
        if len(subs) == 2:
            b0, b1 = subs
            return lambda env: (f, b0(env), b1(env))
        return lambda env: (f, *[b(env) for b in subs])

    def prepare(self, terms: Sequence[Term], st: Status) -> Callable[[Env], None] | None:
        """Make every variable of ``terms`` hold a value or a Ref; ``None`` if nothing to do."""
        fresh: list[int] = []
        lazy: list[int] = []
        for name in dict.fromkeys(v.name for t in terms for v in variables(t)):
            if name == "_" or name in st.known:
                continue
            (lazy if name in st.maybe else fresh).append(self.slot(name))
            st.known.add(name)
            st.maybe.discard(name)
        if not fresh and not lazy:
            return None
        if not lazy and len(fresh) == 1:
            (s,) = fresh

            def prep_one(env: Env) -> None:
                env[s] = Ref()

            return prep_one

        def prep(env: Env) -> None:
            for s in fresh:
                env[s] = Ref()
            for s in lazy:
                if env[s] is None:
                    env[s] = Ref()

        return prep

    def arg_getter(self, args: Sequence[Term], st: Status) -> tuple[Callable[[Env], None] | None, Any]:
        """(preparation, getter): ``getter(env)`` is the tuple of call arguments."""
        prep = self.prepare(args, st)
        builds: list[tuple[int, Callable[[Env], Any]]] = []
        positions: list[int] = []
        for a in args:
            if isinstance(a, Var) and a.name != "_":
                positions.append(self.slot(a.name))
            elif isinstance(a, Var) or (isinstance(a, Compound) and _has_vars(a)):
                t = self.new_slot()
                builds.append((t, self.builder(a)))
                positions.append(t)
            else:
                positions.append(self.new_slot(from_surface(a)))
        if builds:
            before = prep

            def prep_builds(env: Env) -> None:
                if before is not None:
                    before(env)
                for t, b in builds:
                    env[t] = b(env)

            prep = prep_builds
        if not positions:
            return prep, lambda env: ()  # noqa: ARG005 - every closure of this kind takes the same arguments
        if len(positions) == 1:
            (p0,) = positions
            return prep, lambda env: (env[p0],)
        return prep, itemgetter(*positions)

    def value_matcher(self, pattern: Term, st: Status) -> Matcher | None:  # noqa: C901, PLR0911 - a compiler of specialised closures branches on every case
        """A matcher of a ground value (a fact, a table's answer, a fluent's value) against ``pattern``."""
        trail = self.trail
        if isinstance(pattern, Var):
            name = pattern.name
            if name == "_":
                return None
            s = self.slot(name)
            if name in st.known:

                def known(v: Any, env: Env) -> bool:
                    a = env[s]
                    ta = type(a)
                    if ta is str or ta is int or ta is float:  # unify's own test on constants
                        return a is v or (ta is type(v) and a == v)
                    return unify(a, v, trail)

                return known
            if name in st.maybe:
                st.known.add(name)
                st.maybe.discard(name)

                def lazy(v: Any, env: Env) -> bool:
                    if env[s] is None:
                        env[s] = Ref()
                    return unify(env[s], v, trail)

                return lazy
            st.known.add(name)
            if st.top:
                return _storer(s)

            def bind_new(v: Any, env: Env) -> bool:
                r = env[s] = Ref()
                r.ref = v
                trail.append(r)
                return True

            return bind_new
        if not isinstance(pattern, Compound) or not _has_vars(pattern):
            return _const_matcher(from_surface(pattern), trail)
        if deeper_than(pattern, _DEEP):
            names = [n for n in dict.fromkeys(v.name for v in variables(pattern)) if n != "_"]
            fresh_slots = [self.slot(n) for n in names if n not in st.known and n not in st.maybe]
            lazy_slots = [self.slot(n) for n in names if n in st.maybe]
            st.known.update(names)
            st.maybe.difference_update(names)
            build = self.builder(pattern)

            def deep(v: Any, env: Env) -> bool:
                for s in fresh_slots:
                    env[s] = Ref()
                for s in lazy_slots:
                    if env[s] is None:
                        env[s] = Ref()
                return unify(build(env), v, trail)

            return deep
        f, n = pattern.functor, len(pattern.args) + 1
        subs = [self.value_matcher(a, st) for a in pattern.args]
        active = [(i + 1, mt) for i, mt in enumerate(subs) if mt is not None]
        # Values matched here are ground (facts, tables, fluents): no Ref to follow.
        if len(active) == 2:
            (i0, m0), (i1, m1) = active

            def match2(v: Any, env: Env) -> bool:
                return type(v) is tuple and len(v) == n and v[0] == f and m0(v[i0], env) and m1(v[i1], env)

            return match2

        args_match = _all_match(active)

        def match(v: Any, env: Env) -> bool:
            return type(v) is tuple and len(v) == n and v[0] == f and args_match(v, env)

        return match

    # body

    def compile_body(self, goal: Goal, st: Status) -> Compiled:
        """("det", det) or ("gen", gen) for ``goal``."""
        if isinstance(goal, Conj):
            return self.compile_conj(goal.goals, st)
        if isinstance(goal, Disj):
            return self.compile_disj(goal.goals, st)
        if isinstance(goal, Not):
            return self.compile_not(goal, st)
        return self.compile_call(goal, st)

    def compile_conj(self, goals: Sequence[Goal], st: Status) -> Compiled:
        """Goals in sequence; runs of deterministic goals become one test."""
        groups: list[Compiled] = []
        for g in goals:
            kind, fn = self.compile_body(g, st)
            if kind == "det" and groups and groups[-1][0] == "det":
                groups[-1] = ("det", _and(groups[-1][1], fn))
            else:
                groups.append((kind, fn))
        if not groups:
            return "det", _true
        rest = groups[-1]
        for kind, fn in reversed(groups[:-1]):
            rest = _then(kind, fn, rest)
        return rest

    def compile_disj(self, goals: Sequence[Goal], st: Status) -> Compiled:
        """Each branch in turn, undoing the last one's bindings first."""
        branches: list[Gen] = []
        known_after: set[str] | None = None
        touched: set[str] = set()
        for g in goals:
            b = st.branch()
            branches.append(as_gen(self.compile_body(g, b)))
            new = b.known - st.known
            touched |= new | (b.maybe - st.maybe)
            known_after = new if known_after is None else known_after & new
        known_after = known_after or set()
        st.known |= known_after
        st.maybe |= touched - known_after
        trail = self.trail

        def disj(env: Env, depth: int) -> Iterator[None]:
            mark = len(trail)
            for b in branches:
                r = b(env, depth)
                if r is True:
                    yield
                elif r is not False:
                    yield from r
                undo(trail, mark)

        return "gen", disj

    def compile_not(self, goal: Not, st: Status) -> Compiled:
        """Negation as failure: no solution, and nothing stays bound."""
        b = st.branch()
        kind, fn = self.compile_body(goal.goal, b)
        st.maybe |= (b.known | b.maybe) - st.known
        trail = self.trail
        if kind == "det":
            inner: Det = fn

            def not_det(env: Env) -> bool:
                mark = len(trail)
                ok = inner(env)
                undo(trail, mark)
                return not ok

            return "det", not_det
        gen: Gen = fn

        def not_gen(env: Env) -> bool:
            mark = len(trail)
            r = gen(env, 0)
            found = r if type(r) is bool else next(r, False) is None
            undo(trail, mark)
            return not found

        return "det", not_gen

    def compile_call(self, goal: Call, st: Status) -> Compiled:
        """A built-in, a fact lookup, a tabled call or a plain call."""
        term = goal.term
        if isinstance(term, Var):
            raise self.error(goal, f"cannot call the variable {term.name} as a goal")
        special = self.builtins.get(goal.indicator)
        if special is not None:
            return special(self, goal, st)
        pred = self.preds[goal.indicator]
        args = term.args if isinstance(term, Compound) else ()
        if pred.fact_only:
            return "gen", self.fact_call(pred, args, st)
        if pred.tabled:
            return "gen", self.tabled_call(pred, args, st)
        prep, getter = self.arg_getter(args, st)
        return "gen", _call(pred, prep, getter)

    def fact_call(self, pred: Pred, args: Sequence[Term], st: Status) -> Gen:  # noqa: C901 - a compiler of specialised closures branches on every case
        """Match the facts (indexed on the first argument) against the call's patterns."""
        m, trail = self.m, self.trail
        facts, index = pred.facts, pred.fact_index
        first = args[0] if args else None
        key_of: Callable[[Env], Any] | None = None
        static_key: Any = None
        if isinstance(first, Var) and first.name in st.known | st.maybe:
            key_of = self.builder(first)
        elif first is not None and not isinstance(first, Var):
            static_key = index_key(from_surface(first, {}))
        match = _match_all([self.value_matcher(a, st) for a in args])
        external = pred if pred.external is not None else None

        def candidates(env: Env) -> list[tuple[Any, ...]]:
            if external is not None:
                external.refresh(m)
            if static_key is not None:
                return index.get(static_key, [])
            if key_of is not None:
                a0 = key_of(env)
                if type(a0) is Ref:
                    a0 = deref(a0)
                if a0 is not None and type(a0) is not Ref:
                    return index.get(index_key(a0), [])
            return facts

        def facts_gen(cands: list[tuple[Any, ...]], env: Env) -> Iterator[None]:
            mark = len(trail)
            for f in cands:
                if match(f, env):
                    yield
                undo(trail, mark)

        def fact_goal(env: Env, depth: int) -> Any:
            # One step, as a call to a predicate: backtracking over facts is bounded by max_steps.
            del depth
            m.budget -= 1
            if m.budget < 0:
                raise too_long(m, pred)
            cands = candidates(env)
            if len(cands) == 1:
                return match(cands[0], env)
            if not cands:
                return False
            return facts_gen(cands, env)

        return fact_goal

    def tabled_call(self, pred: Pred, args: Sequence[Term], st: Status) -> Gen:  # noqa: C901, PLR0915 - a compiler of specialised closures branches on every case
        """Answer from the predicate's table for this tick, computing it on first use."""
        m, trail = self.m, self.trail
        plain_prep, plain_getter = self.arg_getter(args, st.copy())
        plain = _call(pred, plain_prep, plain_getter)
        inputs: list[tuple[int, Callable[[Env], Any]]] = []
        outputs: list[tuple[int, Term]] = []
        for i, a in enumerate(args):
            names = {v.name for v in variables(a)}
            if all(n != "_" and (n in st.known or n in st.maybe) for n in names):
                inputs.append((i, self.builder(a)))
            else:
                outputs.append((i, a))
        match = _match_all([self.value_matcher(a, st) for _, a in outputs])
        out_positions = [i for i, _ in outputs]
        n = len(args)
        table = pred.table

        single = inputs[0][1] if len(inputs) == 1 else None

        def key_of(env: Env) -> tuple[Any, ...] | None:
            if single is not None:
                # One input, an atom or a number: the usual call with T bound.
                v = single(env)
                tv = type(v)
                if tv is int or tv is str or tv is float:
                    return (v,)
            key = []
            for _, b in inputs:
                v = b(env)
                if v is None:
                    return None
                v = resolve(v)
                if not is_ground(v):
                    return None
                key.append(v)
            return tuple(key)

        def compute(key: tuple[Any, ...], depth: int) -> Any:
            call_args: list[Any] = [None] * n
            for (i, _), v in zip(inputs, key, strict=True):
                call_args[i] = v
            outs = [Ref() for _ in out_positions]
            for i, r in zip(out_positions, outs, strict=True):
                call_args[i] = r
            mark = len(trail)
            solutions: list[tuple[Any, ...]] = []
            try:
                r = pred.solve(tuple(call_args), depth)
                if r is False:  # the usual case of a test that fails: no iterator to make
                    return solutions
                for _ in each(r):
                    sol = tuple(resolve(r) for r in outs)
                    if not all(is_ground(v) for v in sol):
                        return _PLAIN
                    solutions.append(sol)
            finally:
                undo(trail, mark)
            return solutions

        def answers(sols: list[tuple[Any, ...]], env: Env) -> Iterator[None]:
            mark = len(trail)
            for s in sols:
                if match(s, env):
                    yield
                undo(trail, mark)

        def tabled(env: Env, depth: int) -> Any:
            key = key_of(env)
            if key is None:
                return plain(env, depth)
            if pred.table_version != m.version:
                table.clear()
                pred.table_version = m.version
            sols = table.get(key)
            if sols is None:
                sols = table[key] = compute(key, depth)
            elif sols is not _PLAIN:  # answered from the table: one step, as the call took
                m.budget -= 1
                if m.budget < 0:
                    raise too_long(m, pred)
            if sols is _PLAIN:
                return plain(env, depth)
            if len(sols) == 1:
                return match(sols[0], env)
            if not sols:
                return False
            return answers(sols, env)

        return tabled


def _storer(s: int) -> Matcher:
    def store(v: Any, env: Env) -> bool:
        env[s] = v
        return True

    return store


def _call(pred: Pred, prep: Callable[[Env], None] | None, getter: Any) -> Gen:
    if prep is None:

        def call(env: Env, depth: int) -> Any:
            return pred.solve(getter(env), depth)

        return call

    def call_prepared(env: Env, depth: int) -> Any:
        prep(env)
        return pred.solve(getter(env), depth)

    return call_prepared


def _and(a: Det, b: Det) -> Det:
    return lambda env: a(env) and b(env)


def as_gen(compiled: Compiled) -> Gen:
    """A general goal for either kind."""
    kind, fn = compiled
    if kind == "gen":
        return fn  # type: ignore[no-any-return]
    det: Det = fn

    def once(env: Env, depth: int) -> bool:
        del depth
        return det(env)

    return once


def _then(kind: str, fn: Any, rest: Compiled) -> Compiled:  # noqa: C901 - a compiler of specialised closures branches on every case
    """``fn`` followed by ``rest``; a generator only when ``fn`` had several solutions."""
    rkind, rfn = rest
    if kind == "det":
        test: Det = fn
        if rkind == "det":
            return "det", _and(test, rfn)
        after: Gen = rfn

        def det_then(env: Env, depth: int) -> Any:
            return after(env, depth) if test(env) else False

        return "gen", det_then
    first: Gen = fn
    if rkind == "det":
        last: Det = rfn

        def each_then_det(r: Iterator[None], env: Env) -> Iterator[None]:
            for _ in r:
                if last(env):
                    yield

        def then_det(env: Env, depth: int) -> Any:
            r = first(env, depth)
            if r is True:
                return last(env)
            if r is False:
                return False
            return each_then_det(r, env)

        return "gen", then_det
    tail: Gen = rfn

    def each_then(r: Iterator[None], env: Env, depth: int) -> Iterator[None]:
        for _ in r:
            r2 = tail(env, depth)
            if r2 is True:
                yield
            elif r2 is not False:
                yield from r2

    def then(env: Env, depth: int) -> Any:
        r = first(env, depth)
        if r is True:
            return tail(env, depth)
        if r is False:
            return False
        return each_then(r, env, depth)

    return "gen", then


def _const_matcher(c: Any, trail: list[Ref]) -> Matcher:
    tc = type(c)
    if tc is str or tc is int or tc is float:

        def constant(a: Any, env: Env) -> bool:  # noqa: ARG001 - every closure of this kind takes the same arguments
            if type(a) is Ref:
                a = deref(a)
                if type(a) is Ref:
                    a.ref = c
                    trail.append(a)
                    return True
            return type(a) is tc and a == c

        return constant
    return lambda a, env: unify(a, c, trail)  # noqa: ARG005 - every closure of this kind takes the same arguments


def _struct_matcher(
    f: str,
    subs: list[Matcher | None],
    build: Callable[[Env], Any],
    new_slots: list[int],
    trail: list[Ref],
) -> Matcher:
    n = len(subs) + 1
    args_match = _all_match([(i + 1, mt) for i, mt in enumerate(subs) if mt is not None])

    def match(a: Any, env: Env) -> bool:
        if type(a) is tuple:  # the usual case, a value from a fact or a fluent: no Ref to follow
            return len(a) == n and a[0] == f and args_match(a, env)
        a = deref(a)
        if type(a) is tuple:
            return len(a) == n and a[0] == f and args_match(a, env)
        if type(a) is Ref:
            for s in new_slots:
                env[s] = Ref()
            a.ref = build(env)
            trail.append(a)
            return True
        return False

    return match


def _all_match(active: list[tuple[int, Matcher]]) -> Callable[[tuple[Any, ...], Env], bool]:
    if not active:
        return lambda args, env: True  # noqa: ARG005 - every closure of this kind takes the same arguments
    if len(active) == 1:
        ((i0, m0),) = active
        return lambda args, env: m0(args[i0], env)
    if len(active) == 2:
        (i0, m0), (i1, m1) = active
        return lambda args, env: m0(args[i0], env) and m1(args[i1], env)
    if len(active) == 3:
        (i0, m0), (i1, m1), (i2, m2) = active
        return lambda args, env: m0(args[i0], env) and m1(args[i1], env) and m2(args[i2], env)
    return lambda args, env: all(mt(args[i], env) for i, mt in active)


def _match_all(matchers: list[Matcher | None]) -> Callable[[tuple[Any, ...], Env], bool]:
    return _all_match([(i, mt) for i, mt in enumerate(matchers) if mt is not None])


def compile_clause(
    clause: Clause, preds: dict[str, Pred], m: Machine, builtins: dict[str, Builtin], *, probe: bool = False
) -> tuple[Any, Runner, Guard | None]:
    """(first-argument key, runner, guard) of ``clause``: ``runner(args, depth)`` is a Result.

    When there is a guard, the runner may be called only on arguments the guard accepts.
    With ``probe`` (an ``assign`` clause, called with its fluent and value unbound),
    the head cannot fail, so the clause may be guarded whatever its head.
    """
    cc = ClauseCompiler(clause, preds, m, builtins)
    key, head = cc.compile_head()
    st = Status(set(cc.slots), set(), top=True)
    body: Gen | None = None
    if clause.body != Conj(()):
        body = as_gen(cc.compile_body(clause.body, st))
    template = cc.template
    n_head = len(clause.head.args) if isinstance(clause.head, Compound) else 0
    pad = template[n_head:]
    guard = _first_goal_guard(clause, preds, m, builtins) if probe or head is None else None
    return key, _runner(head, body, template, pad), guard


def _runner(
    head: Callable[[tuple[Any, ...], Env], bool] | None, body: Gen | None, template: Env, pad: Env
) -> Runner:
    if head is None:
        if body is None:

            def fact(args: tuple[Any, ...], depth: int) -> bool:
                del args, depth
                return True

            return fact
        run_body = body

        def run_simple(args: tuple[Any, ...], depth: int) -> Any:
            return run_body([*args, *pad], depth)

        return run_simple

    match_head = head
    if body is None:

        def run_fact(args: tuple[Any, ...], depth: int) -> bool:
            del depth
            return match_head(args, template.copy())

        return run_fact
    run = body

    def run_clause(args: tuple[Any, ...], depth: int) -> Any:
        env = template.copy()
        return run(env, depth) if match_head(args, env) else False

    return run_clause


def _first_goal(goal: Goal) -> Goal:
    while isinstance(goal, Conj) and goal.goals:
        goal = goal.goals[0]
    return goal


def _first_goal_guard(  # noqa: C901 - one test per kind of first argument
    clause: Clause, preds: dict[str, Pred], m: Machine, builtins: dict[str, Builtin]
) -> Guard | None:
    """A quick test that the clause can succeed, from its first goal, if that looks up facts.

    A clause whose body starts with a call to a predicate made only of facts
    (an input such as ``arrived(T)``) fails when no fact can match the call's
    first argument. It is guarded only when its head cannot fail (distinct
    variables), so nothing before that goal can bind, fail or raise: failing
    at once, after charging the fact goal's step, is exactly what solving
    would do, without making the clause's environment.
    """
    first = _first_goal(clause.body)
    if not isinstance(first, Call) or isinstance(first.term, Var):
        return None
    ind = first.indicator
    pred = preds.get(ind)
    if ind in builtins or pred is None or not pred.fact_only or pred.external is not None:
        return None
    facts, index = pred.facts, pred.fact_index
    call_args = first.term.args if isinstance(first.term, Compound) else ()
    head_args = clause.head.args if isinstance(clause.head, Compound) else ()

    def fails() -> bool:
        m.budget -= 1  # the fact goal's step
        if m.budget < 0:
            raise too_long(m, pred)
        return False

    if call_args:
        a0 = call_args[0]
        if not _has_vars(a0):
            static = index_key(from_surface(a0))
            return lambda args: static in index or fails()  # noqa: ARG005 - every guard takes the call's arguments
        position = next(
            (i for i, h in enumerate(head_args) if isinstance(a0, Var) and a0.name != "_" and h == a0), None
        )
        if position is not None:
            k = position

            def keyed(args: tuple[Any, ...]) -> bool:
                a = args[k]
                if type(a) is int:  # the usual case, the time: index_key's own key
                    return (False, a) in index or fails()
                if type(a) is Ref:
                    a = deref(a)
                    if type(a) is Ref:
                        return bool(facts) or fails()
                return index_key(a) in index or fails()

            return keyed
    return lambda args: bool(facts) or fails()  # noqa: ARG005 - every guard takes the call's arguments


def ground_fact(clause: Clause) -> tuple[Any, ...] | None:
    """The runtime arguments of a ground fact, or ``None`` if the clause is not one."""
    if clause.body != Conj(()):
        return None
    head = clause.head
    args = head.args if isinstance(head, Compound) else ()
    if any(_has_vars(a) for a in args):
        return None
    return tuple(from_surface(a) for a in args)


def calls_of(goal: Goal) -> Iterator[Call]:
    """Every call in ``goal``, left to right."""
    if isinstance(goal, Call):
        yield goal
    elif isinstance(goal, Conj | Disj):
        for g in goal.goals:
            yield from calls_of(g)
    elif isinstance(goal, Not):
        yield from calls_of(goal.goal)


def mark_recursion(clauses: dict[str, list[Clause]], preds: dict[str, Pred]) -> None:
    """Count each predicate's call sites and mark those on a cycle of calls."""
    graph: dict[str, set[str]] = {}
    for ind, cs in clauses.items():
        for c in cs:
            for call in calls_of(c.body):
                p = preds.get(call.indicator)
                if p is not None:
                    p.call_sites += 1
                    graph.setdefault(ind, set()).add(call.indicator)
    for ind, p in preds.items():
        # Depth-first search for a path back to ind.
        stack, seen = list(graph.get(ind, ())), set()
        while stack:
            x = stack.pop()
            if x == ind:
                p.recursive = True
                break
            if x not in seen:
                seen.add(x)
                stack.extend(graph.get(x, ()))
