"""The world's editing API: walls, obstacles and locations change between ticks."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, Segment, SituatedError, World
from situated.geometry import SegmentGrid
from situated.world import MAX_COORDINATE, MAX_WALLS, Pose
from strategies import index_walls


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


@pytest.mark.parametrize(
    "edit",
    [
        lambda w: w.add_wall((0, 50), (1e308, 50)),
        lambda w: w.add_wall((0, 0), (float("inf"), 0)),
        lambda w: w.add_wall((-1e6 - 1, 0), (0, 0)),
        lambda w: w.add_wall((0, 0), "ab"),
        lambda w: w.add_walls([Segment(Point(0, 0), Point(1, 1)), Segment(Point(0, 0), Point(0, 2e6))]),
        lambda w: w.add_obstacle([(0, 0), (1, 0), (1, float("nan"))]),
        lambda w: w.move_wall("wall-0", (0, 0), (1e7, 1e7)),
        lambda w: w.set_location("far", (1e308, 1e308)),
        lambda w: w.set_locations({"ok": (1, 1), "far": (0, -1e9)}),
    ],
)
def test_edits_out_of_range_are_one_line_errors_and_change_nothing(edit):
    """Coordinates beyond MAX_COORDINATE, or not numbers, are one-line errors leaving the world as it was."""
    world = World([Segment(Point(0, 0), Point(1, 0))], {"a": Point(5, 5)})
    before = (dict(world.walls), dict(world.locations), world.version, world.wall_table)
    with pytest.raises(SituatedError) as info:
        edit(world)
    assert "\n" not in str(info.value)
    assert (dict(world.walls), dict(world.locations), world.version, world.wall_table) == before


def test_the_range_is_inclusive_and_poses_share_it():
    """A wall to the edge of the range is accepted; a start pose beyond it is refused."""
    world = World()
    world.add_wall((-MAX_COORDINATE, -MAX_COORDINATE), (MAX_COORDINATE, MAX_COORDINATE))
    world.set_location("corner", (MAX_COORDINATE, -MAX_COORDINATE))
    with pytest.raises(SituatedError, match="at most 1,000,000"):
        Pose(0.0, 2e6, 90.0)


def test_a_world_holds_at_most_max_walls():
    """Adding walls beyond MAX_WALLS is refused in one line before any is added."""
    world = World([Segment(Point(0, 0), Point(1, 1))])
    with pytest.raises(SituatedError, match=r"at most 100,000 walls; this edit would make 100,002"):
        world.add_obstacle([(i % 100, i % 7) for i in range(MAX_WALLS + 1)])
    wall = Segment(Point(0, 0), Point(0, 1))
    with pytest.raises(SituatedError, match=r"at most 100,000 walls; this edit would make 100,001"):
        world.add_walls(wall for _ in range(MAX_WALLS))
    assert len(world.walls) == 1


def test_obstacle_names_never_clash():
    """A repeated obstacle name is refused whole; unnamed obstacles and walls skip ids already taken."""
    world = World()
    world.add_obstacle([(0, 0), (1, 0), (1, 1)], name="obstacle-0")
    world.add_wall((5, 5), (6, 6), wall_id="wall-0")
    before = dict(world.walls)
    with pytest.raises(SituatedError, match="there is already an obstacle named 'obstacle-0'"):
        world.add_obstacle([(3, 3), (4, 3), (4, 4)], name="obstacle-0")
    assert dict(world.walls) == before
    assert world.add_obstacle([(3, 3), (4, 3)]) == ["obstacle-1.0"]
    assert world.add_wall((7, 7), (8, 8)) == "wall-1"
    assert world.walls["wall-0"] == Segment(Point(5, 5), Point(6, 6))


def test_an_obstacle_is_one_edit():
    """All an obstacle's edges arrive in one version step, and the wall table is built once when read."""
    world = World()
    v = world.version
    ids = world.add_obstacle([(float(i), float(i * i % 7)) for i in range(1000)], name="ring")
    assert len(ids) == 1000 and world.version == v + 1
    table = world.wall_table
    assert world.wall_table is table and len(table.rows) == 1000


def test_an_edit_costs_the_edited_walls_not_the_world():
    """With the grid built, adding or moving a wall examines only that wall's cells, not the world's."""
    world = World(Segment(Point(i * 10.0, 0), Point(i * 10.0, 8)) for i in range(1000))
    grid = world.wall_grid(6.07, 3.03)
    before = grid.examined
    world.add_wall((3, 3), (7, 3))
    world.move_wall("wall-0", (0, 0), (0, 9))
    world.remove_wall("wall-1")
    assert grid is world.wall_grid(6.07, 3.03)
    assert before > 20_000  # the world's cells
    assert grid.examined - before < 500  # the edited walls' cells


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(["add", "move", "remove"]), index_walls, st.integers(0, 10)),
        max_size=12,
    )
)
def test_grids_edited_in_place_equal_grids_built_afresh(edits):
    """After any adds, moves and removes, the world's grid lists what a grid built from its walls lists."""
    walls = [Segment(Point(i, 0), Point(10, i)) for i in range(8)]
    world = World([*walls, Segment(Point(-20, -20), Point(1e5, 3e5))])
    grid = world.wall_grid(6.07, 3.03)
    for kind, seg, pick in edits:
        ids = list(world.walls)
        if kind == "add" or not ids:
            world.add_wall(seg.start, seg.end)
        elif kind == "move":
            world.move_wall(ids[pick % len(ids)], seg.start, seg.end)
        else:
            world.remove_wall(ids[pick % len(ids)])
    fresh = SegmentGrid.of(world.wall_table, 6.07, 3.03)

    def contents(g: SegmentGrid) -> tuple[object, ...]:
        return ({k: sorted(t.rows) for k, t in g.cells.items()}, sorted(g.long))

    assert world.wall_grid(6.07, 3.03) is grid
    assert contents(grid) == contents(fresh)
