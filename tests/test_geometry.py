"""Segment intersection, the wall grid, and heading arithmetic."""

from __future__ import annotations

import math
from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from situated.delivery.steering import _DEGREES
from situated.geometry import (
    LONG_WALL_CELLS,
    Point,
    Segment,
    SegmentGrid,
    SegmentTable,
    bearing,
    normalize_heading,
    segment_hits_any,
)
from strategies import coord, headings, index_walls, points, segments

REACH = 6.0 * 1.01 + 1e-6  # the book's robot: a whisker of 6 and a move of 1


def exact_intersect(s: Segment, t: Segment) -> bool:
    """An exact rational reference: solve for the intersection parameters."""
    p = (Fraction(s.start.x), Fraction(s.start.y))
    r = (Fraction(s.end.x) - p[0], Fraction(s.end.y) - p[1])
    q = (Fraction(t.start.x), Fraction(t.start.y))
    u = (Fraction(t.end.x) - q[0], Fraction(t.end.y) - q[1])
    qp = (q[0] - p[0], q[1] - p[1])
    denom = r[0] * u[1] - r[1] * u[0]
    if denom != 0:
        a = (qp[0] * u[1] - qp[1] * u[0]) / denom
        b = (qp[0] * r[1] - qp[1] * r[0]) / denom
        return 0 <= a <= 1 and 0 <= b <= 1
    if qp[0] * r[1] - qp[1] * r[0] != 0:
        return False  # parallel, on different lines

    # Collinear (or degenerate): compare the projections on the longer direction.
    def span(seg: Segment) -> list[tuple[Fraction, Fraction]]:
        return sorted(
            [(Fraction(seg.start.x), Fraction(seg.start.y)), (Fraction(seg.end.x), Fraction(seg.end.y))]
        )

    if r == (0, 0) and u == (0, 0):
        return p == q
    if r == (0, 0):
        s, t = t, s
    a0, a1 = span(s)
    b0, b1 = span(t)
    if a0 == a1:
        return False
    return not (a1 < b0 or b1 < a0)


@given(segments, segments)
def test_intersection_matches_exact_reference(s, t):
    """The float test agrees with exact rational arithmetic on every pair of segments."""
    if s.start == s.end and t.start == t.end:
        assert s.intersects(t) == (s.start == t.start)
        return
    if s.start == s.end or t.start == t.end:
        # a point against a segment: on it or not
        pt, seg = (s.start, t) if s.start == s.end else (t.start, s)
        cross = (seg.end.x - seg.start.x) * (pt.y - seg.start.y) - (seg.end.y - seg.start.y) * (
            pt.x - seg.start.x
        )
        inside = min(seg.start.x, seg.end.x) <= pt.x <= max(seg.start.x, seg.end.x) and min(
            seg.start.y, seg.end.y
        ) <= pt.y <= max(seg.start.y, seg.end.y)
        assert s.intersects(t) == (cross == 0 and inside)
        return
    assert s.intersects(t) == exact_intersect(s, t)


@given(segments, segments)
def test_intersection_is_symmetric_and_ignores_direction(s, t):
    """Swapping the segments or reversing either does not change the answer."""
    rev = Segment(s.end, s.start)
    assert s.intersects(t) == t.intersects(s) == rev.intersects(t)


def test_touching_parallel_and_collinear_cases():
    """Endpoint touching and collinear overlap count; parallel and collinear-disjoint do not."""
    a = Segment(Point(0, 0), Point(2, 0))
    assert a.intersects(Segment(Point(2, 0), Point(3, 5)))  # touching at an endpoint
    assert a.intersects(Segment(Point(1, 0), Point(1, 4)))  # T-junction
    assert not a.intersects(Segment(Point(0, 1), Point(2, 1)))  # parallel
    assert a.intersects(Segment(Point(1, 0), Point(5, 0)))  # collinear overlap
    assert a.intersects(Segment(Point(2, 0), Point(5, 0)))  # collinear, sharing an endpoint
    assert not a.intersects(Segment(Point(3, 0), Point(5, 0)))  # collinear, disjoint
    assert a.intersects(Segment(Point(0, -1), Point(2, 1)))  # proper crossing


@given(segments, segments)
def test_hit_test_agrees_with_segments_intersect(s, t):
    """The inlined hit test over a table gives the same answer as the plain intersection test."""
    table = SegmentTable.of((t,))
    assert segment_hits_any(s.start.x, s.start.y, s.end.x, s.end.y, table) == s.intersects(t)


@given(
    st.lists(segments, max_size=6),
    points,
    st.floats(0, 6),
    st.floats(0, 360),
    st.sampled_from([1.0, 3.0, 12.0]),
)
def test_grid_never_misses_a_wall_within_reach(walls, p, length, angle, cell):
    """Looking walls up by grid cell finds every hit that testing all walls finds."""
    table = SegmentTable.of(tuple(walls))
    grid = SegmentGrid.of(table, reach=6.0 * 1.01 + 1e-6, cell=cell)
    ex = p.x + length * math.cos(math.radians(angle))
    ey = p.y + length * math.sin(math.radians(angle))
    near = grid.near(p.x, p.y)
    via_grid = near is not None and segment_hits_any(p.x, p.y, ex, ey, near)
    assert via_grid == segment_hits_any(p.x, p.y, ex, ey, table)


def bounding_box_grid(
    table: SegmentTable, reach: float, size: float
) -> dict[tuple[int, int], tuple[object, ...]]:
    """The grid as first written: every cell of each wall's bounding box (plus reach) examined."""
    slack = reach + size * 0.7072 + 1e-6
    cells: dict[tuple[int, int], list[object]] = {}
    for row in table.rows:
        ax, ay, bx, by, minx, maxx, miny, maxy = row
        for i in range(math.floor((minx - reach) / size), math.floor((maxx + reach) / size) + 1):
            for j in range(math.floor((miny - reach) / size), math.floor((maxy + reach) / size) + 1):
                cx, cy = (i + 0.5) * size, (j + 0.5) * size
                vx, vy = bx - ax, by - ay
                length2 = vx * vx + vy * vy
                u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((cx - ax) * vx + (cy - ay) * vy) / length2))
                if math.hypot(cx - (ax + u * vx), cy - (ay + u * vy)) <= slack:
                    cells.setdefault((i, j), []).append(row)
    return {key: tuple(rows) for key, rows in cells.items()}


short = st.floats(-80, 80, allow_nan=False)


@settings(deadline=None, max_examples=60)
@given(
    st.lists(st.builds(Segment, st.builds(Point, short, short), st.builds(Point, short, short)), max_size=6),
    st.sampled_from([(1.01 + 1e-6, 1.0), (REACH, 3.03), (20.0, 10.0), (40.0, 3.0)]),
)
def test_grid_lists_exactly_what_the_bounding_box_scan_listed(walls, reach_and_cell):
    """Examining only the cells along a wall lists each cell's walls as scanning its bounding box did.

    Walls too long to list cell by cell are sorted in when a cell is looked
    up, after the others: the same walls, in another order.
    """
    reach, cell = reach_and_cell
    table = SegmentTable.of(tuple(walls))
    grid = SegmentGrid.of(table, reach=reach, cell=cell)
    expected = bounding_box_grid(table, reach, cell)
    if not grid.long:
        assert {key: t.rows for key, t in grid.cells.items()} == expected
    ring = {(i + di, j + dj) for i, j in expected for di in (-1, 0, 1) for dj in (-1, 0, 1)}
    for i, j in ring:
        listed = grid.near_cell(i, j)
        assert sorted(listed.rows if listed is not None else ()) == sorted(expected.get((i, j), ()))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(index_walls, max_size=6),
    st.lists(
        st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(0, 6), st.floats(0, 360)), max_size=8
    ),
    st.sampled_from([1.0, 3.03, 12.0]),
)
def test_grid_finds_what_testing_every_wall_finds_whatever_the_walls_size(walls, tests, cell):
    """Whatever the walls' length or distance (long ones sorted in on lookup), the grid answers as all do."""
    table = SegmentTable.of(tuple(walls))
    grid = SegmentGrid.of(table, reach=REACH, cell=cell)
    for px, py, length, angle in tests:
        ex = px + length * math.cos(math.radians(angle))
        ey = py + length * math.sin(math.radians(angle))
        near = grid.near(px, py)
        via_grid = near is not None and segment_hits_any(px, py, ex, ey, near)
        assert via_grid == segment_hits_any(px, py, ex, ey, table)


@settings(deadline=None)
@given(index_walls, st.sampled_from([1.0, 3.03, 12.0]))
def test_adding_any_wall_examines_a_bounded_number_of_cells(wall, cell):
    """However long or far a wall is, indexing it examines at most LONG_WALL_CELLS cells."""
    grid = SegmentGrid.of(SegmentTable.of((wall,)), reach=REACH, cell=cell)
    assert grid.examined <= LONG_WALL_CELLS
    assert len(grid.cells) <= LONG_WALL_CELLS


def test_a_long_wall_is_listed_where_it_passes():
    """A diagonal wall two million units long is in the cells it crosses, and in no cell far from it."""
    wall = Segment(Point(-1e6, -1e6), Point(1e6, 1e6))
    grid = SegmentGrid.of(SegmentTable.of((wall,)), reach=REACH, cell=3.03)
    assert grid.examined == 0 and grid.long
    on = grid.near(500.0, 500.0)
    assert on is not None and on.rows == SegmentTable.of((wall,)).rows
    assert grid.near(500.0, 600.0) is None


@given(headings)
def test_normalized_heading_is_in_range_and_equivalent(h):
    """A normalised heading lies in [0, 360) and differs from the input by whole turns."""
    n = normalize_heading(h)
    assert 0.0 <= n < 360.0
    turns = (h - n) / 360.0
    assert abs(turns - round(turns)) < 1e-9


def test_tiny_negative_heading_wraps_to_zero():
    """-1e-20 degrees is 0, not 360 (plain float modulo would give 360.0)."""
    assert normalize_heading(-1e-20) == 0.0


@given(coord, coord, coord, coord)
def test_bearing_points_at_the_target(fx, fy, dx, dy):
    """Moving from the origin along the bearing reaches the target's direction."""
    if dx == 0 and dy == 0:
        return
    b = math.radians(bearing(fx, fy, fx + dx, fy + dy))
    norm = math.hypot(dx, dy)
    assert math.isclose(math.cos(b), dx / norm, abs_tol=1e-9)
    assert math.isclose(math.sin(b), dy / norm, abs_tol=1e-9)


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300))
def test_the_middle_layers_degree_factor_is_math_degrees(x):
    """The middle layer's hot path multiplies by a constant instead of calling math.degrees: same bits."""
    assert x * _DEGREES == math.degrees(x)
