"""Clauses compiled to straight-line Python functions, built with the ``ast`` module.

The closures of :mod:`situated.rules._compile` solve any goal; this module
solves the common ones faster. It works on *modes*: a predicate called with
some arguments bound to ground values (``steer(D, T)`` with ``T`` bound) and
the others fresh variables becomes one Python generator function of the bound
values, yielding the tuple of the others for each solution::

    def p3_oi(a1, depth):          # steer(D, T), T bound: yields (D,)
        ...depth and step checks...
        for f in INDEX.get(...):   # steer(left, T) <- whisker_sensor(on, T).
            if f[1] == a1 ...:
                yield ('left',)
        ...

A clause's variables are Python locals, bound once: no variables, no trail,
no unification. A ground value from a fact, a fluent or a table is matched
against a pattern by tests and subscripts written out in the code.

That needs every value to be ground when it is bound, which the compiler
checks as it goes (a mode analysis: which variables are bound at each goal).
Anything it cannot prove -- a call with a partly bound argument, an answer
left non-ground, a variable called as a goal -- raises :class:`Unsupported`,
and the engine solves that query or clause with the closures instead. The
answers, their order, the errors and the depth and step limits are the
closures' own (``tests/rules/test_codegen.py`` compares the two).

No program text becomes code: atoms, numbers and ground terms enter the tree
as constants, and names are made up here. The code of one program is
compiled once and shared by every engine built from it (a rule layer builds a
fresh engine on every reset); each engine runs it in its own namespace, where
the names stand for its own predicates, facts, fluents and tables.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, TypeAlias

from situated.rules import _arith
from situated.rules._compile import too_deep, too_long
from situated.rules._runtime import from_surface, identical, index_key, to_python
from situated.rules.errors import RuleRuntimeError
from situated.rules.fluents import FluentStore, _History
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
    is_ground,
    variables,
)

if TYPE_CHECKING:
    from situated.rules._compile import Machine, Pred

__all__ = ["CodeGen", "NeedsDerivation", "Space", "Unsupported"]

Mode: TypeAlias = tuple[bool, ...]  # per argument: bound to a ground value when called
Key: TypeAlias = tuple[Any, ...]  # what a generated function is for
Bound: TypeAlias = dict[str, str]  # variable name -> the local holding its ground value
Steps: TypeAlias = list[tuple[str, Any, Any]]  # ("test", expr, None) or ("let", local, expr)
Cont: TypeAlias = Callable[[Bound], list[ast.stmt]]

_MAX_SIZE = 400  # continuations per function: beyond, disjunctions would copy too much code
_INLINE_SIZE = 150  # beyond, a call inlines no more predicates: it calls their generators
_BUILTIN_NAMES = frozenset(
    {"true/0", "fail/0", "false/0", "=/2", "\\=/2", "is/2", "val/3", "was/4", "assign/3"}
)
_COMPARISONS = {"</2": "<", ">/2": ">", "=</2": "=<", ">=/2": ">=", "=:=/2": "=:=", "=\\=/2": "=\\="}


class Unsupported(Exception):  # noqa: N818 - not an error: the closures solve it instead
    """A goal or mode outside what this module compiles."""


class _TooBig(Exception):  # noqa: N818 - not an error: the call is not inlined
    """Inlining a predicate would copy too much code."""


class NeedsDerivation(Exception):  # noqa: N818 - not an error: the query derives, then runs again
    """A generated query reached a fluent at the current tick before its assignments were derived.

    Queries run before deriving, since most read only inputs and the history
    before the tick (``was``); one that reads the tick's own assignments
    (``val``, ``assign``, or ``was`` after the tick) stops here, the engine
    derives, and the query runs again. It has changed nothing meanwhile.
    """


# -- helpers the generated code calls ------------------------------------------


def _same(a: Any, b: Any) -> bool:
    """Unification of two ground runtime terms: ``1`` and ``1.0`` differ."""
    if a is b:
        return True
    ta = type(a)
    if ta is not type(b):
        return False
    if ta is not tuple:
        return bool(a == b)
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):  # noqa: B905 - the lengths are equal
        if x is not y:
            tx = type(x)
            if tx is not type(y) or (tx is tuple and not identical(x, y)) or (tx is not tuple and x != y):
                return False
    return True


def _vals(h: _History, t: int) -> Any:
    """``val``: the values of the assignments at the latest time at or before ``t``."""
    times = h.times
    last = times[-1]
    if last <= t and (len(times) == 1 or times[-2] != last):
        return (h.values[-1],)
    group = FluentStore.at_or_before(h, t)
    return () if group is None else h.values[group[1] : group[2]]


def _was(h: _History, t: int) -> tuple[int, Any] | None:
    """``was``: the latest time before ``t`` and the values assigned then."""
    times = h.times
    last = times[-1]
    if last < t and (len(times) == 1 or times[-2] != last):
        return last, (h.values[-1],)
    n = len(times)
    # The usual other case: one assignment at t (an input), one alone before it.
    if n >= 2 and last == t and times[-2] < t and (n == 2 or times[-3] != times[-2]):
        return times[-2], (h.values[-2],)
    group = FluentStore.before(h, t)
    return None if group is None else (group[0], h.values[group[1] : group[2]])


def _assigned(h: _History, t: int) -> Any:
    """``assign``: the values assigned at ``t`` itself."""
    group = FluentStore.exactly(h, t)
    return () if group is None else h.values[group[1] : group[2]]


class _Table:
    """One mode of a tabled predicate: its answers per input, for one engine version."""

    __slots__ = ("rows", "version")

    def __init__(self) -> None:
        self.rows: dict[Any, list[Any]] = {}
        self.version = -1


def _tabled(table: _Table, m: Machine, fn: Callable[..., list[Any]], key: tuple[Any, ...], depth: int) -> Any:
    """The table's answers for ``key``, computed by ``fn`` (the predicate's listing function) if new."""
    if table.version != m.version:
        table.rows.clear()
        table.version = m.version
    rows = table.rows.get(key)
    if rows is None:
        rows = table.rows[key] = fn(*key, depth)
    return rows


_ARITH_ERRORS = (_arith.ArithError, ArithmeticError, ValueError)


def _arith_error(where: tuple[str, int, int, str, str], e: Exception) -> RuleRuntimeError:
    source, line, column, context, ind = where
    message = _arith.error_message(e)
    return RuleRuntimeError(source, line, column, f"arithmetic error: {message} in {ind}, {context}")


def _time_error(where: tuple[str, int, int, str, str], t: Any) -> RuleRuntimeError:
    source, line, column, context, ind = where
    return RuleRuntimeError(source, line, column, f"{ind}: the time must be an integer, not {t!r}, {context}")


_HELPERS: dict[str, Any] = {
    "_same": _same,
    "_vals": _vals,
    "_was": _was,
    "_assigned": _assigned,
    "_tabled": _tabled,
    "_ik": index_key,
    "_deep": too_deep,
    "_long": too_long,
    "_read": _arith._read,  # noqa: SLF001 - arithmetic's own reader, shared
    "_unbound": _arith._unbound,  # noqa: SLF001
    "_ARITH_ERRORS": _ARITH_ERRORS,
    "_NEED": NeedsDerivation,
    "_aerr": _arith_error,
    "_terr": _time_error,
    "_tp": to_python,
}


# -- small ast builders ---------------------------------------------------------


def _n(name: str) -> ast.Name:
    return ast.Name(name, ast.Load())


def _st(name: str) -> ast.Name:
    return ast.Name(name, ast.Store())


def _c(value: Any) -> ast.expr:
    return ast.Constant(value)


def _call(fn: str | ast.expr, *args: ast.expr) -> ast.Call:
    return ast.Call(_n(fn) if isinstance(fn, str) else fn, list(args), [])


# The locals of the function being built known to hold an int (a query's time, given
# as an int): tests on them need no type dispatch. Switched with each function built.
_INTS: list[set[str]] = [set()]


def _is_int(v: ast.expr) -> bool:
    return isinstance(v, ast.Name) and v.id in _INTS[-1]


def _key_of(v: ast.expr) -> ast.expr:
    """``index_key(v)``, with the usual cases (an atom, an integer) written out."""
    if _is_int(v):
        return _tuple([_c(False), v])  # noqa: FBT003 - a constant
    return ast.IfExp(
        _type_is(v, "str"),
        v,
        ast.IfExp(_type_is(v, "int"), _tuple([_c(False), v]), _call("_ik", v)),  # noqa: FBT003 - a constant
    )


def _is(a: ast.expr, b: ast.expr) -> ast.expr:
    return ast.Compare(a, [ast.Is()], [b])


def _eq(a: ast.expr, b: ast.expr) -> ast.expr:
    return ast.Compare(a, [ast.Eq()], [b])


def _type_is(a: ast.expr, typename: str) -> ast.expr:
    return _is(_call("type", a), _n(typename))


def _and(*tests: ast.expr) -> ast.expr:
    return tests[0] if len(tests) == 1 else ast.BoolOp(ast.And(), list(tests))


def _sub(a: ast.expr, i: int) -> ast.expr:
    return ast.Subscript(a, _c(i), ast.Load())


def _tuple(items: list[ast.expr]) -> ast.expr:
    return ast.Tuple(items, ast.Load())


def _assign(name: str, value: ast.expr) -> ast.stmt:
    return ast.Assign([_st(name)], value)


def _raise(exc: ast.expr) -> ast.stmt:
    return ast.Raise(exc, _c(None))


def _same_test(a: ast.expr, b: ast.expr) -> ast.expr:
    """``a`` and ``b`` (ground) unify: the scalar case written out, ``_same`` for the rest."""
    if isinstance(a, ast.Constant):
        return _const_test(b, a.value)
    if isinstance(b, ast.Constant):
        return _const_test(a, b.value)
    if _is_int(a) or _is_int(b):
        known, other = (a, b) if _is_int(a) else (b, a)
        return _eq(other, known) if _is_int(other) else _and(_eq(other, known), _type_is(other, "int"))
    return ast.BoolOp(
        ast.Or(),
        [
            _is(a, b),
            _and(
                _is(_call("type", a), _call("type", b)),
                # Tuples are compared by _same, not ==, which recurses on deep terms.
                ast.IfExp(_type_is(a, "tuple"), _call("_same", a, b), _eq(a, b)),
            ),
        ],
    )


def _const_test(v: ast.expr, c: Any) -> ast.expr:
    tc = type(c)
    if tc is str:
        return _eq(v, _c(c))
    if tc is int or tc is float:
        return _and(_type_is(v, tc.__name__), _eq(v, _c(c)))
    return _call("_same", v, _c(c))


def _emit(steps: Steps, inner: list[ast.stmt]) -> list[ast.stmt]:
    """The statements that run ``inner`` when the steps' tests pass, after their bindings."""
    out = inner
    for kind, a, b in reversed(steps):
        if kind == "let":
            out = [_assign(a, b), *out]
        elif len(out) == 1 and isinstance(out[0], ast.If) and not out[0].orelse:
            out = [ast.If(_and(a, out[0].test), out[0].body, [])]
        else:
            out = [ast.If(a, out, [])]
    return out


def _ground(term: Term) -> bool:
    return is_ground(term)


def _vars(term: Term) -> Iterator[str]:
    return (v.name for v in variables(term))


# Terms nested deeper than this are not written out as Python code (Python's
# compiler recurses on nested expressions): the closures build them.
_DEEP = 32


def _known(term: Term, b: Bound) -> bool:
    """Whether ``term`` is ground once the bound variables are substituted."""
    return all(n != "_" and n in b for n in _vars(term))


def _goal_vars(goal: Goal) -> Iterator[str]:
    if isinstance(goal, Call):
        yield from _vars(goal.term)
    elif isinstance(goal, Conj | Disj):
        for g in goal.goals:
            yield from _goal_vars(g)
    elif isinstance(goal, Not):
        yield from _goal_vars(goal.goal)


def _seen_sets(clause: Clause) -> dict[int, frozenset[str]]:
    """For each call in the body (by id), the variables met before it, as the closures' Status has them."""
    out: dict[int, frozenset[str]] = {}

    def walk(goal: Goal, seen: set[str]) -> set[str]:
        if isinstance(goal, Call):
            out[id(goal)] = frozenset(seen)
            return seen | set(_vars(goal.term))
        if isinstance(goal, Conj):
            for g in goal.goals:
                seen = walk(g, seen)
            return seen
        if isinstance(goal, Disj):
            after = set(seen)
            for g in goal.goals:
                after |= walk(g, set(seen))
            return after
        if isinstance(goal, Not):
            return seen | walk(goal.goal, set(seen))
        return seen

    walk(clause.body, set(_vars(clause.head)))
    return out


def _context(clause: Clause) -> str:
    return f"in rule {format_term(clause.head)} at line {clause.line}"


class _Arith(_arith._Builder):  # noqa: SLF001 - arithmetic's own tree builder, reading locals
    def __init__(self, fn: _Fn, b: Bound, seen: frozenset[str]) -> None:
        super().__init__(lambda v: None)  # noqa: ARG005 - var() below reads locals, not slots
        self.fn = fn
        self.b = b
        self.seen = seen
        self.read: dict[str, str] = {}

    def global_name(self, value: Any) -> ast.Name:
        return _n(self.fn.gen.value(value))

    def temp(self, value: ast.expr) -> ast.Name:
        name = self.fn.local("t")
        self.stmts.append(_assign(name, value))
        return _n(name)

    def var(self, v: Var) -> ast.expr:
        local = self.b.get(v.name) if v.name != "_" else None
        if local is None:
            if v.name not in self.seen:  # no slot in the closures: raised where the expression reads it
                return _call("_unbound", _c(v.name))
            # A slot in the closures: raised in its turn among the reads, as they do.
            self.stmts.append(ast.Expr(_call("_unbound", _c(v.name))))
            return _c(0)
        if local in _INTS[-1]:
            return _n(local)
        r = self.read.get(v.name)
        if r is None:
            r = self.read[v.name] = self.fn.local("x")
            self.stmts.append(_assign(r, _n(local)))
            convert = _assign(r, _call("_read", _n(r), _c(v.name)))
            self.stmts.append(ast.If(ast.UnaryOp(ast.Not(), _type_is(_n(r), "float")), [convert], []))
        return _n(r)


class _Fn:
    """One generated function being written: its locals, its helpers, the keys it calls."""

    def __init__(self, gen: CodeGen, name: str, clause: Clause) -> None:
        self.gen = gen
        self.name = name
        self.clause = clause
        self.count = 0
        self.size = 0
        self.helpers: list[ast.stmt] = []
        self.deps: set[Key] = set()
        self.inlining = 0
        self.direct: Goal | None = None  # a query's goal when it is one call on its variables

    def local(self, hint: str) -> str:
        self.count += 1
        return f"{hint}_{self.count}"

    def where(self, goal: Call) -> tuple[str, int, int, str, str]:
        c = self.clause
        line, column = (goal.line, goal.column) if goal.line else (c.line, c.column)
        return (c.source, line, column, _context(c), goal.indicator)


class _PredInfo:
    __slots__ = ("clauses", "external", "fact_only", "has_facts", "recursive", "tabled")

    def __init__(self, p: Pred, clauses: list[Clause], *, is_input: bool) -> None:
        self.clauses = clauses
        self.fact_only = p.fact_only
        self.tabled = p.tabled
        self.recursive = p.recursive
        self.external = p.external is not None
        self.has_facts = is_input or self.external or bool(p.static_facts)


class _Entry:
    __slots__ = ("code", "deps", "name", "tree")

    def __init__(self, name: str, code: Any, deps: set[Key], tree: ast.Module) -> None:
        self.name = name
        self.code = code
        self.deps = deps
        self.tree = tree


class CodeGen:
    """The generated code of one program, shared by every engine built from it."""

    def __init__(self, preds: dict[str, Pred], groups: dict[str, list[Clause]], inputs: set[str]) -> None:
        """Note what each predicate is (facts, rules, tabled...); nothing is compiled yet."""
        self.info = {
            ind: _PredInfo(p, groups.get(ind, []), is_input=ind in inputs) for ind, p in preds.items()
        }
        self.assigns = groups.get("assign/3", [])
        self.specs: dict[str, tuple[Any, ...]] = {}  # global name -> what it stands for in an engine
        self._spec_names: dict[tuple[Any, ...], str] = {}
        self.values: dict[str, Any] = dict(_HELPERS)
        self._value_names: dict[int, str] = {}
        self.entries: dict[Key, _Entry | None] = {}
        self._names: dict[Key, str] = {}
        self._building: set[Key] = set()
        self._seen: dict[int, tuple[Clause, dict[int, frozenset[str]]]] = {}
        self.query_goals: dict[int, Goal] = {}
        self.closures_ok = False  # an engine built the closures without error

    # names

    def goal_key(self, goal: Goal) -> int:
        """The id standing for a query's goal in keys (hashing a goal walks all of it); kept alive here."""
        self.query_goals.setdefault(id(goal), goal)  # alive here, so no other goal gets its id
        return id(goal)

    def spec(self, *what: Any) -> str:
        """The global name of an engine's object: ("pred", ind), ("facts", ind), ("machine",)..."""
        name = self._spec_names.get(what)
        if name is None:
            name = self._spec_names[what] = f"G{len(self._spec_names)}"
            self.specs[name] = what
        return name

    def value(self, value: Any) -> str:
        """The global name of a value shared by every engine (a function, an error's place)."""
        name = self._value_names.get(id(value))
        if name is None or self.values[name] is not value:
            name = f"V{len(self.values)}"
            self._value_names[id(value)] = name
            self.values[name] = value
        return name

    def name_of(self, key: Key) -> str:
        name = self._names.get(key)
        if name is None:
            name = self._names[key] = f"{key[0]}{len(self._names)}"
        return name

    # entries

    def source(self) -> str:
        """The generated code so far, as Python source (to read; it is never run as text)."""
        return "\n\n".join(ast.unparse(e.tree) for e in self.entries.values() if e is not None)

    def entry(self, key: Key) -> _Entry | None:
        """The compiled function for ``key`` if it and everything it calls compiled."""
        self._make(key)
        seen: set[Key] = set()
        stack = [key]
        while stack:
            k = stack.pop()
            if k in seen:
                continue
            seen.add(k)
            e = self.entries.get(k)
            if e is None:
                return None
            stack.extend(e.deps)
        return self.entries[key]

    def _make(self, key: Key) -> None:
        if key in self.entries or key in self._building:
            return
        self._building.add(key)
        _INTS.append(set())
        try:
            fn, defn = self._build(key)
            module = ast.fix_missing_locations(_Filled().visit(ast.Module([*fn.helpers, defn], [])))
            code = compile(module, f"<rules {fn.name}>", "exec")
            self.entries[key] = _Entry(fn.name, code, fn.deps, module)
        except (Unsupported, RecursionError):
            # RecursionError: a body too long for the generator's own recursion
            # (one level a goal) or for Python's compiler; the closures run it.
            self.entries[key] = None
        finally:
            _INTS.pop()
            self._building.discard(key)

    def pred_fn(self, fn: _Fn, ind: str, mode: Mode, kind: str = "p") -> str:
        """The name of the generator (kind ``"t"``: list) for ``ind`` in ``mode``; Unsupported if none."""
        key = (kind, ind, mode)
        self._make(key)
        if key not in self._building and self.entries[key] is None:
            raise Unsupported(ind)
        fn.deps.add(key)
        return self.name_of(key)

    def _build(self, key: Key) -> tuple[_Fn, ast.FunctionDef]:
        kind = key[0]
        if kind in {"p", "t"}:
            return self._pred_function(key)
        if kind == "d":
            return self._derive_function(key)
        if kind == "e":
            return self._entry_function(key)
        if kind == "D":
            return self._derive_all()
        return self._query_function(key)

    # functions

    def _pred_function(self, key: Key) -> tuple[_Fn, ast.FunctionDef]:
        """A generator of the predicate's solutions in ``mode`` (kind ``"t"``: a function listing them)."""
        kind, ind, mode = key
        listed = kind == "t"
        info = self.info[ind]
        name = self.name_of(key)
        fn = _Fn(self, name, info.clauses[0] if info.clauses else Clause(Atom("$facts")))
        params = [f"a{i}" for i, bound in enumerate(mode) if bound]
        p, m = self.spec("pred", ind), self.spec("machine")
        body: list[ast.stmt] = [
            ast.If(
                ast.Compare(_n("depth"), [ast.Gt()], [_n(self.spec("max_depth"))]),
                [_raise(_call("_deep", _n(m), _n(p)))],
                [],
            ),
            ast.AugAssign(ast.Attribute(_n(m), "budget", ast.Store()), ast.Sub(), _c(1)),
            ast.If(
                ast.Compare(ast.Attribute(_n(m), "budget", ast.Load()), [ast.Lt()], [_c(0)]),
                [_raise(_call("_long", _n(m), _n(p)))],
                [],
            ),
        ]
        if info.recursive:
            body.append(_assign("_pred", _n(p)))  # named in the error when Python's stack runs out
        if info.external:
            body.append(ast.Expr(_call(ast.Attribute(_n(p), "refresh", ast.Load()), _n(m))))
        body.append(_assign("d1", ast.BinOp(_n("depth"), ast.Add(), _c(1))))
        for clause in info.clauses:
            fn.clause = clause
            head = clause.head.args if isinstance(clause.head, Compound) else ()
            steps: Steps = []
            b: Bound = {}
            for i, bound in enumerate(mode):
                if bound:
                    b = self.match(fn, _n(f"a{i}"), head[i], b, steps)
            outs = [a for a, bound in zip(head, mode, strict=True) if not bound]

            def done(b2: Bound, outs: list[Term] = outs) -> list[ast.stmt]:
                row = _tuple([self.build(o, b2) for o in outs])
                if listed:
                    return [ast.Expr(_call(ast.Attribute(_n("out"), "append", ast.Load()), row))]
                return [ast.Expr(ast.Yield(row))]

            body.extend(_emit(steps, self.goals(fn, [clause.body], b, _n("d1"), done)))
        if info.has_facts:
            body.extend(self._facts_loop(fn, ind, mode, listed=listed))
        if listed:
            body.insert(0, _assign("out", ast.List([], ast.Load())))
            body.append(ast.Return(_n("out")))
        else:
            body.extend([ast.Return(None), ast.Expr(ast.Yield(_tuple([])))])  # a generator, always
        return fn, _def(name, [*params, "depth"], body)

    def _facts_loop(self, fn: _Fn, ind: str, mode: Mode, *, listed: bool = False) -> list[ast.stmt]:
        f = fn.local("f")
        candidates: ast.expr = _n(self.spec("facts", ind))
        if mode and mode[0]:
            candidates = _call(
                ast.Attribute(_n(self.spec("index", ind)), "get", ast.Load()), _key_of(_n("a0")), _tuple([])
            )
        tests = [_same_test(_n(f"a{i}"), _sub(_n(f), i)) for i, bound in enumerate(mode) if bound]
        row = _tuple([_sub(_n(f), i) for i, bound in enumerate(mode) if not bound])
        out = ast.Expr(
            _call(ast.Attribute(_n("out"), "append", ast.Load()), row) if listed else ast.Yield(row)
        )
        return [ast.For(_st(f), candidates, [ast.If(_and(*tests), [out], [])] if tests else [out], [])]

    def _derive_function(self, key: Key) -> tuple[_Fn, ast.FunctionDef]:
        clause = self.assigns[key[1]]
        name = self.name_of(key)
        fn = _Fn(self, name, clause)
        head = clause.head.args if isinstance(clause.head, Compound) else ()
        steps: Steps = []
        b = self.match(fn, _n("t"), head[2], {}, steps)

        def done(b2: Bound) -> list[ast.stmt]:
            made = ast.Attribute(_n("made"), "append", ast.Load())
            return [ast.Expr(_call(made, _tuple([self.build(head[0], b2), self.build(head[1], b2)])))]

        body = _emit(steps, self.goals(fn, [clause.body], b, _n("depth"), done))
        return fn, _def(name, ["t", "depth", "made"], [*body, ast.Return(None)])

    def _derive_all(self) -> tuple[_Fn, ast.FunctionDef]:
        """Every ``assign`` clause in turn, in one function of the tick (an int).

        ``w`` names the clause being solved, for the error when Python's stack runs out.
        """
        name = self.name_of(("D",))
        fn = _Fn(self, name, self.assigns[0] if self.assigns else Clause(Atom("$derive")))
        _INTS[-1].add("t")
        body: list[ast.stmt] = []
        for i, clause in enumerate(self.assigns):
            fn.clause = clause
            head = clause.head.args if isinstance(clause.head, Compound) else ()
            steps: Steps = []
            b = self.match(fn, _n("t"), head[2], {}, steps)

            def done(b2: Bound, head: tuple[Term, ...] = head) -> list[ast.stmt]:
                made = ast.Attribute(_n("made"), "append", ast.Load())
                return [ast.Expr(_call(made, _tuple([self.build(head[0], b2), self.build(head[1], b2)])))]

            body.append(_assign("w", _c(i)))
            body.extend(_emit(steps, self.goals(fn, [clause.body], b, _c(0), done)))
        handler = ast.ExceptHandler(_n("RecursionError"), "e", [_raise(_call("_DREC", _n("w"), _n("e")))])
        return fn, _def(
            name, ["t", "made"], [_assign("w", _c(0)), ast.Try(body, [handler], [], []), ast.Return(None)]
        )

    def _query_function(self, key: Key) -> tuple[_Fn, ast.FunctionDef]:
        _, goal_id, names, bound, style = key
        goal = self.query_goals[goal_id]
        name = self.name_of(key)
        head = Compound("$query", tuple(Var(n) for n in names)) if names else Atom("$query")
        fn = _Fn(self, name, Clause(head, goal, "<query>", 1, 1))
        if _is_direct(goal, names):
            fn.direct = goal
        b: Bound = {n: f"q{i}" for i, n in enumerate(names) if n in bound}
        params = [b[n] for n in names if n in bound]
        shown = [n for n in names if not n.startswith("_")]
        pre: list[ast.stmt] = []
        if style == "holds":

            def done(b2: Bound) -> list[ast.stmt]:
                del b2
                return [ast.Return(_c(True))]  # noqa: FBT003 - a constant in the tree

            post: list[ast.stmt] = [ast.Return(_c(False))]  # noqa: FBT003
        elif style == "first":

            def done(b2: Bound) -> list[ast.stmt]:
                return [ast.Return(_tuple([self.build(Var(n), b2) for n in shown]))]

            post = [ast.Return(_c(None))]
        else:
            pre = [_assign("out", ast.List([], ast.Load()))]

            def done(b2: Bound) -> list[ast.stmt]:
                append = ast.Attribute(_n("out"), "append", ast.Load())
                return [ast.Expr(_call(append, _tuple([self.build(Var(n), b2) for n in shown])))]

            post = [ast.Return(_n("out"))]
        body = self.goals(fn, [goal], b, _n("depth"), done)
        return fn, _def(name, [*params, "depth"], [*pre, *body, *post])

    def _entry_function(self, key: Key) -> tuple[_Fn, ast.FunctionDef]:
        """A query called positionally, every value an int (a time): the whole call in one function.

        It does what the engine's wrapper of a query function does (the query's
        own step, deriving when a fluent of the tick is read before its
        assignments are, the answer as Python values), with the values known to
        be ints; other values go to the general wrapper, ``S<name>``.
        """
        _, goal_id, names, order, style = key
        goal = self.query_goals[goal_id]
        name = self.name_of(key)
        head = Compound("$query", tuple(Var(n) for n in names)) if names else Atom("$query")
        fn = _Fn(self, name, Clause(head, goal, "<query>", 1, 1))
        if _is_direct(goal, names):
            fn.direct = goal
        params = [f"q{i}" for i in range(len(order))]
        b: Bound = dict(zip(order, params, strict=True))
        _INTS[-1].update(params)
        shown = [n for n in names if not n.startswith("_")]
        if style == "holds":

            def done(b2: Bound) -> list[ast.stmt]:
                del b2
                return [ast.Return(_c(True))]  # noqa: FBT003 - a constant in the tree

            miss: ast.expr = _c(False)  # noqa: FBT003
        else:

            def done(b2: Bound) -> list[ast.stmt]:
                return [ast.Return(_tuple([_python_of(self.build(Var(n), b2)) for n in shown]))]

            miss = _c(None)
        m = _n(self.spec("machine"))
        not_ints: list[ast.expr] = [ast.UnaryOp(ast.Not(), _type_is(_n(p), "int")) for p in params]
        slow = ast.If(
            ast.BoolOp(ast.Or(), not_ints) if len(not_ints) > 1 else not_ints[0],
            [ast.Return(_call(f"S{name}", *(_n(p) for p in params)))],
            [],
        )
        steps = ast.BinOp(ast.Attribute(m, "max_steps", ast.Load()), ast.Sub(), _c(1))
        body = self.goals(fn, [goal], b, _c(1), done)
        attempt = ast.Try(
            [*body, ast.Return(miss)],
            [
                ast.ExceptHandler(_n("_NEED"), None, [ast.Pass()]),
                ast.ExceptHandler(_n("RecursionError"), "e", [_raise(_call("_QREC", _n("e")))]),
            ],
            [],
            [],
        )
        again = [ast.Expr(_call("_DERIVE")), ast.Return(_call(name, *(_n(p) for p in params)))]
        return fn, _def(name, params, [slow, _assign_attr(m, "budget", steps), attempt, *again])

    # terms

    def build(self, term: Term, b: Bound) -> ast.expr:
        """The ground value of ``term``; Unsupported if a variable in it is not bound."""
        if deeper_than(term, _DEEP):
            raise Unsupported("a term too deep to write out")
        if isinstance(term, Var):
            local = b.get(term.name) if term.name != "_" else None
            if local is None:
                raise Unsupported(f"{term.name} is not bound")
            return _n(local)
        if not isinstance(term, Compound) or _ground(term):
            return _c(from_surface(term))
        return _tuple([_c(term.functor), *(self.build(a, b) for a in term.args)])

    def match(self, fn: _Fn, value: ast.expr, pat: Term, b: Bound, steps: Steps) -> Bound:
        """Steps matching the ground ``value`` against ``pat``; the bindings after them."""
        if deeper_than(pat, _DEEP):
            raise Unsupported("a term too deep to write out")
        if isinstance(pat, Var):
            if pat.name == "_":
                return b
            local = b.get(pat.name)
            if local is not None:
                steps.append(("test", _same_test(_n(local), value), None))
                return b
            local = fn.local("v")
            steps.append(("let", local, value))
            if _is_int(value):
                _INTS[-1].add(local)
            return {**b, pat.name: local}
        if not isinstance(pat, Compound) or _ground(pat):
            steps.append(("test", _const_test(value, from_surface(pat)), None))
            return b
        if not isinstance(value, ast.Name):
            local = fn.local("s")
            steps.append(("let", local, value))
            value = _n(local)
        n = len(pat.args) + 1
        shape = _and(
            _type_is(value, "tuple"), _eq(_call("len", value), _c(n)), _eq(_sub(value, 0), _c(pat.functor))
        )
        steps.append(("test", shape, None))
        for i, a in enumerate(pat.args):
            b = self.match(fn, _sub(value, i + 1), a, b, steps)
        return b

    # goals

    def goals(self, fn: _Fn, gs: list[Goal], b: Bound, depth: ast.expr, cont: Cont) -> list[ast.stmt]:
        """Statements running ``cont`` once for each solution of the goals, in order."""
        if not gs:
            fn.size += 1
            if fn.inlining and fn.size > _INLINE_SIZE:
                raise _TooBig
            if fn.size > _MAX_SIZE:
                raise Unsupported("too much code")
            return cont(b)
        g, rest = gs[0], gs[1:]
        if isinstance(g, Conj):
            return self.goals(fn, [*g.goals, *rest], b, depth, cont)

        def k(b2: Bound) -> list[ast.stmt]:
            return self.goals(fn, rest, b2, depth, cont)

        if isinstance(g, Disj):
            out: list[ast.stmt] = []
            for branch in g.goals:
                out.extend(self.goals(fn, [branch], b, depth, k))
            return out
        if isinstance(g, Not):
            return self.negation(fn, g.goal, b, k)
        return self.call(fn, g, b, depth, k)

    def negation(self, fn: _Fn, goal: Goal, b: Bound, k: Cont) -> list[ast.stmt]:
        used = [n for n in dict.fromkeys(_goal_vars(goal)) if n in b]
        name = fn.local(f"{fn.name}_not")
        inner = _Fn(self, name, fn.clause)
        inner.count = fn.count
        params = {n: f"n{i}" for i, n in enumerate(used)}

        def found(b2: Bound) -> list[ast.stmt]:
            del b2
            return [ast.Return(_c(True))]  # noqa: FBT003 - a constant in the tree

        # As the closures do, a negated goal is solved at depth 0.
        body = self.goals(inner, [goal], params, _c(0), found)
        fn.count = inner.count
        fn.size += inner.size
        fn.helpers.extend(inner.helpers)
        fn.deps |= inner.deps
        fn.helpers.append(_def(name, list(params.values()), [*body, ast.Return(_c(False))]))  # noqa: FBT003
        test = ast.UnaryOp(ast.Not(), _call(name, *(_n(b[n]) for n in used)))
        return [ast.If(test, k(b), [])]

    def call(self, fn: _Fn, goal: Call, b: Bound, depth: ast.expr, k: Cont) -> list[ast.stmt]:  # noqa: C901, PLR0912, PLR0915, PLR0911 - one return per kind of goal
        term = goal.term
        if isinstance(term, Var):
            raise Unsupported("a variable as a goal")
        ind = goal.indicator
        args = term.args if isinstance(term, Compound) else ()
        if ind in _COMPARISONS:
            return self.comparison(fn, goal, _COMPARISONS[ind], args, b, k)
        if ind in _BUILTIN_NAMES:
            if ind == "true/0":
                return k(b)
            if ind in {"fail/0", "false/0"}:
                return []
            if ind == "=/2":
                return self.unify(fn, args[0], args[1], b, k)
            if ind == "\\=/2":
                if not (_known(args[0], b) and _known(args[1], b)):
                    raise Unsupported("\\= on unbound terms")
                test = ast.UnaryOp(ast.Not(), _same_test(self.build(args[0], b), self.build(args[1], b)))
                return [ast.If(test, k(b), [])]
            if ind == "is/2":
                return self.is_goal(fn, goal, args, b, k)
            return self.fluent(fn, goal, ind, args, b, k)
        info = self.info.get(ind)
        if info is None:
            raise Unsupported(f"{ind} is not defined")
        if info.fact_only:
            return self.fact_call(fn, ind, info, args, b, k)
        mode: list[bool] = []
        outs: list[str] = []
        seen: set[str] = set()
        for a in args:
            if _known(a, b):
                mode.append(True)
            elif isinstance(a, Var) and (a.name == "_" or a.name not in seen):
                mode.append(False)
                outs.append(a.name)
                seen.add(a.name)
            else:
                raise Unsupported(f"{ind} called with a partly bound argument")
        # As the closures do: a table only when every argument left unbound is made of
        # variables not seen before in the clause (else they hold variables there, and
        # the call is solved lazily), and never for a query that is just this call.
        tabled = info.tabled and goal is not fn.direct
        if tabled:
            met = self.seen_at(fn.clause, goal)
            tabled = not any(
                not bound and any(n != "_" and n in met for n in _vars(a))
                for a, bound in zip(args, mode, strict=True)
            )
        if not info.recursive and not tabled:
            size, helpers, deps = fn.size, len(fn.helpers), set(fn.deps)
            fn.inlining += 1
            try:
                return self.inline(fn, ind, info, args, tuple(mode), outs, b, depth, k)
            except _TooBig:
                fn.size, fn.deps = size, deps
                del fn.helpers[helpers:]
            finally:
                fn.inlining -= 1
        callee = self.pred_fn(fn, ind, tuple(mode), "t" if tabled else "p")
        ins = [self.build(a, b) for a, bound in zip(args, mode, strict=True) if bound]
        b2 = dict(b)
        targets: list[ast.expr] = []
        for o in outs:
            if o == "_":
                targets.append(_st("_"))
            else:
                local = b2[o] = fn.local("v")
                targets.append(_st(local))
        target: ast.expr = ast.Tuple(targets, ast.Store()) if targets else _st("_")
        if tabled:
            return self.tabled(fn, ind, tuple(mode), callee, ins, depth, target, k(b2))
        return [ast.For(target, _call(callee, *ins, depth), k(b2), [])]

    def inline(  # noqa: C901, PLR0912, PLR0917, PLR0915, PLR0913 - the parts of one call
        self,
        fn: _Fn,
        ind: str,
        info: _PredInfo,
        args: tuple[Term, ...],
        mode: Mode,
        outs: list[str],
        b: Bound,
        depth: ast.expr,
        k: Cont,
    ) -> list[ast.stmt]:
        """The predicate's clauses written out at the call, as its generator would run them."""
        p, m = _n(self.spec("pred", ind)), _n(self.spec("machine"))
        stmts: list[ast.stmt] = [
            ast.If(
                ast.Compare(depth, [ast.Gt()], [_n(self.spec("max_depth"))]),
                [_raise(_call("_deep", m, p))],
                [],
            ),
            ast.AugAssign(ast.Attribute(m, "budget", ast.Store()), ast.Sub(), _c(1)),
            ast.If(
                ast.Compare(ast.Attribute(m, "budget", ast.Load()), [ast.Lt()], [_c(0)]),
                [_raise(_call("_long", m, p))],
                [],
            ),
        ]
        if info.external:
            stmts.append(ast.Expr(_call(ast.Attribute(p, "refresh", ast.Load()), m)))
        if isinstance(depth, ast.Constant) and type(depth.value) is int:
            inner: ast.expr = _c(depth.value + 1)
        else:
            d = fn.local("d")
            stmts.append(_assign(d, ast.BinOp(depth, ast.Add(), _c(1))))
            inner = _n(d)
        ins: list[ast.expr] = []
        for a, bound in zip(args, mode, strict=True):
            if bound:
                value = self.build(a, b)
                if not isinstance(value, ast.Name | ast.Constant):
                    local = fn.local("a")
                    stmts.append(_assign(local, value))
                    value = _n(local)
                ins.append(value)
        caller = fn.clause
        for clause in info.clauses:
            head = clause.head.args if isinstance(clause.head, Compound) else ()
            fn.clause = clause
            steps: Steps = []
            bc: Bound = {}
            values = iter(ins)
            for i, bound in enumerate(mode):
                if bound:
                    bc = self.match(fn, next(values), head[i], bc, steps)
            head_outs = [a for a, bound in zip(head, mode, strict=True) if not bound]

            def done(b2: Bound, head_outs: list[Term] = head_outs, clause: Clause = clause) -> list[ast.stmt]:
                back: list[ast.stmt] = []
                bk = dict(b)
                for name, pattern in zip(outs, head_outs, strict=True):
                    value = self.build(pattern, b2)
                    if name != "_":
                        local = bk[name] = fn.local("v")
                        back.append(_assign(local, value))
                fn.clause = caller
                try:
                    return [*back, *k(bk)]
                finally:
                    fn.clause = clause

            try:
                stmts.extend(_emit(steps, self.goals(fn, [clause.body], bc, inner, done)))
            finally:
                fn.clause = caller
        if info.has_facts:
            f = fn.local("f")
            candidates: ast.expr = _n(self.spec("facts", ind))
            if mode and mode[0]:
                get = ast.Attribute(_n(self.spec("index", ind)), "get", ast.Load())
                candidates = _call(get, _key_of(ins[0]), _tuple([]))
            steps = []
            values = iter(ins)
            bk = dict(b)
            for i, bound in enumerate(mode):
                if bound:
                    steps.append(("test", _same_test(next(values), _sub(_n(f), i)), None))
            for name, i in zip(outs, [i for i, bound in enumerate(mode) if not bound], strict=True):
                if name != "_":
                    local = bk[name] = fn.local("v")
                    steps.append(("let", local, _sub(_n(f), i)))
            stmts.append(ast.For(_st(f), candidates, _emit(steps, k(bk)), []))
        return stmts

    def tabled(  # noqa: PLR0917, PLR0913 - the parts of one call
        self,
        fn: _Fn,
        ind: str,
        mode: Mode,
        callee: str,
        ins: list[ast.expr],
        depth: ast.expr,
        target: ast.expr,
        body: list[ast.stmt],
    ) -> list[ast.stmt]:
        """The call answered from this tick's table: ``_tabled``, the usual case written out."""
        table, m = _n(self.spec("table", ind, mode)), _n(self.spec("machine"))
        key, rows = fn.local("key"), fn.local("rows")
        fresh = ast.Compare(
            ast.Attribute(table, "version", ast.Load()), [ast.Eq()], [ast.Attribute(m, "version", ast.Load())]
        )
        table_rows = ast.Attribute(table, "rows", ast.Load())
        get = _call(ast.Attribute(table_rows, "get", ast.Load()), _n(key))
        # _tabled, written out: computed (and stored) when new, the table emptied when stale.
        compute = ast.Assign(
            [_st(rows), ast.Subscript(table_rows, _n(key), ast.Store())], _call(callee, *ins, depth)
        )
        stale = [
            ast.Expr(_call(ast.Attribute(table_rows, "clear", ast.Load()))),
            _assign_attr(table, "version", ast.Attribute(m, "version", ast.Load())),
            compute,
        ]
        return [
            _assign(key, _tuple(ins)),
            ast.If(
                fresh,
                [
                    _assign(rows, get),
                    # Answered from the table: one step, as the call took.
                    ast.If(_is(_n(rows), _c(None)), [compute], self.charge(ind)),
                ],
                stale,
            ),
            ast.For(target, _n(rows), body, []),
        ]

    def fact_call(  # noqa: PLR0913, PLR0917 - a compiler of every kind of goal branches on each
        self, fn: _Fn, ind: str, info: _PredInfo, args: tuple[Term, ...], b: Bound, k: Cont
    ) -> list[ast.stmt]:
        # One step, as the closures' fact goal takes: backtracking over facts is bounded.
        pre: list[ast.stmt] = self.charge(ind)
        if info.external:
            p = self.spec("pred", ind)
            pre.append(ast.Expr(_call(ast.Attribute(_n(p), "refresh", ast.Load()), _n(self.spec("machine")))))
        candidates: ast.expr = _n(self.spec("facts", ind))
        skip_first = False
        if args and _known(args[0], b):
            get = ast.Attribute(_n(self.spec("index", ind)), "get", ast.Load())
            if _ground(args[0]):
                c = from_surface(args[0])
                candidates = _call(get, _c(index_key(c)), _tuple([]))
                skip_first = type(c) in {str, int, float}  # equal keys: equal constants
            else:
                a0 = self.build(args[0], b)
                if not isinstance(a0, ast.Name):
                    local = fn.local("k")
                    pre.append(_assign(local, a0))
                    a0 = _n(local)
                candidates = _call(get, _key_of(a0), _tuple([]))
        f = fn.local("f")
        steps: Steps = []
        b2 = b
        for i, a in enumerate(args):
            if i == 0 and skip_first:
                continue
            b2 = self.match(fn, _sub(_n(f), i), a, b2, steps)
        return [*pre, ast.For(_st(f), candidates, _emit(steps, k(b2)), [])]

    def seen_at(self, clause: Clause, goal: Call) -> frozenset[str]:
        """The variables of ``clause`` met before ``goal`` (the closures' known or maybe ones)."""
        sets = self._seen.get(id(clause))
        if sets is None or sets[0] is not clause:
            sets = self._seen[id(clause)] = (clause, _seen_sets(clause))
        return sets[1].get(id(goal), frozenset())

    def charge(self, ind: str) -> list[ast.stmt]:
        """One step of the budget, for a call to ``ind``; past ``max_steps``, the closures' error."""
        p, m = _n(self.spec("pred", ind)), _n(self.spec("machine"))
        return [
            ast.AugAssign(ast.Attribute(m, "budget", ast.Store()), ast.Sub(), _c(1)),
            ast.If(
                ast.Compare(ast.Attribute(m, "budget", ast.Load()), [ast.Lt()], [_c(0)]),
                [_raise(_call("_long", m, p))],
                [],
            ),
        ]

    def unify(self, fn: _Fn, a: Term, c: Term, b: Bound, k: Cont) -> list[ast.stmt]:
        for target, source in ((a, c), (c, a)):
            if isinstance(target, Var) and target.name != "_" and target.name not in b and _known(source, b):
                local = fn.local("v")
                return [_assign(local, self.build(source, b)), *k({**b, target.name: local})]
        for known, pattern in ((a, c), (c, a)):
            if _known(known, b):
                steps: Steps = []
                b2 = self.match(fn, self.build(known, b), pattern, b, steps)
                return _emit(steps, k(b2))
        raise Unsupported("= of two unbound terms")

    def arith(
        self, fn: _Fn, goal: Call, b: Bound, compute: Callable[[_Arith], ast.expr]
    ) -> tuple[list[ast.stmt], str]:
        builder = _Arith(fn, b, self.seen_at(fn.clause, goal))
        try:
            result = compute(builder)
        except _arith.ArithError:
            raise Unsupported("arithmetic that does not compile") from None
        r = fn.local("r")
        where = _n(self.value(fn.where(goal)))
        handler = ast.ExceptHandler(_n("_ARITH_ERRORS"), "e", [_raise(_call("_aerr", where, _n("e")))])
        return [ast.Try([*builder.stmts, _assign(r, result)], [handler], [], [])], r

    def is_goal(self, fn: _Fn, goal: Call, args: tuple[Term, ...], b: Bound, k: Cont) -> list[ast.stmt]:
        lhs, rhs = args
        stmts, r = self.arith(fn, goal, b, lambda ab: ab.expr(rhs))
        if isinstance(lhs, Var) and lhs.name not in b:
            return [*stmts, *k(b if lhs.name == "_" else {**b, lhs.name: r})]
        if not _known(lhs, b):
            raise Unsupported("is with a partly bound left side")
        return [*stmts, ast.If(_same_test(self.build(lhs, b), _n(r)), k(b), [])]

    def comparison(  # noqa: PLR0913, PLR0917 - a compiler of every kind of goal branches on each
        self, fn: _Fn, goal: Call, op: str, args: tuple[Term, ...], b: Bound, k: Cont
    ) -> list[ast.stmt]:
        left, right = args

        def compare(ab: _Arith) -> ast.expr:
            x = ab.expr(left)
            y = ab.expr(right)
            return ast.Compare(x, [_arith._CMP_OPS[op]], [y])  # noqa: SLF001 - arithmetic's own table

        stmts, r = self.arith(fn, goal, b, compare)
        return [*stmts, ast.If(_n(r), k(b), [])]

    def fluent(  # noqa: PLR0913, PLR0917, PLR0915 - a compiler of every kind of goal branches on each
        self, fn: _Fn, goal: Call, ind: str, args: tuple[Term, ...], b: Bound, k: Cont
    ) -> list[ast.stmt]:
        fluent, value = args[0], args[1]
        time = args[-1]
        if not _known(fluent, b):
            raise Unsupported("a fluent that is not bound")
        h = fn.local("h")
        lookup = _call(ast.Attribute(_n(self.spec("store")), "get", ast.Load()), self.build(fluent, b))
        if ind == "assign/3" and not _known(time, b):
            if not (isinstance(time, Var) and time.name != "_"):
                raise Unsupported("assign with a partly bound time")
            tt, v = fn.local("v"), fn.local("v")
            steps: Steps = []
            b2 = self.match(fn, _n(v), value, {**b, time.name: tt}, steps)
            pairs = _call(
                "zip", ast.Attribute(_n(h), "times", ast.Load()), ast.Attribute(_n(h), "values", ast.Load())
            )
            loop = ast.For(ast.Tuple([_st(tt), _st(v)], ast.Store()), pairs, _emit(steps, k(b2)), [])
            m = _n(self.spec("machine"))
            pending = ast.Compare(
                ast.Attribute(m, "derived", ast.Load()),
                [ast.NotEq()],
                [ast.Attribute(m, "version", ast.Load())],
            )
            return [
                ast.If(pending, [ast.Raise(_n("_NEED"), None)], []),
                _assign(h, lookup),
                ast.If(ast.Compare(_n(h), [ast.IsNot()], [_c(None)]), [loop], []),
            ]
        if not _known(time, b):
            raise Unsupported("a fluent at an unbound time")
        t = fn.local("t")
        tv = self.build(time, b)
        stmts: list[ast.stmt] = [_assign(t, tv)]
        if _is_int(tv):
            _INTS[-1].add(t)
        not_int = ast.UnaryOp(ast.Not(), _type_is(_n(t), "int"))
        v, vs = fn.local("v"), fn.local("vs")
        steps = []
        m = _n(self.spec("machine"))
        pending = ast.Compare(
            ast.Attribute(m, "derived", ast.Load()), [ast.NotEq()], [ast.Attribute(m, "version", ast.Load())]
        )
        need: ast.stmt = ast.If(pending, [ast.Raise(_n("_NEED"), None)], [])
        times, last = fn.local("times"), fn.local("last")
        values = ast.Attribute(_n(h), "values", ast.Load())
        # One value, assigned before (was) or at or before (val) the time: the usual case, no call.
        one = [
            _assign(times, ast.Attribute(_n(h), "times", ast.Load())),
            _assign(last, ast.Subscript(_n(times), _c(-1), ast.Load())),
        ]
        alone = ast.BoolOp(
            ast.Or(),
            [
                _eq(_call("len", _n(times)), _c(1)),
                ast.Compare(_sub(_n(times), -2), [ast.NotEq()], [_n(last)]),
            ],
        )
        if ind == "was/4":
            need = ast.If(
                _and(ast.Compare(_n(t), [ast.Gt()], [ast.Attribute(m, "tick", ast.Load())]), pending),
                [ast.Raise(_n("_NEED"), None)],
                [],
            )
            g, t1 = fn.local("g"), fn.local("t1")
            when: Steps = []
            b1 = self.match(fn, _n(t1), args[2], b, when)
            b2 = self.match(fn, _n(v), value, b1, steps)
            each: ast.stmt = ast.For(_st(v), _n(vs), _emit(steps, k(b2)), [])
            slow = [
                _assign(g, _call("_was", _n(h), _n(t))),
                ast.If(
                    _is(_n(g), _c(None)),
                    [_assign(t1, _c(None))],
                    [_assign(t1, _sub(_n(g), 0)), _assign(vs, _sub(_n(g), 1))],
                ),
            ]
            fast = [_assign(t1, _n(last)), _assign(vs, _tuple([ast.Subscript(values, _c(-1), ast.Load())]))]
            test = _and(ast.Compare(_n(last), [ast.Lt()], [_n(t)]), alone)
            found = [*one, ast.If(test, fast, slow), ast.If(_is_not_none(t1), _emit(when, [each]), [])]
        else:
            b2 = self.match(fn, _n(v), value, b, steps)
            if ind == "val/3":
                fast = [_assign(vs, _tuple([ast.Subscript(values, _c(-1), ast.Load())]))]
                test = _and(ast.Compare(_n(last), [ast.LtE()], [_n(t)]), alone)
                found = [*one, ast.If(test, fast, [_assign(vs, _call("_vals", _n(h), _n(t)))])]
            else:
                found = [_assign(vs, _call("_assigned", _n(h), _n(t)))]
            found.append(ast.For(_st(v), _n(vs), _emit(steps, k(b2)), []))
        look = [_assign(h, lookup), ast.If(_is_not_none(h), found, [])]
        if t in _INTS[-1]:
            stmts.extend([need, *look])
        elif ind == "assign/3":
            stmts.append(ast.If(_type_is(_n(t), "int"), [need, *look], []))  # any other time never holds
        else:
            stmts.append(ast.If(not_int, [_raise(_call("_terr", _n(self.value(fn.where(goal))), _n(t)))], []))
            stmts.extend([need, *look])
        return stmts


class _Filled(ast.NodeTransformer):
    """Gives ``pass`` to every empty block: a goal that never succeeds leaves its loop empty."""

    def generic_visit(self, node: ast.AST) -> ast.AST:
        super().generic_visit(node)
        if isinstance(node, ast.For | ast.If | ast.Try | ast.FunctionDef) and not node.body:
            node.body = [ast.Pass()]
        return node


def _assign_attr(obj: ast.expr, attr: str, value: ast.expr) -> ast.stmt:
    return ast.Assign([ast.Attribute(obj, attr, ast.Store())], value)


def _python_of(v: ast.expr) -> ast.expr:
    """``to_python(v)`` of a ground value, the scalar cases written out."""
    if _is_int(v):
        return v
    if (isinstance(v, ast.Constant) and type(v.value) in {int, float}) or (
        isinstance(v, ast.Constant) and type(v.value) is str and v.value != "[]"
    ):
        return v
    if not isinstance(v, ast.Name):
        return _call("_tp", v)
    scalar = ast.BoolOp(
        ast.Or(),
        [
            _type_is(v, "float"),
            _type_is(v, "int"),
            _and(_type_is(v, "str"), ast.Compare(v, [ast.NotEq()], [_c("[]")])),
        ],
    )
    return ast.IfExp(scalar, v, _call("_tp", v))


def _is_direct(goal: Goal, names: tuple[str, ...]) -> bool:
    """Whether a query's goal is one call on its variables in order (the engine's direct query)."""
    if not isinstance(goal, Call) or not isinstance(goal.term, Compound) or "_" in names:
        return False
    if goal.indicator in _BUILTIN_NAMES or goal.indicator in _COMPARISONS:
        return False
    return tuple(a.name if isinstance(a, Var) else None for a in goal.term.args) == names


def _is_not_none(name: str) -> ast.expr:
    return ast.Compare(_n(name), [ast.IsNot()], [_c(None)])


def _def(name: str, params: list[str], body: list[ast.stmt]) -> ast.FunctionDef:
    args = ast.arguments([], [ast.arg(p) for p in params], None, [], [], None, [])
    return ast.FunctionDef(name, args, body or [ast.Pass()], [], None, None)


class Space:
    """One engine's namespace for a program's generated code: its own predicates, fluents, tables."""

    def __init__(
        self,
        gen: CodeGen,
        preds: dict[str, Pred],
        m: Machine,
        store: dict[Any, _History],
        extras: dict[str, Any] | None = None,
    ) -> None:
        """Nothing is run yet; functions are defined as they are asked for.

        ``extras`` are the engine's own helpers: ``_DERIVE`` and ``_QREC``.
        """
        self.gen = gen
        self.preds = preds
        self.m = m
        self.store = store
        self.ns: dict[str, Any] = {"__builtins__": __builtins__, "math": math, **(extras or {})}
        self.defined: set[Key] = set()
        self.tables: dict[Any, _Table] = {}
        self._specs_done = 0

    def function(self, key: Key) -> Callable[..., Any] | None:
        """The engine's function for ``key``, or ``None`` when the closures must solve it."""
        entry = self.gen.entry(key)
        if entry is None:
            return None
        self._define(key)
        fn: Callable[..., Any] = self.ns[entry.name]
        return fn

    def entry(self, key: Key, slow: Callable[..., Any]) -> Callable[..., Any] | None:
        """The engine's entry function for ``key`` (kind ``"e"``), ``slow`` taking other values."""
        if self.gen.entry(key) is None:
            return None
        self.ns[f"S{self.gen.name_of(key)}"] = slow
        return self.function(key)

    def _define(self, key: Key) -> None:
        stack = [key]
        while stack:
            k = stack.pop()
            if k in self.defined:
                continue
            entry = self.gen.entries[k]
            assert entry is not None  # noqa: S101 - entry() checked every dependency
            self._resolve()
            exec(entry.code, self.ns)  # noqa: S102 - code compiled from a tree built above, no text
            self.defined.add(k)
            stack.extend(entry.deps)

    def _resolve(self) -> None:
        ns, gen = self.ns, self.gen
        if self._specs_done < len(gen.values) + len(gen.specs):
            for name, value in gen.values.items():
                ns.setdefault(name, value)
            for name, spec in gen.specs.items():
                if name not in ns:
                    ns[name] = self._object(spec)
            self._specs_done = len(gen.values) + len(gen.specs)

    def _object(self, spec: tuple[Any, ...]) -> Any:  # noqa: PLR0911 - one return per kind of name
        kind = spec[0]
        if kind == "machine":
            return self.m
        if kind == "max_depth":
            return self.m.max_depth
        if kind == "store":
            return self.store
        if kind == "table":
            return self.tables.setdefault(spec[1:], _Table())
        p = self.preds[spec[1]]
        if kind == "pred":
            return p
        if kind == "facts":
            return p.facts
        return p.fact_index
