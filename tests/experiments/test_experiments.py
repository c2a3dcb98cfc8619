"""Each experiment runs by name at its quick size and writes its plot and its table."""

from __future__ import annotations

import csv
import os
import re
import signal

import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

import situated.experiments.latency
from situated import SituatedError
from situated.experiments import EXPERIMENTS, run_experiment
from situated.experiments._episodes import Ending, ending_of, run_all
from situated.experiments._summary import MISSING, number, percentages, share_cells
from situated.experiments.cli import experiment

COLUMNS = {
    "latency": {"architecture", "latency", "world", "success", "crashed", "reached", "ticks", "ending"},
    "state": {"agent", "world", "success", "crashed", "reached", "ticks", "ending"},
    "noise": {
        "agent",
        "level",
        "success",
        "claimed",
        "reached",
        "mean_pose_error",
        "final_pose_error",
        "ending",
    },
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
    assert {r["ending"] for r in rows} <= {e.value for e in Ending}
    assert f"plot: {png}" in result.output
    assert len(result.output.splitlines()) >= 4
    _check_summary(result.output)


def _check_summary(output: str) -> None:
    """The printed table names every share, its shares add up, and no value prints as nan."""
    assert "nan" not in output.lower()
    lines = output.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split()[:1] in (["architecture"], ["controller"]))
    assert "done" in lines[start]
    rows = [line for line in lines[start + 1 :] if "%" in line]
    assert rows
    for line in rows:
        shares = [int(p) for p in re.findall(r"(\d+)%", line)]
        assert sum(shares) == 100, line


def test_a_value_with_nothing_behind_it_prints_as_a_dash():
    """A mean over no completed runs is "—", as in the docs' tables; a real number prints as itself."""
    assert number(float("nan"), ".0f") == MISSING == "—"
    assert number(137.4, ".0f") == "137"
    assert share_cells([], [Ending.DONE, Ending.CRASHED]) == [MISSING, MISSING]


@given(st.lists(st.integers(min_value=0, max_value=10_000), min_size=1, max_size=6))
def test_percentages_add_up_to_100_and_stay_within_a_point(counts):
    """Rounded shares of any counts add up to exactly 100, each within one point of its exact share."""
    shares = percentages(counts)
    total = sum(counts)
    if total == 0:
        assert shares == [0] * len(counts)
        return
    assert sum(shares) == 100
    for share, count in zip(shares, counts, strict=True):
        assert abs(share - 100 * count / total) < 1
        assert (share == 0) == (count == 0) or count * 100 < total


def test_a_share_without_a_column_is_refused():
    """Leaving an ending out of a table would make the others not add up, so it is an error."""
    with pytest.raises(ValueError, match="have no column"):
        share_cells(["done", "gave up"], [Ending.DONE, Ending.CRASHED])


def test_every_episode_has_exactly_one_ending():
    """A crash counts first, then success, a false arrival, giving up, and last the tick limit."""
    assert ending_of(crashed=True, success=False, finished=True, lost=True) is Ending.CRASHED
    assert ending_of(crashed=False, success=True, finished=True) is Ending.DONE
    assert ending_of(crashed=False, success=False, finished=True, lost=True) is Ending.LOST
    assert ending_of(crashed=False, success=False, finished=False, lost=True) is Ending.LOST
    assert ending_of(crashed=False, success=False, finished=True) is Ending.GAVE_UP
    assert ending_of(crashed=False, success=False, finished=False) is Ending.OUT_OF_TIME


def _sigint_handler(_job: int) -> object:
    return signal.getsignal(signal.SIGINT)


def test_worker_processes_leave_ctrl_c_to_the_parent():
    """Workers ignore SIGINT, so Ctrl-C is reported once, by the parent, not as a traceback per worker."""
    assert run_all(_sigint_handler, [1, 2, 3, 4], workers=2) == [signal.SIG_IGN] * 4


def test_an_unwritable_output_is_refused_before_any_episode(tmp_path, monkeypatch):
    """A FIFO where the table goes is refused, and left alone, before a single episode runs."""
    os.mkfifo(tmp_path / "latency.csv")

    def refuse(*_args: object) -> None:
        pytest.fail("the experiment ran before its outputs were checked")

    monkeypatch.setattr(situated.experiments.latency, "run", refuse)
    with pytest.raises(SituatedError, match=r"latency\.csv: is a FIFO"):
        run_experiment("latency", tmp_path, quick=True)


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
