"""Exports: the world as a world file, the traces as ``situated run --trace`` writes them, a PNG.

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

import yaml

from situated.delivery import BodyPercept
from situated.geometry import Segment
from situated.runner import Boundary
from situated.tables import table_columns, write_table
from situated.trace import Trace
from situated.web.session import Session
from situated.world import World

__all__ = ["png_job", "trace_job", "world_yaml"]


def world_yaml(session: Session) -> str:
    """The live world as a world file that ``situated run`` and ``situated serve`` load again.

    Its plan is the session's starting plan (what Reset goes back to), less
    any location deleted since. Obstacles are written as plain walls.
    """
    w = session.world
    data: dict[str, Any] = {
        "walls": [[[s.start.x, s.start.y], [s.end.x, s.end.y]] for s in w.walls.values()],
        "locations": {name: [p.x, p.y] for name, p in w.locations.items()},
        "start": {"x": w.start.x, "y": w.start.y, "heading": w.start.heading},
        "plan": [name for name in session.plan if name in w.locations],
        "robot": dataclasses.asdict(session.scenario.body),
        "controller": dataclasses.asdict(session.scenario.middle),
    }
    header = f"# Exported by `situated serve` from {session.scenario.source} at tick {session.runner.tick}.\n"
    return header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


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
    w = session.world
    world = World([Segment(s.start, s.end) for s in w.walls.values()], dict(w.locations), w.start)
    percepts: list[BodyPercept] = list(session.runner.boundaries[0].percepts.data)
    crashed = bool(percepts and percepts[-1].crashed)
    title = f"{session.scenario.source}, tick {session.runner.tick}"

    def job() -> bytes:
        from situated.plot import plot_path

        with tempfile.TemporaryDirectory(prefix="situated-export-") as folder:
            path = Path(folder) / "snapshot.png"
            plot_path(world, percepts, path, title=title, crashed=crashed)
            return path.read_bytes()

    return job
