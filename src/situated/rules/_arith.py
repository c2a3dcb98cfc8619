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
- ``^`` and ``**`` of an integer and a negative integer are floats
  (``2 ^ -1 =:= 0.5``), except for the bases 1 and -1, as in SWI-Prolog.
- ``min`` and ``max`` of an integer and a float that are equal give the float.
- A float that overflows (or is not a number) is an error, where Python
  would give ``inf`` or ``nan``; so is an integer product or power of more
  than :data:`MAX_INT_BITS` bits (sums grow a bit a step, and integer
  literals are bounded too). Each result of ``is`` and each side of a
  comparison is checked; the large expressions that run on
  :class:`_Program` check every step.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from typing import Any

from situated.rules._runtime import Ref
from situated.rules.terms import Atom, Compound, Term, Var, variables

__all__ = [
    "MAX_INT_BITS",
    "ArithError",
    "checked",
    "compile_comparison",
    "compile_expr",
    "error_message",
    "evaluate",
    "function_names",
]

Env = list[Any]
Expr = Callable[[Env], Any]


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


def _bad_result(x: Any) -> ArithError:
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


class _Apply:
    """A step of :func:`evaluate` and :class:`_Program`: apply a function to the last values."""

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
            return checked(_apply(term.functor, fn, values))
        except ArithError:
            return None
    return None


# Expressions past these sizes are not written out as Python code: Python's
# compiler recurses on nested expressions, and a chain of inline
# multiplications could build huge integers before the result is checked.
# They run on a _Program instead, checking every step.
_INLINE_DEPTH = 24
_INLINE_NODES = 200
_INLINE_PRODUCTS = 6


def _inline(term: Term) -> bool:
    """Whether ``term`` is small enough to be written out as Python code."""
    nodes = products = 0
    stack: list[tuple[Term, int]] = [(term, 0)]
    while stack:
        t, depth = stack.pop()
        nodes += 1
        if type(t) is Compound:
            if t.functor in {"*", "^", "**"}:
                products += 1
            if depth >= _INLINE_DEPTH or nodes > _INLINE_NODES or products > _INLINE_PRODUCTS:
                return False
            stack.extend((a, depth + 1) for a in t.args)
    return True


def _has_products(term: Term) -> bool:
    """Whether ``term`` multiplies inline (``*``, or ``^ 2`` written as a product)."""
    stack = [term]
    while stack:
        t = stack.pop()
        if type(t) is Compound:
            if t.functor in {"*", "^", "**"}:
                return True
            stack.extend(t.args)
    return False


class _Program:
    """A large expression as a list of steps run on a stack of values, every result checked.

    Steps are a number, a variable's index in the values passed, or an
    :class:`_Apply`.
    """

    def __init__(self, term: Term, index: dict[str, int]) -> None:
        steps: list[Any] = []
        stack: list[Any] = [term]
        while stack:
            t = stack.pop()
            if type(t) is _Apply:
                steps.append(t)
            elif type(t) is Var:
                steps.append(_VarStep(index[t.name]))
            elif type(t) is Compound:
                n = len(t.args)
                table: dict[str, Callable[..., Any]] = _UNARY if n == 1 else _BINARY
                if n > 2 or t.functor not in table:
                    raise ArithError(f"unknown arithmetic function {t.functor}/{n}")
                stack.append(_Apply(t.functor, table[t.functor], n))
                stack.extend(reversed(t.args))
            elif type(t) is Atom:
                if t.name not in _CONSTANTS:
                    raise ArithError(f"{t} is not a number or an arithmetic constant")
                steps.append(_CONSTANTS[t.name])
            elif type(t) is int or type(t) is float:
                steps.append(t)
            else:
                raise ArithError(f"{t} is not a number or an arithmetic constant")
        self.steps = steps

    def __call__(self, values: tuple[Any, ...]) -> Any:
        """The expression's value, given its variables' values."""
        stack: list[Any] = []
        for step in self.steps:
            ts = type(step)
            if ts is _Apply:
                args = stack[-step.arity :]
                del stack[-step.arity :]
                stack.append(checked(_apply(step.name, step.fn, args)))
            elif ts is _VarStep:
                stack.append(values[step.index])
            else:
                stack.append(step)
        return stack[0]


class _VarStep:
    __slots__ = ("index",)

    def __init__(self, index: int) -> None:
        self.index = index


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

    def expr(self, term: Term) -> ast.expr:
        """The value of ``term``, checked: a float overflow or an integer too large raises."""
        if not _inline(term):
            names = list(dict.fromkeys(v.name for v in variables(term)))
            program = _Program(term, {n: i for i, n in enumerate(names)})
            values = ast.Tuple([self.var(Var(n)) for n in names], ast.Load())
            return ast.Call(self.global_name(program), [values], [])
        value = self.node(term)
        if (
            isinstance(term, Var)
            or isinstance(value, ast.Constant)
            or (isinstance(value, ast.UnaryOp) and isinstance(value.operand, ast.Constant))
        ):
            return value  # a value computed before (and checked then), or folded (and checked then)
        t = self.temp(value)
        v = ast.Name(t.id, ast.Load())
        bad: list[ast.stmt] = [ast.Raise(ast.Call(self.global_name(_bad_result), [v], []), None)]
        # v - v is 0 for an int and a finite float, nan for inf and nan: one test for both.
        not_finite = ast.Compare(ast.BinOp(v, ast.Sub(), v), [ast.NotEq()], [ast.Constant(0.0)])
        if not _has_products(term):
            # Sums of checked values grow a bit a step: only products are checked for size.
            self.stmts.append(ast.If(not_finite, bad, []))
            return v
        too_big = ast.BoolOp(
            ast.And(),
            [
                ast.Compare(
                    ast.Call(ast.Name("type", ast.Load()), [v], []), [ast.Is()], [ast.Name("int", ast.Load())]
                ),
                ast.Compare(
                    ast.Call(ast.Attribute(v, "bit_length", ast.Load()), [], []),
                    [ast.Gt()],
                    [ast.Constant(MAX_INT_BITS)],
                ),
            ],
        )
        self.stmts.append(ast.If(ast.BoolOp(ast.Or(), [not_finite, too_big]), bad, []))
        return v

    def node(self, term: Term) -> ast.expr:  # noqa: C901, PLR0911 - one return per kind of node
        """The Python expression computing ``term`` (a small term: it recurses)."""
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
            operand = self.node(args[0])
            if name == "-":
                return ast.UnaryOp(ast.USub(), operand)
            if name == "+":
                return operand
            return ast.Call(self.global_name(table[name]), [operand], [])
        left, right = self.node(args[0]), self.node(args[1])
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
    """A key for ``term`` that tells ``1`` from ``1.0`` (they are equal, and hash alike).

    The term's nodes in prefix order, each with its type, and a compound's arity.
    """
    key: list[Any] = []
    stack = [term]
    while stack:
        t = stack.pop()
        if isinstance(t, Compound):
            key += [Compound, t.functor, len(t.args)]
            stack.extend(reversed(t.args))
        elif isinstance(t, Atom | Var):
            key += [type(t), t.name]
        else:
            key += [type(t), t]
    return tuple(key)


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
