"""Time for thinking: the seed's "perceive, reason, act" pipeline, and the hierarchy with a slow top layer.

* :class:`PipelineAgent`: one controller that perceives, decides where to go
  and steers, all in one step; give it a ``latency`` and its every command is
  late.
* :class:`LatentTopLayer`: the seed's top layer when it takes time to decide
  the next goal, for the hierarchy under the same latency.

Both judge, report and steer by the seed's layers' own functions
(:mod:`situated.delivery.steering`, :func:`~situated.delivery.middle.progress`,
:func:`~situated.delivery.top.plan_report`), so with no latency they drive
exactly as the seed's two layers do.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from situated.body import VirtualBody
from situated.geometry import Point
from situated.layer import Layer
from situated.world import World

from .body import BodyConfig, BodyPercept, Steer
from .middle import MiddleConfig, MiddleLayer, Progress, progress, progress_of
from .noise import NoiseConfig
from .scripted import body_in
from .steering import steer
from .top import PlanReport, TopLayer, TopState, leg_over, plan_report, position_of

__all__ = [
    "LatentTopLayer",
    "LatentTopState",
    "PipelineAgent",
    "PipelineState",
    "hierarchy_robot",
    "pipeline_robot",
]


@dataclass(frozen=True, slots=True)
class PipelineState:
    """The pipeline's belief state: the locations still to visit, the current one, and the leg's length."""

    to_do: tuple[str, ...]
    goal: str | None = None
    leg_ticks: int = 0


class PipelineAgent(Layer[PipelineState, BodyPercept, Steer, PlanReport, None]):
    """Perceive, reason, act, in one controller directly on the body.

    Each step it judges arrival, chooses the next location of its plan when
    the last was reached (or given up on), and steers: left when the whisker
    is on, otherwise towards the goal as the seed's middle layer does. With no
    latency it drives exactly as the seed's two layers do; with a latency of k
    ticks, every command, the whisker's left turn included, comes k ticks
    after the percept it answers.
    """

    name = "pipeline"

    def __init__(  # noqa: PLR0913 - the robot's numbers are keywords a user may set
        self,
        below: VirtualBody[BodyPercept, Steer],
        plan: Sequence[str],
        locations: Mapping[str, Point],
        config: MiddleConfig | None = None,
        *,
        period: int = 1,
        latency: int = 0,
    ) -> None:
        """Follow ``plan`` through the live ``locations``; commands take effect ``latency`` ticks late."""
        super().__init__(below, period=period, latency=latency)
        self.plan = tuple(plan)
        self.locations = locations
        self.config = config if config is not None else MiddleConfig()

    def initial_state(self) -> PipelineState:
        """All of the plan to do."""
        return PipelineState(self.plan)

    def initial_command(self) -> Steer:
        """Before its first decision takes effect the robot keeps its heading (its speed never changes)."""
        return Steer.STRAIGHT

    def _progress(self, state: PipelineState, percept: BodyPercept) -> Progress:
        goal = None if state.goal is None else position_of(self.locations, state.goal)
        cfg = self.config
        return progress(
            goal, state.leg_ticks, percept.x, percept.y, percept.crashed, cfg.arrive_within, cfg.give_up_after
        )

    def perceive(self, state: PipelineState, percept: BodyPercept) -> PlanReport:
        """Which location was reached or given up on, as the seed's top layer reports it."""
        return plan_report(state.goal, state.to_do, self._progress(state, percept))

    def transition(self, state: PipelineState, percept: BodyPercept, command: None) -> PipelineState:
        """Take the next location when the last one was reached or given up on; count the leg's ticks."""
        del command
        p = self._progress(state, percept)
        if state.to_do and leg_over(state.goal, p):
            return PipelineState(state.to_do[1:], state.to_do[0], self.period)
        if p.arrived or p.gave_up:
            return PipelineState((), None, 0)  # the plan is done
        if state.goal is None:
            return state
        return PipelineState(state.to_do, state.goal, state.leg_ticks + self.period)

    def command(self, state: PipelineState, percept: BodyPercept, command: None) -> Steer:
        """Left if the whisker is on, else towards the goal chosen at this step."""
        # While the whisker is on, the goal is not looked up: the command is left whatever it is.
        name = None if percept.whisker else self.transition(state, percept, command).goal
        goal = None if name is None else position_of(self.locations, name)
        within = self.config.straight_within
        return steer(percept.whisker, percept.x, percept.y, percept.compass, goal, within)


@dataclass(frozen=True, slots=True)
class LatentTopState:
    """The seed's top-layer state, and how many base ticks the last goal still needs to take effect."""

    top: TopState
    wait: int = 0


class LatentTopLayer(Layer[LatentTopState, Progress, "Point | None", PlanReport, None]):
    """The seed's top layer, for when it takes ``latency`` ticks to decide.

    Until a new goal has reached the middle layer, the middle layer still
    judges arrival against the old one; this layer knows its own latency and
    disregards arrivals and give-ups for that long, so it does not skip a
    location it has not been to. Otherwise it is :class:`TopLayer`.
    """

    name = "top"

    def __init__(
        self,
        below: VirtualBody[Progress, Point | None],
        plan: Sequence[str],
        locations: Mapping[str, Point],
        *,
        period: int = 1,
        latency: int = 0,
    ) -> None:
        """Follow ``plan`` through the live ``locations``, deciding each goal ``latency`` ticks late."""
        super().__init__(below, period=period, latency=latency)
        self.top = TopLayer(below, plan, locations, period=period)

    def initial_state(self) -> LatentTopState:
        """The seed's initial state, nothing in flight."""
        return LatentTopState(self.top.initial_state())

    def _heard(self, state: LatentTopState, percept: Progress) -> Progress:
        if state.wait <= 0 or not (percept.arrived or percept.gave_up):
            return percept
        return progress_of(arrived=False, gave_up=False, crashed=percept.crashed)

    def perceive(self, state: LatentTopState, percept: Progress) -> PlanReport:
        """The seed's report, on what this layer heeds."""
        return self.top.perceive(state.top, self._heard(state, percept))

    def transition(self, state: LatentTopState, percept: Progress, command: None) -> LatentTopState:
        """The seed's transition; a new goal starts the wait for it to take effect."""
        nxt = self.top.transition(state.top, self._heard(state, percept), command)
        wait = self.latency if nxt != state.top else state.wait - self.period
        return LatentTopState(nxt, max(0, wait))

    def command(self, state: LatentTopState, percept: Progress, command: None) -> Point | None:
        """The seed's goal position."""
        return self.top.command(state.top, self._heard(state, percept), command)


def pipeline_robot(  # noqa: PLR0913 - each part of the robot is a keyword a user may set
    world: World,
    plan: Sequence[str],
    *,
    latency: int = 0,
    body: BodyConfig | None = None,
    middle: MiddleConfig | None = None,
    noise: NoiseConfig | None = None,
) -> PipelineAgent:
    """The pipeline architecture: one controller on the body, its commands ``latency`` ticks late."""
    return PipelineAgent(
        body_in(world, body, None, noise), world.check_plan(plan), world.locations, middle, latency=latency
    )


def hierarchy_robot(  # noqa: PLR0913 - each part of the robot is a keyword a user may set
    world: World,
    plan: Sequence[str],
    *,
    latency: int = 0,
    body: BodyConfig | None = None,
    middle: MiddleConfig | None = None,
    noise: NoiseConfig | None = None,
) -> LatentTopLayer:
    """The seed's hierarchy with a slow top layer: its goals take effect ``latency`` ticks late."""
    return LatentTopLayer(
        MiddleLayer(body_in(world, body, None, noise), middle),
        world.check_plan(plan),
        world.locations,
        latency=latency,
    )
