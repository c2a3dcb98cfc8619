"""The world: a plane with wall segments, named locations and a start pose.

It can change while a robot runs: between ticks, walls and locations may be
added, moved and removed, and bodies see the change at the next tick.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from mypy_extensions import mypyc_attr

from situated.errors import SituatedError
from situated.geometry import Point, Segment, SegmentGrid, SegmentTable, normalize_heading

__all__ = ["Pose", "UnknownLocationError", "World"]


@dataclass(frozen=True)
class Pose:
    """A position and a heading in degrees (0 east, counter-clockwise positive, in [0, 360))."""

    x: float
    y: float
    heading: float

    def __post_init__(self) -> None:
        """Reject non-finite numbers and keep the heading in [0, 360)."""
        if not all(math.isfinite(v) for v in (self.x, self.y, self.heading)):
            raise SituatedError(f"a pose needs finite numbers, got {self}")
        object.__setattr__(self, "heading", normalize_heading(self.heading))

    @property
    def position(self) -> Point:
        """Where the pose is."""
        return Point(self.x, self.y)

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (Pose, (self.x, self.y, self.heading))


@mypyc_attr(native_class=False)  # it derives from two exception classes
class UnknownLocationError(SituatedError, KeyError):
    """A named location is not in the world."""

    def __init__(self, name: str, known: Iterable[str]) -> None:
        """Say which names exist."""
        names = ", ".join(sorted(known)) or "none"
        super().__init__(f"unknown location {name!r} (the world has: {names})")

    def __str__(self) -> str:
        """One line, not KeyError's quoted repr."""
        return str(self.args[0])


def _point(p: Point | Sequence[float]) -> Point:
    q = p if isinstance(p, Point) else Point(float(p[0]), float(p[1]))
    if not (math.isfinite(q.x) and math.isfinite(q.y)):
        raise SituatedError(f"coordinates must be finite numbers, got ({q.x}, {q.y})")
    return q


class World:
    """Walls and named locations in the plane, editable between ticks."""

    def __init__(
        self,
        walls: Iterable[Segment] = (),
        locations: Mapping[str, Point | Sequence[float]] | None = None,
        start: Pose | None = None,
    ) -> None:
        """Build a world; walls get the ids ``wall-0``, ``wall-1``, ...."""
        self._walls: dict[str, Segment] = {}
        self._locations: dict[str, Point] = {}
        self._next_wall = 0
        self._next_obstacle = 0
        self.start = start if start is not None else Pose(0.0, 0.0, 90.0)
        #: Incremented by every edit, so viewers can tell the world changed.
        self.version = 0
        #: The walls prepared for hit tests; rebuilt on every wall edit, read every tick.
        self.wall_table = SegmentTable(())
        self._grids: dict[tuple[float, float], SegmentGrid] = {}
        self.add_walls(walls)
        for name, p in (locations or {}).items():
            self.set_location(name, p)

    # -- walls ---------------------------------------------------------------

    @property
    def walls(self) -> Mapping[str, Segment]:
        """The walls by id (read-only view)."""
        return MappingProxyType(self._walls)

    def add_wall(
        self,
        start: Point | Sequence[float],
        end: Point | Sequence[float],
        wall_id: str | None = None,
    ) -> str:
        """Add a wall segment and return its id."""
        if wall_id is None:
            wall_id = f"wall-{self._next_wall}"
            self._next_wall += 1
        elif wall_id in self._walls:
            raise SituatedError(f"there is already a wall {wall_id!r}")
        self._walls[wall_id] = Segment(_point(start), _point(end))
        self._changed_walls()
        return wall_id

    def add_walls(self, segments: Iterable[Segment]) -> list[str]:
        """Add many wall segments at once (prepared for hit tests once); return their ids."""
        ids = []
        for seg in segments:
            wall_id = f"wall-{self._next_wall}"
            self._next_wall += 1
            self._walls[wall_id] = Segment(_point(seg.start), _point(seg.end))
            ids.append(wall_id)
        if ids:
            self._changed_walls()
        return ids

    def add_obstacle(self, corners: Sequence[Point | Sequence[float]], name: str | None = None) -> list[str]:
        """Add a polygon obstacle as its edges; return the ids of the edge walls."""
        pts = [_point(c) for c in corners]
        if len(pts) < 2:
            raise SituatedError("an obstacle needs at least two corners")
        if name is None:
            name = f"obstacle-{self._next_obstacle}"
            self._next_obstacle += 1
        base = name
        edges = list(zip(pts, pts[1:] + pts[:1], strict=True)) if len(pts) > 2 else [(pts[0], pts[1])]
        return [self.add_wall(a, b, f"{base}.{i}") for i, (a, b) in enumerate(edges)]

    def move_wall(self, wall_id: str, start: Point | Sequence[float], end: Point | Sequence[float]) -> None:
        """Move an existing wall to new endpoints."""
        self._wall(wall_id)
        self._walls[wall_id] = Segment(_point(start), _point(end))
        self._changed_walls()

    def remove_wall(self, wall_id: str) -> None:
        """Remove a wall."""
        self._wall(wall_id)
        del self._walls[wall_id]
        self._changed_walls()

    def _wall(self, wall_id: str) -> Segment:
        try:
            return self._walls[wall_id]
        except KeyError:
            raise SituatedError(f"unknown wall {wall_id!r}") from None

    def _changed_walls(self) -> None:
        self.wall_table = SegmentTable.of(tuple(self._walls.values()))
        self._grids.clear()
        self.version += 1

    def wall_grid(self, reach: float, cell: float) -> SegmentGrid:
        """The walls indexed for hit tests within ``reach``; built once per wall edit and shared."""
        key = (reach, cell)
        grid = self._grids.get(key)
        if grid is None:
            grid = self._grids[key] = SegmentGrid.of(self.wall_table, reach, cell)
        return grid

    # -- locations -----------------------------------------------------------

    @property
    def locations(self) -> Mapping[str, Point]:
        """The named locations (read-only view, always current)."""
        return MappingProxyType(self._locations)

    def location(self, name: str) -> Point:
        """Where the location called ``name`` is now."""
        try:
            return self._locations[name]
        except KeyError:
            raise UnknownLocationError(name, self._locations) from None

    def set_location(self, name: str, position: Point | Sequence[float]) -> None:
        """Create the location ``name``, or move it if it exists."""
        self._locations[name] = _point(position)
        self.version += 1

    def remove_location(self, name: str) -> None:
        """Remove a named location."""
        self.location(name)
        del self._locations[name]
        self.version += 1

    def check_plan(self, plan: Iterable[str]) -> tuple[str, ...]:
        """Return ``plan`` as a tuple, or raise if it names a location the world lacks."""
        names = tuple(plan)
        for name in names:
            self.location(name)
        return names

    def __repr__(self) -> str:
        """Summarise the contents."""
        return f"World({len(self._walls)} walls, locations={sorted(self._locations)}, start={self.start})"
