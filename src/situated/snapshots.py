"""Snapshots of a running hierarchy, to go back to an earlier tick and simulate forward again.

The engines are deterministic: a copy of a runner (with its body, layers and
world) taken at tick ``s`` and run to tick ``t`` is exactly the runner that
was at ``t``. :class:`Snapshots` keeps a bounded number of such copies,
pickled, spread over the run: when it is full it keeps every other one and
takes them half as often, so it always reaches back to the first, and
memory stays bounded however long the run.

A snapshot leaves out the traces (:func:`runner_state`): they are the bulk
of a long run, and the live ones already hold them.
"""

from __future__ import annotations

import copyreg
import gc
import io
import pickle
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final

from situated.runner import Runner

__all__ = ["DEFAULT_CAPACITY", "DEFAULT_SPACING", "Snapshot", "Snapshots", "dump", "load"]

#: The most snapshots kept (each is a few kilobytes for the delivery robot).
DEFAULT_CAPACITY: Final = 64
#: Ticks between snapshots at first; doubled each time the snapshots are thinned.
DEFAULT_SPACING: Final = 5000


def _proxy(mapping: dict[Any, Any]) -> MappingProxyType[Any, Any]:
    return MappingProxyType(mapping)


def _reduce_proxy(proxy: MappingProxyType[Any, Any]) -> tuple[Any, ...]:
    """A read-only view pickled as a view of its dict, which is pickled with the rest (and shared)."""
    referents = gc.get_referents(proxy)
    if len(referents) != 1 or not isinstance(referents[0], dict):  # pragma: no cover - CPython's proxies
        raise pickle.PicklingError("a mappingproxy of something other than a dict")
    return (_proxy, (referents[0],))


class _Pickler(pickle.Pickler):
    """Pickles read-only views too (a layer's live view of the world's locations), as views of their dict.

    :class:`types.MappingProxyType` cannot be pickled; the dict it shows is
    found with :func:`gc.get_referents` (a proxy refers to its mapping only).
    The pickler's own ``dispatch_table`` says so, without a Python call per
    object pickled, and without changing how anything else pickles.
    """

    def __init__(self, file: io.BytesIO) -> None:
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        table = copyreg.dispatch_table.copy()
        table[MappingProxyType] = _reduce_proxy
        self.dispatch_table = table


def dump(value: object) -> bytes:
    """``value`` pickled, with the cyclic garbage collector paused.

    Pickling makes many short-lived containers and no cycles; the passes they
    would trigger walk every object the process holds (a live run's traces),
    which cost more than the pickling itself.
    """
    was_on = gc.isenabled()
    gc.disable()
    try:
        buffer = io.BytesIO()
        _Pickler(buffer).dump(value)
        return buffer.getvalue()
    finally:
        if was_on:
            gc.enable()


def load(data: bytes) -> Any:
    """A new copy of what :func:`dump` pickled (only ever bytes this process made)."""
    return pickle.loads(data)  # noqa: S301 - snapshots are made by this process, never read from outside


#: A runner's clock and what is in flight between its levels: what :func:`runner_state` copies.
_IN_FLIGHT: Final = ("tick", "_handed", "report", "_inbox", "_seen", "_held", "_queues")


def runner_state(runner: Runner[Any]) -> tuple[Any, ...]:
    """What :func:`rebuilt_runner` needs to make ``runner`` again: its hierarchy, states, clock and options.

    A runner itself is not pickled: compiled, it can be rebuilt only through its
    ``__init__``, which starts every layer from its initial state; so the
    layers' states and what is in flight are kept beside the hierarchy.
    """
    return (
        runner.top,
        [layer.state for layer in runner.layers],
        [getattr(runner, name) for name in _IN_FLIGHT],
        (runner.record, runner.command, runner.keep, runner.chunk),
    )


def rebuilt_runner(state: tuple[Any, ...]) -> Runner[Any]:
    """A runner on the (copied) hierarchy of :func:`runner_state`, at its tick, with its traces empty."""
    top, states, in_flight, (record, command, keep, chunk) = state
    runner: Runner[Any] = Runner(top, record=record, command=command, keep=keep, chunk=chunk)
    for layer, layer_state in zip(runner.layers, states, strict=True):
        layer.state = layer_state
    for name, value in zip(_IN_FLIGHT, in_flight, strict=True):
        setattr(runner, name, value)
    return runner


@dataclass(frozen=True, slots=True)
class Snapshot:
    """The state at the end of ``tick``, and ``mark``: a number the owner attaches (its edits so far)."""

    tick: int
    data: bytes
    mark: int


class Snapshots:
    """At most ``capacity`` snapshots, ``spacing`` ticks apart or more, thinned to reach back to the first."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY, spacing: int = DEFAULT_SPACING) -> None:
        """Keep nothing yet."""
        if capacity < 2 or spacing < 1:
            raise ValueError("snapshots need a capacity of at least 2 and a spacing of at least 1 tick")
        self.capacity = capacity
        self.spacing = spacing
        self._kept: list[Snapshot] = []

    def __len__(self) -> int:
        """How many snapshots are kept."""
        return len(self._kept)

    @property
    def first_tick(self) -> int | None:
        """The earliest tick one can go back to, or ``None`` with no snapshot."""
        return self._kept[0].tick if self._kept else None

    @property
    def ticks(self) -> list[int]:
        """The ticks of the snapshots kept, in order."""
        return [s.tick for s in self._kept]

    def due(self, tick: int) -> bool:
        """Whether a snapshot at ``tick`` should be taken."""
        return not self._kept or tick - self._kept[-1].tick >= self.spacing

    def next_due(self) -> int:
        """The first tick at which a snapshot is due (after the latest one)."""
        return self._kept[-1].tick + self.spacing if self._kept else 0

    def add(self, tick: int, data: bytes, mark: int = 0) -> None:
        """Keep a snapshot at ``tick`` (after every one kept); thin them when there are too many."""
        if self._kept and tick <= self._kept[-1].tick:
            raise ValueError(f"a snapshot at tick {tick} is not after the latest, at {self._kept[-1].tick}")
        self._kept.append(Snapshot(tick, data, mark))
        if len(self._kept) > self.capacity:
            self._kept = [self._kept[0], *self._kept[2::2]]  # the first stays: one can always go back to it
            self.spacing *= 2

    def at_or_before(self, tick: int) -> Snapshot | None:
        """The latest snapshot at or before ``tick``."""
        found = None
        for s in self._kept:
            if s.tick > tick:
                break
            found = s
        return found

    def drop_after(self, tick: int) -> None:
        """Forget the snapshots after ``tick`` (the run is going another way from there)."""
        self._kept = [s for s in self._kept if s.tick <= tick]

    def drop_before(self, tick: int) -> None:
        """Forget the snapshots before ``tick`` (what is needed to go back to them is gone)."""
        self._kept = [s for s in self._kept if s.tick >= tick]

    def drop_marked_before(self, mark: int) -> None:
        """Forget the snapshots whose mark is below ``mark`` (what they need to go forward is gone)."""
        self._kept = [s for s in self._kept if s.mark >= mark]

    def clear(self) -> None:
        """Forget every snapshot, and start again at the first spacing."""
        self._kept.clear()
