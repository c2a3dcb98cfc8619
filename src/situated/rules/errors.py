"""The rule language's errors: each is one line that starts ``file:line:column:``.

They derive from :class:`situated.errors.SituatedError`, so the command line
reports them without a traceback.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from situated.errors import SituatedError

if TYPE_CHECKING:
    from situated.rules.check import Diagnostic

__all__ = [
    "RuleError",
    "RuleLoadError",
    "RuleRuntimeError",
    "RuleSyntaxError",
    "UndefinedPredicateError",
]


def one_line(text: str) -> str:
    r"""``text`` with line breaks shown as ``\n``, so a message stays on one line."""
    return text.replace("\r", "\\r").replace("\n", "\\n")


class RuleError(SituatedError):
    """A rule program is wrong; ``str(error)`` is ``file:line:column: message``."""

    def __init__(self, source: str, line: int, column: int, message: str) -> None:
        """Record where the problem is and what it is."""
        self.source = source
        self.line = line
        self.column = column
        self.message = one_line(message)
        super().__init__(f"{source}:{line}:{column}: {self.message}")


class RuleSyntaxError(RuleError):
    """The text is not in the rule language: the offending text and what was expected."""


class RuleLoadError(RuleError):
    """The program parses but cannot run: the first error, and how many more there are.

    ``diagnostics`` holds every error and warning found.
    """

    def __init__(self, diagnostics: Sequence[Diagnostic]) -> None:
        """Report the first error of ``diagnostics`` (which must contain one)."""
        self.diagnostics = tuple(diagnostics)
        errors = [d for d in self.diagnostics if d.severity == "error"]
        first = errors[0]
        more = f" (and {len(errors) - 1} more errors)" if len(errors) > 1 else ""
        super().__init__(first.source, first.line, first.column, first.message + more)


class UndefinedPredicateError(RuleLoadError):
    """A rule calls a predicate that nothing defines (the first error found is of this kind)."""


class RuleRuntimeError(RuleError):
    """Solving went wrong: bad arithmetic, runaway recursion, a non-ground assignment."""
