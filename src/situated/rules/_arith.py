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
- ``^`` and ``**`` of an integer and a negative integer are floats
  (``2 ^ -1 =:= 0.5``), except for the bases 1 and -1, as in SWI-Prolog;
  ``X ^ 0`` is the integer 1 even when ``X`` is a float (``0.0 ** 0 == 1``),
  and so are ``1 ^ Y`` and ``0 ^ Y`` (0, for a positive ``Y``) for a float ``Y``.
- ``min`` and ``max`` of an integer and a float that are equal give the float.
- A one-element list evaluates as its element, a character code (an
  integer up to ``0x10FFFF``) or a one-character atom's code, as in
  SWI-Prolog: ``X is [5]`` gives 5, ``X is [c]`` gives 99; any other list
  is an error.
- A float that overflows (or is not a number) is an error, where Python
  would give ``inf`` or ``nan``; so is an integer product or power of more
  than :data:`MAX_INT_BITS` bits (sums grow a bit a step, and integer
  literals are bounded too). Each result of ``is`` and each computed side
  of a comparison is checked; expressions too large to be written out as
  Python run on :func:`evaluate`, which checks every step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from situated.rules._runtime import Ref, deref
from situated.rules.terms import Atom, Compound, Term

__all__ = [
    "MAX_INT_BITS",
    "ArithError",
    "bad_result",
    "checked",
    "error_message",
    "evaluate",
    "function_names",
    "is_expression_functor",
]


class ArithError(Exception):
    """An expression cannot be evaluated; the caller adds where it was."""


def error_message(e: Exception) -> str:
    """What went wrong, for an :class:`ArithError` or an error Python's arithmetic raised."""
    if isinstance(e, ZeroDivisionError):
        return "division by zero"
    if isinstance(e, OverflowError) and "range" in str(e):
        return "float overflow"
    if isinstance(e, ValueError) and "domain" in str(e):
        return "undefined: an argument outside the function's domain"
    return str(e)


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


MAX_INT_BITS = 8192
"""The largest integer is below ``2 ** MAX_INT_BITS`` in size (2,467 digits).

Bigger ones are an evaluation error (SWI-Prolog raises a resource error only
when memory runs out): ``X is 2 ^ 1000000`` would take seconds and megabytes.
"""


def _too_big(n: int) -> ArithError:
    return ArithError(f"integer overflow: the result has {n.bit_length()} bits (at most {MAX_INT_BITS})")


def _int_power(a: int, b: int) -> int:
    if b == 0:
        return 1  # 0 ^ 0 too, as in SWI-Prolog
    if a in {0, 1}:
        return a
    if a == -1:
        return 1 if b % 2 == 0 else -1
    if (a.bit_length() - 1) * b > MAX_INT_BITS:
        raise ArithError(f"integer overflow: {a} ^ {b} has more than {MAX_INT_BITS} bits")
    r: int = a**b
    if r.bit_length() > MAX_INT_BITS:
        raise _too_big(r)
    return r


def _negative_power(a: int, b: int) -> Any:
    if a in {1, -1}:
        return 1 if a == 1 or b % 2 == 0 else -1  # stays an integer, as in SWI-Prolog
    if a == 0:
        raise ArithError("division by zero in ^")
    return _float_power(float(a), b)


def _float_power(a: Any, b: Any) -> float:
    if b == 2:
        return float(a * a)
    return math.pow(a, b)


def _caret(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        return _int_power(a, b) if b >= 0 else _negative_power(a, b)
    # With a float, SWI-Prolog still gives the integers 1 for x ^ 0 and 1 ^ y, and 0 for 0 ^ y, y > 0.
    if b == 0 or (type(a) is int and a == 1):
        return 1
    if type(a) is int and a == 0 and b > 0:
        return 0
    return _float_power(a, b)


_star_star = _caret  # the same in SWI-Prolog without rationals


def _min(a: Any, b: Any) -> Any:
    if a < b:
        return a
    if b < a:
        return b
    return b if type(b) is float else a  # equal: the float, as in SWI-Prolog


def _max(a: Any, b: Any) -> Any:
    if a > b:
        return a
    if b > a:
        return b
    return b if type(b) is float else a


def _bad_float(x: float) -> ArithError:
    return ArithError("float overflow" if x == x else "undefined: not a number")  # noqa: PLR0124 - nan is not equal to itself


def checked(x: Any) -> Any:
    """``x``, an arithmetic result, if it is a finite float or an integer within :data:`MAX_INT_BITS`."""
    if type(x) is float:
        if x - x != 0.0:
            raise _bad_float(x)
    elif type(x) is int and x.bit_length() > MAX_INT_BITS:
        raise _too_big(x)
    return x


def _round_half_away(x: Any) -> int:
    if type(x) is int:
        return x
    f = math.floor(abs(x))
    r = f + 1 if abs(x) - f >= 0.5 else f
    return int(math.copysign(r, x)) if r else 0


def bad_result(x: Any) -> ArithError:
    """The error for a result :func:`checked` refuses."""
    try:
        checked(x)
    except ArithError as e:
        return e
    return ArithError(f"bad result {x!r}")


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
    "min": _min,
    "max": _max,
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
        raise ArithError(f"{name}/{len(args)}: {error_message(e)}") from None


def evaluate(t: Any) -> Any:  # noqa: C901, PLR0912 - one branch per kind of term
    """The value of a runtime term read as an expression (a variable bound to ``X + 1``, say).

    Post-order with an explicit stack, so expressions of any depth evaluate;
    a variable bound to a term containing itself (``X = X + 1``) is an error.
    """
    values: list[Any] = []
    inside: set[int] = set()  # the variables whose values are being evaluated
    stack: list[Any] = [t]
    while stack:
        t = stack.pop()
        tt = type(t)
        if tt is _Apply:
            args = values[-t.arity :]
            del values[-t.arity :]
            values.append(checked(_apply(t.name, t.fn, args)))
            continue
        if tt is _Leave:
            inside.discard(t.ref)
            continue
        if tt is Ref:
            r = t.ref
            if r is None:
                raise ArithError("a variable is unbound")
            if type(r) is tuple or type(r) is Ref:
                if id(t) in inside:
                    raise ArithError("a cyclic term is not an expression")
                inside.add(id(t))
                stack.append(_Leave(id(t)))
            stack.append(r)
        elif tt is int or tt is float:
            values.append(t)
        elif tt is str:
            if t not in _CONSTANTS:
                raise ArithError(f"expected a number, got {t}")
            values.append(_CONSTANTS[t])
        elif tt is tuple and t[0] == "." and len(t) == 3:
            values.append(_code(deref(t[1]), deref(t[2])))
        elif tt is tuple:
            name, n = t[0], len(t) - 1
            table: dict[str, Callable[..., Any]] = _UNARY if n == 1 else _BINARY
            if n > 2 or name not in table:
                raise ArithError(f"unknown arithmetic function {name}/{n}")
            stack.append(_Apply(name, table[name], n))
            stack.extend(reversed(t[1:]))
        else:
            raise ArithError(f"expected a number, got {t!r}")
    return values[0]


_MAX_CODE = 0x10FFFF


def _code(item: Any, tail: Any) -> int:
    """The value of the list ``[item | tail]``: the character code ``item`` is, if ``tail`` is ``[]``."""
    if tail != "[]":
        raise ArithError("a list in an expression must have one element, a character")
    if type(item) is Ref:
        raise ArithError("a variable is unbound")
    if type(item) is int and 0 <= item <= _MAX_CODE:
        return item
    if type(item) is str and len(item) == 1:
        return ord(item)
    raise ArithError("a list in an expression must hold a character code or a one-character atom")


class _Apply:
    """A step of :func:`evaluate`: apply a function to the last values."""

    __slots__ = ("arity", "fn", "name")

    def __init__(self, name: str, fn: Callable[..., Any], arity: int) -> None:
        self.name = name
        self.fn = fn
        self.arity = arity


class _Leave:
    """A step of :func:`evaluate`: a variable's value is evaluated."""

    __slots__ = ("ref",)

    def __init__(self, ref: int) -> None:
        self.ref = ref


# -- for the compiler (situated.rules._compile), which writes expressions out as Python


def _fold(term: Term) -> Any:  # noqa: PLR0911 - one return per kind of term
    """The value of a constant expression, or ``None`` (also when it raises: left for run time)."""
    if isinstance(term, bool):
        return None
    if isinstance(term, int | float):
        return term
    if isinstance(term, Atom):
        return _CONSTANTS.get(term.name)
    if isinstance(term, Compound) and term.functor == "." and len(term.args) == 2:
        item, tail = term.args
        if tail != Atom("[]") or isinstance(item, bool) or not isinstance(item, int | Atom):
            return None
        try:
            return _code(item if isinstance(item, int) else item.name, "[]")
        except ArithError:
            return None
    if isinstance(term, Compound) and len(term.args) <= 2:
        table: dict[str, Any] = _UNARY if len(term.args) == 1 else _BINARY
        fn = table.get(term.functor)
        values = [_fold(a) for a in term.args]
        if fn is None or any(v is None for v in values):
            return None
        try:
            return checked(_apply(term.functor, fn, values))
        except ArithError:
            return None
    return None


def is_expression_functor(term: Compound) -> bool:
    """Whether ``term`` is an operator or function application that can be evaluated."""
    table: dict[str, Any] = _UNARY if len(term.args) == 1 else _BINARY
    return len(term.args) <= 2 and term.functor in table
