"""Other controllers for the delivery task, to test the seed's arguments against.

* :class:`PipelineAgent`: one controller that perceives, decides where to go
  and steers, all in one step, for the seed's "perceive, reason, act"
  architecture; give it a ``latency`` and its every command is late.
* :class:`LatentTopLayer`: the seed's top layer when it takes time to decide
  the next goal, for the hierarchy under the same latency.
* The **purely reactive** controller is the seed's own middle layer
  (:class:`~situated.delivery.MiddleLayer`): its command at T is a function of
  the percept and the goal at T; it keeps no belief about the robot or the
  world, only the goal it was handed (to judge arrival) and the leg's length.
* :class:`DeadReckoningLayer`: integrates its own commands from the start
  pose; it never reads the position or the compass, only the whisker.
* :class:`BeliefLayer`: its belief state is a model of the world: an estimate
  of its pose, and a map of the walls its whisker has felt, which it plans
  routes through. It escapes the trap world, where the seed's controller
  crashes into the wall between it and the goal.

Each sits under the seed's :class:`~situated.delivery.TopLayer` (the pipeline
replaces both layers); :func:`agent_robot` builds any of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from math import atan2, cos, degrees, radians, sin, sqrt
from typing import NamedTuple

from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.geometry import Point, normalize_heading
from situated.layer import Layer
from situated.world import Pose, World
from situated.world_script import WorldScript

from .body import BodyConfig, BodyPercept, DeliveryBody, Steer
from .middle import NOTHING, MiddleConfig, MiddleLayer, Progress
from .noise import NoiseConfig, NoisyBody
from .scripted import ScriptedNoisyBody, body_in
from .top import PlanReport, TopLayer, TopState

__all__ = [
    "Agent",
    "BeliefConfig",
    "BeliefLayer",
    "BeliefState",
    "DeadReckoningLayer",
    "DeadReckoningState",
    "LatentTopLayer",
    "LatentTopState",
    "PipelineAgent",
    "PipelineState",
    "agent_robot",
    "hierarchy_robot",
    "pipeline_robot",
    "steer_towards",
]

_LEFT, _STRAIGHT, _RIGHT = Steer.LEFT, Steer.STRAIGHT, Steer.RIGHT
_CRASHED = Progress(crashed=True)


def steer_towards(x: float, y: float, compass: float, goal: Point, within: float) -> Steer:
    """The seed's ``goal_is``: with d = (G - C + 540) mod 360 - 180, left if d > within, right if d < -within.

    The same arithmetic as :class:`~situated.delivery.MiddleLayer`, so the same commands.
    """
    d = (degrees(atan2(goal.y - y, goal.x - x)) - compass + 540.0) % 360.0 - 180.0
    if d > within:
        return _LEFT
    if d < -within:
        return _RIGHT
    return _STRAIGHT


def _integrate(
    x: float, y: float, heading: float, command: Steer, cfg: BodyConfig
) -> tuple[float, float, float]:
    """Where the exact body ends up after ``command``: the same arithmetic, so the same bits."""
    if command is _LEFT:
        heading += cfg.turn
        if heading >= 360.0:
            heading = normalize_heading(heading)
    elif command is _RIGHT:
        heading -= cfg.turn
        if heading < 0.0:
            heading = normalize_heading(heading)
    move = radians(heading)
    return x + cfg.speed * cos(move), y + cfg.speed * sin(move), heading


def _leg(
    goal: Point | None, state_goal: Point | None, leg_ticks: int, period: int
) -> tuple[Point | None, int]:
    """The middle layer's bookkeeping: the goal handed down, and base ticks since it changed."""
    if goal is state_goal or goal == state_goal:
        return state_goal, leg_ticks + period
    return goal, period


def _progress(
    cfg: MiddleConfig, goal: Point | None, leg_ticks: int, at: tuple[float, float], crashed: bool
) -> Progress:
    """The middle layer's report, judged from the pose (x, y) the controller believes it has."""
    if goal is None:
        return _CRASHED if crashed else NOTHING
    dx, dy = at[0] - goal.x, at[1] - goal.y
    arrived = sqrt(dx * dx + dy * dy) < cfg.arrive_within
    limit = cfg.give_up_after
    gave_up = limit is not None and leg_ticks >= limit
    if arrived or gave_up or crashed:
        return Progress(arrived, gave_up, crashed)
    return NOTHING


# -- time for thinking: the pipeline, and the hierarchy's slow top layer ----------------------------------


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
        self.plan = tuple(plan)
        self.locations = locations
        self.config = config if config is not None else MiddleConfig()
        super().__init__(below, period=period, latency=latency)

    def initial_state(self) -> PipelineState:
        """All of the plan to do."""
        return PipelineState(self.plan)

    def initial_command(self) -> Steer:
        """Before its first decision takes effect the robot keeps its heading (its speed never changes)."""
        return _STRAIGHT

    def _where(self, name: str) -> Point:
        try:
            return self.locations[name]
        except KeyError:
            raise SituatedError(f"location {name!r} in the plan is no longer in the world") from None

    def _progress(self, state: PipelineState, percept: BodyPercept) -> Progress:
        goal = None if state.goal is None else self._where(state.goal)
        return _progress(self.config, goal, state.leg_ticks, (percept.x, percept.y), percept.crashed)

    def perceive(self, state: PipelineState, percept: BodyPercept) -> PlanReport:
        """Which location was reached or given up on, as the seed's top layer reports it."""
        p = self._progress(state, percept)
        if not (p.arrived or p.gave_up):
            if p.crashed:
                return PlanReport(crashed=True)
            if state.goal is None and not state.to_do:
                return PlanReport(done=True)
            return PlanReport()
        return PlanReport(
            arrived=state.goal if p.arrived else None,
            gave_up=state.goal if p.gave_up and not p.arrived else None,
            done=not state.to_do,
            crashed=p.crashed,
        )

    def transition(self, state: PipelineState, percept: BodyPercept, command: None) -> PipelineState:
        """Take the next location when the last one was reached or given up on; count the leg's ticks."""
        del command
        p = self._progress(state, percept)
        if (state.goal is None or p.arrived or p.gave_up) and state.to_do:
            return PipelineState(state.to_do[1:], state.to_do[0], self.period)
        if p.arrived or p.gave_up:
            return PipelineState((), None, 0)  # the plan is done
        if state.goal is None:
            return state
        return PipelineState(state.to_do, state.goal, state.leg_ticks + self.period)

    def command(self, state: PipelineState, percept: BodyPercept, command: None) -> Steer:
        """Left if the whisker is on, else towards the goal chosen at this step."""
        if percept.whisker:
            return _LEFT
        goal = self.transition(state, percept, command).goal
        if goal is None:
            return _STRAIGHT
        return steer_towards(
            percept.x, percept.y, percept.compass, self._where(goal), self.config.straight_within
        )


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
        self.top = TopLayer(below, plan, locations, period=period)
        super().__init__(below, period=period, latency=latency)

    def initial_state(self) -> LatentTopState:
        """The seed's initial state, nothing in flight."""
        return LatentTopState(self.top.initial_state())

    def _heard(self, state: LatentTopState, percept: Progress) -> Progress:
        if state.wait <= 0 or not (percept.arrived or percept.gave_up):
            return percept
        return _CRASHED if percept.crashed else NOTHING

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
        _body(world, body, noise, None), world.check_plan(plan), world.locations, middle, latency=latency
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
        MiddleLayer(_body(world, body, noise, None), middle),
        world.check_plan(plan),
        world.locations,
        latency=latency,
    )


# -- what should be in the state ---------------------------------------------------------------------------


class DeadReckoningState(NamedTuple):
    """The goal handed down, the leg's length, and the pose the controller has integrated."""

    goal: Point | None
    leg_ticks: int
    x: float
    y: float
    heading: float


class DeadReckoningLayer(Layer[DeadReckoningState, BodyPercept, Steer, Progress, "Point | None"]):
    """Knows where it is only by integrating its own commands from the start pose.

    It reads the whisker (to turn left off walls, like the seed's middle
    layer) and the crashed flag (to pass it up), never the position or the
    compass. With an exact body its estimate is exact, and it drives as the
    seed's middle layer does; with a noisy body the estimate drifts.
    """

    name = "dead-reckoning"

    def __init__(
        self,
        below: VirtualBody[BodyPercept, Steer],
        start: Pose,
        body: BodyConfig | None = None,
        config: MiddleConfig | None = None,
        *,
        period: int = 1,
    ) -> None:
        """Start from ``start``, believing the body moves as ``body`` says."""
        self.start = start
        self.body_config = body if body is not None else BodyConfig()
        self.config = config if config is not None else MiddleConfig()
        if period != 1:
            raise ValueError("a dead-reckoning layer must run every tick: it integrates every command")
        super().__init__(below, period=period)

    def initial_state(self) -> DeadReckoningState:
        """No goal yet, at the start pose."""
        s = self.start
        return DeadReckoningState(None, 0, s.x, s.y, s.heading)

    def perceive(self, state: DeadReckoningState, percept: BodyPercept) -> Progress:
        """Arrival and giving up, judged from the integrated pose."""
        return _progress(self.config, state.goal, state.leg_ticks, (state.x, state.y), percept.crashed)

    def command(self, state: DeadReckoningState, percept: BodyPercept, command: Point | None) -> Steer:
        """Left if the whisker is on, else towards the goal from the integrated pose."""
        if percept.whisker:
            return _LEFT
        if command is None:
            return _STRAIGHT
        return steer_towards(state.x, state.y, state.heading, command, self.config.straight_within)

    def transition(
        self, state: DeadReckoningState, percept: BodyPercept, command: Point | None
    ) -> DeadReckoningState:
        """Integrate this tick's command into the pose."""
        goal, leg = _leg(command, state.goal, state.leg_ticks, self.period)
        x, y, h = _integrate(
            state.x, state.y, state.heading, self.command(state, percept, command), self.body_config
        )
        return DeadReckoningState(goal, leg, x, y, h)


@dataclass(frozen=True, slots=True)
class BeliefConfig:
    """The world-model controller's numbers."""

    cell: float = 2.0
    """Side of a cell of the wall map, in units."""
    sight: float = 30.0
    """How far towards the goal the map must show no felt wall before the robot leaves a wall, in units."""
    leave_margin: float = 1.0
    """How much nearer the goal than where it met the wall the robot must be to leave it, in units."""
    position_gain: float = 1.0
    """How far each position reading pulls the pose estimate, in (0, 1]; 1 trusts the reading entirely."""
    compass_gain: float = 1.0
    """The same for the compass."""

    def __post_init__(self) -> None:
        """Reject nonsense numbers."""
        for name in ("cell", "sight", "leave_margin"):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0 or (name == "cell" and v == 0):
                raise SituatedError(f"belief.{name}: expected a positive finite number, got {v!r}")
        for name in ("position_gain", "compass_gain"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 < v <= 1):
                raise SituatedError(f"belief.{name}: expected a number in (0, 1], got {v!r}")


Cell = tuple[int, int]


@dataclass(frozen=True, slots=True)
class BeliefState:
    """A model of the robot and its world.

    ``x``, ``y`` and ``heading`` are the pose the controller predicts for this
    tick (from its last estimate and command); ``walls`` are the map cells
    where the whisker has felt a wall. ``met_at`` is the distance to the goal
    at which the robot met the wall it is following (``None`` while it heads
    straight for the goal).
    """

    goal: Point | None
    leg_ticks: int
    x: float
    y: float
    heading: float
    walls: frozenset[Cell] = frozenset()
    met_at: float | None = None


class _Decision(NamedTuple):
    command: Steer
    state: BeliefState


class BeliefLayer(Layer[BeliefState, BodyPercept, Steer, Progress, "Point | None"]):
    """A belief state that is a model of the world: where the robot is, and where the walls are.

    Each tick it fuses its predicted pose with the position and compass
    readings, and marks on its map the cells along the outer half of the
    whisker whenever the whisker is on. It heads for the goal as the seed's
    middle layer does until the whisker meets a wall; then it follows that
    wall, keeping it on its right (left while the whisker is on, right while it
    is off), and leaves it only when it is nearer the goal than where it met
    the wall *and* its map shows no felt wall on the way. The seed's
    controller, which has no memory, turns back to the goal as soon as the
    whisker is off, and so never gets out of the trap world (it crashes there).
    """

    name = "belief"

    def __init__(  # noqa: PLR0913 - each part of the robot is a keyword a user may set
        self,
        below: VirtualBody[BodyPercept, Steer],
        start: Pose,
        body: BodyConfig | None = None,
        config: MiddleConfig | None = None,
        belief: BeliefConfig | None = None,
        *,
        period: int = 1,
    ) -> None:
        """Start from ``start`` with an empty map."""
        self.start = start
        self.body_config = body if body is not None else BodyConfig()
        self.config = config if config is not None else MiddleConfig()
        self.belief = belief if belief is not None else BeliefConfig()
        if period != 1:
            raise ValueError("a belief-state layer must run every tick: it predicts its pose every command")
        super().__init__(below, period=period)

    def initial_state(self) -> BeliefState:
        """No goal, at the start pose, an empty map."""
        s = self.start
        return BeliefState(None, 0, s.x, s.y, s.heading)

    def estimate(self, state: BeliefState, percept: BodyPercept) -> tuple[float, float, float]:
        """The pose estimate at this tick: the prediction pulled towards the readings."""
        b = self.belief
        if b.position_gain == 1:
            x, y = percept.x, percept.y
        else:
            x = state.x + b.position_gain * (percept.x - state.x)
            y = state.y + b.position_gain * (percept.y - state.y)
        if b.compass_gain == 1:
            h = percept.compass
        else:
            d = (percept.compass - state.heading + 540.0) % 360.0 - 180.0
            h = normalize_heading(state.heading + b.compass_gain * d)
        return x, y, h

    def perceive(self, state: BeliefState, percept: BodyPercept) -> Progress:
        """Arrival and giving up, judged from the pose estimate."""
        x, y, _ = self.estimate(state, percept)
        return _progress(self.config, state.goal, state.leg_ticks, (x, y), percept.crashed)

    def _cell(self, x: float, y: float) -> Cell:
        c = self.belief.cell
        return (math.floor(x / c), math.floor(y / c))

    def felt(self, x: float, y: float, heading: float) -> frozenset[Cell]:
        """The map cells to mark for a whisker touching a wall, seen from pose (x, y, heading).

        The wall crosses the whisker somewhere; the outer half is marked, since
        the inner half is more often the free space the robot is in.
        """
        cfg = self.body_config
        a = radians(heading - cfg.whisker_angle)
        ux, uy = cos(a), sin(a)
        length = cfg.whisker_length
        step = self.belief.cell / 2
        n = max(1, math.ceil(length / 2 / step))
        return frozenset(
            self._cell(x + ux * (length / 2 + k * step), y + uy * (length / 2 + k * step))
            for k in range(n + 1)
        )

    def clear_way(self, walls: frozenset[Cell], x: float, y: float, goal: Point) -> bool:
        """Whether the map shows no felt wall (or a cell beside one) on the straight way to ``goal``."""
        dist = math.hypot(goal.x - x, goal.y - y)
        if dist == 0 or not walls:
            return True
        reach = min(dist, self.belief.sight)
        step = self.belief.cell / 2
        ux, uy = (goal.x - x) / dist, (goal.y - y) / dist
        for k in range(1, math.ceil(reach / step) + 1):
            cx, cy = self._cell(x + ux * k * step, y + uy * k * step)
            for dx, dy in _AROUND:
                if (cx + dx, cy + dy) in walls:
                    return False
        return True

    def decide(self, state: BeliefState, percept: BodyPercept, command: Point | None) -> _Decision:
        """The command, and the next belief state (with its pose predicted for the next tick)."""
        goal, leg = _leg(command, state.goal, state.leg_ticks, self.period)
        x, y, h = self.estimate(state, percept)
        walls = state.walls
        met_at = state.met_at if goal == state.goal else None
        if percept.whisker:
            walls = walls | self.felt(x, y, h)
        if goal is None:
            steer = _LEFT if percept.whisker else _STRAIGHT
        elif percept.whisker:
            steer = _LEFT
            if met_at is None:
                met_at = math.hypot(goal.x - x, goal.y - y)
        elif met_at is None:
            steer = steer_towards(x, y, h, goal, self.config.straight_within)
        elif math.hypot(goal.x - x, goal.y - y) < met_at - self.belief.leave_margin and self.clear_way(
            walls, x, y, goal
        ):
            met_at = None
            steer = steer_towards(x, y, h, goal, self.config.straight_within)
        else:
            steer = _RIGHT  # back towards the wall being followed
        nx, ny, nh = _integrate(x, y, h, steer, self.body_config)
        return _Decision(steer, BeliefState(goal, leg, nx, ny, nh, walls, met_at))

    def command(self, state: BeliefState, percept: BodyPercept, command: Point | None) -> Steer:
        """Left if the whisker is on; otherwise towards the goal, or back to the wall it follows."""
        return self.decide(state, percept, command).command

    def transition(self, state: BeliefState, percept: BodyPercept, command: Point | None) -> BeliefState:
        """The updated map and mode, and the pose predicted for the next tick."""
        return self.decide(state, percept, command).state

    def step(
        self, state: BeliefState, percept: BodyPercept, command: Point | None
    ) -> tuple[Steer, BeliefState]:
        """Both at once, deciding once."""
        d = self.decide(state, percept, command)
        return d.command, d.state


_AROUND = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))


# -- building robots -----------------------------------------------------------------------------------------


class Agent(Enum):
    """The three controllers of the question "what should be in an agent's state?"."""

    REACTIVE = "reactive"
    """The seed's middle layer: no belief about the robot or the world."""
    DEAD_RECKONING = "dead-reckoning"
    """Integrates its own commands; never reads position or compass."""
    BELIEF = "belief"
    """A model of the world: a pose estimate and a map of felt walls."""


def _body(
    world: World, body: BodyConfig | None, noise: NoiseConfig | None, script: WorldScript | None
) -> DeliveryBody:
    if noise is None:
        return body_in(world, body, script)
    return ScriptedNoisyBody(world, body, noise, script) if script else NoisyBody(world, body, noise)


def agent_robot(  # noqa: PLR0913 - each part of the robot is a keyword a user may set
    agent: Agent,
    world: World,
    plan: Sequence[str],
    *,
    body: BodyConfig | None = None,
    middle: MiddleConfig | None = None,
    noise: NoiseConfig | None = None,
    belief: BeliefConfig | None = None,
    script: WorldScript | None = None,
) -> TopLayer:
    """The seed's top layer following ``plan``, over ``agent``'s middle layer, on a (possibly noisy) body.

    With ``script``, the world changes by its events as the robot runs.
    """
    checked = world.check_plan(plan)
    base = _body(world, body, noise, script)
    below: Layer[object, BodyPercept, Steer, Progress, Point | None]
    if agent is Agent.REACTIVE:
        below = MiddleLayer(base, middle)  # type: ignore[assignment]
    elif agent is Agent.DEAD_RECKONING:
        below = DeadReckoningLayer(base, world.start, body, middle)  # type: ignore[assignment]
    else:
        below = BeliefLayer(base, world.start, body, middle, belief)  # type: ignore[assignment]
    return TopLayer(below, checked, world.locations)
