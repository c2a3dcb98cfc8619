"""The seed's rule language: controllers written as logic rules over fluents.

A program is read with :func:`load_program` (or :func:`parse_program`),
checked with :func:`check_program`, and run tick by tick by an :class:`Engine`::

    program = load_program([middle, missing])
    engine = Engine(program)                      # RuleLoadError on errors
    steer = engine.compile_query("steer(D, T)")   # compiled once
    engine.begin_tick(5)
    engine.add_fact("whisker_sensor", ("off", 5))
    engine.add_fact("robot_pos", ((3.0, 4.5), 5))
    engine.assign_input("compass", 90.0)
    engine.assign_input("goal_pos", (100.0, 10.0))
    steer.first(T=5)                              # {'D': 'left'}
    engine.fluents.latest("goal_pos")             # (100.0, 10.0)

Declarations (``:- input whisker_sensor/2, compass.``, ``:- output steer/2.``,
``:- external at/2.``) say which predicates and fluents come from outside.
The tick order is described in :mod:`situated.rules.engine`, arithmetic in
``docs/rules.md``.
"""

from typing import TYPE_CHECKING, Any

from situated.rules.check import Diagnostic as Diagnostic
from situated.rules.check import check_program as check_program
from situated.rules.check import companions as companions
from situated.rules.engine import CompiledProgram as CompiledProgram
from situated.rules.engine import Engine as Engine
from situated.rules.engine import External as External
from situated.rules.engine import Query as Query
from situated.rules.engine import SimulationStep as SimulationStep
from situated.rules.errors import RuleError as RuleError
from situated.rules.errors import RuleLoadError as RuleLoadError
from situated.rules.errors import RuleRuntimeError as RuleRuntimeError
from situated.rules.errors import RuleSyntaxError as RuleSyntaxError
from situated.rules.errors import UndefinedPredicateError as UndefinedPredicateError
from situated.rules.fluents import FluentStore as FluentStore
from situated.rules.terms import Atom as Atom
from situated.rules.terms import Clause as Clause
from situated.rules.terms import Compound as Compound
from situated.rules.terms import Program as Program
from situated.rules.terms import Term as Term
from situated.rules.terms import Var as Var
from situated.rules.terms import from_term as from_term
from situated.rules.terms import to_term as to_term

if TYPE_CHECKING:
    from situated.rules.parser import load_program as load_program
    from situated.rules.parser import parse_program as parse_program
    from situated.rules.parser import parse_query as parse_query
    from situated.rules.parser import parse_term as parse_term

_PARSING = frozenset({"load_program", "parse_program", "parse_query", "parse_term"})


def __getattr__(name: str) -> Any:
    """The parser's functions, imported when first asked for: a run of shipped programs needs no parser."""
    if name in _PARSING:
        from situated.rules import parser

        return getattr(parser, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Atom",
    "Clause",
    "CompiledProgram",
    "Compound",
    "Diagnostic",
    "Engine",
    "External",
    "FluentStore",
    "Program",
    "Query",
    "RuleError",
    "RuleLoadError",
    "RuleRuntimeError",
    "RuleSyntaxError",
    "SimulationStep",
    "Term",
    "UndefinedPredicateError",
    "Var",
    "check_program",
    "companions",
    "from_term",
    "load_program",
    "parse_program",
    "parse_query",
    "parse_term",
    "to_term",
]
