"""Exports: the world as a world file, the traces as ``situated run --trace`` writes them, a PNG, a GIF.

Each export first copies what it needs out of the live session (quick, in
the event loop) and then does the slow part on the copy, in a thread, so the
simulation keeps running meanwhile.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from situated.delivery import BodyPercept, PlanReport
from situated.delivery.bundle import dump_yaml, world_file_data
from situated.errors import SituatedError
from situated.geometry import Segment
from situated.runner import Boundary
from situated.tables import table_columns, write_table
from situated.trace import Trace
from situated.web.session import Session, Status
from situated.world import World

__all__ = ["animation_job", "png_job", "trace_job", "world_yaml"]


def world_yaml(session: Session) -> str:
    """The live world as a world file that ``situated run`` and ``situated serve`` load again.

    Its plan is the session's starting plan (what Reset goes back to), less
    any location deleted since. It has no events: those already made are in
    the world as it is (Export scenario writes the run, events included).
    """
    sc = session.scenario
    data, _ = world_file_data(session.world, session.plan, body=sc.body, middle=sc.middle)
    header = f"# Exported by `situated serve` from {sc.source} at tick {session.runner.tick}.\n"
    return header + dump_yaml(data)


def _copy(trace: Trace[Any]) -> Trace[Any]:
    return Trace(trace.data, start=trace.start, period=trace.period)


def trace_job(session: Session) -> Callable[[], bytes]:
    """Copy the traces now; the returned function writes them as CSV bytes (call it in a thread).

    The columns are those of ``situated run --trace``. When the session
    has forgotten its oldest ticks (see ``history``), the rows start at the
    first tick still kept.
    """
    runner = session.runner
    boundaries = tuple(
        Boundary(b.lower, b.upper, _copy(b.percepts), None if b.commands is None else _copy(b.commands))
        for b in runner.boundaries
    )
    last = runner.tick
    first = boundaries[0].percepts.start if boundaries[0].percepts.data else last + 1

    def job() -> bytes:
        columns = table_columns(boundaries, last)
        if first > 1:
            columns = {k: v[first - 1 :] for k, v in columns.items()}
        with tempfile.TemporaryDirectory(prefix="situated-export-") as folder:
            path = Path(folder) / "trace.csv"
            write_table(path, columns)
            return path.read_bytes()

    return job


def png_job(session: Session) -> Callable[[], bytes]:
    """Copy the world and the path now; the returned function draws them as PNG bytes (in a thread)."""
    world = _world_copy(session.world)
    percepts: list[BodyPercept] = list(session.runner.boundaries[0].percepts.data)
    crashed = bool(percepts and percepts[-1].crashed)
    title = f"{session.scenario.source}, tick {session.runner.tick}"

    def job() -> bytes:
        from situated.delivery.plot import plot_path

        with tempfile.TemporaryDirectory(prefix="situated-export-") as folder:
            path = Path(folder) / "snapshot.png"
            plot_path(world, percepts, path, title=title, crashed=crashed)
            return path.read_bytes()

    return job


def _world_copy(w: World) -> World:
    return World([Segment(s.start, s.end) for s in w.walls.values()], dict(w.locations), w.start)


def _events(reports: Trace[Any]) -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    """The arrivals and give-ups in the top layer's reports, as ``situated run`` collects them."""
    arrived: list[tuple[str, int]] = []
    gave_up: list[tuple[str, int]] = []
    for t, r in zip(reports.ticks, reports.data, strict=True):
        if not isinstance(r, PlanReport):  # a top layer of the user's own reports something else
            break
        if r.arrived is not None:
            arrived.append((r.arrived, t))
        if r.gave_up is not None:
            gave_up.append((r.gave_up, t))
    return arrived, gave_up


def animation_job(session: Session) -> Callable[[], bytes]:
    """Copy the run now; the returned function draws it as ``situated run --animate`` does, GIF bytes.

    Call the function in a thread: drawing the frames takes seconds. It raises
    :class:`SituatedError` when the run has no ticks yet.
    """
    from situated.delivery.plot import RunPath, Visit

    runner = session.runner
    bs = runner.boundaries
    body = bs[0].percepts
    percepts: list[BodyPercept] = list(body.data)
    start, period, body_ticks = body.start, body.period, body.ticks
    plan = tuple(session.plan)
    # The goal the animation marks: what the layer above the middle told it (two levels have none).
    below_top = bs[1].commands if len(bs) > 2 else None
    commands = None if below_top is None else _copy(below_top)
    reports = _copy(bs[-1].percepts)
    world = _world_copy(session.world)
    sc = session.scenario
    status = session.status
    tick = runner.tick
    last = reports.data[-1] if reports.data else None
    # As `situated run` says how a run ended, where it ended; else where the session stands.
    if status is Status.CRASHED:
        outcome = "crashed"
    elif status is Status.FINISHED and isinstance(last, PlanReport) and last.gave_up is not None:
        outcome = f"gave up on {last.gave_up}"
    elif status is Status.FINISHED:
        outcome = "plan finished"
    else:
        outcome = f"{status.value} at tick {tick}"

    def job() -> bytes:
        from situated.delivery.animate import goals_at, write_animation

        if not percepts:
            raise SituatedError("the run has no ticks to animate yet: play or step it first")
        path = RunPath.from_percepts(percepts, start=start, period=period)

        def visit(name: str, t: int) -> Visit:
            p = percepts[max(0, min(len(percepts) - 1, (t - start) // period))]
            return Visit(name, t, p.x, p.y)

        arrived, gave_up = _events(reports)
        goals: dict[str, Any] = {}
        if commands is not None:
            goals["goal_x"], goals["goal_y"] = goals_at(commands, body_ticks)
        drawn = dataclasses.replace(
            path,
            plan=plan,
            arrived=tuple(visit(n, t) for n, t in arrived),
            gave_up=tuple(visit(n, t) for n, t in gave_up),
            outcome=outcome,
            crashed=bool(percepts[-1].crashed),
            ticks=tick,
            world_name=sc.source,
            arrive_within=sc.middle.arrive_within,
            **goals,
        )
        with tempfile.TemporaryDirectory(prefix="situated-export-") as folder:
            out = Path(folder) / "run.gif"
            write_animation(world, drawn, out, body=sc.body)
            return out.read_bytes()

    return job
