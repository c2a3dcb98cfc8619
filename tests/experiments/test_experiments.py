"""Each experiment runs by name at its quick size and writes its plot and its table."""

from __future__ import annotations

import csv

import pytest
from click.testing import CliRunner

from situated import SituatedError
from situated.experiments import EXPERIMENTS, run_experiment
from situated.experiments.cli import experiment

COLUMNS = {
    "latency": {"architecture", "latency", "world", "success", "crashed", "reached", "ticks"},
    "state": {"agent", "world", "success", "crashed", "reached", "ticks"},
    "noise": {"agent", "level", "success", "claimed", "reached", "mean_pose_error", "final_pose_error"},
}


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_quick_run_writes_a_plot_a_table_and_a_summary(name, tmp_path):
    """`situated experiment NAME --quick` writes NAME.png and NAME.csv and prints a summary."""
    result = CliRunner().invoke(experiment, [name, "--quick", "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    png = tmp_path / "out" / f"{name}.png"
    assert png.read_bytes().startswith(b"\x89PNG")
    with (tmp_path / "out" / f"{name}.csv").open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    assert COLUMNS[name] <= set(rows[0])
    assert f"plot: {png}" in result.output
    assert len(result.output.splitlines()) >= 4


def test_an_unknown_experiment_is_a_usage_error(tmp_path):
    """An unknown name exits with status 2 and names the experiments there are."""
    result = CliRunner().invoke(experiment, ["nonsense", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert "latency" in result.output
    with pytest.raises(SituatedError, match="unknown experiment 'nonsense'"):
        run_experiment("nonsense", tmp_path)


def test_an_out_path_that_is_a_file_is_a_one_line_error(tmp_path):
    """--out naming an existing file is refused before anything runs."""
    target = tmp_path / "taken"
    target.write_text("x", encoding="utf-8")
    with pytest.raises(SituatedError, match="not a folder"):
        run_experiment("latency", target, quick=True)
