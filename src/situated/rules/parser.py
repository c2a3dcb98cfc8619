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
from collections.abc import Iterable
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

_WS = r"[ \t\r\n\f\v]*"
_QUOTED = r"'(?:[^'\\\n]|\\[^\n])*'"
# One match a token, the white space before it included. A name followed by
# "(" (white space allowed) is one token, a functor, and so is "[]": the reader
# then never needs to look ahead. An operator directly followed by "(" is an
# sfunctor: a functor where an operand is expected (-(1) is the compound, and
# +(1, 2) is 1 + 2, as in SWI-Prolog), else the operator and a "(".
_TOKEN = re.compile(
    rf"""{_WS}(?:
     (?P<comment>%[^\n]*)
    |(?P<block>/\*.*?\*/)
    |(?P<open_block>/\*)
    |(?P<float>[0-9]+\.[0-9]+(?:[eE][+-]?[0-9]+)?|[0-9]+[eE][+-]?[0-9]+)
    |(?P<int>[0-9]+)
    |(?P<var>[A-Z_][A-Za-z0-9_]*)
    |(?P<functor>(?!(?:is|mod)\b)[a-z][A-Za-z0-9_]*){_WS}\(
    |(?P<sfunctor>(?:\\\+|=:=|=\\=|\\=|=<|>=|\*\*|[-+*/^=<>~;]|is|mod)\()
    |(?P<name>[a-z][A-Za-z0-9_]*)
    |(?P<qfunctor>{_QUOTED}){_WS}\(
    |(?P<quoted>{_QUOTED})
    |(?P<open_quote>')
    |(?P<nil>\[{_WS}\])
    |(?P<punct><-|:-|←|=:=|=\\=|\\=|=<|>=|\\\+|\*\*|[-+*/^=<>~,|&∧;()\[\].])
    |(?P<end>\Z)
    |(?P<bad>.)
    )""",
    re.VERBOSE | re.DOTALL,
)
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
    term, _ = reader.term(999, _TERM_STOPS)
    reader.finish()
    return term


def parse_query(text: str, source: str = "<string>") -> Goal:
    """The goal in ``text``, e.g. ``steer(D, T)`` or ``val(goal_pos, C, T), C = (X, Y)``."""
    reader = _Reader(text, source)
    term, start = reader.term(1100, _TERM_STOPS)
    reader.finish()
    return reader.goal(term, start)


def _read_text(path: str | Path) -> str:
    """The file's text; a file that is not UTF-8 is refused at its first bad byte."""
    try:
        # Only a regular file, and a bounded one: a FIFO would block and /dev/zero never end.
        data = read_input(Path(path), what="rule file", limit=MAX_FILE_BYTES, decode=False)
    except SituatedError as e:
        message = "cannot read the file: " + str(e).removeprefix(f"{path}: ")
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

# A token: (kind, text, offset). The kind of an operator or a punctuation mark
# is its own text ("(", "<-", "is"); the others are "int", "float", "var",
# "name", "quoted", "functor" (a name and its "("), "qfunctor", "nil" and "end".
_Token = tuple[str, str, int]
_NONE: Any = object()  # no operand read yet in a frame
_TOP, _PAREN, _ARGS, _LIST = range(4)  # the kinds of frame


class _Operator:
    """An operator waiting for its right operand (and holding its left one, if infix)."""

    __slots__ = ("chain", "functor", "left", "priority", "right_max", "start", "token")

    def __init__(  # noqa: PLR0913, PLR0917 - the parts of one operator
        self, token: _Token, functor: str, priority: int, right_max: int, left: Any, start: int, chain: Any
    ) -> None:
        self.token = token
        self.functor = functor
        self.priority = priority
        self.right_max = right_max
        self.left = left  # the left operand, or _NONE for a prefix operator
        self.start = start  # where the term it makes starts
        self.chain = chain  # the left operand's chain (see _Frame.chain)


class _Frame:
    """One bracket being read: the whole term, ``( )``, ``f( )`` or ``[ ]``.

    The operand read last is ``term`` (``_NONE`` while one is expected), of
    ``priority``, starting at offset ``at``. An unbracketed ``a, b, c`` is kept
    as ``chain``, its items last first, and made one flat term only when it is
    complete (making it at each comma would be quadratic).
    """

    __slots__ = (
        "at",
        "chain",
        "goals",
        "items",
        "kind",
        "max_priority",
        "name",
        "operators",
        "priority",
        "start",
        "stops",
        "tail",
        "term",
    )

    def __init__(self, kind: int, max_priority: int, start: int, stops: frozenset[str] = frozenset()) -> None:
        self.kind = kind
        self.max_priority = max_priority
        self.start = start
        self.stops = stops  # for _TOP: the tokens that end the term
        self.goals = kind in {_TOP, _PAREN}  # whether the terms read here may be goals
        self.operators: list[_Operator] = []
        self.term: Any = _NONE
        self.priority = 0
        self.at = 0
        self.chain: list[Term] | None = None
        self.items: list[Term] = []  # arguments or list items read so far
        self.name = ""  # the functor, for _ARGS
        self.tail = False  # for _LIST: reading the tail after '|'

    def value(self) -> Term:
        """The operand read last, as a term."""
        if self.chain is not None:
            self.term = Compound(TUPLE, tuple(reversed(self.chain)))
            self.chain = None
        return self.term  # type: ignore[no-any-return]


class _Reader:
    """Reads clauses, terms and goals from one text, token by token."""

    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source
        self._matches = _TOKEN.finditer(text)
        self._ahead: _Token | None = None
        self._line_starts: list[int] | None = None
        # Positions of the terms that may become goals, by id, for the clause being read:
        # terms carry no positions themselves (they compare by value).
        self.positions: dict[int, int] = {}

    # -- tokens ---------------------------------------------------------------

    def next(self) -> _Token:
        """The next token."""
        if self._ahead is not None:
            t, self._ahead = self._ahead, None
            return t
        for m in self._matches:
            kind = m.lastgroup
            if kind == "punct":
                text = m.group(kind)
                return (text, text, m.start(kind))
            if kind == "name":
                text = m.group(kind)
                return ("name" if text not in _WORD_OPERATORS else text, text, m.start(kind))
            if kind == "comment" or kind == "block":  # noqa: PLR1714 - the usual cases first
                continue
            if kind is None or kind in {"bad", "open_block", "open_quote"}:
                raise self._bad(m)
            return (kind, m.group(kind), m.start(kind))
        return ("end", "", len(self.text))  # after the end: the end again

    def _bad(self, m: re.Match[str]) -> RuleSyntaxError:
        kind = m.lastgroup or "bad"
        start = m.start(kind)
        if kind == "open_block":
            return self.error(start, "syntax error: a /* comment is not closed by */")
        if kind == "open_quote":
            return self.error(start, "syntax error: a quoted atom is not closed by ' on its line")
        c = m.group(kind)
        shown = _shown(c) if c.isprintable() else f"U+{ord(c):04X}"
        return self.error(start, f"syntax error at {shown}: not a character of the language")

    def peek(self) -> _Token:
        """The next token, left to read."""
        if self._ahead is None:
            self._ahead = self.next()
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
        if token[0] == ".":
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
            if token[0] in _NECKS:
                declarations.extend(self.directive())
            else:
                clauses.append(self.clause())
            self.positions.clear()

    def clause(self) -> Clause:
        first = self.peek()
        if first[0] not in {"name", "quoted", "functor", "qfunctor"}:
            raise self.unexpected(self.next(), ["a clause (an atom or a compound term)", "':-'"])
        head, _ = self.term(0, _HEAD_STOPS)
        stop = self.next()
        line, column = self.where(first[2])
        body: Goal = Conj(())
        if stop[0] != ".":
            term, start = self.term(1100, _BODY_STOPS)
            self.next()
            body = self.goal(term, start)
            if body == Call(Atom("true")):
                body = Conj(())
        assert isinstance(head, Atom | Compound)  # noqa: S101 - a name starts it and no operator may follow
        return Clause(head, body, self.source, line, column)

    def directive(self) -> list[Declaration]:
        neck = self.next()
        if neck[0] != ":-":
            raise self.error(neck[2], f"a declaration starts with ':-', not '{neck[1]}'")
        name = self.next()
        kinds = {k.value: k for k in DeclKind}
        kind = kinds.get(name[1]) if name[0] == "name" else None
        if kind is None:
            if name[0] != "name":
                raise self.unexpected(name, ["input", "output", "external"])
            raise self.error(
                name[2], f"unknown declaration '{name[1]}': expected one of input, output, external"
            )
        out = []
        while True:
            item, start = self.term(999, _ITEM_STOPS)
            out.append(self._declaration(kind, item, start))
            if self.next()[0] == ".":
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
        plain = self._calls(term, start)
        if plain is not None:
            return plain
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

    def _calls(self, term: Term, start: int) -> Conj | None:
        """The usual body, calls joined by ",", made at once; ``None`` for any other."""
        if not (isinstance(term, Compound) and term.functor == TUPLE and len(term.args) >= 2):
            return None
        calls = []
        for t in term.args:
            if not (isinstance(t, Atom | Var) or (isinstance(t, Compound) and not _is_control(t))):
                return None
            line, column = self.where(self.positions.get(id(t), start))
            calls.append(Call(t, line, column))
        return Conj(tuple(calls))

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

    def term(self, max_priority: int, stops: frozenset[str]) -> tuple[Term, int]:  # noqa: C901, PLR0912, PLR0915 - the whole operator-precedence loop, the usual cases first
        """The term up to one of ``stops`` (left unread) and its start offset.

        One loop with a stack of frames, one per open bracket: an operand is
        expected after an operator or an opening bracket, an operator or a
        closing token after an operand.
        """
        positions, matches = self.positions, self._matches
        frame = _Frame(_TOP, max_priority, 0, stops)
        frames = [frame]
        while True:
            # self.next(), written out: this loop runs once a token.
            if self._ahead is not None:
                token, self._ahead = self._ahead, None
            else:
                m = next(matches, None)
                if m is None:
                    token = ("end", "", len(self.text))
                else:
                    group = m.lastgroup
                    if group == "punct":
                        text = m.group(group)
                        token = (text, text, m.start(group))
                    elif group == "name":
                        text = m.group(group)
                        token = ("name" if text not in _WORD_OPERATORS else text, text, m.start(group))
                    elif group in _PLAIN:
                        token = (group, m.group(group), m.start(group))
                    elif group == "comment" or group == "block":  # noqa: PLR1714 - as in next()
                        continue
                    elif group == "end":
                        token = ("end", "", len(self.text))
                    else:
                        raise self._bad(m)
            kind = token[0]
            # -- an operand is expected ---------------------------------------
            if frame.term is _NONE:
                if kind == "functor" or kind == "qfunctor":  # noqa: PLR1714 - the usual case first
                    text = token[1]
                    frame = _Frame(_ARGS, 999, token[2])
                    frame.name = text if kind == "functor" else _unquote(text)
                    frames.append(frame)
                    continue
                if kind == "sfunctor":
                    frame = _Frame(_ARGS, 999, token[2])
                    name = token[1][:-1]
                    frame.name = "\\+" if name == "~" else name
                    frames.append(frame)
                    continue
                if kind == "name":
                    t: Any = Atom(token[1])
                elif kind == "var":
                    t = Var(token[1])
                elif kind == "int" or kind == "float":  # noqa: PLR1714 - the usual case first
                    t = self._number(token)
                elif kind == "quoted":
                    t = Atom(_unquote(token[1]))
                elif kind == "nil":
                    t = NIL
                elif kind == "[":
                    frame = _Frame(_LIST, 999, token[2])
                    frames.append(frame)
                    continue
                elif kind == "(":
                    frame = _Frame(_PAREN, 1200, token[2])
                    frames.append(frame)
                    continue
                elif kind == "-" and self.text[token[2] + 1 : token[2] + 2] in _DIGITS:
                    # "-" directly before a number is part of it, as in Prolog: -1 is a
                    # number, and - 1 the compound -(1). So -2 ^ 2 is (-2) ^ 2.
                    number = self.next()
                    t = -self._number(number)
                else:
                    prefix = _PREFIX.get(kind)
                    limit = frame.operators[-1].right_max if frame.operators else frame.max_priority
                    if prefix is None or prefix[1] > limit:
                        raise self.unexpected(token, ["a term"])
                    functor, priority = prefix
                    frame.operators.append(
                        _Operator(token, functor, priority, priority, _NONE, token[2], None)
                    )
                    continue
                frame.term, frame.priority, frame.at = t, 0, token[2]
                if frame.goals and type(t) is not int:
                    positions[id(t)] = token[2]
                continue
            # -- an operator or a closing token is expected ---------------------
            fk = frame.kind
            if fk == _ARGS and (kind == "," or kind == ")") and not frame.operators:  # noqa: PLR1714 - the usual case first
                frame.items.append(frame.value())
                if kind == ",":
                    frame.term = _NONE
                    continue
                frames.pop()
                start, made = frame.start, Compound(frame.name, tuple(frame.items))
                frame = frames[-1]
                frame.term, frame.priority, frame.at = made, 0, start
                if frame.goals:
                    positions[id(made)] = start
                continue
            if kind == "sfunctor":  # an operator, then "("
                symbol = token[1][:-1]
                self._ahead = ("(", "(", token[2] + len(symbol))
                token = (symbol, symbol, token[2])
                kind = symbol
            infix = _INFIX.get(kind)
            if infix is not None and infix[1] <= frame.max_priority and not (kind == "," and fk >= _ARGS):
                functor, priority, left_max, right_max = infix
                if frame.operators:
                    self._reduce(frame, priority)
                if frame.priority > left_max:
                    raise self.error(
                        token[2], f"syntax error at '{token[1]}': operator priority clash (add brackets)"
                    )
                chain = frame.chain
                frame.operators.append(
                    _Operator(token, functor, priority, right_max, frame.term, frame.at, chain)
                )
                frame.term, frame.chain = _NONE, None
                continue
            if frame.operators:
                self._reduce(frame, 1201)
            if fk == _TOP:
                if kind in frame.stops or (kind == "end" and "" in frame.stops):
                    self._ahead = token
                    return frame.value(), frame.at
                raise self.unexpected(token, self._expected(frame))
            term: Term
            if fk == _PAREN and kind == ")":
                term, at = frame.value(), frame.at
                frames.pop()
                frame = frames[-1]
                frame.term, frame.priority, frame.at = term, 0, at
                if frame.goals and type(term) is not int:
                    positions[id(term)] = at
            elif fk == _ARGS and (kind == "," or kind == ")"):  # noqa: PLR1714 - as above
                frame.items.append(frame.value())
                frame.term = _NONE
                if kind == ")":
                    frames.pop()
                    start, term = frame.start, Compound(frame.name, tuple(frame.items))
                    frame = frames[-1]
                    frame.term, frame.priority, frame.at = term, 0, start
                    if frame.goals:
                        positions[id(term)] = start
            elif fk == _LIST and (kind == "]" or (not frame.tail and (kind == "," or kind == "|"))):  # noqa: PLR1714 - as above
                if frame.tail:
                    tail = frame.value()
                else:
                    frame.items.append(frame.value())
                    tail = NIL
                frame.term = _NONE
                if kind == "|":
                    frame.tail = True
                elif kind == "]":
                    frames.pop()
                    start, term = frame.start, make_list(frame.items, tail)
                    frame = frames[-1]
                    frame.term, frame.priority, frame.at = term, 0, start
                    if frame.goals:
                        positions[id(term)] = start
            else:
                raise self.unexpected(token, self._expected(frame))

    def _reduce(self, frame: _Frame, priority: int) -> None:
        """Apply the waiting operators that bind tighter than an operator of ``priority``."""
        operators = frame.operators
        while operators and operators[-1].right_max < priority:
            op = operators.pop()
            if op.left is _NONE:
                frame.term, frame.chain = Compound(op.functor, (frame.value(),)), None
            elif op.functor == TUPLE:
                chain = frame.chain if frame.chain is not None else [frame.value()]
                chain.append(_chain_value(op))
                frame.term, frame.chain = None, chain
            else:
                frame.term = Compound(op.functor, (_chain_value(op), frame.value()))
            frame.priority, frame.at = op.priority, op.start
            if frame.goals and frame.chain is None:
                self.positions[id(frame.term)] = op.start

    def _expected(self, frame: _Frame) -> list[str]:
        out = ["an operator"] if frame.max_priority >= 200 else []
        if frame.kind == _TOP:
            stops = sorted(frame.stops - {"←"}, key=_stop_order)  # '←' is another spelling of '<-'
            out += [("end of input" if s == "" else f"'{s}'") for s in stops]
        elif frame.kind == _PAREN:
            out.append("')'")
        elif frame.kind == _ARGS:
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


_DIGITS = frozenset("0123456789")
_PLAIN = frozenset(
    {"functor", "sfunctor", "var", "int", "float", "quoted", "qfunctor", "nil"}
)  # tokens as they come
_HEAD_STOPS = frozenset({".", *_NECKS})
_TERM_STOPS = frozenset({".", ""})
_BODY_STOPS = frozenset({"."})
_ITEM_STOPS = frozenset({",", "."})


def _chain_value(op: _Operator) -> Term:
    """An infix operator's left operand, as a term."""
    if op.chain is not None:
        return Compound(TUPLE, tuple(reversed(op.chain)))
    return op.left  # type: ignore[no-any-return]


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
    return "end of input" if token[0] == "end" else _shown(token[1].strip())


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
