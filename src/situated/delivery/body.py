"""The delivery robot's body: constant speed, three steering actions, one whisker, a compass."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Final, NamedTuple

from mypy_extensions import mypyc_attr

from situated._pickling import rebuilt_by_init
from situated.body import Body
from situated.errors import SituatedError
from situated.geometry import SegmentGrid, SegmentTable, normalize_heading, segment_hits_any
from situated.world import MAX_DISTANCE, World

__all__ = ["BodyConfig", "BodyPercept", "DeliveryBody", "Steer", "move_vector", "turn", "turn_and_move"]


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


def _require(name: str, value: float, *, positive: bool = False, most: float = math.inf) -> None:
    if not math.isfinite(value) or value < 0 or (positive and value == 0) or value > most:
        kind = "a positive" if positive else "a non-negative"
        bound = f" of at most {most:,.0f}" if most < math.inf else ""
        raise SituatedError(f"{name}: expected {kind} finite number{bound}, got {value!r}")


@dataclass(frozen=True)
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
        """Reject non-finite and negative numbers, and distances over :data:`situated.world.MAX_DISTANCE`."""
        _require("speed", self.speed, most=MAX_DISTANCE)
        _require("turn", self.turn)
        _require("whisker_angle", self.whisker_angle)
        _require("whisker_length", self.whisker_length, positive=True, most=MAX_DISTANCE)


# Final, so that compiled code holds them in C variables instead of looking them up in the module's dict.
_LEFT: Final = Steer.LEFT
_RIGHT: Final = Steer.RIGHT


# The body's motion, written once: the body acts by these, and the controllers that predict their own
# pose (situated.delivery.agents) integrate by them, so an exact prediction is exact to the bit.


def turn(heading: float, command: Steer, angle: float) -> float:
    """The heading after ``command``: ``angle`` degrees left or right, wrapped into ``[0, 360)``."""
    # Wrapping only when out of range gives the same bits as always wrapping.
    if command is _LEFT:
        heading += angle
        if heading >= 360.0:
            heading = normalize_heading(heading)
    elif command is _RIGHT:
        heading -= angle
        if heading < 0.0:
            heading = normalize_heading(heading)
    return heading


def move_vector(heading: float, speed: float) -> tuple[float, float]:
    """One tick's move at ``heading`` degrees: ``speed`` units along it."""
    move = math.radians(heading)
    return speed * math.cos(move), speed * math.sin(move)


def turn_and_move(
    x: float, y: float, heading: float, command: Steer, config: BodyConfig
) -> tuple[float, float, float]:
    """Where the body ends up after ``command`` from (x, y, heading), if no wall is in the way."""
    heading = turn(heading, command, config.turn)
    mx, my = move_vector(heading, config.speed)
    return x + mx, y + my, heading


_new_percept: Final = tuple.__new__  # skips NamedTuple's Python-level __new__ in the hot path
_BodyPercept: Final = BodyPercept  # read once, not from the module's dict every tick


@mypyc_attr(allow_interpreted_subclasses=True)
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
        # The vectors of the heading they were last looked up for; most ticks keep the heading.
        self._vector_heading = math.nan
        self._mx = self._my = self._wx = self._wy = 0.0
        self._grid = SegmentGrid(1.0)
        self._grid_version = -1
        # The walls near the grid cell (_ci, _cj); the robot stays in one cell for a few ticks.
        self._near: SegmentTable | None = None
        self._ci = self._cj = 0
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
        mx, my = move_vector(heading, cfg.speed)
        wx, wy = move_vector(heading - cfg.whisker_angle, cfg.whisker_length)
        v = (mx, my, wx, wy)
        self._vectors[heading] = v
        return v

    def _use_heading(self, heading: float) -> None:
        """Make ``heading``'s move and whisker vectors the current ones."""
        v = self._vectors.get(heading)
        if v is None:
            v = self._vectors_for(heading)
        self._mx, self._my, self._wx, self._wy = v
        self._vector_heading = heading

    def _regrid(self) -> None:
        """The world's walls changed: fetch its grid and look the walls up again here."""
        cfg = self.config
        # The margin covers rounding at cell edges; missing a wall is never an option.
        reach = max(cfg.speed, cfg.whisker_length) * 1.01 + 1e-6
        self._use_grid(self.world.wall_grid(reach, max(1.0, reach / 2)))

    def _use_grid(self, grid: SegmentGrid) -> None:
        """Look walls up in ``grid`` from now on, starting at the current position."""
        self._grid = grid
        self._grid_version = self.world.version
        self._ci = math.floor(self.x / grid.cell)
        self._cj = math.floor(self.y / grid.cell)
        self._near = grid.near_cell(self._ci, self._cj)

    def _walls_near(self, x: float, y: float) -> SegmentTable | None:
        """The walls that may be within reach of (x, y): :meth:`SegmentGrid.near`, remembering the cell."""
        size = self._grid.cell
        i = math.floor(x / size)
        j = math.floor(y / size)
        if i != self._ci or j != self._cj:
            self._ci = i
            self._cj = j
            self._near = self._grid.near_cell(i, j)
        return self._near

    def sense(self) -> BodyPercept:
        """Position, compass, and whether the whisker touches a wall."""
        if self.world.version != self._grid_version:
            self._regrid()
        x, y, heading = self.x, self.y, self.heading
        walls = self._walls_near(x, y)
        whisker = False
        if walls is not None:
            if heading != self._vector_heading:
                self._use_heading(heading)
            whisker = segment_hits_any(x, y, x + self._wx, y + self._wy, walls)
        percept: BodyPercept = _new_percept(_BodyPercept, (x, y, heading, whisker, self.crashed))
        return percept

    def act(self, command: Steer) -> None:
        """Turn, then move one step; a move that would cross a wall is a crash instead."""
        if self.crashed:
            return
        heading = turn(self.heading, command, self._turn)
        if heading != self._vector_heading:
            self._use_heading(heading)
        x, y = self.x, self.y
        nx = x + self._mx
        ny = y + self._my
        if self.world.version != self._grid_version:
            self._regrid()
        walls = self._walls_near(x, y)
        if walls is not None and segment_hits_any(x, y, nx, ny, walls):
            self.crashed = True
            return
        self.x, self.y, self.heading = nx, ny, heading
        self._walls_near(nx, ny)


# Compiled, these values can be pickled and copied only through __init__ (situated._pickling).
rebuilt_by_init(BodyConfig)
