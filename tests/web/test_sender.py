"""How the server paces a page's frames: woken by the simulation loop, never held to a timer's extra turns."""

from __future__ import annotations

import asyncio
import contextlib
import gc
import json
import weakref
from typing import Any

import pytest
from starlette.websockets import WebSocketState
from webtools import endless_world, session_for

from situated.web import pacing, server
from situated.web.session import Session, Status

#: Longest wait for something the sender must do, in seconds; only a failing test waits this long.
GIVE_UP = 10.0


class FakeSocket:
    """Records what the sender sends, as parsed messages."""

    application_state = WebSocketState.CONNECTED

    def __init__(self) -> None:
        self.sent: list[dict[str, Any]] = []

    async def send_text(self, text: str) -> None:
        self.sent.append(json.loads(text))

    def frames(self) -> list[dict[str, Any]]:
        return [m for m in self.sent if m["type"] == "frame"]


async def until(holds: Any) -> None:
    """Let the loop run until ``holds()``; fail after :data:`GIVE_UP` seconds."""

    async def poll() -> None:
        while not holds():  # noqa: ASYNC110 - the condition is the server's doing, with no event to wait on
            await asyncio.sleep(0.001)

    await asyncio.wait_for(poll(), GIVE_UP)


def endless(speed: float | None) -> Session:
    """A session whose robot heads for a location it circles forever."""
    return session_for(endless_world(), speed=speed)


def test_at_full_speed_a_frame_goes_out_after_each_slice_once_its_interval_passed(monkeypatch):
    """With an interval shorter than a slice, every slice is followed by a frame.

    A sender that paced itself with ``asyncio.sleep`` needed a timer's two turns of the loop,
    each after another slice, and sent a frame only every other slice.
    """
    monkeypatch.setattr(server, "MAX_FPS_FULL_SPEED", 1000.0)  # 1 ms: shorter than any slice
    monkeypatch.setattr(pacing, "SLICE_SECONDS", 0.005)
    s = endless(None)
    slices = 0
    run_slice = s._full_speed_slice

    def counted() -> None:
        nonlocal slices
        slices += 1
        run_slice()

    monkeypatch.setattr(s, "_full_speed_slice", counted)
    socket = FakeSocket()

    async def watch() -> tuple[int, int]:
        watcher = s.attach()
        sender = asyncio.create_task(server._send_frames(socket, s, watcher))  # type: ignore[arg-type]
        await until(socket.frames)
        loop = asyncio.create_task(s.run())
        s.status = Status.PLAYING
        s._changed.set()
        await until(lambda: slices >= 5)
        first_slices, first_frames = slices, len(socket.frames())
        await until(lambda: slices >= first_slices + 40)
        loop.cancel()
        sender.cancel()
        return slices - first_slices, len(socket.frames()) - first_frames

    slices_run, frames_sent = asyncio.run(watch())
    assert frames_sent >= 0.8 * slices_run, (slices_run, frames_sent)


@pytest.mark.parametrize("speed", [30.0, None])
def test_a_frame_held_back_for_the_rate_still_goes_out_when_nothing_else_happens(speed):
    """Two edits in quick succession while paused: the second shows, though nothing wakes the page again."""
    s = endless(speed)
    socket = FakeSocket()

    async def watch() -> None:
        watcher = s.attach()
        sender = asyncio.create_task(server._send_frames(socket, s, watcher))  # type: ignore[arg-type]
        await until(socket.frames)
        s.handle(s.parse('{"type": "add_location", "name": "one", "at": [5, 5]}'))
        s.handle(s.parse('{"type": "add_location", "name": "two", "at": [6, 6]}'))

        def shown() -> bool:
            worlds = [f["world"] for f in socket.frames() if "world" in f]
            return bool(worlds) and "two" in {loc["name"] for loc in worlds[-1]["locations"]}

        await until(shown)
        sender.cancel()

    asyncio.run(watch())


class Cycle:
    """An object in a reference cycle: only the cyclic collector frees it."""

    def __init__(self) -> None:
        self.me = self


def test_at_full_speed_the_collector_is_spared_the_traces_and_sees_everything_again_after():
    """Full speed freezes what survives each slice; pausing thaws it, and cycles are still freed."""
    s = endless(None)

    async def play_then_pause() -> tuple[int, int, bool]:
        loop = asyncio.create_task(s.run())
        s.play()
        s.wake()
        await until(lambda: s.runner.tick > 2000 and gc.get_freeze_count() > 0)
        frozen_while_playing = gc.get_freeze_count()
        ticks = s.runner.tick
        # A cycle that becomes garbage while frozen is not lost: it is freed once full speed ends.
        garbage = Cycle()
        gone = weakref.ref(garbage)
        await until(lambda: gc.get_freeze_count() > frozen_while_playing)
        del garbage
        s.pause()
        s.wake()
        await until(lambda: gc.get_freeze_count() == 0)
        gc.collect()
        loop.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await loop
        return ticks, frozen_while_playing, gone() is None

    ticks, frozen, freed = asyncio.run(play_then_pause())
    assert ticks > 2000
    assert frozen > 0
    assert freed


def test_at_a_set_speed_nothing_is_frozen():
    """Only full speed spares the collector; at a set speed the loop leaves it alone."""
    s = endless(10_000.0)

    async def play() -> int:
        loop = asyncio.create_task(s.run())
        s.play()
        s.wake()
        await until(lambda: s.runner.tick > 200)
        frozen = gc.get_freeze_count()
        loop.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await loop
        return frozen

    assert asyncio.run(play()) == 0


def test_a_cancelled_loop_leaves_nothing_frozen():
    """The server stopping mid full speed gives the collector everything back."""
    s = endless(None)

    async def play() -> int:
        loop = asyncio.create_task(s.run())
        s.play()
        s.wake()
        await until(lambda: gc.get_freeze_count() > 0)
        loop.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await loop
        return gc.get_freeze_count()

    assert asyncio.run(play()) == 0
