"""The simulation the server runs, and what each watching page is sent.

One :class:`Session` holds the world, the robot and its :class:`~situated.Runner`.
Its loop (:meth:`Session.run`) runs in the server's event loop: at a set speed it
runs the ticks that are due, and at full speed it runs batches of ticks for a
few milliseconds at a time before letting the server answer its pages.

Pages are :class:`Watcher` objects. The loop never waits for one: it only
marks a watcher's next frame as due. Each watcher's sender takes the *latest*
state when it is ready, so a slow page gets fewer frames (each carrying every
path point since its last one), and never holds the simulation back.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import itertools
import math
import operator
import time
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

from situated.delivery import (
    BodyPercept,
    DeliveryBody,
    MiddleLayer,
    PlanReport,
    TopLayer,
    TopState,
    delivery_robot,
    plan_finished,
)
from situated.delivery.rules import TopRules, rule_robot
from situated.delivery.scenario import Scenario
from situated.errors import SituatedError
from situated.geometry import Point
from situated.runner import Runner, StopReason
from situated.trace import Trace
from situated.web import protocol as msg
from situated.web.describe import describe_body, describe_state, format_value
from situated.web.limits import Limits
from situated.world import World
from situated.world_script import scripted_column

__all__ = ["Controller", "Session", "Status", "Watcher"]

#: Speed a session starts at, in ticks per second.
NORMAL_SPEED = 30.0
#: At full speed, how long the loop runs ticks before letting the server answer pages.
SLICE_SECONDS = 0.025
#: Most ticks per call to the runner at full speed; the calls are sized to fill a slice.
MAX_BATCH_TICKS = 20_000
#: Ticks per second assumed before the first full-speed slice has measured the real rate.
FIRST_GUESS_TPS = 5000.0
#: Most frames per second sent to one page.
MAX_FPS = 60.0
#: Most frames per second sent to one page at full speed. A frame there covers thousands of ticks, so
#: one picture is unrelated to the next and more show nothing more; each costs the server and the browser.
MAX_FPS_FULL_SPEED = 10.0
#: Most path points in one frame; more are thinned, keeping whisker and crash marks.
MAX_FRAME_POINTS = 2000
#: Most path points in one frame at full speed, where a frame covers thousands of ticks.
MAX_FRAME_POINTS_FULL_SPEED = 500
#: Most replies (errors, timelines) waiting for one page; older ones are dropped.
OUTBOX_SIZE = 64

# A body percept's fields, and the factors of the path's encoding (see Session._path_since).
_X, _Y, _WHISKER, _CRASHED = (operator.itemgetter(k) for k in (0, 1, 3, 4))
_HUNDRED = 100.0
_TWO = 2


class Controller(Enum):
    """What the robot's middle and top layers are written in."""

    PYTHON = "python"
    """Situated's Python layers (:func:`situated.delivery.delivery_robot`)."""
    RULES = "rules"
    """The seed's rules (:func:`situated.delivery.rules.rule_robot`)."""


#: Why the page cannot edit the plan of a robot whose top layer is rules.
RULES_PLAN_READONLY = (
    "the plan cannot be edited with the rules controller: to_do is a fluent the top layer's rules"
    " derive, not an input, so it can only change by the rules; use --controller python to edit it"
)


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


class Watcher:
    """One page watching the session: its next frame is due when ``wake`` is set."""

    def __init__(self, number: int) -> None:
        """A new page has seen nothing yet."""
        self.number = number
        self.wake = asyncio.Event()
        self.wake.set()  # its first frame is due at once
        self.frame_due = True
        self.outbox: collections.deque[dict[str, Any]] = collections.deque(maxlen=OUTBOX_SIZE)
        self.epoch = -1  # the run (since the last reset) its path belongs to
        self.path_tick = 0  # the last tick whose path point it has
        self.world_version = -1

    def post(self, message: dict[str, Any]) -> None:
        """Queue a reply; the oldest is dropped if the page is too far behind."""
        self.outbox.append(message)
        self.wake.set()

    def notify(self) -> None:
        """Mark a frame as due."""
        self.frame_due = True
        self.wake.set()


@dataclass(frozen=True, slots=True)
class LevelView:
    """Where one level's traces are: the boundary below it and the one above."""

    name: str
    level: Any
    below: int | None
    """Index of the boundary between this level and the one below (``None`` for the body)."""
    above: int
    """Index of the boundary between this level and the one above."""


def _location_name(item: object) -> str:
    """The location of a to_do item of the seed's rules, ``goto(Location)``."""
    args = getattr(item, "args", None)
    if getattr(item, "functor", None) == "goto" and isinstance(args, tuple) and len(args) == 1:
        name = getattr(args[0], "name", None)
        return name if isinstance(name, str) else str(args[0])
    return str(item)


def _last(trace: Trace[Any] | None) -> object:
    if trace is None or not trace.data:
        return None
    return trace.data[-1]


def _drop_before(trace: Trace[Any], tick: int) -> None:
    """Forget the values recorded before ``tick``, keeping the same list (the runner appends to it)."""
    k = (tick - trace.start + trace.period - 1) // trace.period
    if k > 0:
        k = min(k, len(trace.data))
        del trace.data[:k]
        trace.start += k * trace.period


class Session:
    """A delivery robot running in a world that pages watch and edit."""

    def __init__(  # noqa: PLR0913 - the scenario, the plan, and keyword-only settings
        self,
        scenario: Scenario,
        plan: Sequence[str] | None = None,
        *,
        controller: Controller = Controller.PYTHON,
        speed: float | None = NORMAL_SPEED,
        history: int = 200_000,
        limits: Limits | None = None,
    ) -> None:
        """Build the robot for ``scenario`` following ``plan`` (the scenario's own by default).

        ``controller`` says whether its middle and top layers are Python or
        rules. ``history`` is how many recent ticks of traces are kept for the
        timelines and the exports; older ticks are forgotten so a long run at
        full speed does not fill the memory. ``limits`` is what the pages may
        ask of the server (:class:`~situated.web.limits.Limits`).
        """
        self.scenario = scenario
        self.limits = limits if limits is not None else Limits()
        self.world: World = scenario.world
        self.plan = self.world.check_plan(scenario.plan if plan is None else plan)
        self.controller = controller
        self.history = history
        self.speed = speed
        self.status = Status.PAUSED
        self.message = ""
        self.epoch = 0
        self.edits = 0  # belief-state edits, which the world's version does not count
        self.watchers: set[Watcher] = set()
        self._numbers = 0
        self._changed = asyncio.Event()
        self._tps = 0.0  # ticks per second measured over the last second
        self._tps_mark = (time.perf_counter(), 0)
        self._ticks_run = 0
        self._rate = FIRST_GUESS_TPS  # ticks per second at full speed, measured as it runs
        self._cache: dict[str, tuple[object, Any]] = {}
        self._build(self.plan)

    def _build(self, plan: Sequence[str]) -> None:
        """A new robot following ``plan``, its runner, and the levels the panels show."""
        sc = self.scenario
        self.top: TopLayer | TopRules
        if self.controller is Controller.RULES:
            self.top = rule_robot(self.world, plan, body=sc.body, middle=sc.middle, script=sc.script)
        else:
            self.top = delivery_robot(self.world, plan, body=sc.body, middle=sc.middle, script=sc.script)
        self.runner: Runner[PlanReport] = Runner(self.top)
        # The page edits the world too: an event that no longer fits the world is skipped, not fatal.
        self._events = scripted_column(self.runner.body)
        self._cache.clear()
        body = self.runner.body
        names = [body.name, *(layer.name for layer in self.runner.layers)]
        self.levels = tuple(
            LevelView(name, level, None if i == 0 else i - 1, i)
            for i, (name, level) in enumerate(zip(names, (body, *self.runner.layers), strict=True))
        )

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

    # -- running ---------------------------------------------------------------

    @property
    def playing(self) -> bool:
        """Whether ticks are running."""
        return self.status is Status.PLAYING

    def advance(self, ticks: int) -> int:
        """Run up to ``ticks`` ticks now; stop early when the plan is finished or the robot crashed."""
        runner = self.runner
        try:
            result = runner.run(ticks, plan_finished)
        except SituatedError as err:
            self._stop(Status.FAILED, str(err))
            self._broadcast({"type": "error", "message": f"tick {runner.tick + 1}: {err}"})
            return 0
        self._ticks_run += result.ticks
        if result.reason is StopReason.UNTIL:
            report = result.report
            crashed = report is not None and report.crashed
            self._stop(
                Status.CRASHED if crashed else Status.FINISHED,
                f"crashed at tick {runner.tick}" if crashed else f"plan finished at tick {runner.tick}",
            )
        self._forget_old_ticks()
        return result.ticks

    def _stop(self, status: Status, message: str) -> None:
        self.status = status
        self.message = message

    def _forget_old_ticks(self) -> None:
        body_trace = self.runner.boundaries[0].percepts
        # Trimming in chunks keeps the cost of moving the list negligible.
        if len(body_trace.data) * body_trace.period > self.history + max(1000, self.history // 10):
            cutoff = self.runner.tick - self.history + 1
            for b in self.runner.boundaries:
                _drop_before(b.percepts, cutoff)
                if b.commands is not None:
                    _drop_before(b.commands, cutoff)

    def _full_speed_slice(self) -> None:
        """Run ticks for about :data:`SLICE_SECONDS`, in as few calls to the runner as will fill it.

        Each call is sized from the rate the last ones ran at, so the runner's
        unrolled loop does the ticks with no Python in between; a controller
        a hundred times slower still gets slices of the same length.
        """
        clock = time.perf_counter
        start = clock()
        end = start + SLICE_SECONDS
        now = start
        while self.playing:
            want = min(max(1, int((end - now) * self._rate)), MAX_BATCH_TICKS)
            done = self.advance(want)
            then, now = now, clock()
            if done == want and now - then > 0.001:
                # Smoothed, so that one call the OS interrupted (it reads as slow) barely shrinks the next.
                self._rate = 0.7 * self._rate + 0.3 * done / (now - then)
            if end - now < 0.1 * SLICE_SECONDS:  # what is left of the slice is not worth another call
                break

    async def run(self) -> None:
        """The simulation loop; it runs until cancelled (when the server stops)."""
        loop = asyncio.get_running_loop()
        owed = 0.0
        last = loop.time()
        while True:
            if not self.playing:
                self._changed.clear()
                await self._changed.wait()
                owed, last = 0.0, loop.time()
                continue
            speed = self.speed
            if speed is None:
                self._full_speed_slice()
                self._notify_all()
                await asyncio.sleep(0)
                last = loop.time()
                continue
            now = loop.time()
            owed += (now - last) * speed
            last = now
            due = int(owed)
            if due:
                owed -= due
                most = max(1, math.ceil(speed * SLICE_SECONDS))
                if due > most:  # the machine cannot keep up: run late rather than pile up
                    due, owed = most, 0.0
                self.advance(due)
                self._notify_all()
            wait = min(max((1.0 - owed) / speed, 0.001), 0.05)
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), wait)

    # -- messages --------------------------------------------------------------

    def parse(self, text: str | bytes) -> msg.Message:
        """Validate a message from a page against the live world; :class:`ProtocolError` if bad."""
        return msg.parse_message(text, self.world, [v.name for v in self.levels])

    def handle(self, m: msg.Message) -> dict[str, Any] | None:  # noqa: C901, PLR0912 - one branch per message type
        """Carry out a validated message; return a reply for the sender only, if there is one.

        Raises :class:`SituatedError` when the message cannot be carried out now.
        """
        w = self.world
        reply: dict[str, Any] | None = None
        if isinstance(m, msg.Play):
            self._stop(Status.PLAYING, "")
        elif isinstance(m, msg.Pause):
            if self.playing:
                self._stop(Status.PAUSED, "")
        elif isinstance(m, msg.Step):
            self._stop(Status.PAUSED, "")
            self.advance(m.ticks)
        elif isinstance(m, msg.Reset):
            self.reset()
        elif isinstance(m, msg.Speed):
            self.speed = m.ticks_per_second
        elif isinstance(m, msg.AddWall):
            if len(w.walls) >= self.limits.walls:
                raise SituatedError(f"the world has {len(w.walls)} walls, as many as a page may add")
            w.add_wall(m.start, m.end)
        elif isinstance(m, msg.MoveWall):
            w.move_wall(m.id, m.start, m.end)
        elif isinstance(m, msg.RemoveWall):
            w.remove_wall(m.id)
        elif isinstance(m, msg.AddLocation):
            if len(w.locations) >= self.limits.locations:
                raise SituatedError(f"the world has {len(w.locations)} locations, as many as a page may add")
            w.set_location(m.name, m.at)
        elif isinstance(m, msg.MoveLocation):
            w.set_location(m.name, m.at)
        elif isinstance(m, msg.RemoveLocation):
            if m.name in self.plan_list():
                raise SituatedError(f"location {m.name!r} is in the plan; take it out of the plan first")
            w.remove_location(m.name)
        elif isinstance(m, msg.PlanInsert | msg.PlanRemove | msg.PlanMove):
            self._edit_plan(m)
        elif isinstance(m, msg.Timeline):
            reply = self.timeline(m.level, m.first_row, m.count)
        self._changed.set()
        self._notify_all()
        return reply

    def reset(self) -> None:
        """Back to tick 0 with the starting plan; the page's world edits are kept, traces are cleared.

        The world's scripted events are undone, and replayed as the ticks come again.
        """
        # Locations deleted since the start are left out of the plan.
        locations = self.world.locations
        plan = tuple(name for name in self.plan if name in locations)
        top = self.top
        if isinstance(top, TopLayer):
            top.plan = plan
            self.runner.reset()
        else:  # a rule program's plan is part of the program: build the robot again
            player = getattr(self.runner.body, "player", None)
            if player is not None:
                player.undo()
            self._build(plan)
        self.epoch += 1
        self._stop(Status.PAUSED, "")

    # -- the plan: the top layer's belief state ----------------------------------

    @property
    def plan_editable(self) -> bool:
        """Whether the page may edit the plan: only a Python top layer's belief state can be set."""
        return isinstance(self.top, TopLayer)

    def _goal_and_to_do(self) -> tuple[str | None, Sequence[str]]:
        """The top layer's current goal (``None`` before the first tick) and the locations after it."""
        top = self.top
        if isinstance(top, TopLayer):
            return top.state.goal, top.state.to_do
        # The rules keep them as fluents: goal_loc (situated's extension) and the seed's to_do.
        store = top.state.engine.fluents
        goal = store.latest("goal_loc")
        to_do = store.latest("to_do")
        items = to_do if isinstance(to_do, list | tuple) else []
        return (None if goal is None else str(goal)), [_location_name(item) for item in items]

    def plan_list(self) -> list[str]:
        """The plan as the editor shows it: the current goal (if any) first, then ``to_do``."""
        goal, to_do = self._goal_and_to_do()
        return ([goal] if goal is not None else []) + list(to_do)

    def _goal_point(self, goal: str | None) -> Point | None:
        """Where the robot heads: the goal location now, or for rules the goal_pos they derived."""
        top = self.top
        if goal is None:
            return None
        if isinstance(top, TopRules):
            # The seed's rules read at/2 when a leg starts, so a goal moved meanwhile is not followed.
            xy = top.state.engine.fluents.latest("goal_pos")
            if isinstance(xy, tuple) and len(xy) == 2 and all(isinstance(v, int | float) for v in xy):
                return Point(float(xy[0]), float(xy[1]))
            return None
        return self.world.locations.get(goal)

    def _edit_plan(self, m: msg.PlanInsert | msg.PlanRemove | msg.PlanMove) -> None:
        if not self.plan_editable:
            raise SituatedError(RULES_PLAN_READONLY)
        names = self.plan_list()
        if isinstance(m, msg.PlanInsert):
            if len(names) >= msg.MAX_PLAN:
                raise SituatedError(f"a plan has at most {msg.MAX_PLAN} entries")
            index = len(names) if m.index is None else m.index
            if index > len(names):
                raise SituatedError(f"index: the plan has {len(names)} entries, got {index}")
            names.insert(index, m.name)
        else:
            if m.index >= len(names) or names[m.index] != m.name:
                raise SituatedError(
                    f"the plan changed meanwhile: entry {m.index} is not {m.name!r} (the plan is now"
                    f" {', '.join(names) or 'empty'})"
                )
            name = names.pop(m.index)
            if isinstance(m, msg.PlanMove):
                if m.to > len(names):
                    raise SituatedError(f"to: the plan has {len(names) + 1} entries, got {m.to}")
                names.insert(m.to, name)
        self.set_plan(names)

    def set_plan(self, names: Sequence[str]) -> None:
        """Make ``names`` the plan: the first is the current goal, the rest ``to_do``.

        This edits the top layer's belief state. Before the first tick there
        is no current goal yet, so all of ``names`` is ``to_do``. When the goal
        changes, the middle layer's remembered goal is cleared too, so that
        being near the old goal is not taken for arriving at the new one.
        """
        top = self.top
        if not isinstance(top, TopLayer):
            raise SituatedError(RULES_PLAN_READONLY)
        self.world.check_plan(names)
        old = top.state
        if old.goal is None:
            new = TopState(tuple(names), None)
        elif names:
            new = TopState(tuple(names[1:]), names[0])
        else:
            new = TopState((), None)
        if new.goal != old.goal and isinstance(top.below, MiddleLayer):
            top.below.state = top.below.initial_state()
        top.state = new
        self.edits += 1
        if self.status is Status.FINISHED:
            self._stop(Status.PAUSED, "")

    # -- what pages are sent -------------------------------------------------------

    def hello(self) -> dict[str, Any]:
        """Sent once to a new page: what does not change while the server runs."""
        return {
            "type": "hello",
            "source": self.scenario.source,
            "hierarchy": repr(self.top),
            "controller": self.controller.value,
            "plan_editable": self.plan_editable,
            "plan_readonly_reason": None if self.plan_editable else RULES_PLAN_READONLY,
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
        }

    def world_json(self) -> dict[str, Any]:
        """The world's walls, locations and start pose."""
        w = self.world
        return {
            "version": w.version,
            "walls": [
                {"id": k, "start": [s.start.x, s.start.y], "end": [s.end.x, s.end.y]}
                for k, s in w.walls.items()
            ],
            "locations": [{"name": k, "at": [p.x, p.y]} for k, p in w.locations.items()],
            "start": {"x": w.start.x, "y": w.start.y, "heading": w.start.heading},
        }

    def _cached(self, key: str, stamp: object, make: Any) -> Any:
        hit = self._cache.get(key)
        if hit is not None and hit[0] == stamp:
            return hit[1]
        value = make()
        self._cache[key] = (stamp, value)
        return value

    def ticks_per_second(self) -> float:
        """Ticks run per second, measured over about the last second."""
        now = time.perf_counter()
        then, ticks = self._tps_mark
        if now - then >= 1.0:
            self._tps = (self._ticks_run - ticks) / (now - then)
            self._tps_mark = (now, self._ticks_run)
        return self._tps

    def frame(self, watcher: Watcher) -> dict[str, Any]:
        """Everything that changed for ``watcher`` since its last frame."""
        runner = self.runner
        stamp = (self.epoch, runner.tick, self.world.version, self.edits, self.status, self.speed)
        out: dict[str, Any] = self._cached("frame", stamp, self._frame_common)
        out = dict(out)
        if watcher.world_version != self.world.version:
            out["world"] = self._cached("world", self.world.version, self.world_json)
            watcher.world_version = self.world.version
        reset = watcher.epoch != self.epoch
        if reset:
            watcher.epoch = self.epoch
            watcher.path_tick = 0
        limit = MAX_FRAME_POINTS if self.speed is not None else MAX_FRAME_POINTS_FULL_SPEED
        points, watcher.path_tick = self._path_since(watcher.path_tick, limit)
        out["path"] = {"reset": reset, "points": points}
        out["tps"] = round(self.ticks_per_second())
        out["ticks_run"] = self._ticks_run
        return out

    def _frame_common(self) -> dict[str, Any]:
        body = self.runner.body
        assert isinstance(body, DeliveryBody)  # noqa: S101 - the session builds a delivery robot
        p = body.sense()
        cfg = body.config
        angle = math.radians(body.heading - cfg.whisker_angle)
        name, to_do = self._goal_and_to_do()
        plan = ([name] if name is not None else []) + list(to_do[: msg.MAX_PLAN])
        point = self._goal_point(name)
        goal = None if point is None else {"name": name, "at": [point.x, point.y]}
        return {
            "type": "frame",
            "tick": self.runner.tick,
            "status": self.status.value,
            "message": self.message,
            "speed": self.speed,
            "robot": {
                "x": body.x,
                "y": body.y,
                "heading": body.heading,
                "whisker": p.whisker,
                "crashed": p.crashed,
                "whisker_end": [
                    body.x + cfg.whisker_length * math.cos(angle),
                    body.y + cfg.whisker_length * math.sin(angle),
                ],
            },
            "goal": goal,
            # A plan can be long (a world file may list thousands of legs); pages see its head.
            "plan": plan[: msg.MAX_PLAN],
            "plan_length": len(to_do) + (name is not None),
            "plan_started": name is not None,
            "levels": self.level_panels(),
        }

    def _path_since(self, tick: int, limit: int = MAX_FRAME_POINTS) -> tuple[list[int], int]:
        """Flat ``[x, y, flags, ...]`` for the path points after ``tick``; flags 1 = whisker, 2 = crashed.

        ``x`` and ``y`` are in hundredths of a unit, as integers: they encode
        several times faster than floats. More than ``limit`` points are
        thinned to one per bucket of ticks (its last), flagged if the whisker
        was on anywhere in the bucket. At full speed a frame covers thousands
        of ticks, so the work per tick is all slicing and ``map``, in C.
        """
        trace: Trace[BodyPercept] = self.runner.boundaries[0].percepts
        data, period = trace.data, trace.period
        first = max(0, (tick - trace.start) // period + 1)
        n = len(data) - first
        if n <= 0:
            return [], tick
        last_tick = trace.start + (len(data) - 1) * period
        stride = max(1, math.ceil(n / limit))
        if stride == 1:
            picks = data[first:]
            whiskers: list[int] = list(map(_WHISKER, picks))
        else:
            # The last point of each bucket, and the very last point when the final bucket is short.
            picks = data[first + stride - 1 :: stride]
            if n % stride:
                picks.append(data[-1])
            whiskers = [0] * len(picks)
            for i in itertools.compress(range(n), map(_WHISKER, data[first:])):
                whiskers[i // stride] = 1
        out = [0] * (3 * len(picks))
        out[0::3] = map(round, map(_HUNDRED.__mul__, map(_X, picks)))
        out[1::3] = map(round, map(_HUNDRED.__mul__, map(_Y, picks)))
        out[2::3] = map(operator.add, whiskers, map(_TWO.__mul__, map(_CRASHED, picks)))
        return out, last_tick

    def level_panels(self) -> list[dict[str, Any]]:
        """For each level, bottom first: its latest traffic across both boundaries and its belief state."""
        bs = self.runner.boundaries
        panels = []
        for v in self.levels:
            above = bs[v.above]
            below = bs[v.below] if v.below is not None else None
            state = describe_body(v.level) if below is None else describe_state(v.level, v.level.state)
            panels.append(
                {
                    "name": v.name,
                    "percept_below": None if below is None else format_value(_last(below.percepts)),
                    "command_below": None if below is None else format_value(_last(below.commands)),
                    "percept_up": format_value(_last(above.percepts)),
                    "command_above": format_value(_last(above.commands)),
                    "state": state,
                }
            )
        return panels

    def timeline(self, level: str, first_row: int | None, count: int) -> dict[str, Any]:
        """Rows of a level's traces, one per tick it ran; see :class:`~situated.web.protocol.Timeline`."""
        v = next(v for v in self.levels if v.name == level)
        bs = self.runner.boundaries
        above = bs[v.above]
        below = bs[v.below] if v.below is not None else None
        rows_of: Trace[Any] = below.percepts if below is not None else above.percepts
        if first_row is None:
            first_row = max(0, len(rows_of) - count)
        ticks = rows_of.ticks[first_row : first_row + count]
        columns = [
            "tick",
            "percept from below",
            "command sent below",
            "command from above",
            "percept sent up",
        ]
        rows = [
            [
                t,
                "" if below is None else format_value(below.percepts.get(t)),
                "" if below is None or below.commands is None else format_value(below.commands.get(t)),
                "" if above.commands is None else format_value(above.commands.get(t)),
                format_value(above.percepts.get(t)) if t in above.percepts else "",
            ]
            for t in ticks
        ]
        if below is None and self._events is not None:  # the body's timeline shows the world's events
            columns.append("world events before the tick")
            for row, t in zip(rows, ticks, strict=True):
                row.append(self._events(t))
        return {
            "type": "timeline",
            "level": level,
            "first_row": first_row,
            "total_rows": len(rows_of),
            "first_tick": rows_of.start,
            "period": rows_of.period,
            "columns": columns,
            "rows": rows,
        }
