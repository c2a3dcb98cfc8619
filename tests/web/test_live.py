"""The same defences on a real uvicorn server on 127.0.0.1, as ``situated serve`` runs it."""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from typing import Any
from urllib.parse import urlsplit

import pytest
from livetools import START_LIMIT, live_server
from webtools import endless_world, session_for

from situated.web.protocol import MAX_MESSAGE_BYTES
from situated.web.server import UVICORN_SETTINGS

sync_client = pytest.importorskip("websockets.sync.client", reason="websockets is not installed")
ConnectionClosed = pytest.importorskip("websockets.exceptions").ConnectionClosed


@pytest.fixture
def server() -> Iterator[str]:
    """A live server on a free port, for the endless world; yields its address, host:port."""
    with live_server(session_for(endless_world())) as url:
        yield urlsplit(url).netloc


def raw_request(address: str, lines: list[str]) -> str:
    """Send an HTTP request of ``lines`` to ``address`` and return the status line of the reply."""
    host, port = address.rsplit(":", 1)
    with socket.create_connection((host, int(port)), timeout=START_LIMIT) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        return sock.makefile("rb").readline().decode().strip()


@pytest.mark.parametrize("origin", [None, "http://evil.example:8899"])
def test_a_rebound_websocket_upgrade_is_forbidden(server, origin):
    """The WebSocket handshake under another site's name is answered 403, as Jupyter answers it."""
    port = server.rsplit(":", 1)[1]
    lines = [
        "GET /ws HTTP/1.1",
        f"Host: evil.example:{port}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
        *([f"Origin: {origin}"] if origin else []),
    ]
    assert raw_request(server, lines).startswith("HTTP/1.1 403")
    assert raw_request(server, ["GET /export/world.yaml HTTP/1.1", f"Host: evil.example:{port}"]).startswith(
        "HTTP/1.1 403"
    )
    assert raw_request(server, ["GET /export/world.yaml HTTP/1.1", f"Host: {server}"]).startswith(
        "HTTP/1.1 200"
    )


def messages(ws: Any, kind: str) -> Iterator[dict[str, Any]]:
    """The messages of type ``kind`` from ``ws``, as they come; a test fails if none comes in time."""
    while True:
        message = json.loads(ws.recv(timeout=START_LIMIT))
        if message["type"] == kind:
            yield message


def read_until_closed(ws: Any) -> None:
    """Read ``ws`` until the server closes it."""
    while True:
        ws.recv(timeout=START_LIMIT)


def test_a_message_too_big_to_read_closes_only_that_page(server):
    """A message past the WebSocket's limit closes its page (1009), one under it is an error; others go on."""
    url = f"ws://{server}/ws"
    with (
        sync_client.connect(url, open_timeout=START_LIMIT) as good,
        sync_client.connect(url, open_timeout=START_LIMIT, max_size=None) as bad,
    ):
        next(messages(good, "hello"))
        bad.send(json.dumps({"type": "play", "pad": "x" * (2 * MAX_MESSAGE_BYTES)}))
        assert "too long" in next(messages(bad, "error"))["message"]
        bad.send("x" * (UVICORN_SETTINGS["ws_max_size"] + 1))
        with pytest.raises(ConnectionClosed) as closed:
            read_until_closed(bad)
        assert closed.value.rcvd is not None
        assert closed.value.rcvd.code == 1009
        good.send(json.dumps({"type": "step", "ticks": 3}))
        assert next(f for f in messages(good, "frame") if f["tick"] == 3)
