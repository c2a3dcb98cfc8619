"""Traces as tables: one row per base tick, one column per field at every boundary.

Column names are ``<level>.percept.<field>`` for what a level reported up,
``<level>.command[.<field>]`` for what it was told, and, from a runner that
traces beliefs, ``<layer>.belief.<field>`` for a layer's belief state after
its tick, after all the others. A layer that runs every fifth tick has values
in every fifth row and empty cells in between. The files open directly with
``pandas.read_csv`` or ``pandas.read_parquet``.

A belief state's columns stay few and fixed however long the run: a plan's
``to_do`` of any length is one text column (its names joined by a space), and
a rule layer's fluents are a column each, holding the text of the latest value.

:class:`TableWriter` writes the table while the run makes it: the runner hands
it the traces a chunk of ticks at a time (see :class:`situated.Runner`'s
``recorders``), and each chunk becomes a block of CSV rows or a Parquet row
group, so a run of any length writes its trace in bounded memory.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import gc
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from enum import Enum
from pathlib import Path
from typing import Any, Final, Literal, TypeVar

from situated._columns import Column, Gathered, columns_of, plain, sequence_text
from situated._files import atomic_write
from situated.errors import SituatedError
from situated.runner import Boundary
from situated.trace import Trace

__all__ = [
    "Scalar",
    "TableWriter",
    "csv_cell",
    "csv_texts",
    "flatten",
    "record_table",
    "table_columns",
    "write_table",
]

Scalar = bool | int | float | str | None
Format = Literal["csv", "parquet"]

#: The fewest rows in a Parquet row group the writer makes (but the last): a runner hands
#: over a few thousand ticks at a time, and readers like row groups much larger.
ROW_GROUP: Final = 1 << 16
#: ... or fewer, once the chunks waiting hold this many bytes: rows with long text (a belief
#: state's plan of thousands of names) would otherwise hold gigabytes until a row group is full.
ROW_GROUP_BYTES: Final = 1 << 26
T = TypeVar("T")


def flatten(value: object, prefix: str, *, belief: bool = False) -> dict[str, Scalar]:  # noqa: C901, PLR0911 - a case per kind
    """Flatten a percept or command into named scalar columns under ``prefix``.

    With ``belief``, a belief state: a sequence is one text column (its items'
    ``str`` joined by a space) and a mapping a column per key.
    """
    if value is None or isinstance(value, bool | int | float | str):
        return {prefix: value}
    if isinstance(value, Enum):
        return flatten(value.value, prefix, belief=belief)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Scalar] = {}
        for f in dataclasses.fields(value):
            out.update(flatten(getattr(value, f.name), f"{prefix}.{f.name}", belief=belief))
        return out
    fields = getattr(value, "_fields", None)  # NamedTuple
    if isinstance(value, tuple) and fields is not None:
        out = {}
        for name, v in zip(fields, value, strict=True):
            out.update(flatten(v, f"{prefix}.{name}", belief=belief))
        return out
    if belief and isinstance(value, Mapping):
        out = {}
        for key, v in value.items():
            out.update(flatten(v, f"{prefix}.{key}", belief=belief))
        return out
    if belief and isinstance(value, tuple | list):
        return {prefix: sequence_text(value)}
    if isinstance(value, tuple | list):
        out = {}
        for i, v in enumerate(value):
            out.update(flatten(v, f"{prefix}.{i}"))
        return out
    return {prefix: repr(value)}


@dataclasses.dataclass(frozen=True, slots=True)
class _TraceRows:
    """One trace's columns over a range of rows: ``count`` values, every ``period`` rows from ``offset``."""

    columns: dict[str, Column]
    count: int
    offset: int
    period: int
    rows: int

    def spread(self, cells: Sequence[Any], fill: object) -> Sequence[Any]:
        """A cell per row from a cell per value; rows without a value hold ``fill``."""
        if self.period == 1 and self.offset == 0 and self.count == self.rows:
            return cells
        out = [fill] * self.rows
        out[self.offset : self.offset + self.count * self.period : self.period] = cells
        return out

    def take(self, pa: Any, cells: Any) -> Any:
        """An Arrow array with a cell per row from one with a cell per value (null without a value)."""
        if self.period == 1 and self.offset == 0 and self.count == self.rows:
            return cells
        indices: list[int | None] = [None] * self.rows
        indices[self.offset : self.offset + self.count * self.period : self.period] = range(self.count)
        return cells.take(pa.array(indices, pa.int32()))


def _traces(boundaries: Sequence[Boundary]) -> Iterator[tuple[str, str, Trace[Any]]]:
    """Each trace's level, kind and trace, in the table's order: belief states after the rest.

    So a trace from a runner that traces no beliefs has the same columns, in the same order.
    """
    for b in boundaries:
        yield b.lower, "percept", b.percepts
        if b.commands is not None:
            yield b.lower, "command", b.commands
    for b in boundaries:
        if b.beliefs is not None:
            yield b.lower, "belief", b.beliefs


def _trace_rows(boundaries: Sequence[Boundary], first_tick: int, last_tick: int) -> list[_TraceRows]:
    """Each trace's columns over the rows for ticks ``first_tick..last_tick``, trace by trace."""
    rows = max(0, last_tick - first_tick + 1)
    out: list[_TraceRows] = []
    for lower, kind, trace in _traces(boundaries):
        start, period = trace.start, trace.period
        # The values at ticks in range are data[lo:hi]; value k sits in row start + k * period - first.
        lo = max(0, -((start - first_tick) // period))
        hi = min(len(trace.data), (last_tick - start) // period + 1)
        if lo >= hi:
            out.append(_TraceRows({}, 0, 0, period, rows))
            continue
        columns = columns_of(trace.data[lo:hi], f"{lower}.{kind}", belief=kind == "belief")
        out.append(_TraceRows(columns, hi - lo, start + lo * period - first_tick, period, rows))
    return out


def table_columns(
    boundaries: Sequence[Boundary], last_tick: int, *, first_tick: int = 1
) -> dict[str, list[Scalar]]:
    """The traces at ``boundaries`` as columns of equal length, one row per tick ``first_tick..last_tick``."""
    return _table_columns_of(_trace_rows(boundaries, first_tick, last_tick), range(first_tick, last_tick + 1))


def _table_columns_of(traces: list[_TraceRows], ticks: range) -> dict[str, list[Scalar]]:
    """The columns of ``traces`` over the rows for ``ticks``, as :func:`table_columns` gives them."""
    columns: dict[str, list[Scalar]] = {"tick": list(ticks)}
    for trace in traces:
        for name, (_, _, cells, _) in trace.columns.items():
            spread = list(trace.spread(plain(cells), None))
            column = columns.get(name)
            if column is None:
                columns[name] = spread
            else:  # two levels with one name: the later one's values win, as rows are filled in order
                for i, v in enumerate(spread):
                    if v is not None:
                        column[i] = v
    return columns


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector while a chunk is converted.

    Converting makes many containers and no cycles; the collector's passes,
    triggered by the allocations, would walk the chunk's values again and
    again and double the cost.
    """
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


def _format_of(path: Path) -> Format:
    return "parquet" if path.suffix == ".parquet" else "csv"


def _pyarrow(path: Path) -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.compute
        import pyarrow.parquet as pq
    except ImportError:
        raise SituatedError(
            f"{path}: writing Parquet needs pyarrow: pip install 'situated[parquet]'"
        ) from None
    return pa, pq


def _arrow_table(pa: Any, path: Path, columns: Mapping[str, Sequence[Any]]) -> Any:
    try:
        return pa.table(columns)
    except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError) as err:
        raise SituatedError(f"{path}: a trace column does not fit one Parquet type: {err}") from None


_NONE = type(None)
_NEEDS_QUOTES = (",", '"', "\r", "\n")
#: How :mod:`csv`'s writer writes values of these types: ``repr`` for floats, ``str`` for the rest.
_FORMAT: dict[type, Callable[[Any], str]] = {float: float.__repr__, int: int.__repr__, bool: bool.__repr__}


def csv_cell(value: Scalar) -> str:
    """A value as a trace's CSV holds it (before quoting): a float's ``repr``, others' ``str``, None empty."""
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    return repr(value) if isinstance(value, float) else str(value)


def csv_texts(column: Sequence[Any]) -> list[str]:
    """A column's cells as a trace's CSV holds them, unquoted (as :mod:`csv`'s reader gives them back)."""
    types = set(map(type, column))
    if len(types) == 1:
        t = types.pop()
        if t in _FORMAT:
            return list(map(_FORMAT[t], column))
        if t is str:
            return list(column)
    return list(map(csv_cell, column))


def _quoted(cell: str) -> str:
    if any(c in cell for c in _NEEDS_QUOTES):
        return '"' + cell.replace('"', '""') + '"'
    return cell


def _csv_cells(column: Sequence[Any], types: frozenset[type] | None = None) -> Sequence[str]:
    """A column of scalars as CSV cells, exactly as :mod:`csv`'s default writer writes them.

    That writer formats each cell with a Python call, which costs more than
    the simulation spends on a tick: this formats a column of one type with
    one C-level ``map``, and quotes only in columns that have a character
    that needs it.
    """
    if types is None:
        types = frozenset(map(type, column))
    if len(types) == 1:
        t = next(iter(types))
        if t in _FORMAT:
            return list(map(_FORMAT[t], column))
        if t is _NONE:
            return [""] * len(column)
    cells: Sequence[str] = column if types == {str} else list(map(csv_cell, column))
    if types - _FORMAT.keys() - {_NONE}:  # strings, or reprs, may need quotes
        joined = "".join(cells)
        if any(c in joined for c in _NEEDS_QUOTES):
            cells = list(map(_quoted, cells))
    return cells


def _csv_column(column: Column) -> Sequence[str]:
    """A column's CSV cells, a cell per value."""
    _, _, cells, types = column
    if isinstance(cells, Gathered):
        return cells.runs.expand(_csv_cells(cells.cells, types))
    return _csv_cells(cells, types)


def _csv_trace(trace: _TraceRows, names: list[str]) -> Sequence[str]:
    """A trace's part of each CSV row: its cells for ``names`` joined, a string per row.

    Joined a trace at a time, rows join a few strings instead of a cell per
    column; a trace of a few objects over and over joins each object's
    cells once.
    """
    gathered = [trace.columns.get(name) for name in names]
    runs = {id(c[2].runs): c[2].runs for c in gathered if c is not None and isinstance(c[2], Gathered)}
    if len(runs) == 1 and all(c is None or isinstance(c[2], Gathered) for c in gathered):
        (shared,) = runs.values()
        objects = len(next(c[2].cells for c in gathered if c is not None and isinstance(c[2], Gathered)))
        parts = [
            [""] * objects if c is None or not isinstance(c[2], Gathered) else _csv_cells(c[2].cells, c[3])
            for c in gathered
        ]
        joined = shared.expand(list(map(",".join, zip(*parts, strict=True))))
    else:
        columns = [[""] * trace.count if c is None else _csv_column(c) for c in gathered]
        joined = columns[0] if len(columns) == 1 else list(map(",".join, zip(*columns, strict=True)))
    return trace.spread(joined, "," * (len(names) - 1))


def _csv_block(columns: Iterable[Sequence[str]]) -> str:
    """Rows of CSV for columns of cells, as ``csv.writer(...).writerows`` would write them."""
    rows = zip(*columns)  # noqa: B905 - the columns have one length
    return "\r\n".join(map(",".join, rows)) + "\r\n"


def _write_csv(tmp: Path, columns: Mapping[str, Sequence[Any]]) -> None:
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerow(list(columns))
        if columns and len(next(iter(columns.values()))):
            fh.write(_csv_block(map(_csv_cells, columns.values())))


def write_table(path: Path, columns: dict[str, list[Scalar]]) -> None:
    """Write ``columns`` as CSV, or as Parquet when ``path`` ends in ``.parquet``."""
    if _format_of(path) == "parquet":
        pa, pq = _pyarrow(path)
        table = _arrow_table(pa, path, columns)
        atomic_write(path, lambda tmp: pq.write_table(table, tmp))
        return
    atomic_write(path, lambda tmp: _write_csv(tmp, columns))


def _arrow_array(pa: Any, cells: Sequence[Any], like: Any) -> Any:
    """``cells`` as Arrow, as inferring the whole column would make them.

    Inference takes a column's first value's type: after floats, whole numbers
    and booleans become floats (``[0.0, False]`` is a column of doubles), so a
    chunk of a column already of doubles is converted to doubles when it can be.
    """
    if like is not None and like == pa.float64():
        try:
            return pa.array(cells, type=like)
        except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError):
            pass
    return pa.array(cells)


def _arrow_column(pa: Any, column: Column, like: Any = None) -> Any:
    """A column as an Arrow array, a cell per value; a gathered one is converted an object at a time."""
    cells = column[2]
    if isinstance(cells, Gathered):
        return cells.runs.take(pa, _arrow_array(pa, cells.cells, like))
    return _arrow_array(pa, cells, like)


class TableWriter:
    """A recorder for :class:`situated.Runner` that writes the traces as a table while the run goes on.

    Each chunk of ticks the runner hands over becomes a block of CSV rows or a
    Parquet row group, so memory stays bounded however long the run. The file
    holds the same table as :func:`table_columns` would for the whole run.
    Call :meth:`close` after the run; use :func:`record_table` to get a file
    that is whole or absent.

    A column that first appears late in a run (a field that was ``None``
    until then, say, or a Parquet type that must widen) cannot join a file
    already begun: the writer then starts a new part beside ``path`` and
    joins the parts, a block at a time, when it closes.
    """

    def __init__(self, path: Path, file_format: Format | None = None) -> None:
        """Write to ``path`` (``file_format`` from its suffix unless given)."""
        self.path = path
        self.format: Format = file_format or _format_of(path)
        if self.format == "parquet":
            self._pa, self._pq = _pyarrow(path)
        self._groups: list[dict[str, None]] = []  # every column seen so far, trace by trace
        self._parts: list[Path] = []
        self._schema: Any = None  # the current part's columns (CSV) or Arrow schema (Parquet)
        self._out: Any = None  # the current part's open file (CSV) or ParquetWriter
        self._pending: list[Any] = []  # Arrow tables of chunks not yet written
        self._pending_rows = 0
        self._pending_bytes = 0
        self._closed = False
        #: Called when a Parquet file is finished: key-value metadata for its footer (a recording's).
        self.metadata: Callable[[], Mapping[bytes, bytes]] | None = None

    @property
    def columns(self) -> list[str]:
        """The table's column names so far, in order."""
        names: dict[str, None] = {"tick": None}
        for group in self._groups:
            names.update(group)
        return list(names)

    def record(self, ticks: range, boundaries: tuple[Boundary, ...], /) -> None:
        """Append the rows for ``ticks``, whose values ``boundaries`` hold (the runner's latest chunk)."""
        if not ticks:
            return
        with _collector_paused():
            traces = _trace_rows(boundaries, ticks[0], ticks[-1])
            while len(self._groups) < len(traces):
                self._groups.append({})
            for seen, trace in zip(self._groups, traces, strict=False):
                seen.update(dict.fromkeys(trace.columns))
            if self.format == "csv":
                self._record_csv(ticks, traces)
            else:
                self._record_parquet(ticks, traces)

    def _shared_names(self) -> bool:
        """Whether two traces have a column of the same name (two levels with one name)."""
        return sum(map(len, self._groups)) != len(self.columns) - 1

    def _new_part(self) -> Path:
        self._finish_part()
        if not self._parts:
            path = self.path
        else:
            fd, name = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part", dir=self.path.parent)
            os.close(fd)
            path = Path(name)
        self._parts.append(path)
        return path

    def _finish_part(self) -> None:
        if self._out is not None:
            if self.format == "parquet":
                self._write_pending()
                self._add_metadata(self._out)
            self._out.close()
            self._out = None

    def _record_csv(self, ticks: range, traces: list[_TraceRows]) -> None:
        names = self.columns
        if names != self._schema:
            self._schema = names
            self._out = self._new_part().open("w", newline="", encoding="utf-8")
            csv.writer(self._out).writerow(names)
        if self._shared_names():  # cell by cell, as table_columns merges them
            columns = _table_columns_of(traces, ticks)
            self._out.write(_csv_block([_csv_cells(columns.get(n) or [None] * len(ticks)) for n in names]))
            return
        parts: list[Sequence[str]] = [list(map(str, ticks))]
        for trace, seen in zip(traces, self._groups, strict=True):
            if seen:
                parts.append(_csv_trace(trace, list(seen)))
        self._out.write(_csv_block(parts))

    def _record_parquet(self, ticks: range, traces: list[_TraceRows]) -> None:
        pa = self._pa
        rows = len(ticks)
        schema = self._schema

        def like(name: str) -> Any:
            return schema.field(name).type if schema is not None and name in schema.names else None

        try:
            if self._shared_names():
                columns = _table_columns_of(traces, ticks)
                arrays = {name: _arrow_array(pa, cells, like(name)) for name, cells in columns.items()}
            else:
                arrays = {"tick": pa.array(ticks, pa.int64())}
                for trace in traces:
                    for name, column in trace.columns.items():
                        arrays[name] = trace.take(pa, _arrow_column(pa, column, like(name)))
        except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError) as err:
            raise SituatedError(f"{self.path}: a trace column does not fit one Parquet type: {err}") from None
        names = self.columns
        table = pa.Table.from_arrays([arrays.get(n, pa.nulls(rows)) for n in names], names=names)
        if schema is not None and table.schema.names == schema.names:
            # What inferring the type of the whole column would give: an empty chunk takes the
            # column's type, and whole numbers join a column of floats as floats.
            double, whole = pa.float64(), pa.int64()
            fits = [
                b.type == a.type or pa.types.is_null(b.type) or (a.type == double and b.type == whole)
                for a, b in zip(schema, table.schema, strict=True)
            ]
            if all(fits):
                self._buffer(table.cast(schema))
                return
        wide = self._widened(table.schema)
        path = self._new_part()
        self._schema = wide
        self._out = self._pq.ParquetWriter(path, wide)
        self._buffer(table.cast(wide))

    def _buffer(self, table: Any) -> None:
        """Write chunks a row group of :data:`ROW_GROUP` rows, or :data:`ROW_GROUP_BYTES`, at a time."""
        self._pending.append(table)
        self._pending_rows += table.num_rows
        self._pending_bytes += table.nbytes
        if self._pending_rows >= ROW_GROUP or self._pending_bytes >= ROW_GROUP_BYTES:
            self._write_pending()

    def _write_pending(self) -> None:
        if self._pending:
            self._out.write_table(self._pa.concat_tables(self._pending), row_group_size=self._pending_rows)
            self._pending.clear()
            self._pending_rows = 0
            self._pending_bytes = 0

    def _widened(self, schema: Any) -> Any:
        """The schema that both the parts so far and a chunk of ``schema`` fit, as pyarrow would infer it."""
        if self._schema is None:
            return schema
        pa = self._pa
        try:
            wide = pa.unify_schemas([self._schema, schema], promote_options="permissive")
        except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
            raise SituatedError(f"{self.path}: a trace column does not fit one Parquet type: {err}") from None
        return pa.schema([wide.field(name) for name in schema.names])

    def close(self) -> None:
        """Finish the file: join the parts if the columns changed during the run."""
        if self._closed:
            return
        self._closed = True
        self._finish_part()
        if not self._parts:  # no ticks ran: a table with no rows
            if self.format == "csv":
                _write_csv(self.path, {"tick": []})
            else:
                table = _arrow_table(self._pa, self.path, {"tick": []})
                with self._pq.ParquetWriter(self.path, table.schema) as w:
                    w.write_table(table)
                    self._add_metadata(w)
            return
        if len(self._parts) == 1:
            return
        try:
            joined = self._new_joined()
            (self._join_csv if self.format == "csv" else self._join_parquet)(joined)
            joined.replace(self.path)
        finally:
            self.discard()

    def _new_joined(self) -> Path:
        fd, name = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part", dir=self.path.parent)
        os.close(fd)
        self._parts.append(Path(name))
        return Path(name)

    def _join_csv(self, out: Path) -> None:
        names = self.columns
        with out.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            for part in self._parts[:-1]:
                with part.open(newline="", encoding="utf-8") as src:
                    r = csv.reader(src)
                    header = next(r)
                    where = [header.index(n) if n in header else None for n in names]
                    w.writerows([row[i] if i is not None else "" for i in where] for row in r)

    def _join_parquet(self, out: Path) -> None:
        pa, pq = self._pa, self._pq
        schema = self._schema  # the last part's schema is the widest
        with pq.ParquetWriter(out, schema) as w:
            for part in self._parts[:-1]:
                source = pq.ParquetFile(part)
                for i in range(source.num_row_groups):
                    group = source.read_row_group(i)
                    columns = [
                        group.column(f.name).cast(f.type)
                        if f.name in group.schema.names
                        else pa.nulls(group.num_rows, f.type)
                        for f in schema
                    ]
                    w.write_table(pa.Table.from_arrays(columns, schema=schema))
            self._add_metadata(w)

    def _add_metadata(self, writer: Any) -> None:
        if self.metadata is not None:
            writer.add_key_value_metadata(dict(self.metadata()))

    def discard(self) -> None:
        """Remove the extra parts (all but ``path`` itself); :meth:`close` calls it."""
        self._finish_part()
        for part in self._parts[1:]:
            with contextlib.suppress(FileNotFoundError):
                part.unlink()
        del self._parts[1:]


def record_table(path: Path, run: Callable[[TableWriter], T]) -> T:
    """Call ``run`` with a :class:`TableWriter` for ``path`` and return what it returns.

    ``run`` hands the writer to a runner as a recorder and runs it. The file
    is written whole or not at all: if ``run`` raises, ``path`` is left as it was.
    """
    file_format = _format_of(path)
    if file_format == "parquet":
        _pyarrow(path)  # before the run: a missing extra is an error at once, not after it

    results: list[T] = []

    def write(tmp: Path) -> None:
        writer = TableWriter(tmp, file_format)
        try:
            results.append(run(writer))
            writer.close()
        finally:
            writer.discard()

    atomic_write(path, write)
    return results[0]
