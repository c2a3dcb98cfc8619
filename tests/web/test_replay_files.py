"""Bad, old and hostile trace files given to ``situated serve --replay``: one line, exit status 2."""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from situated.cli import main
from situated.delivery.recording import METADATA_KEY, sidecar_of

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with one run recorded as Parquet and as CSV."""
    folder = tmp_path_factory.mktemp("recorded")
    for name in ("run.parquet", "run.csv"):
        assert main(["run", "default", "--no-plot", "--steps", "120", "--trace", str(folder / name)]) == 0
    return folder


def _replay_error(path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``serve --replay path``; it must fail with one line and status 2, no traceback."""
    capsys.readouterr()
    assert main(["serve", "--replay", str(path), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    assert err.startswith("situated: error: ")
    return err


def _header(path: Path) -> dict[str, object]:
    data: dict[str, object] = json.loads(pq.read_metadata(path).metadata[METADATA_KEY])
    return data


def _rewrite(src: Path, dst: Path, change: Callable[[pa.Table, dict[str, object]], pa.Table]) -> Path:
    """Write ``src``'s table, changed, to ``dst`` with ``src``'s recording as changed too."""
    header = _header(src)
    table = change(pq.read_table(src), header)
    pq.write_table(table.replace_schema_metadata({METADATA_KEY: json.dumps(header).encode()}), dst)
    return dst


def test_a_trace_from_before_recordings_says_why_not(recorded, tmp_path, capsys):
    """A trace without its recording (older, or copied without its sidecar) says what is missing and why."""
    old = tmp_path / "old.csv"
    shutil.copy(recorded / "run.csv", old)
    err = _replay_error(old, capsys)
    assert "old.csv.recording.json is missing" in err
    assert "--trace" in err
    bare = tmp_path / "old.parquet"
    pq.write_table(pq.read_table(recorded / "run.parquet").replace_schema_metadata({}), bare)
    assert "no recording in the file" in _replay_error(bare, capsys)


def test_missing_and_odd_files_are_one_line(recorded, tmp_path, capsys):
    """A missing file, a folder, and a name that is neither CSV nor Parquet are each refused in one line."""
    assert "no such trace file" in _replay_error(tmp_path / "nope.parquet", capsys)
    assert "is a directory" in _replay_error(tmp_path, capsys)
    other = tmp_path / "run.txt"
    shutil.copy(recorded / "run.csv", other)
    assert ".parquet or .csv" in _replay_error(other, capsys)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 4000))
def test_a_truncated_parquet_trace_is_one_line(recorded, tmp_path, capsys, cut):
    """A Parquet trace cut short anywhere is refused in one line."""
    data = (recorded / "run.parquet").read_bytes()
    path = tmp_path / "cut.parquet"
    path.write_bytes(data[: max(0, len(data) - 1 - cut)])
    _replay_error(path, capsys)


def test_an_edited_csv_trace_is_not_taken_for_its_recording(recorded, tmp_path, capsys):
    """A CSV trace changed after its sidecar was written is refused: the sidecar is of another trace."""
    path = tmp_path / "run.csv"
    shutil.copy(recorded / "run.csv", path)
    shutil.copy(sidecar_of(recorded / "run.csv"), sidecar_of(path))
    text = path.read_text().replace("\n5,", "\n5,1", 1)
    path.write_text(text)
    assert "recording is of another trace" in _replay_error(path, capsys)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda h: h.update(ticks=10**9), "ticks"),
        (lambda h: h.update(ticks=float("nan")), "ticks"),
        (lambda h: h.update(ticks=500), "rows"),
        (lambda h: h["robot"].update(speed=float("nan")), "robot"),
        (lambda h: h["robot"].update(speed=1e308), "robot"),
        (lambda h: h.update(version=99), "newer"),
        (lambda h: h.update(format="other"), "format"),
        (lambda h: h.pop("world"), "world"),
        (lambda h: h["world"].update(text="walls: [[["), "world"),
        (lambda h: h.update(plan=["nowhere"]), "nowhere"),
        (
            lambda h: h.update(edits=[{"tick": 3, "message": {"type": "remove_wall", "id": "no such"}}]),
            "edits.0",
        ),
        (lambda h: h.update(edits=[{"tick": 3, "message": {"type": "play"}}]), "edits.0"),
        (lambda h: h.update(top_period=3, middle_period=2), "top_period"),
    ],
)
def test_a_hostile_recording_is_one_line(recorded, tmp_path, capsys, change, expected):
    """A recording with huge, NaN, missing or contradictory values is refused in one line naming it."""
    header = _header(recorded / "run.parquet")
    change(header)
    path = tmp_path / "bad.parquet"
    table = pq.read_table(recorded / "run.parquet")
    raw = json.dumps(header).encode()  # NaN is written as NaN, which JSON readers accept
    pq.write_table(table.replace_schema_metadata({METADATA_KEY: raw}), path)
    assert expected in _replay_error(path, capsys)


def test_a_recording_that_is_not_json_is_one_line(recorded, tmp_path, capsys):
    """Metadata that is not JSON, or not an object, is refused in one line."""
    table = pq.read_table(recorded / "run.parquet")
    for raw in (b"\xff{", b"[1, 2]", b"[" * 100_000):
        path = tmp_path / "bad.parquet"
        pq.write_table(table.replace_schema_metadata({METADATA_KEY: raw}), path)
        assert "recording" in _replay_error(path, capsys)


@pytest.mark.parametrize(
    "change",
    [
        lambda t: t.drop_columns(["body.percept.x"]),
        lambda t: t.set_column(1, "body.percept.x", pa.array([float("nan")] * t.num_rows)),
        lambda t: t.set_column(1, "body.percept.x", pa.array([1e308] * t.num_rows)),
        lambda t: t.set_column(0, "tick", pa.array(list(range(t.num_rows, 0, -1)))),
    ],
)
def test_a_trace_that_is_not_its_run_is_one_line(recorded, tmp_path, capsys, change):
    """Rows the recording does not make (a column missing, NaN, huge numbers, ticks unordered): one line."""
    path = _rewrite(recorded / "run.parquet", tmp_path / "bad.parquet", lambda t, _: change(t))
    err = _replay_error(path, capsys)
    assert "tick" in err or "column" in err


def test_a_trace_with_world_and_plan_given_too_is_refused(recorded, capsys):
    """``--replay`` takes the world and plan from the recording; giving them too is one line."""
    assert main(["serve", "default", "--replay", str(recorded / "run.parquet")]) == 2
    assert "drop the world" in capsys.readouterr().err


def test_a_csv_trace_with_a_huge_field_or_a_nul_is_one_line(recorded, tmp_path, capsys):
    """A CSV trace whose rows are not a trace's (a field past csv's limit, a NUL) is refused in one line."""
    from situated.delivery.recording import Recording, WorldSource, world_source, write_sidecar

    rec = Recording(world_source("default"), None)
    assert isinstance(rec.world, WorldSource)
    for name, body in (("huge.csv", "x" * 200_000), ("nul.csv", "1,\x00,2")):
        path = tmp_path / name
        header = (recorded / "run.csv").read_text().splitlines()[0]
        path.write_text(f"{header}\n{body}\n")
        write_sidecar(path, dataclasses.replace(rec, ticks=1))
        assert name in _replay_error(path, capsys)
