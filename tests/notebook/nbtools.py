"""Helpers for the widget's tests: a comm that records what the kernel would send, and waiting."""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable
from typing import Any

from comm import DummyComm

from situated.notebook import RobotWidget

#: Longest wait for anything, in seconds: only a failing test waits this long.
GIVE_UP = 60.0


class RecordingComm(DummyComm):  # type: ignore[misc]
    """A comm that keeps each custom message, as the front end would receive it (JSON and buffers)."""

    def __init__(self) -> None:
        super().__init__()
        self.received: list[tuple[dict[str, Any], list[bytes]]] = []

    def publish_msg(
        self, msg_type: str, data: Any = None, metadata: Any = None, buffers: Any = None, **keys: Any
    ):
        if msg_type == "comm_msg" and data and data.get("method") == "custom":
            # Through JSON as the kernel sends it: no NaN, nothing JSON cannot carry.
            content = json.loads(json.dumps(data["content"], allow_nan=False))
            self.received.append((content, [bytes(b) for b in buffers or []]))


def wire(widget: RobotWidget) -> RecordingComm:
    """Give ``widget`` a recording comm; returns it."""
    comm = RecordingComm()
    widget.comm = comm
    return comm


def from_front_end(widget: RobotWidget, content: dict[str, Any], buffers: list[bytes] | None = None) -> None:
    """Deliver a message as the front end's ``model.send(content)`` arrives at the kernel."""
    widget._handle_msg(
        {"content": {"data": {"method": "custom", "content": content}}, "buffers": buffers or []}
    )


def messages(comm: RecordingComm, kind: str) -> list[dict[str, Any]]:
    """The messages of one type received so far."""
    return [m for m, _ in comm.received if m.get("type") == kind]


async def until(condition: Callable[[], Any]) -> Any:
    """Let the event loop run until ``condition()`` is true (its value), or fail after :data:`GIVE_UP`."""
    deadline = time.monotonic() + GIVE_UP
    while not (value := condition()):
        if time.monotonic() > deadline:
            raise AssertionError("the condition never held")
        await asyncio.sleep(0.005)
    return value
