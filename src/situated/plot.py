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
#: Points closer than this fraction of the picture's extent are drawn as one: thousands of
#: times finer than its pixels, and a path that goes round the same loop is drawn once.
_GRID = 1 / 8192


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


def _segments(world: World, path: PathRecorder) -> tuple[Any, list[str]]:
    """The path's segments, from the start, each drawn once, and their colours."""
    import numpy as np

    xs = np.concatenate(([world.start.x], np.frombuffer(path.xs, dtype=float)))
    ys = np.concatenate(([world.start.y], np.frombuffer(path.ys, dtype=float)))
    on = np.zeros(len(xs), dtype=bool)  # point i + 1 ends segment i and colours it
    edges = np.asarray(path.changes, dtype=np.int64) + 1
    if len(edges):
        on[edges] = True
        on = np.logical_xor.accumulate(on)
    segments = np.stack([np.column_stack([xs[:-1], ys[:-1]]), np.column_stack([xs[1:], ys[1:]])], axis=1)
    colours = on[1:]
    lo = min(xs.min(), ys.min())
    size = max(xs.max(), ys.max()) - lo
    if len(segments) > 1 and 0 < size < np.inf:
        # A long run retraces its path; a segment drawn twice in the same colour looks the same once.
        grid = np.rint((segments.reshape(len(segments), 4) - lo) / (size * _GRID)).astype(np.int64)
        keys = np.column_stack([grid, colours])
        _, first = np.unique(keys, axis=0, return_index=True)
        first.sort()
        segments, colours = segments[first], colours[first]
    return segments, [WHISKER_ON if c else WHISKER_OFF for c in colours]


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
        from matplotlib.collections import LineCollection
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
    segments, colours = _segments(world, recorded)
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.6))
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
