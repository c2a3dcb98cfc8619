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
from situated.world import UnknownLocationError

from .middle import NOTHING, MiddleLayer, Progress
from .plan import EDITABLE, PlanEditing, PlanView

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


# Compiled, these values can be pickled and copied only through __init__ (situated._pickling).
rebuilt_by_init(TopState)
rebuilt_by_init(PlanReport)
