"""The batched engine's spatial index of walls."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, Runner, Segment, SituatedError, World
from situated.batch import COMMANDS, Batch, RobotSpec
from situated.batch import _kernel as k
from situated.batch._engine import wall_index
from situated.batch.worlds import maze, office_floor, random_world
from situated.delivery import delivery_robot, plan_finished
from situated.delivery.scenario import load_scenario
from strategies import index_walls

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


@settings(max_examples=60, deadline=None)
@given(
    walls=st.lists(index_walls, min_size=1, max_size=8),
    points=st.lists(st.tuples(st.floats(-2e3, 2e3), st.floats(-2e3, 2e3)), min_size=1, max_size=20),
    move=st.sampled_from([0.5, 1.0, 2.0]),
    whisker=st.sampled_from([3.0, 6.0, 9.0]),
)
def test_a_cell_lists_every_wall_within_reach_whatever_the_walls_size(walls, points, move, whisker):
    """With walls far away or millions of units long, every point still finds each wall within reach.

    Points outside the grid look in the cell after it, which lists the walls
    that reach beyond the grid.
    """
    world = World(walls)
    (ox, oy, cell, nx, ny), cells, rows = wall_index(world, move, whisker)
    assert nx * ny <= 4_100_000  # 4,000,000 and the edges' rounding
    gf = np.array([[ox, oy, cell]])
    gi = np.array([[nx, ny, 0]], dtype=np.int64)
    for wall in walls:  # and points on the walls themselves
        points.append((wall.start.x, wall.start.y))
    for px, py in points:
        lo, near, hi = k.cell_range(px, py, 0, gf, gi, cells)
        for wall in walls:
            w = (wall.start.x, wall.start.y, wall.end.x, wall.end.y)
            d = distance(px, py, w)
            if d <= whisker:
                assert w in listed(rows, lo, hi)
            if d <= move:
                assert w in listed(rows, lo, near)


def test_a_huge_or_far_wall_costs_little():
    """Adding a wall two million units long, or one a million away, keeps the grid and the work small."""
    world = load_scenario("default").world
    segs = np.asarray([r[:4] for r in world.wall_table.rows])
    (ox, oy, cell, nx, ny), _, _ = wall_index(world, 1.0, 6.0)
    _, _, before = k.build_grid(segs, 6.06, 1.01, cell, ox, oy, nx, ny)
    for a, b in [((-1e6, -1e6), (1e6, 1e6)), ((1e6, 1e6), (1e6 - 1, 1e6)), ((-1e6, 60), (1e6, 60))]:
        world.add_wall(a, b)
        (ox, oy, cell, nx, ny), cells, _ = wall_index(world, 1.0, 6.0)
        assert nx * ny < 200_000  # a grid round the robots' neighbourhood, with cells of the usual size
        assert cell < 4.0
        segs = np.asarray([r[:4] for r in world.wall_table.rows])
        _, _, examined = k.build_grid(segs, 6.06, 1.01, cell, ox, oy, nx, ny)
        assert examined - before < 20 * (nx + ny)  # the cells along the walls, not their bounding boxes
        assert (
            cells[nx * ny + 1, 0] - cells[nx * ny, 0] == len(world.walls) - 2
        )  # beyond the grid: the new walls


def test_robots_beside_huge_walls_do_as_the_single_engine():
    """Robots among walls that reach far beyond the grid take the single-robot engine's commands."""
    sc = load_scenario("default")
    world = sc.world
    world.add_wall((-1e6, 40.0), (1e6, 40.0))
    world.add_wall((-3.0, -1e6), (-3.0, 1e6))
    world.add_wall((1e6, 1e6), (1e6 - 5.0, 1e6))
    specs = [RobotSpec(sc.plan, max_ticks=1500), RobotSpec(("storage", "mail"), max_ticks=1500)]
    batch = Batch(world, specs)
    batch.run(1500, record_commands=True)
    for i, spec in enumerate(specs):
        runner = Runner(delivery_robot(world, spec.plan))
        runner.run(1500, until=plan_finished)
        mine = [COMMANDS[c] for c in batch.commands[i].tolist() if c >= 0]
        assert mine == [c for _, c in runner.boundary("body").commands.items()]
        assert (batch.x[i], batch.y[i]) == (runner.body.x, runner.body.y)


def test_large_worlds_keep_queries_small():
    """In 10,000-wall worlds a move is tested against a couple of walls at most, and a whisker a handful."""
    for world in (office_floor(50, 50), maze(100, 100)):
        assert len(world.walls) >= 10_000
        _, cells, _ = wall_index(world, 1.0, 6.0)
        near = cells[:-1, 1] - cells[:-1, 0]
        every = cells[1:, 0] - cells[:-1, 0]
        assert near.mean() < 1.0 and every.mean() < 4.0 and every.max() <= 8


def test_generated_worlds_beyond_the_limits_are_refused_before_they_are_built():
    """An office floor, maze or random world too large for a world is one line, before any wall is made."""
    with pytest.raises(
        SituatedError, match=r"office floor of 10000 x 10000 rooms would have 400,000,000 walls"
    ):
        office_floor(10_000, 10_000)
    with pytest.raises(SituatedError, match=r"maze of 100000 x 100000 cells would have"):
        maze(100_000, 100_000)
    with pytest.raises(SituatedError, match=r"would have 200,000 locations"):
        random_world(0, goals=200_000)
