"""The server under hostile pages: DNS rebinding, other sites, floods, and too many pages."""

from __future__ import annotations

import asyncio
import json
from typing import Any

import pytest
from hypothesis import assume, given
from starlette.testclient import WebSocketDenialResponse
from starlette.websockets import WebSocketDisconnect
from webtools import (
    LOCAL,
    endless_world,
    frame_where,
    local_client,
    next_message,
    receive,
    request,
    session_for,
)

from situated.web import Session, create_app, pacing, server
from situated.web.limits import Allowance, Limits
from situated.web.protocol import MAX_TIMELINE_ROWS
from situated.web.session import Status
from strategies import host_names

#: Every route the server has.
ROUTES = ["/", "/static/app.js", "/export/world.yaml", "/export/trace.csv", "/export/snapshot.png"]
#: Host headers of a page elsewhere whose own name was made to resolve to this machine.
REBOUND = [
    "evil.example:8899",
    "evil.example",
    "127.0.0.1.evil.example:8765",
    "localhost.evil",
    "[::2]:8765",
]


def session_with(limits: Limits, **kwargs: Any) -> Session:
    """The endless world under ``limits``."""
    return session_for(endless_world(), limits=limits, **kwargs)


@pytest.mark.parametrize("host", REBOUND)
@pytest.mark.parametrize("path", ROUTES)
def test_requests_for_another_host_are_forbidden(client, path, host):
    """Under DNS rebinding (another site's name resolving to this machine) every route answers 403."""
    reply = client.get(path, headers={"host": host})
    assert reply.status_code == 403
    assert "walls" not in reply.text


@given(name=host_names)
def test_no_other_host_name_is_answered(name):
    """Whatever the name, a server started for the loopback answers only its own names."""
    assume(name not in {"127.0.0.1", "localhost"})
    client = local_client(create_app(session_for()))
    assert client.get("/export/world.yaml", headers={"host": f"{name}:8765"}).status_code == 403


@pytest.mark.parametrize(
    "host", ["127.0.0.1:8765", "localhost:8765", "LocalHost", "[::1]:8765", "robot.lan:80"]
)
def test_the_names_it_was_started_for_are_answered(host):
    """127.0.0.1, localhost and ::1 are always answered, and so is a name the server was started for."""
    client = local_client(create_app(session_for(), hosts=["robot.lan"]))
    assert client.get("/export/world.yaml", headers={"host": host}).status_code == 200
    with client.websocket_connect("/ws", headers={"host": host, "origin": f"http://{host}"}) as ws:
        assert receive(ws, "hello")["levels"]


@pytest.mark.parametrize("origin", [None, "http://evil.example:8899"])
def test_a_rebound_websocket_cannot_edit_the_simulation(client, session, origin):
    """A WebSocket asking for another host is refused with 403 before it can send a message."""
    headers = {"host": "evil.example:8899"} | ({"origin": origin} if origin else {})
    walls = dict(session.world.walls)
    with pytest.raises(WebSocketDenialResponse) as refused, client.websocket_connect("/ws", headers=headers):
        pass  # refused on entering
    assert refused.value.status_code == 403
    assert dict(session.world.walls) == walls


@pytest.mark.parametrize(
    "origin", ["http://evil.example", "http://evil.example:8765", "null", "http://127.0.0.1:9999", "file://"]
)
def test_pages_of_other_sites_cannot_connect(client, origin):
    """A WebSocket opened by a page of another origin, even another port of this machine, gets 403."""
    with (
        pytest.raises(WebSocketDenialResponse) as refused,
        client.websocket_connect("/ws", headers={"origin": origin}),
    ):
        pass  # refused on entering
    assert refused.value.status_code == 403
    assert "other sites" in refused.value.text


def test_the_page_of_this_server_connects(client):
    """The page's own origin is this server under the name it was opened by."""
    with client.websocket_connect("/ws", headers={"origin": f"http://{LOCAL}"}) as ws:
        assert receive(ws, "frame")["tick"] == 0


def timeline(ref: int) -> str:
    """A request for the most rows a timeline may ask for."""
    return json.dumps(
        {"type": "timeline", "level": "body", "first_row": 0, "count": MAX_TIMELINE_ROWS, "ref": ref}
    )


def test_a_flooding_page_does_not_slow_the_others():
    """While one page floods the server, another page's steps are all answered, in order, each with its frame.

    The flooder's requests are carried out only up to its allowance (counted in messages here, with
    no refill, so that nothing depends on time), and the rest wait in its own connection unread, so
    the server does no more work for it however many it sends.
    """
    limits = Limits(rate=0, burst=50, units_per_cpu_second=0, patience=1e9)
    session = session_with(limits)
    rows_made = 0
    make_rows = session.timeline

    def counted(level: str, first_row: int | None, count: int) -> dict[str, Any]:
        nonlocal rows_made
        reply = make_rows(level, first_row, count)
        rows_made += len(reply["rows"])
        return reply

    session.timeline = counted  # type: ignore[method-assign]
    with (
        local_client(create_app(session)) as client,
        client.websocket_connect("/ws") as good,
        client.websocket_connect("/ws") as flood,
    ):
        receive(good, "frame")
        request(good, {"type": "step", "ticks": 300})  # rows for the flooder to ask for
        for k in range(3000):
            flood.send_text(timeline(k))
        answered = [receive(flood, "timeline")["first_row"] for _ in range(limits.burst)]
        ticks = []
        for step in range(1, 31):
            good.send_text(json.dumps({"type": "step", "ref": step}))
            # Only the good page steps the run, so a frame at exactly this tick must come.
            ticks.append(frame_where(good, lambda f, t=300 + step: f["tick"] == t)["tick"])
        newest = {"type": "timeline", "level": "top", "first_row": None, "count": 3}
        timelines = request(good, newest, "timeline")
    assert ticks == list(range(301, 331))
    assert [row[0] for row in timelines["rows"]] == [328, 329, 330]
    assert answered == [0] * limits.burst
    # Every request the good page made was answered; of the flooder's, its allowance's worth.
    assert rows_made == limits.burst * MAX_TIMELINE_ROWS + 3


def test_a_page_that_never_stops_sending_cannot_hold_the_event_loop(monkeypatch):
    """A page whose next message is always there already still lets the simulation run between messages.

    Reading a message that is waiting does not suspend, so without a turn of the loop between
    messages the page would hold the loop for as long as it kept sending.
    """
    monkeypatch.setattr(pacing, "SLICE_SECONDS", 0.001)
    session = session_with(Limits(units_per_cpu_second=0, burst=10**6), speed=None)
    slices = 0
    run_slice = session._full_speed_slice

    def counted() -> None:
        nonlocal slices
        slices += 1
        run_slice()

    monkeypatch.setattr(session, "_full_speed_slice", counted)

    class Flooding:
        """A page with 100 messages waiting, then gone."""

        def __init__(self) -> None:
            self.left = 100

        async def receive(self) -> dict[str, Any]:
            self.left -= 1
            if self.left < 0:
                return {"type": "websocket.disconnect"}
            return {"type": "websocket.receive", "text": '{"type": "speed", "ticks_per_second": null}'}

    async def flood() -> None:
        loop = asyncio.create_task(session.run())
        session.status = Status.PLAYING
        watcher = session.attach()
        await server._receive_messages(Flooding(), session, watcher, Allowance(session.limits))  # type: ignore[arg-type]
        loop.cancel()

    asyncio.run(flood())
    assert slices >= 50  # a slice, as a rule, between any two of its 100 messages


def test_a_page_that_goes_on_flooding_is_disconnected_with_the_reason():
    """A page held back for the patience in all, its allowance never full again, is closed with the reason."""
    limits = Limits(rate=100, burst=200, units_per_cpu_second=0, patience=0.3)
    with local_client(create_app(session_with(limits))) as client, client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        for k in range(400):  # 200 at once, then one every 10 ms: the patience is spent after 30 more
            ws.send_text(json.dumps({"type": "play", "ref": k}))
        with pytest.raises(WebSocketDisconnect) as closed:
            receive(ws, "anything but frames and errors")
    assert closed.value.code == 1008
    assert "too many messages" in closed.value.reason


def test_pages_beyond_the_most_allowed_are_told_why():
    """A page beyond the most that may watch is accepted, then closed with a reason it can show."""
    with local_client(create_app(session_with(Limits(pages=2)))) as client:
        with client.websocket_connect("/ws") as one, client.websocket_connect("/ws") as two:
            receive(one, "frame")
            receive(two, "frame")
            with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect("/ws") as three:
                next_message(three)
            assert closed.value.code == 1013
            assert "too many pages are watching (at most 2)" in closed.value.reason
            assert len(closed.value.reason.encode()) <= 123  # what a close frame can carry
        with client.websocket_connect("/ws") as again:  # there is room again
            assert receive(again, "frame")["tick"] == 0


def test_the_walls_a_page_adds_are_capped():
    """Pages may add walls only up to the cap; the walls there may still be moved."""
    session = session_with(Limits(walls=3))
    with local_client(create_app(session)) as client, client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        for k in range(5):
            ws.send_text(json.dumps({"type": "add_wall", "start": [k, 50], "end": [k, 55], "ref": k}))
        errors = [receive(ws, "error") for _ in range(2)]
        request(ws, {"type": "move_wall", "id": "wall-0", "start": [0, 60], "end": [5, 60]})
    assert [e["ref"] for e in errors] == [3, 4]
    assert all("3 walls, as many as a page may add" in e["message"] for e in errors)
    assert len(session.world.walls) == 3
    assert session.world.walls["wall-0"].start.y == 60


def test_the_locations_a_page_adds_are_capped():
    """Pages may add locations only up to the cap; the locations there may still be moved."""
    session = session_with(Limits(locations=4))  # the world has two
    with local_client(create_app(session)) as client, client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        for k in range(5):
            ws.send_text(json.dumps({"type": "add_location", "name": f"p{k}", "at": [k, 50], "ref": k}))
        errors = [receive(ws, "error") for _ in range(3)]
        request(ws, {"type": "move_location", "name": "a", "at": [1, 2]})
    assert [e["ref"] for e in errors] == [2, 3, 4]
    assert all("4 locations, as many as a page may add" in e["message"] for e in errors)
    assert set(session.world.locations) == {"a", "home", "p0", "p1"}
    assert session.world.location("a").y == 2
