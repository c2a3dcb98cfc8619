"""The widget: the viewer of ``situated serve`` in a notebook, driving a Session from the kernel.

The kernel (ipykernel) runs an asyncio event loop between and around cells. The widget runs the
session's own simulation loop there (:meth:`~situated.web.Session.run`, the same pacing as the
server's), and a sender that sends the viewer its latest frame over the widget's comm when one is
due, as the server's sender does over a WebSocket. Messages from the viewer go through the same
:meth:`~situated.web.Session.parse` and :meth:`~situated.web.Session.handle`.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any, ClassVar, Final

import anywidget

from situated._files import atomic_write
from situated.errors import SituatedError
from situated.notebook._bundle import css, esm
from situated.runner import Boundary, Runner
from situated.web import Session
from situated.web import export as exports
from situated.web.session import MAX_FPS, Watcher
from situated.world import World

__all__ = ["FULL_SPEED_FPS", "RobotWidget"]

#: Most frames a second sent at full speed. The page of ``situated serve`` gets 10 (a frame there
#: covers thousands of ticks); the widget is one view and is meant to be drawn at 30 or more. The
#: session runs ticks in slices of 25 ms and a frame can only go out between two, so the bound is
#: set above one frame a slice, so that every slice is followed by a frame, where a bound of 30
#: would skip one slice in four (docs/notebook.md has the figures).
FULL_SPEED_FPS: Final = 45.0
#: How often, in seconds, the widget looks for changes a cell made while it is not playing (a wall
#: added, ticks run by ``widget.runner.run``) and then sends a frame showing them.
LOOK_EVERY: Final = 0.25
#: The exports the viewer offers, and their media types.
EXPORTS: Final = {
    "world.yaml": "application/yaml",
    "trace.csv": "text/csv",
    "snapshot.png": "image/png",
    "run.gif": "image/gif",
}


class RobotWidget(anywidget.AnyWidget):
    """The live robot in a notebook: the web viewer's page, driven from the kernel.

    Make one with :func:`situated.notebook.show`. ``session`` is the simulation; ``runner``,
    ``world``, ``robot``, ``traces`` and ``belief_states`` are its live objects.
    """

    _esm: ClassVar[str] = esm()
    _css: ClassVar[str] = css()

    def __init__(self, session: Session, **kwargs: Any) -> None:
        """Show ``session``; its loop starts at once when there is an event loop running (a kernel's)."""
        super().__init__(**kwargs)
        self.session = session
        self._watcher: Watcher = session.attach()
        self._tasks: list[asyncio.Task[None]] = []
        self._exporting = False
        self._shown: object = None  # what the last frame sent showed (see _stamp)
        self.on_msg(self._on_message)
        with contextlib.suppress(RuntimeError):  # no loop: a script, not a kernel
            self.start(asyncio.get_running_loop())

    # -- what a cell reads ------------------------------------------------------------

    @property
    def runner(self) -> Runner[Any]:
        """The runner: its ``tick``, its ``boundaries`` (the traces) and the robot."""
        return self.session.runner

    @property
    def world(self) -> World:
        """The world the robot is in; edit it and the widget shows it at the next tick."""
        return self.session.world

    @property
    def robot(self) -> Any:
        """The robot's top layer."""
        return self.session.robot

    @property
    def traces(self) -> tuple[Boundary, ...]:
        """The percept and command traces at each boundary, body first (``runner.boundaries``)."""
        return self.session.runner.boundaries

    @property
    def belief_states(self) -> dict[str, Any]:
        """Each layer's belief state now, by the layer's name, lowest first."""
        return {layer.name: layer.state for layer in self.session.runner.layers}

    # -- what a cell does ---------------------------------------------------------------

    def play(self) -> None:
        """Start running, at the current speed."""
        self._carry_out({"type": "play"})

    def pause(self) -> None:
        """Stop running."""
        self._carry_out({"type": "pause"})

    def step(self, ticks: int = 1) -> None:
        """Run ``ticks`` ticks now, then pause."""
        self._carry_out({"type": "step", "ticks": ticks})

    def reset(self) -> None:
        """Back to tick 0 with the starting plan; edits to the world are kept."""
        self._carry_out({"type": "reset"})

    def set_speed(self, ticks_per_second: float | None) -> None:
        """Ticks per second; ``None`` runs as fast as it can."""
        self._carry_out({"type": "speed", "ticks_per_second": ticks_per_second})

    def save_animation(self, path: str | Path) -> Path:
        """Write the run so far as the GIF ``situated run --animate`` writes; the path written."""
        out = Path(path)
        data = exports.animation_job(self.session)()
        atomic_write(out, lambda tmp: tmp.write_bytes(data))
        return out

    # -- the loops ------------------------------------------------------------------------

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        """Run the simulation and the sender in ``loop`` (done when made, in a kernel)."""
        if self._tasks:
            return
        for name, make in (
            ("simulation", self.session.run),
            ("frames", self._send_frames),
            ("cells", self._look_for_changes),
        ):
            self._tasks.append(loop.create_task(_quietly(make), name=f"situated-widget-{name}"))

    def close(self) -> None:
        """Stop the loops and close the widget's comm."""
        for task in self._tasks:
            task.cancel()
        self._tasks.clear()
        self.session.detach(self._watcher)
        super().close()

    def _stamp(self) -> tuple[object, ...]:
        s = self.session
        return (s.runner, s.runner.tick, s.epoch, s.world.version, s.edits, s.status, s.speed)

    async def _look_for_changes(self) -> None:
        """Show what a cell changed while nothing else would: paused, or between a run's frames."""
        while True:
            await asyncio.sleep(LOOK_EVERY)
            if self._stamp() != self._shown:
                self._watcher.notify()

    async def _send_frames(self) -> None:
        """Send the viewer its replies, and its latest frame when one is due (see the server's sender).

        It waits only for the watcher's ``wake``, set by the simulation loop after each slice of
        ticks; a timer is set only for a frame held back for the rate.
        """
        loop = asyncio.get_running_loop()
        next_frame = 0.0
        timer: asyncio.TimerHandle | None = None
        watcher = self._watcher
        while True:
            await watcher.wake.wait()
            watcher.wake.clear()
            while watcher.outbox:
                self._deliver(watcher.outbox.popleft())
            if not watcher.frame_due:
                continue
            if timer is not None:
                timer.cancel()
                timer = None
            now = loop.time()
            if now < next_frame:
                timer = loop.call_at(next_frame, watcher.wake.set)
                continue
            watcher.frame_due = False
            interval = 1.0 / (MAX_FPS if self.session.speed is not None else FULL_SPEED_FPS)
            next_frame = max(next_frame + interval, now + interval / 2)
            self._shown = self._stamp()
            self._deliver(self.session.frame(watcher))

    # -- messages ---------------------------------------------------------------------------

    def _deliver(self, message: dict[str, Any], buffers: list[bytes] | None = None) -> None:
        self.send(message, buffers)

    def _on_message(self, _: object, content: Any, buffers: list[bytes]) -> None:
        """A message from a view: the viewer's protocol, or the widget's own two."""
        del buffers
        kind = content.get("type") if isinstance(content, dict) else None
        if kind == "connect":
            # A view (re)opened: it starts from nothing, so it gets the hello and a frame with the whole
            # world and path, as a new page does (every view of the widget gets them, and starts again).
            watcher = self._watcher
            watcher.epoch = watcher.world_version = -1
            watcher.path_tick = 0
            watcher.outbox.clear()
            watcher.post(self.session.hello())
            watcher.notify()
        elif kind == "export":
            self._spawn(self._export(content.get("name")))
        else:
            self._carry_out(content)

    def _carry_out(self, content: object) -> None:
        """Handle one message, as the server does; the viewer gets the reply, or an error."""
        self.session.carry_out(json.dumps(content, allow_nan=False), self._watcher)

    def _spawn(self, work: Coroutine[Any, Any, None]) -> None:
        task = asyncio.get_running_loop().create_task(work)
        self._tasks.append(task)
        task.add_done_callback(self._tasks.remove)

    async def _export(self, name: object) -> None:
        """Send the viewer an export's bytes; the slow ones are made in a thread, one at a time."""
        if not isinstance(name, str) or name not in EXPORTS:
            self._watcher.post(
                {"type": "error", "message": f"no export {name!r}: expected one of {', '.join(EXPORTS)}"}
            )
            return
        if self._exporting:
            self._watcher.post({"type": "error", "message": "busy with another export; try again"})
            return
        self._exporting = True
        try:
            jobs: dict[str, Callable[[Session], Callable[[], bytes]]] = {
                "trace.csv": exports.trace_job,
                "snapshot.png": exports.png_job,
                "run.gif": exports.animation_job,
            }
            if name == "world.yaml":
                data = exports.world_yaml(self.session).encode()
            else:
                data = await asyncio.get_running_loop().run_in_executor(None, jobs[name](self.session))
            self._deliver({"type": "file", "name": name, "media": EXPORTS[name]}, [data])
        except SituatedError as err:
            self._watcher.post({"type": "error", "message": str(err)})
        finally:
            self._exporting = False


async def _quietly(make: Callable[[], Coroutine[Any, Any, None]]) -> None:
    """Run a loop until cancelled (the widget closed, the kernel stopping)."""
    with contextlib.suppress(asyncio.CancelledError):
        await make()
