"""``situated serve --replay RUN``: a recorded run, shown again tick by tick in the viewer.

A :class:`ReplaySession` is a :class:`~situated.web.session.Session` built from
a trace's recording (:mod:`situated.delivery.recording`): the same world, plan,
controller and periods, with the recorded edits ahead in its edit log
(:mod:`situated.web.rewind`). When it opens, it simulates the whole run once,
checking every column of every row of the trace (the percepts, the commands,
and the belief states where the trace has them) against its own, and goes
back to tick 0; from then on the page's timeline seeks to any tick, and every
frame and panel is the live session's own, at that tick. It cannot be edited.

The live viewer's recording export (:func:`recording_job`) writes a Parquet
trace with its recording, the page's edits included, which this replays.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from situated.delivery.bundle import split_programs
from situated.delivery.recording import (
    METADATA_KEY,
    RecordedRows,
    Recording,
    check_rows,
    read_recording,
    robot_builder,
)
from situated.errors import SituatedError
from situated.runner import Boundary, Runner
from situated.tables import table_columns
from situated.trace import Trace
from situated.web import dispatch, rewind, timelines
from situated.web import protocol as msg
from situated.web.axioms import LiveRules
from situated.web.limits import Limits
from situated.web.pacing import NORMAL_SPEED
from situated.web.session import ControllerKind, Session, Status

__all__ = ["ReplaySession", "recording_job"]

#: The most snapshots a replay keeps (each a few kilobytes): any tick is at most 1/256 of the run away.
REPLAY_SNAPSHOTS: Final = 256
#: Ticks simulated at a time while a replay checks itself against its trace.
_CHECK_TICKS: Final = 4096


class ReplaySession(Session):
    """The run recorded in the trace at ``path``, to scrub through (see the module's docstring)."""

    def __init__(
        self, path: Path, *, speed: float | None = NORMAL_SPEED, limits: Limits | None = None
    ) -> None:
        """Read the trace's recording, simulate the run, check it against the trace, and go back to tick 0."""
        rec = read_recording(path)
        self.recording: Recording = rec
        self.path = path
        try:
            scenario = rec.scenario()
        except SituatedError as err:
            raise SituatedError(f"{path}: the recorded world: {err}") from None
        # A recording's programs run as they ran live: each swapped in again at its tick.
        super().__init__(
            scenario,
            scenario.plan,
            controller=ControllerKind(rec.controller),
            speed=speed,
            limits=limits,
            robot=None if rec.programs else robot_builder(rec),
            rules=_scheduled(rec) if rec.programs else None,
            world_source=rec.world,
        )
        # A replay is for scrubbing: snapshots close together, so that any tick is a few ticks away.
        self.rewind = rewind.Rewind(capacity=REPLAY_SNAPSHOTS, spacing=max(50, rec.ticks // REPLAY_SNAPSHOTS))
        self.reset()  # the robot built again, so that the new rewind keeps the world it starts in
        self.rewind.source = f"{path}: edits"
        self.rewind.log = list(rec.edits)
        self.rewind.applied = 0
        self.checked = self._check()
        self.seek(0)

    @property
    def last_tick(self) -> int:
        """The recording's last tick."""
        return self.recording.ticks

    def _check(self) -> int:
        """Simulate the whole run, checking each row of the trace against the replay's; return the rows.

        For a trace with belief states, the run is simulated on a runner that traces them too,
        and forgets them once checked; the one the page then sees (from the snapshots) traces none.
        """
        rows = RecordedRows(self.path, self.levels[0].name)
        if any(".belief." in name for name in rows.names):
            self.runner = Runner(self.robot, trace_beliefs=True)
            self.levels = timelines.levels_of(self.runner)
        checked = 0

        while self.runner.tick < self.last_tick:
            before = self.runner.tick
            ran = self.advance(min(_CHECK_TICKS, self.last_tick - before))
            if self.status is Status.FAILED:
                raise SituatedError(
                    f"{self.path}: the replay failed at tick {before + ran + 1}: {self.message}"
                )
            if ran == 0:
                raise SituatedError(
                    f"{self.path}: the replay stopped at tick {before} ({self.message or self.status.value}),"
                    f" but the trace goes on to tick {self.last_tick}; it was written by another version of"
                    " situated, or edited"
                )
            first = max(before + 1, self.recording.first_tick)
            if first <= self.runner.tick:
                replayed = table_columns(self.runner.boundaries, self.runner.tick, first_tick=first)
                checked += check_rows(rows, replayed, range(first, self.runner.tick + 1))
            for trace in self.runner.beliefs:  # checked: forgotten, so a long run stays in bounded memory
                trace.start += len(trace.data) * trace.period
                trace.data.clear()
        return checked

    # -- what a replay does differently ----------------------------------------------------------------

    def advance(self, ticks: int) -> int:
        """Run up to ``ticks`` ticks, never past the recording's last tick."""
        room = self.last_tick - self.runner.tick
        if room <= 0:
            self._stop(Status.FINISHED, f"end of the recording, at tick {self.last_tick}")
            return 0
        return super().advance(min(ticks, room))

    def seek(self, tick: int) -> None:
        """Go to ``tick`` of the recording (its last tick at most)."""
        super().seek(min(tick, self.last_tick))

    def handle(self, m: msg.Message) -> dict[str, Any] | None:
        """Carry out a page's message; edits are refused, and reset goes back to tick 0."""
        if isinstance(m, (*rewind.EDIT_MESSAGES, msg.RulesApply)):
            raise SituatedError(
                "a replay shows a recorded run and cannot be edited;"
                " run 'situated serve WORLD' to edit a world"
            )
        if isinstance(m, msg.Reset):
            m = msg.Seek(type="seek", tick=0)
        return dispatch.handle(self, m)

    def rewind_json(self) -> dict[str, Any]:
        """The timeline reaches the whole recording."""
        return {"first": 0, "last": self.last_tick, "replay": True}

    def hello(self) -> dict[str, Any]:
        """As a live session's, saying which trace this is."""
        out = super().hello()
        out["plan_editable"] = False
        out["rules_editor"] = False
        out["plan_readonly_reason"] = "a replay cannot be edited"
        out["replay"] = {"path": str(self.path), "ticks": self.last_tick, "checked": self.checked}
        out["source"] = f"replay of {self.path} ({self.scenario.source})"
        return out


def _scheduled(rec: Recording) -> LiveRules:
    """A recorded run's rule programs: the first ones, and the later ones swapped in at their ticks."""
    middle, top, later = split_programs(rec.programs)
    return LiveRules(middle, top, later, middle_period=rec.middle_period, top_period=rec.top_period)


# -- the live viewer's recording export -------------------------------------------------------------------


def _copy(trace: Trace[Any]) -> Trace[Any]:
    return Trace(trace.data, start=trace.start, period=trace.period)


def recording_of(session: Session) -> Recording:
    """How ``session``'s run so far was made: its world file, plan, controller, and the pages' edits."""
    source = session.world_source
    if source is None:
        raise SituatedError("this session was not started from a world file, so its run cannot be recorded")
    runner = session.runner
    first = runner.boundaries[0].percepts.start if runner.boundaries[0].percepts.data else runner.tick + 1
    periods = [level.level.period for level in session.levels]
    log = session.rewind.log[: session.rewind.applied]
    return Recording(
        source,
        tuple(session.plan),
        "rules" if session.controller is ControllerKind.RULES else "python",
        session.scenario.body,
        session.scenario.middle,
        periods[1] if len(periods) > 1 else 1,
        periods[-1],
        start=session.scenario.world.start,
        edits=tuple((t, m.model_dump(mode="json", exclude={"ref"})) for t, m in log),
        programs=() if session.rules is None else tuple(session.rules.versions),
        ticks=runner.tick,
        first_tick=min(first, runner.tick + 1),
    )


def recording_job(session: Session) -> Callable[[], bytes]:
    """Copy the traces and the recording now; the returned function writes the Parquet bytes (in a thread)."""
    rec = recording_of(session)
    runner = session.runner
    boundaries = tuple(
        Boundary(b.lower, b.upper, _copy(b.percepts), None if b.commands is None else _copy(b.commands))
        for b in runner.boundaries
    )

    def job() -> bytes:
        import pyarrow as pa
        import pyarrow.parquet as pq

        columns = table_columns(boundaries, rec.ticks, first_tick=rec.first_tick)
        table = pa.table(columns).replace_schema_metadata({METADATA_KEY: rec.to_json().encode("utf-8")})
        with tempfile.TemporaryDirectory(prefix="situated-export-") as folder:
            path = Path(folder) / "recording.parquet"
            pq.write_table(table, path)
            return path.read_bytes()

    return job
