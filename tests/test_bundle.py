"""Scenario bundles: written by "Export scenario", opened by `situated run` and `situated serve`."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from situated.cli import main
from situated.delivery.bundle import (
    MAX_MEMBER_BYTES,
    ProgramVersion,
    bundle_files,
    open_bundle,
    shipped_text,
    world_data,
    write_bundle,
    zip_bytes,
)
from situated.delivery.scenario import load_scenario, parse_scenario
from strategies import scripted_world_files


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def _shipped_versions(*later: ProgramVersion) -> list[ProgramVersion]:
    return [
        ProgramVersion("middle", 1, shipped_text("middle")),
        ProgramVersion("top", 1, shipped_text("top")),
        *later,
    ]


def _files(world: str = "default", *later: ProgramVersion) -> dict[str, bytes]:
    sc = load_scenario(world)
    data, warnings = world_data(sc, sc.world, sc.plan)
    assert warnings == []
    return bundle_files(data, sc.plan, _shipped_versions(*later))


@pytest.mark.parametrize(
    "world", ["default", "closing_wall", "moving_target", "trap_closing", "examples/world.yaml"]
)
@pytest.mark.parametrize("form", ["scenario.zip", "scenario"])
def test_a_bundle_of_the_shipped_programs_runs_as_the_world_does(capsys, tmp_path, world, form):
    """A bundle (zip or folder) of a world and the shipped programs runs as `run --controller rules` does."""
    write_bundle(tmp_path / form, _files(world))
    code, out, err = run_cli(capsys, "run", str(tmp_path / form), "--json", "--no-plot")
    assert code == 0, err
    again, _, _ = run_cli(capsys, "run", world, "--controller", "rules", "--json", "--no-plot"), None, None
    assert again[0] == 0
    assert json.loads(out) == json.loads(again[1])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scripted_world_files())
def test_a_scripted_world_is_written_as_it_was(data):
    """A scripted world's data, written back as a bundle's world file, loads as the same world and events."""
    sc = parse_scenario(data, "drawn")
    written, warnings = world_data(sc, sc.world, sc.plan)
    assert warnings == []
    again = parse_scenario(written, "again")
    assert dict(again.world.walls) == dict(sc.world.walls)
    assert dict(again.world.locations) == dict(sc.world.locations)
    assert again.world.start == sc.world.start
    assert again.script == sc.script
    assert (again.body, again.middle, again.plan) == (sc.body, sc.middle, sc.plan)


def test_a_later_program_is_swapped_in_at_its_tick(capsys, tmp_path):
    """A program listed from tick 30 changes the run from tick 30 on, and not before."""
    wide = shipped_text("middle").replace("straight_within(W)", "W = 40")
    write_bundle(tmp_path / "a.zip", _files("default"))
    write_bundle(tmp_path / "b.zip", _files("default", ProgramVersion("middle", 30, wide)))
    for name in ("a", "b"):
        code, _, err = run_cli(
            capsys,
            "run",
            str(tmp_path / f"{name}.zip"),
            "--no-plot",
            "--trace",
            str(tmp_path / f"{name}.csv"),
        )
        assert code == 0, err
    a = (tmp_path / "a.csv").read_text().splitlines()
    b = (tmp_path / "b.csv").read_text().splitlines()
    assert a[:30] == b[:30]  # the header and ticks 1 to 29
    assert a != b


def _zip(members: dict[str, bytes | str], **attrs: int) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, body in members.items():
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED
            for k, v in attrs.items():
                setattr(info, k, v)
            z.writestr(info, body)
    return out.getvalue()


def _good_members() -> dict[str, bytes | str]:
    return dict(_files("closing_wall"))


_BAD_ZIPS = {
    "missing world": ({k: v for k, v in _good_members().items() if k != "world.yaml"}, "world.yaml: missing"),
    "missing program": ({k: v for k, v in _good_members().items() if k != "top.pl"}, "top.pl: missing"),
    "no manifest": ({"world.yaml": "locations: {}"}, "no scenario.yaml"),
    "bad YAML": ({**_good_members(), "world.yaml": "walls: [[0, 0"}, "world.yaml:2:1: malformed YAML"),
    "bad manifest key": ({**_good_members(), "scenario.yaml": "world: world.yaml\ncolour: red\n"}, "colour"),
    "absolute path": ({**_good_members(), "/etc/passwd": "x"}, "absolute paths are not allowed"),
    "dot dot": ({**_good_members(), "../outside.pl": "x"}, "'..' is not allowed"),
    "dot dot inside": ({**_good_members(), "a/../../outside.pl": "x"}, "'..' is not allowed"),
    "zip bomb": ({**_good_members(), "middle.pl": b"%" * (MAX_MEMBER_BYTES + 1)}, "bytes"),
    "syntax error": ({**_good_members(), "middle.pl": "steer(left, T) <- "}, "middle.pl:1"),
    "not UTF-8": ({**_good_members(), "top.pl": b"\xff\xfe"}, "not UTF-8"),
    "too many members": ({**_good_members(), **{f"x{i}.pl": "" for i in range(70)}}, "members"),
    "unknown plan": ({**_good_members(), "scenario.yaml": "world: world.yaml\nplan: [nowhere]\n"}, "nowhere"),
}


@pytest.mark.parametrize("case", sorted(_BAD_ZIPS))
def test_a_bad_scenario_zip_is_one_line_and_status_2(capsys, tmp_path, case):
    """Each kind of bad zip is refused by `situated run` with one line naming the problem, and status 2."""
    members, expected = _BAD_ZIPS[case]
    path = tmp_path / "bad.zip"
    path.write_bytes(_zip(members))
    code, out, err = run_cli(capsys, "run", str(path), "--no-plot")
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert expected in err


def test_a_link_in_a_zip_is_refused(capsys, tmp_path):
    """A member that is a symbolic link is refused: a bundle is files only."""
    path = tmp_path / "bad.zip"
    path.write_bytes(_zip({**_good_members(), "link.pl": "/etc/passwd"}, external_attr=0o120777 << 16))
    code, _, err = run_cli(capsys, "run", str(path), "--no-plot")
    assert code == 2
    assert "links are not allowed" in err


@pytest.mark.parametrize("case", ["not a zip", "empty folder", "missing", "folder with a bad world"])
def test_other_bad_bundles_are_one_line_and_status_2(capsys, tmp_path, case):
    """A non-zip, a folder without a manifest, a missing zip, a folder with bad YAML: each is one line."""
    if case == "not a zip":
        path = tmp_path / "x.zip"
        path.write_text("plain text")
    elif case == "empty folder":
        path = tmp_path / "empty"
        path.mkdir()
    elif case == "missing":
        path = tmp_path / "nothing.zip"
    else:
        path = tmp_path / "folder"
        write_bundle(path, _files("closing_wall"))
        (path / "world.yaml").write_text("locations: {a: [0, 0]\n")
    for command in ("run", "serve"):
        code, _, err = run_cli(
            capsys, command, str(path), *(["--no-plot"] if command == "run" else ["--port", "0"])
        )
        assert code == 2, (command, err)
        assert len(err.strip().splitlines()) == 1, err
        assert "Traceback" not in err


def test_a_huge_member_file_in_a_folder_is_refused(capsys, tmp_path):
    """A folder's program file past the bound is refused before it is read whole."""
    path = tmp_path / "folder"
    write_bundle(path, _files("closing_wall"))
    (path / "middle.pl").write_bytes(b"%" * (MAX_MEMBER_BYTES + 10))
    code, _, err = run_cli(capsys, "run", str(path), "--no-plot")
    assert code == 2
    assert "at most" in err


def test_a_bundle_is_written_whole_and_a_folder_is_never_overwritten(tmp_path):
    """A bundle over an existing folder is refused, leaving it as it was; a zip's bytes are reproducible."""
    files = _files("closing_wall")
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "mine.txt").write_text("keep")
    with pytest.raises(Exception, match="already exists"):
        write_bundle(tmp_path / "taken", files)
    assert [p.name for p in (tmp_path / "taken").iterdir()] == ["mine.txt"]
    assert zip_bytes(files) == zip_bytes(dict(files))
    write_bundle(tmp_path / "b", files)
    assert open_bundle(tmp_path / "b").scenario.plan == ("goal",)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "taken"]  # no temporary folder left


def test_a_program_file_with_its_own_plan_keeps_it(capsys, tmp_path):
    """A top program that assigns to_do at time 0 itself runs its own plan, as with --top-rules."""
    own = Path("examples/my_top.pl").read_text()
    files = _files("default")
    files["top.pl"] = own.encode()
    write_bundle(tmp_path / "own.zip", files)
    code, out, err = run_cli(capsys, "run", str(tmp_path / "own.zip"), "--json", "--no-plot")
    expected = run_cli(capsys, "run", "--top-rules", "examples/my_top.pl", "--json", "--no-plot")
    assert code == 0, err
    assert expected[0] == 0, expected[2]
    assert json.loads(out) == json.loads(expected[1])
