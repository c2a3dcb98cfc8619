"""The delivery robot's body: constant speed, three steering actions, one whisker, a compass."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

from situated.body import Body
from situated.errors import SituatedError
from situated.geometry import SegmentGrid, SegmentTable, normalize_heading, segment_hits_any
from situated.world import World

__all__ = ["BodyConfig", "BodyPercept", "DeliveryBody", "Steer"]


class Steer(Enum):
    """The body's three actions; its speed never changes."""

    LEFT = "left"
    """Turn counter-clockwise by the body's turn angle, then move."""
    STRAIGHT = "straight"
    """Keep the heading and move."""
    RIGHT = "right"
    """Turn clockwise by the body's turn angle, then move."""


class BodyPercept(NamedTuple):
    """What the body senses at one tick.

    A NamedTuple rather than a frozen dataclass: one is built every tick and a
    frozen dataclass costs about five times as much to construct.
    """

    x: float
    y: float
    compass: float
    """Heading in degrees, in [0, 360)."""
    whisker: bool
    """The whisker touches a wall."""
    crashed: bool
    """A move crossed a wall; the body no longer moves."""


def _require(name: str, value: float, *, positive: bool = False) -> None:
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        kind = "a positive" if positive else "a non-negative"
        raise SituatedError(f"{name}: expected {kind} finite number, got {value!r}")


@dataclass(frozen=True, slots=True)
class BodyConfig:
    """The body's numbers; the defaults are the book's robot."""

    speed: float = 1.0
    """Distance moved per tick."""
    turn: float = 18.0
    """Degrees turned per tick by LEFT or RIGHT."""
    whisker_angle: float = 30.0
    """Degrees the whisker points to the right of the heading."""
    whisker_length: float = 6.0

    def __post_init__(self) -> None:
        """Reject non-finite and negative numbers."""
        _require("speed", self.speed)
        _require("turn", self.turn)
        _require("whisker_angle", self.whisker_angle)
        _require("whisker_length", self.whisker_length, positive=True)


_LEFT = Steer.LEFT
_RIGHT = Steer.RIGHT
_new_percept = tuple.__new__  # skips NamedTuple's Python-level __new__ in the hot path


class DeliveryBody(Body[BodyPercept, Steer]):
    """The book's delivery robot body, in a (possibly changing) :class:`World`."""

    name = "body"

    def __init__(self, world: World, config: BodyConfig | None = None) -> None:
        """Place the body at the world's start pose."""
        self.world = world
        self.config = config if config is not None else BodyConfig()
        # Headings take few distinct values (multiples of the turn angle from the
        # start), so each heading's move and whisker vectors are computed once.
        self._vectors: dict[float, tuple[float, float, float, float]] = {}
        self._turn = self.config.turn
        self._grid = SegmentGrid(1.0, {})
        self._grid_version = -1
        self._near: SegmentTable | None = None
        self.reset()

    def reset(self) -> None:
        """Back to the world's start pose, not crashed."""
        start = self.world.start
        self.x = start.x
        self.y = start.y
        self.heading = start.heading
        self.crashed = False
        self._grid_version = -1  # look the walls up again at the new position

    def _vectors_for(self, heading: float) -> tuple[float, float, float, float]:
        cfg = self.config
        move = math.radians(heading)
        whisker = math.radians(heading - cfg.whisker_angle)
        v = (
            cfg.speed * math.cos(move),
            cfg.speed * math.sin(move),
            cfg.whisker_length * math.cos(whisker),
            cfg.whisker_length * math.sin(whisker),
        )
        self._vectors[heading] = v
        return v

    def _regrid(self) -> None:
        """The world's walls changed: fetch its grid and look the walls up again here."""
        cfg = self.config
        # The margin covers rounding at cell edges; missing a wall is never an option.
        reach = max(cfg.speed, cfg.whisker_length) * 1.01 + 1e-6
        self._grid = self.world.wall_grid(reach, max(1.0, reach / 2))
        self._grid_version = self.world.version
        self._near = self._grid.near(self.x, self.y)

    def sense(self) -> BodyPercept:
        """Position, compass, and whether the whisker touches a wall."""
        if self.world.version != self._grid_version:
            self._regrid()
        x, y, heading = self.x, self.y, self.heading
        walls = self._near
        whisker = False
        if walls is not None:
            v = self._vectors.get(heading) or self._vectors_for(heading)
            whisker = segment_hits_any(x, y, x + v[2], y + v[3], walls)
        percept: BodyPercept = _new_percept(BodyPercept, (x, y, heading, whisker, self.crashed))
        return percept

    def act(self, command: Steer) -> None:
        """Turn, then move one step; a move that would cross a wall is a crash instead."""
        if self.crashed:
            return
        heading = self.heading
        # Wrapping only when out of range gives the same bits as always wrapping.
        if command is _LEFT:
            heading += self._turn
            if heading >= 360.0:
                heading = normalize_heading(heading)
        elif command is _RIGHT:
            heading -= self._turn
            if heading < 0.0:
                heading = normalize_heading(heading)
        v = self._vectors.get(heading) or self._vectors_for(heading)
        x, y = self.x, self.y
        nx = x + v[0]
        ny = y + v[1]
        if self.world.version != self._grid_version:
            self._regrid()
        walls = self._near
        if walls is not None and segment_hits_any(x, y, nx, ny, walls):
            self.crashed = True
            return
        self.x, self.y, self.heading = nx, ny, heading
        self._near = self._grid.near(nx, ny)
