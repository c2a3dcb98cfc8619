"""The "Simulation of the Robot" picture: walls, locations, and the path coloured by the whisker."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from situated._files import atomic_write
from situated.delivery import BodyPercept
from situated.errors import SituatedError
from situated.world import World

__all__ = ["plot_path"]

WHISKER_OFF = "tab:blue"
WHISKER_ON = "tab:red"


def plot_path(
    world: World,
    percepts: Sequence[BodyPercept],
    path: Path,
    *,
    title: str = "Simulation of the Robot",
    crashed: bool = False,
) -> None:
    """Write a PNG of ``world`` and the robot's path through ``percepts`` (one per tick).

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

    xs = [world.start.x, *(p.x for p in percepts)]
    ys = [world.start.y, *(p.y for p in percepts)]
    whisk = [False, *(p.whisker for p in percepts)]
    segments = [((xs[i], ys[i]), (xs[i + 1], ys[i + 1])) for i in range(len(xs) - 1)]
    colours = [WHISKER_ON if whisk[i + 1] else WHISKER_OFF for i in range(len(segments))]
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.6))
    ax.plot(xs[0], ys[0], marker="^", color="tab:purple", markersize=9, linestyle="none")
    ax.plot(xs[-1], ys[-1], marker="s", color="tab:orange", markersize=8, linestyle="none")
    if crashed:
        ax.plot(xs[-1], ys[-1], marker="X", color="crimson", markersize=14, linestyle="none")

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
