"""Rule programs compiled to Python generator functions: the engine's one solver.

Every predicate, in each *mode* it is called in, becomes one generator
function; so do queries and each fluent's ``assign`` clauses. A mode says of
each argument whether the caller passes a ground value (``i`` an integer,
``s`` an atom, ``g`` any ground term), any term (``a``, which may contain
unbound variables), or a fresh variable (``f``), whose values the function
yields::

    def p3(a1, d):              # steer(D, T), T an integer: yields D
        ...                     # steer(left, T) <- whisker_sensor(on, T).
        for r in I2.get('on', ()):
            if r[1] == a1 and type(r[1]) is int:
                yield 'left'
        ...

A clause's variables are Python locals. The compiler knows, at each goal,
which are unbound, which hold ground values, and which may hold anything;
ground values are matched by tests written out in the code, anything else
by unification on variables (:class:`~situated.rules._runtime.Ref`) recorded
on a trail, undone on backtracking. A predicate that is not recursive is
written out at its call (inlined), so most queries are one function.

The fluent predicates (``val``, ``was`` and ``assign``, see
:mod:`situated.rules.engine`) read the fluent store (:meth:`Code._fluent`);
``val`` and ``assign`` at the current tick first call the function deriving
that fluent's assignments at the tick, once (:meth:`Code.ensurer`).

No program text becomes code: atoms and numbers enter the source as Python
literals (``repr``), other constants through the table ``K``, and every name
is made up here. The code of a program is generated once, in *units*
compiled on demand (a new query mode, say), and run by every engine built
from it, each in its own namespace.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeAlias

from situated.rules import _arith
from situated.rules._runtime import from_python, from_surface, index_key, is_ground, same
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
    format_term,
)

__all__ = [
    "BUILTINS",
    "Code",
    "Hole",
    "Pred",
    "ProgramInfo",
    "Where",
    "arithmetic_functions",
    "calls_of",
    "fluent_key",
    "goal_variables",
    "term_variables",
]

BUILTINS = frozenset(
    {
        "true/0",
        "fail/0",
        "false/0",
        "=/2",
        "\\=/2",
        "is/2",
        "</2",
        ">/2",
        "=</2",
        ">=/2",
        "=:=/2",
        "=\\=/2",
        "val/3",
        "was/4",
        "assign/3",
    }
)
_COMPARE = {"<": "<", ">": ">", "=<": "<=", ">=": ">=", "=:=": "==", "=\\=": "!="}
_GROUND = frozenset("isgn")  # the kinds of a ground value: int, atom, any ground, number
_MAX_INDENT = 16  # deeper code goes on in a new function: Python allows 20 nested loops
_MAX_NESTING = 40  # goals written one inside another (a long clause): beyond, a new function
_MAX_LINES = 600  # a function this long inlines no more predicates
_MAX_INLINE = 6  # predicates inlined inside one another, at most
_SMALL = 48  # a non-ground term with more nodes is built at run time from a template
_CALLS = re.compile(r"[A-Za-z0-9_\]]\(|\bK\[")  # an expression that calls a function (or reads K)
_USES_D = re.compile(r"\bd\b")
_BINDS = re.compile(r"_unify\(|Ref\(\)|_fg\(|_inst\(|\b[pc]\d+\(")  # code that may bind variables
_DEEP = 60  # an arithmetic expression nested deeper is evaluated at run time, not written out
# Written out, an expression's integers are checked only at the end: with at
# most this many products of integers within MAX_INT_BITS, the largest
# intermediate one has at most 2 ** 6 times as many bits.
_INLINE_PRODUCTS = 6
_PRODUCTS = frozenset({"*", "^", "**"})
_GOALS_KEPT = 256  # goals whose text is remembered (by identity), at most
_MAX_PAIRS = 64  # more arguments than this in one unification are unified at run time
_UNROLL = 4  # a predicate of at most this many facts of the program is matched at compile time
# Code written in a branch of an unrolled predicate (a row, a clause) is written once per branch,
# with what follows it: at most this many times, so that code grows with the program, not
# exponentially with its conjunctions (q(X0) ∧ q(X1) ∧ ... on q(1). q(2).). Beyond, a call or a loop.
_COPIES = 16

Val: TypeAlias = tuple[Any, ...]
Env: TypeAlias = dict[Any, Val]  # variable key -> what it is bound to
Kont: TypeAlias = Callable[["_Fn", Env, int], None]


def calls_of(goal: Goal) -> Iterator[Call]:
    """Every call in ``goal``, left to right."""
    stack = [goal]
    while stack:
        g = stack.pop()
        if isinstance(g, Call):
            yield g
        elif isinstance(g, Conj | Disj):
            stack.extend(reversed(g.goals))
        else:
            stack.append(g.goal)


def fluent_key(clause: Clause) -> Any:
    """The runtime key of the fluent an ``assign`` clause assigns, or ``None`` if not ground."""
    head = clause.head
    if not isinstance(head, Compound) or len(head.args) != 3:
        return None
    try:
        return from_surface(head.args[0])
    except ValueError:
        return None


def _goals(body: Goal) -> list[Goal]:
    return list(body.goals) if isinstance(body, Conj) else [body]


def _args(term: Term) -> tuple[Term, ...]:
    return term.args if isinstance(term, Compound) else ()


@dataclass(eq=False)
class Pred:
    """A predicate as the compiler sees it: clauses solved in order, then rows of facts."""

    indicator: str
    arity: int
    clauses: list[Clause] = field(default_factory=list)
    table: int | None = None  # rows of facts (the program's, the tick's inputs, an external's)
    recursive: bool = False
    hidden: bool = False  # made by the compiler (a disjunction): takes no step of its own
    where: tuple[str, int, int] = ("<engine>", 0, 0)


def _derive_order(program: Program, assigns: dict[Any, Any]) -> list[Any]:
    """The keys of ``assigns`` in the order of :func:`~situated.rules.check.derivation_order`."""
    from situated.rules.check import derivation_order  # check imports this module

    written: dict[str, Any] = {}  # each assigned fluent as written -> its key
    for c in program.clauses:
        if c.indicator == "assign/3" and isinstance(c.head, Compound):
            written.setdefault(str(c.head.args[0]), fluent_key(c))
    order = [written[name] for name in derivation_order(program) if name in written]
    placed = set(order)
    return order + [k for k in assigns if k not in placed]


class ProgramInfo:
    """What compiling reads off a program: predicates, fact tables, fluents."""

    def __init__(self, program: Program, externals: Mapping[str, object]) -> None:
        """Group the clauses; ``externals`` are the predicates supplied in Python, by ``name/arity``.

        An external given as rows rather than a function is fixed: its rows
        are facts of the program, known when the code is generated.
        """
        self.program = program
        self.preds: dict[str, Pred] = {}
        self.assigns: dict[Any, list[Clause]] = {}  # fluent key -> its assign clauses, in order
        #: Per table: the predicate, its rows from the program (ground facts), and who fills it.
        self.tables: list[tuple[str, list[tuple[Any, ...]], str]] = []
        self.inputs = {d.indicator for d in program.declared(DeclKind.INPUT) if d.arity is not None}
        self.input_fluents = frozenset(d.name for d in program.declared(DeclKind.INPUT) if d.arity is None)
        self.externals = set(externals)
        self._lifted = 0
        groups: dict[str, list[Clause]] = {}
        for c in program.clauses:
            if c.indicator == "assign/3":
                self.assigns.setdefault(fluent_key(c), []).append(self.lift(c))
            else:
                groups.setdefault(c.indicator, []).append(c)
        #: The assigned fluents in the order they are derived each tick: each after those it reads at T.
        self.derive_order = _derive_order(program, self.assigns)
        names = list(groups)
        names += [i for i in sorted(self.inputs | self.externals) if i not in groups]
        for ind in names:
            clauses = groups.get(ind, [])
            p = self.preds[ind] = Pred(ind, int(ind.rpartition("/")[2]))
            if clauses:
                p.where = (clauses[0].source, clauses[0].line, clauses[0].column)
            rows = [_fact_row(c) for c in clauses]
            filled = "input" if ind in self.inputs else "external" if ind in self.externals else "program"
            fixed = externals.get(ind)
            if fixed is not None and not callable(fixed):
                rows += [_row(ind, r) for r in fixed]  # type: ignore[attr-defined]
                filled = "program"
            if all(r is not None for r in rows):
                self._table(p, [r for r in rows if r is not None], filled)
            else:
                p.clauses = [self.lift(c) for c in clauses]
                if filled != "program":
                    self._table(p, [], filled)
        for d in program.declarations:
            declared = self.preds.get(d.indicator) if d.arity is not None else None
            if declared is not None and not declared.clauses and declared.where[1] == 0:
                declared.where = (d.source, d.line, d.column)
        self._mark_recursion()

    def _table(self, p: Pred, rows: list[tuple[Any, ...]], filled: str) -> None:
        p.table = len(self.tables)
        self.tables.append((p.indicator, rows, filled))

    def lift(self, clause: Clause) -> Clause:
        """``clause`` with each disjunction made a hidden predicate of its variables, a clause a branch."""
        if not _has_disj(clause.body):
            return clause

        def lift(goal: Goal) -> Goal:
            if isinstance(goal, Conj):
                return Conj(tuple(lift(g) for g in goal.goals))
            if isinstance(goal, Not):
                return Not(lift(goal.goal), goal.line, goal.column)
            if not isinstance(goal, Disj):
                return goal
            names: list[str] = []
            for call in calls_of(goal):
                for v in term_variables(call.term):
                    if v != "_" and v not in names:
                        names.append(v)
            self._lifted += 1
            name = f"$or{self._lifted}"
            head: Atom | Compound = Compound(name, tuple(Var(n) for n in names)) if names else Atom(name)
            p = self.preds[f"{name}/{len(names)}"] = Pred(f"{name}/{len(names)}", len(names), hidden=True)
            p.where = (clause.source, clause.line, clause.column)
            p.clauses = [Clause(head, lift(g), clause.source, clause.line, clause.column) for g in goal.goals]
            return Call(head, clause.line, clause.column)

        return Clause(clause.head, lift(clause.body), clause.source, clause.line, clause.column)

    def _mark_recursion(self) -> None:
        graph = {
            ind: {call.indicator for c in p.clauses for call in calls_of(c.body)}
            for ind, p in self.preds.items()
        }
        for ind, p in self.preds.items():
            stack, seen = list(graph[ind]), set()
            while stack:
                x = stack.pop()
                if x == ind:
                    p.recursive = True
                    break
                if x not in seen and x in graph:
                    seen.add(x)
                    stack.extend(graph[x])


def _has_disj(goal: Goal) -> bool:
    stack = [goal]
    while stack:
        g = stack.pop()
        if isinstance(g, Disj):
            return True
        if isinstance(g, Conj):
            stack.extend(g.goals)
        elif isinstance(g, Not):
            stack.append(g.goal)
    return False


def term_variables(term: Term) -> Iterator[str]:
    """The names of the variables in ``term``, left to right (``_`` each time), without recursion."""
    stack = [term]
    while stack:
        t = stack.pop()
        if isinstance(t, Var):
            yield t.name
        elif isinstance(t, Compound):
            stack.extend(reversed(t.args))


def _row(indicator: str, row: Any) -> tuple[Any, ...]:
    """A fixed external's row as runtime terms."""
    arity = int(indicator.rpartition("/")[2])
    if len(row) != arity:
        raise ValueError(f"external {indicator}: the row {row!r} does not have {arity} values")
    out = tuple(from_python(v) for v in row)
    if not all(is_ground(v) for v in out):
        raise ValueError(f"external {indicator}: the row {row!r} is not ground")
    return out


def _fact_row(c: Clause) -> tuple[Any, ...] | None:
    """The runtime arguments of a ground fact, or ``None`` if the clause is not one."""
    if not c.is_fact:
        return None
    args = _args(c.head)
    for a in args:
        if any(True for _ in term_variables(a)):
            return None
    return tuple(from_surface(a) for a in args)


# -- the generated code ----------------------------------------------------------
#
# A value known at compile time (a Val) is one of:
#   ("c", term)             a ground constant (runtime form);
#   ("x", expr, kind)       held by a Python expression; kind i, s, g, n (ground) or a (anything);
#   ("f", key)              a variable, unbound so far (keys are unique to a clause instance);
#   ("s", functor, vals)    a compound term of Vals;
#   ("t", term, inst)       a large non-ground term, built at run time from a template.
# An environment maps variable keys to the Vals they are bound to (aliases included).


@dataclass(frozen=True)
class Where:
    """Where an error is reported: a goal's position, its clause, and what the goal is."""

    source: str
    line: int
    column: int
    clause: Clause | None
    indicator: str

    @property
    def context(self) -> str:
        """The rule the goal is in, as error messages name it (worked out only for an error)."""
        c = self.clause
        return f"in rule {format_term(c.head)} at line {c.line}" if c is not None else "in the query"


class _Fn:
    """One generated function: its lines, its parameters, and whether it yields or returns."""

    def __init__(self, header: str, params: list[str], *, generator: bool = True) -> None:
        self.lines = [header]
        self.params = params
        self.generator = generator  # else it returns True at its first solution (a negation)
        self.inline = 0  # predicates being inlined, one inside another
        self.copies = 1  # how many times the code being written now is written (see _COPIES)

    def add(self, indent: int, text: str) -> None:
        self.lines.append("    " * (indent + 1) + text)


@dataclass
class _Proc:
    """A predicate in one mode: one generated function."""

    name: str
    pred: Pred
    modes: tuple[str, ...]
    outs: list[str]  # the kind of each value yielded; "a" until the function is generated


class Code:
    """A program's generated code, shared by every engine built from it.

    Functions are generated on demand and compiled in units; an engine runs
    every unit, in order, in its own namespace (:meth:`units`).
    """

    def __init__(self, info: ProgramInfo) -> None:
        """Nothing is generated yet."""
        self.info = info
        self.consts: list[Any] = []  # K: constants that are not literals
        self.where: list[Where] = []  # W: where errors are reported
        self.preds: list[Pred] = []  # predicates named by errors
        self.names: dict[str, str] = {}  # function name -> the predicate it solves, for errors
        self._pred_ids: dict[str, int] = {}
        self._procs: dict[tuple[str, tuple[str, ...]], _Proc] = {}
        self._units: list[Any] = []
        self.sources: list[str] = []  # the source of each unit, for reading
        self._pending: list[_Fn] = []
        self._counter = 0
        self._jobs: list[Callable[[], None]] = []  # functions to write out (see _split)
        self._nesting = 0  # goals being written, one inside another
        # Per list of goals split (see _live): the list, where each variable is met last, its clauses.
        self._last_seen: dict[int, tuple[Any, dict[Any, int], set[Any]]] = {}
        self._queries: dict[Any, tuple[str, tuple[str, ...]]] = {}
        self._literals: dict[str, float] = {}  # the numbers written in expressions, by their text
        #: The fluents the code reads, each by the global holding its history (see :meth:`history`).
        self.histories: list[tuple[str, Any]] = []
        self._history_names: dict[Any, str] = {}
        # Per goal, by identity (kept alive here, at most _GOALS_KEPT): its text and variables.
        self._goals: dict[int, tuple[Goal, str, tuple[str, ...]]] = {}

    # -- names and tables ----------------------------------------------------------

    def local(self, prefix: str = "v") -> str:
        """A new name."""
        self._counter += 1
        return f"{prefix}{self._counter}"

    def const(self, value: Any) -> str:
        """A Python expression for a ground runtime term."""
        tv = type(value)
        if tv is str or tv is int or (tv is float and math.isfinite(value)):
            return repr(value)
        self.consts.append(value)
        return f"K[{len(self.consts) - 1}]"

    def at(self, clause: Clause | None, goal: Call | None, indicator: str) -> int:
        """The index of a new error position: ``goal`` in ``clause`` (or the clause itself)."""
        line = goal.line if goal is not None and goal.line else clause.line if clause else 1
        column = goal.column if goal is not None and goal.line else clause.column if clause else 1
        source = clause.source if clause else "<query>"
        self.where.append(
            Where(source, line, column, clause if clause and clause.source != "<query>" else None, indicator)
        )
        return len(self.where) - 1

    def pred_id(self, p: Pred) -> int:
        """The index of ``p`` in :attr:`preds`."""
        i = self._pred_ids.get(p.indicator)
        if i is None:
            i = self._pred_ids[p.indicator] = len(self.preds)
            self.preds.append(p)
        return i

    def units(self, start: int) -> list[Any]:
        """The compiled units from ``start`` on, after compiling what is pending."""
        if self._pending:
            source = "\n\n".join("\n".join(_filled(fn.lines)) for fn in self._pending)
            self._pending = []
            self.sources.append(source)
            self._units.append(compile(source, "<rules>", "exec"))
        return self._units[start:]

    def describe(self, goal: Goal) -> tuple[str, tuple[str, ...]]:
        """``str(goal)`` (the key of the goal's functions) and its named variables, once per goal."""
        hit = self._goals.get(id(goal))
        if hit is None or hit[0] is not goal:
            if len(self._goals) >= _GOALS_KEPT:
                self._goals.clear()
            hit = self._goals[id(goal)] = (goal, str(goal), tuple(goal_variables(goal)))
        return hit[1], hit[2]

    # -- entry points --------------------------------------------------------------

    def query(self, goal: Goal, bound: dict[str, str]) -> tuple[str, tuple[str, ...]]:
        """A generator function of all the answers to ``goal``, given the variables in ``bound``.

        ``bound`` maps each given variable to the kind of its value. The
        function takes the given values in the order the goal names its
        variables, then the depth (0), and yields the values of the others,
        in order (a tuple of them when there are several). Also returned: their names.
        """
        names = goal_variables(goal)
        key = ("all", self.describe(goal)[0], tuple(sorted(bound.items())))
        hit = self._queries.get(key)
        if hit is None:
            modes = tuple(bound.get(n, "f") for n in names)
            proc = _Proc(self.local("q"), self._query_pred(goal, names), modes, ["a"] * modes.count("f"))
            self._generate(proc)
            hit = self._queries[key] = (proc.name, tuple(n for n in names if n not in bound))
        return hit

    def entry(self, goal: Goal, params: tuple[str, ...], kinds: tuple[str, ...], *, first: bool) -> str:
        """A function of the values of ``params`` (of ``kinds``): the first answer, or whether there is one.

        The first answer is the tuple of the Python values of the goal's
        named variables not starting with ``_``, in order, or ``None``. The
        function sets the step budget, and undoes its bindings, itself.
        """
        key = ("first" if first else "holds", self.describe(goal)[0], params, kinds)
        hit = self._queries.get(key)
        if hit is not None:
            return hit[0]
        names = goal_variables(goal)
        bound = dict(zip(params, kinds, strict=True))
        p = self._query_pred(goal, names)
        name = self.local("e")
        given = [f"b{i}" for i in range(len(params))]
        fn = _Fn(f"def {name}({', '.join(given)}):", [*given, "d"], generator=False)
        self._pending.append(fn)
        self.names[name] = p.indicator
        args: list[Val] = [
            ("x", f"b{params.index(n)}", bound[n]) if n in bound else ("f", ("arg", i))
            for i, n in enumerate(names)
        ]
        shown = [i for i, n in enumerate(names) if not n.startswith("_")]

        def finish(fn2: _Fn, env: Env, ind: int) -> None:
            if not first:
                fn2.add(ind, "return True")
                return
            outs = [self._python(fn2, args[i], env, ind) for i in shown]
            fn2.add(ind, f"return ({''.join(o + ', ' for o in outs)})")

        self._clauses(fn, p, args, {}, 1, finish)
        fn.add(1, "return None" if first else "return False")
        self._drain()
        body = fn.lines[1:]
        # Values of other kinds than these go to the general function, {name}_any.
        tests = [
            f"type({g}) is not {'int' if k == 'i' else 'str'}"
            for g, k in zip(given, kinds, strict=True)
            if k in "is"
        ]
        head = [f"if {' or '.join(tests)}: return {name}_any({', '.join(given)})"] if tests else []
        pid = self.pred_id(p)
        step = re.fullmatch(r" {8}M\.s -= (\d+)", body[0]) if len(body) > 1 else None
        then = re.fullmatch(r" {8}if M\.s < 0: raise _long\((\d+)\)", body[1]) if step else None
        if step and then:
            # The query's own step and the first goal's, charged together: the same error either way.
            n = int(step[1])
            head += [f"M.s = S0 - {1 + n}", f"if M.s < 0: raise _long({pid} if M.s < -{n} else {then[1]})"]
            body = body[2:]
        else:
            head += ["M.s = S0 - 1", f"if M.s < 0: raise _long({pid})"]
        charges = any("M.s -= " in line for line in body)
        if charges and not any(_CALLS_SOLVER.search(line) for line in body):
            head, body = _local_steps(head), _local_steps(body)
        if any(_USES_D.search(line) for line in body):
            head.append("d = 0")
        binds = any(_BINDS.search(line) for line in body)
        if binds:
            head.append("mk = len(TR)")
        fn.lines[1:] = ["    " + line for line in [*head, "try:"]]
        fn.lines += body
        for line in ("except RecursionError as e:", "    raise _rec(e) from None", "except _CYC:"):
            fn.add(0, line)
        fn.add(1, "raise _cyc() from None")
        if binds:
            fn.add(0, "finally:")
            fn.add(1, "if len(TR) > mk: _undo(TR, mk)")
        self._queries[key] = (name, ())
        return name

    def _query_pred(self, goal: Goal, names: list[str]) -> Pred:
        head = Compound("$query", tuple(Var(n) for n in names)) if names else Atom("$query")
        clause = self.info.lift(Clause(head, goal, "<query>", 1, 1))
        return Pred(f"$query/{len(names)}", len(names), [clause], where=("<query>", 1, 1))

    def _python(self, fn: _Fn, v: Val, env: Env, ind: int) -> str:
        """An expression for the Python value of ``v`` (see :func:`~situated.rules._runtime.to_python`)."""
        v = self._resolve(v, env)
        if v[0] == "c" and (type(v[1]) in {int, float} or (type(v[1]) is str and v[1] != "[]")):
            return self.const(v[1])
        expr, kind = self._value(fn, v, env, ind)
        if kind in "in":
            return expr
        if kind == "s" and expr.isidentifier():
            return f"({expr} if {expr} != '[]' else [])"
        if expr.isidentifier():
            return f"({expr} if type({expr}) is float else _py({expr}))"
        return f"_py({expr})"

    def ensurer(self, key: Any) -> str:
        """The function deriving fluent ``key``'s assignments at the current tick, once a tick.

        This is the seed's ``assign`` at the current tick: every ``assign``
        clause for the fluent is solved with the tick bound, in order, and the
        values found are stored together (``_store``). ``DN`` records the
        fluents done at this tick, ``False`` while being derived: reaching a
        fluent again then is a cycle.
        """
        hit = self._queries.get(("ensure", key))
        if hit is not None:
            return hit[0]
        name = self.local("E")
        self._queries["ensure", key] = (name, ())  # before its code: the code may need it
        k = self.const(key)
        fn = _Fn(f"def {name}():", ["a1", "d", "V"], generator=False)
        self._pending.append(fn)
        start = len(fn.lines)
        for c in self.info.assigns.get(key, []):
            inst = (self.local("i"), c)
            value, time = (self._val(h, inst) for h in _args(c.head)[1:])
            body = [(g, inst) for g in _goals(c.body)]

            def store(fn2: _Fn, env: Env, ind: int, c: Clause = c, value: Val = value) -> None:
                expr, kind = self._value(fn2, value, env, ind)
                if kind not in _GROUND:
                    w = self.at(c, None, "assign/3")
                    fn2.add(ind, f"if not _ground({expr}): raise _nong({w}, {k}, {expr}, a1)")
                    expr = f"_res({expr})"
                fn2.add(ind, f"V.append({expr})")

            def after_head(
                fn2: _Fn, env: Env, ind: int, body: list[tuple[Goal, Any]] = body, k2: Kont = store
            ) -> None:
                self._seq(fn2, body, 0, env, ind, k2)

            self._unify_all(fn, [(("x", "a1", "i"), time)], {}, 1, after_head)
        if len(fn.lines) == start:
            fn.add(1, "pass")
        self._drain()
        written = fn.lines[start:]
        binds = any(_BINDS.search(line) for line in written)
        head = [f"if {k} in DN:", f"    if DN[{k}]: return", f"    raise _cycle({k})"]
        head += [f"DN[{k}] = False", "a1 = M.tick", "V = []"]
        head += ["d = 0"] if any(_USES_D.search(line) for line in written) else []
        head += ["mk = len(TR)"] if binds else []
        fn.lines[start:] = ["    " + line for line in [*head, "try:"]]
        fn.lines += written
        fn.add(0, "except BaseException:")
        fn.add(1, f"del DN[{k}]")
        if binds:
            fn.add(1, "_undo(TR, mk)")
        fn.add(1, "raise")
        if binds:
            fn.add(0, "if len(TR) > mk: _undo(TR, mk)")
        fn.add(0, f"if V: _store({k}, V)")
        fn.add(0, f"DN[{k}] = True")
        return name

    def deriver(self) -> str:
        """The function deriving each fluent not yet derived at the current tick, after those it reads."""
        hit = self._queries.get(("derive",))
        if hit is not None:
            return hit[0]
        name = self.local("D")
        self._queries["derive",] = (name, ())
        fn = _Fn(f"def {name}():", [], generator=False)
        self._pending.append(fn)
        for key in self.info.derive_order:
            fn.add(0, f"if not DN.get({self.const(key)}): {self.ensurer(key)}()")
        fn.add(0, "return")
        return name

    # -- functions ------------------------------------------------------------------

    def _proc(self, p: Pred, modes: tuple[str, ...]) -> _Proc:
        proc = self._procs.get((p.indicator, modes))
        if proc is None:
            proc = _Proc(self.local("p"), p, modes, ["a"] * modes.count("f"))
            self._procs[p.indicator, modes] = proc
            self._generate(proc)
        return proc

    def _generate(self, proc: _Proc) -> None:
        p = proc.pred
        self.names[proc.name] = p.indicator
        params = [f"a{i}" for i, m in enumerate(proc.modes) if m != "f"]
        fn = _Fn(f"def {proc.name}({', '.join([*params, 'd'])}):", [*params, "d"])
        self._pending.append(fn)
        if not p.hidden:
            self._step(fn, 0, p)
            if p.recursive:
                fn.add(0, f"if d > MD: raise _deep({self.pred_id(p)})")
        args: list[Val] = [
            ("f", ("arg", i)) if m == "f" else ("x", f"a{i}", m) for i, m in enumerate(proc.modes)
        ]
        kinds: list[list[str]] = [[] for _ in proc.outs]
        self._clauses(fn, p, args, {}, 0, self._finish(args, kinds))
        fn.add(0, "return")
        fn.add(0, "yield")  # a generator even when no clause can succeed
        self._drain()
        # What every clause yields is what callers generated from now on may assume.
        for i, ks in enumerate(kinds):
            proc.outs[i] = _join(ks)

    def _finish(self, args: list[Val], kinds: list[list[str]]) -> Kont:
        """The end of a clause: yield the values of the arguments the caller left unbound."""

        def finish(fn: _Fn, env: Env, ind: int) -> None:
            outs = [self._value(fn, a, env, ind) for a in args if a[0] == "f"]
            for i, (_, kind) in enumerate(outs):
                kinds[i].append(kind)
            exprs = [e for e, _ in outs]
            if not exprs:
                fn.add(ind, "yield None")
            elif len(exprs) == 1:
                fn.add(ind, f"yield {exprs[0]}")
            else:
                fn.add(ind, f"yield ({', '.join(exprs)})")

        return finish

    # -- goals ------------------------------------------------------------------------

    def _seq(self, fn: _Fn, goals: list[tuple[Goal, Any]], i: int, env: Env, ind: int, k: Kont) -> None:
        """Goals ``i..`` (each with its clause instance), then ``k``."""
        if i == len(goals):
            k(fn, env, ind)
            return
        if ind >= _MAX_INDENT or self._nesting >= _MAX_NESTING:
            self._split(fn, goals, i, env, ind, k)
            return
        goal, inst = goals[i]

        def rest(fn2: _Fn, env2: Env, ind2: int) -> None:
            self._seq(fn2, goals, i + 1, env2, ind2, k)

        self._nesting += 1
        try:
            if isinstance(goal, Conj):
                self._seq(fn, [(g, inst) for g in goal.goals], 0, env, ind, rest)
            elif isinstance(goal, Not):
                self._negation(fn, goal, inst, env, ind, rest)
            elif isinstance(goal, Call):
                self._call(fn, goal, inst, env, ind, rest)
            else:  # a disjunction the compiler made itself: each branch, then the rest
                copies = fn.copies
                fn.copies *= len(goal.goals)
                for g in goal.goals:
                    self._seq(fn, [(g, inst)], 0, dict(env), ind, rest)
                fn.copies = copies
        finally:
            self._nesting -= 1

    def _split(self, fn: _Fn, goals: list[tuple[Goal, Any]], i: int, env: Env, ind: int, k: Kont) -> None:
        """Go on in a new function of what is bound: Python limits nesting in one function."""
        name = self.local("c")
        params = sorted(set(fn.params) | self._live(goals, i, env))
        inner = _Fn(f"def {name}({', '.join(params)}):", params, generator=fn.generator)
        inner.inline = fn.inline
        inner.copies = fn.copies  # written once per branch calling it
        self._pending.append(inner)
        call = f"{name}({', '.join(params)})"
        if fn.generator:
            fn.add(ind, f"yield from {call}")
        else:  # what it returns at a solution (True, or the answer), else None
            found = self.local("r")
            fn.add(ind, f"{found} = {call}")
            fn.add(ind, f"if {found} is not None: return {found}")
        env = dict(env)

        def job() -> None:
            self._seq(inner, goals, i, env, 0, k)
            inner.add(0, "return" if inner.generator else "return None")
            if inner.generator:
                inner.add(0, "yield")

        # Written later, from _drain, so that long clauses cost no deep recursion here.
        self._jobs.append(job)

    def _live(self, goals: list[tuple[Goal, Any]], i: int, env: Env) -> set[str]:
        """The locals that what follows goal ``i`` may read.

        They are those of the variables still to be met, of the heads of these
        clauses, and of every variable of the clauses around them.
        """
        last = self._last_seen.get(id(goals))
        if last is None or last[0] is not goals:
            # Where each variable of the goals is met last, worked out once per list of goals.
            seen: dict[Any, int] = {}
            for j, (goal, inst) in enumerate(goals):
                for call in calls_of(goal):
                    seen.update(((inst[0], n), j) for n in term_variables(call.term))
            for _, inst in goals:
                seen.update(((inst[0], n), len(goals)) for n in term_variables(inst[1].head))
            last = self._last_seen[id(goals)] = (goals, seen, {inst[0] for _, inst in goals})
        _, seen, instances = last
        keys = [key for key in env if key[0] not in instances or seen.get(key, -1) >= i]
        names: set[str] = set()
        stack = [env[key] for key in keys if key in env]
        followed: set[Any] = set()  # each variable's value walked once: values may share parts
        while stack:
            v = stack.pop()
            if v[0] == "x" and v[1].isidentifier():
                names.add(v[1])
            elif v[0] == "s":
                stack.extend(v[2])
            elif v[0] == "f" and v[1] in env and v[1] not in followed:
                followed.add(v[1])
                stack.append(env[v[1]])
            elif v[0] == "t":
                stack.extend(env[(v[2][0], n)] for n in term_variables(v[1]) if (v[2][0], n) in env)
        return names

    def _drain(self) -> None:
        """Write the functions that clauses were split into, until none is left."""
        while self._jobs:
            nesting, self._nesting = self._nesting, 0
            try:
                self._jobs.pop()()
            finally:
                self._nesting = nesting

    def _negation(self, fn: _Fn, goal: Not, inst: Any, env: Env, ind: int, k: Kont) -> None:
        r"""``\+ G``: a local function returns whether G has a solution; what it binds is undone."""
        name, mark = self.local("n"), self.local("m")
        fn.add(ind, f"def {name}():")
        generator, fn.generator = fn.generator, False

        def found(fn2: _Fn, env2: Env, ind2: int) -> None:
            del env2
            fn2.add(ind2, "return True")

        start = len(fn.lines)
        self._seq(fn, [(goal.goal, inst)], 0, dict(env), ind + 1, found)
        fn.add(ind + 1, "return False")
        fn.generator = generator
        if not any(_BINDS.search(line) for line in fn.lines[start:]):
            fn.add(ind, f"if not {name}():")
            k(fn, env, ind + 1)
            return
        # What the goal bound on its way to a solution is undone; failing, it undid it all itself.
        fn.add(ind, f"{mark} = len(TR)")
        fn.add(ind, f"if {name}():")
        fn.add(ind + 1, f"_undo(TR, {mark})")
        fn.add(ind, "else:")
        k(fn, env, ind + 1)

    def _call(self, fn: _Fn, goal: Call, inst: Any, env: Env, ind: int, k: Kont) -> None:
        term = goal.term
        if isinstance(term, Var):  # the checker refuses it; a query built by hand may still have it
            fn.add(ind, f"raise _err({self.at(inst[1], goal, 'call/1')}, 'cannot call a variable as a goal')")
            return
        args = [self._val(a, inst) for a in _args(term)]
        indicator = goal.indicator
        if indicator in BUILTINS:
            self._builtin(fn, goal, indicator, args, inst, env, ind, k)  # bindings only flow on: no copy
            return
        p = self.info.preds.get(indicator)
        if p is None:  # the checker refuses it too
            fn.add(ind, f"raise _err({self.at(inst[1], goal, indicator)}, 'undefined predicate {indicator}')")
            return
        if p.clauses and (
            p.recursive
            or fn.inline >= _MAX_INLINE
            or len(fn.lines) > _MAX_LINES
            or fn.copies * self._branches(p, args, env) > _COPIES
        ):
            self._call_proc(fn, p, args, env, ind, k)
            return
        fn.inline += 1
        self._clauses(fn, p, args, env, ind, k)
        fn.inline -= 1

    def _branches(self, p: Pred, args: list[Val], env: Env) -> int:
        """How many times a predicate written out here writes what follows it: once per clause and row."""
        n = len(p.clauses)
        if p.table is not None:
            _, static, filled = self.info.tables[p.table]
            n += len(self._unrolled(p, args, env)) if filled == "program" and len(static) <= _UNROLL else 1
        return max(n, 1)

    def _unrolled(self, p: Pred, args: list[Val], env: Env) -> list[tuple[Any, ...]]:
        """The rows of the program's facts for ``p`` that may match ``args`` (constants compared here)."""
        assert p.table is not None  # noqa: S101 - only tables have rows
        known = [self._resolve(a, env) for a in args]
        return [
            row
            for row in self.info.tables[p.table][1]
            if all(v[0] != "c" or same(v[1], x) for v, x in zip(known, row, strict=True))
        ]

    def _clauses(self, fn: _Fn, p: Pred, args: list[Val], env: Env, ind: int, k: Kont) -> None:
        """Every solution of ``p`` on ``args``, written out here: its clauses, then its rows.

        Clauses whose heads need no code here and whose bodies begin with the
        same goals on the same values (``goal_is(left, T) <- goal_direction(G, T) ∧ ...``
        and ``goal_is(straight, T) <- goal_direction(G, T) ∧ ...``) solve those
        goals once: the first clause records each of their solutions on its
        way, and the next ones take them from the record. Solutions, their
        order and errors are those of solving them again.
        """
        copies = fn.copies
        if p.clauses:
            fn.copies *= self._branches(p, args, env)
        heads = []
        for c in p.clauses:
            inst = (self.local("i"), c)
            pairs = list(zip(args, [self._val(h, inst) for h in _args(c.head)], strict=True))
            heads.append((inst, pairs, self._head_env(pairs, env)))
        i = 0
        while i < len(heads):
            inst, pairs, _ = heads[i]
            group, length = self._shared(heads, i)
            if group > 1:
                self._shared_clauses(fn, heads[i : i + group], length, ind, k)
                i += group
                continue
            body = [(g, inst) for g in _goals(inst[1].body)]

            def after_head(fn2: _Fn, env2: Env, ind2: int, body: list[tuple[Goal, Any]] = body) -> None:
                self._seq(fn2, body, 0, env2, ind2, k)

            self._unify_all(fn, pairs, dict(env), ind, after_head)
            i += 1
        fn.copies = copies
        if p.table is not None:
            self._rows(fn, p, args, dict(env), ind, k)

    def _head_env(self, pairs: list[tuple[Val, Val]], env: Env) -> Env | None:
        """The bindings after unifying a clause's head, if that needs no code at run time."""
        scratch = _Fn("", [])
        got: list[Env] = []
        self._unify_all(scratch, pairs, dict(env), 0, lambda _fn, env2, _ind: got.append(env2))
        return got[0] if got and len(scratch.lines) == 1 else None

    def _shared(self, heads: list[tuple[Any, Any, Env | None]], i: int) -> tuple[int, int]:
        """How many clauses from ``i`` on begin with the same goals, and how many goals they share."""
        first = heads[i]
        if first[2] is None:
            return 1, 0
        mine = self._signature(first[0], first[2])
        group, length = 1, len(mine)
        for inst, _, head_env in heads[i + 1 :]:
            if head_env is None:
                break
            theirs = self._signature(inst, head_env)
            common = 0
            while common < min(length, len(theirs)) and theirs[common] == mine[common]:
                common += 1
            if common == 0:
                break
            group, length = group + 1, common
        return (group, length) if length else (1, 0)

    def _signature(self, inst: Any, env: Env) -> list[Any]:
        """The clause's leading calls, as what they call on what values; unbound variables by order met."""
        fresh: dict[Any, int] = {}
        out = []
        for goal in _goals(inst[1].body):
            if not isinstance(goal, Call) or isinstance(goal.term, Var):
                break
            sig: list[Any] = [goal.indicator]
            stack: list[Term] = list(reversed(_args(goal.term)))
            ok = True
            while stack and ok:
                t = stack.pop()
                if isinstance(t, Compound):
                    sig.append((t.functor, len(t.args)))
                    stack.extend(reversed(t.args))
                elif isinstance(t, Var):
                    v = self._resolve(("f", (inst[0], self.local("_") if t.name == "_" else t.name)), env)
                    if v[0] == "f":
                        sig.append(("fresh", fresh.setdefault(v[1], len(fresh))))
                    elif v[0] == "x" or (v[0] == "c" and type(v[1]) in {str, int, float}):
                        sig.append((v[0], type(v[1]), v[1]))
                    else:
                        ok = False
                else:
                    sig.append(("term", type(t), t))
            if not ok:
                break
            out.append(tuple(sig))
        return out

    def _shared_clauses(
        self, fn: _Fn, heads: list[tuple[Any, Any, Env | None]], length: int, ind: int, k: Kont
    ) -> None:
        """Clauses sharing their first ``length`` goals: the first records their solutions for the rest."""
        memo = self.local("s")
        fn.add(ind, f"{memo} = []")
        recorded: list[list[str]] = []  # per place recording, the kinds of the values recorded
        constants: list[list[Any]] = []  # and those that are constants there (None if not)
        first_inst, _, first_env = heads[0]
        assert first_env is not None  # noqa: S101 - only clauses whose heads need no code share goals
        goals = [(g, first_inst) for g in _goals(first_inst[1].body)]
        names = self._prefix_fresh(first_inst, first_env, length)

        def record(fn2: _Fn, env2: Env, ind2: int) -> None:
            values = [self._resolve(("f", key), env2) for key in names]
            if fn2 is fn and all(v[0] in {"c", "x"} and (v[0] == "c" or v[2] in _GROUND) for v in values):
                exprs = [self._value(fn2, v, env2, ind2) for v in values]
                fn2.add(ind2, f"{memo}.append(({''.join(e + ', ' for e, _ in exprs)}))")
                recorded.append([kind for _, kind in exprs])
                constants.append([v[1] if v[0] == "c" else None for v in values])
            self._seq(fn2, goals, length, env2, ind2, k)

        self._seq(fn, goals[:length], 0, dict(first_env), ind, record)
        for inst, _, head_env in heads[1:]:
            assert head_env is not None  # noqa: S101
            body = [(g, inst) for g in _goals(inst[1].body)]
            theirs = self._prefix_fresh(inst, head_env, length)
            kinds = [_join(list(ks)) for ks in zip(*recorded, strict=True)] if recorded else None
            if kinds is None or len(theirs) != len(names):
                self._seq(fn, body, 0, dict(head_env), ind, k)  # nothing usable was recorded
                continue
            env2 = dict(head_env)
            targets = []
            for key, kind, values in zip(theirs, kinds, zip(*constants, strict=True), strict=True):
                if all(v is not None and same(v, values[0]) for v in values):
                    env2[key] = ("c", values[0])  # the same constant wherever it was recorded
                    targets.append("_")
                else:
                    targets.append(self._name(key))
                    env2[key] = ("x", targets[-1], kind)
            fn.add(ind, f"for ({''.join(t + ', ' for t in targets)}) in {memo}:")
            self._seq(fn, body, length, env2, ind + 1, k)

    def _prefix_fresh(self, inst: Any, env: Env, length: int) -> list[Any]:
        """The unbound variables (resolved keys) of a clause's first ``length`` goals, in order met."""
        out: list[Any] = []
        for goal in _goals(inst[1].body)[:length]:
            assert isinstance(goal, Call)  # noqa: S101 - signatures are made of calls
            for name in term_variables(goal.term):
                if name == "_":
                    continue
                v = self._resolve(("f", (inst[0], name)), env)
                if v[0] == "f" and v[1] not in out:
                    out.append(v[1])
        return out

    def _call_proc(self, fn: _Fn, p: Pred, args: list[Val], env: Env, ind: int, k: Kont) -> None:
        """Call the predicate's generated function for the mode of ``args``."""
        count: dict[Any, int] = {}
        for a in args:
            r = self._resolve(a, env)
            for key in _fresh(r, env):
                count[key] = count.get(key, 0) + (1 if r[0] == "f" else 2)
        modes: list[str] = []
        given: list[str] = []
        outs: list[Any] = []
        for a in args:
            r = self._resolve(a, env)
            if r[0] == "f" and count[r[1]] == 1:
                modes.append("f")
                outs.append(r[1])
            else:
                expr, kind = self._value(fn, r, env, ind)
                modes.append(kind if kind in "isa" else "g")
                given.append(expr)
        proc = self._proc(p, tuple(modes))
        targets = [self._name(key) for key in outs]
        depth = "d" if p.hidden else "d + 1"
        call = f"{proc.name}({', '.join([*given, depth])})"
        fn.add(ind, f"for {', '.join(targets) or '_'} in {call}:")
        for key, local, kind in zip(outs, targets, proc.outs, strict=True):
            env[key] = ("x", local, kind)
        k(fn, env, ind + 1)

    def _rows(self, fn: _Fn, p: Pred, args: list[Val], env: Env, ind: int, k: Kont) -> None:
        """Match the predicate's rows of facts: one step, as a call takes."""
        t = p.table
        assert t is not None  # noqa: S101 - only tables have rows
        _, static, filled = self.info.tables[t]
        small = filled == "program" and len(static) <= _UNROLL  # no step charged: a search cannot run away
        if small:
            rows = self._unrolled(p, args, env)
            if fn.copies * len(rows) <= _COPIES:
                # A few facts of the program itself: matched here and now, a branch of code per row.
                copies = fn.copies
                fn.copies *= max(len(rows), 1)
                for fact in rows:
                    self._unify_all(
                        fn, [(a, ("c", v)) for a, v in zip(args, fact, strict=True)], dict(env), ind, k
                    )
                fn.copies = copies
                return
        if not p.clauses and not small:
            self._step(fn, ind, p)
        if filled == "external":
            fn.add(ind, f"if XT[{t}] != M.tick: XR({t})")
        row = self.local("r")
        first: Val = self._resolve(args[0], env) if args else ("f", None)
        exact = False  # whether every row the index gives has exactly this first argument
        if first[0] == "c":
            key = index_key(first[1])
            fn.add(ind, f"for {row} in I{t}.get({self.const(key)}, ()):")
            exact = type(key) is str or type(key) is int
        elif first[0] == "x" and first[2] in "is":
            fn.add(ind, f"for {row} in I{t}.get({first[1]}, ()):")
            exact = True
        elif first[0] == "x" and first[2] in _GROUND:
            fn.add(ind, f"for {row} in I{t}.get(_ik({first[1]}), ()):")
        else:
            fn.add(ind, f"for {row} in L{t}:")
        pairs: list[tuple[Val, Val]] = [
            (a, ("x", f"{row}[{i}]", "g")) for i, a in enumerate(args) if i or not exact
        ]
        self._unify_all(fn, pairs, env, ind + 1, k)

    def _step(self, fn: _Fn, ind: int, p: Pred) -> None:
        """Charge one step against the budget, for a call to ``p``; consecutive steps are charged together."""
        pid = self.pred_id(p)
        lines = fn.lines
        pad = "    " * (ind + 1)
        if (
            len(lines) >= 2
            and lines[-2].startswith(pad + "M.s -= ")
            and lines[-1].startswith(pad + "if M.s < 0")
        ):
            n = int(lines[-2][len(pad) + 7 :]) + 1
            lines[-2:] = [f"{pad}M.s -= {n}", f"{pad}if M.s < 0: raise _long({pid})"]
            return
        fn.add(ind, "M.s -= 1")
        fn.add(ind, f"if M.s < 0: raise _long({pid})")

    # -- built-ins ------------------------------------------------------------------

    def _builtin(
        self, fn: _Fn, goal: Call, indicator: str, args: list[Val], inst: Any, env: Env, ind: int, k: Kont
    ) -> None:
        clause = inst[1]
        if indicator == "true/0":
            k(fn, env, ind)
        elif indicator == "=/2":
            self._unify_all(fn, [(args[0], args[1])], env, ind, k)
        elif indicator == "\\=/2":
            a = self._value(fn, args[0], env, ind)
            b = self._value(fn, args[1], env, ind)
            test = f"not {_eq(a, b)}" if a[1] in _GROUND and b[1] in _GROUND else f"_differ({a[0]}, {b[0]})"
            fn.add(ind, f"if {test}:")
            k(fn, env, ind + 1)
        elif indicator == "is/2":
            value = self._arith(fn, goal, [_args(goal.term)[1]], inst, env, ind)
            self._unify_all(fn, [(args[0], ("x", value, "n"))], env, ind, k)
        elif indicator[:-2] in _COMPARE:
            left, right = _args(goal.term)
            test = self._arith(fn, goal, [left, right], inst, env, ind, _COMPARE[indicator[:-2]])
            fn.add(ind, f"if {test}:")
            k(fn, env, ind + 1)
        elif indicator in {"val/3", "was/4", "assign/3"}:
            self._fluent(fn, self.at(clause, goal, indicator), indicator[0], args, env, ind, k)
        # fail/0 and false/0: nothing follows

    def _arith(
        self, fn: _Fn, goal: Call, terms: list[Term], inst: Any, env: Env, ind: int, op: str = ""
    ) -> str:
        """Evaluate ``terms`` (one, or two compared by ``op``) into a local (or a test); its name.

        Each computed value is checked as SWI-Prolog checks it: a float that
        overflowed or is not a number, or an integer product too large, is an
        error. An expression too deep, or with too many products to bound its
        integers, is evaluated at run time instead, checking every step.
        """
        pre: list[str] = []
        sides: list[str] = []
        checks: list[str] = []
        checked: set[str] = set()
        for t in terms:
            if _depth(t) > _DEEP or _products(t) > _INLINE_PRODUCTS:
                sides.append(self._evaluated(t, inst, env, pre))
                continue
            e = self._expr(t, inst, env, pre)
            if isinstance(t, Compound) and e not in self._literals:
                side = self.local("s")
                pre.append(f"{side} = {e}")
                bits = not _floating(t) and (_products(t) > 0 or bool(_CALLS.search(e)))
                big = f" or type({side}) is int and {side}.bit_length() > {_arith.MAX_INT_BITS}"
                size = big if bits else ""
                checks.append(f"if {side} - {side}{size}: raise _ABAD({side})")
                checked.add(side)
                e = side
            sides.append(e)
        out = self.local("x")
        value = f"{sides[0]} {op} {sides[1]}" if op else sides[0]
        pre.extend(checks)
        if not pre and not _CALLS.search(value):
            if op:  # a comparison that cannot fail: tested where it is written
                return f"({value})"
            fn.add(ind, f"{out} = {value}")
            return out
        w = self.at(inst[1], goal, goal.indicator)
        fn.add(ind, "try:")
        for line in pre:
            fn.add(ind + 1, line)
        # A comparison of the numbers computed (and checked) here cannot fail: tested where it is written.
        computed = value in checked or (bool(op) and not _CALLS.search(value))
        if not computed:
            fn.add(ind + 1, f"{out} = {value}")
        fn.add(ind, "except _AE as e:")
        fn.add(ind + 1, f"raise _aerr({w}, e) from None")
        return out if not computed else f"({value})" if op else value

    def _literal(self, value: float) -> str:
        """A number written in an expression; :meth:`_expr` folds operations on such literals."""
        if type(value) is float and not math.isfinite(value):
            return self.const(value)
        text = f"({value!r})"
        self._literals[text] = value
        return text

    def _folded(self, name: str, parts: list[str]) -> str | None:
        """``name`` applied to ``parts`` as a literal, when they are literals (variables known here)."""
        known = [self._literals.get(part) for part in parts]
        if any(k is None for k in known):
            return None
        value = _arith._fold(Compound(name, tuple(known)))  # type: ignore[arg-type]  # noqa: SLF001
        return None if value is None else self._literal(value)

    def _evaluated(self, term: Term, inst: Any, env: Env, pre: list[str]) -> str:
        """An expression nested too deep to write out: built as a term, then evaluated at run time."""
        local = self.local("z")
        v = self._val(term, inst)
        expr, _ = self._value_pre(v, env, pre)
        pre.append(f"{local} = _eval({expr})")
        return local

    def _expr(self, term: Term, inst: Any, env: Env, pre: list[str]) -> str:  # noqa: C901, PLR0911, PLR0912 - one case per kind of node
        """A Python expression for the value of ``term``; statements it needs first go in ``pre``."""
        value = _arith._fold(term)  # noqa: SLF001 - arithmetic's own constant folding
        if value is not None:
            return self._literal(value)
        if isinstance(term, Var):
            v = self._resolve(("f", (inst[0], term.name)), env) if term.name != "_" else ("f", None)
            if v[0] == "c" and type(v[1]) in {int, float}:
                return self._literal(v[1])
            if v[0] == "x" and v[2] in "in":
                return str(v[1])
            if v[0] == "f":
                return f"_unbound({term.name!r})"
            expr, _ = self._value_pre(v, env, pre)
            num = self.local("u")
            number = f"type({expr}) is float or type({expr}) is int"
            pre.append(f"{num} = {expr} if {number} else _num({expr}, {term.name!r})")
            return num
        if isinstance(term, Compound) and _arith.is_expression_functor(term):
            name, args = term.functor, term.args
            parts = [self._expr(a, inst, env, pre) for a in args]
            folded = self._folded(name, parts)
            if folded is not None:
                return folded
            if len(args) == 1:
                return (
                    f"(-{parts[0]})"
                    if name == "-"
                    else parts[0]
                    if name == "+"
                    else f"{_fn(name, 1)}({parts[0]})"
                )
            left, right = parts
            divisor = _arith._fold(args[1])  # noqa: SLF001
            if name in {"+", "-", "*"}:
                return f"({left} {name} {right})"
            if name in {"^", "**"} and type(divisor) is int and divisor == 2:
                # The seed squares differences: x * x, exactly what Python code writes.
                square = self.local("q")
                pre.append(f"{square} = {left}")
                return f"({square} * {square})"
            if name == "mod" and divisor:
                return f"({left} % {right})"
            return f"{_fn(name, 2)}({left}, {right})"
        if isinstance(term, Compound) and term.functor == "." and len(term.args) == 2:
            return self._evaluated(term, inst, env, pre)  # a list of one character: see _arith
        if isinstance(term, Compound):
            return f"_nofun({term.functor!r}, {len(term.args)})"
        if isinstance(term, Atom):
            return f"_num({term.name!r}, {term.name!r})"
        return f"({term!r})"

    def _fluent(self, fn: _Fn, w: int, kind: str, args: list[Val], env: Env, ind: int, k: Kont) -> None:
        """``val``, ``was`` or ``assign`` (``kind`` v, w or a): read the store, deriving first if needed."""
        fluent = self._resolve(args[0], env)
        time = self._resolve(args[-1], env)
        if fluent[0] != "c" or not (time[0] == "c" or (time[0] == "x" and time[2] in _GROUND)):
            # The general case: any fluent, any time; the engine finds the candidates.
            f = self._value(fn, fluent, env, ind)[0]
            t = self._value(fn, time, env, ind)[0]
            key, when, value = self.local("f"), self.local("t"), self.local("v")
            fn.add(ind, f"for {key}, {when}, {value} in _fg({kind!r}, {f}, {t}, {w}):")
            pairs: list[tuple[Val, Val]] = [(("x", f, "a"), ("x", key, "g")), (args[1], ("x", value, "g"))]
            pairs.append((args[2] if kind == "w" else ("x", t, "a"), ("x", when, "i")))
            self._generic_all(fn, pairs, env, ind + 1, k)
            return
        key_expr = self.const(fluent[1])
        t, tkind = self._value(fn, time, env, ind)
        if tkind != "i":
            fn.add(ind, f"if type({t}) is not int: raise _terr({w}, {t})")
        if fluent[1] in self.info.assigns:
            # val and assign at the current tick (was after it) read this tick's own assignments.
            op = ">" if kind == "w" else ">="
            fn.add(ind, f"if {t} {op} M.tick and not DN.get({key_expr}): {self.ensurer(fluent[1])}()")
        h, value = self.history(fluent[1]), self.local("v")
        pairs = [(args[1], ("x", value, "g"))]
        if kind == "v":
            fn.add(ind, f"for {value} in ({h}.lv if {h}.lt <= {t} else _vals({h}, {t})):")
        elif kind == "a":
            fn.add(ind, f"for {value} in _at({h}, {t}):")
        else:
            when, values = self.local("t"), self.local("w")
            # The latest assignments, or the ones before them when the latest are at t itself.
            latest = f"({h}.lt, {h}.lv) if {h}.lt < {t} else ({h}.pt, {h}.pv) if {h}.lt == {t}"
            fn.add(ind, f"{when}, {values} = {latest} else _was({h}, {t})")
            fn.add(ind, f"for {value} in {values}:")
            pairs.append((args[2], ("x", when, "i")))
        self._unify_all(fn, pairs, env, ind + 1, k)

    def history(self, key: Any) -> str:
        """The name of the global holding fluent ``key``'s history (empty until it is assigned)."""
        name = self._history_names.get(key)
        if name is None:
            name = self._history_names[key] = f"FH{len(self.histories)}"
            self.histories.append((name, key))
        return name

    # -- terms ------------------------------------------------------------------------

    def _val(self, term: Term, inst: Any) -> Val:
        """The compile-time description of ``term`` in clause instance ``inst``."""
        if isinstance(term, Var):
            return ("f", (inst[0], self.local("_") if term.name == "_" else term.name))
        if isinstance(term, Atom):
            return ("c", term.name)
        if not isinstance(term, Compound):
            return ("c", term)
        nodes, ground = 0, True
        stack: list[Term] = [term]
        while stack:
            t = stack.pop()
            nodes += 1
            if isinstance(t, Var):
                ground = False
            elif isinstance(t, Compound):
                stack.extend(t.args)
        if ground:
            return ("c", from_surface(term))
        if nodes > _SMALL:
            return ("t", term, inst)
        return ("s", term.functor, tuple(self._val(a, inst) for a in term.args))

    def _resolve(self, v: Val, env: Env) -> Val:
        while v[0] == "f" and v[1] in env:
            v = env[v[1]]
        return v

    def _name(self, key: Any) -> str:
        """A new local for variable ``key``, named after it to make the code readable."""
        name = key[1] if isinstance(key, tuple) and isinstance(key[1], str) else "a"
        return self.local("V" + "".join(ch for ch in name if ch.isalnum())[:12] + "_")

    def _value(self, fn: _Fn, v: Val, env: Env, ind: int) -> tuple[str, str]:
        """A Python expression building ``v`` and its kind; unbound variables become new Refs."""
        pre: list[str] = []
        out = self._value_pre(v, env, pre)
        for line in pre:
            fn.add(ind, line)
        return out

    def _value_pre(self, v: Val, env: Env, pre: list[str]) -> tuple[str, str]:
        key = None  # the variable whose value v is
        while v[0] == "f" and v[1] in env:
            key, v = v[1], env[v[1]]
        if key is not None and v[0] == "s" and _big(v, env):
            # A large structure a variable holds is built once, into a local, and shared from there:
            # X1 = f(X0, X0), X2 = f(X1, X1), ... would be written out 2 ** n times.
            expr, kind = self._value_pre(v, env, pre)
            local = self._name(key)
            pre.append(f"{local} = {expr}")
            env[key] = ("x", local, kind)
            return local, kind
        tag = v[0]
        if tag == "c":
            c = v[1]
            return self.const(c), {int: "i", str: "s", float: "n"}.get(type(c), "g")
        if tag == "x":
            return v[1], v[2]
        if tag == "f":
            local = self._name(v[1])
            pre.append(f"{local} = Ref()")
            env[v[1]] = ("x", local, "a")
            return local, "a"
        if tag == "t":
            term, inst = v[1], v[2]
            names = sorted(set(term_variables(term)) - {"_"})
            refs = [self._value_pre(("f", (inst[0], n)), env, pre)[0] for n in names]
            template = self.const(_template(term, names))
            return f"_inst({template}, ({''.join(r + ', ' for r in refs)}))", "a"
        parts = [self._value_pre(a, env, pre) for a in v[2]]
        kind = "g" if all(p[1] in _GROUND for p in parts) else "a"
        return f"({v[1]!r}, {', '.join(p[0] for p in parts)})", kind

    def _unify_all(self, fn: _Fn, pairs: list[tuple[Val, Val]], env: Env, ind: int, k: Kont) -> None:
        """Unify each pair in turn, then ``k``: decided here where possible, else by code."""
        if not pairs:
            k(fn, env, ind)
            return
        if len(pairs) > _MAX_PAIRS:
            # Each pair decided here nests the rest inside it (three calls a pair): so many are
            # unified at run time, in one test, as a structure too large to write out is.
            self._generic_all(fn, pairs, env, ind, k)
            return
        (a, b), rest = pairs[0], pairs[1:]

        def go_on(fn2: _Fn, env2: Env, ind2: int) -> None:
            self._unify_all(fn2, rest, env2, ind2, k)

        self._unify(fn, self._resolve(a, env), self._resolve(b, env), env, ind, go_on)

    def _unify(self, fn: _Fn, a: Val, b: Val, env: Env, ind: int, k: Kont) -> None:  # noqa: C901, PLR0912 - one case per pair of kinds
        if b[0] == "f" and a[0] != "f":
            a, b = b, a
        if a[0] == "f":
            if b[0] == "f" and b[1] == a[1]:
                k(fn, env, ind)
            elif b[0] in {"s", "t"} and a[1] in _fresh(b, env):
                self._generic(fn, a, b, env, ind, k)  # X = f(X): a cyclic term, as Prolog makes it
            elif b[0] == "t" or (b[0] == "x" and not b[1].isidentifier()):
                expr, kind = self._value(fn, b, env, ind)
                local = self._name(a[1])
                fn.add(ind, f"{local} = {expr}")
                env[a[1]] = ("x", local, kind)
                k(fn, env, ind)
            else:
                env[a[1]] = b  # a constant, a name, a structure or another variable: bound here
                k(fn, env, ind)
            return
        if b[0] == "c" or (b[0] == "x" and a[0] == "s"):
            a, b = b, a
        ta, tb = a[0], b[0]
        # Neither is unbound; a constant comes first, and a value before a structure.
        if ta == "c" and tb == "c":
            if same(a[1], b[1]):
                k(fn, env, ind)
        elif ta in {"c", "s", "x"} and tb == "s" and (_big(a, env) or _big(b, env)):
            self._generic(fn, a, b, env, ind, k)  # large structures (shared parts) unified at run time
        elif ta == "c" and tb == "s":
            c = a[1]
            if type(c) is tuple and len(c) == len(b[2]) + 1 and c[0] == b[1]:
                self._unify_all(fn, [(("c", x), y) for x, y in zip(c[1:], b[2], strict=True)], env, ind, k)
        elif ta == "s" and tb == "s":
            if a[1] == b[1] and len(a[2]) == len(b[2]):
                self._unify_all(fn, list(zip(a[2], b[2], strict=True)), env, ind, k)
        elif tb == "x" and b[2] in _GROUND and (ta == "c" or (ta == "x" and a[2] in _GROUND)):
            fn.add(ind, f"if {_eq(self._value(fn, a, env, ind), (b[1], b[2]))}:")
            k(fn, env, ind + 1)
        elif ta == "x" and a[2] in _GROUND and tb == "s":
            # A ground value against a pattern: test its shape, then match its parts.
            local = a[1]
            if not local.isidentifier():
                local = self.local("y")
                fn.add(ind, f"{local} = {a[1]}")
            n = len(b[2]) + 1
            fn.add(ind, f"if type({local}) is tuple and len({local}) == {n} and {local}[0] == {b[1]!r}:")
            parts = [(("x", f"{local}[{i + 1}]", "g"), sub) for i, sub in enumerate(b[2])]
            self._unify_all(fn, parts, env, ind + 1, k)
        else:
            self._generic(fn, a, b, env, ind, k)

    def _generic(self, fn: _Fn, a: Val, b: Val, env: Env, ind: int, k: Kont) -> None:
        """Unification at run time, undone on backtracking."""
        self._generic_all(fn, [(a, b)], env, ind, k)

    def _generic_all(self, fn: _Fn, pairs: list[tuple[Val, Val]], env: Env, ind: int, k: Kont) -> None:
        tests = []
        for a, b in pairs:
            ea, _ = self._value(fn, a, env, ind)
            eb, _ = self._value(fn, b, env, ind)
            tests.append(f"_unify({ea}, {eb}, TR)")
        mark = self.local("m")
        fn.add(ind, f"{mark} = len(TR)")
        fn.add(ind, f"if {' and '.join(tests)}:")
        k(fn, env, ind + 1)
        fn.add(ind, f"_undo(TR, {mark})")


_CALLS_SOLVER = re.compile(r"\b[pc]\d+\(|\b_fg\(")  # a call to code that takes steps, other than E...()
_ENSURE = re.compile(r"(: )(E\d+\(\))$")
_NEGATION = re.compile(r"( *)def n\d+\(\):$")


def _local_steps(lines: list[str]) -> list[str]:
    """A query's lines with its step budget in a local, ``s``, handed to the fluents it derives.

    Only for a query that calls no generated function taking steps but those
    deriving fluents (``E...()``, which take the budget from ``M.s`` and give it back).
    """
    out = []
    for line in lines:
        line = re.sub(r"\bM\.s\b", "s", line)  # noqa: PLW2901 - the line rewritten
        out.append(_ENSURE.sub(r"\1M.s = s; \2; s = M.s", line))
        negation = _NEGATION.fullmatch(line)
        if negation:  # a negation's local function charges the query's budget
            out.append(f"{negation[1]}    nonlocal s")
    return out


def _filled(lines: list[str]) -> list[str]:
    """``lines`` with ``pass`` in each block that nothing was written in (its goals cannot succeed)."""
    out = []
    for i, line in enumerate(lines):
        out.append(line)
        if line.endswith(":") and not line.lstrip().startswith("#"):
            depth = len(line) - len(line.lstrip())
            after = lines[i + 1] if i + 1 < len(lines) else ""
            if len(after) - len(after.lstrip()) <= depth:
                out.append(" " * (depth + 4) + "pass")
    return out


def goal_variables(goal: Goal) -> list[str]:
    """The named variables of ``goal``, in order of first occurrence."""
    names: list[str] = []
    for call in calls_of(goal):
        for v in term_variables(call.term):
            if v != "_" and v not in names:
                names.append(v)
    return names


def _products(term: Term) -> int:
    """How many multiplications and powers ``term`` has (they may grow integers past any bound)."""
    count, stack = 0, [term]
    while stack:
        t = stack.pop()
        if isinstance(t, Compound):
            count += t.functor in _PRODUCTS and len(t.args) == 2
            stack.extend(t.args)
    return count


_FLOAT_FUNCTIONS = frozenset({"sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "float"})


def _floating(term: Term) -> bool:
    """Whether arithmetic ``term`` always has a float value (never an integer, however large)."""
    stack = [term]
    while stack:
        t = stack.pop()
        if isinstance(t, float) or (isinstance(t, Compound) and t.functor in _FLOAT_FUNCTIONS):
            return True
        if isinstance(t, Compound) and t.functor in {"+", "-", "*", "/"} and len(t.args) <= 2:
            stack.extend(t.args)  # a float operand makes the result a float
    return False


def _depth(term: Term) -> int:
    """How deep ``term`` is nested (an atom, a number or a variable is 0), worked out without recursion."""
    deepest = 0
    stack = [(term, 0)]
    while stack:
        t, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(t, Compound):
            stack.extend((a, d + 1) for a in t.args)
    return deepest


def _names(v: Val) -> Iterator[str]:
    """The Python locals a Val refers to."""
    stack = [v]
    while stack:
        x = stack.pop()
        if x[0] == "x" and x[1].isidentifier():
            yield x[1]
        elif x[0] == "s":
            stack.extend(x[2])


def _join(kinds: list[str]) -> str:
    """What is known of a value that may come from any of several places."""
    if not kinds:
        return "a"
    if all(k == kinds[0] for k in kinds):
        return kinds[0]
    if all(k in "in" for k in kinds):
        return "n"
    return "g" if all(k in _GROUND for k in kinds) else "a"


def _eq(a: tuple[str, str], b: tuple[str, str]) -> str:
    """A test that two ground values are the same term, written for what is known of them."""
    (ea, ka), (eb, kb) = a, b
    if ka == "s" or kb == "s":
        return f"({ea} == {eb})"  # only an atom equals an atom
    if ka == "i" or kb == "i":
        both = ka == kb  # two integers: equal values are the same term
        return f"({ea} == {eb})" if both else f"({ea} == {eb} and type({eb if ka == 'i' else ea}) is int)"
    if not (ea.isidentifier() and eb.isidentifier()):
        return f"_same({ea}, {eb})"  # a literal: never the same object
    return f"({ea} is {eb} or _same({ea}, {eb}))"


def _fresh(v: Val, env: Env) -> list[Any]:
    """The unbound variables in ``v``, each once.

    A variable's value is walked once: ``X1 = f(X0, X0), X2 = f(X1, X1), ...``
    shares its parts, and walking each path through them would take 2 ** n steps.
    """
    out: list[Any] = []
    stack = [v]
    seen: set[Any] = set()  # the variables met
    while stack:
        x = stack.pop()
        while x[0] == "f" and x[1] in env and x[1] not in seen:
            seen.add(x[1])
            x = env[x[1]]
        if x[0] == "f":
            if x[1] not in env and x[1] not in seen:  # unbound, met first here
                seen.add(x[1])
                out.append(x[1])
        elif x[0] == "s":
            stack.extend(x[2])
        elif x[0] == "t":
            inst = x[2]
            stack.extend(("f", (inst[0], n)) for n in set(term_variables(x[1])) - {"_"})
    return out


def _big(v: Val, env: Env) -> bool:
    """Whether the structure ``v`` has more than ``_SMALL`` nodes written out (walking at most that many)."""
    stack, nodes = [v], 0
    while stack:
        x = stack.pop()
        while x[0] == "f" and x[1] in env:
            x = env[x[1]]
        nodes += 1
        if nodes > _SMALL:
            return True
        if x[0] == "s":
            stack.extend(x[2])
        elif x[0] == "t":
            return True
    return False


class Hole:
    """A variable's place in a template, filled by the ``index``-th value given."""

    __slots__ = ("index",)

    def __init__(self, index: int) -> None:
        """The place of the ``index``-th variable."""
        self.index = index


def _template(term: Term, names: list[str]) -> Any:
    """``term`` as a runtime term with a :class:`Hole` for each named variable (``None`` for ``_``)."""
    position = {n: i for i, n in enumerate(names)}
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
        elif isinstance(t, Var):
            out.append(None if t.name == "_" else Hole(position[t.name]))
        elif isinstance(t, Atom):
            out.append(t.name)
        else:
            out.append(t)
    return out[0]


_FUNCTION_NAMES = {"/": "div", "mod": "mod", "^": "caret", "**": "power", "-": "minus", "+": "plus"}


def _fn(name: str, arity: int) -> str:
    return f"F{arity}_{_FUNCTION_NAMES.get(name, name)}"


def arithmetic_functions() -> dict[str, Any]:
    """The arithmetic functions the generated code calls, by their names in it."""
    out: dict[str, Any] = {}
    for name, f2 in _arith._BINARY.items():  # noqa: SLF001 - arithmetic's own tables
        out[_fn(name, 2)] = f2
    for name, f1 in _arith._UNARY.items():  # noqa: SLF001
        out[_fn(name, 1)] = f1
    return out
