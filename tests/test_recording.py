"""What a runner keeps, and what it hands its recorders: every tick once, in order, in bounded memory."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Boundary, Runner
from toys import Counter, EventCounter, Threshold


class Collect:
    """A recorder that keeps what it is given, and how much the runner held each time."""

    def __init__(self, runner: list[Runner[Any]] | None = None) -> None:
        self.chunks: list[tuple[range, tuple[Boundary, ...]]] = []
        self.runner = runner
        self.held: list[int] = []

    def record(self, ticks: range, boundaries: tuple[Boundary, ...], /) -> None:
        self.chunks.append((ticks, boundaries))
        if self.runner:
            self.held.append(retained(self.runner[0]))

    def traces(self) -> list[tuple[list[Any], list[Any] | None]]:
        """Each boundary's values over all chunks, joined."""
        out: list[tuple[list[Any], list[Any] | None]] = []
        for i in range(len(self.chunks[0][1])):
            percepts = [v for _, bs in self.chunks for v in bs[i].percepts.data]
            has_commands = self.chunks[0][1][i].commands is not None
            commands = [v for _, bs in self.chunks for v in bs[i].commands.data] if has_commands else None
            out.append((percepts, commands))
        return out


def retained(runner: Runner[Any]) -> int:
    """How many values the runner's traces hold."""
    return sum(
        len(b.percepts) + (len(b.commands) if b.commands is not None else 0) for b in runner.boundaries
    )


def full_traces(runner: Runner[Any]) -> list[tuple[list[Any], list[Any] | None]]:
    return [(b.percepts.data, None if b.commands is None else b.commands.data) for b in runner.boundaries]


def build(periods: tuple[int, int], latency: int, **options: Any) -> Runner[Any]:
    """Three levels: the middle every periods[0] ticks; the top slower, its commands latency ticks late."""
    top = EventCounter(Threshold(Counter(), period=periods[0]), period=periods[0] * periods[1])
    top.latency = latency
    return Runner(top, **options)


periods = st.tuples(st.integers(1, 4), st.integers(1, 3))
calls = st.lists(st.integers(0, 60), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None)
@given(periods, st.integers(0, 3), calls, st.integers(1, 40))
def test_recorders_get_every_tick_once_in_order(ps, latency, runs, chunk):
    """Across run calls and chunks, the recorders' traces join up to what a runner keeping all records."""
    whole = build(ps, latency)
    collect = Collect()
    streamed = build(ps, latency, keep=0, recorders=[collect], chunk=chunk)
    for n in runs:
        whole.run(n)
        streamed.run(n)
        assert streamed.tick == whole.tick
    ticks = [t for r, _ in collect.chunks for t in r]
    assert ticks == list(range(1, whole.tick + 1))
    assert all(len(r) <= chunk for r, _ in collect.chunks)
    if collect.chunks:
        assert collect.traces() == full_traces(whole)
    for (
        _,
        bs,
    ) in collect.chunks:  # each chunk's traces sit at the ticks they were recorded at
        for b, w in zip(bs, whole.boundaries, strict=True):
            assert all(w.percepts[t] == v for t, v in b.percepts.items())


@settings(max_examples=40, deadline=None)
@given(periods, st.integers(0, 2), st.integers(1, 30), st.integers(0, 3000))
def test_a_runner_that_keeps_nothing_holds_at_most_a_chunk(ps, latency, chunk, ticks):
    """With keep=0 the traces never hold more than a chunk's values, however long the run, none after it."""
    holder: list[Runner[Any]] = []
    collect = Collect(holder)
    runner = build(ps, latency, keep=0, recorders=[collect], chunk=chunk)
    holder.append(runner)
    runner.run(ticks)
    per_tick = 2 * len(runner.boundaries) - 1  # at most a percept and a command per boundary a tick
    assert max(collect.held, default=0) <= chunk * per_tick
    assert retained(runner) == 0
    assert runner.tick == ticks


@settings(max_examples=40, deadline=None)
@given(periods, st.integers(0, 5000), st.integers(0, 5000), st.integers(1, 200))
def test_a_bounded_runner_keeps_the_latest_ticks(ps, keep, ticks, step):
    """With keep=k the traces hold at least the latest k ticks, as a full run has them, and boundedly many."""
    whole = build(ps, 0)
    bounded = build(ps, 0, keep=keep)
    for _ in range(0, ticks, step):
        whole.run(step)
        bounded.run(step)
    slack = max(1024, keep // 8)
    for b, w in zip(bounded.boundaries, whole.boundaries, strict=True):
        for kept, full in ((b.percepts, w.percepts), (b.commands, w.commands)):
            if kept is None or full is None:
                continue
            latest = [t for t in full if t > whole.tick - keep]
            assert set(latest) <= set(kept)
            assert all(kept[t] == full[t] for t in kept)
            assert len(kept) * kept.period <= keep + slack + kept.period


def test_nothing_recorded_needs_no_recorders():
    """record=False records nothing, so it refuses recorders; keep and chunk must be sensible."""
    with pytest.raises(ValueError, match="record=False"):
        Runner(EventCounter(Threshold(Counter())), record=False, recorders=[Collect()])
    with pytest.raises(ValueError, match="keep"):
        Runner(EventCounter(Threshold(Counter())), keep=-1)
    with pytest.raises(ValueError, match="chunk"):
        Runner(EventCounter(Threshold(Counter())), chunk=0)
    quiet = Runner(EventCounter(Threshold(Counter())), record=False)
    quiet.run(50)
    assert retained(quiet) == 0


def test_the_default_runner_keeps_every_tick():
    """A runner built as notebooks build it keeps every boundary's whole trace in runner.boundaries."""
    runner = Runner(EventCounter(Threshold(Counter())))
    runner.run(10_000)
    assert [len(b.percepts) for b in runner.boundaries] == [10_000] * 3


def test_stopping_early_hands_over_the_last_ticks():
    """A run stopped by its condition has handed every tick it ran to the recorders."""
    collect = Collect()
    runner = Runner(EventCounter(Threshold(Counter())), keep=0, recorders=[collect], chunk=7)
    result = runner.run(1000, until=lambda seen: seen >= 3)
    assert [t for r, _ in collect.chunks for t in r] == list(range(1, result.last_tick + 1))
    assert collect.chunks[-1][1][-1].percepts.data[-1] == 3


def test_reset_starts_the_recorders_again_from_tick_1():
    """After reset the runner hands over ticks from 1 again, and keeps nothing of the earlier run."""
    collect = Collect()
    runner = Runner(EventCounter(Threshold(Counter())), keep=5, recorders=[collect])
    runner.run(20)
    runner.reset()
    runner.run(3)
    assert collect.chunks[-1][0] == range(1, 4)
    assert [len(b.percepts) for b in runner.boundaries] == [3, 3, 3]
