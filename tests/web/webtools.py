"""Helpers for the web viewer's tests: small worlds, sessions, and reading messages."""

from __future__ import annotations

import json
from typing import Any

from situated.scenario import load_scenario, parse_scenario
from situated.web import Session

#: Most messages read while waiting for one kind; every request is answered well within this.
READ_LIMIT = 200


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


def receive(ws: Any, kind: str) -> dict[str, Any]:
    """Read messages until one of type ``kind`` arrives, failing after :data:`READ_LIMIT`."""
    for _ in range(READ_LIMIT):
        message: dict[str, Any] = json.loads(ws.receive_text())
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
        message: dict[str, Any] = json.loads(ws.receive_text())
        assert message["type"] != "error", message
        if message["type"] == "frame" and holds(message):
            return message
    raise AssertionError(f"no such frame in {READ_LIMIT} messages")
