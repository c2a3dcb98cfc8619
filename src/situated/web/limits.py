"""How much the pages may ask of the server, so that one page cannot slow the others.

Every page's messages are paid for from its own :class:`Allowance`, a token
bucket of *units*: each message costs one unit, plus one for every millisecond
of the server's time it took to carry out (a timeline of many rows, a long
step, a reset that builds rule layers again). The bucket refills at
:attr:`Limits.rate` units a second up to :attr:`Limits.burst`. A message that
arrives while the bucket holds less than one unit is held until it holds one,
and the page's connection is not read meanwhile: its further messages wait in
its own socket, where they cost the server nothing, and a page sending faster
than its allowance gets its answers late instead of slowing everyone. A page
whose messages were held for :attr:`Limits.patience` seconds in all, its
bucket never full in between, is disconnected with the reason. The world a
page edits is capped in walls and locations too, since every wall is in every
page's frames.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Allowance", "Limits"]


@dataclass(frozen=True, slots=True)
class Limits:
    """What the pages may ask of one server; the defaults are ``situated serve``'s."""

    pages: int = 32
    """Most pages watching at once; more are turned away with the reason."""
    rate: float = 100.0
    """Units a page's allowance grows by each second."""
    burst: float = 500.0
    """Most units a page's allowance holds: what it may spend at once after a quiet spell."""
    units_per_cpu_second: float = 1000.0
    """Units charged per second of the server's time a message took (0: messages cost one unit each)."""
    patience: float = 10.0
    """Seconds a page's messages may be held in all, its bucket never full in between, before it is
    disconnected: a page that keeps flooding has a message let through as each unit comes back,
    and only one that stopped long enough for the bucket to fill has stopped."""
    walls: int = 500
    """Most walls the world may have for a page to add another."""
    locations: int = 200
    """Most locations the world may have for a page to add another."""

    def __post_init__(self) -> None:
        """Reject limits that would let nothing through, or everything."""
        if self.pages < 1 or not self.patience > 0 or self.walls < 0 or self.locations < 0:
            raise ValueError(f"limits must be positive: {self}")
        if not (self.rate >= 0 and self.burst >= 1 and self.units_per_cpu_second >= 0):
            raise ValueError(f"limits must be non-negative, with a burst of at least one unit: {self}")


# A token bucket is a dozen lines here. The libraries for it (aiolimiter, pyrate-limiter) charge
# a cost known before the work, and keep their state in backends or threads; here a message's
# cost is known only once it was carried out, and the bucket may go into debt for it.
class Allowance:
    """One page's token bucket, in units (see the module's docstring)."""

    def __init__(
        self,
        limits: Limits,
        *,
        clock: Callable[[], float] = time.monotonic,
        work_clock: Callable[[], float] = time.thread_time,
    ) -> None:
        """A full bucket; ``clock`` refills it, ``work_clock`` measures the server's time for a message."""
        self.limits = limits
        self.units = limits.burst
        self._clock = clock
        self._work_clock = work_clock
        self._last = clock()
        self._started = 0.0
        self.full = True
        """Whether the bucket was full when last asked: the page had kept within its allowance."""

    def _refill(self) -> None:
        now = self._clock()
        self.units = min(self.limits.burst, self.units + (now - self._last) * self.limits.rate)
        self._last = now
        self.full = self.units >= self.limits.burst

    def delay(self) -> float:
        """Seconds until the bucket holds a unit again: 0 if it does now, infinity if it never will."""
        self._refill()
        if self.units >= 1:
            return 0.0
        return (1 - self.units) / self.limits.rate if self.limits.rate > 0 else math.inf

    def admit(self) -> bool:
        """Whether the page may send a message now; if so, its cost is charged by :meth:`done`."""
        self._refill()
        if self.units < 1:
            return False
        self._started = self._work_clock()
        return True

    def done(self) -> None:
        """Charge the message admitted last: one unit and its share of the server's time.

        The bucket may go into debt, down to minus a burst, for a message that took long.
        """
        work = max(0.0, self._work_clock() - self._started)
        cost = 1.0 + work * self.limits.units_per_cpu_second
        self.units = max(-self.limits.burst, self.units - cost)
