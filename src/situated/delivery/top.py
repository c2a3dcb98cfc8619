"""The top layer: follow a plan of named locations, one goal position at a time."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from mypy_extensions import mypyc_attr

from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.geometry import Point
from situated.layer import Layer
from situated.world import UnknownLocationError

from .middle import NOTHING, MiddleLayer, Progress
from .plan import EDITABLE, PlanEditing, PlanView

__all__ = ["PlanReport", "TopLayer", "TopState", "plan_finished"]


@dataclass(frozen=True)
class TopState:
    """The seed's two fluents: ``to_do``, the pending locations, and the current goal.

    The goal is kept as a location name, not as coordinates, so a location
    moved in the middle of a leg is reached at its new position.
    """

    to_do: tuple[str, ...]
    goal: str | None = None

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (TopState, (self.to_do, self.goal))


@dataclass(frozen=True)
class PlanReport:
    """What the top layer tells the runner at one tick."""

    arrived: str | None = None
    """The location just reached, if any."""
    gave_up: str | None = None
    """The location just given up on, if any."""
    done: bool = False
    """The plan is finished: its last location was reached or given up on."""
    crashed: bool = False

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (PlanReport, (self.arrived, self.gave_up, self.done, self.crashed))


_QUIET: Final = PlanReport()
_CRASHED: Final = PlanReport(crashed=True)


@mypyc_attr(allow_interpreted_subclasses=True)
class TopLayer(Layer[TopState, Progress, "Point | None", PlanReport, None]):
    """The seed's top layer.

    When the middle layer reports arrival (or the first tick comes, the
    seed's ``arrived(1)``), it takes the next location from ``to_do``. Every
    tick it sends down the current coordinates of its goal.
    """

    name = "top"

    def __init__(
        self,
        below: VirtualBody[Progress, Point | None],
        plan: Sequence[str],
        locations: Mapping[str, Point],
        *,
        period: int = 1,
    ) -> None:
        """Follow ``plan``, looking positions up in the live ``locations`` mapping."""
        self.plan = tuple(plan)
        self.locations = locations
        super().__init__(below, period=period)

    def initial_state(self) -> TopState:
        """All of the plan still to do, no goal yet."""
        return TopState(self.plan)

    def perceive(self, state: TopState, percept: Progress) -> PlanReport:
        """Which location was reached or given up on, and whether the plan is done."""
        if percept is NOTHING and state.goal is not None:
            return _QUIET  # the usual tick, answered without looking further
        arrived, gave_up = percept.arrived, percept.gave_up
        if not (arrived or gave_up):
            if percept.crashed:
                return _CRASHED
            if state.goal is None and not state.to_do:
                return PlanReport(done=True)
            return _QUIET
        goal = state.goal
        return PlanReport(
            arrived=goal if arrived else None,
            gave_up=goal if gave_up and not arrived else None,
            done=not state.to_do,
            crashed=percept.crashed,
        )

    def transition(self, state: TopState, percept: Progress, command: None) -> TopState:
        """Take the next location when the last one was reached or given up on."""
        del command
        if (state.goal is None or percept.arrived or percept.gave_up) and state.to_do:
            return TopState(state.to_do[1:], state.to_do[0])
        return state

    def command(self, state: TopState, percept: Progress, command: None) -> Point | None:
        """The goal position to send down, for the state after this tick's transition."""
        goal = self.transition(state, percept, command).goal
        return None if goal is None else self._position(goal)

    def step(self, state: TopState, percept: Progress, command: None) -> tuple[Point | None, TopState]:
        """Assign the next goal at this tick; the middle layer already heads for it."""
        goal = state.goal
        if goal is not None and (percept is NOTHING or not (percept.arrived or percept.gave_up)):
            try:
                return self.locations[goal], state
            except KeyError:
                pass  # reported below
        nxt = self.transition(state, percept, command)
        goal = nxt.goal
        return (None if goal is None else self._position(goal)), nxt

    def _position(self, name: str) -> Point:
        try:
            return self.locations[name]
        except KeyError:
            raise SituatedError(f"location {name!r} in the plan is no longer in the world") from None

    # -- what the viewer, the notebook and the CLI are told (situated.delivery.plan.PlanLayer) --

    def plan_view(self) -> PlanView:
        """The goal (looked up live, as the layer follows it), and ``to_do``."""
        state = self.state
        goal = state.goal
        return PlanView(goal, None if goal is None else self.locations.get(goal), state.to_do)

    def plan_editing(self) -> PlanEditing:
        """The plan is this layer's belief state, which may be set between ticks."""
        return EDITABLE

    def set_plan(self, names: Sequence[str]) -> None:
        """Set the belief state to ``names``: the first the goal (once there is one), the rest ``to_do``.

        When the goal changes, the middle layer's remembered goal is cleared
        too, so that being near the old goal is not taken for arriving at the new one.
        """
        plan = tuple(names)
        for name in plan:
            if name not in self.locations:
                raise UnknownLocationError(name, self.locations)
        old = self.state
        if old.goal is None:
            new = TopState(plan, None)
        elif plan:
            new = TopState(plan[1:], plan[0])
        else:
            new = TopState((), None)
        below = self.below
        if new.goal != old.goal and isinstance(below, MiddleLayer):
            below.state = below.initial_state()
        self.state = new

    def describe_state(self, state: TopState) -> dict[str, object]:
        """The seed's two fluents, for the layer's panel."""
        return {"to_do": state.to_do, "goal": state.goal}


def plan_finished(report: PlanReport) -> bool:
    """The runner's stop condition: the plan is done or the robot crashed."""
    return report.done or report.crashed
