"""Helpers for the web viewer's tests: small worlds, sessions, and reading messages."""

from __future__ import annotations

import json
from typing import Any

import anyio
from starlette.testclient import TestClient

from situated.delivery.scenario import load_scenario, parse_scenario
from situated.web import Session

#: Where the tests' clients say they are connecting to, as a browser on this machine would.
LOCAL = "127.0.0.1:8765"

#: Most messages read while waiting for one kind; every request is answered well within this.
READ_LIMIT = 200
#: Longest wait for any one message, in seconds: only a failing test waits this long.
GIVE_UP = 60.0


def open_world(**extra: Any) -> dict[str, Any]:
    """A world with no walls: the robot starts at the origin heading east, towards location a."""
    data: dict[str, Any] = {
        "locations": {"a": [60, 0], "home": [0, 0]},
        "start": {"x": 0, "y": 0, "heading": 0},
        "plan": ["a"],
    }
    data.update(extra)
    return data


def endless_world(**extra: Any) -> dict[str, Any]:
    """An open world whose run never ends, however fast the machine: the robot circles location a forever.

    No distance counts as arriving (``arrive_within: 0``: the distance must be below it) and the robot
    never gives up, so the plan never finishes; with no walls it never crashes.
    """
    return open_world(controller={"arrive_within": 0, "give_up_after": None}, **extra)


def session_for(data: dict[str, Any] | None = None, **kwargs: Any) -> Session:
    """A fresh session on ``data`` (the default world when ``None``)."""
    scenario = load_scenario("default") if data is None else parse_scenario(data, "test world")
    return Session(scenario, **kwargs)


def local_client(app: Any) -> TestClient:
    """A test client that asks for 127.0.0.1:8765; Starlette's default host, testserver, is refused."""
    return TestClient(app, base_url=f"http://{LOCAL}", headers={"host": LOCAL})


def next_message(ws: Any) -> dict[str, Any]:
    """The next message from the server; a test fails, instead of hanging, if none comes in :data:`GIVE_UP`.

    Starlette's test session waits for ever, so this reads its stream of messages itself.
    """

    async def within() -> Any:
        with anyio.fail_after(GIVE_UP):
            return await ws._send_rx.receive()

    event = ws.portal.call(within)
    ws._raise_on_close(event)
    message: dict[str, Any] = json.loads(event["text"])
    return message


def receive(ws: Any, kind: str) -> dict[str, Any]:
    """Read messages until one of type ``kind`` arrives, failing after :data:`READ_LIMIT`."""
    for _ in range(READ_LIMIT):
        message = next_message(ws)
        if message["type"] == kind:
            return message
    raise AssertionError(f"no {kind!r} message in {READ_LIMIT} messages")


def request(ws: Any, message: dict[str, Any], kind: str = "frame") -> dict[str, Any]:
    """Send ``message`` and return the next message of type ``kind``."""
    ws.send_text(json.dumps(message))
    return receive(ws, kind)


def frame_where(ws: Any, holds: Any) -> dict[str, Any]:
    """Read frames until one for which ``holds(frame)`` is true; errors on the way fail the test."""
    for _ in range(READ_LIMIT):
        message = next_message(ws)
        assert message["type"] != "error", message
        if message["type"] == "frame" and holds(message):
            return message
    raise AssertionError(f"no such frame in {READ_LIMIT} messages")
