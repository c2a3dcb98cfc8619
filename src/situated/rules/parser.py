r"""Reading rule programs: text to clauses, declarations, goals and terms.

The syntax is the seed's notation and Prolog's. Operator priorities are
Prolog's, loosest first::

    ;  1100 (right)      , & ∧  1000 (one flat term)      \+ ~  900 (prefix)
    = \= is < > =< >= =:= =\=  700 (non-associative)
    + -  500 (left)      * / mod  400 (left)
    -  200 (prefix)      ^ **  200 (right; the left operand is a primary)

``<-`` wins over ``<`` followed by ``-``: write ``X < -1`` with a space.
Clauses are ``head.`` or ``head <- body.`` (also ``:-`` and ``←``);
declarations start with ``:-`` and name a kind, then items::

    :- input whisker_sensor/2, robot_pos/2, compass.   % name/arity: facts; name: a fluent
    :- output steer/2, arrived/1, goal_pos.
    :- external at/2.                                   % supplied in Python

Every clause, goal and declaration keeps the line and column where it starts.

Why this is written by hand rather than with a parser generator: Prolog's
syntax *is* an operator table, and every Prolog reads it with an
operator-precedence parser, as this module does, with explicit stacks. The
earlier lark LALR grammar needed a rule per priority level, so every operand
went through seven reductions (a 5 MB file took minutes), and its tree
transformer recursed once per level of nesting (a term nested a few thousand
deep overflowed Python's stack). The lexer is one regular expression. Nothing
here recurses: terms nested a million deep and lists of a million items read
in time linear in the text.
"""

from __future__ import annotations

import bisect
import re
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from situated._files import read_input
from situated.errors import SituatedError
from situated.rules._arith import MAX_INT_BITS
from situated.rules.check import Diagnostic
from situated.rules.errors import RuleLoadError, RuleSyntaxError
from situated.rules.terms import (
    NIL,
    TUPLE,
    Atom,
    Call,
    Clause,
    Compound,
    Conj,
    Declaration,
    DeclKind,
    Disj,
    Goal,
    Not,
    Program,
    Term,
    Var,
    make_list,
)

__all__ = ["MAX_FILE_BYTES", "MAX_GOAL_DEPTH", "load_program", "parse_program", "parse_query", "parse_term"]

MAX_GOAL_DEPTH = 100
#: The largest rule file read, in bytes.
MAX_FILE_BYTES = 64 * 1024 * 1024
"""How deep negations, disjunctions and bracketed conjunctions may nest in one body.

Goals are compiled and run by nested calls, so their nesting is bounded;
the terms they work on are not.
"""

_MAX_DIGITS = int(MAX_INT_BITS * 0.30103) + 1  # decimal digits of the largest integer allowed

_TOKEN = re.compile(
    r"""
     (?P<ws>[ \t\r\n\f\v]+)
    |(?P<comment>%[^\n]*)
    |(?P<block>/\*.*?\*/)
    |(?P<open_block>/\*)
    |(?P<float>[0-9]+\.[0-9]+(?:[eE][+-]?[0-9]+)?|[0-9]+[eE][+-]?[0-9]+)
    |(?P<int>[0-9]+)
    |(?P<var>[A-Z_][A-Za-z0-9_]*)
    |(?P<name>[a-z][A-Za-z0-9_]*)
    |(?P<quoted>'(?:[^'\\\n]|\\[^\n])*')
    |(?P<open_quote>')
    |(?P<punct><-|:-|←|=:=|=\\=|\\=|=<|>=|\\\+|\*\*|[-+*/^=<>~,|&∧;()\[\].])
    |(?P<bad>.)
    """,
    re.VERBOSE | re.DOTALL,
)
_SKIP = frozenset({"ws", "comment", "block"})
_NECKS = frozenset({"<-", ":-", "←"})

# Infix operators: token -> (functor, priority, max left priority, max right priority).
_INFIX: dict[str, tuple[str, int, int, int]] = {
    ";": (";", 1100, 1099, 1100),
    ",": (TUPLE, 1000, 999, 1000),
    "&": (TUPLE, 1000, 999, 1000),
    "∧": (TUPLE, 1000, 999, 1000),
    **{op: (op, 700, 699, 699) for op in ("=", "\\=", "is", "<", ">", "=<", ">=", "=:=", "=\\=")},
    "+": ("+", 500, 500, 499),
    "-": ("-", 500, 500, 499),
    "*": ("*", 400, 400, 399),
    "/": ("/", 400, 400, 399),
    "mod": ("mod", 400, 400, 399),
    "^": ("^", 200, 199, 200),
    "**": ("**", 200, 199, 200),
}
# Prefix operators: token -> (functor, priority = max operand priority).
_PREFIX: dict[str, tuple[str, int]] = {"-": ("-", 200), "\\+": ("\\+", 900), "~": ("\\+", 900)}
_WORD_OPERATORS = frozenset({"is", "mod"})


def parse_program(text: str, source: str = "<string>") -> Program:
    """The program in ``text``; ``source`` names it in positions and messages."""
    return _Reader(text, source).program()


def load_program(paths: Iterable[str | Path]) -> Program:
    """The files' programs merged, in the order given."""
    program = Program()
    for path in paths:
        program += parse_program(_read_text(path), str(path))
    return program


def parse_term(text: str, source: str = "<string>") -> Term:
    """The single term in ``text`` (a final ``.`` is optional)."""
    reader = _Reader(text, source)
    term, _ = reader.term(999, frozenset({".", ""}))
    reader.finish()
    return term


def parse_query(text: str, source: str = "<string>") -> Goal:
    """The goal in ``text``, e.g. ``steer(D, T)`` or ``val(goal_pos, C, T), C = (X, Y)``."""
    reader = _Reader(text, source)
    term, start = reader.term(1100, frozenset({".", ""}))
    reader.finish()
    return reader.goal(term, start)


def _read_text(path: str | Path) -> str:
    """The file's text; a file that is not UTF-8 is refused at its first bad byte."""
    try:
        # Only a regular file, and a bounded one: a FIFO would block and /dev/zero never end.
        data = read_input(Path(path), what="rule file", limit=MAX_FILE_BYTES, decode=False)
    except SituatedError as e:
        message = str(e).removeprefix(f"{path}: ")
        raise RuleLoadError([Diagnostic("error", str(path), 1, 1, message)]) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        before = data[: e.start].decode("utf-8")
        line = before.count("\n") + 1
        column = len(before) - (before.rfind("\n") + 1) + 1
        message = f"the file is not UTF-8 text: byte 0x{data[e.start]:02x} ({e.reason})"
        raise RuleSyntaxError(str(path), line, column, message) from None
    return text.removeprefix("\ufeff")


# -- the reader --------------------------------------------------------------

# A token: (kind, text, offset). Kinds are the lexer's group names, "punct"
# for operators and punctuation, and "end" at the end of the text.
_Token = tuple[str, str, int]


class _Operand:
    """A term read so far, with its priority and where it starts."""

    __slots__ = ("chain", "priority", "start", "term")

    def __init__(self, term: Any, priority: int, start: int, chain: list[Term] | None = None) -> None:
        self.term = term
        self.priority = priority
        self.start = start
        # The items of an unbracketed ``a, b, c``, last first: one flat term,
        # built once when it is complete (building it per comma would be quadratic).
        self.chain = chain

    def value(self) -> Term:
        if self.chain is not None:
            self.term = Compound(TUPLE, tuple(reversed(self.chain)))
            self.chain = None
        return self.term  # type: ignore[no-any-return]


class _Operator:
    """An operator waiting for its right operand (and holding its left one, if infix)."""

    __slots__ = ("functor", "left", "priority", "right_max", "start", "token")

    def __init__(
        self, token: _Token, functor: str, priority: int, right_max: int, left: _Operand | None
    ) -> None:
        self.token = token
        self.functor = functor
        self.priority = priority
        self.right_max = right_max
        self.left = left
        self.start = left.start if left is not None else token[2]


class _Frame:
    """One bracket being read: the whole term, ``( )``, ``f( )`` or ``[ ]``."""

    __slots__ = ("items", "kind", "max_priority", "name", "operand", "operators", "start", "stops", "tail")

    def __init__(self, kind: str, max_priority: int, start: int, stops: frozenset[str] = frozenset()) -> None:
        self.kind = kind  # "top", "paren", "args" or "list"
        self.max_priority = max_priority
        self.start = start
        self.stops = stops  # for "top": the tokens that end the term
        self.operators: list[_Operator] = []
        self.operand: _Operand | None = None
        self.items: list[Term] = []  # arguments or list items read so far
        self.name = ""  # the functor, for "args"
        self.tail: bool = False  # for "list": reading the tail after '|'


class _Reader:
    """Reads clauses, terms and goals from one text, token by token."""

    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source
        self._tokens = self._lex()
        self._ahead: _Token | None = None
        self._line_starts: list[int] | None = None
        # Positions of the terms that may become goals, by id, for the clause being read:
        # terms carry no positions themselves (they compare by value).
        self.positions: dict[int, int] = {}

    # -- tokens ---------------------------------------------------------------

    def _lex(self) -> Iterator[_Token]:
        text = self.text
        for m in _TOKEN.finditer(text):
            kind = m.lastgroup
            if kind in _SKIP:
                continue
            start = m.start()
            if kind == "bad":
                raise self.error(
                    start, f"syntax error at {_shown(m.group())}: not a character of the language"
                )
            if kind == "open_block":
                raise self.error(start, "syntax error: a /* comment is not closed by */")
            if kind == "open_quote":
                raise self.error(start, "syntax error: a quoted atom is not closed by ' on its line")
            yield (kind or "bad", m.group(), start)
        yield ("end", "", len(text))

    def next(self) -> _Token:
        if self._ahead is not None:
            t, self._ahead = self._ahead, None
            return t
        return next(self._tokens)

    def peek(self) -> _Token:
        if self._ahead is None:
            self._ahead = next(self._tokens)
        return self._ahead

    def where(self, offset: int) -> tuple[int, int]:
        """(line, column) of a character offset, both from 1."""
        if self._line_starts is None:
            self._line_starts = [0, *(m.end() for m in re.finditer("\n", self.text))]
        line = bisect.bisect_right(self._line_starts, offset)
        return line, offset - self._line_starts[line - 1] + 1

    def error(self, offset: int, message: str) -> RuleSyntaxError:
        line, column = self.where(offset)
        return RuleSyntaxError(self.source, line, column, message)

    def unexpected(self, token: _Token, expected: list[str]) -> RuleSyntaxError:
        return self.error(
            token[2], f"syntax error at {_token_text(token)}: expected {_alternatives(expected)}"
        )

    def finish(self) -> None:
        """The text must end here (after an optional full stop)."""
        token = self.next()
        if token[0] == "punct" and token[1] == ".":
            token = self.next()
        if token[0] != "end":
            raise self.unexpected(token, ["end of input"])

    # -- clauses ---------------------------------------------------------------

    def program(self) -> Program:
        clauses: list[Clause] = []
        declarations: list[Declaration] = []
        while True:
            token = self.peek()
            if token[0] == "end":
                return Program(tuple(clauses), tuple(declarations))
            if token[0] == "punct" and token[1] in _NECKS:
                declarations.extend(self.directive())
            else:
                clauses.append(self.clause())
            self.positions.clear()

    def clause(self) -> Clause:
        first = self.peek()
        if first[0] not in {"name", "quoted"} or first[1] in _WORD_OPERATORS:
            raise self.unexpected(self.next(), ["a clause (an atom or a compound term)", "':-'"])
        head, _ = self.term(0, frozenset({".", *_NECKS}))
        stop = self.next()
        line, column = self.where(first[2])
        body: Goal = Conj(())
        if stop[1] != ".":
            term, start = self.term(1100, frozenset({"."}))
            self.next()
            body = self.goal(term, start)
            if body == Call(Atom("true")):
                body = Conj(())
        assert isinstance(head, Atom | Compound)  # noqa: S101 - a name starts it and no operator may follow
        return Clause(head, body, self.source, line, column)

    def directive(self) -> list[Declaration]:
        neck = self.next()
        if neck[1] != ":-":
            raise self.error(neck[2], f"a declaration starts with ':-', not '{neck[1]}'")
        name = self.next()
        kinds = {k.value: k for k in DeclKind}
        kind = kinds.get(name[1]) if name[0] == "name" else None
        if kind is None:
            if name[0] != "name" or name[1] in _WORD_OPERATORS:
                raise self.unexpected(name, ["input", "output", "external"])
            raise self.error(
                name[2], f"unknown declaration '{name[1]}': expected one of input, output, external"
            )
        out = []
        while True:
            item, start = self.term(999, frozenset({",", "."}))
            out.append(self._declaration(kind, item, start))
            if self.next()[1] == ".":
                return out

    def _declaration(self, kind: DeclKind, item: Term, start: int) -> Declaration:
        line, column = self.where(start)
        if isinstance(item, Atom) and kind is not DeclKind.EXTERNAL:
            return Declaration(kind, item.name, None, self.source, line, column)
        if (
            isinstance(item, Compound)
            and item.functor == "/"
            and len(item.args) == 2
            and isinstance(item.args[0], Atom)
            and type(item.args[1]) is int
            and item.args[1] >= 0
        ):
            return Declaration(kind, item.args[0].name, item.args[1], self.source, line, column)
        what = "name/arity" if kind is DeclKind.EXTERNAL else "name/arity or a fluent name"
        raise RuleSyntaxError(
            self.source,
            line,
            column,
            f"syntax error at '{_short(str(item))}': expected {what} in :- {kind.value}",
        )

    # -- goals -----------------------------------------------------------------

    def goal(self, term: Term, start: int) -> Goal:
        r"""The goal a body term stands for: ``,`` is and, ``;`` or, ``\+`` not, the rest calls."""
        # Post-order with an explicit stack: (term, depth, goals made so far or -1).
        done: list[Goal] = []
        stack: list[tuple[Term, int, int]] = [(term, 0, -1)]
        while stack:
            t, depth, mark = stack.pop()
            if mark >= 0:
                assert isinstance(t, Compound)  # noqa: S101 - only control terms are marked
                done[mark:] = [self._combine(t, done[mark:])]
                continue
            if isinstance(t, Compound) and _is_control(t):
                if depth >= MAX_GOAL_DEPTH:
                    raise self.error(
                        self.positions.get(id(t), start),
                        f"goals nested more than {MAX_GOAL_DEPTH} deep (negations, disjunctions, brackets)",
                    )
                parts: list[Term] = list(t.args)
                if t.functor == ";":  # a ; b ; c nests to the right: one disjunction of all
                    parts = []
                    x: Term = t
                    while isinstance(x, Compound) and x.functor == ";" and len(x.args) == 2:
                        parts.append(x.args[0])
                        x = x.args[1]
                    parts.append(x)
                stack.append((t, depth, len(done)))
                stack.extend((a, depth + 1, -1) for a in reversed(parts))
            elif isinstance(t, Atom | Compound | Var):
                line, column = self.where(self.positions.get(id(t), start))
                done.append(Call(t, line, column))
            else:
                raise self.error(
                    self.positions.get(id(t), start), f"syntax error at '{t}': a number is not a goal"
                )
        return done[0]

    def _combine(self, term: Compound, goals: list[Goal]) -> Goal:
        if term.functor == TUPLE:
            flat: list[Goal] = []
            for g in goals:
                flat.extend(g.goals if isinstance(g, Conj) else (g,))
            return Conj(tuple(flat))
        if term.functor == ";":
            return Disj(tuple(goals))
        line, column = self.where(self.positions.get(id(term), 0))
        return Not(goals[0], line, column)

    # -- terms -----------------------------------------------------------------

    def term(self, max_priority: int, stops: frozenset[str]) -> tuple[Term, int]:  # noqa: C901, PLR0912, PLR0915 - the whole operator-precedence loop
        """The term up to one of ``stops`` (left unread) and its start offset.

        One loop with a stack of frames, one per open bracket: an operand is
        expected after an operator or an opening bracket, an operator or a
        closing token after an operand.
        """
        frames = [_Frame("top", max_priority, self.peek()[2], stops)]
        while True:
            frame = frames[-1]
            token = self.next()
            kind, text, start = token
            # -- an operand is expected ---------------------------------------
            if frame.operand is None:
                limit = frame.operators[-1].right_max if frame.operators else frame.max_priority
                if kind in {"int", "float"}:
                    self._push(frames, _Operand(self._number(token), 0, start))
                elif kind == "var":
                    self._push(frames, _Operand(Var(text), 0, start))
                elif kind in {"name", "quoted"} and not (kind == "name" and text in _WORD_OPERATORS):
                    name = _unquote(text) if kind == "quoted" else text
                    after = self.peek()
                    if after[0] == "punct" and after[1] == "(":
                        self.next()
                        args = _Frame("args", 999, start)
                        args.name = name
                        frames.append(args)
                    else:
                        self._push(frames, _Operand(Atom(name), 0, start))
                elif kind == "punct" and text == "[":
                    after = self.peek()
                    if after[0] == "punct" and after[1] == "]":
                        self.next()
                        self._push(frames, _Operand(NIL, 0, start))
                    else:
                        frames.append(_Frame("list", 999, start))
                elif kind == "punct" and text == "(":
                    frames.append(_Frame("paren", 1200, start))
                elif kind == "punct" and text in _PREFIX and _PREFIX[text][1] <= limit:
                    functor, priority = _PREFIX[text]
                    frame.operators.append(_Operator(token, functor, priority, priority, None))
                else:
                    raise self.unexpected(token, ["a term"])
                continue
            # -- an operator or a closing token is expected ---------------------
            infix = _INFIX.get(text) if kind in {"punct", "name"} else None
            separator = frame.kind in {"args", "list"} and text == "," and kind == "punct"
            if infix is not None and not separator and infix[1] <= frame.max_priority:
                functor, priority, left_max, right_max = infix
                self._reduce(frame, priority)
                left = frame.operand
                assert left is not None  # noqa: S101 - an operand was read
                if left.priority > left_max:
                    raise self.error(
                        start, f"syntax error at '{text}': operator priority clash (add brackets)"
                    )
                frame.operators.append(_Operator(token, functor, priority, right_max, left))
                frame.operand = None
                continue
            self._reduce(frame, 1201)
            operand = frame.operand
            assert operand is not None  # noqa: S101 - an operand was read
            if frame.kind == "top":
                if (kind == "punct" and text in frame.stops) or (kind == "end" and "" in frame.stops):
                    self._ahead = token
                    return operand.value(), operand.start
                raise self.unexpected(token, self._expected(frame))
            if frame.kind == "paren" and text == ")" and kind == "punct":
                frames.pop()
                self._push(frames, _Operand(operand.value(), 0, operand.start))
            elif frame.kind == "args" and kind == "punct" and text in {",", ")"}:
                frame.items.append(operand.value())
                frame.operand = None
                if text == ")":
                    frames.pop()
                    self._push(frames, _Operand(Compound(frame.name, tuple(frame.items)), 0, frame.start))
            elif (
                frame.kind == "list"
                and kind == "punct"
                and (text == "]" or (not frame.tail and text in {",", "|"}))
            ):
                if frame.tail:
                    tail = operand.value()
                else:
                    frame.items.append(operand.value())
                    tail = NIL
                frame.operand = None
                if text == "|":
                    frame.tail = True
                elif text == "]":
                    frames.pop()
                    self._push(frames, _Operand(make_list(frame.items, tail), 0, frame.start))
            else:
                raise self.unexpected(token, self._expected(frame))

    def _push(self, frames: list[_Frame], operand: _Operand) -> None:
        frame = frames[-1]
        frame.operand = operand
        if frame.kind in {"top", "paren"} and type(operand.term) is not int:
            self.positions[id(operand.term)] = operand.start

    def _reduce(self, frame: _Frame, priority: int) -> None:
        """Apply the waiting operators that bind tighter than an operator of ``priority``."""
        operators = frame.operators
        while operators and operators[-1].right_max < priority:
            op = operators.pop()
            right = frame.operand
            assert right is not None  # noqa: S101 - an operand was read
            if op.left is None:
                value = right.value()
                if op.functor == "-" and type(value) in {int, float}:
                    term: Any = -value  # type: ignore[operator]
                else:
                    term = Compound(op.functor, (value,))
                result = _Operand(term, op.priority, op.start)
            elif op.functor == TUPLE:
                chain = right.chain if right.chain is not None else [right.value()]
                chain.append(op.left.value())
                result = _Operand(None, op.priority, op.start, chain)
            else:
                result = _Operand(
                    Compound(op.functor, (op.left.value(), right.value())), op.priority, op.start
                )
            frame.operand = result
            if frame.kind in {"top", "paren"} and result.chain is None:
                self.positions[id(result.term)] = result.start

    def _expected(self, frame: _Frame) -> list[str]:
        out = ["an operator"] if frame.max_priority >= 200 else []
        if frame.kind == "top":
            stops = sorted(frame.stops - {"←"}, key=_stop_order)  # '←' is another spelling of '<-'
            out += [("end of input" if s == "" else f"'{s}'") for s in stops]
        elif frame.kind == "paren":
            out.append("')'")
        elif frame.kind == "args":
            out += ["','", "')'"]
        elif frame.tail:
            out.append("']'")
        else:
            out += ["','", "'|'", "']'"]
        return out

    def _number(self, token: _Token) -> int | float:
        kind, text, start = token
        if kind == "float":
            value = float(text)
            if value == float("inf"):
                raise self.error(start, f"syntax error at {_shown(text)}: the float is too large")
            return value
        if len(text) > _MAX_DIGITS or int(text).bit_length() > MAX_INT_BITS:
            raise self.error(
                start, f"syntax error at {_shown(text)}: integers are limited to {MAX_INT_BITS} bits"
            )
        return int(text)


def _is_control(t: Compound) -> bool:
    n = len(t.args)
    return (t.functor == TUPLE and n >= 2) or (t.functor == ";" and n == 2) or (t.functor == "\\+" and n == 1)


def _stop_order(stop: str) -> tuple[int, str]:
    return (0 if stop == "." else 1 if stop == "<-" else 2, stop)


def _alternatives(items: list[str]) -> str:
    if len(items) == 1:
        return items[0]
    return "one of " + ", ".join(items[:-1]) + " or " + items[-1]


def _short(text: str) -> str:
    return text if len(text) <= 40 else text[:37] + "..."


def _shown(text: str) -> str:
    return f"'{_short(text)}'"


def _token_text(token: _Token) -> str:
    return "end of input" if token[0] == "end" else _shown(token[1])


_ESCAPES = {"n": "\n", "t": "\t"}


def _unquote(text: str) -> str:
    body = text[1:-1]
    if "\\" not in body:
        return body
    out: list[str] = []
    i = 0
    while i < len(body):
        c = body[i]
        if c == "\\" and i + 1 < len(body):
            i += 1
            c = _ESCAPES.get(body[i], body[i])
        out.append(c)
        i += 1
    return "".join(out)
