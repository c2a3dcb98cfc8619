"""Fluents: each fluent's history of assignments, and the seed's ``val`` and ``was`` on it.

From the seed ("Axiomatizing a Controller"):

- ``assign(Fl, Val, T)``: fluent ``Fl`` is assigned ``Val`` at time ``T``;
- ``was(Fl, Val, T1, T)``: ``Fl`` was assigned ``Val`` at ``T1``, the latest
  time before ``T`` (strictly) that it was assigned;
- ``val(Fl, Val, T)``: ``Fl`` was assigned ``Val`` at ``T``, or ``Val`` was its
  value before ``T``; that is, an assignment at the latest time at or before ``T``.

Two different values assigned to one fluent at the same time both hold, in
the order they were assigned: ``val`` and ``was`` then have two solutions.
The same value assigned twice at one time is stored once.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from typing import Any

from situated.rules._runtime import from_python, identical, to_python

__all__ = ["FluentStore"]


class _History:
    """One fluent's assignments: times never decrease; values are ground runtime terms."""

    __slots__ = ("times", "values")

    def __init__(self) -> None:
        self.times: list[int] = []
        self.values: list[Any] = []


def _group_ending(times: list[int], end: int) -> tuple[int, int, int] | None:
    """The run of equal times that ends just before index ``end``: (time, start, end)."""
    if end == 0:
        return None
    t = times[end - 1]
    start = end - 1
    while start > 0 and times[start - 1] == t:
        start -= 1
    return t, start, end


class FluentStore:
    """Every fluent's history; the latest value of a fluent is found in constant time.

    Fluent names and values are given as Python values or terms (see
    :func:`situated.rules.terms.to_term`) and come back as Python values.
    """

    __slots__ = ("_histories",)

    def __init__(self) -> None:
        """An empty store: no fluent has been assigned."""
        self._histories: dict[Any, _History] = {}

    # -- the solver's interface, on runtime terms ----------------------------

    def add(self, key: Any, value: Any, time: int) -> bool:
        """Assign ground ``value`` to fluent ``key`` at ``time``; ``False`` if already so assigned.

        ``time`` must not be before the fluent's latest assignment.
        """
        h = self._histories.get(key)
        if h is None:
            h = self._histories[key] = _History()
        times = h.times
        if times:
            last = times[-1]
            if last > time:
                raise ValueError(f"fluent {to_python(key)!r}: time {time} is before {last}")
            if last == time:
                i = len(times)
                while i > 0 and times[i - 1] == time:
                    i -= 1
                    if identical(h.values[i], value):
                        return False
        times.append(time)
        h.values.append(value)
        return True

    def pop(self, key: Any) -> None:
        """Remove the fluent's latest assignment (to undo a tick's derived assignments)."""
        h = self._histories[key]
        h.times.pop()
        h.values.pop()
        if not h.times:
            del self._histories[key]

    def table(self) -> dict[Any, _History]:
        """The histories by runtime key; the engine reads it directly in its hot path."""
        return self._histories

    def history(self, key: Any) -> _History | None:
        """The fluent's history, or ``None`` if it was never assigned."""
        return self._histories.get(key)

    def keys(self) -> list[Any]:
        """Every fluent ever assigned, in the order first assigned."""
        return list(self._histories)

    @staticmethod
    def at_or_before(h: _History, time: int) -> tuple[int, int, int] | None:
        """``val``: the assignments at the latest time ``<= time``, as (time, start, end)."""
        times = h.times
        if times[-1] <= time:
            return _group_ending(times, len(times))
        return _group_ending(times, bisect_right(times, time))

    @staticmethod
    def before(h: _History, time: int) -> tuple[int, int, int] | None:
        """``was``: the assignments at the latest time ``< time``, as (time, start, end)."""
        times = h.times
        if times[-1] < time:
            return _group_ending(times, len(times))
        return _group_ending(times, bisect_left(times, time))

    @staticmethod
    def exactly(h: _History, time: int) -> tuple[int, int, int] | None:
        """``assign``: the assignments at ``time`` itself, as (time, start, end)."""
        times = h.times
        end = bisect_right(times, time)
        if end == 0 or times[end - 1] != time:
            return None
        return _group_ending(times, end)

    # -- the public interface, on Python values ------------------------------

    def latest(self, fluent: object) -> object | None:
        """The value last assigned to ``fluent``, or ``None`` if it never was."""
        h = self._histories.get(from_python(fluent))
        return None if h is None else to_python(h.values[-1])

    def latest_time(self, fluent: object) -> int | None:
        """When ``fluent`` was last assigned, or ``None`` if it never was."""
        h = self._histories.get(from_python(fluent))
        return None if h is None else h.times[-1]

    def val(self, fluent: object, time: int) -> list[object]:
        """The values ``V`` for which ``val(fluent, V, time)`` holds, in assignment order."""
        return self._values(fluent, time, self.at_or_before)[1]

    def was(self, fluent: object, time: int) -> tuple[int, list[object]] | None:
        """``(T1, values)`` for which ``was(fluent, V, T1, time)`` holds, or ``None``."""
        t, values = self._values(fluent, time, self.before)
        return None if t is None else (t, values)

    def assigned(self, fluent: object, time: int) -> list[object]:
        """The values assigned to ``fluent`` at exactly ``time``."""
        return self._values(fluent, time, self.exactly)[1]

    def assignments(self, fluent: object) -> list[tuple[int, object]]:
        """The fluent's whole history as ``(time, value)`` pairs."""
        h = self._histories.get(from_python(fluent))
        if h is None:
            return []
        return [(t, to_python(v)) for t, v in zip(h.times, h.values, strict=True)]

    def fluents(self) -> list[object]:
        """The names of every fluent ever assigned, in the order first assigned."""
        return [to_python(k) for k in self._histories]

    def __contains__(self, fluent: object) -> bool:
        """Whether ``fluent`` has ever been assigned."""
        return from_python(fluent) in self._histories

    def __repr__(self) -> str:
        """Each fluent with its latest value."""
        items = ", ".join(
            f"{to_python(k)}={to_python(h.values[-1])!r}@{h.times[-1]}" for k, h in self._histories.items()
        )
        return f"FluentStore({items})"

    def _values(self, fluent: object, time: int, find: Any) -> tuple[int | None, list[object]]:
        h = self._histories.get(from_python(fluent))
        group = None if h is None else find(h, time)
        if group is None:
            return None, []
        t, start, end = group
        return t, [to_python(v) for v in h.values[start:end]]  # type: ignore[union-attr]
