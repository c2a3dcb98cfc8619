"""Arithmetic, as in Prolog: the operators and functions, and their values.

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

import math
from collections.abc import Callable
from typing import Any

from situated.rules._runtime import Ref
from situated.rules.terms import Atom, Compound, Term

__all__ = ["ArithError", "evaluate", "function_names", "is_expression_functor"]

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


# -- for the compiler (situated.rules._compile), which writes expressions out as Python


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


def is_expression_functor(term: Compound) -> bool:
    """Whether ``term`` is an operator or function application that can be evaluated."""
    table: dict[str, Any] = _UNARY if len(term.args) == 1 else _BINARY
    return len(term.args) <= 2 and term.functor in table
