"""The middle layer: steer towards the goal position, avoid obstacles, report arrival."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final, NamedTuple

from mypy_extensions import mypyc_attr

from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.geometry import Point
from situated.layer import Layer

from .body import BodyPercept, Steer

__all__ = ["MiddleConfig", "MiddleLayer", "MiddleState", "Progress", "merge_progress"]


@dataclass(frozen=True)
class Progress:
    """What the middle layer tells the top layer at one tick."""

    arrived: bool = False
    """Within the arrival distance of the previous goal position."""
    gave_up: bool = False
    """Too many ticks on this leg without arriving."""
    crashed: bool = False
    """The body has crashed."""

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (Progress, (self.arrived, self.gave_up, self.crashed))


# Every Progress there can be, built once: the hot path never allocates one.
_PROGRESS: Final = tuple(Progress(bool(i & 4), bool(i & 2), bool(i & 1)) for i in range(8))
NOTHING: Final = _PROGRESS[0]


def merge_progress(earlier: Progress, later: Progress) -> Progress:
    """Two reports the top layer has not seen yet, as one: arrival and giving up are kept."""
    return _PROGRESS[
        4 * (earlier.arrived or later.arrived) + 2 * (earlier.gave_up or later.gave_up) + later.crashed
    ]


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

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (MiddleConfig, (self.straight_within, self.arrive_within, self.give_up_after))


_LEFT: Final = Steer.LEFT
_STRAIGHT: Final = Steer.STRAIGHT
_RIGHT: Final = Steer.RIGHT
_new_state: Final = tuple.__new__
# Read once: compiled code would look a class or a math function up in a module's dict on every call.
_MiddleState: Final = MiddleState
_atan2: Final = math.atan2
#: ``x * _DEGREES`` is ``math.degrees(x)`` bit for bit: CPython multiplies by the same constant.
_DEGREES: Final = 180.0 / math.pi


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
        self.config = config if config is not None else MiddleConfig()
        # Copied out of the config: they are read every tick.
        self._arrive_within = self.config.arrive_within
        self._give_up_after = self.config.give_up_after
        self._straight_within = self.config.straight_within
        super().__init__(below, period=period)

    def initial_state(self) -> MiddleState:
        """No previous goal."""
        return MiddleState(None, 0)

    def perceive(self, state: MiddleState, percept: BodyPercept) -> Progress:
        """Arrived, gave up or crashed, judged against the previous goal."""
        goal, leg_ticks = state
        crashed = percept[4]
        if goal is None:
            return _PROGRESS[1] if crashed else NOTHING
        dx = percept[0] - goal.x
        dy = percept[1] - goal.y
        arrived = math.sqrt(dx * dx + dy * dy) < self._arrive_within
        limit = self._give_up_after
        gave_up = limit is not None and leg_ticks >= limit
        if arrived or gave_up or crashed:
            return _PROGRESS[4 * arrived + 2 * gave_up + crashed]
        return NOTHING

    def merge(self, earlier: Progress, later: Progress) -> Progress:
        """Keep arrival and giving up until the top layer has seen them."""
        return merge_progress(earlier, later)

    def command(self, state: MiddleState, percept: BodyPercept, command: Point | None) -> Steer:
        """The steering direction; it needs only the percept and the goal from above."""
        del state
        if percept.whisker:
            return _LEFT
        if command is None:
            return _STRAIGHT
        g = math.degrees(math.atan2(command.y - percept.y, command.x - percept.x))
        d = (g - percept.compass + 540.0) % 360.0 - 180.0
        within = self.config.straight_within
        if d > within:
            return _LEFT
        if d < -within:
            return _RIGHT
        return _STRAIGHT

    def transition(self, state: MiddleState, percept: BodyPercept, command: Point | None) -> MiddleState:
        """Remember the goal; count the base ticks since it last changed."""
        del percept
        prev = state.goal
        if command is prev or command == prev:
            return MiddleState(prev, state.leg_ticks + self.period)
        return MiddleState(command, self.period)

    def step(
        self, state: MiddleState, percept: BodyPercept, command: Point | None
    ) -> tuple[Steer, MiddleState]:
        """Both at once; the runner's hot path, so :meth:`command` and :meth:`transition` are inlined."""
        prev, leg_ticks = state
        nxt: MiddleState = (
            _new_state(_MiddleState, (prev, leg_ticks + self.period))
            if command is prev or command == prev
            else _new_state(_MiddleState, (command, self.period))
        )
        if percept[3]:  # whisker
            return _LEFT, nxt
        if command is None:
            return _STRAIGHT, nxt
        d = (
            _atan2(command.y - percept[1], command.x - percept[0]) * _DEGREES - percept[2] + 540.0
        ) % 360.0 - 180.0
        within = self._straight_within
        if d > within:
            return _LEFT, nxt
        if d < -within:
            return _RIGHT, nxt
        return _STRAIGHT, nxt
