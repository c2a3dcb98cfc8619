"""What should be in an agent's state? Three controllers of the delivery robot, under the seed's top layer.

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

Each steers, judges arrival and integrates its pose by the seed's own
functions (:mod:`situated.delivery.steering`,
:func:`~situated.delivery.middle.progress`,
:func:`~situated.delivery.body.turn_and_move`), so with an exact body the
first two drive exactly as the seed's middle layer does.
:func:`agent_robot` builds any of them. The pipeline and the slow top layer of
the latency experiment are in :mod:`situated.delivery.pipeline`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from math import cos, radians, sin
from typing import NamedTuple

from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.geometry import Point, normalize_heading
from situated.layer import Layer
from situated.world import Pose, World
from situated.world_script import WorldScript

from .body import BodyConfig, BodyPercept, Steer, turn_and_move
from .middle import MiddleConfig, MiddleLayer, Progress, next_leg, progress
from .noise import NoiseConfig
from .scripted import body_in
from .steering import heading_difference, steer, steer_towards
from .top import TopLayer

__all__ = [
    "Agent",
    "BeliefConfig",
    "BeliefLayer",
    "BeliefState",
    "DeadReckoningLayer",
    "DeadReckoningState",
    "agent_robot",
]

_LEFT, _STRAIGHT, _RIGHT = Steer.LEFT, Steer.STRAIGHT, Steer.RIGHT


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
        if period != 1:
            raise ValueError("a dead-reckoning layer must run every tick: it integrates every command")
        super().__init__(below, period=period)
        self.start = start
        self.body_config = body if body is not None else BodyConfig()
        self.config = config if config is not None else MiddleConfig()

    def initial_state(self) -> DeadReckoningState:
        """No goal yet, at the start pose."""
        s = self.start
        return DeadReckoningState(None, 0, s.x, s.y, s.heading)

    def perceive(self, state: DeadReckoningState, percept: BodyPercept) -> Progress:
        """Arrival and giving up, judged from the integrated pose."""
        cfg = self.config
        return progress(
            state.goal,
            state.leg_ticks,
            state.x,
            state.y,
            percept.crashed,
            cfg.arrive_within,
            cfg.give_up_after,
        )

    def command(self, state: DeadReckoningState, percept: BodyPercept, command: Point | None) -> Steer:
        """Left if the whisker is on, else towards the goal from the integrated pose."""
        return steer(percept.whisker, state.x, state.y, state.heading, command, self.config.straight_within)

    def transition(
        self, state: DeadReckoningState, percept: BodyPercept, command: Point | None
    ) -> DeadReckoningState:
        """Integrate this tick's command into the pose."""
        goal, leg = next_leg(command, state.goal, state.leg_ticks, self.period)
        x, y, h = turn_and_move(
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
        if period != 1:
            raise ValueError("a belief-state layer must run every tick: it predicts its pose every command")
        super().__init__(below, period=period)
        self.start = start
        self.body_config = body if body is not None else BodyConfig()
        self.config = config if config is not None else MiddleConfig()
        self.belief = belief if belief is not None else BeliefConfig()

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
            d = heading_difference(percept.compass, state.heading)
            h = normalize_heading(state.heading + b.compass_gain * d)
        return x, y, h

    def perceive(self, state: BeliefState, percept: BodyPercept) -> Progress:
        """Arrival and giving up, judged from the pose estimate."""
        x, y, _ = self.estimate(state, percept)
        cfg = self.config
        return progress(
            state.goal, state.leg_ticks, x, y, percept.crashed, cfg.arrive_within, cfg.give_up_after
        )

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
        goal, leg = next_leg(command, state.goal, state.leg_ticks, self.period)
        x, y, h = self.estimate(state, percept)
        walls = state.walls
        met_at = state.met_at if goal == state.goal else None
        if percept.whisker:
            walls = walls | self.felt(x, y, h)
        if goal is None:
            choice = _LEFT if percept.whisker else _STRAIGHT
        elif percept.whisker:
            choice = _LEFT
            if met_at is None:
                met_at = math.hypot(goal.x - x, goal.y - y)
        elif met_at is None:
            choice = steer_towards(x, y, h, goal, self.config.straight_within)
        elif math.hypot(goal.x - x, goal.y - y) < met_at - self.belief.leave_margin and self.clear_way(
            walls, x, y, goal
        ):
            met_at = None
            choice = steer_towards(x, y, h, goal, self.config.straight_within)
        else:
            choice = _RIGHT  # back towards the wall being followed
        nx, ny, nh = turn_and_move(x, y, h, choice, self.body_config)
        return _Decision(choice, BeliefState(goal, leg, nx, ny, nh, walls, met_at))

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
    base = body_in(world, body, script, noise)
    below: Layer[object, BodyPercept, Steer, Progress, Point | None]
    if agent is Agent.REACTIVE:
        below = MiddleLayer(base, middle)  # type: ignore[assignment]
    elif agent is Agent.DEAD_RECKONING:
        below = DeadReckoningLayer(base, world.start, body, middle)  # type: ignore[assignment]
    else:
        below = BeliefLayer(base, world.start, body, middle, belief)  # type: ignore[assignment]
    return TopLayer(below, checked, world.locations)
