"""Fluents: each fluent's history of assignments, and the seed's ``val`` and ``was`` on it.

From the seed ("Axiomatizing a Controller"):

- ``assign(Fl, Val, T)``: fluent ``Fl`` is assigned ``Val`` at time ``T``;
- ``was(Fl, Val, T1, T)``: ``Fl`` was assigned ``Val`` at ``T1``, the latest
  time before ``T`` (strictly) that it was assigned;
- ``val(Fl, Val, T)``: ``Fl`` was assigned ``Val`` at ``T``, or ``Val`` was its
  value before ``T``; that is, an assignment at the latest time at or before ``T``.

Two different values assigned to one fluent at the same time both hold, in
the order they were assigned: ``val`` and ``was`` then have two solutions.
The same value assigned twice at one time is stored once. The latest
assignments, and the ones before them, are kept apart as well, so that
``val`` and ``was`` at the current tick take constant time however long the
history is.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from typing import Any

from situated.rules._runtime import from_python, same, to_python

__all__ = ["FluentStore"]


class _History:
    """One fluent's assignments: times never decrease; values are ground runtime terms.

    ``lt`` and ``lv`` are the latest time and the values assigned then;
    ``pt`` and ``pv`` the time before that and its values (``-1`` and ``[]``
    when there is no earlier time).
    """

    __slots__ = ("lt", "lv", "pt", "pv", "times", "values")

    def __init__(self) -> None:
        self.times: list[int] = []
        self.values: list[Any] = []
        self.lt = -1
        self.lv: list[Any] = []
        self.pt = -1
        self.pv: list[Any] = []

    def append(self, time: int, value: Any) -> None:
        if self.times and time == self.lt:
            self.lv.append(value)
        else:
            if self.times:
                self.pt, self.pv = self.lt, self.lv
            self.lt, self.lv = time, [value]
        self.times.append(time)
        self.values.append(value)

    def pop(self) -> None:
        self.times.pop()
        self.values.pop()
        if len(self.lv) > 1:
            self.lv.pop()
            return
        group = _group_ending(self.times, len(self.times))
        self.lt, self.lv = (group[0], self.values[group[1] : group[2]]) if group else (-1, [])
        before = _group_ending(self.times, group[1]) if group else None
        self.pt, self.pv = (before[0], self.values[before[1] : before[2]]) if before else (-1, [])


def _group_ending(times: list[int], end: int) -> tuple[int, int, int] | None:
    """The run of equal times that ends just before index ``end``: (time, start, end)."""
    if end == 0:
        return None
    t = times[end - 1]
    start = bisect_left(times, t, 0, end)
    return t, start, end


def vals(h: _History, time: int) -> list[Any]:
    """``val``: the values assigned at the latest time ``<= time``."""
    if h.lt <= time:
        return h.lv
    group = _group_ending(h.times, bisect_right(h.times, time))
    return [] if group is None else h.values[group[1] : group[2]]


def was(h: _History, time: int) -> tuple[int, list[Any]]:
    """``was``: the latest time ``< time`` and the values assigned then (``(-1, [])`` if none)."""
    if h.lt < time:
        return h.lt, h.lv
    if h.lt == time:
        return h.pt, h.pv
    group = _group_ending(h.times, bisect_left(h.times, time))
    return (-1, []) if group is None else (group[0], h.values[group[1] : group[2]])


def assigned(h: _History, time: int) -> list[Any]:
    """``assign``: the values assigned at ``time`` itself."""
    if h.lt == time:
        return h.lv
    end = bisect_right(h.times, time)
    if end == 0 or h.times[end - 1] != time:
        return []
    group = _group_ending(h.times, end)
    assert group is not None  # noqa: S101 - end > 0
    return h.values[group[1] : group[2]]


class FluentStore:
    """Every fluent's history; the latest value of a fluent is found in constant time.

    Fluent names and values are given as Python values or terms (see
    :func:`situated.rules.terms.to_term`) and come back as Python values.
    """

    __slots__ = ("_histories", "_kept")

    def __init__(self) -> None:
        """An empty store: no fluent has been assigned."""
        self._histories: dict[Any, _History] = {}  # the fluents assigned
        self._kept: dict[Any, _History] = {}  # every history handed out, assigned or not

    def history(self, key: Any) -> _History:
        """Fluent ``key``'s history, for the generated code to read: the same object for good.

        Until the fluent is assigned (or when its assignments are all undone)
        it is empty, and ``val``, ``was`` and ``assign`` find nothing in it.
        """
        h = self._kept.get(key)
        if h is None:
            h = self._kept[key] = self._histories.get(key) or _History()
        return h

    # -- the engine's interface, on runtime terms ----------------------------

    def add(self, key: Any, value: Any, time: int) -> bool:
        """Assign ground ``value`` to fluent ``key`` at ``time``; ``False`` if already so assigned.

        ``time`` must not be before the fluent's latest assignment.
        """
        h = self._histories.get(key)
        if h is None:
            h = self._histories[key] = self._kept.get(key) or _History()
        elif h.lt > time:
            raise ValueError(f"fluent {to_python(key)!r}: time {time} is before {h.lt}")
        elif h.lt == time:
            for v in h.lv:
                if same(v, value):
                    return False
        h.append(time, value)
        return True

    def pop(self, key: Any) -> None:
        """Remove the fluent's latest assignment (to undo a tick's derived assignments)."""
        h = self._histories[key]
        h.pop()
        if not h.times:  # it stays empty in _kept, where the generated code reads it
            del self._histories[key]

    def table(self) -> dict[Any, _History]:
        """The histories by runtime key; the generated code reads it directly."""
        return self._histories

    # -- the public interface, on Python values ------------------------------

    def latest(self, fluent: object) -> object | None:
        """The value last assigned to ``fluent``, or ``None`` if it never was."""
        h = self._histories.get(from_python(fluent))
        return None if h is None else to_python(h.lv[-1])

    def latest_time(self, fluent: object) -> int | None:
        """When ``fluent`` was last assigned, or ``None`` if it never was."""
        h = self._histories.get(from_python(fluent))
        return None if h is None else h.lt

    def val(self, fluent: object, time: int) -> list[object]:
        """The values ``V`` for which ``val(fluent, V, time)`` holds, in assignment order."""
        h = self._histories.get(from_python(fluent))
        return [] if h is None else [to_python(v) for v in vals(h, time)]

    def was(self, fluent: object, time: int) -> tuple[int, list[object]] | None:
        """``(T1, values)`` for which ``was(fluent, V, T1, time)`` holds, or ``None``."""
        h = self._histories.get(from_python(fluent))
        if h is None:
            return None
        t, values = was(h, time)
        return None if not values else (t, [to_python(v) for v in values])

    def assigned(self, fluent: object, time: int) -> list[object]:
        """The values assigned to ``fluent`` at exactly ``time``."""
        h = self._histories.get(from_python(fluent))
        return [] if h is None else [to_python(v) for v in assigned(h, time)]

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
            f"{to_python(k)}={to_python(h.lv[-1])!r}@{h.lt}" for k, h in self._histories.items()
        )
        return f"FluentStore({items})"
