"""The "Simulation of the Robot" picture: walls, locations, and the path coloured by the whisker."""

from __future__ import annotations

from array import array
from collections.abc import Sequence
from itertools import compress, count
from operator import ne
from pathlib import Path
from typing import Any

from situated._files import atomic_write
from situated.delivery import BodyPercept
from situated.errors import SituatedError
from situated.runner import Boundary
from situated.world import World

__all__ = ["PathRecorder", "plot_path"]

WHISKER_OFF = "tab:blue"
WHISKER_ON = "tab:red"
#: Points closer than this fraction of the picture's extent are drawn as one: finer than a pixel
#: of the picture (about 900 across), and a path that goes round the same loop is drawn once.
_GRID_BITS = 12


class PathRecorder:
    """The robot's path, as a runner's recorder: what the plot needs, 16 bytes a tick.

    It keeps the body's positions as arrays of floats and the ticks at which
    the whisker changed, not the percepts.
    """

    def __init__(self, percepts: Sequence[BodyPercept] = ()) -> None:
        """Start empty, or with ``percepts`` (one per tick)."""
        self.xs = array("d")
        self.ys = array("d")
        self.changes = array("q")
        """The indices of the points whose whisker differs from the point before (off before the first)."""
        self._whisker = False
        self.add(percepts)

    def __len__(self) -> int:
        """The number of points."""
        return len(self.xs)

    def record(self, _ticks: range, boundaries: tuple[Boundary, ...], /) -> None:
        """Add the body's percepts from the runner's latest chunk."""
        self.add(boundaries[0].percepts.data)

    def add(self, percepts: Sequence[BodyPercept]) -> None:
        """Add points from ``percepts``."""
        if not percepts:
            return
        xs, ys, _, whiskers, _ = zip(*percepts, strict=True)
        base = len(self.xs)
        self.xs.extend(xs)
        self.ys.extend(ys)
        ws = (self._whisker, *whiskers)
        self.changes.extend(compress(count(base), map(ne, ws[1:], ws[:-1])))
        self._whisker = bool(whiskers[-1])


def _segments(world: World, path: PathRecorder) -> tuple[Any, Any, Any, Any]:
    """The path's points from the start, the segments to draw (each once, in order), and their whiskers.

    Segment k joins points k and k + 1.
    """
    import numpy as np

    xs = np.concatenate(([world.start.x], np.frombuffer(path.xs, dtype=float)))
    ys = np.concatenate(([world.start.y], np.frombuffer(path.ys, dtype=float)))
    on = np.zeros(len(xs), dtype=bool)  # point i + 1 ends segment i and colours it
    on[np.asarray(path.changes, dtype=np.int64) + 1] = True
    on = np.logical_xor.accumulate(on)[1:]
    lo = min(xs.min(), ys.min())
    size = max(xs.max(), ys.max()) - lo
    keep = np.arange(len(xs) - 1)
    if len(keep) > 1 and 0 < size < np.inf:
        # A long run retraces its path: a segment drawn twice in the same colour looks the same
        # drawn once. Each segment's ends, on a grid of 2**12 cells a side, and its colour make
        # one 53-bit key; the first segment with each key is drawn.
        cells = 1 << _GRID_BITS
        qx = np.rint((xs - lo) * (cells / size)).astype(np.int64)
        qy = np.rint((ys - lo) * (cells / size)).astype(np.int64)
        bits = _GRID_BITS + 1
        key = (qx[:-1] << bits | qy[:-1]) << bits | qx[1:]
        key = (key << bits | qy[1:]) << 1 | on
        _, keep = np.unique(key, return_index=True)
        keep.sort()
    return xs, ys, keep, on[keep]


def _polylines(world: World, path: PathRecorder) -> list[tuple[Any, Any, str]]:
    """The path as one line per colour, its pieces apart by NaN: the segments to draw, each once.

    Consecutive segments join into one piece, so a long path is a few long
    lines, which the renderer simplifies, not millions of segments.
    """
    import numpy as np

    xs, ys, keep, on = _segments(world, path)
    lines = []
    for colour, whisker in ((WHISKER_OFF, False), (WHISKER_ON, True)):
        drawn = keep[on == whisker]  # segment k joins points k and k + 1
        if not len(drawn):
            continue
        ends = np.flatnonzero(np.diff(drawn) != 1)  # the last segment of each piece but the last
        ends = np.append(ends, len(drawn) - 1)
        # Each piece's points: its segments' first points, then its last segment's second point
        # and a gap (-1) before the next piece.
        closing = np.column_stack([drawn[ends] + 1, np.full_like(ends, -1)]).ravel()
        points = np.insert(drawn, np.repeat(ends + 1, 2), closing)
        gap = points < 0
        lines.append((np.where(gap, np.nan, xs[points]), np.where(gap, np.nan, ys[points]), colour))
    return lines


def plot_path(
    world: World,
    percepts: Sequence[BodyPercept] | PathRecorder,
    path: Path,
    *,
    title: str = "Simulation of the Robot",
    crashed: bool = False,
) -> None:
    """Write a PNG of ``world`` and the robot's path through ``percepts`` (one per tick, or recorded).

    Runs headless: it draws on an Agg canvas and never opens a window.
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        raise SituatedError("plotting needs matplotlib: pip install matplotlib") from None
    if not path.parent.is_dir():
        raise SituatedError(f"{path}: folder {str(path.parent)!r} does not exist")

    fig = Figure(figsize=(8, 5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for seg in world.walls.values():
        ax.plot([seg.start.x, seg.end.x], [seg.start.y, seg.end.y], color="black", linewidth=2.5)
    for name, p in world.locations.items():
        ax.plot(p.x, p.y, marker="o", color="tab:green", markersize=6)
        ax.annotate(name, (p.x, p.y), textcoords="offset points", xytext=(5, 5), fontsize=9)

    recorded = percepts if isinstance(percepts, PathRecorder) else PathRecorder(percepts)
    for xs, ys, colour in _polylines(world, recorded):
        ax.plot(xs, ys, color=colour, linewidth=1.6)
    end = (recorded.xs[-1], recorded.ys[-1]) if len(recorded) else (world.start.x, world.start.y)
    ax.plot(world.start.x, world.start.y, marker="^", color="tab:purple", markersize=9, linestyle="none")
    ax.plot(*end, marker="s", color="tab:orange", markersize=8, linestyle="none")
    if crashed:
        ax.plot(*end, marker="X", color="crimson", markersize=14, linestyle="none")

    legend = [
        Line2D([], [], color=WHISKER_OFF, label="path, whisker off"),
        Line2D([], [], color=WHISKER_ON, label="path, whisker on"),
        Line2D([], [], color="black", linewidth=2.5, label="wall"),
        Line2D([], [], marker="o", color="tab:green", linestyle="none", label="location"),
        Line2D([], [], marker="^", color="tab:purple", linestyle="none", label="start"),
        Line2D([], [], marker="s", color="tab:orange", linestyle="none", label="end"),
    ]
    if crashed:
        legend.append(Line2D([], [], marker="X", color="crimson", linestyle="none", label="crash"))
    ax.legend(handles=legend, loc="best", fontsize=8)
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.margins(0.08)
    ax.grid(visible=True, alpha=0.3)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
