"""The top layer: follow a plan of named locations, one goal position at a time."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

from mypy_extensions import mypyc_attr

from situated._pickling import rebuilt_by_init
from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.geometry import Point
from situated.layer import Layer

from .middle import NOTHING, Progress

__all__ = ["PlanReport", "TopLayer", "TopState", "leg_over", "plan_finished", "plan_report", "position_of"]


@dataclass(frozen=True)
class TopState:
    """The seed's two fluents: ``to_do``, the pending locations, and the current goal.

    The goal is kept as a location name, not as coordinates, so a location
    moved in the middle of a leg is reached at its new position.
    """

    to_do: tuple[str, ...]
    goal: str | None = None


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


_QUIET: Final = PlanReport()
_CRASHED: Final = PlanReport(crashed=True)
_DONE: Final = PlanReport(done=True)


# The top layer's judgements, written once: every controller that follows a plan calls these.


def plan_report(goal: str | None, to_do: tuple[str, ...], progress: Progress) -> PlanReport:
    """Which location was reached or given up on, and whether the plan is done.

    ``goal`` is the current location and ``to_do`` the rest of the plan;
    ``progress`` is judged against ``goal``.
    """
    if progress is NOTHING and goal is not None:
        return _QUIET  # the usual tick, answered without looking further
    arrived, gave_up = progress.arrived, progress.gave_up
    if not (arrived or gave_up):
        if progress.crashed:
            return _CRASHED
        if goal is None and not to_do:
            return _DONE
        return _QUIET
    return PlanReport(
        arrived=goal if arrived else None,
        gave_up=goal if gave_up and not arrived else None,
        done=not to_do,
        crashed=progress.crashed,
    )


def leg_over(goal: str | None, progress: Progress) -> bool:
    """The current location is reached, given up on, or not chosen yet (the seed's ``arrived(1)``)."""
    return goal is None or progress.arrived or progress.gave_up


def position_of(locations: Mapping[str, Point], name: str) -> Point:
    """Where location ``name`` is now; one clear error if it has gone from the world."""
    try:
        return locations[name]
    except KeyError:
        raise SituatedError(f"location {name!r} in the plan is no longer in the world") from None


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
        super().__init__(below, period=period)
        self.plan = tuple(plan)
        self.locations = locations

    def initial_state(self) -> TopState:
        """All of the plan still to do, no goal yet."""
        return TopState(self.plan)

    def perceive(self, state: TopState, percept: Progress) -> PlanReport:
        """Which location was reached or given up on, and whether the plan is done."""
        return plan_report(state.goal, state.to_do, percept)

    def transition(self, state: TopState, percept: Progress, command: None) -> TopState:
        """Take the next location when the last one was reached or given up on."""
        return self.step(state, percept, command)[1]

    def command(self, state: TopState, percept: Progress, command: None) -> Point | None:
        """The goal position to send down, for the state after this tick's transition."""
        return self.step(state, percept, command)[0]

    def step(self, state: TopState, percept: Progress, command: None) -> tuple[Point | None, TopState]:
        """Assign the next goal at this tick (the middle layer already heads for it), and send it down."""
        del command
        to_do = state.to_do
        if to_do and leg_over(state.goal, percept):
            state = TopState(to_do[1:], to_do[0])
        goal = state.goal
        return (None if goal is None else position_of(self.locations, goal)), state


def plan_finished(report: PlanReport) -> bool:
    """The runner's stop condition: the plan is done or the robot crashed."""
    return report.done or report.crashed


# Compiled, these values can be pickled and copied only through __init__ (situated._pickling).
rebuilt_by_init(TopState)
rebuilt_by_init(PlanReport)
