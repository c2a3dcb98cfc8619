"""The server under hostile pages: DNS rebinding, other sites, floods, and too many pages."""

from __future__ import annotations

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

from situated.web import Session, create_app
from situated.web.limits import Limits
from situated.web.protocol import MAX_TIMELINE_ROWS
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
#: Limits that count messages only, with no refill: what a page is let do does not depend on time.
COUNTED = Limits(rate=0, burst=20, units_per_cpu_second=0)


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


def notices(ws: Any, until_refused: int) -> list[dict[str, Any]]:
    """Every message until the error that counts ``until_refused`` refused messages."""
    seen = []
    for _ in range(until_refused + 1000):  # at worst a notice for each refused message
        m = next_message(ws)
        seen.append(m)
        if m["type"] == "error" and f"{until_refused} refused" in m["message"]:
            return seen
    raise AssertionError(f"no notice of {until_refused} refused messages")


def test_messages_beyond_the_allowance_are_refused_unread():
    """A page sending more than its allowance is answered for that many; the rest are counted in notices."""
    with local_client(create_app(session_with(COUNTED))) as client, client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        for k in range(100):
            ws.send_text(timeline(k))
        seen = notices(ws, until_refused=100 - COUNTED.burst)
    answered = [m["first_row"] for m in seen if m["type"] == "timeline"]
    assert len(answered) == COUNTED.burst
    errors = [m for m in seen if m["type"] == "error"]
    assert all("too many messages" in m["message"] for m in errors)


def test_refusals_waiting_to_be_sent_are_told_as_one():
    """A notice still waiting in a page's queue is brought up to date instead of queueing another."""
    watcher = session_for().attach()
    for n in (1, 2, 3):
        watcher.post_notice({"type": "error", "message": f"{n} refused", "ref": None})
    assert [m["message"] for m in watcher.outbox] == ["3 refused"]
    watcher.outbox.popleft()  # sent
    watcher.post_notice({"type": "error", "message": "4 refused", "ref": None})
    assert [m["message"] for m in watcher.outbox] == ["4 refused"]


def test_a_flooding_page_does_not_slow_the_others():
    """While one page floods the server, another page's steps are all answered, in order, each with its frame.

    The flooder's requests are carried out only up to its allowance (counted in messages here, so
    that nothing depends on time), so the server does no more work for it however many it sends.
    """
    limits = Limits(rate=0, burst=50, units_per_cpu_second=0, refused_in_a_row=10**6)
    session = session_with(limits)
    rows_made = 0
    make_rows = session.timeline

    def counted(level: str, first_row: int, count: int) -> dict[str, Any]:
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
        receive(flood, "frame")
        request(good, {"type": "step", "ticks": 200})  # rows for the flooder to ask for
        for k in range(3000):
            wall = {"type": "add_wall", "start": [k, 50], "end": [k, 51]}
            flood.send_text(timeline(k) if k % 3 else json.dumps(wall))
        ticks = []
        for step in range(1, 31):
            good.send_text(json.dumps({"type": "step", "ref": step}))
            # Only the good page steps the run, so a frame at exactly this tick must come.
            ticks.append(frame_where(good, lambda f, t=200 + step: f["tick"] == t)["tick"])
        notices(flood, until_refused=3000 - limits.burst)
    assert ticks == list(range(201, 231))
    accepted_walls = len(session.world.walls)
    assert rows_made + accepted_walls * MAX_TIMELINE_ROWS <= limits.burst * MAX_TIMELINE_ROWS
    assert accepted_walls <= limits.burst


def test_a_page_that_goes_on_flooding_is_disconnected_with_the_reason():
    """After many messages refused in a row, the server closes the page's connection and says why."""
    limits = Limits(rate=0, burst=5, units_per_cpu_second=0, refused_in_a_row=50)
    with local_client(create_app(session_with(limits))) as client, client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        for k in range(60):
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
