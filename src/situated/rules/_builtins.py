r"""The built-in predicates, compiled inline into the clauses that call them.

``true``, ``fail``, ``false``, ``=``, ``\=``, ``is``, the arithmetic
comparisons, and the fluent predicates ``assign/3``, ``was/4`` and ``val/3``
(read from the :class:`~situated.rules.fluents.FluentStore`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from situated.rules import _arith
from situated.rules._compile import (
    Builtin,
    ClauseCompiler,
    Compiled,
    Det,
    Env,
    Matcher,
    Status,
    _false,
    _true,
    each,
)
from situated.rules._runtime import Ref, deref, is_ground, resolve, undo, unify
from situated.rules.fluents import FluentStore, _History
from situated.rules.terms import Atom, Call, Compound, Term, Var, variables

__all__ = ["BUILTINS", "builtin_indicators"]


def _args(goal: Call) -> tuple[Term, ...]:
    return goal.term.args if isinstance(goal.term, Compound) else ()


def _constant(*, value: bool) -> Builtin:
    def compile_constant(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:
        del cc, goal, st
        return "det", _true if value else _false

    return compile_constant


def _names(term: Term) -> set[str]:
    return {v.name for v in variables(term)}


def _fresh_var(term: Term, st: Status) -> str | None:
    """The name of ``term`` if it is a variable not yet seen, outside any branch."""
    if (
        st.top
        and isinstance(term, Var)
        and term.name != "_"
        and term.name not in st.known
        and term.name not in st.maybe
    ):
        return term.name
    return None


def _store(prep: Callable[[Env], None] | None, s: int, build: Callable[[Env], Any]) -> Det:
    def store(env: Env) -> bool:
        if prep is not None:
            prep(env)
        env[s] = build(env)
        return True

    return store


def _unify_goal(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:
    a, b = _args(goal)
    trail = cc.trail
    for target, source in ((a, b), (b, a)):
        name = _fresh_var(target, st)
        if name is not None and name not in _names(source):
            # X = Term with X new: store Term in X's slot, nothing to unify.
            prep = cc.prepare([source], st)
            store = _store(prep, cc.slot(name), cc.builder(source))
            st.known.add(name)
            return "det", store
    prep = cc.prepare([a, b], st)
    ba, bb = cc.builder(a), cc.builder(b)

    def unify_det(env: Env) -> bool:
        if prep is not None:
            prep(env)
        return unify(ba(env), bb(env), trail)

    return "det", unify_det


def _not_unify_goal(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:
    a, b = _args(goal)
    trail = cc.trail
    inner = st.branch()
    prep = cc.prepare([a, b], inner)
    st.maybe |= inner.known - st.known
    ba, bb = cc.builder(a), cc.builder(b)

    def differ(env: Env) -> bool:
        if prep is not None:
            prep(env)
        mark = len(trail)
        same = unify(ba(env), bb(env), trail)
        undo(trail, mark)
        return not same

    return "det", differ


def _slot_reader(cc: ClauseCompiler, st: Status) -> Callable[[Var], int | None]:
    def slot_of(v: Var) -> int | None:
        if v.name in st.known or v.name in st.maybe:
            return cc.slot(v.name)
        return None

    return slot_of


def _expression(cc: ClauseCompiler, goal: Call, term: Term, st: Status) -> _arith.Expr:
    try:
        return _arith.compile_expr(term, _slot_reader(cc, st))
    except _arith.ArithError as e:
        raise cc.error(goal, str(e)) from None


_ARITH_ERRORS = (_arith.ArithError, ArithmeticError, ValueError)


def _arith_message(e: Exception) -> str:
    return _arith.error_message(e)


def _guard(cc: ClauseCompiler, goal: Call, fn: Det) -> Det:
    ind = goal.indicator

    def guarded(env: Env) -> bool:
        try:
            return fn(env)
        except _ARITH_ERRORS as e:
            raise cc.error(goal, f"arithmetic error: {_arith_message(e)} in {ind}") from None

    return guarded


def _is_goal(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:
    lhs, rhs = _args(goal)
    expr = _expression(cc, goal, rhs, st)
    trail = cc.trail
    name = _fresh_var(lhs, st)
    if name is not None:
        s = cc.slot(name)
        st.known.add(name)
        ind = goal.indicator

        def store(env: Env) -> bool:
            try:
                env[s] = expr(env)
            except _ARITH_ERRORS as e:
                raise cc.error(goal, f"arithmetic error: {_arith_message(e)} in {ind}") from None
            return True

        return "det", store
    if isinstance(lhs, Var) and lhs.name not in st.known and lhs.name not in st.maybe:
        s = cc.slot(lhs.name) if lhs.name != "_" else cc.new_slot()
        st.known.add(lhs.name)

        def bind_new(env: Env) -> bool:
            r = env[s] = Ref()
            r.ref = expr(env)
            trail.append(r)
            return True

        return "det", _guard(cc, goal, bind_new)
    prep = cc.prepare([lhs], st)
    build = cc.builder(lhs)

    def unify_value(env: Env) -> bool:
        if prep is not None:
            prep(env)
        value = expr(env)
        return unify(build(env), value, trail)

    return "det", _guard(cc, goal, unify_value)


def _comparison(op: str) -> Builtin:
    def compile_comparison(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:
        a, b = _args(goal)
        try:
            test = _arith.compile_comparison(op, a, b, _slot_reader(cc, st))
        except _arith.ArithError as e:
            raise cc.error(goal, str(e)) from None
        ind = goal.indicator

        def compare(env: Env) -> bool:
            try:
                return test(env)
            except _ARITH_ERRORS as e:
                raise cc.error(goal, f"arithmetic error: {_arith_message(e)} in {ind}") from None

        return "det", compare

    return compile_comparison


# -- fluents -----------------------------------------------------------------


def _always(v: Any, env: Env) -> bool:
    del v, env
    return True


class _FluentGoal:
    """What the three fluent predicates share: the fluent, the time, the value."""

    def __init__(self, cc: ClauseCompiler, goal: Call, st: Status, time_arg: Term) -> None:
        args = _args(goal)
        self.cc = cc
        self.goal = goal
        self.trail = cc.trail
        self.table = cc.m.store.table()
        # The common shape, val(compass, C, T) with T bound, gets a faster path.
        self.const_key: Any = args[0].name if isinstance(args[0], Atom) else None
        self.time_slot: int | None = None
        if isinstance(time_arg, Var) and time_arg.name in st.known:
            self.time_slot = cc.slot(time_arg.name)
        self.prep = cc.prepare([args[0], time_arg], st)
        self.fluent = cc.builder(args[0])
        self.time = cc.builder(time_arg)
        self.value: Matcher = cc.value_matcher(args[1], st) or _always

    def time_of(self, env: Env) -> Any:
        t = self.time(env)
        if type(t) is Ref:
            t = deref(t)
        if type(t) is not int:
            what = "unbound" if type(t) is Ref else f"{t!r}"
            raise self.cc.error(self.goal, f"{self.goal.indicator}: the time must be an integer, not {what}")
        return t

    def each(self, values: list[Any], start: int, end: int, env: Env) -> Iterator[None]:
        trail, match = self.trail, self.value
        mark = len(trail)
        for k in range(start, end):
            if match(values[k], env):
                yield
            undo(trail, mark)

    def group(self, h: _History, start: int, end: int, env: Env) -> Any:
        if end - start == 1:
            return self.value(h.values[start], env)
        return self.each(h.values, start, end, env)

    def key(self, env: Env) -> tuple[Any, bool]:
        """(key, ground): the fluent's store key, or its term when not ground."""
        f = self.fluent(env)
        if type(f) is str:
            return f, True
        f = deref(f)
        if type(f) is str:
            return f, True
        if is_ground(f):
            return resolve(f), True
        return f, False

    def every_fluent(self, f: Any, env: Env, solve: Callable[[_History, Env], Any]) -> Iterator[None]:
        trail = self.trail
        mark = len(trail)
        for key in list(self.table):
            if unify(f, key, trail):
                yield from each(solve(self.table[key], env))
            undo(trail, mark)


def _val_goal(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:  # noqa: C901 - a compiler of specialised closures branches on every case
    fg = _FluentGoal(cc, goal, st, _args(goal)[2])
    table, prep, match, at_or_before = fg.table, fg.prep, fg.value, FluentStore.at_or_before

    def solve(h: _History, env: Env, t: int) -> Any:
        group = at_or_before(h, t)
        return False if group is None else fg.group(h, group[1], group[2], env)

    fast_key, ts = fg.const_key, fg.time_slot
    if fast_key is not None and ts is not None and prep is None:

        def val_fast(env: Env, depth: int) -> Any:
            del depth
            t = env[ts]
            if type(t) is not int:
                t = fg.time_of(env)
            h = table.get(fast_key)
            if h is None:
                return False
            times = h.times
            last = times[-1]
            if last <= t and (len(times) == 1 or times[-2] != last):
                return match(h.values[-1], env)
            return solve(h, env, t)

        return "gen", val_fast

    def val(env: Env, depth: int) -> Any:
        del depth
        if prep is not None:
            prep(env)
        t = fg.time_of(env)
        f, ground = fg.key(env)
        if not ground:
            return fg.every_fluent(f, env, lambda h, e: solve(h, e, t))
        h = table.get(f)
        if h is None:
            return False
        times = h.times
        last = times[-1]
        if last <= t and (len(times) == 1 or times[-2] != last):
            # The common case: one value, assigned at or before t.
            return match(h.values[-1], env)
        return solve(h, env, t)

    return "gen", val


def _was_goal(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:  # noqa: C901 - a compiler of specialised closures branches on every case
    args = _args(goal)
    fg = _FluentGoal(cc, goal, st, args[3])
    when: Matcher = cc.value_matcher(args[2], st) or _always
    table, prep, match, before = fg.table, fg.prep, fg.value, FluentStore.before

    def solve(h: _History, env: Env, t: int) -> Any:
        group = before(h, t)
        if group is None or not when(group[0], env):
            return False
        return fg.group(h, group[1], group[2], env)

    fast_key, ts = fg.const_key, fg.time_slot
    if fast_key is not None and ts is not None and prep is None:

        def was_fast(env: Env, depth: int) -> Any:
            del depth
            t = env[ts]
            if type(t) is not int:
                t = fg.time_of(env)
            h = table.get(fast_key)
            if h is None:
                return False
            times = h.times
            last = times[-1]
            if last < t and (len(times) == 1 or times[-2] != last):
                return when(last, env) and match(h.values[-1], env)
            return solve(h, env, t)

        return "gen", was_fast

    def was(env: Env, depth: int) -> Any:
        del depth
        if prep is not None:
            prep(env)
        t = fg.time_of(env)
        f, ground = fg.key(env)
        if not ground:
            return fg.every_fluent(f, env, lambda h, e: solve(h, e, t))
        h = table.get(f)
        if h is None:
            return False
        times = h.times
        last = times[-1]
        if last < t and (len(times) == 1 or times[-2] != last):
            return when(last, env) and match(h.values[-1], env)
        return solve(h, env, t)

    return "gen", was


def _assign_goal(cc: ClauseCompiler, goal: Call, st: Status) -> Compiled:
    args = _args(goal)
    fg = _FluentGoal(cc, goal, st, args[2])
    table, prep, trail, exactly = fg.table, fg.prep, fg.trail, FluentStore.exactly

    def at_time(h: _History, env: Env, t: Any) -> Any:
        if type(t) is int:
            group = exactly(h, t)
            return False if group is None else fg.group(h, group[1], group[2], env)
        return every_time(h, env, t)

    def every_time(h: _History, env: Env, t: Any) -> Iterator[None]:
        mark = len(trail)
        for time, value in zip(h.times, h.values, strict=True):
            if unify(t, time, trail) and fg.value(value, env):
                yield
            undo(trail, mark)

    def assign(env: Env, depth: int) -> Any:
        del depth
        if prep is not None:
            prep(env)
        t = deref(fg.time(env))
        if type(t) is not int and type(t) is not Ref:
            return False
        f, ground = fg.key(env)
        if not ground:
            return fg.every_fluent(f, env, lambda h, e: at_time(h, e, t))
        h = table.get(f)
        return False if h is None else at_time(h, env, t)

    return "gen", assign


BUILTINS: dict[str, Builtin] = {
    "true/0": _constant(value=True),
    "fail/0": _constant(value=False),
    "false/0": _constant(value=False),
    "=/2": _unify_goal,
    "\\=/2": _not_unify_goal,
    "is/2": _is_goal,
    **{f"{op}/2": _comparison(op) for op in ("<", ">", "=<", ">=", "=:=", "=\\=")},
    "val/3": _val_goal,
    "was/4": _was_goal,
    "assign/3": _assign_goal,
}


def builtin_indicators() -> frozenset[str]:
    """``name/arity`` of every built-in predicate."""
    return frozenset(BUILTINS)
