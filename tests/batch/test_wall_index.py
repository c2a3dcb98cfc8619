"""The batched engine's spatial index of walls."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, Segment, World
from situated.batch import _kernel as k
from situated.batch._engine import wall_index
from situated.batch.worlds import maze, office_floor

coord = st.floats(-60, 60, allow_nan=False)
segments = st.tuples(coord, coord, coord, coord)


def distance(px: float, py: float, wall: tuple[float, float, float, float]) -> float:
    """The distance from (px, py) to a wall, by projection."""
    ax, ay, bx, by = wall
    vx, vy = bx - ax, by - ay
    length2 = vx * vx + vy * vy
    u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * vx + (py - ay) * vy) / length2))
    return math.hypot(px - ax - u * vx, py - ay - u * vy)


def listed(rows: np.ndarray, lo: int, hi: int) -> set[tuple[float, ...]]:
    """The walls of rows ``lo:hi``, as (ax, ay, bx, by)."""
    return {tuple(r) for r in rows[lo:hi, :4].tolist()}


@settings(max_examples=60, deadline=None)
@given(
    walls=st.lists(segments, min_size=1, max_size=30),
    points=st.lists(st.tuples(coord, coord), min_size=1, max_size=20),
    move=st.sampled_from([0.5, 1.0, 2.0]),
    whisker=st.sampled_from([3.0, 6.0, 9.0]),
)
def test_a_cell_lists_every_wall_within_reach(walls, points, move, whisker):
    """From any point, each wall within a move is among the near rows, and each within a whisker among all."""
    world = World([Segment(Point(a, b), Point(c, d)) for a, b, c, d in walls])
    (ox, oy, cell, nx, ny), cells, rows = wall_index(world, move, whisker)
    gf = np.array([[ox, oy, cell]])
    gi = np.array([[nx, ny, 0]], dtype=np.int64)
    for px, py in points:
        lo, near, hi = k.cell_range(px, py, 0, gf, gi, cells)
        assert lo <= near <= hi
        for wall in walls:
            d = distance(px, py, wall)
            if d <= whisker:
                assert wall in listed(rows, lo, hi)
            if d <= move:
                assert wall in listed(rows, lo, near)


def test_large_worlds_keep_queries_small():
    """In 10,000-wall worlds a move is tested against a couple of walls at most, and a whisker a handful."""
    for world in (office_floor(50, 50), maze(100, 100)):
        assert len(world.walls) >= 10_000
        _, cells, _ = wall_index(world, 1.0, 6.0)
        near = cells[:-1, 1] - cells[:-1, 0]
        every = cells[1:, 0] - cells[:-1, 0]
        assert near.mean() < 1.0 and every.mean() < 4.0 and every.max() <= 8
