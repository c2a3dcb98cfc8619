"""The levels the panels show, the rows of their timelines, and how much history is kept for them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from situated.runner import Boundary, Runner
from situated.trace import Trace
from situated.web.describe import format_value

__all__ = ["TIMELINE_COLUMNS", "LevelView", "forget_old_ticks", "levels_of", "timeline"]

#: The columns of every level's timeline.
TIMELINE_COLUMNS = (
    "tick",
    "percept from below",
    "command sent below",
    "command from above",
    "percept sent up",
)


@dataclass(frozen=True, slots=True)
class LevelView:
    """Where one level's traces are: the boundary below it and the one above."""

    name: str
    level: Any
    below: int | None
    """Index of the boundary between this level and the one below (``None`` for the body)."""
    above: int
    """Index of the boundary between this level and the one above."""


def levels_of(runner: Runner[Any]) -> tuple[LevelView, ...]:
    """The body and each layer of ``runner``'s hierarchy, bottom first."""
    body = runner.body
    names = [body.name, *(layer.name for layer in runner.layers)]
    return tuple(
        LevelView(name, level, None if i == 0 else i - 1, i)
        for i, (name, level) in enumerate(zip(names, (body, *runner.layers), strict=True))
    )


def timeline(  # noqa: PLR0913, PLR0917 - the traces, which rows, and what the body's rows add
    levels: tuple[LevelView, ...],
    boundaries: tuple[Boundary, ...],
    level: str,
    first_row: int | None,
    count: int,
    events: Callable[[int], str] | None = None,
) -> dict[str, Any]:
    """Rows of a level's traces, one per tick it ran; see :class:`~situated.web.protocol.Timeline`.

    ``events`` names the world's scripted events at a tick: the body's timeline shows them.
    """
    v = next(v for v in levels if v.name == level)
    above = boundaries[v.above]
    below = boundaries[v.below] if v.below is not None else None
    rows_of: Trace[Any] = below.percepts if below is not None else above.percepts
    if first_row is None:
        first_row = max(0, len(rows_of) - count)
    ticks = rows_of.ticks[first_row : first_row + count]
    rows = [
        [
            t,
            "" if below is None else format_value(below.percepts.get(t)),
            "" if below is None or below.commands is None else format_value(below.commands.get(t)),
            "" if above.commands is None else format_value(above.commands.get(t)),
            format_value(above.percepts.get(t)) if t in above.percepts else "",
        ]
        for t in ticks
    ]
    columns = list(TIMELINE_COLUMNS)
    if below is None and events is not None:
        columns.append("world events before the tick")
        for row, t in zip(rows, ticks, strict=True):
            row.append(events(t))
    return {
        "type": "timeline",
        "level": level,
        "first_row": first_row,
        "total_rows": len(rows_of),
        "first_tick": rows_of.start,
        "period": rows_of.period,
        "columns": columns,
        "rows": rows,
    }


def forget_old_ticks(runner: Runner[Any], history: int) -> None:
    """Forget the traces older than the last ``history`` ticks, so a long run does not fill the memory."""
    body_trace = runner.boundaries[0].percepts
    # Trimming in chunks keeps the cost of moving the list negligible.
    if len(body_trace.data) * body_trace.period > history + max(1000, history // 10):
        cutoff = runner.tick - history + 1
        for b in runner.boundaries:
            _drop_before(b.percepts, cutoff)
            if b.commands is not None:
                _drop_before(b.commands, cutoff)


def _drop_before(trace: Trace[Any], tick: int) -> None:
    """Forget the values recorded before ``tick``, keeping the same list (the runner appends to it)."""
    k = (tick - trace.start + trace.period - 1) // trace.period
    if k > 0:
        k = min(k, len(trace.data))
        del trace.data[:k]
        trace.start += k * trace.period
