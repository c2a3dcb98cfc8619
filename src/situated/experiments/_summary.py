"""The experiments' printed tables: shares that add up to 100%, and "—" where there is no value."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence

from ._episodes import Ending

__all__ = ["MISSING", "MISSING_NOTE", "endings_present", "number", "percentages", "share_cells", "text_table"]

#: How a value that does not exist (a mean over no runs) is printed, as in the docs' tables.
MISSING = "—"
MISSING_NOTE = f"{MISSING}: none completed"


def percentages(counts: Sequence[int]) -> list[int]:
    """Whole percentages of ``counts`` that add up to exactly 100 (none at all: all 0).

    Each is its exact share rounded down, and the points still missing go to
    the largest remainders (the largest remainder method), so none is more
    than one point from its exact share.
    """
    total = sum(counts)
    if total == 0:
        return [0] * len(counts)
    shares = [100 * c // total for c in counts]
    # Integer remainders: the order is exact, with ties going to the earlier column.
    order = sorted(range(len(counts)), key=lambda i: (-(100 * counts[i] % total), i))
    for i in order[: 100 - sum(shares)]:
        shares[i] += 1
    return shares


def share_cells(endings: Iterable[str], columns: Sequence[Ending]) -> list[str]:
    """The share of each of ``columns`` among ``endings`` (``Ending`` values), as "NN%"."""
    counts = Counter(endings)
    if not counts:
        return [MISSING] * len(columns)
    unknown = set(counts) - {c.value for c in columns}
    if unknown:  # a share left out would make the others not add up
        msg = f"endings {sorted(unknown)} have no column"
        raise ValueError(msg)
    return [f"{p}%" for p in percentages([counts[c.value] for c in columns])]


def endings_present(endings: Iterable[str]) -> list[Ending]:
    """The endings that occur, in the order of :class:`Ending`, always with ``done`` first."""
    seen = set(endings)
    return [e for e in Ending if e is Ending.DONE or e.value in seen]


def number(value: float, spec: str) -> str:
    """``value`` formatted with ``spec``, or :data:`MISSING` when it is NaN (a mean over nothing)."""
    return MISSING if math.isnan(value) else format(value, spec)


def text_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """Lines of a plain-text table: the first column aligned left, the others right."""
    body = [list(r) for r in rows]
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *body, strict=True)]

    def line(cells: Sequence[str]) -> str:
        first, *rest = cells
        parts = [first.ljust(widths[0]), *(c.rjust(w) for c, w in zip(rest, widths[1:], strict=True))]
        return "  ".join(parts).rstrip()

    return [line(header), *(line(r) for r in body)]
