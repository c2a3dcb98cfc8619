"""Traces with the layers' belief states: a replay checks every recorded cell, belief states included."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import situated.web.replay
from situated.cli import main
from situated.delivery.recording import read_recording, write_sidecar
from situated.errors import SituatedError
from situated.web.replay import ReplaySession

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

STEPS = 300
RUNS = {
    "python": ["--middle-period", "2", "--top-period", "3"],
    "rules": ["--controller", "rules", "--top-period", "2"],
}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with runs of both controllers recorded with their belief states, as Parquet and as CSV."""
    folder = tmp_path_factory.mktemp("beliefs")
    for controller, extra in RUNS.items():
        for suffix in ("parquet", "csv"):
            trace = folder / f"{controller}.{suffix}"
            args = ["run", "default", "--no-plot", "--steps", str(STEPS), "--trace", str(trace), "--beliefs"]
            assert main([*args, *extra]) == 0
    return folder


def belief_columns(path: Path) -> list[str]:
    table = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    return [name for name in table.columns if ".belief." in name]


@pytest.mark.parametrize("controller", list(RUNS))
@pytest.mark.parametrize("suffix", ["parquet", "csv"])
def test_a_trace_with_belief_states_replays(recorded, controller, suffix):
    """A trace with the layers' belief states, at their periods, opens: every cell matches its replay."""
    trace = recorded / f"{controller}.{suffix}"
    assert belief_columns(trace)
    replay = ReplaySession(trace)
    assert replay.checked == read_recording(trace).ticks
    assert all(len(t) == 0 for t in replay.runner.beliefs)  # the page's runner traces none


def _edited_parquet(src: Path, dst: Path, column: str, row: int) -> Any:
    """``src`` with one cell of ``column`` changed, its recording kept; the recorded value."""
    table = pq.read_table(src)
    cells = table.column(column).to_pylist()
    old = cells[row]
    if isinstance(old, str):
        cells[row] = old + " x"
    elif isinstance(old, bool):
        cells[row] = not old
    else:
        cells[row] = (old or 0) + 1
    i = table.schema.get_field_index(column)
    table = table.set_column(i, column, pa.array(cells, table.schema.field(column).type))
    pq.write_table(table.replace_schema_metadata(pq.read_metadata(src).metadata), dst)
    return old


def _edited_csv(src: Path, dst: Path, column: str, row: int) -> None:
    """``src`` with one cell of ``column`` changed, and its recording written again for it."""
    table = pd.read_csv(src, dtype=str, keep_default_na=False)
    old = table.loc[row, column]
    table.loc[row, column] = old + "1" if old else "1"
    table.to_csv(dst, index=False)
    write_sidecar(dst, read_recording(src))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), controller=st.sampled_from(list(RUNS)), suffix=st.sampled_from(["parquet", "csv"]))
def test_an_edited_belief_cell_is_refused_naming_its_tick_and_column(
    recorded, tmp_path, data, controller, suffix
):
    """Any belief cell changed (with a recording that fits) is refused in one line naming tick and column."""
    src = recorded / f"{controller}.{suffix}"
    table = pd.read_parquet(src) if suffix == "parquet" else pd.read_csv(src)
    column = data.draw(st.sampled_from(belief_columns(src)))
    rows = [i for i, v in enumerate(table[column]) if not pd.isna(v)]
    row = data.draw(st.sampled_from(rows))
    dst = tmp_path / f"edited.{suffix}"
    if suffix == "parquet":
        _edited_parquet(src, dst, column, row)
    else:
        _edited_csv(src, dst, column, row)
    with pytest.raises(SituatedError) as err:
        ReplaySession(dst)
    message = str(err.value)
    assert f"tick {table['tick'][row]}: {column} is " in message
    assert "\n" not in message


@pytest.mark.parametrize(
    "column", ["body.percept.compass", "body.command", "middle.command.x", "top.percept.done"]
)
def test_every_percept_and_command_column_is_checked(recorded, tmp_path, column):
    """A cell changed in any percept or command column, not only the position, is refused by name."""
    dst = tmp_path / "edited.parquet"
    table = pd.read_parquet(recorded / "python.parquet")
    row = int(table[column].dropna().index[3])
    _edited_parquet(recorded / "python.parquet", dst, column, row)
    with pytest.raises(SituatedError, match=f"tick {table['tick'][row]}: {column} is "):
        ReplaySession(dst)


def test_a_trace_without_belief_states_still_replays(recorded, tmp_path):
    """A trace written without belief columns (before they were recorded, or --no-beliefs) still opens."""
    old = tmp_path / "old.parquet"
    table = pq.read_table(recorded / "rules.parquet")
    kept = [n for n in table.column_names if ".belief." not in n]
    metadata = pq.read_metadata(recorded / "rules.parquet").metadata
    pq.write_table(table.select(kept).replace_schema_metadata(metadata), old)
    assert ReplaySession(old).checked == read_recording(old).ticks == len(table)
    plain = tmp_path / "plain.csv"
    assert main(["run", "default", "--no-plot", "--steps", "200", "--trace", str(plain)]) == 0
    assert belief_columns(plain) == []
    assert ReplaySession(plain).checked == read_recording(plain).ticks


def test_a_replay_checks_a_window_at_a_time_and_forgets_the_belief_states(tmp_path, monkeypatch):
    """Opening a long trace checks at most a window of rows at a time, holding no more belief states."""
    trace = tmp_path / "long.csv"
    assert (
        main(["run", "default", "--no-plot", "--trace", str(trace), "--beliefs", "--plan", "o109,storage"])
        == 0
    )
    windows: list[tuple[int, int]] = []
    original = situated.web.replay.check_rows
    sessions: list[ReplaySession] = []

    def counting(rows: Any, replayed: dict[str, list[Any]], ticks: range) -> int:
        held = sum(len(t) for t in sessions[0].runner.beliefs) if sessions else 0
        windows.append((len(ticks), held))
        return original(rows, replayed, ticks)

    monkeypatch.setattr(situated.web.replay, "_CHECK_TICKS", 25)
    monkeypatch.setattr(situated.web.replay, "check_rows", counting)
    real_check = ReplaySession._check

    def check(self: ReplaySession) -> int:
        sessions.append(self)
        return real_check(self)

    monkeypatch.setattr(ReplaySession, "_check", check)
    replay = ReplaySession(trace)
    assert replay.checked == sum(n for n, _ in windows) == read_recording(trace).ticks
    assert len(windows) > 4
    assert max(n for n, _ in windows) <= 25
    assert max(held for _, held in windows) <= 2 * 25  # two layers' states, a window's worth
