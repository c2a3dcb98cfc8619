"""Traces as tables: one row per base tick, one column per field at every boundary.

Column names are ``<level>.percept.<field>`` for what a level reported up and
``<level>.command[.<field>]`` for what it was told. A layer that runs every
fifth tick has values in every fifth row and empty cells in between. The files
open directly with ``pandas.read_csv`` or ``pandas.read_parquet``.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Iterable, Sequence
from enum import Enum
from pathlib import Path

from situated._files import atomic_write
from situated.errors import SituatedError
from situated.runner import Boundary

__all__ = ["Scalar", "flatten", "table_columns", "write_table"]

Scalar = bool | int | float | str | None


def flatten(value: object, prefix: str) -> dict[str, Scalar]:
    """Flatten a percept or command into named scalar columns under ``prefix``."""
    if value is None or isinstance(value, bool | int | float | str):
        return {prefix: value}
    if isinstance(value, Enum):
        return flatten(value.value, prefix)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Scalar] = {}
        for f in dataclasses.fields(value):
            out.update(flatten(getattr(value, f.name), f"{prefix}.{f.name}"))
        return out
    fields = getattr(value, "_fields", None)  # NamedTuple
    if isinstance(value, tuple) and fields is not None:
        out = {}
        for name, v in zip(fields, value, strict=True):
            out.update(flatten(v, f"{prefix}.{name}"))
        return out
    if isinstance(value, tuple | list):
        out = {}
        for i, v in enumerate(value):
            out.update(flatten(v, f"{prefix}.{i}"))
        return out
    return {prefix: repr(value)}


def table_columns(boundaries: Sequence[Boundary], last_tick: int) -> dict[str, list[Scalar]]:
    """The traces at ``boundaries`` as columns of equal length, one row per tick 1..last_tick."""
    columns: dict[str, list[Scalar]] = {"tick": list(range(1, last_tick + 1))}
    rows = last_tick
    for b in boundaries:
        traces = [("percept", b.percepts)]
        if b.commands is not None:
            traces.append(("command", b.commands))
        for kind, trace in traces:
            prefix = f"{b.lower}.{kind}"
            for tick, value in trace.items():
                if not 1 <= tick <= rows:
                    continue
                for name, v in flatten(value, prefix).items():
                    col = columns.get(name)
                    if col is None:
                        col = columns[name] = [None] * rows
                    col[tick - 1] = v
    return columns


def write_table(path: Path, columns: dict[str, list[Scalar]]) -> None:
    """Write ``columns`` as CSV, or as Parquet when ``path`` ends in ``.parquet``."""
    if path.suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise SituatedError(
                f"{path}: writing Parquet needs pyarrow: pip install 'situated[parquet]'"
            ) from None
        table = pa.table(columns)
        atomic_write(path, lambda tmp: pq.write_table(table, tmp))
        return
    names = list(columns)
    rows: Iterable[Sequence[Scalar]] = zip(*(columns[n] for n in names), strict=True)

    def write_csv(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            w.writerows(rows)

    atomic_write(path, write_csv)
