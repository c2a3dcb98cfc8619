"""The web server: the page's own files, the exports, and one WebSocket per page.

Built on Starlette. The page's files are read once from the package when the
app is made and served from that table by name: no request can reach any
other file. WebSocket connections from another site's pages are refused (a
browser always sends its page's ``Origin``), so a page elsewhere on the web
cannot drive a simulation on this machine.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect, WebSocketState

from situated.errors import SituatedError
from situated.web import export
from situated.web.protocol import ProtocolError, ref_of
from situated.web.session import MAX_FPS, MAX_FPS_FULL_SPEED, Session, Watcher

__all__ = ["MAX_WATCHERS", "create_app"]

#: Most pages watching at once; more are turned away.
MAX_WATCHERS = 32

_MEDIA_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
}
_HEADERS = {
    "Cache-Control": "no-cache",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": (
        "default-src 'self'; img-src 'self' data: blob:; connect-src 'self'; style-src 'self';"
        " script-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'"
    ),
}


def _static_files() -> dict[str, tuple[bytes, str]]:
    """The page's files, by name, read from the package."""
    folder = resources.files("situated.web").joinpath("static")
    files = {}
    for entry in folder.iterdir():
        suffix = "." + entry.name.rpartition(".")[2]
        if entry.is_file() and suffix in _MEDIA_TYPES:
            files[entry.name] = (entry.read_bytes(), _MEDIA_TYPES[suffix])
    return files


def _same_origin(websocket: WebSocket) -> bool:
    origin = websocket.headers.get("origin")
    if origin is None:
        return True  # not a browser: scripts and tests on this machine
    host = websocket.headers.get("host", "")
    return urlsplit(origin).netloc.lower() == host.lower()


class _Handlers:
    """The app's endpoints, bound to one session and the page's files."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.files = _static_files()

    @contextlib.asynccontextmanager
    async def lifespan(self, _: Starlette) -> AsyncIterator[None]:
        """Run the simulation loop while the server runs."""
        task = asyncio.create_task(self.session.run(), name="situated-simulation")
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    async def index(self, _: Request) -> Response:
        """The page."""
        body, media = self.files["index.html"]
        return Response(body, media_type=media, headers=_HEADERS)

    async def static(self, request: Request) -> Response:
        """One of the page's own files, looked up by name in the table read at start."""
        found = self.files.get(request.path_params["name"])
        if found is None:
            return PlainTextResponse("not found", status_code=404, headers=_HEADERS)
        return Response(found[0], media_type=found[1], headers=_HEADERS)

    async def world_file(self, _: Request) -> Response:
        """The live world as a world file."""
        return _download(export.world_yaml(self.session), "application/yaml; charset=utf-8", "world.yaml")

    async def trace_file(self, _: Request) -> Response:
        """The traces as CSV, in the format of ``situated run --trace``."""
        body = await run_in_threadpool(export.trace_job(self.session))
        return _download(body, "text/csv; charset=utf-8", "trace.csv")

    async def snapshot(self, _: Request) -> Response:
        """A PNG of the world and the path."""
        body = await run_in_threadpool(export.png_job(self.session))
        return _download(body, "image/png", "snapshot.png")

    async def live(self, websocket: WebSocket) -> None:
        """One page's connection: frames go out, edits and controls come in."""
        session = self.session
        if not _same_origin(websocket):
            await websocket.close(code=1008, reason="cross-origin pages may not connect")
            return
        if len(session.watchers) >= MAX_WATCHERS:
            await websocket.close(code=1013, reason="too many pages are watching")
            return
        await websocket.accept()
        watcher = session.attach()
        sender = asyncio.create_task(_send_frames(websocket, session, watcher))
        try:
            await _receive_messages(websocket, session, watcher)
        finally:
            session.detach(watcher)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError, OSError):
                await sender


def _download(body: bytes | str, media: str, name: str) -> Response:
    headers = {**_HEADERS, "Content-Disposition": f'attachment; filename="{name}"'}
    return Response(body, media_type=media, headers=headers)


def create_app(session: Session) -> Starlette:
    """The Starlette app serving ``session``; its lifespan runs the simulation loop."""
    h = _Handlers(session)
    routes = [
        Route("/", h.index),
        Route("/static/{name}", h.static),
        Route("/export/world.yaml", h.world_file),
        Route("/export/trace.csv", h.trace_file),
        Route("/export/snapshot.png", h.snapshot),
        WebSocketRoute("/ws", h.live),
    ]
    return Starlette(routes=routes, lifespan=h.lifespan)


async def _receive_messages(websocket: WebSocket, session: Session, watcher: Watcher) -> None:
    """Apply each message from the page; a bad one is answered with an error and changes nothing."""
    while True:
        event = await websocket.receive()
        if event["type"] == "websocket.disconnect":
            return
        text: str | bytes | None = event.get("text")
        if text is None:
            text = event.get("bytes")
        if text is None:
            continue
        ref = None
        try:
            message = session.parse(text)
            ref = message.ref
            reply = session.handle(message)
        except ProtocolError as err:
            watcher.post({"type": "error", "message": str(err), "ref": ref_of(text)})
        except SituatedError as err:
            watcher.post({"type": "error", "message": str(err), "ref": ref})
        else:
            if reply is not None:
                watcher.post(reply)


async def _send_frames(websocket: WebSocket, session: Session, watcher: Watcher) -> None:
    """Send the page its replies and its latest frame, at most :data:`MAX_FPS` times a second.

    At full speed the bound is :data:`MAX_FPS_FULL_SPEED`. The sender only ever waits for the
    page's ``wake`` event, which the simulation loop sets after every slice it runs: a wake-up
    from ``Event.set`` runs at the loop's next turn, where one from a timer (``asyncio.sleep``)
    takes two turns, each after another slice of ticks, so pacing frames with a sleep held them
    to a third of the rate they were meant to have. A timer is only set for when the loop is
    idle, so that a frame held back for the rate still goes out.
    """
    loop = asyncio.get_running_loop()
    next_frame = 0.0  # loop time before which this page gets no new frame
    timer: asyncio.TimerHandle | None = None
    try:
        await websocket.send_text(json.dumps(session.hello()))
        while websocket.application_state is WebSocketState.CONNECTED:
            await watcher.wake.wait()
            watcher.wake.clear()
            while watcher.outbox:
                await websocket.send_text(_dumps(watcher.outbox.popleft()))
            if not watcher.frame_due:
                continue
            if timer is not None:
                timer.cancel()
                timer = None
            now = loop.time()
            if now < next_frame:
                timer = loop.call_at(next_frame, watcher.wake.set)
                continue
            # Frames coalesce while this page waits: the next one carries everything since.
            watcher.frame_due = False
            interval = 1.0 / (MAX_FPS if session.speed is not None else MAX_FPS_FULL_SPEED)
            # Frames keep to a schedule of one per interval, so that one sent a slice late lets the
            # next go a slice early; never closer than half an interval.
            next_frame = max(next_frame + interval, now + interval / 2)
            await websocket.send_text(_dumps(session.frame(watcher)))
    except (WebSocketDisconnect, RuntimeError, OSError):
        return
    finally:
        if timer is not None:
            timer.cancel()


def _dumps(message: dict[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False)
