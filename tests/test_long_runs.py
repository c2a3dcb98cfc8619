"""Long runs of `situated run`: bounded memory, the trace written as it goes, the summary and plot aside."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import situated.cli
from situated import Runner
from situated.cli import PlanEvents, main
from situated.delivery import delivery_robot, plan_finished
from situated.delivery.plot import PathRecorder, RunPath
from situated.delivery.scenario import load_scenario, parse_scenario
from situated.runner import CHUNK_TICKS
from situated.tables import table_columns, write_table
from strategies import location_maps, wall_lists

# The only location is the centre of the circle the robot turns on, so it never arrives.
ENDLESS = """\
locations:
  centre: [-3.2, 0]
plan: [centre]
controller: {arrive_within: 1, give_up_after: null}
"""
TICKS = 3 * CHUNK_TICKS + 123


@pytest.fixture
def endless(tmp_path: Path) -> Path:
    path = tmp_path / "endless.yaml"
    path.write_text(ENDLESS)
    return path


def whole_run(world: Path | str, ticks: int, *, trace_beliefs: bool = False, **options: Any) -> Runner[Any]:
    sc = load_scenario(str(world))
    robot = delivery_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle, **options)
    runner = Runner(robot, trace_beliefs=trace_beliefs)
    runner.run(ticks, plan_finished)
    return runner


@pytest.mark.parametrize("beliefs", [False, True])
@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_a_long_trace_is_the_whole_runs_table(capsys, tmp_path, endless, suffix, beliefs):
    """A trace of several chunks, written as the run goes, equals the table of a run that kept everything."""
    got = tmp_path / f"got.{suffix}"
    args = ["run", str(endless), "--steps", str(TICKS), "--no-plot", "--json", "--trace", str(got)]
    args += ["--beliefs"] if beliefs else []
    assert main([*args, "--middle-period", "2", "--top-period", "3"]) == 0
    assert json.loads(capsys.readouterr().out)["ticks"] == TICKS
    runner = whole_run(endless, TICKS, middle_period=2, top_period=6, trace_beliefs=beliefs)
    want = tmp_path / f"want.{suffix}"
    write_table(want, table_columns(runner.boundaries, runner.tick))
    if suffix == "csv":
        assert got.read_bytes() == want.read_bytes()
    else:
        pd.testing.assert_frame_equal(pd.read_parquet(got), pd.read_parquet(want))
    # No part is left behind; beside a CSV trace is its recording (docs/web.md, Replay).
    recording = [f"{got.name}.recording.json"] if suffix == "csv" else []
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["endless.yaml", got.name, want.name, *recording]
    )


def test_a_run_with_no_outputs_holds_a_chunk_at_most(capsys, monkeypatch, endless):
    """Without --trace or --plot, a run of any length holds no more than a chunk of its traces."""
    held: list[int] = []

    def counting(top: Any, **options: Any) -> Runner[Any]:
        """The CLI's runner, with a recorder that counts what the runner holds at each hand-over."""
        runners: list[Runner[Any]] = []

        class Probe:
            def record(self, _ticks: range, _boundaries: Any, /) -> None:
                held.append(sum(len(b.percepts) + len(b.commands or ()) for b in runners[0].boundaries))

        runners.append(Runner(top, **{**options, "recorders": [*options.get("recorders", ()), Probe()]}))
        return runners[0]

    monkeypatch.setattr(situated.cli, "Runner", counting)
    assert main(["run", str(endless), "--steps", str(TICKS), "--no-plot", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ticks"] == TICKS
    assert len(held) >= 3
    assert max(held) <= 5 * CHUNK_TICKS  # three percepts and two commands a tick


def test_a_trace_with_beliefs_holds_a_chunk_at_most(capsys, monkeypatch, tmp_path, endless):
    """Writing the belief states too, a run of any length holds no more than a chunk of its traces."""
    held: list[int] = []

    def counting(top: Any, **options: Any) -> Runner[Any]:
        """The CLI's runner, with a recorder that counts what the runner holds at each hand-over."""
        runners: list[Runner[Any]] = []

        class Probe:
            def record(self, _ticks: range, _boundaries: Any, /) -> None:
                bs = runners[0].boundaries
                held.append(sum(len(b.percepts) + len(b.commands or ()) + len(b.beliefs or ()) for b in bs))

        runners.append(Runner(top, **{**options, "recorders": [*options.get("recorders", ()), Probe()]}))
        assert runners[0].trace_beliefs
        return runners[0]

    monkeypatch.setattr(situated.cli, "Runner", counting)
    trace = tmp_path / "t.parquet"
    args = ["run", str(endless), "--steps", str(TICKS), "--no-plot", "--json", "--trace", str(trace)]
    assert main([*args, "--beliefs"]) == 0
    assert json.loads(capsys.readouterr().out)["ticks"] == TICKS
    assert len(held) >= 3
    assert max(held) <= 7 * CHUNK_TICKS  # three percepts, two commands and two belief states a tick
    assert len(pd.read_parquet(trace)) == TICKS


@settings(max_examples=15, deadline=None)
@given(wall_lists, location_maps, st.integers(1, 3), st.integers(1, 3))
def test_the_summary_is_what_the_full_traces_say(walls, locations, middle_period, top_period):
    """Arrivals and give-ups collected as the run goes are those read off a run that kept every trace."""
    sc = parse_scenario({"walls": [[a[:2], a[2:]] for a in walls], "locations": locations}, "w")
    plan = tuple(sorted(locations)) * 2

    def robot() -> Any:
        return delivery_robot(
            sc.world, plan, middle_period=middle_period, top_period=middle_period * top_period
        )

    events = PlanEvents()
    Runner(robot(), keep=0, recorders=[events], chunk=97).run(3000, plan_finished)
    whole = Runner(robot())
    whole.run(3000, plan_finished)
    reports = whole.boundaries[-1].percepts
    assert events.arrived == [(r.arrived, t) for t, r in reports.items() if r.arrived is not None]
    assert events.gave_up == [(r.gave_up, t) for t, r in reports.items() if r.gave_up is not None]


def test_the_trap_worlds_give_ups_are_reported(capsys):
    """The summary still names each give-up with its tick."""
    assert main(["run", "trap", "--no-plot", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    runner = whole_run("trap", 5000)
    reports = runner.boundaries[-1].percepts
    want = [{"location": r.gave_up, "tick": t} for t, r in reports.items() if r.gave_up is not None]
    assert out["gave_up"] == want


def test_the_plots_path_is_recorded_as_it_goes():
    """The path recorded chunk by chunk holds every position and every change of the whisker."""
    percepts = whole_run("default", 5000).boundaries[0].percepts.data
    recorded = PathRecorder()
    for i in range(0, len(percepts), 37):
        recorded.add(percepts[i : i + 37])
    assert list(recorded.xs) == [p.x for p in percepts]
    assert list(recorded.ys) == [p.y for p in percepts]
    whiskers = [False, *(p.whisker for p in percepts)]
    assert list(recorded.changes) == [i for i in range(len(percepts)) if whiskers[i + 1] != whiskers[i]]
    assert recorded.changes  # the default run touches a wall


def test_the_recorded_path_is_what_the_plot_draws_of_the_whole_run():
    """The path a run records as it goes gives the plot the same points and whiskers as the whole trace."""
    percepts = whole_run("default", 5000).boundaries[0].percepts.data
    recorded = PathRecorder()
    for i in range(0, len(percepts), 101):
        recorded.add(percepts[i : i + 101])
    got = recorded.run_path()
    want = RunPath.from_percepts(percepts)
    assert np.array_equal(got.x, want.x) and np.array_equal(got.y, want.y)
    assert np.array_equal(got.whisker, want.whisker)
    assert np.asarray(want.whisker).any()


def test_a_long_run_plots(tmp_path, endless):
    """The plot of a long run is written from the recorded path."""
    png = tmp_path / "p.png"
    assert main(["run", str(endless), "--steps", str(TICKS), "--plot", str(png)]) == 0
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
