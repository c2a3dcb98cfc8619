"""The runner: steps a hierarchy of layers on a body and records the traces between them.

By default a runner keeps every trace it records (``runner.boundaries``), which
is what a notebook wants. A long run keeps only what its outputs need: it
hands the traces to *recorders* (a file writer, a summary, a plot's path) a
chunk of ticks at a time, and keeps none of them, or only the latest ticks.
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, Final, Generic, Protocol, TypeVar

from mypy_extensions import mypyc_attr

from situated._pickling import rebuilt_by_init
from situated.body import Body, VirtualBody, name_of, period_of
from situated.layer import Layer, check_latency
from situated.trace import FIRST_TICK, Trace

__all__ = [
    "CHUNK_TICKS",
    "Boundary",
    "Recorder",
    "RunResult",
    "Runner",
    "StopReason",
    "belief_value",
    "levels_of",
]

R = TypeVar("R")

#: The most ticks a runner with recorders (or a bounded ``keep``) runs before it hands them over.
#: Big enough that handing over costs little per tick, small enough that a chunk of the delivery
#: robot's traces (under a megabyte) stays in the processor's cache while it is written.
CHUNK_TICKS: Final = 1 << 12


class StopReason(Enum):
    """Why :meth:`Runner.run` returned."""

    UNTIL = "until"
    """The stop condition held for the top layer's report."""
    TICK_LIMIT = "tick-limit"
    """The requested number of ticks ran."""


@dataclass(frozen=True)
class Boundary:
    """The traces across one boundary: what went up, and what came down.

    ``lower`` perceives for ``upper``; the ticks are those at which ``upper``
    ran. ``commands`` is ``None`` for the boundary above the top layer.
    """

    lower: str
    upper: str
    percepts: Trace[Any]
    commands: Trace[Any] | None
    beliefs: Trace[Any] | None = None
    """``lower``'s belief state after each of its ticks, when the runner traces beliefs; else ``None``.

    Its period is ``lower``'s own. A state that changes in place (a rule
    layer's) is kept as the value it had at that tick (:func:`belief_value`).
    """


class Recorder(Protocol):
    """Where a runner sends its traces as it makes them: a file writer, a summary, a plot's path."""

    def record(self, ticks: range, boundaries: tuple[Boundary, ...], /) -> None:
        """Take the traces of ``ticks``, the base ticks run since the last call, in order.

        ``boundaries`` are the runner's, bottom first, with traces that hold
        only the values recorded at ``ticks``.
        """


@mypyc_attr(native_class=False)  # generic dataclasses cannot be native classes
@dataclass(frozen=True)
class RunResult(Generic[R]):
    """How a call to :meth:`Runner.run` ended."""

    ticks: int
    """Ticks run by this call."""
    last_tick: int
    """The runner's clock after the call."""
    reason: StopReason
    report: R | None
    """The top layer's latest report to the runner."""


def belief_value(state: object) -> object:
    """A belief state that changes in place, as a value that stays as it is now.

    A state that describes itself (a rule layer's :class:`~situated.rules.layer.RuleBelief`:
    fluent to the text of its latest value) is kept as a copy of that
    description; anything else as a deep copy.
    """
    describe = getattr(state, "describe", None)
    if callable(describe):
        return dict(describe())
    return copy.deepcopy(state)


def levels_of(
    top: VirtualBody[Any, Any],
) -> tuple[Body[Any, Any], tuple[Layer[Any, Any, Any, Any, Any], ...]]:
    """The body at the bottom of ``top`` and the layers above it, bottom first."""
    layers: list[Layer[Any, Any, Any, Any, Any]] = []
    node: VirtualBody[Any, Any] = top
    while isinstance(node, Layer):
        layers.append(node)
        node = node.below
    if not isinstance(node, Body):
        raise TypeError(f"the bottom of a hierarchy must be a Body, got {node!r}")
    layers.reverse()
    return node, tuple(layers)


class Runner(Generic[R]):
    """Steps a hierarchy tick by tick, deterministically, recording every boundary.

    ``R`` is the type of the top layer's report (its percept for the runner).
    ``command`` is the command the runner gives the top layer every tick.
    Each layer's ``latency`` is read here, when the runner is built.

    What is recorded goes to ``runner.boundaries``, and to each of
    ``recorders`` a chunk of at most ``chunk`` ticks at a time; when
    :meth:`run` returns, every recorder has had every tick run. ``keep``
    bounds what ``runner.boundaries`` holds: ``None`` (the default) keeps
    every tick, ``0`` none, and ``k`` at least the latest ``k`` ticks (trimmed
    in steps, so up to ``max(1024, k // 8)`` more). ``record=False`` records
    nothing at all, for speed; it takes no recorders. ``trace_beliefs=True``
    also records each layer's belief state after each of its ticks
    (:attr:`beliefs`, and each boundary's ``beliefs``), kept and handed over
    as the other traces are. Like the latencies, these are read when the
    runner is built.
    """

    def __init__(  # noqa: PLR0913 - the options are keyword-only
        self,
        top: VirtualBody[R, Any],
        *,
        record: bool = True,
        command: object = None,
        keep: int | None = None,
        recorders: tuple[Recorder, ...] | list[Recorder] = (),
        chunk: int = CHUNK_TICKS,
        trace_beliefs: bool = False,
    ) -> None:
        """Prepare to run ``top`` from tick 1."""
        if keep is not None and keep < 0:
            raise ValueError(f"keep must be a non-negative number of ticks or None, got {keep}")
        if chunk < 1:
            raise ValueError(f"chunk must be a positive number of ticks, got {chunk}")
        if recorders and not record:
            raise ValueError("a runner that does not record (record=False) has nothing for recorders")
        if trace_beliefs and not record:
            raise ValueError("a runner that does not record (record=False) cannot trace beliefs")
        self.top = top
        self.record = record
        self.command = command
        self.keep = keep
        self.recorders = tuple(recorders)
        self.chunk = chunk
        self.trace_beliefs = trace_beliefs
        # Recording in chunks costs a few calls a chunk; a runner that keeps everything for
        # nobody else runs its loop straight through.
        self._chunked = record and (keep is not None or bool(self.recorders))
        # Values are dropped from the front of the lists in steps, which moves what stays once a
        # step instead of at every tick; keeping nothing moves nothing.
        self._trim_slack = max(1024, keep // 8) if keep else 0
        self.body, self.layers = levels_of(top)
        levels = (self.body, *self.layers)
        # Read once, through Python's lookup (situated.body.name_of says why).
        self._names = tuple(name_of(level) for level in levels)
        periods = tuple(period_of(level) for level in levels)
        for i in range(1, len(levels)):
            if periods[i] % periods[i - 1]:
                raise ValueError(
                    f"layer {self._names[i]!r} runs every {periods[i]} ticks, which is not a"
                    f" multiple of the {periods[i - 1]} of {self._names[i - 1]!r} below it"
                )
        for name, layer in zip(self._names[1:], self.layers, strict=True):
            try:
                check_latency(layer.latency)
            except ValueError as err:
                raise ValueError(f"layer {name!r}: {err}") from None
        self._periods = periods
        self._latencies = tuple(layer.latency for layer in self.layers)
        # A state that changes in place is recorded as its value at the tick, not as the store itself.
        self._mutable = tuple(bool(layer.mutable_state) for layer in self.layers)
        self._delayed = any(self._latencies)
        self._cycle = periods[-1] if self.layers else 1
        # How many layers (counted from the bottom) run at each phase of the cycle.
        self._running = tuple(
            sum(1 for period in periods[1:] if phase % period == 0) for phase in range(self._cycle)
        )
        # As in Gymnasium, a layer's state is made at reset, not when the layer is built: a new
        # runner starts every layer from its initial state, and leaves the body where it is.
        for layer in self.layers:
            layer.state = layer.initial_state()
        self.reset(reset_hierarchy=False)

    def reset(self, *, reset_hierarchy: bool = True) -> None:
        """Rewind the clock to tick 0, clear the traces, and reset the body and layers."""
        if reset_hierarchy:
            self.body.reset()
            for layer in self.layers:
                layer.state = layer.initial_state()
        n = len(self.layers)
        self.tick = FIRST_TICK - 1
        self._handed = self.tick  # the last tick the recorders have had
        self.report: R | None = None
        self._inbox: list[Any] = [None] * (n + 1)
        self._seen: list[Any] = [None] * n
        self._held: list[Any] = [
            *(layer.initial_command() if layer.latency else None for layer in self.layers),
            self.command,
        ]
        # Per layer, the commands decided but not yet in effect: (tick they take effect, command).
        self._queues: tuple[deque[tuple[int, Any]], ...] = tuple(deque() for _ in self.layers)
        names, periods = self._names, self._periods
        self.boundaries = tuple(
            Boundary(
                names[i],
                names[i + 1] if i < n else "runner",
                Trace(period=periods[i + 1] if i < n else self._cycle),
                Trace(period=periods[i + 1]) if i < n else None,
                Trace(period=periods[i]) if i and self.trace_beliefs else None,
            )
            for i in range(n + 1)
        )

    @property
    def beliefs(self) -> tuple[Trace[Any], ...]:
        """Each layer's belief states, bottom layer first (with ``trace_beliefs=True``; else empty)."""
        return tuple(b.beliefs for b in self.boundaries if b.beliefs is not None)

    def boundary(self, lower: str) -> Boundary:
        """The boundary above the level called ``lower``."""
        for b in self.boundaries:
            if b.lower == lower:
                return b
        raise KeyError(lower)

    def step(self) -> R | None:
        """Run one base tick and return the top layer's latest report."""
        self.run(1)
        return self.report

    def run(self, max_ticks: int, until: Callable[[R], bool] | None = None) -> RunResult[R]:
        """Run up to ``max_ticks`` ticks, stopping early after a tick at which ``until(report)`` holds."""
        if max_ticks < 0:
            raise ValueError(f"max_ticks must not be negative, got {max_ticks}")
        if not self._chunked:
            return self._run(max_ticks, until)
        done = 0
        reason = StopReason.TICK_LIMIT
        while done < max_ticks:
            room = self.chunk - (self.tick - self._handed)
            result = self._run(min(max_ticks - done, room), until)
            done += result.ticks
            reason = result.reason
            if reason is StopReason.UNTIL:
                break
            if self.tick - self._handed >= self.chunk:
                self._hand_over()
        self._hand_over()
        return RunResult(done, self.tick, reason, self.report)

    def _hand_over(self) -> None:
        """Give the recorders the ticks since the last hand-over, then forget what ``keep`` lets go."""
        last = self.tick
        if last == self._handed:
            return
        ticks = range(self._handed + 1, last + 1)
        if self.recorders:
            since = self._handed
            chunk = tuple(
                Boundary(
                    b.lower,
                    b.upper,
                    _after(b.percepts, since),
                    _after_or_none(b.commands, since),
                    _after_or_none(b.beliefs, since),
                )
                for b in self.boundaries
            )
            for recorder in self.recorders:
                recorder.record(ticks, chunk)
        self._handed = last
        keep = self.keep
        if keep is not None:
            for b in self.boundaries:
                _forget(b.percepts, last - keep, self._trim_slack)
                if b.commands is not None:
                    _forget(b.commands, last - keep, self._trim_slack)
                if b.beliefs is not None:
                    _forget(b.beliefs, last - keep, self._trim_slack)

    def _run(self, max_ticks: int, until: Callable[[R], bool] | None) -> RunResult[R]:  # noqa: C901, PLR0912, PLR0915 - one tick loop, inlined
        """Run up to ``max_ticks`` ticks, recording into ``self.boundaries``.

        Compiled (docs/speed.md), its calls to the body and layers are C calls.
        """
        body = self.body
        layers = list(self.layers)
        levels: list[VirtualBody[Any, Any]] = [body, *layers]
        n_layers = len(layers)
        inbox, seen, held = self._inbox, self._seen, self._held
        running, cycle = self._running, self._cycle
        staggered = cycle > 1  # only then does a layer skip ticks, and percepts wait in its inbox
        delayed, latencies, queues = self._delayed, self._latencies, self._queues
        record = self.record
        pts = [b.percepts.data for b in self.boundaries]
        cts = [b.commands.data for b in self.boundaries if b.commands is not None]
        # Boundaries handed in from outside (a viewer's, after stepping back) may have no belief traces.
        bts = [b.beliefs.data for b in self.boundaries[1:] if b.beliefs is not None]
        beliefs = self.trace_beliefs and len(bts) == n_layers
        mutable = self._mutable
        report = self.report
        t = self.tick
        done = 0
        reason = StopReason.TICK_LIMIT
        phase = (t + 1 - FIRST_TICK) % cycle  # of the next tick in the top layer's cycle
        while done < max_ticks:
            t += 1
            done += 1
            n = running[phase]
            phase += 1
            if phase == cycle:
                phase = 0
            p: Any = body.sense()
            # Percepts flow up through the layers that run at this tick; what a slower layer has
            # not seen yet waits in its inbox, merged.
            if staggered:
                for i in range(n):
                    waiting = inbox[i]
                    if waiting is not None:
                        p = levels[i].merge(waiting, p)
                        inbox[i] = None
                    seen[i] = p
                    layer = layers[i]
                    p = layer.perceive(layer.state, p)
            else:
                for i in range(n):
                    seen[i] = p
                    layer = layers[i]
                    p = layer.perceive(layer.state, p)
            if n < n_layers:
                waiting = inbox[n]
                inbox[n] = p if waiting is None else levels[n].merge(waiting, p)
            else:
                report = p
            # Commands flow down; a layer that does not run keeps its last command. With latencies,
            # commands decided `latency` ticks ago take effect now; the rest wait in the queue, and
            # what was in effect holds meanwhile.
            c = held[n]
            if delayed:
                for q, i in zip(queues, range(n_layers), strict=True):
                    while q and q[0][0] <= t:
                        held[i] = q.popleft()[1]
                c = held[n]  # the command from above may have just taken effect
                for i in range(n - 1, -1, -1):
                    layer = layers[i]
                    c, layer.state = layer.step(layer.state, seen[i], c)
                    if latencies[i]:
                        queues[i].append((t + latencies[i], c))
                        c = held[i]
                    else:
                        held[i] = c
            else:
                for i in range(n - 1, -1, -1):
                    layer = layers[i]
                    c, layer.state = layer.step(layer.state, seen[i], c)
                    held[i] = c
            body.act(held[0])
            if record:
                for i in range(n):
                    pts[i].append(seen[i])
                    cts[i].append(held[i])
                if n == n_layers:
                    pts[n].append(report)
                if beliefs:
                    for i in range(n):
                        state = layers[i].state
                        bts[i].append(belief_value(state) if mutable[i] else state)
            if until is not None and report is not None and until(report):
                reason = StopReason.UNTIL
                break
        self.tick = t
        self.report = report
        return RunResult(done, t, reason, report)


def _after(trace: Trace[Any], tick: int) -> Trace[Any]:
    """A new trace of the values ``trace`` recorded after ``tick``."""
    k = min(len(trace.data), max(0, (tick - trace.start) // trace.period + 1))
    out: Trace[Any] = Trace(start=trace.start + k * trace.period, period=trace.period)
    out.data = trace.data[k:]
    return out


def _after_or_none(trace: Trace[Any] | None, tick: int) -> Trace[Any] | None:
    return None if trace is None else _after(trace, tick)


def _forget(trace: Trace[Any], tick: int, slack: int) -> None:
    """Drop the values ``trace`` recorded at ticks up to ``tick``, once there are more than ``slack``.

    The list stays the same one, and dropping in steps keeps the cost of
    moving it negligible when a runner is stepped a tick at a time.
    """
    k = min(len(trace.data), max(0, (tick - trace.start) // trace.period + 1))
    if k > slack // trace.period:
        del trace.data[:k]
        trace.start += k * trace.period


# Compiled, these values can be pickled and copied only through __init__ (situated._pickling).
rebuilt_by_init(Boundary)
