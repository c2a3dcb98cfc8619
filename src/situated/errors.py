"""The error every user-facing failure is reported as: one line, no traceback."""

from __future__ import annotations

__all__ = ["SituatedError"]


class SituatedError(Exception):
    """A user's input was wrong; ``str(error)`` is a one-line message saying where and why.

    The command line prints it and exits with status 2; nothing else is
    expected to catch it.
    """
