"""The simulation the server runs, and what each watching page is sent.

One :class:`Session` holds the world, the robot and its :class:`~situated.Runner`.
It is the one object the server (and the notebook widget) drives; the work
is done by the modules beside it, one per concern:

* :mod:`~situated.web.pacing`: when ticks run, at a set speed or in full-speed slices;
* :mod:`~situated.web.dispatch`: carrying out a page's messages;
* :mod:`~situated.web.planedit`: the plan editor's edits;
* :mod:`~situated.web.frames`: the pages (:class:`Watcher`) and the frames they are sent;
* :mod:`~situated.web.timelines`: the levels, their timelines, and the history kept.

The session asks the top layer what its plan is and whether it may be edited
through :class:`~situated.delivery.PlanLayer`, whichever controller runs it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from enum import Enum
from typing import TYPE_CHECKING, Any

from situated.body import VirtualBody
from situated.delivery import (
    DeliveryBody,
    PlanLayer,
    PlanReport,
    as_plan_layer,
    delivery_robot,
    plan_finished,
)
from situated.delivery.rules import rule_robot
from situated.delivery.scenario import Scenario
from situated.errors import SituatedError
from situated.runner import Runner, RunResult, StopReason
from situated.trace import Trace
from situated.web import dispatch, frames, pacing, planedit, rewind, timelines
from situated.web import protocol as msg
from situated.web.axioms import LiveRules
from situated.web.frames import (
    MAX_FPS,
    MAX_FPS_FULL_SPEED,
    MAX_FRAME_POINTS,
    MAX_FRAME_POINTS_FULL_SPEED,
    OUTBOX_SIZE,
    Watcher,
)
from situated.web.limits import Limits
from situated.web.pacing import NORMAL_SPEED
from situated.web.timelines import LevelView
from situated.world import World
from situated.world_script import scripted_column

if TYPE_CHECKING:
    from situated.delivery import BodyPercept
    from situated.delivery.recording import WorldSource

__all__ = [
    "MAX_FPS",
    "MAX_FPS_FULL_SPEED",
    "MAX_FRAME_POINTS",
    "MAX_FRAME_POINTS_FULL_SPEED",
    "NORMAL_SPEED",
    "OUTBOX_SIZE",
    "ControllerKind",
    "LevelView",
    "RobotBuilder",
    "Session",
    "Status",
    "Watcher",
]


class ControllerKind(Enum):
    """What the robot's middle and top layers are written in."""

    PYTHON = "python"
    """Situated's Python layers (:func:`situated.delivery.delivery_robot`)."""
    RULES = "rules"
    """The seed's rules (:func:`situated.delivery.rules.rule_robot`)."""


#: Builds a robot in a world following a plan, with keywords ``body`` and ``middle``; returns its top layer.
RobotBuilder = Callable[..., VirtualBody[PlanReport, None]]

_ROBOTS: dict[ControllerKind, RobotBuilder] = {
    ControllerKind.PYTHON: delivery_robot,
    ControllerKind.RULES: rule_robot,
}


class Status(Enum):
    """Whether the simulation runs, and why not."""

    PLAYING = "playing"
    """Ticks run at the chosen speed."""
    PAUSED = "paused"
    """Stopped by the user, or not started."""
    FINISHED = "finished"
    """The plan is done: its last location was reached or given up on."""
    CRASHED = "crashed"
    """The robot crashed into a wall; reset to go on."""
    FAILED = "failed"
    """A tick raised an error (shown to every page); edit the world or reset."""


class Session:
    """A delivery robot running in a world that pages watch and edit."""

    def __init__(  # noqa: PLR0913 - the scenario, the plan, and keyword-only settings
        self,
        scenario: Scenario,
        plan: Sequence[str] | None = None,
        *,
        controller: ControllerKind = ControllerKind.PYTHON,
        speed: float | None = NORMAL_SPEED,
        history: int = 200_000,
        limits: Limits | None = None,
        robot: RobotBuilder | None = None,
        rules: LiveRules | None = None,
        world_source: WorldSource | None = None,
    ) -> None:
        """Build the robot for ``scenario`` following ``plan`` (the scenario's own by default).

        ``controller`` says whether its middle and top layers are Python or
        rules. ``history`` is how many recent ticks of traces are kept for the
        timelines and the exports; older ticks are forgotten so a long run at
        full speed does not fill the memory. ``limits`` is what the pages may
        ask of the server (:class:`~situated.web.limits.Limits`). ``robot``
        builds a robot of one's own instead: it is called as
        ``robot(world, plan, body=..., middle=...)``, like
        :func:`~situated.delivery.delivery_robot`, and returns a top layer
        that is a :class:`~situated.delivery.PlanLayer` on a
        :class:`~situated.delivery.DeliveryBody` (``controller`` is then only
        what the pages are told). ``rules`` holds the rule layers' programs
        that the page edits (:mod:`situated.web.axioms`); with the rules
        controller and no ``robot`` they are the shipped programs.
        ``world_source`` is the world file's text, for the recording a page
        may export (:func:`situated.web.replay.recording_job`).
        """
        if rules is None and robot is None and controller is ControllerKind.RULES:
            rules = LiveRules()
        self.rules = rules
        if rules is not None:
            robot = rules.build
        self.scenario = scenario
        self.world_source = world_source
        self.limits = limits if limits is not None else Limits()
        self.world: World = scenario.world
        self.plan = self.world.check_plan(scenario.plan if plan is None else plan)
        self.controller = controller
        self._robot = robot
        self.history = history
        self.pacer = pacing.Pacer(speed)
        self._changed = self.pacer.changed
        self.status = Status.PAUSED
        self.message = ""
        self.epoch = 0
        self.edits = 0  # belief-state edits, which the world's version does not count
        self.watchers: set[Watcher] = set()
        self._numbers = 0
        self._cache = frames.Cache()
        #: Snapshots and the pages' edits, to step back (see :mod:`situated.web.rewind`).
        self.rewind = rewind.Rewind()
        self._build(self.plan)

    def _build(self, plan: Sequence[str]) -> None:
        """A new robot following ``plan``, its runner, and the levels the panels show."""
        self.rewind.start(self, plan)
        self._make_robot(plan)

    def _make_robot_again(self, plan: Sequence[str]) -> None:
        """The robot built again to go back to a tick (see rewind), rule layers with their first programs.

        The programs applied since are swapped in again at their ticks, so the run is what it was.
        """
        if self.rules is not None:
            self.rules.rewound()
        self._make_robot(plan)

    def _make_robot(self, plan: Sequence[str]) -> None:
        """A robot following ``plan`` in the session's world, its runner, and the levels the panels show."""
        sc = self.scenario
        build = self._robot if self._robot is not None else _ROBOTS[self.controller]
        # A scripted world's events reach the body the builder makes (a builder of one's own
        # need not take them when there are none).
        scripted = {"script": sc.script} if sc.script else {}
        robot = build(self.world, plan, body=sc.body, middle=sc.middle, **scripted)
        top = as_plan_layer(robot)
        runner: Runner[PlanReport] = Runner(robot)
        body = runner.body
        if not isinstance(body, DeliveryBody):  # the map draws a delivery robot's pose and whisker
            raise SituatedError(f"{robot!r}: the viewer shows a robot whose body is a DeliveryBody")
        self.robot: VirtualBody[PlanReport, None] = robot
        self.top: PlanLayer = top
        self.runner = runner
        self._body = body
        # The page edits the world too: an event that no longer fits the world is skipped, not fatal.
        self._events = scripted_column(body)
        self._cache.clear()
        self.levels = timelines.levels_of(self.runner)

    # -- watchers --------------------------------------------------------------

    def attach(self) -> Watcher:
        """A new page starts watching."""
        self._numbers += 1
        w = Watcher(self._numbers)
        self.watchers.add(w)
        return w

    def detach(self, watcher: Watcher) -> None:
        """A page went away."""
        self.watchers.discard(watcher)

    def _notify_all(self) -> None:
        for w in self.watchers:
            w.notify()

    def _broadcast(self, message: dict[str, Any]) -> None:
        for w in self.watchers:
            w.post(message)

    def wake(self) -> None:
        """Something changed: the loop looks again, and every page's next frame is due."""
        self._changed.set()
        self._notify_all()

    # -- running ---------------------------------------------------------------

    @property
    def speed(self) -> float | None:
        """Ticks per second asked for; ``None`` runs as fast as possible."""
        return self.pacer.speed

    @speed.setter
    def speed(self, ticks_per_second: float | None) -> None:
        self.pacer.speed = ticks_per_second

    @property
    def playing(self) -> bool:
        """Whether ticks are running."""
        return self.status is Status.PLAYING

    def play(self) -> None:
        """Run ticks at the chosen speed (from :meth:`run`'s loop)."""
        self._stop(Status.PLAYING, "")

    def pause(self) -> None:
        """Stop running ticks, if they were running."""
        if self.playing:
            self._stop(Status.PAUSED, "")

    def step(self, ticks: int) -> int:
        """Pause, then run up to ``ticks`` ticks now."""
        self._stop(Status.PAUSED, "")
        return self.advance(ticks)

    def advance(self, ticks: int) -> int:
        """Run up to ``ticks`` ticks now; stop early when the plan is finished or the robot crashed."""
        runner = self.runner
        try:
            rules = self.rules
            # As runner.run(ticks, plan_finished), with snapshots taken on the way (see rewind).
            if rules is None:
                result = self.rewind.run(self, ticks, dispatch.apply_edit)
            else:  # programs from a page: a run that stops making progress is stopped (situated.web.axioms)
                with rules.watch_ticks(self):
                    result = self.rewind.run(self, ticks, dispatch.apply_edit)
        except SituatedError as err:
            self._stop(Status.FAILED, str(err))
            self._broadcast({"type": "error", "message": f"tick {runner.tick + 1}: {err}"})
            return 0
        self.pacer.ticks_run += result.ticks
        if result.reason is StopReason.UNTIL:
            report = result.report
            crashed = report is not None and report.crashed
            self._stop(
                Status.CRASHED if crashed else Status.FINISHED,
                f"crashed at tick {runner.tick}" if crashed else f"plan finished at tick {runner.tick}",
            )
        timelines.forget_old_ticks(runner, self.history)
        return result.ticks

    def run_ticks(self, ticks: int) -> RunResult[PlanReport]:
        """``runner.run(ticks, plan_finished)``; the rule layers' programs due are swapped in at their ticks.

        Those are an exported run's, and those applied before a step back (see :meth:`_make_robot_again`).
        """
        rules = self.rules
        if rules is not None and rules.pending:
            return rules.run(self, ticks)
        return self.runner.run(ticks, plan_finished)

    def seek(self, tick: int) -> None:
        """Pause, then go to ``tick``: forward by running, back through snapshots (situated.web.rewind)."""
        self._stop(Status.PAUSED, "")
        now = self.runner.tick
        if tick > now + msg.MAX_STEP_TICKS:
            # Far ahead: from a snapshot there (a step back's, or a replay's), if one is near enough.
            snap = self.rewind.snapshots.at_or_before(tick)
            if snap is None or snap.tick <= now or tick - snap.tick > msg.MAX_STEP_TICKS:
                raise SituatedError(f"tick {tick}: at most {msg.MAX_STEP_TICKS:,} ticks ahead (now {now})")
            self.rewind.go_back(self, tick, dispatch.apply_edit)
        elif tick > now:
            # Each run stops at a tick the plan is finished at, as stepping does; a seek goes on to its tick.
            while self.runner.tick < tick and self.advance(tick - self.runner.tick):
                pass
        elif tick < now:
            self.rewind.go_back(self, tick, dispatch.apply_edit)

    def rewind_json(self) -> dict[str, Any]:
        """The ticks the timeline reaches: ``first`` (the oldest snapshot) to ``last`` (``None``: now)."""
        return {"first": self.rewind.first_tick, "last": None}

    def _stop(self, status: Status, message: str) -> None:
        self.status = status
        self.message = message

    def _full_speed_slice(self) -> None:
        """Run ticks for a slice of time (see :meth:`~situated.web.pacing.Pacer.full_speed_slice`)."""
        self.pacer.full_speed_slice(lambda: self.playing, self.advance)

    async def run(self) -> None:
        """The simulation loop; it runs until cancelled (when the server stops)."""
        await self.pacer.run(
            lambda: self.playing,
            self.advance,
            self._full_speed_slice,
            self._notify_all,
        )

    def reset(self) -> None:
        """Back to tick 0 with the starting plan; world edits are kept, traces are cleared."""
        # Locations deleted since the start are left out of the plan.
        locations = self.world.locations
        # The world's scripted events are undone, and replayed as the ticks come again.
        player = getattr(self.runner.body, "player", None)
        if player is not None:
            player.undo()
        self._build(tuple(name for name in self.plan if name in locations))
        self.epoch += 1
        self._stop(Status.PAUSED, "")

    # -- messages --------------------------------------------------------------

    def parse(self, text: str | bytes) -> msg.Message:
        """Validate a message from a page against the live world; :class:`ProtocolError` if bad."""
        return msg.parse_message(text, self.world, [v.name for v in self.levels])

    def handle(self, m: msg.Message) -> dict[str, Any] | None:
        """Carry out a validated message; return a reply for the sender only, if there is one.

        Raises :class:`SituatedError` when the message cannot be carried out now.
        """
        return dispatch.handle(self, m)

    def carry_out(self, text: str | bytes, watcher: Watcher) -> None:
        """Parse and handle one message from ``watcher``'s page; it gets the reply, or a one-line error."""
        ref = None
        try:
            message = self.parse(text)
            ref = message.ref
            reply = self.handle(message)
        except msg.ProtocolError as err:
            watcher.post({"type": "error", "message": str(err), "ref": msg.ref_of(text)})
        except SituatedError as err:
            watcher.post({"type": "error", "message": str(err), "ref": ref})
        else:
            if reply is not None:
                watcher.post(reply)

    # -- the plan: the top layer's belief state ----------------------------------

    @property
    def plan_editable(self) -> bool:
        """Whether the page may edit the plan (see :meth:`~situated.delivery.PlanLayer.plan_editing`)."""
        return self.top.plan_editing().editable

    def plan_list(self) -> list[str]:
        """The plan as the editor shows it: the current goal (if any) first, then ``to_do``."""
        return list(self.top.plan_view().entries)

    def edit_plan(self, m: planedit.PlanEdit) -> None:
        """Carry out a plan editor's insert, remove or move on the plan as it is now."""
        self._check_editable()
        self.set_plan(planedit.edited(self.plan_list(), m))

    def set_plan(self, names: Sequence[str]) -> None:
        """Make ``names`` the plan: the first is the current goal, the rest ``to_do``.

        This edits the top layer's belief state (see
        :meth:`~situated.delivery.PlanLayer.set_plan`); a finished run is
        paused again, so that play sends the robot on.
        """
        self._check_editable()
        self.world.check_plan(names)
        self.top.set_plan(names)
        self.edits += 1
        if self.status is Status.FINISHED:
            self._stop(Status.PAUSED, "")

    def _check_editable(self) -> None:
        editing = self.top.plan_editing()
        if not editing.editable:
            raise SituatedError(editing.reason)

    # -- what pages are sent -------------------------------------------------------

    def hello(self) -> dict[str, Any]:
        """Sent once to a new page: what does not change while the server runs."""
        editing = self.top.plan_editing()
        return {
            "type": "hello",
            "source": self.scenario.source,
            "hierarchy": repr(self.robot),
            "controller": self.controller.value,
            "plan_editable": editing.editable,
            "plan_readonly_reason": None if editing.editable else editing.reason,
            "levels": [{"name": v.name, "period": v.level.period} for v in self.levels],
            "limits": {
                "max_message_bytes": msg.MAX_MESSAGE_BYTES,
                "max_step_ticks": msg.MAX_STEP_TICKS,
                "max_timeline_rows": msg.MAX_TIMELINE_ROWS,
                "max_walls": self.limits.walls,
                "max_locations": self.limits.locations,
                "messages_per_second": self.limits.rate,
                "burst": self.limits.burst,
            },
            "speed": self.speed,
            "normal_speed": NORMAL_SPEED,
            "rules_editor": self.rules is not None,
        }

    def world_json(self) -> dict[str, Any]:
        """The world's walls, locations and start pose."""
        return frames.world_json(self.world)

    def ticks_per_second(self) -> float:
        """Ticks run per second, measured over about the last second."""
        return self.pacer.ticks_per_second()

    def frame(self, watcher: Watcher) -> dict[str, Any]:
        """Everything that changed for ``watcher`` since its last frame."""
        world = self.world
        stamp = (self.epoch, self.runner.tick, world.version, self.edits, self.status, self.speed)
        out: dict[str, Any] = dict(self._cache.get("frame", stamp, self._frame_common))
        if watcher.world_version != world.version:
            out["world"] = self._cache.get("world", world.version, self.world_json)
            watcher.world_version = world.version
        reset = watcher.epoch != self.epoch
        if reset:
            watcher.epoch = self.epoch
            watcher.path_tick = 0
        limit = MAX_FRAME_POINTS if self.speed is not None else MAX_FRAME_POINTS_FULL_SPEED
        points, watcher.path_tick = self._path_since(watcher.path_tick, limit)
        out["path"] = {"reset": reset, "points": points}
        out["tps"] = round(self.ticks_per_second())
        out["ticks_run"] = self.pacer.ticks_run
        return out

    def _frame_common(self) -> dict[str, Any]:
        return {
            "type": "frame",
            "tick": self.runner.tick,
            "status": self.status.value,
            "message": self.message,
            "speed": self.speed,
            "robot": frames.robot_json(self._body),
            **frames.plan_json(self.top.plan_view()),
            "levels": self.level_panels(),
            "rewind": self.rewind_json(),
        }

    def _path_since(self, tick: int, limit: int = MAX_FRAME_POINTS) -> tuple[list[int], int]:
        """The path points after ``tick`` (see :func:`~situated.web.frames.path_since`)."""
        trace: Trace[BodyPercept] = self.runner.boundaries[0].percepts
        return frames.path_since(trace, tick, limit)

    def level_panels(self) -> list[dict[str, Any]]:
        """For each level, bottom first: its latest traffic across both boundaries and its belief state."""
        return frames.level_panels(self.levels, self.runner.boundaries)

    def timeline(self, level: str, first_row: int | None, count: int) -> dict[str, Any]:
        """Rows of a level's traces, one per tick it ran; see :class:`~situated.web.protocol.Timeline`."""
        return timelines.timeline(self.levels, self.runner.boundaries, level, first_row, count, self._events)
