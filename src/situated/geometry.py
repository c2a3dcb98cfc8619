"""Plane geometry: points, segments, headings in degrees.

Headings follow the book's convention: degrees, 0 is east, counter-clockwise is
positive, and a heading is always kept in ``[0, 360)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final, TypeAlias

_floor: Final = math.floor

__all__ = [
    "Point",
    "Segment",
    "SegmentGrid",
    "SegmentTable",
    "bearing",
    "heading_difference",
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

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (Point, (self.x, self.y))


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

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (Segment, (self.start, self.end))


def normalize_heading(degrees: float) -> float:
    """Return ``degrees`` wrapped into ``[0, 360)``."""
    h = degrees % 360.0
    # A tiny negative angle wraps to 360.0 exactly after rounding; fold it to 0.
    return 0.0 if h >= 360.0 else h


def heading_difference(goal: float, current: float) -> float:
    """Signed turn from ``current`` to ``goal`` in ``[-180, 180)``; positive is left.

    This is the seed's ``(G - C + 540) mod 360 - 180``.
    """
    return (goal - current + 540.0) % 360.0 - 180.0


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

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (SegmentTable, (self.rows,))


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


@dataclass(frozen=True)
class SegmentGrid:
    """Which segments could be within ``reach`` of a point, looked up by grid cell.

    A body whose sensors and moves stay within ``reach`` of its position only
    needs to test the segments listed for its cell; far from every wall the
    list is empty and no intersection is computed at all.
    """

    cell: float
    cells: dict[tuple[int, int], SegmentTable]

    @classmethod
    def of(cls, table: SegmentTable, reach: float, cell: float | None = None) -> SegmentGrid:
        """Index ``table`` for points whose tests stay within ``reach`` of them."""
        size = cell if cell is not None else max(4.0, 2.0 * reach)
        # A point of a cell is within reach of a segment only if the cell's centre
        # is within reach plus half the cell's diagonal (and a margin for rounding).
        slack = reach + size * 0.7072 + 1e-6
        buckets: dict[tuple[int, int], list[WallRow]] = {}
        for row in table.rows:
            ax, ay, bx, by, minx, maxx, miny, maxy = row
            for i in range(math.floor((minx - reach) / size), math.floor((maxx + reach) / size) + 1):
                for j in range(math.floor((miny - reach) / size), math.floor((maxy + reach) / size) + 1):
                    if _distance_to_segment((i + 0.5) * size, (j + 0.5) * size, ax, ay, bx, by) <= slack:
                        buckets.setdefault((i, j), []).append(row)
        return cls(size, {k: SegmentTable(tuple(v)) for k, v in buckets.items()})

    def near(self, x: float, y: float) -> SegmentTable | None:
        """The segments that may be within reach of (x, y), or ``None`` if there are none."""
        size = self.cell
        return self.cells.get((_floor(x / size), _floor(y / size)))

    def __reduce__(self) -> tuple[Any, ...]:
        """Rebuild through ``__init__``: a compiled frozen class cannot be restored field by field."""
        return (SegmentGrid, (self.cell, self.cells))
