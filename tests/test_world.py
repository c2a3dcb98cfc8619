"""The world's editing API: walls, obstacles and locations change between ticks."""

from __future__ import annotations

import pytest

from situated import Point, Segment, SituatedError, World


def test_unnamed_obstacles_get_distinct_names():
    """Two obstacles added without names both get their edges, under different names."""
    world = World()
    a = world.add_obstacle([(0, 0), (1, 0), (1, 1)])
    b = world.add_obstacle([(5, 5), (6, 5), (6, 6)])
    assert len(a) == len(b) == 3
    assert not set(a) & set(b)
    assert len(world.walls) == 6


def test_bulk_walls_are_indexed_once_and_numbered():
    """add_walls gives consecutive ids and one version step; hit tests see every wall."""
    world = World()
    before = world.version
    ids = world.add_walls(Segment(Point(i, 0), Point(i, 1)) for i in range(100))
    assert ids == [f"wall-{i}" for i in range(100)]
    assert world.version == before + 1
    assert len(world.wall_table.rows) == 100


def test_every_edit_bumps_the_version_and_bad_edits_are_clear():
    """Edits change the version; unknown walls and locations are one-line errors."""
    world = World([], {"a": Point(0, 0)})
    v = world.version
    wall = world.add_wall((0, 0), (1, 1))
    world.move_wall(wall, (0, 0), (2, 2))
    world.set_location("b", (3, 3))
    world.remove_location("a")
    world.remove_wall(wall)
    assert world.version == v + 5
    with pytest.raises(SituatedError, match="unknown wall 'nope'"):
        world.remove_wall("nope")
    with pytest.raises(KeyError, match="unknown location 'a'"):
        world.location("a")
    with pytest.raises(SituatedError, match="finite"):
        world.set_location("c", (float("nan"), 0))
