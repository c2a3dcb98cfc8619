"""Carrying out a page's validated message on the session: one handler per message type."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from situated.errors import SituatedError
from situated.web import axioms, rewind
from situated.web import protocol as msg

if TYPE_CHECKING:
    from situated.web.session import Session

__all__ = ["apply_edit", "handle"]

Reply = dict[str, Any] | None


def handle(session: Session, m: msg.Message) -> Reply:
    """Carry out ``m``; return a reply for the sender only, if there is one.

    Raises :class:`SituatedError` when the message cannot be carried out now.
    """
    if isinstance(m, msg.AddWall) and m.id is None:
        # The wall's id is chosen now and logged with the edit: made again, it is the same wall.
        m = m.model_copy(update={"id": session.world.free_wall_id()})
    reply = _HANDLERS[type(m)](session, m)
    if isinstance(m, rewind.EDIT_MESSAGES):
        session.rewind.note(session, m)
    session.wake()
    return reply


def apply_edit(session: Session, m: msg.Message) -> None:
    """Make an edit again, as its message did (a step back's re-simulation, a replay's recorded edits)."""
    _HANDLERS[type(m)](session, m)


def _play(s: Session, m: msg.Play) -> Reply:
    del m
    s.play()
    return None


def _pause(s: Session, m: msg.Pause) -> Reply:
    del m
    s.pause()
    return None


def _step(s: Session, m: msg.Step) -> Reply:
    s.step(m.ticks)
    return None


def _reset(s: Session, m: msg.Reset) -> Reply:
    del m
    s.reset()
    return None


def _speed(s: Session, m: msg.Speed) -> Reply:
    s.speed = m.ticks_per_second
    return None


def _add_wall(s: Session, m: msg.AddWall) -> Reply:
    w = s.world
    if len(w.walls) >= s.limits.walls:
        raise SituatedError(f"the world has {len(w.walls)} walls, as many as a page may add")
    w.add_wall(m.start, m.end, m.id)
    return None


def _move_wall(s: Session, m: msg.MoveWall) -> Reply:
    s.world.move_wall(m.id, m.start, m.end)
    return None


def _remove_wall(s: Session, m: msg.RemoveWall) -> Reply:
    s.world.remove_wall(m.id)
    return None


def _add_location(s: Session, m: msg.AddLocation) -> Reply:
    w = s.world
    if len(w.locations) >= s.limits.locations:
        raise SituatedError(f"the world has {len(w.locations)} locations, as many as a page may add")
    w.set_location(m.name, m.at)
    return None


def _move_location(s: Session, m: msg.MoveLocation) -> Reply:
    s.world.set_location(m.name, m.at)
    return None


def _remove_location(s: Session, m: msg.RemoveLocation) -> Reply:
    if m.name in s.plan_list():
        raise SituatedError(f"location {m.name!r} is in the plan; take it out of the plan first")
    s.world.remove_location(m.name)
    return None


def _edit_plan(s: Session, m: msg.PlanInsert | msg.PlanRemove | msg.PlanMove) -> Reply:
    s.edit_plan(m)
    return None


def _set_plan(s: Session, m: msg.PlanSet) -> Reply:
    s.set_plan(m.names)
    return None


def _timeline(s: Session, m: msg.Timeline) -> Reply:
    return s.timeline(m.level, m.first_row, m.count)


def _seek(s: Session, m: msg.Seek) -> Reply:
    s.seek(m.tick)
    return None


_HANDLERS: dict[type, Callable[[Session, Any], Reply]] = {
    msg.Play: _play,
    msg.Pause: _pause,
    msg.Step: _step,
    msg.Reset: _reset,
    msg.Speed: _speed,
    msg.AddWall: _add_wall,
    msg.MoveWall: _move_wall,
    msg.RemoveWall: _remove_wall,
    msg.AddLocation: _add_location,
    msg.MoveLocation: _move_location,
    msg.RemoveLocation: _remove_location,
    msg.PlanInsert: _edit_plan,
    msg.PlanRemove: _edit_plan,
    msg.PlanMove: _edit_plan,
    msg.PlanSet: _set_plan,
    msg.Timeline: _timeline,
    msg.RulesGet: axioms.handle_get,
    msg.RulesApply: axioms.handle_apply,
    msg.Seek: _seek,
}
