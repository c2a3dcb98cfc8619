"""The world: a plane with wall segments, named locations and a start pose.

It can change while a robot runs: between ticks, walls and locations may be
added, moved and removed, and bodies see the change at the next tick.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final, cast

from mypy_extensions import mypyc_attr

from situated._pickling import rebuilt_by_init
from situated.errors import SituatedError
from situated.geometry import Point, Segment, SegmentGrid, SegmentTable, WallRow, normalize_heading

__all__ = [
    "MAX_COORDINATE",
    "MAX_DISTANCE",
    "MAX_LOCATIONS",
    "MAX_WALLS",
    "Pose",
    "UnknownLocationError",
    "World",
]

#: The largest size of a coordinate (x or y) of a wall, a location or a start pose.
#: Beyond it, floating point loses the precision a body needs (units of 1e-9 at
#: the edge), and the products of the hit tests near overflow long before 1e308.
MAX_COORDINATE: Final = 1e6
#: The longest distance a robot's numbers may name (a move, a whisker, arriving).
MAX_DISTANCE: Final = 1e6
#: The most walls a world may hold (each obstacle edge is a wall).
MAX_WALLS: Final = 100_000
#: The most named locations a world may hold.
MAX_LOCATIONS: Final = 100_000
# Edits adding more than _REBUILD_FROM walls, and more than this share of the world's, rebuild the
# wall grids when next asked for instead of editing them.
_REBUILD_SHARE: Final = 4
_REBUILD_FROM: Final = 64


@dataclass(frozen=True)
class Pose:
    """A position and a heading in degrees (0 east, counter-clockwise positive, in [0, 360))."""

    x: float
    y: float
    heading: float

    def __post_init__(self) -> None:
        """Reject non-finite numbers and positions out of range; keep the heading in [0, 360)."""
        if not (math.isfinite(self.heading) and _in_range(self.x) and _in_range(self.y)):
            limit = f"{MAX_COORDINATE:,.0f}"
            raise SituatedError(
                f"a pose needs finite numbers and coordinates of at most {limit} in size, got {self}"
            )
        object.__setattr__(self, "heading", normalize_heading(self.heading))

    @property
    def position(self) -> Point:
        """Where the pose is."""
        return Point(self.x, self.y)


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


def _in_range(v: float) -> bool:
    """Whether ``v`` is a coordinate the simulation supports (NaN is not)."""
    return -MAX_COORDINATE <= v <= MAX_COORDINATE


def _point(p: Point | Sequence[float]) -> Point:
    try:
        q = p if isinstance(p, Point) else Point(float(p[0]), float(p[1]))
    except (TypeError, ValueError, IndexError, KeyError):
        raise SituatedError(f"a point is two numbers [x, y], got {p!r}") from None
    if not (_in_range(q.x) and _in_range(q.y)):
        raise SituatedError(
            f"coordinates must be finite numbers of at most {MAX_COORDINATE:,.0f} in size, got ({q.x}, {q.y})"
        )
    return q


def _row(seg: Segment) -> Any:
    """The wall's row for hit tests, boxed once: the table and every grid cell share this one tuple."""
    ax, ay, bx, by = seg.start.x, seg.start.y, seg.end.x, seg.end.y
    row: WallRow = (ax, ay, bx, by, min(ax, bx), max(ax, bx), min(ay, by), max(ay, by))
    return row


class World:
    """Walls and named locations in the plane, editable between ticks.

    Coordinates must be finite and at most :data:`MAX_COORDINATE` in size; a
    world holds at most :data:`MAX_WALLS` walls and :data:`MAX_LOCATIONS`
    locations. An edit that breaks a limit raises :class:`SituatedError` and
    changes nothing.
    """

    def __init__(
        self,
        walls: Iterable[Segment] = (),
        locations: Mapping[str, Point | Sequence[float]] | None = None,
        start: Pose | None = None,
    ) -> None:
        """Build a world; walls get the ids ``wall-0``, ``wall-1``, ...."""
        self._walls: dict[str, Segment] = {}
        # Each wall's row for hit tests (see _row), in the order of _walls.
        self._rows: dict[str, Any] = {}
        self._locations: dict[str, Point] = {}
        self._next_wall = 0
        self._next_obstacle = 0
        self.start = start if start is not None else Pose(0.0, 0.0, 90.0)
        #: Incremented by every edit, so viewers can tell the world changed.
        self.version = 0
        # The walls prepared for hit tests, built when first asked for after a wall edit.
        self._table: SegmentTable | None = SegmentTable(())
        # Grids by (reach, cell), edited in place with the walls.
        self._grids: dict[tuple[float, float], SegmentGrid] = {}
        self.add_walls(walls)
        if locations:
            self.set_locations(locations)

    # -- walls ---------------------------------------------------------------

    @property
    def walls(self) -> Mapping[str, Segment]:
        """The walls by id (read-only view)."""
        return MappingProxyType(self._walls)

    @property
    def wall_table(self) -> SegmentTable:
        """The walls prepared for hit tests; the same object until the walls change."""
        table = self._table
        if table is None:
            rows: tuple[Any, ...] = tuple(self._rows.values())
            table = self._table = SegmentTable(cast("tuple[WallRow, ...]", rows))
        return table

    def add_wall(
        self,
        start: Point | Sequence[float],
        end: Point | Sequence[float],
        wall_id: str | None = None,
    ) -> str:
        """Add a wall segment and return its id."""
        seg = Segment(_point(start), _point(end))
        if wall_id is None:
            wall_id = self._free_wall_id()
        elif wall_id in self._walls:
            raise SituatedError(f"there is already a wall {wall_id!r}")
        self._insert([(wall_id, seg)])
        return wall_id

    def add_walls(self, segments: Iterable[Segment]) -> list[str]:
        """Add many wall segments at once (one edit, prepared for hit tests once); return their ids."""
        segs: list[Segment] = []
        for seg in segments:
            if len(self._walls) + len(segs) >= MAX_WALLS:
                raise self._too_many(len(self._walls) + len(segs) + 1)
            segs.append(Segment(_point(seg.start), _point(seg.end)))
        # The counter only grows, so the ids are distinct though none is stored yet.
        new = [(self._free_wall_id(), seg) for seg in segs]
        if new:
            self._insert(new)
        return [wall_id for wall_id, _ in new]

    def add_obstacle(self, corners: Sequence[Point | Sequence[float]], name: str | None = None) -> list[str]:
        """Add a polygon obstacle as its edges (one edit); return the edges' ids, ``NAME.0``, ...."""
        if len(corners) > MAX_WALLS:
            raise self._too_many(len(self._walls) + len(corners))
        pts = [_point(c) for c in corners]
        if len(pts) < 2:
            raise SituatedError("an obstacle needs at least two corners")
        if name is None:
            name = f"obstacle-{self._next_obstacle}"
            self._next_obstacle += 1
            while f"{name}.0" in self._walls:
                name = f"obstacle-{self._next_obstacle}"
                self._next_obstacle += 1
        edges = list(zip(pts, pts[1:] + pts[:1], strict=True)) if len(pts) > 2 else [(pts[0], pts[1])]
        new = [(f"{name}.{i}", Segment(a, b)) for i, (a, b) in enumerate(edges)]
        for wall_id, _ in new:
            if wall_id in self._walls:
                if wall_id == f"{name}.0":
                    raise SituatedError(f"there is already an obstacle named {name!r}")
                raise SituatedError(f"there is already a wall {wall_id!r}")
        self._insert(new)
        return [wall_id for wall_id, _ in new]

    def move_wall(self, wall_id: str, start: Point | Sequence[float], end: Point | Sequence[float]) -> None:
        """Move an existing wall to new endpoints."""
        self._wall(wall_id)
        seg = Segment(_point(start), _point(end))
        old = self._rows[wall_id]
        row = _row(seg)
        self._walls[wall_id] = seg
        self._rows[wall_id] = row
        for grid in self._grids.values():
            grid.remove(old)
            grid.add([row])
        self._changed_walls()

    def remove_wall(self, wall_id: str) -> None:
        """Remove a wall."""
        self._wall(wall_id)
        del self._walls[wall_id]
        old = self._rows.pop(wall_id)
        for grid in self._grids.values():
            grid.remove(old)
        self._changed_walls()

    def _wall(self, wall_id: str) -> Segment:
        try:
            return self._walls[wall_id]
        except KeyError:
            raise SituatedError(f"unknown wall {wall_id!r}") from None

    def free_wall_id(self) -> str:
        """The id :meth:`add_wall` would give a new wall now (the counter is not moved on)."""
        n = self._next_wall
        while f"wall-{n}" in self._walls:
            n += 1
        return f"wall-{n}"

    def _free_wall_id(self) -> str:
        """The next ``wall-N`` not in use (a caller may have named a wall so)."""
        wall_id = f"wall-{self._next_wall}"
        self._next_wall += 1
        while wall_id in self._walls:
            wall_id = f"wall-{self._next_wall}"
            self._next_wall += 1
        return wall_id

    def _too_many(self, count: int) -> SituatedError:
        return SituatedError(f"a world may hold at most {MAX_WALLS:,} walls; this edit would make {count:,}")

    def _insert(self, new: list[tuple[str, Segment]]) -> None:
        """Store validated walls under unused ids, as one edit."""
        count = len(self._walls) + len(new)
        if count > MAX_WALLS:
            raise self._too_many(count)
        rows: list[Any] = []
        for wall_id, seg in new:
            row = _row(seg)
            self._walls[wall_id] = seg
            self._rows[wall_id] = row
            rows.append(row)
        if len(rows) > _REBUILD_FROM and len(rows) * _REBUILD_SHARE > count:
            self._grids.clear()  # building afresh costs no more than adding this many
        for grid in self._grids.values():
            grid.add(rows)
        self._changed_walls()

    def _changed_walls(self) -> None:
        self._table = None
        self.version += 1

    def wall_grid(self, reach: float, cell: float) -> SegmentGrid:
        """The walls indexed for hit tests within ``reach``; built once, then kept up to date by edits."""
        key = (reach, cell)
        grid = self._grids.get(key)
        if grid is None:
            grid = self._grids[key] = SegmentGrid(cell, reach)
            grid.add(tuple(self._rows.values()))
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
        self.set_locations({name: position})

    def set_locations(self, positions: Mapping[str, Point | Sequence[float]]) -> None:
        """Create or move several locations, as one edit."""
        new = {name: _point(p) for name, p in positions.items()}
        count = len(self._locations) + sum(1 for name in new if name not in self._locations)
        if count > MAX_LOCATIONS:
            raise SituatedError(
                f"a world may hold at most {MAX_LOCATIONS:,} locations; this edit would make {count:,}"
            )
        self._locations.update(new)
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


# Compiled, these values can be pickled and copied only through __init__ (situated._pickling).
rebuilt_by_init(Pose)
