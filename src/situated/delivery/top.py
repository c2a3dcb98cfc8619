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

from .middle import NOTHING, Progress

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


def plan_finished(report: PlanReport) -> bool:
    """The runner's stop condition: the plan is done or the robot crashed."""
    return report.done or report.crashed
