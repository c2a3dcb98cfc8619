"""Short text for percepts, commands and belief states, for the per-layer panels.

Any layer can say how its belief state should be shown by giving a method
``describe_state(state) -> Mapping[str, object]``. Without one, a state that
describes itself (``state.describe() -> Mapping[str, str]``, as a rule
layer's :class:`~situated.rules.layer.RuleBelief` lists the latest value of
each fluent) is shown that way, a dataclass or NamedTuple state field by
field, and anything else by its ``str``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from enum import Enum
from typing import Any, Protocol, runtime_checkable

from situated.geometry import Point

__all__ = ["DescribesItself", "DescribesState", "describe_state", "format_value"]

#: Longest text shown for one value; the rest is cut off with an ellipsis.
MAX_TEXT = 240


@runtime_checkable
class DescribesState(Protocol):
    """A level that says how its belief state should be shown: field name to text."""

    def describe_state(self, state: Any) -> Mapping[str, object]:
        """The fields of ``state`` worth showing, each shown on one line."""
        ...


@runtime_checkable
class DescribesItself(Protocol):
    """A belief state that says how it should be shown, as a rule layer's does: name to text."""

    def describe(self) -> Mapping[str, str]:
        """The parts of the state worth showing (a rule layer's fluents), as short texts."""
        ...


def _number(v: float) -> str:
    if not math.isfinite(v):
        return str(v)
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.2f}"


def _text(value: object, depth: int) -> str:  # noqa: C901, PLR0911 - one return per kind of value
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _number(value)
    if isinstance(value, str):
        return value
    if isinstance(value, Enum):
        return str(value.value)
    if isinstance(value, Point):
        return f"({_number(value.x)}, {_number(value.y)})"
    if depth > 3:
        return "…"
    fields = _fields(value)
    if fields is not None:
        inner = _joined([f"{k}={_text(v, depth + 1)}" for k, v in fields.items()], len(fields))
        return f"{type(value).__name__}({inner})"
    if isinstance(value, tuple | list):
        # A plan may hold thousands of names: format only as many as can be shown.
        shown: list[str] = []
        length = 0
        for v in value:
            if length > MAX_TEXT:
                break
            shown.append(_text(v, depth + 1))
            length += len(shown[-1]) + 2
        return "[" + _joined(shown, len(value)) + "]"
    return str(value)


def _joined(parts: list[str], total: int) -> str:
    more = total - len(parts)
    return ", ".join(parts) + (f", … ({more} more)" if more > 0 else "")


def _fields(value: object) -> dict[str, object] | None:
    """The named fields of a dataclass or NamedTuple instance, else ``None``."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    names = getattr(value, "_fields", None)
    if isinstance(value, tuple) and isinstance(names, tuple):
        return dict(zip(names, value, strict=True))
    return None


def format_value(value: object) -> str:
    """A short, one-line text for a percept, command or state field."""
    text = _text(value, 0).replace("\n", " ")
    return text if len(text) <= MAX_TEXT else text[: MAX_TEXT - 1] + "…"


def describe_state(level: object, state: object) -> dict[str, str]:
    """The belief state of ``level`` as field name to text, for its panel.

    Uses the level's own ``describe_state`` when it has one; otherwise the
    state's own ``describe()`` (a rule layer's fluents), the fields of a
    dataclass or NamedTuple, or ``{"state": str(state)}``.
    """
    # The methods are looked up rather than checked with isinstance against the protocols: on
    # CPython 3.11 that check costs some 100 µs, and every panel of every frame makes it.
    own = getattr(level, "describe_state", None)
    if callable(own):
        return {str(k): format_value(v) for k, v in own(state).items()}
    describe = getattr(state, "describe", None)
    if callable(describe):
        return {str(k): format_value(v) for k, v in describe().items()}
    fields = _fields(state)
    if fields is not None:
        return {k: format_value(v) for k, v in fields.items()}
    return {"state": format_value(state)}


#: The attributes of a body shown in its panel, when it has them and it does not describe itself.
BODY_ATTRIBUTES = ("x", "y", "heading", "compass", "crashed")


def describe_body(body: object) -> dict[str, str]:
    """A body's pose: those of :data:`BODY_ATTRIBUTES` it has, or what its ``describe_state`` says.

    The attributes are looked up by name rather than listed with ``vars()``:
    on CPython 3.11 reading an object's ``__dict__`` once makes every later
    attribute access on it slower, and the body's are in the simulation's
    hot loop (one ``vars(body)`` for the panel cost a fifth of the ticks from then on).
    """
    if callable(getattr(body, "describe_state", None)):
        return describe_state(body, None)
    shown = {}
    for k in BODY_ATTRIBUTES:
        v = getattr(body, k, None)
        if isinstance(v, bool | int | float | str):
            shown[k] = format_value(v)
    return shown
