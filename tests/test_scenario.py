"""World files: the shipped worlds, and one-line errors for bad ones."""

from __future__ import annotations

from pathlib import Path

import pytest

from situated import Point, SituatedError
from situated.scenario import load_scenario


def test_default_world_is_the_books_layout():
    """The default world has the book's walls, locations, start pose and plan."""
    sc = load_scenario("default")
    walls = {(s.start.x, s.start.y, s.end.x, s.end.y) for s in sc.world.walls.values()}
    assert walls == {(20, 0, 30, 20), (70, -5, 70, 25)}
    assert dict(sc.world.locations) == {
        "mail": Point(-5, 10),
        "o103": Point(50, 10),
        "o109": Point(100, 10),
        "storage": Point(101, 51),
    }
    assert (sc.world.start.x, sc.world.start.y, sc.world.start.heading) == (0, 0, 90)
    assert sc.plan == ("o109", "storage", "o109", "o103")


def test_trap_world_has_nine_walls_and_a_goal():
    """The trap world is the one the issue describes."""
    sc = load_scenario("trap")
    assert len(sc.world.walls) == 9
    assert sc.world.location("goal") == Point(90, 25)
    assert (sc.world.start.x, sc.world.start.y) == (0, 25)


def test_obstacles_become_their_edges(tmp_path: Path):
    """A polygon obstacle is stored as one wall per edge."""
    f = tmp_path / "w.yaml"
    f.write_text(
        "obstacles:\n  - name: box\n    corners: [[0, 0], [2, 0], [2, 2], [0, 2]]\nlocations: {a: [5, 5]}\n"
    )
    sc = load_scenario(f)
    assert sorted(sc.world.walls) == ["box.0", "box.1", "box.2", "box.3"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("walls: [[[0, 0], [1, x]]]\n", r"w\.yaml: walls\.0\.1\.1: .*valid number"),
        ("start: {x: 0, y: 0, heading: .nan}\n", r"start\.heading: .*finite"),
        ("robot: {speed: -1}\n", r"robot\.speed: .*greater than or equal to 0"),
        ("robot: {whisker_length: .inf}\n", r"robot\.whisker_length"),
        ("locations: {a: [0, 0]}\nplan: [b]\n", r"plan\.0: unknown location 'b'"),
        ("locatoins: {}\n", r"locatoins: extra inputs"),
        ("walls: [\n", r"w\.yaml:\d+:\d+: malformed YAML"),
        ("- just a list\n", r"expected a mapping"),
        ("controller: {give_up_after: 2.5}\n", r"controller\.give_up_after"),
    ],
)
def test_bad_world_files_give_one_line_errors(tmp_path: Path, text: str, message: str):
    """Each malformed file is reported in one line naming the file, the key and what was expected."""
    f = tmp_path / "w.yaml"
    f.write_text(text)
    with pytest.raises(SituatedError, match=message) as info:
        load_scenario(f)
    assert "\n" not in str(info.value)


def test_missing_file_names_the_shipped_worlds():
    """A path that does not exist says so and lists the shipped worlds."""
    with pytest.raises(
        SituatedError, match=r"nowhere\.yaml: no such world file \(shipped worlds: default, trap\)"
    ):
        load_scenario("nowhere.yaml")
