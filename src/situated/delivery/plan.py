"""What a top layer that follows a plan tells those who watch it, and how its plan is edited.

The viewer (``situated serve``), the notebook widget and the CLI ask a top
layer these questions instead of asking what class it is, so the Python top
layer (:class:`~situated.delivery.TopLayer`), the rule one
(:class:`~situated.delivery.rules.TopRules`) and a layer of one's own are
shown alike. The answers are small frozen values: :class:`PlanView` for
what the plan panel and the map show, :class:`PlanEditing` for whether the
plan editor may change the plan, and if not, why.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final, Protocol, cast

from situated.checkers import CheckError
from situated.errors import SituatedError
from situated.geometry import Point

__all__ = ["EDITABLE", "PlanEditing", "PlanLayer", "PlanView", "as_plan_layer", "check_plan_layer"]


@dataclass(frozen=True, slots=True)
class PlanView:
    """A top layer's plan as it is shown: the goal it heads for, where that is, and what is left."""

    goal: str | None
    """The location headed for now; ``None`` before the first tick, and once the plan is done."""
    goal_at: Point | None
    """Where the robot heads for ``goal`` (``None`` without a goal, or if its location is gone)."""
    to_do: tuple[str, ...]
    """The locations still to visit after ``goal``, in order."""

    @property
    def entries(self) -> tuple[str, ...]:
        """The plan as the editor lists it: the goal first (if there is one), then ``to_do``."""
        return self.to_do if self.goal is None else (self.goal, *self.to_do)

    @property
    def started(self) -> bool:
        """Whether a goal has been taken from the plan (the first tick has run)."""
        return self.goal is not None


@dataclass(frozen=True, slots=True)
class PlanEditing:
    """Whether a top layer's plan may be edited while it runs, and if not, why."""

    editable: bool
    reason: str = ""
    """Why it cannot be edited, as one sentence a user can act on (empty when it can)."""


#: The answer of a layer whose plan may be edited.
EDITABLE: Final = PlanEditing(editable=True)


class PlanLayer(Protocol):
    """A top layer that follows a plan of named locations, as the viewer, notebook and CLI see it.

    A layer need not inherit from this: having the four methods is enough.
    """

    def plan_view(self) -> PlanView:
        """The current goal, where it is, and the locations after it."""
        ...

    def plan_editing(self) -> PlanEditing:
        """Whether :meth:`set_plan` may be called, and if not, why."""
        ...

    def set_plan(self, names: Sequence[str]) -> None:
        """Make ``names`` the plan between ticks: the first the goal, the rest ``to_do``.

        Before the first tick there is no goal yet, so all of ``names`` is
        ``to_do``. Raises :class:`~situated.errors.SituatedError` with
        :meth:`plan_editing`'s reason when the plan cannot be edited, or when
        a name is not a location.
        """
        ...

    def describe_state(self, state: Any) -> Mapping[str, object]:
        """The layer's belief state for its panel: field name to value, each shown on one line."""
        ...


#: The methods of :class:`PlanLayer`.
PLAN_METHODS: Final = ("plan_view", "plan_editing", "set_plan", "describe_state")


def as_plan_layer(layer: object) -> PlanLayer:
    """``layer`` as a :class:`PlanLayer`, or a one-line :class:`SituatedError` naming what it lacks."""
    missing = [m for m in PLAN_METHODS if not callable(getattr(layer, m, None))]
    if missing:
        raise SituatedError(
            f"{layer!r} cannot be shown as a top layer: it has no {', '.join(missing)}"
            " (see situated.delivery.PlanLayer)"
        )
    return cast("PlanLayer", layer)


def check_plan_layer(layer: PlanLayer, names: Sequence[str]) -> None:  # noqa: C901 - one check per promise
    """Check that ``layer`` answers as the viewer expects, by editing its plan to ``names``.

    Asking for the view or the editing has no side effects; a layer that
    may be edited then lists exactly ``names``; one that may not gives a
    reason, refuses :meth:`~PlanLayer.set_plan` with it, and keeps its plan.
    The layer is reset first (a layer's state is made at reset, as a
    Gymnasium env's is), and the edit is real: check a layer built for the purpose.
    """
    reset = getattr(layer, "reset", None)
    if callable(reset):
        reset()
    view = layer.plan_view()
    if not isinstance(view, PlanView) or layer.plan_view() != view:
        raise CheckError(f"{layer!r}: plan_view() must return the same PlanView each time it is asked")
    editing = layer.plan_editing()
    if not isinstance(editing, PlanEditing):
        raise CheckError(f"{layer!r}: plan_editing() must return a PlanEditing, got {editing!r}")
    if editing.editable:
        layer.set_plan(names)
        if layer.plan_view().entries != tuple(names):
            raise CheckError(
                f"{layer!r}: after set_plan({list(names)!r}) the plan is {list(layer.plan_view().entries)!r}"
            )
        return
    if not editing.reason:
        raise CheckError(f"{layer!r}: a plan that cannot be edited needs a reason the user can act on")
    try:
        layer.set_plan(names)
    except SituatedError as err:
        if str(err) != editing.reason:
            raise CheckError(f"{layer!r}: set_plan() was refused with {err}, not the reason given") from None
    else:
        raise CheckError(f"{layer!r}: set_plan() was not refused, though plan_editing() says it is")
    if layer.plan_view() != view:
        raise CheckError(f"{layer!r}: a refused set_plan() changed the plan")
