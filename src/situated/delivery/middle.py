"""The middle layer: steer towards the goal position, avoid obstacles, report arrival."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, NamedTuple

from mypy_extensions import mypyc_attr

from situated._pickling import rebuilt_by_init
from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.geometry import Point
from situated.layer import Layer

from .body import BodyPercept, Steer
from .steering import steer

__all__ = [
    "MiddleConfig",
    "MiddleLayer",
    "MiddleState",
    "Progress",
    "merge_progress",
    "next_leg",
    "progress",
    "progress_of",
]


@dataclass(frozen=True)
class Progress:
    """What the middle layer tells the top layer at one tick."""

    arrived: bool = False
    """Within the arrival distance of the previous goal position."""
    gave_up: bool = False
    """Too many ticks on this leg without arriving."""
    crashed: bool = False
    """The body has crashed."""


# Every Progress there can be, built once: the hot path never allocates one.
_PROGRESS: Final = tuple(Progress(bool(i & 4), bool(i & 2), bool(i & 1)) for i in range(8))
NOTHING: Final = _PROGRESS[0]


def merge_progress(earlier: Progress, later: Progress) -> Progress:
    """Two reports the top layer has not seen yet, as one: arrival and giving up are kept."""
    return progress_of(earlier.arrived or later.arrived, earlier.gave_up or later.gave_up, later.crashed)


def progress_of(arrived: bool, gave_up: bool, crashed: bool) -> Progress:
    """The one shared :class:`Progress` with these flags."""
    return _PROGRESS[4 * arrived + 2 * gave_up + crashed]


# The middle layer's judgements, written once: every controller that reports Progress calls these.


def progress(  # noqa: PLR0913, PLR0917 - plain numbers, as in situated.geometry
    goal: Point | None,
    leg_ticks: int,
    x: float,
    y: float,
    crashed: bool,
    arrive_within: float,
    give_up_after: int | None,
) -> Progress:
    """Arrived (nearer ``goal`` than ``arrive_within``), gave up (the leg lasted ``give_up_after``), crashed.

    (x, y) is the position the controller believes it has; ``goal`` is the
    goal of the leg so far, so arrival is judged against the previous goal.
    """
    if goal is None:
        return _PROGRESS[1] if crashed else NOTHING
    dx = x - goal.x
    dy = y - goal.y
    arrived = math.sqrt(dx * dx + dy * dy) < arrive_within
    gave_up = give_up_after is not None and leg_ticks >= give_up_after
    if arrived or gave_up or crashed:
        return _PROGRESS[4 * arrived + 2 * gave_up + crashed]
    return NOTHING


def next_leg(
    goal: Point | None, previous: Point | None, leg_ticks: int, period: int
) -> tuple[Point | None, int]:
    """The goal of the leg after this tick and its length in base ticks: a new goal starts a new leg."""
    if goal is previous or goal == previous:
        return previous, leg_ticks + period
    return goal, period


class MiddleState(NamedTuple):
    """The previous goal position and how many base ticks the current leg has lasted.

    A NamedTuple because a new one is made every tick.
    """

    goal: Point | None
    leg_ticks: int


@dataclass(frozen=True)
class MiddleConfig:
    """The middle layer's numbers; the defaults are the seed's."""

    straight_within: float = 11.0
    """Degrees either side of the heading within which the goal counts as straight ahead."""
    arrive_within: float = 3.0
    """Distance to the goal that counts as arrived."""
    give_up_after: int | None = 200
    """Ticks on one leg before reporting giving up; ``None`` never gives up."""

    def __post_init__(self) -> None:
        """Reject non-finite and negative numbers."""
        for name in ("straight_within", "arrive_within"):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0:
                raise SituatedError(f"{name}: expected a non-negative finite number, got {v!r}")
        g = self.give_up_after
        if g is not None and (isinstance(g, bool) or not isinstance(g, int) or g < 1):
            raise SituatedError(f"give_up_after: expected a positive whole number of ticks, got {g!r}")


# A new state every tick: ``MiddleState(...)`` runs NamedTuple's Python-level ``__new__``, which cost
# the compiled hierarchy a quarter of its speed (bench_delivery.py, measured alternately); building the
# tuple directly gives the same value. The body builds its percepts the same way.
_new_state: Final = tuple.__new__
_MiddleState: Final = MiddleState


@mypyc_attr(allow_interpreted_subclasses=True)
class MiddleLayer(Layer[MiddleState, BodyPercept, Steer, Progress, "Point | None"]):
    """The seed's middle layer.

    ``steer(left)`` when the whisker is on; otherwise towards the goal, with
    d = (G - C + 540) mod 360 - 180: left when d > 11, right when d < -11,
    straight otherwise. ``arrived`` is judged against the previous goal.
    """

    name = "middle"

    def __init__(
        self,
        below: VirtualBody[BodyPercept, Steer],
        config: MiddleConfig | None = None,
        *,
        period: int = 1,
    ) -> None:
        """Stack on ``below`` (normally the body)."""
        super().__init__(below, period=period)
        self.config = config if config is not None else MiddleConfig()
        # Copied out of the config: they are read every tick.
        self._arrive_within = self.config.arrive_within
        self._give_up_after = self.config.give_up_after
        self._straight_within = self.config.straight_within

    def initial_state(self) -> MiddleState:
        """No previous goal."""
        return MiddleState(None, 0)

    def perceive(self, state: MiddleState, percept: BodyPercept) -> Progress:
        """Arrived, gave up or crashed, judged against the previous goal."""
        goal, leg_ticks = state
        x, y, _, _, crashed = percept
        return progress(goal, leg_ticks, x, y, crashed, self._arrive_within, self._give_up_after)

    def merge(self, earlier: Progress, later: Progress) -> Progress:
        """Keep arrival and giving up until the top layer has seen them."""
        return merge_progress(earlier, later)

    def command(self, state: MiddleState, percept: BodyPercept, command: Point | None) -> Steer:
        """The steering direction; it needs only the percept and the goal from above."""
        return self.step(state, percept, command)[0]

    def transition(self, state: MiddleState, percept: BodyPercept, command: Point | None) -> MiddleState:
        """Remember the goal; count the base ticks since it last changed."""
        return self.step(state, percept, command)[1]

    def step(
        self, state: MiddleState, percept: BodyPercept, command: Point | None
    ) -> tuple[Steer, MiddleState]:
        """Steer towards the goal (left while the whisker is on); remember the goal and the leg's length."""
        x, y, compass, whisker, _ = percept
        goal, leg_ticks = next_leg(command, state.goal, state.leg_ticks, self.period)
        nxt: MiddleState = _new_state(_MiddleState, (goal, leg_ticks))
        return steer(whisker, x, y, compass, command, self._straight_within), nxt


# Compiled, these values can be pickled and copied only through __init__ (situated._pickling).
rebuilt_by_init(Progress)
rebuilt_by_init(MiddleConfig)
