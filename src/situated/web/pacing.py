"""When the session's ticks run: at a set speed those that are due, at full speed in slices.

The loop (:meth:`Pacer.run`) runs in the server's event loop. At a set speed
it runs the ticks that are due; at full speed it runs batches of ticks for a
few milliseconds at a time (:meth:`Pacer.full_speed_slice`) before letting the
server answer its pages.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import math
import time
from collections.abc import Callable

__all__ = ["FIRST_GUESS_TPS", "MAX_BATCH_TICKS", "NORMAL_SPEED", "SLICE_SECONDS", "Pacer"]

#: Speed a session starts at, in ticks per second.
NORMAL_SPEED = 30.0
#: At full speed, how long the loop runs ticks before letting the server answer pages.
SLICE_SECONDS = 0.025
#: Most ticks per call to the runner at full speed; the calls are sized to fill a slice.
MAX_BATCH_TICKS = 20_000
#: Ticks per second assumed before the first full-speed slice has measured the real rate.
FIRST_GUESS_TPS = 5000.0


def _spare_the_collector() -> bool:
    """Collect the young generations, then freeze what survived (the traces' new ticks); whether it did.

    At full speed a tick keeps a new object (its percept, a NamedTuple, which
    the collector tracks for life), and Python's full collections, due each
    time a quarter more objects survive, walk every tick the traces keep:
    slices of 25 ms stretched to 60-120 ms and a quarter of the ticks were
    lost (docs/notebook.md, Speed). Frozen objects are never walked; they are still freed
    by their reference counts, as a trace's old ticks are. Young garbage cycles
    are collected first, so only a cycle among objects already frozen waits
    for :func:`gc.unfreeze`, which the loop calls when full speed ends.
    """
    if not gc.isenabled():
        return False
    gc.collect(1)
    gc.freeze()
    return True


class Pacer:
    """The speed, the rate ticks run at, and the loop that runs them when they are due."""

    def __init__(self, speed: float | None) -> None:
        """Start at ``speed`` ticks per second (``None``: as fast as possible), not yet running."""
        self.speed = speed
        #: Set whenever something happened that the loop should look at (play, an edit, a speed).
        self.changed = asyncio.Event()
        self.ticks_run = 0  # over the server's life, across resets
        self._tps = 0.0  # ticks per second measured over the last second
        self._tps_mark = (time.perf_counter(), 0)
        self._rate = FIRST_GUESS_TPS  # ticks per second at full speed, measured as it runs
        self._frozen = False  # whether the collector was spared since full speed began

    def ticks_per_second(self) -> float:
        """Ticks run per second, measured over about the last second."""
        now = time.perf_counter()
        then, ticks = self._tps_mark
        if now - then >= 1.0:
            self._tps = (self.ticks_run - ticks) / (now - then)
            self._tps_mark = (now, self.ticks_run)
        return self._tps

    def full_speed_slice(self, playing: Callable[[], bool], advance: Callable[[int], int]) -> None:
        """Run ticks for about :data:`SLICE_SECONDS`, in as few calls to ``advance`` as will fill it.

        Each call is sized from the rate the last ones ran at, so the runner's
        unrolled loop does the ticks with no Python in between; a controller
        a hundred times slower still gets slices of the same length.
        """
        clock = time.perf_counter
        start = clock()
        end = start + SLICE_SECONDS
        now = start
        while playing():
            want = min(max(1, int((end - now) * self._rate)), MAX_BATCH_TICKS)
            done = advance(want)
            then, now = now, clock()
            if done == want and now - then > 0.001:
                # Smoothed, so that one call the OS interrupted (it reads as slow) barely shrinks the next.
                self._rate = 0.7 * self._rate + 0.3 * done / (now - then)
            if end - now < 0.1 * SLICE_SECONDS:  # what is left of the slice is not worth another call
                break

    async def run(
        self,
        playing: Callable[[], bool],
        advance: Callable[[int], int],
        full_speed_slice: Callable[[], None],
        notify: Callable[[], None],
    ) -> None:
        """The simulation loop; it runs until cancelled (when the server stops).

        ``advance(k)`` runs up to ``k`` ticks, ``full_speed_slice()`` a slice
        of them, and ``notify()`` marks every page's next frame as due.
        """
        try:
            await self._loop(playing, advance, full_speed_slice, notify)
        finally:
            self._thaw()

    def _thaw(self) -> None:
        """Full speed ended: the collector walks everything again (see :func:`_spare_the_collector`)."""
        if self._frozen:
            gc.unfreeze()
            self._frozen = False

    async def _loop(
        self,
        playing: Callable[[], bool],
        advance: Callable[[int], int],
        full_speed_slice: Callable[[], None],
        notify: Callable[[], None],
    ) -> None:
        loop = asyncio.get_running_loop()
        owed = 0.0
        last = loop.time()
        while True:
            speed = self.speed
            if speed is not None or not playing():
                self._thaw()
            if not playing():
                self.changed.clear()
                await self.changed.wait()
                owed, last = 0.0, loop.time()
                continue
            if speed is None:
                full_speed_slice()
                self._frozen = _spare_the_collector()
                notify()
                await asyncio.sleep(0)
                last = loop.time()
                continue
            now = loop.time()
            owed += (now - last) * speed
            last = now
            due = int(owed)
            if due:
                owed -= due
                most = max(1, math.ceil(speed * SLICE_SECONDS))
                if due > most:  # the machine cannot keep up: run late rather than pile up
                    due, owed = most, 0.0
                advance(due)
                notify()
            wait = min(max((1.0 - owed) / speed, 0.001), 0.05)
            self.changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.changed.wait(), wait)
