"""Values flattened into columns a field at a time: what :func:`situated.tables.flatten` does to each value.

A table of a run's traces has a column per scalar field of every percept and
command. Flattening each value with a Python call costs more than the
simulation spends on a tick; this module takes a whole trace apart a field at
a time with C-level passes (``zip``, ``map``), and takes apart a few objects
that recur (constants, a goal held for a leg) once each.

Belief states (``belief=True``) are flattened so that their columns stay few
and fixed however long a plan grows: a sequence is one text column (its
items' ``str`` joined by a space), and a mapping (a rule layer's fluents) a
column per key.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from enum import Enum
from itertools import accumulate, chain, compress, count, islice, repeat
from operator import attrgetter, is_not, itemgetter, sub
from typing import Any

__all__ = ["SCALARS", "Cells", "Column", "Gathered", "Runs", "columns_of", "plain", "sequence_text"]

SCALARS = (bool, int, float, str, type(None))
_SCALAR_TYPES = frozenset(SCALARS)


class Runs:
    """How the rows of a column repeat a few distinct objects, the k-th of which has the cells at k.

    Either in runs (``lengths[k]`` rows of object k, in order), or by
    position (row i holds object ``positions[i]``).
    """

    __slots__ = ("_indices", "lengths", "positions")

    def __init__(self, *, lengths: list[int] | None = None, positions: list[int] | None = None) -> None:
        self.lengths, self.positions = lengths, positions
        self._indices: Any = None

    def expand(self, cells: Sequence[Any]) -> Sequence[Any]:
        """A cell per row from a cell per object, in one C-level pass."""
        if self.lengths is not None:
            return list(chain.from_iterable(map(repeat, cells, self.lengths)))
        assert self.positions is not None  # noqa: S101 - one of the two is always given
        if len(self.positions) == 1:
            return [cells[self.positions[0]]]
        gathered: Sequence[Any] = itemgetter(*self.positions)(cells)
        return gathered

    def take(self, pa: Any, cells: Any) -> Any:
        """An Arrow array of a cell per row from an Arrow array of a cell per object."""
        if self._indices is None:
            if self.lengths is not None:
                ends = pa.array(accumulate(self.lengths), pa.int32())
                objects = pa.array(range(len(self.lengths)), pa.int32())
                self._indices = pa.compute.run_end_decode(pa.RunEndEncodedArray.from_arrays(ends, objects))
            else:
                self._indices = pa.array(self.positions, pa.int32())
        return cells.take(self._indices)


class Gathered:
    """A column of a few distinct cells, one per object, and how its rows repeat them.

    Kept this way until written, a column of constants is converted a
    distinct cell at a time, and copied out once.
    """

    __slots__ = ("cells", "runs")

    def __init__(self, cells: Sequence[Any], runs: Runs) -> None:
        self.cells, self.runs = cells, runs


# The cells of a column: a sequence, one per value (None where a value lacks the column), or gathered.
Cells = Sequence[Any] | Gathered
# A column being built: the index of the first value that has it, where it sits inside that value
# (field positions, outermost first), its cells, and the types of its cells when they are known.
Column = tuple[int, tuple[int, ...], Cells, frozenset[type] | None]


def plain(cells: Cells) -> Sequence[Any]:
    return cells.runs.expand(cells.cells) if isinstance(cells, Gathered) else cells


def _ordered(columns: dict[str, Column]) -> dict[str, Column]:
    # flatten() names a value's columns depth first, and a table lists columns in the order
    # they first appear: sorting by (first value, position inside it) gives exactly that order.
    return dict(sorted(columns.items(), key=lambda item: (item[1][0], item[1][1])))


#: How many values :func:`columns_of` looks at to guess whether a column repeats a few objects.
_SAMPLE = 256


def sequence_text(items: Iterable[object]) -> str:
    """A sequence in a belief state as one cell: its items' ``str`` joined by a space."""
    return " ".join(map(str, items))


def columns_of(values: Sequence[Any], prefix: str, *, belief: bool = False) -> dict[str, Column]:
    """``flatten`` applied to every value, as columns: a whole field at a time, not a value at a time.

    The result equals flattening each value and collecting the cells by
    name (the tests check this), at the cost of a few C-level passes
    (``zip``, ``map``) per field instead of a Python call per value.
    ``belief`` flattens belief states (see the module's docstring).
    """
    sample = values[:_SAMPLE]
    if set(map(type, sample)) <= _SCALAR_TYPES:
        types = frozenset(map(type, values))
        if types <= _SCALAR_TYPES:
            return {prefix: (0, (), values, types)}
        return _each(values, prefix, types, belief=belief)
    if len(values) > _SAMPLE:
        runs = 1 + sum(map(is_not, sample[1:], sample[:-1]))
        if runs * 4 <= _SAMPLE or len(set(map(id, sample))) * 4 <= _SAMPLE:
            return _shared(values, prefix, belief=belief)
    return _each(values, prefix, belief=belief)


def _shared(values: Sequence[Any], prefix: str, *, belief: bool = False) -> dict[str, Column]:
    """Columns of values that are a few objects over and over (constants, a goal held for a leg).

    Each object is taken apart once, and its cells copied to the rows where
    it recurs. Objects are told apart by identity (``values`` keeps them all
    alive, so no two share an id): runs of one object, or else a few objects
    in any order.
    """
    n = len(values)
    changes = list(compress(count(1), map(is_not, islice(values, 1, None), values)))
    if (len(changes) + 1) * 4 <= n:
        starts = [0, *changes]
        objects = [values[i] for i in starts]
        runs = Runs(lengths=list(map(sub, [*changes, n], starts)))
        first_rows: Sequence[int] | _FirstRows = starts
    else:
        ids = list(map(id, values))
        distinct = dict(zip(ids, values, strict=True))
        if len(distinct) * 4 > n:
            return _each(values, prefix, belief=belief)
        objects = list(distinct.values())
        index = dict(zip(distinct, range(len(objects)), strict=True))
        positions = list(map(index.__getitem__, ids))
        runs = Runs(positions=positions)
        first_rows = _FirstRows(positions)
    return {
        name: (first_rows[first], path, Gathered(plain(cells), runs), types)
        for name, (first, path, cells, types) in _each(objects, prefix, belief=belief).items()
    }


class _FirstRows:
    """The first row of each object, looked up only for the objects a column first appears in."""

    __slots__ = ("positions",)

    def __init__(self, positions: list[int]) -> None:
        self.positions = positions

    def __getitem__(self, k: int) -> int:
        return self.positions.index(k)


def _each(
    values: Sequence[Any], prefix: str, types: frozenset[type] | None = None, *, belief: bool = False
) -> dict[str, Column]:
    if types is None:
        types = frozenset(map(type, values))
    if len(types) == 1:
        return _typed(next(iter(types)), values, prefix, belief=belief)
    if all(issubclass(t, SCALARS) for t in types):  # e.g. a name or None
        return {prefix: (0, (), values, types)}
    # Values of several kinds: build each kind's columns on its own values, then put them in place.
    where: dict[type, list[int]] = {}
    for i, t in enumerate(map(type, values)):
        where.setdefault(t, []).append(i)
    out: dict[str, list[Any]] = {}
    for t, positions in where.items():
        typed = _typed(t, [values[i] for i in positions], prefix, belief=belief)
        for name, (first, path, cells, _) in typed.items():
            column = out.get(name)
            if column is None:
                column = out[name] = [positions[first], path, [None] * len(values)]
            elif positions[first] < column[0]:
                column[0], column[1] = positions[first], path
            full = column[2]
            for i, v in zip(positions, plain(cells), strict=True):
                full[i] = v
    return _ordered({name: (c[0], c[1], c[2], None) for name, c in out.items()})


def _nested(
    fields: Iterable[tuple[str, Sequence[Any]]], prefix: str, *, belief: bool = False
) -> dict[str, Column]:
    out: dict[str, Column] = {}
    for j, (name, cells) in enumerate(fields):
        columns = columns_of(cells, f"{prefix}.{name}", belief=belief)
        for sub_name, (first, path, col, types) in columns.items():
            out[sub_name] = (first, (j, *path), col, types)
    return _ordered(out)


def _typed(t: type, values: Sequence[Any], prefix: str, *, belief: bool = False) -> dict[str, Column]:  # noqa: PLR0911 - a return per kind
    """Columns for ``values``, all of type ``t``; the cases are flatten's, in its order."""
    if issubclass(t, SCALARS):
        return {prefix: (0, (), values, frozenset({t}))}
    if issubclass(t, Enum):
        return columns_of([m.value for m in values], prefix, belief=belief)
    if dataclasses.is_dataclass(t):
        names = [f.name for f in dataclasses.fields(t)]
        return _nested(((name, list(map(attrgetter(name), values))) for name in names), prefix, belief=belief)
    fields = getattr(t, "_fields", None)
    if issubclass(t, tuple) and fields is not None:
        return _nested(zip(fields, _unzip(values, len(fields)), strict=True), prefix, belief=belief)
    if belief and issubclass(t, Mapping):
        return _keyed(values, prefix)
    if belief and issubclass(t, tuple | list):
        return {prefix: (0, (), list(map(sequence_text, values)), frozenset({str}))}
    if issubclass(t, tuple | list):
        return _indexed(values, prefix)
    return {prefix: (0, (), list(map(repr, values)), frozenset({str}))}


def _keyed(values: Sequence[Mapping[Any, Any]], prefix: str) -> dict[str, Column]:
    """A column per key of mappings (a rule layer's fluents); a key a mapping lacks is an empty cell."""
    shapes = list(map(tuple, values))
    if not shapes or shapes.count(shapes[0]) == len(shapes):  # the same keys in every one, as a dataclass
        keys = shapes[0] if shapes else ()
        return _nested(((str(k), [v[k] for v in values]) for k in keys), prefix, belief=True)
    out: dict[str, Column] = {}
    for k in dict.fromkeys(chain.from_iterable(shapes)):
        positions = [i for i, v in enumerate(values) if k in v]
        column = columns_of([values[i][k] for i in positions], f"{prefix}.{k}", belief=True)
        for name, (first, path, cells, _) in column.items():
            full: list[Any] = [None] * len(values)
            for i, v in zip(positions, plain(cells), strict=True):
                full[i] = v
            row = positions[first]  # the column sits where its key does in the first mapping that has it
            out[name] = (row, (shapes[row].index(k), *path), full, None)
    return _ordered(out)


def _unzip(rows: Sequence[Sequence[Any]], width: int) -> list[Sequence[Any]]:
    """The columns of ``rows``, which all have ``width`` items."""
    columns: list[Sequence[Any]] = list(zip(*rows))  # noqa: B905 - the rows' lengths were checked
    return columns or [[] for _ in range(width)]


def _indexed(values: Sequence[Sequence[Any]], prefix: str) -> dict[str, Column]:
    lengths = set(map(len, values))
    if len(lengths) == 1:
        width = lengths.pop()
        return _nested(((str(j), col) for j, col in enumerate(_unzip(values, width))), prefix)
    # Lists of different lengths: element j is a column of the values long enough to have one.
    out: dict[str, Column] = {}
    for j in range(max(lengths)):
        positions = [i for i, v in enumerate(values) if len(v) > j]
        column = columns_of([values[i][j] for i in positions], f"{prefix}.{j}")
        for name, (first, path, cells, _) in column.items():
            full: list[Any] = [None] * len(values)
            for i, v in zip(positions, plain(cells), strict=True):
                full[i] = v
            out[name] = (positions[first], (j, *path), full, None)
    return _ordered(out)
