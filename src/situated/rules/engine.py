"""The engine: a compiled rule program run tick by tick.

One tick ``T`` runs in this order:

1. :meth:`Engine.begin_tick` drops the previous tick's input facts. Inputs for
   ``T`` then enter: facts of declared input predicates (:meth:`Engine.add_fact`)
   and assignments of declared input fluents (:meth:`Engine.assign_input`). They
   may come in several phases; each invalidates what was derived from the last.
2. The assignments for ``T`` are derived: every ``assign(F, V, T)`` clause is
   solved with ``T`` bound, and the results are stored at ``T`` together. Their
   bodies therefore see the inputs at ``T`` and the fluents' history before
   ``T``, never each other's results at ``T``.
3. Queries (:class:`Query`) read the outputs; a query derives step 2 first if
   the inputs changed since it was last done.

Time 0 is derived when the engine is built: the program's ``assign(..., 0)``
facts are stored then. Input facts last one tick; fluents keep their whole
history. What holds at ``T`` depends only on facts at ``T`` and the history
before ``T``, so a rule layer is causal by construction.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from situated.rules._builtins import BUILTINS
from situated.rules._codegen import CodeGen, NeedsDerivation, Space
from situated.rules._compile import (
    SAME_ROWS,
    Guard,
    Machine,
    Pred,
    Runner,
    compile_clause,
    each,
    finalize,
    ground_fact,
    mark_recursion,
)
from situated.rules._runtime import CyclicTermError, Ref, from_python, is_ground, resolve, to_python, undo
from situated.rules.check import Diagnostic, check_program
from situated.rules.errors import RuleLoadError, RuleRuntimeError, UndefinedPredicateError
from situated.rules.fluents import FluentStore
from situated.rules.parser import parse_query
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
    Var,
    format_term,
    variables,
)

__all__ = ["Engine", "External", "Query", "SimulationStep"]

External = Callable[[], Iterable[Sequence[object]]]
"""A predicate implemented in Python: called (at most once a tick) for its current facts.

For ``at/2`` it returns rows such as ``("o109", (100.0, 10.0))``.
"""


def _calls(goal: Goal) -> Iterator[Call]:
    if isinstance(goal, Call):
        yield goal
    elif isinstance(goal, Conj | Disj):
        for g in goal.goals:
            yield from _calls(g)
    elif isinstance(goal, Not):
        yield from _calls(goal.goal)


class Engine:
    """A rule program compiled for solving; see the module docstring for the tick order.

    Raises :class:`~situated.rules.errors.RuleLoadError` (or its subclass
    :class:`~situated.rules.errors.UndefinedPredicateError`) when the program
    has errors; its warnings are kept in :attr:`diagnostics`.

    ``max_depth`` bounds the nesting of predicate calls and ``max_steps`` the
    calls made by one query or one derivation; past either, solving stops with
    a :class:`~situated.rules.errors.RuleRuntimeError` naming the predicate.

    With ``codegen`` (the default), queries and assignments whose modes the
    code generator handles run as generated Python functions (see
    :mod:`situated.rules._codegen`); without it, everything runs on the
    compiled closures, the reference the generated code is tested against.
    """

    def __init__(
        self,
        program: Program,
        externals: Mapping[str, External] | None = None,
        *,
        max_depth: int = 200,
        max_steps: int = 1_000_000,
        codegen: bool = True,
    ) -> None:
        """Check and compile ``program``, then derive time 0."""
        externals = dict(externals or {})
        diagnostics = _checked(program, externals)
        for d in program.declared(DeclKind.EXTERNAL):
            if d.indicator not in externals:
                message = f"external {d.indicator} is declared but not supplied to the engine"
                diagnostics.append(Diagnostic("error", d.source, d.line, d.column, message, "external"))
        errors = [d for d in diagnostics if d.severity == "error"]
        if errors:
            cls = UndefinedPredicateError if errors[0].code == "undefined-predicate" else RuleLoadError
            raise cls(diagnostics)
        self.program = program
        self.diagnostics: tuple[Diagnostic, ...] = tuple(diagnostics)
        self.fluents = FluentStore()
        self._m = m = Machine(self.fluents, max_depth, max_steps)
        self._preds: dict[str, Pred] = {}
        self._inputs: dict[str, Pred] = {}
        self._inputs_by_name: dict[tuple[str, int], Pred] = {}
        self._input_list: list[Pred] = []
        self.input_fluents = frozenset(d.name for d in program.declared(DeclKind.INPUT) if d.arity is None)
        # (clause, the tick it is for when its head fixes one, generated code or None)
        self._assign: list[tuple[Clause, int | None, Callable[..., Any] | None]] = []
        # The closures, built when first needed: (runner, guard) of each assign clause.
        self._closures: list[tuple[Runner, Guard | None]] | None = None
        self._rules: list[tuple[Pred, Clause]] = []
        self._space: Space | None = None
        self._derived_keys: list[Any] = []
        # The assign clauses when every one has generated code, else None.
        self._all_fast: list[tuple[Clause, int | None, Callable[..., Any]]] | None = None
        self._queries: dict[str, Query] = {}
        # Every assign clause in one generated function of the tick, when each has generated code.
        self._derive_all: Callable[[int, list[Any]], None] | None = None
        self._build(program, externals, codegen=codegen)
        inputs = self._input_list
        self._plain_inputs = [(p.facts, p.fact_index) for p in inputs if not p.static_facts]
        self._static_inputs = [p for p in inputs if p.static_facts]
        self.derive_assignments()
        del m

    # -- building ------------------------------------------------------------

    def _pred(self, indicator: str) -> Pred:
        p = self._preds.get(indicator)
        if p is None:
            name, _, arity = indicator.rpartition("/")
            p = self._preds[indicator] = Pred(name, int(arity))
        return p

    def _build(self, program: Program, externals: dict[str, External], *, codegen: bool) -> None:  # noqa: C901, PLR0912 - a compiler of specialised closures branches on every case
        layout = _layout_for(program, externals)
        groups = layout.groups
        for d in program.declared(DeclKind.INPUT):
            if d.arity is not None:
                p = self._inputs[d.indicator] = self._pred(d.indicator)
                self._inputs_by_name[d.name, d.arity] = p
                p.source, p.line, p.column = d.source, d.line, d.column
        self._input_list = list(self._inputs.values())
        for ind, fn in externals.items():
            p = self._pred(ind)
            p.external = _external_rows(fn, p)
        for ind in groups:
            if ind != "assign/3":
                first = groups[ind][0]
                p = self._pred(ind)
                p.source, p.line, p.column = first.source, first.line, first.column
        # Which predicates are facts only, and which are called from several
        # places without recursion (tabled), must be known before compiling calls.
        rules: list[tuple[Pred, Clause]] = []
        for ind, clauses in groups.items():
            if ind == "assign/3":
                continue
            p = self._preds[ind]
            facts = layout.facts[ind]
            if facts is not None:
                p.static_facts = list(facts)
                p.reset_facts()
            else:
                rules.extend((p, c) for c in clauses)
                p.has_rules = True
        for ind, (sites, recursive) in layout.calls.items():
            p = self._preds[ind]
            p.call_sites, p.recursive = sites, recursive
        self._rules = rules
        gen = None
        if codegen:
            gen = _codegen_for(program, externals, self._preds, groups, set(self._inputs))
            extras = {
                "_DERIVE": self._derive_store,
                "_QREC": _query_recursion_error,
                "_DREC": self._derive_recursion_error,
            }
            self._space = Space(gen, self._preds, self._m, self.fluents.table(), extras)
        for i, c in enumerate(groups.get("assign/3", [])):
            fast = self._space.function(("d", i)) if self._space is not None else None
            self._assign.append((c, _fixed_time(c), fast))
        if all(fast is not None for _, _, fast in self._assign):
            self._all_fast = [(c, fixed, fast) for c, fixed, fast in self._assign if fast is not None]
            if self._space is not None and self._assign:
                self._derive_all = self._space.function(("D",))
        # The closures raise the program's compile-time errors: built at once the
        # first time, and after that (a reset's fresh engine) only if needed.
        if gen is None or not gen.closures_ok:
            self._build_closures()
            if gen is not None:
                gen.closures_ok = True

    def _build_closures(self) -> None:
        for p, c in self._rules:
            p.runners.append(compile_clause(c, self._preds, self._m, BUILTINS))
        closures = []
        for c, _, _ in self._assign:
            _, runner, guard = compile_clause(c, self._preds, self._m, BUILTINS, probe=True)
            closures.append((runner, guard))
        for p in self._preds.values():
            finalize(p, self._m)
        self._closures = closures

    # -- ticks and inputs ----------------------------------------------------

    @property
    def tick(self) -> int:
        """The current tick."""
        return self._m.tick

    def begin_tick(self, tick: int) -> None:
        """Start tick ``tick`` (later than the current one): the last tick's input facts go."""
        m = self._m
        if type(tick) is not int or tick <= m.tick:
            raise ValueError(f"tick {tick!r} must be an integer after the current tick {m.tick}")
        # The previous tick's assignments become history, derived if nobody asked yet.
        if m.derived != m.version:
            self._derive_store()
        if self._derived_keys:
            self._derived_keys = []
        for facts, index in self._plain_inputs:
            if facts:  # in place: compiled calls hold the list and the index
                facts.clear()
                index.clear()
        for p in self._static_inputs:
            if len(p.facts) != len(p.static_facts):
                p.reset_facts()
        m.tick = tick
        m.version += 1

    def add_fact(self, name: str, args: Sequence[object]) -> None:
        """Add the input fact ``name(args...)`` for the current tick.

        ``args`` are Python values or terms (see :func:`~situated.rules.terms.to_term`),
        e.g. ``engine.add_fact("whisker_sensor", ("off", 5))``.
        """
        p = self._inputs_by_name.get((name, len(args)))
        if p is None:
            indicator = f"{name}/{len(args)}"
            raise ValueError(f"{indicator} is not declared as an input (add ':- input {indicator}.')")
        values: list[Any] = []
        a: Any
        for a in args:
            ta = type(a)
            if ta is str or ta is int or ta is float:
                values.append(a)
            elif ta is tuple and len(a) == 2 and type(a[0]) is float and type(a[1]) is float:
                values.append((",", a[0], a[1]))
            else:
                values.append(_input_value(a))
        fact = tuple(values)
        if self._derived_keys:
            self._invalidate()
        else:
            self._m.version += 1
        p.facts.append(fact)
        if fact:  # Pred.add_fact, with index_key written out
            k: Any = fact[0]
            tk = type(k)
            key = k if tk is str else (k[0], len(k)) if tk is tuple else (tk is float, k)
            index = p.fact_index
            rows = index.get(key)
            if rows is None:
                index[key] = [fact]
            else:
                rows.append(fact)

    def fact_adder(self, name: str, arity: int) -> Callable[..., None]:  # noqa: C901 - the hot path, inlined
        """:meth:`add_fact` for ``name/arity`` as a function of the arguments, given positionally.

        ``engine.fact_adder("robot_pos", 2)((1.0, 2.0), 5)`` is
        ``engine.add_fact("robot_pos", ((1.0, 2.0), 5))``, without looking the
        predicate up on every call.
        """
        p = self._inputs_by_name.get((name, arity))
        if p is None or arity != 2:
            if p is None:
                self.add_fact(name, (None,) * arity)  # raises: not declared

            def add(*args: object) -> None:
                self.add_fact(name, args)

            return add
        facts, index, m = p.facts, p.fact_index, self._m
        last: list[Any] = [None, None]  # the last 2-tuple of floats given, and its term

        def add2(a0: Any, a1: Any) -> None:
            ta = type(a0)
            if ta is tuple:
                if a0 is last[0]:
                    v0 = last[1]
                elif len(a0) == 2 and type(a0[0]) is float and type(a0[1]) is float:
                    v0 = last[1] = (",", a0[0], a0[1])
                    last[0] = a0
                else:
                    v0 = _input_value(a0)
            elif ta is str or ta is int or ta is float:
                v0 = a0
            else:
                v0 = _input_value(a0)
            v1 = a1 if type(a1) is int else _input_value(a1)
            if self._derived_keys:
                self._invalidate()
            else:
                m.version += 1
            fact = (v0, v1)
            facts.append(fact)
            tk = type(v0)
            key = v0 if tk is str else (v0[0], len(v0)) if tk is tuple else (tk is float, v0)
            rows = index.get(key)
            if rows is None:
                index[key] = [fact]
            else:
                rows.append(fact)

        return add2

    def fluent_setter(self, fluent: object) -> Callable[[object], None]:
        """:meth:`assign_input` for the input fluent ``fluent``, as a function of the value.

        Given the very tuple of two floats as last time, it reuses that value's
        term: the fluent's two values are then one object, and comparing them is quick.
        """
        if fluent not in self.input_fluents:
            self.assign_input(fluent, None)  # raises: not declared
        store, m = self.fluents, self._m
        key = from_python(fluent)
        last: list[Any] = [None, None]

        def assign(value: object) -> None:
            tv = type(value)
            if tv is float or tv is int or tv is str:
                v: Any = value
            elif tv is tuple:
                if value is last[0]:
                    v = last[1]
                else:
                    v = last[1] = _input_value(value)
                    # Only a tuple of atoms and numbers cannot change inside.
                    last[0] = value if all(type(x) in _SCALARS for x in value) else None  # type: ignore[attr-defined]
            else:
                v = _input_value(value)
            if self._derived_keys:
                self._invalidate()
            else:
                m.version += 1
            h = store._histories.get(key)  # noqa: SLF001 - FluentStore.add, the usual case written out
            if h is not None and h.times[-1] < m.tick:
                h.times.append(m.tick)
                h.values.append(v)
            else:
                store.add(key, v, m.tick)

        return assign

    def assign_input(self, fluent: object, value: object) -> None:
        """Assign ``value`` to the declared input fluent ``fluent`` at the current tick."""
        if fluent not in self.input_fluents:
            raise ValueError(f"{fluent!r} is not declared as an input fluent (add ':- input {fluent}.')")
        tv = type(value)
        if tv is float or tv is int or tv is str:
            v: Any = value
        elif tv is tuple and len(value) == 2 and type(value[0]) is float and type(value[1]) is float:  # type: ignore[arg-type, index]
            v = (",", value[0], value[1])  # type: ignore[index]
        else:
            v = _input_value(value)
        if self._derived_keys:
            self._invalidate()
        else:
            self._m.version += 1
        self.fluents.add(fluent, v, self._m.tick)

    def derive(self) -> None:
        """:meth:`derive_assignments`, without making the list of what was new."""
        m = self._m
        if m.derived != m.version:
            self._derive_store()

    def _invalidate(self) -> None:
        """Inputs changed: forget this tick's derived assignments and cached answers."""
        if self._derived_keys:
            for key in reversed(self._derived_keys):
                self.fluents.pop(key)
            self._derived_keys = []
        self._m.version += 1

    # -- deriving ------------------------------------------------------------

    def derive_assignments(self) -> list[tuple[object, object]]:
        """Derive and store this tick's assignments (step 2); the new ones, as Python values.

        Nothing is done again until the inputs change.
        """
        m = self._m
        if m.derived == m.version:
            return []
        return [(to_python(f), to_python(v)) for f, v in self._derive_store()]

    def _derive_store(self) -> list[tuple[Any, Any]]:
        """Derive this tick's assignments now and store them; the new ones, as runtime terms."""
        m = self._m
        if self._derived_keys:
            self._invalidate()
        before = m.derived
        m.derived = m.version  # what the clauses read (inputs, history) is all there
        try:
            run = self._derive_all
            if run is not None:
                m.budget = m.max_steps
                made: list[tuple[Any, Any]] = []
                run(m.tick, made)
            else:
                made = self._derive(m)
        except BaseException:
            m.derived = before
            raise
        if not made:
            m.derived = m.version
            return made
        t = m.tick
        table = self.fluents.table()
        keys = self._derived_keys
        new = []
        for fv in made:
            f, v = fv
            h = table.get(f)  # FluentStore.add, the usual case written out
            if h is not None and h.times[-1] < t:
                h.times.append(t)
                h.values.append(v)
            elif not self.fluents.add(f, v, t):
                continue
            keys.append(f)
            new.append(fv)
        if new:
            m.version += 1  # the fluents changed: tables and answers made before are stale
        m.derived = m.version
        return new

    def _derive_recursion_error(self, i: int, error: RecursionError) -> RuleRuntimeError:
        clause = self._assign[i][0]
        return _recursion_error(clause.source, clause.line, clause.column, error)

    def _derive(self, m: Machine) -> list[tuple[Any, Any]]:  # noqa: C901, PLR0912 - the hot path, inlined
        t = m.tick
        made: list[tuple[Any, Any]] = []
        m.budget = m.max_steps
        plan = self._all_fast
        if plan is not None:  # the loop below, when every clause has generated code
            where = None
            try:
                for where, fixed, run in plan:  # noqa: B007 - ``where`` names the clause in the error
                    if fixed is None or fixed == t:
                        run(t, 0, made)
            except RecursionError as e:
                assert where is not None  # noqa: S101 - the clause being derived
                raise _recursion_error(where.source, where.line, where.column, e) from None
            return made
        trail = m.trail
        probe: Any = None
        for i, (clause, fixed, fast) in enumerate(self._assign):
            # Skipped clauses are those whose head or first goal would fail at once.
            if fixed is not None and fixed != t:
                continue
            if fast is not None:
                try:
                    fast(t, 0, made)
                except RecursionError as e:
                    raise _recursion_error(clause.source, clause.line, clause.column, e) from None
                continue
            if self._closures is None:
                self._build_closures()
            assert self._closures is not None  # noqa: S101 - just built
            runner, guard = self._closures[i]
            if probe is None:
                probe = (Ref(), Ref(), t)  # what a guard sees: the fluent and value are unbound
            if guard is not None and not guard(probe):
                continue
            fluent, value = Ref(), Ref()
            mark = len(trail)
            try:
                r = runner((fluent, value, t), 0)
                if r is False:
                    continue
                for _ in each(r):
                    f, v = resolve(fluent), resolve(value)
                    if not (is_ground(f) and is_ground(v)):
                        what = format_term(Compound("assign", (_show(f), _show(v), t)))
                        raise RuleRuntimeError(
                            clause.source, clause.line, clause.column, f"the assignment {what} is not ground"
                        )
                    made.append((f, v))
            except RecursionError as e:
                raise _recursion_error(clause.source, clause.line, clause.column, e) from None
            except CyclicTermError as e:
                raise RuleRuntimeError(clause.source, clause.line, clause.column, f"assign: {e}") from None
            finally:
                undo(trail, mark)
        return made

    # -- queries -------------------------------------------------------------

    def compile_query(self, goal: str | Goal) -> Query:
        """Compile ``goal`` (source text or a goal) once, to be run every tick."""
        if isinstance(goal, str):
            cached = self._queries.get(goal)
            if cached is not None:
                return cached
            parsed = _QUERY_GOALS.get(goal)
            if parsed is None:
                parsed = parse_query(goal, "<query>")
                if len(_QUERY_GOALS) >= _CACHE_SIZE:
                    _QUERY_GOALS.clear()
                _QUERY_GOALS[goal] = parsed
            query = Query(self, parsed)
            self._queries[goal] = query
            return query
        return Query(self, goal)

    def query(self, goal: str, **bindings: object) -> list[dict[str, object]]:
        """Every answer to ``goal`` now: a shortcut for ``compile_query(goal).all(...)``."""
        return self.compile_query(goal).all(**bindings)

    def simulate(
        self, from_tick: int, to_tick: int, show: Sequence[str | Query], *, time: str = "T"
    ) -> Iterator[SimulationStep]:
        """Run ticks ``from_tick..to_tick`` with no inputs; yield each tick's answers to ``show``.

        For whole-system programs, where the environment is rules too. The
        variable named ``time`` in each goal is bound to the tick.
        """
        queries = [q if isinstance(q, Query) else self.compile_query(q) for q in show]
        if from_tick < self.tick:
            raise ValueError(f"cannot simulate from tick {from_tick}: the engine is at tick {self.tick}")
        for t in range(from_tick, to_tick + 1):
            if t > self.tick:
                self.begin_tick(t)
            self.derive_assignments()
            answers = tuple(tuple(q.all(**({time: t} if time in q.variables else {}))) for q in queries)
            yield SimulationStep(t, tuple(q.text for q in queries), answers)

    # -- for queries ---------------------------------------------------------

    @property
    def version(self) -> int:
        """Changes whenever an input or the tick does: answers cached under it are current."""
        return self._m.version

    def _check_query(self, goal: Goal) -> None:
        for call in _calls(goal):
            term = call.term
            ind = call.indicator
            if isinstance(term, Var):
                continue
            if ind not in self._preds and ind not in BUILTINS:
                message = f"undefined predicate {ind} in the query"
                diag = Diagnostic("error", "<query>", call.line, call.column, message, "undefined-predicate")
                raise UndefinedPredicateError([diag])

    def _compile_query(self, goal: Goal, names: tuple[str, ...]) -> Pred:
        if self._closures is None:
            self._build_closures()
        head = Compound("$query", tuple(Var(n) for n in names)) if names else Atom("$query")
        clause = Clause(head, goal, "<query>", 1, 1)
        p = Pred("$query", len(names))
        p.source, p.line, p.column = "<query>", 1, 1
        p.has_rules = True
        p.runners.append(compile_clause(clause, self._preds, self._m, BUILTINS))
        finalize(p, self._m)
        return p


# A rule layer builds a fresh engine on every reset, from the same program and
# the same query texts: checking the program and parsing the queries are done
# once. Programs are immutable; the cache holds the program itself, so an id is
# never mistaken for another program's.
_CACHE_SIZE = 64
_CHECKS: dict[int, tuple[Program, frozenset[str], tuple[Diagnostic, ...]]] = {}
_CODEGENS: dict[int, tuple[Program, frozenset[str], CodeGen]] = {}


def _codegen_for(
    program: Program,
    externals: Mapping[str, External],
    preds: dict[str, Pred],
    groups: dict[str, list[Clause]],
    inputs: set[str],
) -> CodeGen:
    """The program's generated code, shared by the engines built from it."""
    names = frozenset(externals)
    hit = _CODEGENS.get(id(program))
    if hit is not None and hit[0] is program and hit[1] == names:
        return hit[2]
    gen = CodeGen(preds, groups, inputs)
    if len(_CODEGENS) >= _CACHE_SIZE:
        _CODEGENS.clear()
    _CODEGENS[id(program)] = (program, names, gen)
    return gen


_QUERY_GOALS: dict[str, Goal] = {}


class _Layout:
    """What an engine's build reads off its program alone, worked out once per program."""

    __slots__ = ("calls", "facts", "groups")

    def __init__(self, program: Program, externals: Mapping[str, External]) -> None:
        self.groups: dict[str, list[Clause]] = {}
        for c in program.clauses:
            self.groups.setdefault(c.indicator, []).append(c)
        # The ground facts of a predicate made only of them, else None.
        self.facts: dict[str, tuple[tuple[Any, ...], ...] | None] = {}
        for ind, clauses in self.groups.items():
            if ind != "assign/3":
                facts = [ground_fact(c) for c in clauses]
                ok = all(f is not None for f in facts)
                self.facts[ind] = tuple(f for f in facts if f is not None) if ok else None
        preds: dict[str, Pred] = {}
        names = [ind for ind in self.groups if ind != "assign/3"] + list(externals)
        names += [d.indicator for d in program.declared(DeclKind.INPUT) if d.arity is not None]
        for ind in names:
            if ind not in preds:
                name, _, arity = ind.rpartition("/")
                preds[ind] = Pred(name, int(arity))
        mark_recursion(self.groups, preds)
        # (call sites, recursive) of each predicate.
        self.calls = {ind: (p.call_sites, p.recursive) for ind, p in preds.items()}


_LAYOUTS: dict[int, tuple[Program, frozenset[str], _Layout]] = {}


def _layout_for(program: Program, externals: Mapping[str, External]) -> _Layout:
    names = frozenset(externals)
    hit = _LAYOUTS.get(id(program))
    if hit is not None and hit[0] is program and hit[1] == names:
        return hit[2]
    layout = _Layout(program, externals)
    if len(_LAYOUTS) >= _CACHE_SIZE:
        _LAYOUTS.clear()
    _LAYOUTS[id(program)] = (program, names, layout)
    return layout


def _checked(program: Program, externals: Mapping[str, External]) -> list[Diagnostic]:
    names = frozenset(externals)
    hit = _CHECKS.get(id(program))
    if hit is not None and hit[0] is program and hit[1] == names:
        return list(hit[2])
    diagnostics = check_program(program, externals)
    if len(_CHECKS) >= _CACHE_SIZE:
        _CHECKS.clear()
    _CHECKS[id(program)] = (program, names, tuple(diagnostics))
    return diagnostics


_NEVER = -1  # no tick is negative


def _fixed_time(clause: Clause) -> int | None:
    """The only tick an ``assign`` clause can hold at, when its head's time is not a variable.

    The time is always an integer when assignments are derived, so a head
    whose time is anything else but a variable or an integer never holds.
    """
    time = clause.head.args[2] if isinstance(clause.head, Compound) and len(clause.head.args) == 3 else None
    if time is None or isinstance(time, Var):
        return None
    if type(time) is int:
        return time
    return _NEVER


def _show(t: Any) -> Any:
    from situated.rules._runtime import to_surface

    return to_surface(t)


def _input_value(value: object) -> Any:
    """The runtime term of an input value, which must be ground."""
    tv = type(value)
    if tv is str or tv is float or tv is int:
        return value
    if isinstance(value, tuple) and len(value) == 2:  # positions, the most common input
        x, y = value[0], value[1]
        if type(x) is float and type(y) is float:
            return (",", x, y)
    term = from_python(value)
    if not is_ground(term):
        raise ValueError(f"the input {value!r} is not ground")
    return term


_SCALARS = (str, int, float)


def _external_rows(fn: External, p: Pred) -> Callable[[], Any]:
    """The external's rows as runtime terms, or ``SAME_ROWS`` when they are unchanged.

    Rows that are the very tuples of atoms and numbers returned last time (a
    list kept by the caller, say) cannot have changed, so they are not
    converted again.
    """
    last: list[Any] = []
    kept = [False]

    def rows() -> Any:
        got = fn()
        if kept[0] and type(got) is list and len(got) == len(last):
            for a, b in zip(got, last, strict=True):
                if a is not b:
                    break
            else:
                return SAME_ROWS
        raw = list(got)
        out = []
        for row in raw:
            if len(row) != p.arity:
                raise RuleRuntimeError(
                    p.source, p.line, p.column, f"external {p.indicator} returned the row {row!r}"
                )
            out.append(tuple(from_python(a) for a in row))
        last[:] = raw
        kept[0] = all(type(row) is tuple and all(type(a) in _SCALARS for a in row) for row in raw)
        return out

    return rows


def _query_recursion_error(error: RecursionError) -> RuleRuntimeError:
    return _recursion_error("<query>", 1, 1, error)


def _recursion_error(source: str, line: int, column: int, error: RecursionError) -> RuleRuntimeError:
    """Python's stack ran out before max_depth: name the deepest predicate being solved."""
    pred: Pred | None = None
    tb = error.__traceback__
    while tb is not None:
        for candidate in tb.tb_frame.f_locals.values():
            if isinstance(candidate, Pred) and candidate.name != "$query":
                pred = candidate
        tb = tb.tb_next
    if pred is not None:
        source, line, column = pred.source, pred.line, pred.column
    where = f" in {pred.indicator}" if pred is not None else ""
    return RuleRuntimeError(
        source,
        line,
        column,
        f"recursion too deep for Python's stack{where}: runaway recursion? (lower max_depth)",
    )


class Query:
    """A goal compiled once; run it with :meth:`first`, :meth:`all` or :meth:`holds`.

    Keyword arguments bind the goal's variables (``q.first(T=5)``); answers map
    every other named variable (not starting with ``_``) to its Python value.
    Answers are cached until the engine's inputs or tick change.
    """

    def __init__(self, engine: Engine, goal: Goal) -> None:
        """Compile ``goal`` against ``engine``'s predicates."""
        self.engine = engine
        self.goal = goal
        self.text = str(goal)
        names: list[str] = []
        for call in _calls(goal):
            for v in variables(call.term):
                if v.name != "_" and v.name not in names:
                    names.append(v.name)
        self.variables: tuple[str, ...] = tuple(names)
        self._shown = tuple(i for i, n in enumerate(names) if not n.startswith("_"))
        engine._check_query(goal)  # noqa: SLF001 - the engine's own helper
        self._solve: Runner | None = None  # the closures, compiled when first needed
        if engine._space is None or not _simple(goal):  # noqa: SLF001
            self._closures()  # they raise the goal's compile-time errors
        # A goal that is one call with distinct variables, such as steer(D, T),
        # calls the predicate directly: the same call the query's clause makes.
        self._direct = _direct_target(engine, goal, self.variables)
        m = engine._m  # noqa: SLF001 - the query is the engine's own helper
        if m.max_steps < 1 or m.max_depth < 0:
            self._direct = None  # the query's own predicate would stop at once: let it say so
        # For the names last bound: for each variable of the goal, the name
        # binding it, or None for a fresh variable.
        self._plan_names: set[str] | None = None
        self._plan_now: tuple[str | None, ...] = ()
        self._last_version = -1
        self._last_mode = -1
        self._last_bindings: dict[str, object] = {}
        self._last: Any = None
        # Generated code, for the names last bound: (names, bound in order, [holds, first, all]).
        space = engine._space  # noqa: SLF001 - the query is the engine's own helper
        self._space = space if m.max_steps >= 1 and m.max_depth >= 0 else None
        self._goal_id = space.gen.goal_key(goal) if space is not None else 0
        self._fast_names: Any = None
        self._fast_order: tuple[str, ...] = ()
        self._one: str | None = None
        self._fast: list[Any] = [None, None, None]
        self._shown_names = tuple(names[i] for i in self._shown)

    def __repr__(self) -> str:
        """The goal."""
        return f"Query({self.text!r})"

    def all(self, **bindings: object) -> list[dict[str, object]]:
        """Every answer, in order."""
        out = self._quick(bindings, _ALL)
        return list(self._answers(bindings, _ALL) if out is _UNSUITED else out)

    def first(self, **bindings: object) -> dict[str, object] | None:
        """The first answer, or ``None`` if there is none."""
        out = self._quick(bindings, _FIRST)
        if out is _UNSUITED:
            answers = self._answers(bindings, _FIRST)
            return dict(answers[0]) if answers else None
        return None if out is None else dict(out)

    def holds(self, **bindings: object) -> bool:
        """Whether the goal has an answer."""
        out = self._quick(bindings, _HOLDS)
        if out is _UNSUITED:
            return self._answers(bindings, _HOLDS) is True
        return out is True

    def holds_fn(self, *names: str) -> Callable[..., bool]:
        """:meth:`holds` as a function of the values of ``names``, given positionally.

        ``q.holds_fn("T")(5)`` is ``q.holds(T=5)``, without the keyword
        arguments, the answer cache or the checks made on every call.
        """
        return self._positional(names, _HOLDS)  # type: ignore[no-any-return]

    def first_fn(self, *names: str) -> Callable[..., tuple[object, ...] | None]:
        """:meth:`first` as a function of the values of ``names``, given positionally.

        The answer is a tuple of the values of :attr:`shown` (every named
        variable not starting with ``_``, in order), or ``None``:
        ``q.first_fn("T")(5)`` is ``tuple(q.first(T=5).values())``.
        """
        return self._positional(names, _FIRST)  # type: ignore[no-any-return]

    @property
    def shown(self) -> tuple[str, ...]:
        """The variables an answer binds: every named one not starting with ``_``, in order."""
        return self._shown_names

    def _positional(self, names: tuple[str, ...], mode: int) -> Any:  # noqa: C901 - the hot path, inlined
        self._plan(dict.fromkeys(names))  # checks the names
        if len(set(names)) != len(names):
            raise ValueError(f"{', '.join(names)}: a variable named twice")
        order = tuple(n for n in self.variables if n in names)
        key = ("q", self._goal_id, self.variables, frozenset(order), _STYLES[mode])
        fast = self._space.function(key) if self._space is not None else None
        shown = self._shown_names

        def slow(*values: object) -> Any:
            bindings = dict(zip(names, values, strict=True))
            if mode == _HOLDS:
                return self.holds(**bindings)
            answer = self.first(**bindings)
            return None if answer is None else tuple(answer[n] for n in shown)

        if fast is None or len(order) != len(names):
            return slow
        entry_key = ("e", self._goal_id, self.variables, names, _STYLES[mode])
        assert self._space is not None  # noqa: S101 - fast came from it
        if len(names) != 1:
            return self._space.entry(entry_key, slow) or slow
        engine = self.engine
        m = engine._m  # noqa: SLF001 - the query is the engine's own helper
        first = mode == _FIRST

        def run(v: Any) -> Any:
            if type(v) is not int and type(v) is not str and type(v) is not float:
                w = from_python(v)
                if not is_ground(w):
                    return slow(v)
                v = w
            # What the query's own predicate does first: one step, at depth 0.
            m.budget = m.max_steps - 1
            try:
                try:
                    r = fast(v, 1)
                except NeedsDerivation:
                    engine.derive_assignments()
                    m.budget = m.max_steps - 1
                    r = fast(v, 1)
            except RecursionError as e:
                raise _recursion_error("<query>", 1, 1, e) from None
            if not first:
                return r is True
            if r is None:
                return None
            out = []
            for x in r:
                tx = type(x)
                out.append(x if tx is float or tx is int or (tx is str and x != "[]") else to_python(x))
            return tuple(out)

        # An int (a time) is what is given nearly always: then one generated function does all.
        return self._space.entry(entry_key, run) or run

    def _closures(self) -> Runner:
        """The goal compiled to closures (the reference), when first needed."""
        p = self.engine._compile_query(self.goal, self.variables)  # noqa: SLF001 - the engine's own helper
        self._solve = p.solve
        return p.solve

    def _quick(self, bindings: dict[str, object], mode: int) -> Any:  # noqa: C901, PLR0912 - the hot path, inlined
        """The answers from the generated code, or ``_UNSUITED`` when it does not apply."""
        fast = self._fast[mode] if bindings.keys() == self._fast_names else None
        if fast is None:
            fast = self._generated(bindings, mode)
        if fast is _UNSUITED:
            return _UNSUITED
        m = self.engine._m  # noqa: SLF001 - the query is the engine's own helper
        # One answer is cached: asking again before the inputs change costs nothing.
        if m.version == self._last_version and mode == self._last_mode and bindings == self._last_bindings:
            return self._last
        one = self._one
        if one is not None:
            v = bindings[one]
            if type(v) is not int and type(v) is not str and type(v) is not float:
                v = from_python(v)
                if not is_ground(v):
                    return _UNSUITED
            values: Any = (v,)
        else:
            values = []
            for n in self._fast_order:
                v = bindings[n]
                if type(v) is not int and type(v) is not str and type(v) is not float:
                    v = from_python(v)
                    if not is_ground(v):
                        return _UNSUITED
                values.append(v)
        # What the query's own predicate does first: one step, at depth 0.
        m.budget = m.max_steps - 1
        try:
            try:
                r = fast(*values, 1)
            except NeedsDerivation:
                self.engine.derive_assignments()
                m.budget = m.max_steps - 1
                r = fast(*values, 1)
        except RecursionError as e:
            raise _recursion_error("<query>", 1, 1, e) from None
        if mode == _HOLDS:
            out: Any = r
        elif mode == _FIRST:
            out = None if r is None else {n: _python(v) for n, v in zip(self._shown_names, r, strict=True)}
        else:
            names = self._shown_names
            out = [{n: _python(v) for n, v in zip(names, row, strict=True)} for row in r]
        self._last_version = m.version
        self._last_mode = mode
        self._last_bindings = bindings
        self._last = out
        return out

    def _plan(self, bindings: dict[str, object]) -> tuple[str | None, ...]:
        names = self.variables
        unknown = sorted(set(bindings) - set(names))
        if unknown:
            raise ValueError(f"{', '.join(unknown)}: not variables of {self.text}")
        self._plan_names = set(bindings)
        self._plan_now = tuple(n if n in bindings else None for n in names)
        return self._plan_now

    def _answers(self, bindings: dict[str, object], mode: int) -> Any:  # noqa: C901, PLR0912 - one handler per kind of error
        engine = self.engine
        m = engine._m  # noqa: SLF001 - the query is the engine's own helper
        if m.derived != m.version:
            engine.derive_assignments()
        # One answer is cached: asking again before the inputs change costs nothing.
        if m.version == self._last_version and mode == self._last_mode and bindings == self._last_bindings:
            return self._last
        # The names bound decide which arguments are fresh variables, not their order.
        plan = self._plan_now if bindings.keys() == self._plan_names else self._plan(bindings)
        solve = self._solve if self._solve is not None else self._closures()
        args = tuple(
            [Ref() if n is None else (v if type(v := bindings[n]) is int else from_python(v)) for n in plan]
        )
        trail = m.trail
        mark = len(trail)
        m.budget = m.max_steps
        out: Any
        try:
            if self._direct is not None:
                # What the query's own predicate does first: one step, at depth 0.
                m.budget -= 1
                r = self._direct.solve(args, 1)
            else:
                r = solve(args, 0)
            if mode == _HOLDS:
                out = r if r is True or r is False else next(r, False) is None
            elif r is False:
                out = []
            else:
                names, shown = self.variables, self._shown
                out = []
                for _ in each(r):
                    out.append({names[i]: to_python(args[i]) for i in shown})
                    if mode == _FIRST:
                        break
        except RecursionError as e:
            raise _recursion_error("<query>", 1, 1, e) from None
        except CyclicTermError as e:
            raise RuleRuntimeError("<query>", 1, 1, f"{self.text}: {e}") from None
        finally:
            if len(trail) > mark:
                undo(trail, mark)
        self._last_version = m.version
        self._last_mode = mode
        self._last_bindings = bindings
        self._last = out
        return out

    def _generated(self, bindings: dict[str, object], mode: int) -> Any:
        if self._space is None:
            return _UNSUITED
        if bindings.keys() != self._fast_names:
            self._plan(bindings)  # checks the names
            self._fast_names = set(bindings)
            self._fast_order = tuple(n for n in self.variables if n in bindings)
            self._one = self._fast_order[0] if len(self._fast_order) == 1 else None
            self._fast = [None, None, None]
        fast = self._fast[mode]
        if fast is None:
            key = ("q", self._goal_id, self.variables, frozenset(self._fast_order), _STYLES[mode])
            fast = self._fast[mode] = self._space.function(key) or _UNSUITED
        return fast


def _python(v: Any) -> object:
    """``to_python``, with the usual cases written out."""
    tv = type(v)
    if tv is float or tv is int or (tv is str and v != "[]"):
        return v
    return to_python(v)


def _simple(goal: Goal) -> bool:
    """Whether compiling ``goal`` to closures cannot raise: no arithmetic, no variable called."""
    return all(not isinstance(c.term, Var) and c.indicator not in _ARITHMETIC for c in _calls(goal))


_ARITHMETIC = frozenset({"is/2", "</2", ">/2", "=</2", ">=/2", "=:=/2", "=\\=/2"})


_ALL, _FIRST, _HOLDS = 0, 1, 2
_STYLES = ("all", "first", "holds")
_UNSUITED: Any = object()  # no generated code for this query, or these bindings


def _direct_target(engine: Engine, goal: Goal, names: tuple[str, ...]) -> Pred | None:
    """The predicate a query calls, when its goal is just that call on its variables in order."""
    if not isinstance(goal, Call) or not isinstance(goal.term, Compound) or goal.indicator in BUILTINS:
        return None
    args = goal.term.args
    if tuple(a.name if isinstance(a, Var) else None for a in args) != names or "_" in names:
        return None
    return engine._preds.get(goal.indicator)  # noqa: SLF001 - the query is the engine's own helper


@dataclass(frozen=True, slots=True)
class SimulationStep:
    """One tick of :meth:`Engine.simulate`: each shown goal's answers."""

    tick: int
    goals: tuple[str, ...]
    answers: tuple[tuple[dict[str, object], ...], ...]

    def __str__(self) -> str:
        """One line: the tick, then each goal's bindings (``no`` if it failed)."""
        parts = []
        for answers in self.answers:
            if not answers:
                parts.append("no")
                continue
            parts.append(
                " ; ".join(
                    ", ".join(f"{k}={_value_text(v)}" for k, v in a.items() if k != "T") or "yes"
                    for a in answers
                )
            )
        return f"{self.tick}: " + " | ".join(parts)


def _value_text(value: object) -> str:
    from situated.rules.terms import to_term

    return str(to_term(value))
