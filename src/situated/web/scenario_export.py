"""The viewer's "Export scenario": the session's run as a bundle that ``situated run`` runs again.

The bundle (:mod:`situated.delivery.bundle`) holds the world the run started
in, with the world file's ``events:`` and, after them, an event for each edit
made by hand while the robot ran; the starting plan and the plan editor's
changes (``plan_changes``); and every rule program with the tick it took
over. An edit made after tick ``t`` is made before tick ``t + 1``, after that
tick's scripted events, as the session made it: so the export's run is the
session's, tick for tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from situated.delivery.bundle import PlanChange, bundle_files, world_data, zip_bytes
from situated.geometry import Point
from situated.web import protocol as msg
from situated.web.rewind import MAX_LOGGED_EDITS
from situated.world_script import (
    AddLocation,
    AddWall,
    MoveLocation,
    MoveWall,
    RemoveLocation,
    RemoveWall,
    ScriptEvent,
    WorldEdit,
)

if TYPE_CHECKING:
    from situated.web.session import Session

__all__ = ["plan_change_edits", "scenario_files", "scenario_zip", "world_edit"]


def world_edit(m: msg.Message) -> WorldEdit | None:  # noqa: PLR0911 - one return per kind of edit
    """The edit of the world a page's message made, as a world file's event; ``None`` for any other."""
    if isinstance(m, msg.AddWall):
        return None if m.id is None else AddWall(m.id, Point(*m.start), Point(*m.end))
    if isinstance(m, msg.MoveWall):
        return MoveWall(m.id, Point(*m.start), Point(*m.end))
    if isinstance(m, msg.RemoveWall):
        return RemoveWall(m.id)
    if isinstance(m, msg.AddLocation):
        return AddLocation(m.name, Point(*m.at))
    if isinstance(m, msg.MoveLocation):
        return MoveLocation(m.name, Point(*m.at))
    if isinstance(m, msg.RemoveLocation):
        return RemoveLocation(m.name)
    return None


def plan_change_edits(changes: Sequence[PlanChange]) -> list[tuple[int, msg.Message]]:
    """A scenario's plan changes as a session's edits ahead: each made after the tick before its own."""
    # Built without validation against a world: open_bundle checked the names, and each is
    # checked again when the edit is made (set_plan).
    return [(t, msg.PlanSet.model_construct(**m)) for t, m in (c.as_edit() for c in changes)]


def scenario_files(session: Session) -> tuple[dict[str, bytes], list[str]]:
    """The files of the session's scenario (see :mod:`situated.delivery.bundle`), and any warnings."""
    world = session.rewind.start_world(session)
    plan = [name for name in session.plan if name in world.locations]
    edits, lost = session.rewind.run_edits()
    warnings = []
    if lost:
        warnings.append(
            f"the first {lost:,} edits of the run are forgotten (a session keeps the latest"
            f" {MAX_LOGGED_EDITS:,}): the export does not hold them"
        )
    events = list(session.scenario.script.events)
    changes = []
    for tick, m, new_plan in edits:
        edit = world_edit(m)
        if edit is not None:
            if tick > 0:  # those made before the first tick are in the world it starts in
                events.append(ScriptEvent(edit, tick + 1))
        elif new_plan is not None:
            changes.append(PlanChange(tick + 1, new_plan))
        else:
            warnings.append(f"an edit at tick {tick} ({m.type}) cannot be written in a scenario")
    data, more = world_data(session.scenario, world, plan, events)
    live = session.rules
    versions = [] if live is None else live.versions
    warnings += more
    header = (
        f"Exported by `situated serve` from {session.scenario.source} at tick {session.runner.tick}.\n"
        "Run it again with: situated run SCENARIO, or situated serve SCENARIO (this zip, or its folder).\n"
    ) + "".join(f"Warning: {w}.\n" for w in warnings)
    return bundle_files(data, plan, versions, header, changes), warnings


def scenario_zip(session: Session) -> bytes:
    """The session's scenario as a zip, for the page's "Export scenario"."""
    files, _ = scenario_files(session)
    return zip_bytes(files)
