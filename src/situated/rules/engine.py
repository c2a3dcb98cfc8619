"""The engine: a rule program run tick by tick, with the seed's fluents.

The seed ("Axiomatizing a Controller") defines three predicates on fluents.
The compiler writes them out (:meth:`situated.rules._compile.Code.ensurer`
derives a fluent at the current tick, :meth:`~situated.rules._compile.Code._fluent`
reads the store, :mod:`situated.rules.fluents` holds it) as:

- ``assign(F, V, T)`` holds when a clause for it proves it at ``T``, or
  when ``V`` was entered as an input for ``F`` at ``T``;
- ``was(F, V, T1, T)`` reads the latest assignment to ``F`` strictly before ``T``;
- ``val(F, V, T)`` reads ``F``'s assignments at ``T`` if there are any, else ``was``.

So an assignment at ``T`` may depend on other fluents' assignments at
``T``. At the current tick a fluent's assignments are derived when first
read (by ``val`` or ``assign``, or by ``was`` after the tick): every
``assign`` clause for it is solved, once, and the results are stored
together. A fluent whose assignment at ``T`` needs its own assignment at
``T`` is a cycle, refused when the program loads (:mod:`situated.rules.check`)
and, should one be found only at run time, stopped with the same message.

One tick ``T`` runs in this order:

1. :meth:`Engine.begin_tick` stores whatever of the last tick was not yet
   derived and drops its input facts. Inputs for ``T`` then enter: facts of
   declared input predicates (:meth:`Engine.add_fact`) and assignments of
   declared input fluents (:meth:`Engine.assign_input`). They may come in
   several phases; each drops what was derived from the earlier ones.
2. Queries (:class:`Query`) read what holds at ``T``, deriving fluents as they need them.
3. :meth:`Engine.derive` derives the fluents nobody asked for.

Time 0 is derived when the engine is built. Input facts last one tick;
fluents keep their whole history. What holds at ``T`` depends only on facts
at ``T`` and the history up to ``T``, so a rule layer is causal by construction.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from situated.rules import _arith
from situated.rules._compile import (
    BUILTINS,
    Code,
    Hole,
    ProgramInfo,
    arithmetic_functions,
    calls_of,
)
from situated.rules._runtime import (
    CyclicTermError,
    Ref,
    deref,
    from_python,
    index_key,
    is_ground,
    resolve,
    same,
    to_python,
    to_surface,
    undo,
    unify,
)
from situated.rules.check import Diagnostic, check_program
from situated.rules.errors import RuleLoadError, RuleRuntimeError, UndefinedPredicateError
from situated.rules.fluents import FluentStore, assigned, vals, was
from situated.rules.terms import DeclKind, Goal, Program, Var, format_term

__all__ = ["CompiledProgram", "Engine", "External", "Query", "SimulationStep"]

External = Callable[[], Iterable[Sequence[object]]] | Sequence[Sequence[object]]
"""A predicate supplied in Python: a function called (at most once a tick) for its rows,
such as ``("o109", (100.0, 10.0))`` for ``at/2``, or the rows themselves, fixed."""


class CompiledProgram:
    """A program checked and compiled, with its externals: what every engine built from it shares.

    Raises :class:`~situated.rules.errors.RuleLoadError` (or its subclass
    :class:`~situated.rules.errors.UndefinedPredicateError`) when the program
    has errors; its warnings are kept in :attr:`diagnostics`. A rule layer
    makes one and builds a fresh engine from it on every reset.
    """

    def __init__(self, program: Program, externals: Mapping[str, External] | None = None) -> None:
        """Check ``program``; its code is generated as engines need it."""
        self.program = program
        self.externals = dict(externals or {})
        diagnostics = check_program(program, self.externals)
        diagnostics += [
            Diagnostic(
                "error",
                d.source,
                d.line,
                d.column,
                f"external {d.indicator} is declared but not supplied",
                "external",
            )
            for d in program.declared(DeclKind.EXTERNAL)
            if d.indicator not in self.externals
        ]
        errors = [d for d in diagnostics if d.severity == "error"]
        if errors:
            cls = UndefinedPredicateError if errors[0].code == "undefined-predicate" else RuleLoadError
            raise cls(diagnostics)
        self.diagnostics: tuple[Diagnostic, ...] = tuple(diagnostics)
        self.info = ProgramInfo(program, self.externals)
        #: The predicates (``name/arity``) some clause of the program defines.
        self.defined = frozenset(c.indicator for c in program.clauses)
        self.code = Code(self.info)
        self._goals: dict[str, Goal] = {}

    def goal(self, text: str) -> Goal:
        """The goal parsed from ``text``, once."""
        goal = self._goals.get(text)
        if goal is None:
            from situated.rules.parser import parse_query  # the parser is built on first use

            goal = self._goals[text] = parse_query(text, "<query>")
        return goal


class _Machine:
    """What the generated code reads and changes: the step budget and the tick."""

    __slots__ = ("s", "tick")

    def __init__(self) -> None:
        self.s = 0
        self.tick = 0


class Engine:
    """A rule program run tick by tick; see the module docstring for the tick order.

    ``program`` is a :class:`~situated.rules.terms.Program` (checked here, see
    :class:`CompiledProgram`) or a :class:`CompiledProgram` with its externals.

    ``max_depth`` bounds the nesting of calls to recursive predicates and
    ``max_steps`` the calls made by one query or one derivation; past either,
    solving stops with a :class:`~situated.rules.errors.RuleRuntimeError`
    naming the predicate.
    """

    def __init__(
        self,
        program: Program | CompiledProgram,
        externals: Mapping[str, External] | None = None,
        *,
        max_depth: int = 200,
        max_steps: int = 1_000_000,
    ) -> None:
        """Build the engine and derive time 0."""
        if isinstance(program, CompiledProgram):
            if externals:
                raise ValueError("a compiled program comes with its externals")
            compiled = program
        else:
            compiled = CompiledProgram(program, externals)
        self.compiled = compiled
        self.program = compiled.program
        self.diagnostics = compiled.diagnostics
        self.input_fluents = compiled.info.input_fluents
        self.fluents = FluentStore()
        self._code = code = compiled.code
        self._info = info = compiled.info
        self._max_steps = max_steps
        self._m = m = _Machine()
        #: The current tick (the generated code reads it as ``M.tick``).
        self.tick = 0
        self._trail: list[Ref] = []
        self._done: dict[Any, bool] = {}  # fluents derived at this tick (False: being derived)
        self._derived: dict[Any, list[Any]] = {}  # this tick's derived values, per fluent
        self._queries: dict[str, Query] = {}
        self._inputs: dict[tuple[str, int], int] = {}  # (name, arity) -> table
        self._tables: list[tuple[list[tuple[Any, ...]], dict[Any, list[tuple[Any, ...]]]]] = []
        # Input tables with rows of the program's own, reset every tick, and those emptied every tick.
        self._static: list[tuple[Any, list[tuple[Any, ...]]]] = []
        self._plain: list[Any] = []
        self._touched = False  # whether facts were added to one of the _static tables at this tick
        self._external: dict[int, Callable[[], Iterable[Sequence[object]]]] = {}
        ns: dict[str, Any] = {
            **_BASE,
            "M": m,
            "MD": max_depth,
            "TR": self._trail,
            "DN": self._done,
            "_store": self._store,
            "_cycle": self._cycle,
            "K": code.consts,
            "XT": [],
            "XR": self._refresh,
            "_fg": self._fluent_goal,
            "_long": self._too_long,
            "_deep": self._too_deep,
            "_aerr": self._arith_error,
            "_terr": self._time_error,
            "_nong": self._not_ground,
            "_err": self._error,
            "_differ": _make_differ(self._trail),
            "_rec": self._recursion_error,
            "_CYC": CyclicTermError,
            "_cyc": _cyclic,
            "S0": max_steps,
        }
        for t, (indicator, rows, filled) in enumerate(info.tables):
            index: dict[Any, list[tuple[Any, ...]]] = {}
            table = (list(rows), index)
            _index(table)
            self._tables.append(table)
            ns[f"L{t}"], ns[f"I{t}"] = table
            ns["XT"].append(-1)
            name, _, arity = indicator.rpartition("/")
            if filled == "input":
                self._inputs[name, int(arity)] = t
                if rows:
                    self._static.append((table, rows))
                else:
                    self._plain.append(table)
            elif filled == "external":
                self._external[t] = compiled.externals[indicator]  # type: ignore[assignment]
        self._ns = ns
        # The code's units run in the namespace, and its fluent histories bound in it, so far.
        self._units = self._histories = 0
        self._ensurers: dict[Any, Any] = {}
        self._derive_all = self._function(code.deriver())
        self._n_assigned = len(info.assigns)
        self._last_rows: dict[int, list[Any]] = {}
        self.derive()

    def adopt_history(self, other: Engine) -> None:
        """Take ``other``'s fluent histories as this engine's own: a program replacing another keeps them.

        The generated code reads each history through a name bound once, so the
        names bound so far are bound again, to ``other``'s.
        """
        self.fluents = other.fluents
        for global_name, key in self._code.histories[: self._histories]:
            self._ns[global_name] = self.fluents.history(key)

    # -- ticks and inputs ----------------------------------------------------

    def begin_tick(self, tick: int) -> None:
        """Start tick ``tick`` (later than the current one): the last tick is completed, its inputs go."""
        done = self._done
        if type(tick) is not int or tick <= self.tick:
            raise ValueError(f"tick {tick!r} must be an integer after the current tick {self.tick}")
        if len(done) < self._n_assigned:
            self.derive()
        for rows, index in self._plain:
            if rows:  # in place: the generated code holds the list and the index
                rows.clear()
                index.clear()
        if self._touched:  # facts were added to a table with rows of the program's own
            self._touched = False
            for table, static in self._static:
                if len(table[0]) != len(static):
                    table[0][:] = static
                    _index(table)
        self._m.tick = self.tick = tick
        done.clear()
        if self._derived:
            self._derived = {}

    def _input_changed(self) -> None:
        """An input arrived: what was derived at this tick from the earlier ones is dropped."""
        for key, values in reversed(self._derived.items()):
            for _ in values:
                self.fluents.pop(key)
        self._derived = {}
        self._done.clear()

    def _table_of(self, name: str, arity: int) -> int:
        t = self._inputs.get((name, arity))
        if t is None:
            indicator = f"{name}/{arity}"
            raise ValueError(f"{indicator} is not declared as an input (add ':- input {indicator}.')")
        return t

    def add_fact(self, name: str, args: Sequence[object]) -> None:
        """Add the input fact ``name(args...)`` for the current tick.

        ``args`` are Python values or terms (see :func:`~situated.rules.terms.to_term`),
        e.g. ``engine.add_fact("whisker_sensor", ("off", 5))``.
        """
        rows, index = self._tables[self._table_of(name, len(args))]
        row = tuple(_input_value(a) for a in args)
        if self._done:
            self._input_changed()
        self._touched = True
        rows.append(row)
        if row:
            index.setdefault(index_key(row[0]), []).append(row)

    def fact_adder(self, name: str, arity: int) -> Callable[..., None]:  # noqa: C901 - the usual arity written out
        """:meth:`add_fact` for ``name/arity`` as a function of the arguments, given positionally.

        ``engine.fact_adder("robot_pos", 2)((1.0, 2.0), 5)`` is
        ``engine.add_fact("robot_pos", ((1.0, 2.0), 5))``; the very tuple of
        floats given again (the same position) reuses its term.
        """
        rows, index = self._tables[self._table_of(name, arity)]
        static = any(rows is table[0] for table, _ in self._static)
        done = self._done
        last: list[Any] = [None, None]  # the last non-scalar given, and its term

        def term(a: Any) -> Any:
            if a is last[0]:
                return last[1]
            v = _input_value(a)
            if type(a) is tuple and len(v) == 3 and type(v[1]) is float and type(v[2]) is float:
                last[0], last[1] = a, v  # a pair of floats cannot change inside
            return v

        def add(*args: object) -> None:
            if len(args) != arity:
                raise TypeError(f"{name}/{arity} takes {arity} arguments, got {len(args)}")
            row = tuple(a if type(a) is str or type(a) is int or type(a) is float else term(a) for a in args)
            if done:
                self._input_changed()
            self._touched = static or self._touched
            rows.append(row)
            if row:
                index.setdefault(index_key(row[0]), []).append(row)

        if arity != 2 or static:
            return add

        def add2(a0: Any, a1: Any) -> None:  # the usual input, such as robot_pos(P, T): add, written out
            t0 = type(a0)
            if t0 is tuple and len(a0) == 2 and type(a0[0]) is float and type(a0[1]) is float:
                a0 = (",", a0[0], a0[1])  # a position
                key: Any = (",", 3)
            elif t0 is str or t0 is int:
                key = a0
            else:
                a0 = term(a0)
                key = index_key(a0)
            t1 = type(a1)
            if t1 is not int and t1 is not str and t1 is not float:  # a time, usually
                a1 = term(a1)
            if done:
                self._input_changed()
            row = (a0, a1)
            rows.append(row)
            index.setdefault(key, []).append(row)

        return add2

    def fluent_setter(self, fluent: object) -> Callable[[object], None]:
        """:meth:`assign_input` for the input fluent ``fluent``, as a function of the value.

        Given the very tuple of floats as last time, it reuses that value's
        term: the fluent's two values are then one object, compared at once.
        """
        if fluent not in self.input_fluents:
            self.assign_input(fluent, None)  # raises: not declared
        key, store, m, done = from_python(fluent), self.fluents, self._m, self._done
        h = store.history(key)  # the same object for good
        last: Any = None  # the last tuple of floats given, and its term
        last_term: Any = None

        def assign(value: object) -> None:
            nonlocal last, last_term
            tv = type(value)
            if tv is float or tv is int or tv is str:
                v: Any = value
            elif value is last:
                v = last_term
            else:
                v = _input_value(value)
                if tv is tuple and all(type(x) is float for x in value):  # type: ignore[attr-defined]
                    last, last_term = value, v
            if done:
                self._input_changed()
            t = m.tick
            if 0 <= h.lt < t:  # FluentStore.add, the usual case (assigned before, not yet at t) written out
                h.pt = h.lt
                h.pv = h.lv
                h.lt = t
                h.lv = [v]
                h.times.append(t)
                h.values.append(v)
            else:
                store.add(key, v, t)

        return assign

    def assign_input(self, fluent: object, value: object) -> None:
        """Assign ``value`` to the declared input fluent ``fluent`` at the current tick."""
        if fluent not in self.input_fluents:
            raise ValueError(f"{fluent!r} is not declared as an input fluent (add ':- input {fluent}.')")
        v = _input_value(value)
        if self._done:
            self._input_changed()
        self.fluents.add(from_python(fluent), v, self._m.tick)

    def _fill(self, t: int, arity: int, rows: Iterable[Sequence[object]]) -> None:
        indicator = self._info.tables[t][0]
        out = []
        for row in rows:
            if len(row) != arity:
                p = self._info.preds[indicator]
                raise RuleRuntimeError(*p.where, f"external {indicator} returned the row {row!r}")
            out.append(tuple(_input_value(a) for a in row))
        table = self._tables[t]
        table[0][:] = out
        _index(table)

    def _refresh(self, t: int) -> None:
        """Read an external's rows, once a tick; rows that are the very objects of last time stay."""
        self._ns["XT"][t] = self._m.tick
        fn = self._external.get(t)
        if fn is None:
            return
        got = list(fn())
        last = self._last_rows.get(t)
        if last is not None and len(last) == len(got) and all(a is b for a, b in zip(got, last, strict=True)):
            return
        self._fill(t, self._info.preds[self._info.tables[t][0]].arity, got)
        # Only rows of atoms, numbers and tuples of them cannot change inside; others are read again.
        kept = all(type(r) is tuple and all(_fixed(a) for a in r) for r in got)
        self._last_rows[t] = got if kept else []

    # -- deriving: the seed's assign ------------------------------------------

    def _ensure(self, key: Any) -> None:
        """Derive fluent ``key``'s assignments at the current tick, unless done or it has no clauses."""
        if key in self._info.assigns and not self._done.get(key):
            fn = self._ensurers.get(key)
            if fn is None:
                fn = self._ensurers[key] = self._function(self._code.ensurer(key))
            fn()

    def _store(self, key: Any, values: list[Any]) -> None:
        """Store what a fluent's clauses derived at this tick; the same value twice is stored once."""
        tick, add = self._m.tick, self.fluents.add
        new = [v for v in values if add(key, v, tick)]
        if new:
            self._derived[key] = new

    def derive(self) -> None:
        """Derive every fluent's assignments at the current tick that nobody has asked for yet."""
        done = self._done
        if len(done) >= self._n_assigned:
            return
        self._m.s = self._max_steps
        try:
            self._derive_all()
        except RecursionError as e:
            raise self._recursion_error(e) from None
        except CyclicTermError:
            # The fluent being derived: the first not done (each one failing undoes its mark).
            key = next(k for k in self._info.assigns if not done.get(k))
            clause = self._info.assigns[key][0]
            fluent = format_term(to_surface(key))
            message = f"assign({fluent}, _, {self._m.tick}): the value is a cyclic term"
            message += " (a variable bound to a term containing it)"
            raise RuleRuntimeError(clause.source, clause.line, clause.column, message) from None

    def derive_assignments(self) -> list[tuple[object, object]]:
        """Derive the current tick (as :meth:`derive`); every assignment derived at it, as Python values.

        They come fluent by fluent, in the order of the fluents' first ``assign`` clauses.
        """
        self.derive()
        return [
            (to_python(key), to_python(v)) for key in self._info.assigns for v in self._derived.get(key, ())
        ]

    def _cycle(self, key: Any) -> RuleRuntimeError:
        deriving = [k for k, done in self._done.items() if not done]  # in the order they began
        chain = [*deriving[deriving.index(key) :], key]
        names = " -> ".join(format_term(to_surface(k)) for k in chain)
        first = self._info.assigns[key][0]
        name = format_term(to_surface(key))
        message = f"{name} at T depends on itself at T ({names}); read it with was/4"
        return RuleRuntimeError(first.source, first.line, first.column, message)

    # -- queries -------------------------------------------------------------

    def compile_query(self, goal: str | Goal) -> Query:
        """Compile ``goal`` (source text or a goal) once, to be run every tick."""
        if isinstance(goal, str):
            query = self._queries.get(goal)
            if query is None:
                query = self._queries[goal] = Query(self, self.compiled.goal(goal))
            return query
        return Query(self, goal)

    def query(self, goal: str, **bindings: object) -> list[dict[str, object]]:
        """Every answer to ``goal`` now: a shortcut for ``compile_query(goal).all(...)``."""
        return self.compile_query(goal).all(**bindings)

    def simulate(
        self, from_tick: int, to_tick: int, show: Sequence[str | Query], *, time: str = "T"
    ) -> Iterator[SimulationStep]:
        """Run up to tick ``to_tick`` with no inputs; yield the answers to ``show`` at ``from_tick..to_tick``.

        For whole-system programs, where the environment is rules too. Every
        tick from the engine's current one is run, shown or not, so a window
        shows what the whole run shows. The variable named ``time`` in each
        goal is bound to the tick.
        """
        queries = [q if isinstance(q, Query) else self.compile_query(q) for q in show]
        for t in range(self.tick, to_tick + 1):
            if t > self.tick:
                self.begin_tick(t)
            self.derive()
            if t >= from_tick:
                answers = tuple(tuple(q.all(**({time: t} if time in q.variables else {}))) for q in queries)
                yield SimulationStep(t, tuple(q.text for q in queries), answers)

    def _function(self, name: str) -> Any:
        """The generated function ``name``, in this engine's namespace."""
        fn = self._ns.get(name)
        if fn is None:
            units, histories = self._code.units(self._units), self._code.histories
            for global_name, key in histories[self._histories :]:  # each fluent's history, read directly
                self._ns[global_name] = self.fluents.history(key)
            self._histories = len(histories)
            for unit in units:
                exec(unit, self._ns)  # noqa: S102 - code the compiler generated; no program text in it
                self._units += 1
            fn = self._ns[name]
        return fn

    def _run(self, name: str, args: Sequence[Any], n: int) -> list[Any]:
        """All the answers of a query's generator function (``n`` values each), resolved."""
        fn = self._function(name)
        self._m.s = self._max_steps
        trail = self._trail
        mark = len(trail)
        try:
            if n == 1:
                return [resolve(answer) for answer in fn(*args, 0)]
            return [tuple(resolve(v) for v in answer) if n else () for answer in fn(*args, 0)]
        except RecursionError as e:
            raise self._recursion_error(e) from None
        except CyclicTermError:
            raise _cyclic() from None
        finally:
            undo(trail, mark)

    # -- errors, for the generated code ----------------------------------------

    def _too_long(self, pid: int) -> RuleRuntimeError:
        p = self._code.preds[pid]
        last = _shown(p.indicator)
        message = f"more than {self._max_steps} calls in one query, the last to {last}: runaway search?"
        return RuleRuntimeError(*p.where, message)

    def _too_deep(self, pid: int) -> RuleRuntimeError:
        p = self._code.preds[pid]
        message = f"recursion deeper than {self._ns['MD']} calls in {_shown(p.indicator)}: runaway recursion?"
        return RuleRuntimeError(*p.where, message)

    def _arith_error(self, w: int, e: Exception) -> RuleRuntimeError:
        where = self._code.where[w]
        message = _arith.error_message(e)
        return RuleRuntimeError(
            where.source,
            where.line,
            where.column,
            f"arithmetic error: {message} in {where.indicator}, {where.context}",
        )

    def _time_error(self, w: int, t: Any) -> RuleRuntimeError:
        where = self._code.where[w]
        t = deref(t)
        what = "unbound" if type(t) is Ref else format_term(to_surface(t))
        message = f"{where.indicator}: the time must be an integer, not {what}, {where.context}"
        return RuleRuntimeError(where.source, where.line, where.column, message)

    def _not_ground(self, w: int, fluent: Any, value: Any, t: int) -> RuleRuntimeError:
        where = self._code.where[w]
        what = f"assign({format_term(to_surface(fluent))}, {format_term(to_surface(value))}, {t})"
        return RuleRuntimeError(
            where.source, where.line, where.column, f"the assignment {what} is not ground"
        )

    def _error(self, w: int, message: str) -> RuleRuntimeError:
        where = self._code.where[w]
        return RuleRuntimeError(where.source, where.line, where.column, f"{message}, {where.context}")

    def _recursion_error(self, error: RecursionError) -> RuleRuntimeError:
        """Python's stack ran out before max_depth: name the deepest predicate being solved."""
        indicator = None
        tb = error.__traceback__
        while tb is not None:
            indicator = self._code.names.get(tb.tb_frame.f_code.co_name, indicator)
            tb = tb.tb_next
        p = self._info.preds.get(indicator or "")
        source, line, column = p.where if p is not None else ("<query>", 1, 1)
        what = f" in {_shown(indicator)}" if indicator else ""
        message = f"recursion too deep for Python's stack{what}: runaway recursion? (lower max_depth)"
        return RuleRuntimeError(source, line, column, message)

    # -- the general fluent goal ----------------------------------------------

    def _fluent_goal(  # noqa: C901, PLR0912 - the three fluent predicates, with anything unknown
        self, kind: str, fluent: Any, time: Any, w: int
    ) -> Iterator[tuple[Any, Any, Any]]:
        """``(fluent, time, value)`` candidates for a fluent goal whose fluent or time is not known."""
        t = deref(time)
        if type(t) is not int and (kind != "a" or type(t) is not Ref):
            if kind == "a":
                return
            raise self._time_error(w, t)
        f = deref(fluent)
        if is_ground(f):
            keys = [resolve(f)]
        else:
            self.derive_pending()
            keys = list(self.fluents.table())
        for key in keys:
            if key in self._info.assigns and (type(t) is Ref or t >= self._m.tick):  # type: ignore[operator]
                self._ensure(key)
            h = self.fluents.table().get(key)
            if h is None:
                continue
            if kind == "v":
                for v in vals(h, t):  # type: ignore[arg-type]  # val and was have an integer time
                    yield key, t, v
            elif kind == "w":
                when, values = was(h, t)  # type: ignore[arg-type]
                for v in values:
                    yield key, when, v
            elif type(t) is int:
                for v in assigned(h, t):
                    yield key, t, v
            else:
                yield from ((key, ti, v) for ti, v in zip(list(h.times), list(h.values), strict=True))

    def derive_pending(self) -> None:
        """Derive every fluent of this tick not yet derived, sharing the running query's step budget."""
        for key in self._info.assigns:
            if not self._done.get(key):  # one being derived is a cycle: _ensure says so
                self._ensure(key)


def _shown(indicator: str | None) -> str:
    """``name/arity`` as the program writes it."""
    if indicator is None:
        return "?"
    name, _, arity = indicator.rpartition("/")
    from situated.rules.terms import Atom

    return f"{format_term(Atom(name))}/{arity}"


def _index(table: tuple[list[tuple[Any, ...]], dict[Any, list[tuple[Any, ...]]]]) -> None:
    rows, index = table
    index.clear()
    for row in rows:
        if row:
            index.setdefault(index_key(row[0]), []).append(row)


def _fixed(value: object) -> bool:
    """Whether ``value`` cannot change: an atom, a number, or a tuple of them (a position)."""
    tv = type(value)
    if tv is tuple:
        return all(type(a) in {str, int, float} for a in value)  # type: ignore[attr-defined]
    return tv in {str, int, float}


def _input_value(value: object) -> Any:
    """The runtime term of an input value, which must be ground."""
    tv = type(value)
    if tv is str or tv is float or tv is int:
        return value
    if tv is tuple:
        pair: tuple[object, ...] = value  # type: ignore[assignment]
        if len(pair) == 2 and type(pair[0]) is float and type(pair[1]) is float:
            return (",", *pair)  # a position, the usual input
    term = from_python(value)
    if not is_ground(term):
        raise ValueError(f"the input {value!r} is not ground")
    return term


def _kind(value: Any) -> str:
    tv = type(value)
    if tv is int:
        return "i"
    if tv is str:
        return "s"
    return "g" if is_ground(value) else "a"


class Query:
    """A goal compiled once; run it with :meth:`first`, :meth:`all` or :meth:`holds`.

    Keyword arguments bind the goal's variables (``q.first(T=5)``); an answer
    maps every named variable not starting with ``_`` to its Python value.
    """

    def __init__(self, engine: Engine, goal: Goal) -> None:
        """Check ``goal`` against ``engine``'s predicates."""
        self.engine = engine
        self.goal = goal
        for call in calls_of(goal):
            if isinstance(call.term, Var):
                continue
            ind = call.indicator
            if ind not in engine._info.preds and ind not in BUILTINS:  # noqa: SLF001 - the engine's own helper
                message = f"undefined predicate {ind} in the query"
                diag = Diagnostic("error", "<query>", call.line, call.column, message, "undefined-predicate")
                raise UndefinedPredicateError([diag])
        self.variables: tuple[str, ...] = engine._code.describe(goal)[1]  # noqa: SLF001
        self._shown_names = tuple(n for n in self.variables if not n.startswith("_"))

    @property
    def text(self) -> str:
        """The goal as source text."""
        return self.engine._code.describe(self.goal)[0]  # noqa: SLF001

    def __repr__(self) -> str:
        """The goal."""
        return f"Query({self.text!r})"

    @property
    def shown(self) -> tuple[str, ...]:
        """The variables an answer binds: every named one not starting with ``_``, in order."""
        return self._shown_names

    def _check(self, names: Iterable[str]) -> None:
        unknown = sorted(set(names) - set(self.variables))
        if unknown:
            raise ValueError(f"{', '.join(unknown)}: not variables of {self.text}")

    def all(self, **bindings: object) -> list[dict[str, object]]:
        """Every answer, in order."""
        self._check(bindings)
        values = {n: from_python(v) for n, v in bindings.items()}
        name, outs = self.engine._code.query(self.goal, {n: _kind(v) for n, v in values.items()})  # noqa: SLF001
        got = self.engine._run(name, [values[n] for n in self.variables if n in values], len(outs))  # noqa: SLF001
        position = {n: i for i, n in enumerate(outs)}
        shown = [(n, position.get(n, -1)) for n in self._shown_names]
        single = len(outs) == 1
        return [
            {n: bindings[n] if i < 0 else to_python(answer if single else answer[i]) for n, i in shown}
            for answer in got
        ]

    def first(self, **bindings: object) -> dict[str, object] | None:
        """The first answer, or ``None`` if there is none."""
        self._check(bindings)
        answer = self._positional(tuple(bindings), first=True)(*bindings.values())
        return None if answer is None else dict(zip(self._shown_names, answer, strict=True))

    def holds(self, **bindings: object) -> bool:
        """Whether the goal has an answer."""
        self._check(bindings)
        return self._positional(tuple(bindings), first=False)(*bindings.values())  # type: ignore[no-any-return]

    def holds_fn(self, *names: str) -> Callable[..., bool]:
        """:meth:`holds` as a function of the values of ``names``, given positionally.

        ``q.holds_fn("T")(5)`` is ``q.holds(T=5)``.
        """
        return self._positional(names, first=False)  # type: ignore[no-any-return]

    def first_fn(self, *names: str) -> Callable[..., tuple[object, ...] | None]:
        """:meth:`first` as a function of the values of ``names``, given positionally.

        The answer is a tuple of the values of :attr:`shown` (every named
        variable not starting with ``_``, in order), or ``None``:
        ``q.first_fn("T")(5)`` is ``tuple(q.first(T=5).values())``.
        """
        return self._positional(names, first=True)  # type: ignore[no-any-return]

    def _positional(self, names: tuple[str, ...], *, first: bool) -> Any:
        """A generated function of ``names``' values, chosen by their kinds (an integer, an atom...)."""
        self._check(names)
        if len(set(names)) != len(names):
            raise ValueError(f"{', '.join(names)}: a variable named twice")
        engine, goal = self.engine, self.goal
        code = engine._code  # noqa: SLF001 - the query is the engine's own helper
        functions: dict[tuple[str, ...], Any] = {}

        def function(kinds: tuple[str, ...]) -> Any:
            name = code.entry(goal, names, kinds, first=first)
            engine._ns[f"{name}_any"] = run  # noqa: SLF001 - where values of other kinds go
            fn = functions[kinds] = engine._function(name)  # noqa: SLF001
            return fn

        def run(*values: object) -> Any:
            given = [v if type(v) is int or type(v) is str else from_python(v) for v in values]
            kinds = tuple(_kind(v) for v in given)
            fn = functions.get(kinds) or function(kinds)
            return fn(*given)

        # An integer (a time) is what is given nearly always: that function is the answer,
        # and it sends values of any other kind to ``run``.
        return function(tuple("i" for _ in names))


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


# -- what the generated code calls ----------------------------------------------


def _cyclic() -> RuleRuntimeError:
    return RuleRuntimeError(
        "<query>", 1, 1, "an answer is a cyclic term (a variable bound to a term containing it)"
    )


def _num(v: Any, name: str) -> Any:
    """A variable's value as a number: follows bindings, evaluates a bound expression."""
    v = deref(v)
    if type(v) is int or type(v) is float:
        return v
    if type(v) is Ref:
        raise _arith.ArithError(f"{name} is unbound")
    return _arith.evaluate(v)


def _unbound(name: str) -> Any:
    raise _arith.ArithError(f"{name} is unbound")


def _nofun(functor: str, arity: int) -> Any:
    raise _arith.ArithError(f"unknown arithmetic function {functor}/{arity}")


def _inst(template: Any, values: tuple[Any, ...]) -> Any:
    """A template's term with each :class:`Hole` filled from ``values`` (and a fresh variable for ``_``)."""
    out: list[Any] = []
    stack: list[tuple[Any, bool]] = [(template, False)]
    while stack:
        t, done = stack.pop()
        if done:
            n = len(t) - 1
            args = out[len(out) - n :]
            del out[len(out) - n :]
            out.append((t[0], *args))
        elif type(t) is tuple:
            stack.append((t, True))
            stack.extend((a, False) for a in reversed(t[1:]))
        elif type(t) is Hole:
            out.append(values[t.index])
        elif t is None:
            out.append(Ref())
        else:
            out.append(t)
    return out[0]


def _make_differ(trail: list[Ref]) -> Callable[[Any, Any], bool]:
    def differ(a: Any, b: Any) -> bool:
        mark = len(trail)
        try:
            return not unify(a, b, trail)
        finally:
            undo(trail, mark)

    return differ


_HELPERS: dict[str, Any] = {
    "Ref": Ref,
    "_unify": unify,
    "_undo": undo,
    "_same": same,
    "_ik": index_key,
    "_ground": is_ground,
    "_num": _num,
    "_eval": lambda t: _num(t, "the expression"),
    "_unbound": _unbound,
    "_nofun": _nofun,
    "_inst": _inst,
    "_vals": vals,
    "_was": was,
    "_at": assigned,
    "_py": to_python,
    "_res": resolve,
    "_AE": (_arith.ArithError, ArithmeticError, ValueError),
    "_ABAD": _arith.bad_result,
}
_BASE = {**arithmetic_functions(), **_HELPERS}  # what every engine's generated code shares
