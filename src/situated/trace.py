"""Traces: functions from ticks to values, as the book defines percept and command traces."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Final, Generic, TypeVar, overload

__all__ = ["FIRST_TICK", "Trace"]

V = TypeVar("V")

#: The first tick of every run. Time 0 is the initial belief state (the seed's
#: ``assign(..., 0)``); the first percept arrives at tick 1 (the seed's ``arrived(1)``).
FIRST_TICK: Final = 1


class Trace(Mapping[int, V], Generic[V]):
    """A map from ticks to values, recorded at a regular period.

    Tick ``start + k * period`` holds ``data[k]``. A layer that runs every
    fifth base tick has a trace with period 5: its ticks are the ones it ran.
    """

    __slots__ = ("data", "period", "start")

    def __init__(self, values: Sequence[V] = (), *, start: int = FIRST_TICK, period: int = 1) -> None:
        """Wrap ``values`` (copied into a list the trace owns) as ticks from ``start``."""
        if period < 1:
            raise ValueError(f"a trace's period must be a positive number of ticks, got {period}")
        self.data: list[V] = list(values)
        self.start = start
        self.period = period

    def append(self, value: V) -> None:
        """Record the value at the next tick of this trace."""
        self.data.append(value)

    @property
    def ticks(self) -> range:
        """The ticks this trace has values for, in order."""
        return range(self.start, self.start + len(self.data) * self.period, self.period)

    def __getitem__(self, tick: int) -> V:
        """The value at ``tick``; ``KeyError`` if the trace has none there."""
        k, r = divmod(tick - self.start, self.period)
        if r or not 0 <= k < len(self.data):
            raise KeyError(tick)
        return self.data[k]

    def __iter__(self) -> Iterator[int]:
        """Iterate over the ticks."""
        return iter(self.ticks)

    def __len__(self) -> int:
        """Number of ticks recorded."""
        return len(self.data)

    @overload
    def upto(self, tick: int) -> Trace[V]: ...
    @overload
    def upto(self, tick: None) -> Trace[V]: ...
    def upto(self, tick: int | None) -> Trace[V]:
        """The prefix of this trace at ticks ``<= tick`` (all of it for ``None``)."""
        if tick is None:
            return Trace(self.data, start=self.start, period=self.period)
        n = max(0, (tick - self.start) // self.period + 1)
        return Trace(self.data[:n], start=self.start, period=self.period)

    def __eq__(self, other: object) -> bool:
        """Traces are equal when they map the same ticks to equal values."""
        if isinstance(other, Trace):
            return (
                self.data == other.data
                and (not self.data or self.start == other.start)
                and (len(self.data) < 2 or self.period == other.period)
            )
        return super().__eq__(other)

    __hash__ = None  # type: ignore[assignment]  # mutable, like a list

    def __repr__(self) -> str:
        """Show the first few ticks."""
        head = ", ".join(f"{t}: {v!r}" for t, v in zip(self.ticks[:3], self.data[:3], strict=False))
        more = ", ..." if len(self.data) > 3 else ""
        return f"Trace({{{head}{more}}}, period={self.period})"
