"""The web server: the page's own files, the exports, and one WebSocket per page.

Built on Starlette. The page's files are read once from the package when the
app is made and served from that table by name: no request can reach any
other file. Requests are answered only under the host names the server was
started for (Starlette's ``TrustedHostMiddleware``), so a page elsewhere on
the web cannot reach it through DNS rebinding (a name of the attacker's that
resolves to this machine), and WebSocket connections from another site's
pages are refused (a browser always sends its page's ``Origin``): either way,
a page elsewhere cannot drive or read a simulation on this machine. Each page
is held to its own allowance of messages (:mod:`situated.web.limits`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable
from importlib import resources
from typing import Any, Final
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from starlette.websockets import WebSocket, WebSocketDisconnect, WebSocketState

from situated.errors import SituatedError
from situated.web import export, scenario_export
from situated.web.frames import MAX_FPS, MAX_FPS_FULL_SPEED, Watcher
from situated.web.limits import Allowance
from situated.web.protocol import MAX_PROGRAM_MESSAGE_BYTES
from situated.web.session import Session

__all__ = ["LOCAL_HOSTS", "UVICORN_SETTINGS", "create_app", "host_patterns"]

#: Host names every server answers to, whatever address it listens on.
LOCAL_HOSTS: Final = ("127.0.0.1", "localhost", "::1")
#: How uvicorn is to run the app (``situated serve`` and the tests' live server alike).
UVICORN_SETTINGS: Final[dict[str, Any]] = {
    # Messages over the app's own limit but under this one are answered with an error; bigger
    # ones close the connection (1009) before they are read into memory.
    # Only a rule program (rules_apply) may be longer than MAX_MESSAGE_BYTES (situated.web.axioms).
    "ws_max_size": 2 * MAX_PROGRAM_MESSAGE_BYTES,
    # Messages waiting to be read from one page; past that the page's socket is not read, so a
    # page that floods the server fills its own connection, not the server's memory.
    "ws_max_queue": 32,
    "ws_per_message_deflate": False,  # compressing frames would take time from the simulation
}
#: Close codes of the WebSocket protocol (RFC 6455) the server closes a page's connection with.
POLICY_VIOLATION, TRY_AGAIN_LATER = 1008, 1013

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


def host_patterns(names: Iterable[str]) -> list[str]:
    """The host names to accept, as Starlette matches them: :data:`LOCAL_HOSTS` and ``names``.

    IPv6 addresses are bracketed, as they are in a ``Host`` header.
    """
    patterns = []
    for name in (*LOCAL_HOSTS, *names):
        pattern = name.strip().lower()
        if ":" in pattern and not pattern.startswith("["):
            pattern = f"[{pattern}]"
        if pattern and pattern not in patterns:
            patterns.append(pattern)
    return patterns


_TRUSTED = "situated.trusted_host"


class _TrustedHosts(TrustedHostMiddleware):
    """Starlette's check of ``Host``, answering 403 Forbidden, as Jupyter does, where Starlette answers 400.

    A request Starlette lets through is marked in its scope on the way in; any response to a
    request that was not so marked is the middleware's refusal.
    """

    def __init__(self, app: ASGIApp, allowed_hosts: list[str]) -> None:
        async def trusted(scope: Scope, receive: Receive, send: Send) -> None:
            scope[_TRUSTED] = True
            await app(scope, receive, send)

        super().__init__(trusted, allowed_hosts=allowed_hosts, www_redirect=False)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Check ``Host``; a refusal has status 403."""

        async def forbidding(message: Message) -> None:
            if not scope.get(_TRUSTED) and message["type"].endswith("http.response.start"):
                message = {**message, "status": 403}
            await send(message)

        await super().__call__(scope, receive, forbidding)


def _same_origin(websocket: WebSocket) -> bool:
    """Whether a page's ``Origin`` is this server, under the host name it was reached by.

    ``Host`` has passed :class:`_TrustedHosts`, so an origin equal to it is one of the allowed hosts.
    """
    origin = websocket.headers.get("origin")
    if origin is None:
        return True  # not a browser: scripts and tests on this machine
    host = websocket.headers.get("host", "")
    parts = urlsplit(origin)
    return parts.scheme in {"http", "https"} and parts.netloc.lower() == host.lower()


async def _refuse(websocket: WebSocket, reason: str) -> None:
    """Turn a WebSocket away before it is accepted: 403 Forbidden, as for any other request refused."""
    if "websocket.http.response" in websocket.scope.get("extensions", {}):
        await websocket.send_denial_response(PlainTextResponse(reason, status_code=403, headers=_HEADERS))
    else:  # a server without the denial extension answers 403 to a close before accepting
        await websocket.close(code=POLICY_VIOLATION, reason=reason)


def _one_at_a_time(
    endpoint: Callable[[Any, Request], Awaitable[Response]],
) -> Callable[[Any, Request], Awaitable[Response]]:
    """An export that takes the server a while is made for one request at a time; others get 503."""

    async def guarded(self: _Handlers, request: Request) -> Response:
        if self.exporting.locked():
            headers = {**_HEADERS, "Retry-After": "1"}
            return PlainTextResponse("busy with another export; try again", status_code=503, headers=headers)
        async with self.exporting:
            return await endpoint(self, request)

    return guarded


class _Handlers:
    """The app's endpoints, bound to one session and the page's files."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.files = _static_files()
        self.exporting = asyncio.Lock()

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

    @_one_at_a_time
    async def trace_file(self, _: Request) -> Response:
        """The traces as CSV, in the format of ``situated run --trace``."""
        body = await run_in_threadpool(export.trace_job(self.session))
        return _download(body, "text/csv; charset=utf-8", "trace.csv")

    @_one_at_a_time
    async def recording_file(self, _: Request) -> Response:
        """The traces as Parquet with their recording, which ``situated serve --replay`` opens."""
        from situated.web.replay import recording_job

        try:
            job = recording_job(self.session)
        except SituatedError as err:
            return PlainTextResponse(str(err), status_code=409, headers=_HEADERS)
        body = await run_in_threadpool(job)
        return _download(body, "application/vnd.apache.parquet", "recording.parquet")

    @_one_at_a_time
    async def snapshot(self, _: Request) -> Response:
        """A PNG of the world and the path."""
        body = await run_in_threadpool(export.png_job(self.session))
        return _download(body, "image/png", "snapshot.png")

    @_one_at_a_time
    async def animation(self, _: Request) -> Response:
        """The run so far as an animated GIF, as ``situated run --animate`` draws it."""
        try:
            body = await run_in_threadpool(export.animation_job(self.session))
        except SituatedError as err:
            return PlainTextResponse(str(err), status_code=409, headers=_HEADERS)
        return _download(body, "image/gif", "run.gif")

    @_one_at_a_time
    async def scenario(self, _: Request) -> Response:
        """The world (with its events), the plan and the rule programs, as a zip ``situated run`` opens."""
        return _download(scenario_export.scenario_zip(self.session), "application/zip", "scenario.zip")

    async def live(self, websocket: WebSocket) -> None:
        """One page's connection: frames go out, edits and controls come in."""
        session = self.session
        if not _same_origin(websocket):
            await _refuse(websocket, "pages of other sites may not connect")
            return
        if len(session.watchers) >= session.limits.pages:
            # Accepted first: a connection closed before it is accepted reaches the page as a
            # failed handshake, without the reason.
            await websocket.accept()
            reason = f"too many pages are watching (at most {session.limits.pages}); close one and reload"
            with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):  # gone meanwhile
                await websocket.close(code=TRY_AGAIN_LATER, reason=reason)
            return
        await websocket.accept()
        watcher = session.attach()
        sender = asyncio.create_task(_send_frames(websocket, session, watcher))
        try:
            await _receive_messages(websocket, session, watcher, Allowance(session.limits))
        finally:
            session.detach(watcher)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError, OSError):
                await sender


def _download(body: bytes | str, media: str, name: str) -> Response:
    headers = {**_HEADERS, "Content-Disposition": f'attachment; filename="{name}"'}
    return Response(body, media_type=media, headers=headers)


def create_app(session: Session, hosts: Iterable[str] = ()) -> Starlette:
    """The Starlette app serving ``session``; its lifespan runs the simulation loop.

    It answers requests for :data:`LOCAL_HOSTS` and the host names in ``hosts`` (the address it
    listens on, and any name it is reached by); any other ``Host`` is refused with 403.
    """
    h = _Handlers(session)
    routes = [
        Route("/", h.index),
        Route("/static/{name}", h.static),
        Route("/export/world.yaml", h.world_file),
        Route("/export/trace.csv", h.trace_file),
        Route("/export/snapshot.png", h.snapshot),
        Route("/export/run.gif", h.animation),
        Route("/export/scenario.zip", h.scenario),
        Route("/export/recording.parquet", h.recording_file),
        WebSocketRoute("/ws", h.live),
    ]
    middleware = [Middleware(_TrustedHosts, allowed_hosts=host_patterns(hosts))]
    return Starlette(routes=routes, middleware=middleware, lifespan=h.lifespan)


async def _receive_messages(
    websocket: WebSocket, session: Session, watcher: Watcher, allowance: Allowance
) -> None:
    """Apply each message from the page; a bad one is answered with an error and changes nothing.

    A message beyond the page's allowance is held until the allowance has a unit for it, and
    the page is not read meanwhile (see :mod:`situated.web.limits`). A page held back for
    :attr:`~situated.web.limits.Limits.patience` seconds in all, its allowance never full in
    between, is disconnected with the reason.
    """
    limits = session.limits
    held = 0.0  # seconds this page's messages were held since its allowance was last full
    while True:
        # A turn of the event loop for everyone else between any two messages: a receive finds
        # the next message waiting, without suspending, as long as the page keeps sending, so a
        # page sending fast enough would otherwise hold the loop, and the simulation, for ever.
        await asyncio.sleep(0)
        event = await websocket.receive()
        if event["type"] == "websocket.disconnect":
            return
        text: str | bytes | None = event.get("text")
        if text is None:
            text = event.get("bytes")
        if text is None:
            continue
        while (delay := allowance.delay()) > 0:
            if held >= limits.patience:
                reason = f"too many messages: held back {held:.0f} s in all; reload to connect again"
                with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):  # gone meanwhile
                    await websocket.close(code=POLICY_VIOLATION, reason=reason)
                return
            wait = min(delay, limits.patience - held, 1.0)
            await asyncio.sleep(wait)
            held += wait
        if allowance.full:
            held = 0.0
        allowance.admit()
        try:
            session.carry_out(text, watcher)
        finally:
            allowance.done()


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
