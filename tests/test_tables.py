"""Traces as tables: the columns, the CSV and Parquet files, and writing them as a run goes."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from situated import Boundary, SituatedError, Trace
from situated.tables import (
    TableWriter,
    flatten,
    record_table,
    table_columns,
    write_table,
)

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


class Colour(Enum):
    RED = "red"
    BLUE = 2


class Pair(NamedTuple):
    a: object
    b: object


@dataclass(frozen=True)
class Box:
    x: object
    tag: str = "t"


@dataclass(frozen=True)
class Empty:
    pass


class Opaque:
    def __repr__(self) -> str:  # noqa: D105
        return 'Opaque("a,b")'


def reference_columns(
    boundaries: Sequence[Boundary], last_tick: int, first_tick: int = 1
) -> dict[str, list[Any]]:
    """The table as flatten() defines it, a value at a time (the implementation before columns)."""
    rows = last_tick - first_tick + 1
    columns: dict[str, list[Any]] = {"tick": list(range(first_tick, last_tick + 1))}
    traces: list[tuple[str, str, Trace[Any]]] = []
    for b in boundaries:
        traces.append((b.lower, "percept", b.percepts))
        if b.commands is not None:
            traces.append((b.lower, "command", b.commands))
    # Belief states come after every percept and command.
    traces += [(b.lower, "belief", b.beliefs) for b in boundaries if b.beliefs is not None]
    for lower, kind, trace in traces:
        for tick, value in trace.items():
            if first_tick <= tick <= last_tick:
                for name, v in flatten(value, f"{lower}.{kind}", belief=kind == "belief").items():
                    columns.setdefault(name, [None] * rows)[tick - first_tick] = v
    return columns


def reference_csv(columns: dict[str, list[Any]]) -> bytes:
    out = io.StringIO(newline="")
    w = csv.writer(out)
    w.writerow(list(columns))
    w.writerows(zip(*columns.values(), strict=True))
    return out.getvalue().encode()


def same(a: dict[str, list[Any]], b: dict[str, list[Any]]) -> bool:
    """Equal columns, in order, cell for cell and type for type (1 is not True, -0.0 not 0.0, nan is nan)."""
    return list(a) == list(b) and all(list(map(repr, a[k])) == list(map(repr, b[k])) for k in a)


scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**53), max_value=2**53),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(alphabet=' ab,"\n\r', max_size=4),
)
leaves = scalars | st.sampled_from(Colour) | st.just(Empty()) | st.just(Opaque())
values = st.recursive(
    leaves,
    lambda inner: (
        st.builds(Pair, inner, inner)
        | st.builds(Box, inner)
        | st.lists(inner, max_size=3)
        | st.tuples(inner, inner)
    ),
    max_leaves=5,
)


@st.composite
def value_lists(draw: st.DrawFn) -> list[Any]:
    """Values as traces hold them: fresh ones, a few objects in runs or in turns, or shared inside fresh."""
    pool = draw(st.lists(values, min_size=1, max_size=4))
    kind = draw(st.sampled_from(["fresh", "runs", "turns", "around"]))
    if kind == "fresh":
        return draw(st.lists(values, min_size=1, max_size=40))
    if kind == "runs":
        runs = draw(
            st.lists(
                st.tuples(st.integers(0, len(pool) - 1), st.integers(1, 400)),
                min_size=1,
                max_size=5,
            )
        )
        return [pool[i] for i, n in runs for _ in range(n)]
    n = draw(st.integers(1, 1200))
    if kind == "turns":
        return [pool[i % len(pool)] for i in range(n)]
    return [Pair(i * 0.5, pool[i // 300 % len(pool)]) for i in range(n)]


def boundary_of(percepts: list[Any], commands: list[Any] | None = None, period: int = 1) -> Boundary:
    return Boundary(
        "level",
        "runner",
        Trace(percepts, period=period),
        None if commands is None else Trace(commands, period=period),
    )


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value_lists(), st.integers(1, 3))
def test_columns_are_flatten_applied_to_every_value(data, period):
    """The table's columns are each value flattened and collected by name, in order of first appearance."""
    b = boundary_of(data, list(reversed(data)), period)
    last = len(data) * period
    assert same(table_columns([b], last), reference_columns([b], last))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value_lists(), st.data())
def test_a_window_of_rows_holds_the_values_at_its_ticks(data, draw):
    """Rows for ticks first..last hold the values recorded at those ticks, as a value-at-a-time table does."""
    b = boundary_of(data, period=2)
    first = draw.draw(st.integers(1, 2 * len(data)))
    last = draw.draw(st.integers(first, 2 * len(data) + 3))
    assert same(table_columns([b], last, first_tick=first), reference_columns([b], last, first))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value_lists())
def test_csv_is_what_the_csv_module_writes(tmp_path_factory, data):
    """The CSV file holds, byte for byte, what csv.writer writes for the same table."""
    b = boundary_of(data)
    path = tmp_path_factory.mktemp("csv") / "t.csv"
    write_table(path, table_columns([b], len(data)))
    assert path.read_bytes() == reference_csv(reference_columns([b], len(data)))


# The writer's streams, against the whole table written at once.


def chunks_of(
    boundaries: Sequence[Boundary], last_tick: int, size: int
) -> list[tuple[range, tuple[Boundary, ...]]]:
    """The traces cut as a runner hands them over: ticks first..last, and the values at those ticks."""
    out = []
    for first in range(1, last_tick + 1, size):
        ticks = range(first, min(first + size, last_tick + 1))

        def cut(trace: Trace[Any], ticks: range = ticks) -> Trace[Any]:
            kept = [(t, v) for t, v in trace.items() if t in ticks]
            start = kept[0][0] if kept else ticks[0]
            return Trace([v for _, v in kept], start=start, period=trace.period)

        out.append(
            (
                ticks,
                tuple(
                    Boundary(
                        b.lower,
                        b.upper,
                        cut(b.percepts),
                        None if b.commands is None else cut(b.commands),
                        None if b.beliefs is None else cut(b.beliefs),
                    )
                    for b in boundaries
                ),
            )
        )
    return out


def streamed(path: Path, boundaries: Sequence[Boundary], last_tick: int, size: int) -> None:
    writer = TableWriter(path)
    for ticks, chunk in chunks_of(boundaries, last_tick, size):
        writer.record(ticks, chunk)
    writer.close()


@st.composite
def two_levels(draw: st.DrawFn) -> tuple[list[Boundary], int]:
    """Two levels' traces, the upper one slower: their values change kind part-way, as real traces may."""
    lower = draw(value_lists())
    period = draw(st.integers(1, 4))
    upper = draw(st.lists(values, min_size=1, max_size=max(1, len(lower) // period)))
    bs = [
        Boundary("body", "top", Trace(lower), Trace(list(reversed(lower)))),
        Boundary("top", "runner", Trace(upper, period=period), None),
    ]
    return bs, max(len(lower), (len(upper) - 1) * period + 1)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(two_levels(), st.integers(1, 500))
def test_a_streamed_csv_equals_the_whole_table(tmp_path_factory, levels, size):
    """Written a chunk at a time, the CSV file is byte for byte the one written at once, late columns too."""
    boundaries, last = levels
    folder = tmp_path_factory.mktemp("stream")
    streamed(folder / "t.csv", boundaries, last, size)
    assert (folder / "t.csv").read_bytes() == reference_csv(reference_columns(boundaries, last))
    assert [p.name for p in folder.iterdir()] == ["t.csv"]  # no part left behind


def arrow_or_error(columns: dict[str, list[Any]]) -> Any:
    try:
        return pa.table(columns)
    except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError):
        return None


# A column of floats whose later chunk holds only a boolean: Arrow makes the whole column doubles.
BOOL_AFTER_FLOAT = (
    [
        Boundary("body", "top", Trace([None, None]), Trace([None, None])),
        Boundary("top", "runner", Trace([Box(x=[None, 0.0], tag="t"), Box(x=[None, False], tag="t")]), None),
    ],
    2,
)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(two_levels(), st.integers(1, 500))
@example(BOOL_AFTER_FLOAT, 1)
def test_a_streamed_parquet_file_equals_the_whole_table(tmp_path_factory, levels, size):
    """Written a chunk at a time, the Parquet file holds the table Arrow makes of the whole run, types too."""
    boundaries, last = levels
    folder = tmp_path_factory.mktemp("stream")
    whole = arrow_or_error(reference_columns(boundaries, last))
    if whole is None:  # a column that fits no one Arrow type: one clear error instead
        with pytest.raises(SituatedError, match="does not fit one Parquet type"):
            streamed(folder / "t.parquet", boundaries, last, size)
        return
    streamed(folder / "t.parquet", boundaries, last, size)
    got = pq.read_table(folder / "t.parquet")
    assert got.schema == whole.schema
    assert same(got.to_pydict(), whole.to_pydict())  # nan equals nan here, as it does not in Arrow
    assert [p.name for p in folder.iterdir()] == ["t.parquet"]


def test_pandas_reads_a_streamed_file_as_the_whole_table(tmp_path):
    """A file written in several chunks, with a column empty in the first, reads back whole in pandas."""
    lower = [Pair(float(i), None if i < 700 else f"n{i % 3}") for i in range(2000)]
    b = [Boundary("body", "runner", Trace(lower), None)]
    for name in ("t.parquet", "t.csv"):
        streamed(tmp_path / name, b, 2000, 300)
        write_table(tmp_path / f"whole.{name}", table_columns(b, 2000))
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "t.parquet"),
        pd.read_parquet(tmp_path / "whole.t.parquet"),
    )
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "t.csv"), pd.read_csv(tmp_path / "whole.t.csv"))
    df = pd.read_parquet(tmp_path / "t.parquet")
    assert df["body.percept.b"].isna().sum() == 700
    assert list(df.columns) == ["tick", "body.percept.a", "body.percept.b"]


def test_a_run_with_no_ticks_writes_just_the_header(tmp_path):
    """A writer closed before any tick writes a table with no rows."""
    for name in ("t.csv", "t.parquet"):
        TableWriter(tmp_path / name).close()
    assert (tmp_path / "t.csv").read_bytes() == b"tick\r\n"
    assert pd.read_parquet(tmp_path / "t.parquet").empty


def test_a_failed_run_leaves_the_file_as_it_was(tmp_path):
    """record_table writes the file whole or not at all: a run that raises leaves no file and no part."""
    path = tmp_path / "t.csv"
    path.write_text("keep me\n")
    lower = [Pair(float(i), None if i < 700 else "x") for i in range(2000)]
    chunks = chunks_of([Boundary("body", "runner", Trace(lower), None)], 2000, 300)

    def run(writer: TableWriter) -> None:
        for ticks, chunk in chunks:
            writer.record(ticks, chunk)
        raise RuntimeError("the run failed")

    with pytest.raises(RuntimeError):
        record_table(path, run)
    assert path.read_text() == "keep me\n"
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]


def test_record_table_returns_what_the_run_returns(tmp_path):
    """record_table hands back the run's result and leaves the finished file."""
    b = (Boundary("body", "runner", Trace([1, 2, 3]), None),)
    assert record_table(tmp_path / "t.csv", lambda w: w.record(range(1, 4), b) or "done") == "done"
    assert pd.read_csv(tmp_path / "t.csv")["body.percept"].tolist() == [1, 2, 3]


def test_nan_and_signed_zero_survive(tmp_path):
    """Floats are written exactly: -0.0 stays negative and nan stays nan, in both formats."""
    data = [0.0, -0.0, math.nan, math.inf, 1e-300, 0.1] * 100
    b = [Boundary("body", "runner", Trace(data), None)]
    for name in ("t.csv", "t.parquet"):
        streamed(tmp_path / name, b, len(data), 7)
    assert (tmp_path / "t.csv").read_bytes() == reference_csv(reference_columns(b, len(data)))
    got = pq.read_table(tmp_path / "t.parquet").column("body.percept").to_pylist()
    assert list(map(repr, got)) == list(map(repr, data))


# Belief states: a sequence is one text column, a mapping (a rule layer's fluents) a column per key.

names = st.text(alphabet="abo19", min_size=1, max_size=4)
belief_values = st.recursive(
    leaves | st.lists(names, max_size=5).map(tuple),
    lambda inner: (
        st.builds(Pair, inner, inner)
        | st.builds(Box, inner)
        | st.dictionaries(st.sampled_from(["to_do", "goal", "x"]), inner, max_size=3)
        | st.lists(inner, max_size=3)
    ),
    max_leaves=5,
)


@st.composite
def belief_levels(draw: st.DrawFn) -> tuple[list[Boundary], int]:
    """A body and a layer whose belief states (of any shape, a plan's names among them) run at its period."""
    lower = draw(value_lists())
    period = draw(st.integers(1, 4))
    n = max(1, len(lower) // period)
    pool = draw(st.lists(belief_values, min_size=1, max_size=3))
    if draw(st.booleans()):
        states = draw(st.lists(belief_values, min_size=1, max_size=n))
    else:  # a few states held for many ticks, as a plan is between arrivals
        states = [pool[i * len(pool) // n] for i in range(n)]
    bs = [
        Boundary("body", "top", Trace(lower), Trace(list(reversed(lower)))),
        Boundary("top", "runner", Trace(states, period=period), None, Trace(states, period=period)),
    ]
    return bs, max(len(lower), (len(states) - 1) * period + 1)


def test_a_belief_state_flattens_to_few_columns():
    """A plan of any length is one column of names joined by a space; a mapping is a column per key."""
    plan = tuple(f"l{i}" for i in range(3000))
    assert flatten(Pair(plan, None), "top.belief", belief=True) == {
        "top.belief.a": " ".join(plan),
        "top.belief.b": None,
    }
    assert flatten({"to_do": "[a]", "goal": "o1"}, "top.belief", belief=True) == {
        "top.belief.to_do": "[a]",
        "top.belief.goal": "o1",
    }
    assert flatten((), "x", belief=True) == {"x": ""}
    assert flatten(plan[:2], "x") == {"x.0": "l0", "x.1": "l1"}  # percepts and commands as before


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(belief_levels())
def test_belief_columns_are_flatten_applied_to_every_state(levels):
    """The belief columns are each state flattened as a belief and collected by name, after the rest."""
    boundaries, last = levels
    got = table_columns(boundaries, last)
    assert same(got, reference_columns(boundaries, last))
    beliefs = [n for n in got if n.startswith("top.belief")]
    assert list(got)[len(got) - len(beliefs) :] == beliefs


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(belief_levels(), st.integers(1, 500))
def test_streamed_belief_columns_equal_the_whole_table(tmp_path_factory, levels, size):
    """Written a chunk at a time, a table with belief states is the one written at once, in both formats."""
    boundaries, last = levels
    folder = tmp_path_factory.mktemp("stream")
    streamed(folder / "t.csv", boundaries, last, size)
    assert (folder / "t.csv").read_bytes() == reference_csv(reference_columns(boundaries, last))
    whole = arrow_or_error(reference_columns(boundaries, last))
    if whole is not None:
        streamed(folder / "t.parquet", boundaries, last, size)
        assert same(pq.read_table(folder / "t.parquet").to_pydict(), whole.to_pydict())
