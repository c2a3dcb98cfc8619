"""Segment intersection, the wall grid, and heading arithmetic."""

from __future__ import annotations

import math
from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from situated.delivery.middle import _DEGREES
from situated.geometry import (
    Point,
    Segment,
    SegmentGrid,
    SegmentTable,
    bearing,
    heading_difference,
    normalize_heading,
    segment_hits_any,
)
from strategies import coord, headings, points, segments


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


@given(headings, headings)
def test_heading_difference_is_the_signed_shortest_turn(g, c):
    """The seed's (G - C + 540) mod 360 - 180 lies in [-180, 180) and turns C onto G."""
    d = heading_difference(g, c)
    assert -180.0 <= d < 180.0
    assert math.isclose(normalize_heading(c + d), normalize_heading(g), abs_tol=1e-6) or math.isclose(
        abs(normalize_heading(c + d) - normalize_heading(g)), 360.0, abs_tol=1e-6
    )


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
