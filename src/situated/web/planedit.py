"""The plan editor's messages, carried out on the plan as the page lists it.

The page sends what it thinks an entry is along with its index, so two tabs
editing at once cannot undo each other by accident: an entry that changed
meanwhile is refused with the plan as it is now. Whether the plan may be
edited at all is the top layer's answer (:meth:`~situated.delivery.PlanLayer.plan_editing`).
"""

from __future__ import annotations

from collections.abc import Sequence

from situated.errors import SituatedError
from situated.web import protocol as msg

__all__ = ["PlanEdit", "edited"]

PlanEdit = msg.PlanInsert | msg.PlanRemove | msg.PlanMove


def edited(entries: Sequence[str], m: PlanEdit) -> list[str]:
    """``entries`` (the goal, then ``to_do``) with ``m`` made; :class:`SituatedError` if it cannot be."""
    names = list(entries)
    if isinstance(m, msg.PlanInsert):
        if len(names) >= msg.MAX_PLAN:
            raise SituatedError(f"a plan has at most {msg.MAX_PLAN} entries")
        index = len(names) if m.index is None else m.index
        if index > len(names):
            raise SituatedError(f"index: the plan has {len(names)} entries, got {index}")
        names.insert(index, m.name)
        return names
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
    return names
