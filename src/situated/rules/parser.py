"""Reading rule programs: the lark grammar ``grammar.lark`` and a transformer to terms.

Declarations are clauses that start with ``:-`` and name a kind, then items::

    :- input whisker_sensor/2, robot_pos/2, compass.   % name/arity: facts; name: a fluent
    :- output steer/2, arrived/1, goal_pos.
    :- external at/2.                                   % supplied in Python

Every clause, goal and declaration keeps the line and column where it starts.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import Any

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, VisitError

from situated.rules.check import Diagnostic
from situated.rules.errors import RuleError, RuleLoadError, RuleSyntaxError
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

__all__ = ["load_program", "parse_program", "parse_query", "parse_term"]


@functools.cache
def _parser() -> Lark:
    grammar = resources.files("situated.rules").joinpath("grammar.lark").read_text("utf-8")
    return Lark(
        grammar,
        parser="lalr",
        start=["program", "query", "single_term"],
        propagate_positions=True,
        maybe_placeholders=False,
    )


def parse_program(text: str, source: str = "<string>") -> Program:
    """The program in ``text``; ``source`` names it in positions and messages."""
    result = _parse(text, source, "program")
    assert isinstance(result, Program)  # noqa: S101 - the grammar's start rule guarantees it
    return result


def load_program(paths: Iterable[str | Path]) -> Program:
    """The files' programs merged, in the order given."""
    program = Program()
    for path in paths:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
            raise RuleLoadError(
                [Diagnostic("error", str(path), 1, 1, f"cannot read the file: {reason}")]
            ) from None
        program += parse_program(text, str(path))
    return program


def parse_term(text: str, source: str = "<string>") -> Term:
    """The single term in ``text`` (a final ``.`` is optional)."""
    result = _parse(text, source, "single_term")
    assert isinstance(result, Atom | Var | Compound | int | float)  # noqa: S101
    return result


def parse_query(text: str, source: str = "<string>") -> Goal:
    """The goal in ``text``, e.g. ``steer(D, T)`` or ``val(goal_pos, C, T), C = (X, Y)``."""
    result = _parse(text, source, "query")
    assert isinstance(result, Call | Conj | Disj | Not)  # noqa: S101
    return result


def _parse(text: str, source: str, start: str) -> object:
    parser = _parser()
    try:
        tree = parser.parse(text, start=start)
    except UnexpectedInput as e:
        raise _syntax_error(e, text, source, parser) from None
    try:
        return _ToTerms(source).transform(tree)
    except VisitError as e:
        if isinstance(e.orig_exc, RuleError):
            raise e.orig_exc from None
        raise


# -- syntax errors -----------------------------------------------------------

_NAMED = {
    "NAME": "an atom",
    "QUOTED": "a quoted atom",
    "VAR": "a variable",
    "NUMBER": "a number",
    "NECK": "'<-' or ':-'",
    "NOT": "'\\+'",
    "_AMP": "'&'",
    "CMP_OP": "a comparison",
    "POW_OP": "'^'",
    "$END": "end of input",
}
_WORD = re.compile(r"\w{1,20}|\S")
_OPERATORS = {"PLUS", "MINUS", "STAR", "SLASH", "MOD", "POW_OP", "CMP_OP", "IS"}


def _expected(names: Iterable[str], parser: Lark) -> str:
    names = set(names)
    out: set[str] = set()
    if len(names & _OPERATORS) >= 3:
        names -= _OPERATORS
        out.add("an operator")
    patterns = {t.name: t.pattern for t in parser.terminals}
    for name in names:
        pattern = patterns.get(name)
        if name in _NAMED or pattern is None:
            out.add(_NAMED.get(name, name))
        elif pattern.type == "str":
            out.add(f"'{pattern.value}'")
        else:
            out.add(name.lower())
    return ", ".join(sorted(out))


def _syntax_error(e: UnexpectedInput, text: str, source: str, parser: Lark) -> RuleSyntaxError:
    if isinstance(e, UnexpectedCharacters):
        word = _WORD.match(text, e.pos_in_stream or 0)
        where = f"'{word.group()}'" if word else "end of input"
        expected = _expected(e.allowed or (), parser)
        return RuleSyntaxError(
            source, e.line, e.column, f"syntax error at {where}: expected one of {expected}"
        )
    if isinstance(e, UnexpectedEOF):
        lines = text.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
        expected = _expected(e.expected, parser)
        return RuleSyntaxError(
            source, line, column, f"syntax error at end of input: expected one of {expected}"
        )
    token: Token = e.token  # type: ignore[attr-defined]
    names: Iterable[str] = e.expected  # type: ignore[attr-defined]
    if e.interactive_parser is not None:
        # LALR merges states, so lark's own list includes tokens that would fail later.
        names = e.interactive_parser.accepts()  # type: ignore[no-untyped-call]
    expected = _expected(names, parser)
    if token.type == "$END":
        lines = text.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
        return RuleSyntaxError(
            source, line, column, f"syntax error at end of input: expected one of {expected}"
        )
    return RuleSyntaxError(
        source, token.line or 1, token.column or 1, f"syntax error at '{token}': expected one of {expected}"
    )


# -- the transformer ---------------------------------------------------------

_ESCAPES = {"n": "\n", "t": "\t"}


def _unquote(text: str) -> str:
    body = text[1:-1]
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


class _ToTerms(Transformer[Token, Any]):
    """Parse tree to terms; clause bodies to goals; declarations checked."""

    def __init__(self, source: str) -> None:
        super().__init__()
        self.source = source
        # Positions of the terms that may become goals, by id: terms carry no
        # positions themselves (they compare by value), and every term here is
        # alive until its clause is built.
        self.positions: dict[int, tuple[int, int]] = {}

    def _at(self, term: object, line: int, column: int) -> Any:
        self.positions[id(term)] = (line, column)
        return term

    def _pos(self, term: object) -> tuple[int, int]:
        return self.positions.get(id(term), (0, 0))

    # terms

    def number(self, children: list[Token]) -> int | float:
        text = str(children[0])
        return float(text) if any(c in text for c in ".eE") else int(text)

    def var(self, children: list[Token]) -> Var:
        tok = children[0]
        return self._at(Var(str(tok)), tok.line or 0, tok.column or 0)  # type: ignore[no-any-return]

    def atom_name(self, children: list[Token]) -> str:
        tok = children[0]
        return _unquote(str(tok)) if tok.type == "QUOTED" else str(tok)

    @v_args(meta=True)
    def atom(self, meta: Any, children: list[str]) -> Atom:
        return self._at(Atom(children[0]), meta.line, meta.column)  # type: ignore[no-any-return]

    @v_args(meta=True)
    def compound(self, meta: Any, children: list[Any]) -> Compound:
        return self._at(  # type: ignore[no-any-return]
            Compound(children[0], tuple(children[1:])), meta.line, meta.column
        )

    def empty_list(self, children: list[Any]) -> Atom:
        del children
        return NIL

    def list_term(self, children: list[Any]) -> Term:
        if len(children) >= 2 and isinstance(children[-2], Token) and children[-2].type == "BAR":
            return make_list(children[:-2], children[-1])
        return make_list(children)

    @v_args(meta=True)
    def binop(self, meta: Any, children: list[Any]) -> Compound:
        left, op, right = children
        return self._at(Compound(str(op), (left, right)), meta.line, meta.column)  # type: ignore[no-any-return]

    @v_args(meta=True)
    def minus(self, meta: Any, children: list[Any]) -> Term:
        operand = children[1]
        if isinstance(operand, int | float):
            return -operand
        return self._at(Compound("-", (operand,)), meta.line, meta.column)  # type: ignore[no-any-return]

    @v_args(meta=True)
    def negation(self, meta: Any, children: list[Any]) -> Compound:
        return self._at(Compound("\\+", (children[1],)), meta.line, meta.column)  # type: ignore[no-any-return]

    def conjunction(self, children: list[Any]) -> Compound:
        return Compound(TUPLE, tuple(children))

    def disjunction(self, children: list[Any]) -> Term:
        out = children[-1]
        for c in reversed(children[:-1]):
            out = Compound(";", (c, out))
        return out  # type: ignore[no-any-return]

    # goals

    def _goal(self, term: Any, where: tuple[int, int]) -> Goal:
        if isinstance(term, Compound):
            f, args = term.functor, term.args
            if f == TUPLE and len(args) >= 2:
                goals: list[Goal] = []
                for a in args:
                    g = self._goal(a, where)
                    goals.extend(g.goals if isinstance(g, Conj) else (g,))
                return Conj(tuple(goals))
            if f == ";" and len(args) == 2:
                left, right = self._goal(args[0], where), self._goal(args[1], where)
                return Disj((left, *(right.goals if isinstance(right, Disj) else (right,))))
            if f == "\\+" and len(args) == 1:
                return Not(self._goal(args[0], where), *self._pos(term))
        if isinstance(term, Atom | Compound | Var):
            return Call(term, *self._pos(term))
        line, column = self.positions.get(id(term), where)
        raise RuleSyntaxError(self.source, line, column, f"syntax error at '{term}': a number is not a goal")

    @v_args(meta=True)
    def query(self, meta: Any, children: list[Any]) -> Goal:
        return self._goal(children[0], (meta.line, meta.column))

    def single_term(self, children: list[Any]) -> Term:
        return children[0]  # type: ignore[no-any-return]

    @v_args(meta=True)
    def clause(self, meta: Any, children: list[Any]) -> Clause:
        head = children[0]
        body: Goal = self._goal(children[2], (meta.line, meta.column)) if len(children) == 3 else Conj(())
        if len(children) == 3 and body == Call(Atom("true")):
            body = Conj(())
        self.positions.clear()
        return Clause(head, body, self.source, meta.line, meta.column)

    @v_args(meta=True)
    def directive(self, meta: Any, children: list[Any]) -> list[Declaration]:
        neck, name, *items = children
        if str(neck) != ":-":
            raise RuleSyntaxError(
                self.source, neck.line, neck.column, f"a declaration starts with ':-', not '{neck}'"
            )
        kinds = {k.value: k for k in DeclKind}
        kind = kinds.get(str(name))
        if kind is None:
            raise RuleSyntaxError(
                self.source,
                name.line,
                name.column,
                f"unknown declaration '{name}': expected one of input, output, external",
            )
        out = [self._declaration(kind, item, (meta.line, meta.column)) for item in items]
        self.positions.clear()
        return out

    def _declaration(self, kind: DeclKind, item: Any, where: tuple[int, int]) -> Declaration:
        line, column = self.positions.get(id(item), where)
        if isinstance(item, Atom) and kind is not DeclKind.EXTERNAL:
            return Declaration(kind, item.name, None, self.source, line, column)
        if (
            isinstance(item, Compound)
            and item.functor == "/"
            and isinstance(item.args[0], Atom)
            and type(item.args[1]) is int
            and item.args[1] >= 0
        ):
            return Declaration(kind, item.args[0].name, item.args[1], self.source, line, column)
        what = "name/arity" if kind is DeclKind.EXTERNAL else "name/arity or a fluent name"
        raise RuleSyntaxError(
            self.source, line, column, f"syntax error at '{item}': expected {what} in :- {kind.value}"
        )

    def program(self, children: list[Any]) -> Program:
        clauses = tuple(c for c in children if isinstance(c, Clause))
        decls = tuple(d for c in children if isinstance(c, list) for d in c)
        return Program(clauses, decls)
