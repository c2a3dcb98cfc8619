"""Going back in a session: snapshots every so many ticks, and the page's edits at their ticks.

A session's :class:`Rewind` takes a snapshot of the robot and the world
(:mod:`situated.snapshots`) every so many ticks as the run goes, and keeps a
log of the edits the pages made (world and plan), each with the tick after
which it was made. Going back to tick ``t`` restores the latest snapshot at
or before ``t`` and simulates forward to ``t``, making the logged edits again
at their ticks: the engines are deterministic, so the robot, the world and
the traces are exactly what they were at ``t``. The edits made after ``t``
stay in the log, ahead: going forward again makes them again at their ticks
(a redo), until the page makes a new edit, which drops them (the run takes
another way from there).

Memory stays bounded: at most :data:`~situated.snapshots.DEFAULT_CAPACITY`
snapshots (thinned to reach back to the first) and :data:`MAX_LOGGED_EDITS`
edits. A replay (:mod:`situated.web.replay`) is a session whose log starts
with the recording's edits, all ahead.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Final, cast

from situated import snapshots
from situated.delivery import DeliveryBody, PlanReport
from situated.errors import SituatedError
from situated.runner import Boundary, RunResult, StopReason
from situated.trace import Trace
from situated.web import protocol as msg
from situated.web import timelines
from situated.world_script import ScriptPlayer, scripted_column

if TYPE_CHECKING:
    from situated.web.session import Session
    from situated.world import World

__all__ = ["EDIT_MESSAGES", "MAX_LOGGED_EDITS", "Rewind"]

#: The most page edits remembered; older ones are forgotten with the snapshots that need them.
MAX_LOGGED_EDITS: Final = 10_000
#: The messages that edit the world or the plan, which the log keeps.
EDIT_MESSAGES: Final = (
    msg.AddWall,
    msg.MoveWall,
    msg.RemoveWall,
    msg.AddLocation,
    msg.MoveLocation,
    msg.RemoveLocation,
    msg.PlanInsert,
    msg.PlanRemove,
    msg.PlanMove,
    msg.PlanSet,
)

_PLAN_EDITS: Final = (msg.PlanInsert, msg.PlanRemove, msg.PlanMove, msg.PlanSet)

#: Carries out one logged edit on the session (the handler the page's message had).
Apply = Callable[["Session", msg.Message], None]


class Rewind:
    """A session's snapshots and edit log (see the module's docstring)."""

    def __init__(
        self, capacity: int = snapshots.DEFAULT_CAPACITY, spacing: int = snapshots.DEFAULT_SPACING
    ) -> None:
        """Nothing kept yet."""
        self._capacity, self._spacing = capacity, spacing
        self.snapshots = snapshots.Snapshots(capacity, spacing)
        #: (tick, message): a :class:`~situated.web.protocol.Message`, or a recording's JSON object.
        self.log: list[tuple[int, Any]] = []
        self.applied = 0  # log[:applied] is in the world; the rest is ahead
        self._base = 0  # the number of the log's first edit, counting those forgotten
        self.source = "edits"  # how the log's edits are named in errors
        self._start: bytes | None = None  # the world before the robot was built, pickled
        self._start_mark = 0
        self._plan: tuple[str, ...] = ()
        # The world (with its script's player) as the run's first tick began, pickled: see start_world.
        self._first: bytes | None = None
        # The plan as each plan edit left it, by the edit's number: what an exported scenario says.
        self._plans: dict[int, tuple[str, ...]] = {}
        #: Edits every run of the session starts with, ahead (a scenario's plan changes): (tick, message).
        self.scheduled: list[tuple[int, msg.Message]] = []
        #: Whether the robot can be pickled; a rule layer's compiled rules cannot, and a step back then
        #: builds the robot again and simulates from tick 0.
        self.copyable = True

    @property
    def first_tick(self) -> int:
        """The earliest tick the session can go back to."""
        if self._start is not None and self._base == 0:
            return 0
        first = self.snapshots.first_tick
        return -1 if first is None else first

    def start(self, session: Session, plan: Sequence[str]) -> None:
        """A new robot is about to be built on the session's world: keep that world, to build it again.

        The snapshots are forgotten; the world's edits made so far are kept, as tick 0's.
        """
        self.snapshots = snapshots.Snapshots(self._capacity, self._spacing)
        del self.log[self.applied :]
        # A reset goes back to the starting plan: the plan's edits are undone, the world's kept.
        self.log = [(0, m) for _, m in self.log if not isinstance(m, _PLAN_EDITS)]
        self.applied = len(self.log)
        self._base = 0
        self._plans.clear()
        self._first = None
        self._start = snapshots.dump(session.world)
        self._start_mark = self.applied
        self._plan = tuple(plan)
        self.log.extend(self.scheduled)

    def schedule(self, edits: Sequence[tuple[int, msg.Message]]) -> None:
        """Make ``edits`` ahead in this run and in every run after a reset (call it before the first tick)."""
        self.scheduled = list(edits)
        del self.log[self.applied :]
        self.log.extend(self.scheduled)

    def run_edits(self) -> tuple[list[tuple[int, msg.Message, tuple[str, ...] | None]], int]:
        """The edits made in this run so far, each with the plan it left (plan edits); and how many are lost.

        Those made before the run started (a reset keeps the world's) are in its start world instead.
        An edit is lost when the log has forgotten it (:data:`MAX_LOGGED_EDITS`).
        """
        first = self._start_mark - self._base
        out = []
        for k in range(max(0, first), self.applied):
            t, m = self.log[k]
            plan = self._plans.get(self._base + k) if isinstance(m, _PLAN_EDITS) else None
            if isinstance(m, msg.PlanSet):
                plan = tuple(m.names)
            out.append((t, m, plan))
        return out, max(0, -first)

    def start_world(self, session: Session) -> World:
        """A copy of the world as it was before the run's first tick, its scripted events undone.

        Every edit made before the first tick is in it, those made from Python on the world too.
        """
        data = self._first if self._first is not None else _world_and_player(session)
        kept = snapshots.load(data)
        if isinstance(kept, ScriptPlayer):
            kept.undo()
            world: World = kept.world
            return world
        return cast("World", kept)

    def note(self, session: Session, m: msg.Message) -> None:
        """Log an edit a page just made; the edits ahead (a step back's) go, and the snapshots after now."""
        tick = session.runner.tick
        if tick == 0:
            self._first = None  # the run's start changed: kept again as its first tick begins
        del self.log[self.applied :]
        self.snapshots.drop_after(tick)
        self.log.append((tick, m))
        if isinstance(m, _PLAN_EDITS):
            self._plans[self._base + self.applied] = tuple(session.plan_list())
        self.applied += 1
        if len(self.log) > MAX_LOGGED_EDITS:
            # A snapshot numbered below the new base would need the edit forgotten: it goes too.
            self._plans.pop(self._base, None)
            del self.log[0]
            self.applied -= 1
            self._base += 1
            self.snapshots.drop_marked_before(self._base)

    # -- running ------------------------------------------------------------------------------------

    def run(self, session: Session, ticks: int, apply: Apply) -> RunResult[PlanReport]:
        """Run up to ``ticks`` ticks, as ``runner.run`` would, taking snapshots and making the edits ahead."""
        done = 0
        self._catch_up(session, apply)
        if self._first is None and session.runner.tick == 0:
            self._first = _world_and_player(session)
        while True:
            runner = session.runner
            if self.snapshots.due(runner.tick):
                self.take(session)
            stop = self.snapshots.next_due() if self.copyable else runner.tick + ticks
            if self.applied < len(self.log):
                stop = min(stop, self.log[self.applied][0])
            piece = min(ticks - done, max(1, stop - runner.tick))
            if piece > 0:
                result = session.run_ticks(piece)
            else:
                result = RunResult(0, runner.tick, StopReason.TICK_LIMIT, runner.report)
            done += result.ticks
            self._catch_up(session, apply)
            if result.reason is StopReason.UNTIL or done >= ticks:
                return RunResult(done, runner.tick, result.reason, result.report)

    def _catch_up(self, session: Session, apply: Apply) -> None:
        """Make the edits ahead that are due at the runner's tick (or were due before it)."""
        tick = session.runner.tick
        while self.applied < len(self.log) and self.log[self.applied][0] <= tick:
            t, m = self.log[self.applied]
            if isinstance(m, dict):
                where = f"{self.source}.{self._base + self.applied} at tick {t}"
                try:
                    m = msg.parse_edit(m, session.world, [v.name for v in session.levels])
                except msg.ProtocolError as err:
                    raise SituatedError(f"{where}: {err}") from None
                if not isinstance(m, EDIT_MESSAGES):
                    raise SituatedError(f"{where}: {m.type!r} is not an edit of the world or the plan")
                self.log[self.applied] = (t, m)
            apply(session, m)
            if isinstance(m, _PLAN_EDITS):
                self._plans[self._base + self.applied] = tuple(session.plan_list())
            self.applied += 1

    def take(self, session: Session) -> None:
        """Take a snapshot of the session's robot and world at its tick (if the robot can be pickled)."""
        if not self.copyable:
            return
        runner = session.runner
        try:
            data = snapshots.dump((snapshots.runner_state(runner), session.world, session.top))
        except (TypeError, AttributeError, pickle.PicklingError):
            self.copyable = False
            self.snapshots.clear()
            return
        self.snapshots.add(runner.tick, data, self._base + self.applied)

    def go_back(self, session: Session, tick: int, apply: Apply) -> None:
        """Put the session at ``tick``: restore the latest snapshot at or before it, then simulate forward.

        The snapshots after it stay (a redo's): going forward makes the same edits at the same
        ticks, until a new edit drops them. A snapshot after now is a jump ahead, and the traces
        (the path drawn) then start again at its tick.
        """
        snap = self.snapshots.at_or_before(tick)
        live = session.runner.boundaries
        if snap is not None:
            ahead = snap.tick > session.runner.tick
            state, world, top = snapshots.load(snap.data)
            runner = snapshots.rebuilt_runner(state)
            session.runner, session.world, session.top = runner, world, top
            session.robot = runner.top
            body = runner.body
            if not isinstance(body, DeliveryBody):  # pragma: no cover - a copy of the session's own
                raise TypeError(f"a snapshot's body is a {type(body).__name__}, not a DeliveryBody")
            session._body = body  # noqa: SLF001 - the session's own state, put back
            session._events = scripted_column(runner.body)  # noqa: SLF001
            _rejoin(session, live, snap.tick, restart=ahead)
            self.applied = snap.mark - self._base
            self.run_to(session, tick, apply)
            return
        if self._start is None or self._base > 0:
            raise SituatedError(f"tick {tick}: the run can go back only to tick {self.first_tick}")
        # Before the first snapshot: the robot is built again on the world it started in.
        session.world = snapshots.load(self._start)
        session._make_robot_again(self._plan)  # noqa: SLF001 - the session's own way to build its robot
        _rejoin(session, live, 0)
        self.snapshots.clear()
        self.applied = self._start_mark
        self.run_to(session, tick, apply)

    def run_to(self, session: Session, tick: int, apply: Apply) -> None:
        """Run on to ``tick``, past the plan's end if need be (each run stops at a tick it is finished at)."""
        while session.runner.tick < tick and self.run(session, tick - session.runner.tick, apply).ticks:
            pass


def _world_and_player(session: Session) -> bytes:
    """The session's world pickled, with the player of its script if it has one (which holds it)."""
    player = getattr(session.runner.body, "player", None)
    return snapshots.dump(player if isinstance(player, ScriptPlayer) else session.world)


def _rejoin(session: Session, live: tuple[Boundary, ...], tick: int, *, restart: bool = False) -> None:
    """Give the session's new runner the live traces, cut back to ``tick`` (emptied, with ``restart``).

    Every page is then sent it all again.
    """
    for b in live:
        _truncate(b.percepts, tick, restart=restart)
        if b.commands is not None:
            _truncate(b.commands, tick, restart=restart)
    session.runner.boundaries = live  # the lists the live runner appended to
    session.levels = timelines.levels_of(session.runner)
    session._cache.clear()  # noqa: SLF001 - the session's own state, made again
    session.epoch += 1  # every page gets the path again
    for w in session.watchers:
        w.world_version = -1  # the restored world may carry a version number a page has seen


def _truncate(trace: Trace[Any], tick: int, *, restart: bool = False) -> None:
    """Forget the values after ``tick`` (all, with ``restart``); an empty trace starts at its next tick."""
    data, start, period = trace.data, trace.start, trace.period
    if start > tick:
        del data[:]
        trace.start = start - ((start - tick - 1) // period) * period
    elif restart:
        del data[:]
        trace.start = start + ((tick - start) // period + 1) * period
    else:
        del data[(tick - start) // period + 1 :]
