"""Arithmetic, as in Prolog, compiled to closures once when a program loads.

Operators ``+ - * / mod ^ **`` and unary ``-``; functions ``sqrt abs sin cos
tan asin acos atan atan2 min max integer float truncate round floor ceiling``
and the constants ``pi`` and ``e``. Trigonometry is in radians. The
choices where Prologs differ:

- ``A / B`` of two integers is an integer when ``B`` divides ``A`` exactly,
  otherwise a float: ``7 / 2 =:= 3.5``, ``6 / 2 == 3``.
- ``A mod B`` works on integers and floats and takes the sign of the divisor,
  as Prolog's ``mod`` does on integers (and Python's ``%``):
  ``-1 mod 360 =:= 359``, ``370.5 mod 360 =:= 10.5``, ``1 mod -3 =:= -2``.
- ``^`` of two integers is an integer (a negative exponent is an error);
  ``**`` of two integers is an integer for a non-negative exponent, else a
  float. With a float, both are floating-point powers.
- ``integer`` and ``round`` round half away from zero; ``truncate`` rounds
  toward zero.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from typing import Any

from situated.rules._runtime import Ref
from situated.rules.terms import Atom, Compound, Term, Var, variables

__all__ = ["ArithError", "compile_comparison", "compile_expr", "evaluate", "function_names"]

Env = list[Any]
Expr = Callable[[Env], Any]


class ArithError(Exception):
    """An expression cannot be evaluated; the caller adds where it was."""


def _divide(a: Any, b: Any) -> Any:
    if b == 0:
        raise ArithError("division by zero")
    if type(a) is int and type(b) is int and a % b == 0:
        return a // b
    return a / b


def _mod(a: Any, b: Any) -> Any:
    if b == 0:
        raise ArithError("division by zero in mod")
    return a % b


_MAX_BITS = 1 << 20  # an integer power bigger than this would take seconds to compute


def _int_power(a: int, b: int) -> int:
    if a.bit_length() * b > _MAX_BITS:
        raise ArithError(f"{a} ^ {b} is too large")
    return int(a**b)


def _float_power(a: Any, b: Any) -> float:
    if b == 2:
        return float(a * a)
    return math.pow(a, b)


def _caret(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        if b < 0:
            if a in {1, -1}:
                return a**b
            raise ArithError(f"{a} ^ {b}: a negative exponent needs a float (use **)")
        return _int_power(a, b)
    return _float_power(a, b)


def _star_star(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int and b >= 0:
        return _int_power(a, b)
    return _float_power(a, b)


def _round_half_away(x: Any) -> int:
    if type(x) is int:
        return x
    f = math.floor(abs(x))
    r = f + 1 if abs(x) - f >= 0.5 else f
    return int(math.copysign(r, x)) if r else 0


def _check_float(x: Any) -> float:
    return float(x)


_BINARY: dict[str, Callable[[Any, Any], Any]] = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "/": _divide,
    "mod": _mod,
    "^": _caret,
    "**": _star_star,
    "atan2": math.atan2,
    "atan": math.atan2,
    "min": min,
    "max": max,
}
_UNARY: dict[str, Callable[[Any], Any]] = {
    "-": lambda a: -a,
    "+": lambda a: a,
    "sqrt": math.sqrt,
    "abs": abs,
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "asin": math.asin,
    "acos": math.acos,
    "atan": math.atan,
    "integer": _round_half_away,
    "round": _round_half_away,
    "float": _check_float,
    "truncate": lambda a: int(a) if type(a) is float else a,
    "floor": math.floor,
    "ceiling": math.ceil,
}
_CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}


def function_names() -> frozenset[str]:
    """``name/arity`` of every evaluable function, operator and constant."""
    return frozenset(
        [f"{n}/2" for n in _BINARY] + [f"{n}/1" for n in _UNARY] + [f"{n}/0" for n in _CONSTANTS]
    )


def _apply(name: str, fn: Callable[..., Any], args: list[Any]) -> Any:
    try:
        return fn(*args)
    except ArithError:
        raise
    except ZeroDivisionError:
        raise ArithError(f"division by zero in {name}") from None
    except (ArithmeticError, ValueError) as e:
        raise ArithError(f"{name}/{len(args)}: {e}") from None


def evaluate(t: Any) -> Any:
    """The value of a runtime term read as an expression (a variable bound to ``X + 1``, say)."""
    while type(t) is Ref:
        if t.ref is None:
            raise ArithError("a variable is unbound")
        t = t.ref
    tt = type(t)
    if tt is int or tt is float:
        return t
    if tt is str:
        if t in _CONSTANTS:
            return _CONSTANTS[t]
        raise ArithError(f"expected a number, got {t}")
    if tt is tuple:
        name, args = t[0], [evaluate(a) for a in t[1:]]
        table: dict[str, Callable[..., Any]] = _UNARY if len(args) == 1 else _BINARY
        if len(args) <= 2 and name in table:
            return _apply(name, table[name], args)
        raise ArithError(f"unknown arithmetic function {name}/{len(args)}")
    raise ArithError(f"expected a number, got {t!r}")


# -- compiling expressions ---------------------------------------------------
#
# An expression, or a comparison of two, becomes one Python function built
# with the ast module: ``(G - C + 540) mod 360 - 180 > 11`` runs as
# ``(g - c + 540) % 360 - 180 > 11`` after reading G and C from their slots,
# instead of a call per operator. No program text becomes code: variable
# names and numbers enter the tree as constants only.


def _read(v: Any, name: str) -> Any:
    """A variable's value as a number: follows bindings, evaluates bound expressions."""
    if type(v) is int:
        return v
    while type(v) is Ref:
        v = v.ref
        if v is None:
            raise ArithError(f"{name} is unbound")
    if type(v) is float or type(v) is int:
        return v
    if v is None:
        raise ArithError(f"{name} is unbound")
    return evaluate(v)


def _unbound(name: str) -> Any:
    raise ArithError(f"{name} is unbound")


_BIN_OPS: dict[str, ast.operator] = {"+": ast.Add(), "-": ast.Sub(), "*": ast.Mult()}
_CMP_OPS: dict[str, ast.cmpop] = {
    "<": ast.Lt(),
    ">": ast.Gt(),
    "=<": ast.LtE(),
    ">=": ast.GtE(),
    "=:=": ast.Eq(),
    "=\\=": ast.NotEq(),
}


def _fold(term: Term) -> Any:  # noqa: PLR0911 - one return per kind of term
    """The value of a constant expression, or ``None`` (also when it raises: left for run time)."""
    if isinstance(term, bool):
        return None
    if isinstance(term, int | float):
        return term
    if isinstance(term, Atom):
        return _CONSTANTS.get(term.name)
    if isinstance(term, Compound) and len(term.args) <= 2:
        table: dict[str, Any] = _UNARY if len(term.args) == 1 else _BINARY
        fn = table.get(term.functor)
        values = [_fold(a) for a in term.args]
        if fn is None or any(v is None for v in values):
            return None
        try:
            return _apply(term.functor, fn, values)
        except ArithError:
            return None
    return None


class _Builder:
    """Builds the statements and the result expression of one arithmetic function."""

    def __init__(self, slot_of: Callable[[Var], int | None]) -> None:
        self.slot_of = slot_of
        self.stmts: list[ast.stmt] = []
        self.names: dict[str, Any] = {"_read": _read, "_unbound": _unbound}
        self.locals: dict[int, str] = {}
        self.temps = 0

    def global_name(self, value: Any) -> ast.Name:
        name = f"_g{len(self.names)}"
        self.names[name] = value
        return ast.Name(name, ast.Load())

    def temp(self, value: ast.expr) -> ast.Name:
        self.temps += 1
        name = f"_t{self.temps}"
        self.stmts.append(ast.Assign([ast.Name(name, ast.Store())], value))
        return ast.Name(name, ast.Load())

    def var(self, v: Var) -> ast.expr:
        slot = self.slot_of(v)
        if slot is None:
            return ast.Call(ast.Name("_unbound", ast.Load()), [ast.Constant(v.name)], [])
        local = self.locals.get(slot)
        if local is None:
            local = self.locals[slot] = f"_v{slot}"
            read = ast.Subscript(ast.Name("env", ast.Load()), ast.Constant(slot), ast.Load())
            self.stmts.append(ast.Assign([ast.Name(local, ast.Store())], read))
            # Floats skip the call: they are what the seed's rules compute with.
            is_float = ast.Compare(
                ast.Call(ast.Name("type", ast.Load()), [ast.Name(local, ast.Load())], []),
                [ast.Is()],
                [ast.Name("float", ast.Load())],
            )
            convert = ast.Assign(
                [ast.Name(local, ast.Store())],
                ast.Call(
                    ast.Name("_read", ast.Load()), [ast.Name(local, ast.Load()), ast.Constant(v.name)], []
                ),
            )
            self.stmts.append(ast.If(ast.UnaryOp(ast.Not(), is_float), [convert], []))
        return ast.Name(local, ast.Load())

    def expr(self, term: Term) -> ast.expr:  # noqa: C901, PLR0911 - one return per kind of node
        value = _fold(term)
        if value is not None:
            return ast.Constant(value) if value >= 0 else ast.UnaryOp(ast.USub(), ast.Constant(-value))
        if isinstance(term, Var):
            return self.var(term)
        if isinstance(term, bool) or not isinstance(term, Compound):
            raise ArithError(f"{term} is not a number or an arithmetic constant")
        name, args = term.functor, term.args
        table: dict[str, Any] = _UNARY if len(args) == 1 else _BINARY
        if len(args) > 2 or name not in table:
            raise ArithError(f"unknown arithmetic function {name}/{len(args)}")
        if len(args) == 1:
            operand = self.expr(args[0])
            if name == "-":
                return ast.UnaryOp(ast.USub(), operand)
            if name == "+":
                return operand
            return ast.Call(self.global_name(table[name]), [operand], [])
        left, right = self.expr(args[0]), self.expr(args[1])
        divisor = _fold(args[1])
        if name in _BIN_OPS:
            return ast.BinOp(left, _BIN_OPS[name], right)
        if name in {"^", "**"} and type(divisor) is int and divisor == 2:
            # The seed squares differences: x * x is exactly rounded, as Python's own code.
            t = self.temp(left)
            return ast.BinOp(t, ast.Mult(), ast.Name(t.id, ast.Load()))
        if name == "mod" and divisor is not None and divisor != 0:
            return ast.BinOp(left, ast.Mod(), right)
        return ast.Call(self.global_name(table[name]), [left, right], [])

    def function(self, result: ast.expr) -> Callable[[Env], Any]:
        body = [*self.stmts, ast.Return(result)]
        args = ast.arguments([], [ast.arg("env")], None, [], [], None, [])
        fn = ast.FunctionDef("arithmetic", args, body, [], None, None)
        module = ast.fix_missing_locations(ast.Module([fn], []))
        namespace: dict[str, Any] = dict(self.names)
        exec(compile(module, "<arithmetic>", "exec"), namespace)  # noqa: S102 - a tree built above, no text
        return namespace["arithmetic"]  # type: ignore[no-any-return]


# The functions are pure (they read only the environment they are given), so
# one is shared by every engine compiling the same expression with the same
# slots: a rule layer builds a fresh engine on every reset.
_CACHE_SIZE = 1024
_FUNCTIONS: dict[tuple[Any, ...], Callable[[Env], Any]] = {}


def _cached(key: tuple[Any, ...], make: Callable[[], Callable[[Env], Any]]) -> Callable[[Env], Any]:
    fn = _FUNCTIONS.get(key)
    if fn is None:
        fn = make()
        if len(_FUNCTIONS) >= _CACHE_SIZE:
            _FUNCTIONS.clear()
        _FUNCTIONS[key] = fn
    return fn


def _typed(term: Term) -> Any:
    """A key for ``term`` that tells ``1`` from ``1.0`` (they are equal, and hash alike)."""
    if isinstance(term, Compound):
        return (term.functor, *(_typed(a) for a in term.args))
    if isinstance(term, Atom | Var):
        return (type(term), term.name)
    return (type(term), term)


def _slots(
    terms: tuple[Term, ...], slot_of: Callable[[Var], int | None]
) -> tuple[tuple[str, int | None], ...]:
    seen: dict[str, int | None] = {}
    for t in terms:
        for v in variables(t):
            if v.name not in seen:
                seen[v.name] = slot_of(v)
    return tuple(seen.items())


def compile_expr(term: Term, slot_of: Callable[[Var], int | None]) -> Expr:
    """A function evaluating ``term`` in a clause's environment.

    ``slot_of`` gives a variable's slot, or ``None`` if it can only be unbound.
    Unknown functions raise :class:`ArithError` here, at load time; at run
    time the function raises ArithError, ArithmeticError or ValueError.
    """

    def make() -> Expr:
        b = _Builder(slot_of)
        return b.function(b.expr(term))

    return _cached(("is", _typed(term), _slots((term,), slot_of)), make)


def compile_comparison(
    op: str, left: Term, right: Term, slot_of: Callable[[Var], int | None]
) -> Callable[[Env], bool]:
    """A function comparing the values of ``left`` and ``right`` with ``op`` (``<``, ``=:=``, ...)."""

    def make() -> Callable[[Env], bool]:
        b = _Builder(slot_of)
        a = b.expr(left)
        c = b.expr(right)
        return b.function(ast.Compare(a, [_CMP_OPS[op]], [c]))

    return _cached((op, _typed(left), _typed(right), _slots((left, right), slot_of)), make)


def is_expression_functor(term: Compound) -> bool:
    """Whether ``term`` is an operator or function application that can be evaluated."""
    table: dict[str, Any] = _UNARY if len(term.args) == 1 else _BINARY
    return len(term.args) <= 2 and term.functor in table
