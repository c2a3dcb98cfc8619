"""Plane geometry: points, segments, headings in degrees.

Headings follow the book's convention: degrees, 0 is east, counter-clockwise is
positive, and a heading is always kept in ``[0, 360)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final, TypeAlias

from situated._pickling import rebuilt_by_init

_floor: Final = math.floor

__all__ = [
    "LONG_WALL_CELLS",
    "Point",
    "Segment",
    "SegmentGrid",
    "SegmentTable",
    "bearing",
    "normalize_heading",
    "segment_hits_any",
    "segments_intersect",
]


@dataclass(frozen=True)
class Point:
    """A position in the plane."""

    x: float
    y: float

    def distance_to(self, other: Point) -> float:
        """Euclidean distance to ``other``."""
        return math.hypot(other.x - self.x, other.y - self.y)


@dataclass(frozen=True)
class Segment:
    """A straight wall segment between two points."""

    start: Point
    end: Point

    def intersects(self, other: Segment) -> bool:
        """Whether the two closed segments share at least one point."""
        return segments_intersect(
            self.start.x,
            self.start.y,
            self.end.x,
            self.end.y,
            other.start.x,
            other.start.y,
            other.end.x,
            other.end.y,
        )


def normalize_heading(degrees: float) -> float:
    """Return ``degrees`` wrapped into ``[0, 360)``."""
    h = degrees % 360.0
    # A tiny negative angle wraps to 360.0 exactly after rounding; fold it to 0.
    return 0.0 if h >= 360.0 else h


def bearing(fx: float, fy: float, tx: float, ty: float) -> float:
    """Heading in degrees (not normalised, in ``(-180, 180]``) from (fx, fy) to (tx, ty)."""
    return math.degrees(math.atan2(ty - fy, tx - fx))


def _orientation(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def segments_intersect(
    ax: float,
    ay: float,
    bx: float,
    by: float,
    cx: float,
    cy: float,
    dx: float,
    dy: float,
) -> bool:
    """Whether closed segments AB and CD share a point (touching and collinear overlap count)."""
    d1 = _orientation(cx, cy, dx, dy, ax, ay)
    d2 = _orientation(cx, cy, dx, dy, bx, by)
    d3 = _orientation(ax, ay, bx, by, cx, cy)
    d4 = _orientation(ax, ay, bx, by, dx, dy)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    # The remaining cases have an endpoint on the other segment's line.
    return (
        (d1 == 0 and _within(cx, cy, dx, dy, ax, ay))
        or (d2 == 0 and _within(cx, cy, dx, dy, bx, by))
        or (d3 == 0 and _within(ax, ay, bx, by, cx, cy))
        or (d4 == 0 and _within(ax, ay, bx, by, dx, dy))
    )


def _within(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> bool:
    """Whether P, known to be collinear with AB, lies within AB's bounding box."""
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


# One wall prepared for the hot path: endpoints and bounding box as plain floats.
WallRow: TypeAlias = tuple[float, float, float, float, float, float, float, float]


@dataclass(frozen=True)
class SegmentTable:
    """Segments prepared once for repeated hit tests (bounding boxes precomputed)."""

    rows: tuple[WallRow, ...]

    @classmethod
    def of(cls, segments: tuple[Segment, ...]) -> SegmentTable:
        """Prepare ``segments`` for :func:`segment_hits_any`."""
        rows = []
        for s in segments:
            ax, ay, bx, by = s.start.x, s.start.y, s.end.x, s.end.y
            rows.append((ax, ay, bx, by, min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)))
        return cls(tuple(rows))


def segment_hits_any(ax: float, ay: float, bx: float, by: float, table: SegmentTable) -> bool:
    """Whether segment AB touches any segment of ``table``."""
    lox, hix = (ax, bx) if ax <= bx else (bx, ax)
    loy, hiy = (ay, by) if ay <= by else (by, ay)
    for cx, cy, dx, dy, minx, maxx, miny, maxy in table.rows:
        if maxx < lox or minx > hix or maxy < loy or miny > hiy:
            continue
        # The orientations of segments_intersect, inlined: this runs every tick.
        d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
        d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
        if (d1 > 0 and d2 > 0) or (d1 < 0 and d2 < 0):
            continue  # A and B strictly on one side of CD
        d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
        if (d3 > 0 and d4 > 0) or (d3 < 0 and d4 < 0):
            continue
        if (d1 and d2 and d3 and d4) or segments_intersect(ax, ay, bx, by, cx, cy, dx, dy):
            return True
    return False


def _distance_to_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    vx, vy = bx - ax, by - ay
    length2 = vx * vx + vy * vy
    u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * vx + (py - ay) * vy) / length2))
    return math.hypot(px - (ax + u * vx), py - (ay + u * vy))


def _y_span(ax: float, ay: float, bx: float, by: float, xlo: float, xhi: float) -> tuple[float, float]:
    """The lowest and highest y of segment AB's points with x in [xlo, xhi] (all of AB's if none)."""
    if ax > bx:
        ax, ay, bx, by = bx, by, ax, ay
    lo = max(xlo, ax)
    hi = min(xhi, bx)
    if bx == ax or lo > hi:
        return min(ay, by), max(ay, by)
    ya = ay + (by - ay) * ((lo - ax) / (bx - ax))
    yb = ay + (by - ay) * ((hi - ax) / (bx - ax))
    return min(ya, yb), max(ya, yb)


#: A segment is listed cell by cell only if that means examining at most this
#: many cells (for the book's robot, a wall up to about 1,400 units long). A
#: longer one is tested against a cell when a body first looks that cell up,
#: so that adding any wall, however long or far away, costs a bounded amount.
LONG_WALL_CELLS: Final = 4096
# Cells with long walls kept once looked up; beyond this many the cache starts again.
_LAZY_CELLS: Final = 4096


class SegmentGrid:  # noqa: PLW1641 - edited in place, so equal but never hashable
    """Which segments could be within ``reach`` of a point, looked up by grid cell.

    A body whose sensors and moves stay within ``reach`` of its position only
    needs to test the segments listed for its cell; far from every wall the
    list is empty and no intersection is computed at all.

    A cell lists every segment that comes within ``reach`` of one of its
    points; indexing a segment examines only the cells along it, so its cost
    grows with its length, never with the area it spans. Segments longer than
    :data:`LONG_WALL_CELLS` cells are kept in :attr:`long` and sorted into a
    cell only when that cell is looked up. The grid is edited in place as the
    world's walls change (:meth:`add`, :meth:`remove`).
    """

    def __init__(
        self,
        cell: float,
        reach: float = 0.0,
        cells: dict[tuple[int, int], SegmentTable] | None = None,
        long: list[Any] | None = None,
    ) -> None:
        """An index with cells of side ``cell``; use :meth:`of` to fill one."""
        self.cell = cell
        self.reach = reach
        # A point of a cell is within reach of a segment only if the cell's centre
        # is within reach plus half the cell's diagonal (and a margin for rounding).
        self.slack = reach + cell * 0.7072 + 1e-6
        #: The segments near each cell, for segments listed cell by cell.
        self.cells: dict[tuple[int, int], SegmentTable] = cells if cells is not None else {}
        #: The rows of the long segments, tested cell by cell on lookup.
        self.long: list[Any] = long if long is not None else []
        #: Cells examined so far to list segments: the work the index has done.
        self.examined = 0
        self._lazy: dict[tuple[int, int], SegmentTable | None] = {}

    @classmethod
    def of(cls, table: SegmentTable, reach: float, cell: float | None = None) -> SegmentGrid:
        """Index ``table`` for points whose tests stay within ``reach`` of them."""
        grid = cls(cell if cell is not None else max(4.0, 2.0 * reach), reach)
        # The rows themselves, not copies: compiled code would box a new tuple for every cell.
        rows: tuple[Any, ...] = table.rows
        grid.add(rows)
        return grid

    def _is_long(self, minx: float, maxx: float, miny: float, maxy: float) -> bool:
        """Whether listing the segment with this bounding box would examine too many cells."""
        size = self.cell
        span = 2.0 * self.reach
        cols = (maxx - minx + span) / size + 2.0
        rows = (maxy - miny + span) / size + 2.0
        # At most this many cells of each column, and of each row, are examined (see _cells_near).
        width = 2.0 * self.slack / size + 3.0
        cells = (cols + rows) * width
        return not cells <= LONG_WALL_CELLS  # a NaN or infinite count is long too

    def _cells_near(self, row: WallRow) -> list[tuple[int, int]]:
        """The cells with a point within reach of the segment ``row``."""
        ax, ay, bx, by, minx, maxx, miny, maxy = row
        size = self.cell
        reach = self.reach
        slack = self.slack
        j0 = _floor((miny - reach) / size)
        j1 = _floor((maxy + reach) / size)
        # Where a column of the bounding box is taller than the segment's neighbourhood
        # in it can be, only the cells within slack of the segment's part in the
        # column's strip are examined (with a cell of margin for rounding).
        narrow = j1 - j0 > 2.0 * slack / size + 4.0
        keys: list[tuple[int, int]] = []
        examined = 0
        for i in range(_floor((minx - reach) / size), _floor((maxx + reach) / size) + 1):
            cx = (i + 0.5) * size
            ja, jb = j0, j1
            if narrow:
                lo, hi = _y_span(ax, ay, bx, by, cx - slack, cx + slack)
                ja = max(j0, _floor((lo - slack) / size) - 1)
                jb = min(j1, _floor((hi + slack) / size) + 1)
            for j in range(ja, jb + 1):
                examined += 1
                if _distance_to_segment(cx, (j + 0.5) * size, ax, ay, bx, by) <= slack:
                    keys.append((i, j))
        self.examined += examined
        return keys

    def _covers(self, row: WallRow, i: int, j: int) -> bool:
        """Whether cell (i, j) lists the segment ``row``: the test :meth:`_cells_near` makes, for one cell."""
        ax, ay, bx, by, minx, maxx, miny, maxy = row
        size = self.cell
        reach = self.reach
        # floor(q) <= i is q < i + 1, and i <= floor(q) is i <= q: no huge integers for far walls.
        if not ((minx - reach) / size < i + 1 and i <= (maxx + reach) / size):
            return False
        if not ((miny - reach) / size < j + 1 and j <= (maxy + reach) / size):
            return False
        return _distance_to_segment((i + 0.5) * size, (j + 0.5) * size, ax, ay, bx, by) <= self.slack

    def add(self, rows: Sequence[Any]) -> None:
        """List the segments ``rows`` (rows of a :class:`SegmentTable`) after those already listed."""
        buckets: dict[tuple[int, int], list[Any]] = {}
        for boxed in rows:
            row: WallRow = boxed
            if self._is_long(row[4], row[5], row[6], row[7]):
                self.long.append(boxed)
                continue
            for key in self._cells_near(row):
                bucket = buckets.get(key)
                if bucket is None:
                    buckets[key] = [boxed]
                else:
                    bucket.append(boxed)
        cells = self.cells
        for key, new in buckets.items():
            old = cells.get(key)
            cells[key] = SegmentTable(tuple(new) if old is None else old.rows + tuple(new))
        self._lazy.clear()

    def remove(self, row: WallRow) -> None:
        """Forget one segment equal to ``row``, which must have been added."""
        self._lazy.clear()
        if self._is_long(row[4], row[5], row[6], row[7]):
            self.long.remove(row)
            return
        cells = self.cells
        for key in self._cells_near(row):
            rows = list(cells[key].rows)
            rows.remove(row)
            if rows:
                cells[key] = SegmentTable(tuple(rows))
            else:
                del cells[key]

    def near_cell(self, i: int, j: int) -> SegmentTable | None:
        """The segments that may be within reach of a point of cell (i, j), or ``None`` if there are none."""
        if not self.long:
            return self.cells.get((i, j))
        key = (i, j)
        if key in self._lazy:
            return self._lazy[key]
        listed = self.cells.get(key)
        rows: list[Any] = list(listed.rows) if listed is not None else []
        rows.extend(boxed for boxed in self.long if self._covers(boxed, i, j))
        table = SegmentTable(tuple(rows)) if rows else None
        if len(self._lazy) >= _LAZY_CELLS:
            self._lazy.clear()
        self._lazy[key] = table
        return table

    def near(self, x: float, y: float) -> SegmentTable | None:
        """The segments that may be within reach of (x, y), or ``None`` if there are none."""
        size = self.cell
        return self.near_cell(_floor(x / size), _floor(y / size))

    def __eq__(self, other: object) -> bool:
        """The same cells and the same segments listed in each."""
        if not isinstance(other, SegmentGrid):
            return NotImplemented
        mine = (self.cell, self.reach, self.cells, self.long)
        return mine == (other.cell, other.reach, other.cells, other.long)


# Compiled, these values can be pickled and copied only through __init__ (situated._pickling).
rebuilt_by_init(Point)
rebuilt_by_init(Segment)
rebuilt_by_init(SegmentTable)
rebuilt_by_init(SegmentGrid, "cell", "reach", "cells", "long")
