"""The command line: the default run, its outputs, and its one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from situated.cli import main


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_outcome_of_the_default_run(capsys, tmp_path):
    """--json prints the arrivals in plan order, the tick count, the crash flag and the final pose."""
    code, out, _ = run_cli(capsys, "run", "--json", "--no-plot")
    assert code == 0
    result = json.loads(out)
    assert [a["location"] for a in result["arrived"]] == ["o109", "storage", "o109", "o103"]
    assert result["ticks"] == result["arrived"][-1]["tick"]
    assert result["crashed"] is False
    assert set(result["final"]) == {"x", "y", "heading"}


def test_default_run_writes_the_plot(capsys, tmp_path, monkeypatch):
    """With no arguments the default simulation runs and writes a PNG of the path."""
    monkeypatch.chdir(tmp_path)
    code, out, _ = run_cli(capsys, "run")
    assert code == 0
    assert "arrived at o103" in out
    png = (tmp_path / "path.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")


def test_trace_is_a_table_pandas_opens(capsys, tmp_path):
    """--trace writes one row per tick with every boundary's columns; pandas reads it directly."""
    trace = tmp_path / "t.csv"
    code, out, _ = run_cli(capsys, "run", "--json", "--no-plot", "--trace", str(trace), "--top-period", "5")
    assert code == 0
    df = pd.read_csv(trace)
    ticks = json.loads(out)["ticks"]
    assert list(df["tick"]) == list(range(1, ticks + 1))
    assert {
        "body.percept.x",
        "body.percept.whisker",
        "body.command",
        "middle.percept.arrived",
        "middle.command.x",
        "top.percept.done",
    } <= set(df.columns)
    assert set(df["body.command"]) <= {"left", "straight", "right"}
    # the top layer ran every fifth tick: its columns are empty in between
    assert df["middle.percept.arrived"].notna().sum() == len(range(1, ticks + 1, 5))


def test_trace_as_parquet(capsys, tmp_path):
    """A .parquet trace path writes Parquet with the same columns."""
    pytest.importorskip("pyarrow")
    trace = tmp_path / "t.parquet"
    assert run_cli(capsys, "run", "--no-plot", "--json", "--trace", str(trace))[0] == 0
    df = pd.read_parquet(trace)
    assert df["body.percept.crashed"].dtype == bool


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--plan", "o109,kitchen"], "unknown location 'kitchen'"),
        (["run", "missing.yaml"], "missing.yaml: no such world file"),
        (["run", "--steps", "-3"], "--steps"),
        (["run", "--top-period", "0"], "--top-period"),
        (["run", "--plan", ","], "--plan"),
    ],
)
def test_errors_are_one_line_with_exit_status_2(capsys, tmp_path, monkeypatch, args, message):
    """Bad input gives exit status 2 and one line on stderr, and writes no plot."""
    monkeypatch.chdir(tmp_path)
    code, _out, err = run_cli(capsys, *args)
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "path.png").exists()


def test_malformed_world_file_error(capsys, tmp_path):
    """A malformed world file names the file and key; an existing trace file is left as it was."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: {speed: .nan}\n")
    trace = tmp_path / "t.csv"
    trace.write_text("keep me\n")
    code, _, err = run_cli(capsys, "run", str(bad), "--trace", str(trace))
    assert code == 2
    assert "bad.yaml: robot.speed" in err
    assert trace.read_text() == "keep me\n"


def test_console_script_exit_status_and_no_traceback(tmp_path):
    """The installed entry point exits 2 with one line and no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "situated.cli", "run", "--plan", "nowhere"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("situated: error:")
    assert "Traceback" not in proc.stderr


def test_output_into_missing_folder_is_an_error(capsys, tmp_path: Path):
    """Asking for a plot in a folder that does not exist is a one-line error."""
    code, _, err = run_cli(capsys, "run", "--plot", str(tmp_path / "no" / "p.png"))
    assert code == 2
    assert "does not exist" in err
