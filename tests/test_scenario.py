"""World files: the shipped worlds, and one-line errors for bad ones."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, SituatedError
from situated._yaml import MAX_VALUES, load_yaml
from situated.delivery.scenario import MAX_WORLD_FILE_BYTES, load_scenario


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
        ("locations: {a: [1e308, 1e308]}\n", r"locations\.a\.0: .*less than or equal to 1000000"),
        ("locations: {a: [0, -1.0e+7]}\n", r"locations\.a\.1: .*greater than or equal to -1000000"),
        ("walls: [[[0, 50], [1e308, 50]]]\n", r"walls\.0\.1\.0: .*less than or equal to 1000000"),
        ("obstacles: [{corners: [[0, 0], [2e6, 0]]}]\n", r"obstacles\.0\.corners\.1\.0"),
        ("start: {x: 1000001}\n", r"start\.x: .*less than or equal to 1000000"),
        ("robot: {speed: 1e308}\n", r"robot\.speed: .*less than or equal to 1000000"),
        ("robot: {whisker_length: 1.0e+7}\n", r"robot\.whisker_length: .*less than or equal"),
        ("robot: {turn: 1e308}\n", r"robot\.turn: .*less than or equal to 360"),
        ("controller: {arrive_within: 1e308}\n", r"controller\.arrive_within"),
        ("controller: {give_up_after: 100000000000000000000}\n", r"controller\.give_up_after: .*less than"),
        ("obstacles: [{name: '', corners: [[0, 0], [1, 1]]}]\n", r"obstacles\.0\.name"),
        ("walls: [{id: door}]\n", r"w\.yaml: walls\.0\.wall: field required"),
        ("walls: [{id: '', wall: [[0, 0], [1, 1]]}]\n", r"walls\.0\.id: .*at least 1"),
        ("walls: [{id: d, wall: [[0, 0], [1, x]]}]\n", r"walls\.0\.wall\.1\.1: .*valid number"),
        ("walls: [{id: d, wall: [[0, 0], [1, 1]], colour: red}]\n", r"walls\.0\.colour: extra inputs"),
        (
            "walls: [[[0, 0], [1, 1]], {id: wall-0, wall: [[2, 2], [3, 3]]}]\n",
            r"walls\.1\.id: 'wall-0' is the id of the plain segment walls\.0 ",
        ),
        (
            "walls: [{id: wall-0, wall: [[2, 2], [3, 3]]}, [[0, 0], [1, 1]]]\n",
            r"walls\.0\.id: 'wall-0' is the id of the plain segment walls\.1 ",
        ),
        (
            "walls: [{id: d, wall: [[0, 0], [1, 1]]}, {id: d, wall: [[0, 0], [1, 2]]}]\n",
            r"walls\.1\.id: walls\.0 is already called 'd'",
        ),
        ("walls: [5]\n", r"walls\.0: .*valid tuple"),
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
        SituatedError,
        match=r"nowhere\.yaml: no such world file \(shipped worlds: default, trap, moving_target,",
    ):
        load_scenario("nowhere.yaml")


def one_line_error(path: Path, text: str | bytes) -> str:
    """Load ``text`` written to ``path``; return the one-line error it must give."""
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    with pytest.raises(SituatedError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}")
    return message


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (
            "locations:\n  a: [0, 0]\n  b: [1, 1]\n  a: [2, 2]\n",
            r":4:3: duplicate key 'a' \(first given at line 2\)",
        ),
        ("locations: {a: [0, 0]}\nplan: [a]\nplan: [a, a]\n", r":3:1: duplicate key 'plan'"),
        ("robot:\n  speed: 1\n  turn: 10\n  speed: 2\n", r":4:3: duplicate key 'speed'"),
        ("locations: {a: [0, 0], a: [0, 1]}\n", r":1:24: duplicate key 'a'"),
    ],
)
def test_duplicate_keys_are_refused_with_their_line(tmp_path: Path, text: str, where: str):
    """Any key given twice in one mapping is an error naming the file and the second key's line."""
    assert re.search(where, one_line_error(tmp_path / "w.yaml", text))


def test_two_obstacles_of_one_name_name_the_file_and_key(tmp_path: Path):
    """A repeated obstacle name is reported with the file, the key and where the first one is."""
    text = (
        "obstacles:\n  - {name: box, corners: [[0, 0], [1, 0], [1, 1]]}\n"
        "  - {name: box, corners: [[5, 5], [6, 5], [6, 6]]}\n"
    )
    message = one_line_error(tmp_path / "w.yaml", text)
    assert message.endswith(
        "w.yaml: obstacles.1.name: there is already an obstacle named 'box' (obstacles.0)"
    )


def test_an_alias_bomb_is_refused_at_its_line(tmp_path: Path):
    """A thousand aliases of a thousand-corner obstacle (17 KB) are refused where the count goes over."""
    corners = ", ".join(f"[{i}, {i % 7}]" for i in range(1000))
    text = f"obstacles:\n  - &box {{corners: [{corners}]}}\n" + "  - *box\n" * 1000
    assert len(text) < 20_000
    message = one_line_error(tmp_path / "w.yaml", text)
    assert f"more than {MAX_VALUES:,} values" in message
    laughs = "a: &a [0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n" + "".join(
        f"{b}: &{b} [{', '.join([f'*{a}'] * 10)}]\n" for a, b in zip("abcdefgh", "bcdefghi", strict=True)
    )
    assert f"more than {MAX_VALUES:,} values" in one_line_error(tmp_path / "laughs.yaml", laughs)


def test_aliases_and_merge_keys_within_the_limits_work(tmp_path: Path):
    """Anchors, aliases and merge keys still mean what YAML says they mean."""
    f = tmp_path / "w.yaml"
    f.write_text(
        "robot: &fast {speed: 2, turn: 10}\n"
        "controller: {<<: {arrive_within: 4, give_up_after: 50}, give_up_after: 60}\n"
        "walls: [&w [[0, 10], [5, 10]], *w]\n"
        "locations: {a: [1, 2]}\n"
    )
    sc = load_scenario(f)
    assert (sc.body.speed, sc.body.turn, sc.middle.arrive_within, sc.middle.give_up_after) == (2, 10, 4, 60)
    assert len(sc.world.walls) == 2


def test_too_many_walls_or_too_large_a_file_is_refused(tmp_path: Path):
    """A world beyond the wall limit (here by aliases) or a file beyond the size limit is one line."""
    corners = ", ".join(f"[{i}, 0]" for i in range(1000))
    text = (
        f"obstacles:\n  - &box {{corners: [{corners}]}}\n" + "  - *box\n" * 100 + "locations: {a: [0, 0]}\n"
    )
    message = one_line_error(tmp_path / "w.yaml", text)
    assert message.endswith("walls and obstacles: 101,000 walls; a world may hold at most 100,000")
    big = tmp_path / "big.yaml"
    with big.open("wb") as f:
        f.truncate(MAX_WORLD_FILE_BYTES + 1)
    with pytest.raises(
        SituatedError, match=r"big\.yaml: 16,777,217 bytes; a world file may have at most 16,777,216"
    ):
        load_scenario(big)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (b"walls: [\xff]\n", r":1:9: not UTF-8 text \(byte 0xff\)"),
        ("a: 1\n---\nb: 2\n", r":2:1: expected a single document"),
        ("walls: !!set {a: null}\n", r":1:8: unsupported tag"),
        ("locations: !!python/object:os.getcwd {}\n", r"unsupported tag|constructor"),
        ("walls: &a [*a]\n", r"unknown \(or recursive\) alias \*a"),
        ("walls: " + "[" * 100 + "]" * 100 + "\n", r"nested more than 64 deep"),
        ("walls: [<<]\n", r":1:9: << \(a merge key\) may only be a mapping's key"),
    ],
)
def test_other_yaml_trouble_is_one_line(tmp_path: Path, text: str | bytes, message: str):
    """Bad bytes, several documents, odd tags, recursive aliases and deep nesting each give one line."""
    assert re.search(message, one_line_error(tmp_path / "w.yaml", text))


yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=30,
)


@settings(max_examples=200, deadline=None)
@given(yaml_values, st.booleans(), st.booleans())
def test_the_world_file_reader_reads_what_pyyaml_reads(value, flow, repeat):
    """Any document PyYAML writes, aliases included, reads back as PyYAML's own safe loader reads it."""
    data = {"first": value, "again": value} if repeat else value  # one object twice: an anchor and an alias
    text = yaml.safe_dump(data, default_flow_style=flow, allow_unicode=True)
    assert load_yaml(text, "v.yaml") == yaml.safe_load(text)


NUMBERS = (
    "0 -0 +5 007 0o7 1_000 0x1f 0b11 12:30 1.5 -0.0 1. +1.25 1e3 1.0e+3 .5 1_0.5 00.5 .inf -.inf 190:20:30.15"
)


@pytest.mark.parametrize("text", [*NUMBERS.split(), "'5'", "!!str 5", "!!float 5", "5 # comment"])
def test_numbers_read_as_pyyaml_reads_them(text: str):
    """Each spelling of a number (YAML 1.1's octal, sexagesimal and the rest) has PyYAML's value and type."""
    ours, theirs = load_yaml(text, "n.yaml"), yaml.safe_load(text)
    assert (ours, type(ours)) == (theirs, type(theirs))


_ids = st.sampled_from(["wall-0", "wall-1", "wall-2", "wall-3", "door", "box.0", "box.1"])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.booleans(), _ids, st.integers(-50, 50)), max_size=12))
def test_a_world_file_keeps_every_walls_id(edits):
    """Walls added with ids, or numbered, and removed in any order: the world file written has each id."""
    from situated.delivery.bundle import world_file_data
    from situated.delivery.scenario import parse_scenario
    from situated.world import World

    world = World()
    for add, wall_id, x in edits:
        if add and wall_id not in world.walls:
            world.add_wall((x, 0), (x, 5), None if wall_id == "wall-0" else wall_id)
        elif not add and wall_id in world.walls:
            world.remove_wall(wall_id)
    data, warnings = world_file_data(world, [])
    again = parse_scenario(yaml.safe_load(yaml.safe_dump(data)), "again").world
    assert dict(again.walls) == dict(world.walls)
    assert warnings == []
