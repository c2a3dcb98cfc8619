"""The "Simulation of the Robot" picture: walls, locations, and the path coloured by the whisker.

The picture explains itself: the plan's stops are numbered at their locations,
each arrival (and each give-up) is marked where it happened and listed with its
tick beside the picture, the arrive-within circle is drawn around every stop,
locations the plan does not visit are hollow and grey, the axes are in world
units, and the title names the world, the plan and how the run ended.

A long path is thinned before it is drawn (:func:`thin`): points that add less
than half a pixel are dropped, every whisker change is kept, and each colour is
one line, so the plot of a 55,000-tick run costs little more than a short one.
"""

from __future__ import annotations

import itertools
from array import array
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import compress, count
from operator import ne
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from situated._files import atomic_write
from situated.delivery import BodyPercept
from situated.errors import SituatedError
from situated.runner import Boundary
from situated.trace import FIRST_TICK
from situated.world import World

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "PathRecorder",
    "RunPath",
    "Visit",
    "colour_runs",
    "drawn_vertices",
    "path_figure",
    "plot_path",
    "thin",
]

WHISKER_OFF = "tab:blue"
WHISKER_ON = "tab:red"
STOP = "tab:green"
OTHER = "0.55"
"""Grey, for the locations the plan does not visit."""
ARRIVED = "darkgreen"
GAVE_UP = "darkorange"
START = "tab:purple"
END = "tab:orange"
CRASH = "crimson"
#: Every colour the pictures use (animations keep each exact in a GIF's palette).
COLOURS = (WHISKER_OFF, WHISKER_ON, STOP, OTHER, ARRIVED, GAVE_UP, START, END, CRASH, "black", "white")

#: At most this many of a location's stops are listed beside it; the rest are counted.
STOPS_LISTED = 3
#: The first stops listed in the table beside the picture (then the last one that ended, and the next).
TABLE_ROWS = 8
#: At most this many of the plan's locations are named in the title.
PLAN_NAMED = 6
#: The thinned path is within this many pixels of the full one.
TOLERANCE_PX = 0.5
#: The axes' place in the figure: room on the right for the legend and the list of stops.
MARGINS = {"left": 0.07, "right": 0.7, "bottom": 0.09, "top": 0.88}
#: The ids of the path's two lines (whisker off, on), by which tests and benchmarks find them.
PATH_GIDS = ("path-whisker-off", "path-whisker-on")

Floats = npt.NDArray[np.float64]
Bools = npt.NDArray[np.bool_]
Indices = npt.NDArray[np.intp]


@dataclass(frozen=True, slots=True)
class Visit:
    """The end of one of the plan's stops: the robot reached ``location`` (or gave up on it) at ``tick``."""

    location: str
    tick: int
    x: float
    """Where the robot was at that tick."""
    y: float


@dataclass(frozen=True, eq=False)
class RunPath:
    """A run as the plot and the animation draw it: the body's path and what happened on it.

    ``x``, ``y`` and ``whisker`` hold one value per recorded tick: ``start``,
    ``start + period``, ... The other fields are optional; without them the
    picture shows the path alone.
    """

    x: Sequence[float] | Floats
    y: Sequence[float] | Floats
    whisker: Sequence[bool] | Bools
    start: int = FIRST_TICK
    """The tick of the first point."""
    period: int = 1
    """Ticks between points."""
    plan: tuple[str, ...] = ()
    arrived: tuple[Visit, ...] = ()
    gave_up: tuple[Visit, ...] = ()
    outcome: str = ""
    """How the run ended, as ``situated run`` says it: "plan finished", "crashed", ..."""
    crashed: bool = False
    ticks: int | None = None
    """How many ticks the run lasted (by default, the tick of the last point)."""
    world_name: str = ""
    arrive_within: float | None = None
    """The middle layer's arrival distance, drawn as a circle around each stop."""
    heading: Sequence[float] | Floats | None = None
    """Compass heading in degrees at each point, for the animation's whisker."""
    goal_x: Sequence[float] | Floats | None = None
    """The middle layer's goal at each point (NaN where it had none), for the animation."""
    goal_y: Sequence[float] | Floats | None = None

    @classmethod
    def from_percepts(
        cls, percepts: Sequence[BodyPercept], *, start: int = FIRST_TICK, period: int = 1, **fields: Any
    ) -> RunPath:
        """The path through ``percepts`` (the body's percept trace's values), with ``fields`` as given."""
        # One pass over the flattened fields: four times as fast as np.array on the list of tuples.
        width = len(BodyPercept._fields)
        flat = itertools.chain.from_iterable(percepts)
        table = np.fromiter(flat, np.float64, width * len(percepts)).reshape(-1, width)
        return cls(
            table[:, 0],
            table[:, 1],
            table[:, 3] != 0,
            start=start,
            period=period,
            heading=table[:, 2],
            **fields,
        )

    def tick_at(self, index: int) -> int:
        """The tick of point ``index``."""
        return self.start + index * self.period


class PathRecorder:
    """The robot's path as a runner's recorder: what the plot needs, 16 bytes a tick.

    It keeps the body's positions as arrays of floats and the indices at which
    the whisker changed, not the percepts, so a run of any length can be plotted.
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

    def position(self, index: int) -> tuple[float, float]:
        """Point ``index`` (clamped to the recorded ones)."""
        i = max(0, min(len(self.xs) - 1, index))
        return self.xs[i], self.ys[i]

    def run_path(self, **fields: Any) -> RunPath:
        """The recorded path as the plot draws it, with ``fields`` (plan, arrivals, ...) as given."""
        on = np.zeros(len(self.xs) + 1, dtype=bool)
        on[np.asarray(self.changes, dtype=np.int64)] = True
        whisker = np.logical_xor.accumulate(on)[:-1]
        x = np.frombuffer(self.xs, dtype=np.float64) if self.xs else np.zeros(0)
        y = np.frombuffer(self.ys, dtype=np.float64) if self.ys else np.zeros(0)
        return RunPath(x, y, whisker, **fields)


def thin(x: Floats, y: Floats, whisker: Bools, tolerance: float, *, max_rounds: int = 64) -> Indices:
    """The indices of the points to draw: the path through them is within ``tolerance`` of the full one.

    The first and last points and every point where the whisker changes are
    always kept. Every dropped point lies within ``tolerance`` of the segment
    between the kept points either side of it (and so the two paths are within
    ``tolerance`` of each other both ways). It is Douglas-Peucker, run on all
    the unfinished spans at once with numpy, so that its cost is a few passes
    over the arrays rather than a Python call per point. (shapely's simplify
    does the same in C, but it is a large dependency for drawing a line, and
    cannot be told which points to keep.) Spans still unfinished after
    ``max_rounds`` passes keep all their points, which bounds the cost.
    """
    n = len(x)
    if n <= 2:  # both ends are always kept
        return np.arange(n, dtype=np.intp)
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = keep[-1] = True
    keep[1:] |= whisker[1:] != whisker[:-1]
    pending = ~keep  # points not yet known to lie close to their span
    tol2 = tolerance * tolerance
    for _ in range(max_rounds):
        points = np.flatnonzero(pending)
        if points.size == 0:
            break
        kept = np.flatnonzero(keep)
        span = np.searchsorted(kept, points) - 1
        a, b = kept[span], kept[span + 1]
        d2 = _distance2(x[points], y[points], (x[a], y[a]), (x[b], y[b]))
        far = d2 > tol2
        if not far.any():
            break
        # Spans with a far point keep their farthest one and are looked at again; the others are done.
        bad = np.zeros(kept.size, dtype=np.bool_)
        bad[span[far]] = True
        again = bad[span]
        pending[points[~again]] = False
        points, span, d2 = points[again], span[again], d2[again]
        new_span = np.ones(span.size, dtype=np.bool_)
        new_span[1:] = span[1:] != span[:-1]
        group = np.cumsum(new_span) - 1
        best = np.maximum.reduceat(d2, np.flatnonzero(new_span))
        at_best = np.flatnonzero(d2 == best[group])
        first = np.ones(at_best.size, dtype=np.bool_)
        first[1:] = group[at_best][1:] != group[at_best][:-1]
        farthest = points[at_best[first]]
        keep[farthest] = True
        pending[farthest] = False
    else:
        keep |= pending
    return np.flatnonzero(keep)


def _distance2(px: Floats, py: Floats, a: tuple[Floats, Floats], b: tuple[Floats, Floats]) -> Floats:
    """Squared distance from each point p to the segment a-b (a point where a = b)."""
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(length2 > 0, ((px - ax) * dx + (py - ay) * dy) / length2, 0.0)
    t = np.clip(t, 0.0, 1.0)
    ex, ey = px - (ax + t * dx), py - (ay + t * dy)
    result: Floats = ex * ex + ey * ey
    return result


def colour_runs(x: Floats, y: Floats, whisker: Bools, index: Indices) -> tuple[Floats, Floats]:
    """The path through ``index`` as two polylines, whisker off then on, runs separated by NaN.

    The segment from a point to the next one has the colour of the whisker at
    its start: the move the middle layer made on that percept. ``index`` must
    hold every point where the whisker changes (as :func:`thin`'s does).
    Each is an (m, 2) array, ready for ``Line2D.set_data``.
    """
    out = []
    on = whisker[index[:-1]]
    for colour in (False, True):
        mine = on == colour  # segment j (index[j] to index[j+1]) has this colour
        if not mine.any():
            out.append(np.empty((0, 2)))
            continue
        used = np.zeros(index.size, dtype=np.bool_)
        used[:-1] |= mine
        used[1:] |= mine
        vertices = np.flatnonzero(used)
        # A run ends at a vertex whose outgoing segment is not this colour.
        ends = vertices[:-1][~mine[vertices[:-1]]]
        at = np.searchsorted(vertices, ends) + 1
        xy = np.column_stack((x[index[vertices]], y[index[vertices]]))
        out.append(np.insert(xy, at, np.nan, axis=0))
    return out[0], out[1]


def _stops(plan: Sequence[str]) -> dict[str, list[int]]:
    """Each location's stop numbers in the plan, from 1."""
    numbers: dict[str, list[int]] = {}
    for i, name in enumerate(plan, start=1):
        numbers.setdefault(name, []).append(i)
    return numbers


def _stop_table(run: RunPath) -> list[str]:
    """The plan's stops in order, each with how and when it ended; a long plan's middle is counted."""
    ended = sorted(
        [(v, "arrived") for v in run.arrived] + [(v, "gave up") for v in run.gave_up], key=lambda e: e[0].tick
    )
    width = max(len(name) for name in run.plan)
    digits = len(str(len(run.plan)))

    def row(k: int) -> str:
        status = f"{ended[k][1]}, tick {ended[k][0].tick}" if k < len(ended) else "not reached"
        return f"{k + 1:>{digits}} {run.plan[k]:<{width}}  {status}"

    shown = list(range(min(len(run.plan), TABLE_ROWS)))
    rest = [k for k in (len(ended) - 1, len(ended)) if shown[-1] < k < len(run.plan)]
    lines = ["stops of the plan:", *(row(k) for k in shown)]
    if rest and rest[0] > shown[-1] + 1:
        lines.append(f"{'…':>{digits}} {rest[0] - shown[-1] - 1} more")
    lines += [row(k) for k in rest]
    if len(run.plan) > (rest or shown)[-1] + 1:
        lines.append(f"{'…':>{digits}} {len(run.plan) - (rest or shown)[-1] - 1} more, not reached")
    return lines


def _plan_text(plan: Sequence[str]) -> str:
    if not plan:
        return "no plan"
    shown = " → ".join(plan[:PLAN_NAMED])
    if len(plan) > PLAN_NAMED:
        shown += f" → … ({len(plan)} stops)"
    return f"plan: {shown}"


def _title(run: RunPath, title: str | None = None) -> str:
    if title is not None:
        return title
    last_tick = run.ticks if run.ticks is not None else run.tick_at(len(run.x) - 1)
    ending = f"stopped after {last_tick} ticks: {run.outcome}" if run.outcome else f"tick {last_tick}"
    return f"{run.world_name or 'world'}: {ending}\n{_plan_text(run.plan)}"


def _bounds(world: World, x: Floats, y: Floats, run: RunPath) -> tuple[float, float, float, float]:
    xs = [*x[:1].tolist(), world.start.x]
    ys = [*y[:1].tolist(), world.start.y]
    for seg in world.walls.values():
        xs += [seg.start.x, seg.end.x]
        ys += [seg.start.y, seg.end.y]
    reach = run.arrive_within or 0.0
    for p in world.locations.values():
        xs += [p.x - reach, p.x + reach]
        ys += [p.y - reach, p.y + reach]
    if x.size:
        xs += [float(np.min(x)), float(np.max(x))]
        ys += [float(np.min(y)), float(np.max(y))]
    return min(xs), max(xs), min(ys), max(ys)


def _draw_world(ax: Axes, world: World, run: RunPath, bounds: tuple[float, float, float, float]) -> None:
    """Walls, locations (the plan's with their stop numbers and arrive-within circles), start."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    walls = [((s.start.x, s.start.y), (s.end.x, s.end.y)) for s in world.walls.values()]
    ax.add_collection(LineCollection(walls, colors="black", linewidths=2.5, zorder=3))
    numbers = _stops(run.plan)
    for name, p in world.locations.items():
        if name not in numbers:
            ax.plot(
                p.x,
                p.y,
                marker="o",
                markersize=7,
                markerfacecolor="none",
                color=OTHER,
                zorder=4,
                gid=f"other:{name}",
            )
            ax.annotate(
                f"{name} (not in plan)",
                (p.x, p.y),
                textcoords="offset points",
                xytext=(7, -12),
                fontsize=8,
                color=OTHER,
                style="italic",
            )
            continue
        ax.plot(p.x, p.y, marker="o", markersize=7, color=STOP, zorder=4, gid=f"stop:{name}")
        if run.arrive_within:
            circle = Circle(
                (p.x, p.y), run.arrive_within, fill=False, color=STOP, linestyle="--", lw=1, zorder=2
            )
            circle.set_gid(f"arrive-within:{name}")
            ax.add_artist(circle)  # not add_patch: the limits are set at the end, and updating them is slow
        stops = numbers[name]
        more = ", …" if len(stops) > STOPS_LISTED else ""
        text = (
            f"{name}: stop{'s' if len(stops) > 1 else ''} {', '.join(map(str, stops[:STOPS_LISTED]))}{more}"
        )
        # Towards the middle of the picture, so that the label stays inside the axes.
        x0, x1, y0, y1 = bounds
        right = p.x > x0 + 0.6 * (x1 - x0)
        high = p.y > y0 + 0.7 * (y1 - y0)
        ax.annotate(
            text,
            (p.x, p.y),
            textcoords="offset points",
            xytext=(-12 if right else 12, -10 if high else 8),
            fontsize=8,
            ha="right" if right else "left",
            va="top" if high else "bottom",
            bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": STOP, "alpha": 0.75},
            zorder=6,
        )
    ax.plot(world.start.x, world.start.y, marker="^", color=START, markersize=9, zorder=5)


def _legend(ax: Axes, run: RunPath, *, crashed: bool, moving: Sequence[Any] = ()) -> None:
    """The legend, outside the axes on the right; ``moving`` replaces the end marker (for animations)."""
    from matplotlib.lines import Line2D

    within = f"{run.arrive_within:g}" if run.arrive_within else ""
    handles = [
        Line2D([], [], color=WHISKER_OFF, label="path, whisker off"),
        Line2D([], [], color=WHISKER_ON, label="path, whisker touching a wall:\nthe robot steers left"),
        Line2D([], [], color="black", linewidth=2.5, label="wall"),
        Line2D([], [], marker="o", color=STOP, linestyle="none", label="stop of the plan"),
        Line2D(
            [], [], marker="o", color=OTHER, markerfacecolor="none", linestyle="none", label="not in the plan"
        ),
    ]
    if within:
        handles.append(
            Line2D([], [], color=STOP, linestyle="--", label=f"within {within} of a stop: arrived")
        )
    handles += [
        Line2D(
            [],
            [],
            marker="D",
            color=ARRIVED,
            linestyle="none",
            label="arrival" if moving else "arrival (ticks: stops of the plan)",
        ),
        Line2D([], [], marker="x", color=GAVE_UP, mew=2, linestyle="none", label="gave up on a stop"),
        Line2D([], [], marker="^", color=START, linestyle="none", label="start"),
    ]
    if not moving:
        handles.append(Line2D([], [], marker="s", color=END, linestyle="none", label="end"))
    if crashed:
        handles.append(Line2D([], [], marker="X", color=CRASH, linestyle="none", label="crash"))
    handles += list(moving)
    legend = ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0
    )
    legend.set_zorder(20)


def _frame_axes(ax: Axes, bounds: tuple[float, float, float, float]) -> None:
    from matplotlib.ticker import MaxNLocator

    x0, x1, y0, y1 = bounds
    pad = 0.06 * max(x1 - x0, y1 - y0, 1.0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal", adjustable="box")
    # Few ticks: each one's label is drawn as text, the plot's main cost.
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
    ax.set_xlabel("x (world units)")
    ax.set_ylabel("y (world units)")
    ax.grid(visible=True, alpha=0.3)


def _tolerance(fig: Figure, ax: Axes, bounds: tuple[float, float, float, float]) -> float:
    """Half a pixel, in world units, at the scale the axes will have."""
    box = ax.get_position()
    w_px = box.width * fig.get_figwidth() * fig.dpi
    h_px = box.height * fig.get_figheight() * fig.dpi
    x0, x1, y0, y1 = bounds
    units_per_px = max((x1 - x0) / w_px, (y1 - y0) / h_px, 1e-12)
    return TOLERANCE_PX * units_per_px


def _arrays(run: RunPath) -> tuple[Floats, Floats, Bools]:
    x = np.asarray(run.x, dtype=np.float64)
    y = np.asarray(run.y, dtype=np.float64)
    w = np.asarray(run.whisker, dtype=np.bool_)
    if not x.shape == y.shape == w.shape or x.ndim != 1:
        raise SituatedError(
            f"a path needs x, y and whisker of one length, got {x.shape}, {y.shape}, {w.shape}"
        )
    return x, y, w


def path_figure(world: World, run: RunPath, *, title: str | None = None) -> Figure:
    """The picture of ``run`` in ``world``, as a matplotlib Figure on an Agg canvas (never a window)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        raise SituatedError("plotting needs matplotlib: pip install matplotlib") from None
    x, y, w = _arrays(run)
    # Fixed margins, not a layout engine: that draws the figure twice, which is most of the cost.
    fig = Figure(figsize=(10, 5.6), dpi=110)
    fig.subplots_adjust(**MARGINS)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    bounds = _bounds(world, x, y, run)
    _draw_world(ax, world, run, bounds)
    index = thin(x, y, w, _tolerance(fig, ax, bounds))
    off, on = colour_runs(x, y, w, index)
    ax.plot(off[:, 0], off[:, 1], color=WHISKER_OFF, linewidth=1.4, zorder=1, gid=PATH_GIDS[0])
    ax.plot(on[:, 0], on[:, 1], color=WHISKER_ON, linewidth=1.8, zorder=1.5, gid=PATH_GIDS[1])
    if run.arrived:
        ax.plot(
            [v.x for v in run.arrived],
            [v.y for v in run.arrived],
            marker="D",
            markersize=5,
            color=ARRIVED,
            linestyle="none",
            zorder=5,
            gid="arrivals",
        )
    if run.gave_up:
        ax.plot(
            [v.x for v in run.gave_up],
            [v.y for v in run.gave_up],
            marker="x",
            markersize=8,
            mew=2,
            color=GAVE_UP,
            linestyle="none",
            zorder=5,
            gid="give-ups",
        )
    crashed = run.crashed
    if x.size:
        ax.plot(x[-1], y[-1], marker="s", color=END, markersize=8, linestyle="none", zorder=5)
        if crashed:
            ax.plot(
                x[-1], y[-1], marker="X", color=CRASH, markersize=14, linestyle="none", zorder=6, gid="crash"
            )
    _legend(ax, run, crashed=crashed)
    if run.plan:
        ax.text(
            1.02,
            0.0,
            "\n".join(_stop_table(run)),
            transform=ax.transAxes,
            va="bottom",
            ha="left",
            fontsize=8,
            family="monospace",
            gid="stops",
        )
    # A fixed place for the title: finding one clear of the axes' labels costs a tenth of the plot.
    ax.set_title(_title(run, title), fontsize=10, y=1.0, pad=6)
    _frame_axes(ax, bounds)
    return fig


def plot_path(
    world: World,
    run: RunPath | Sequence[BodyPercept],
    path: Path,
    *,
    title: str | None = None,
    crashed: bool = False,
) -> None:
    """Write a PNG of ``world`` and ``run`` (or the path through a list of percepts, one per tick).

    Runs headless: it draws on an Agg canvas and never opens a window.
    """
    if not isinstance(run, RunPath):
        run = RunPath.from_percepts(run, crashed=crashed)
    if not path.parent.is_dir():
        raise SituatedError(f"{path}: folder {str(path.parent)!r} does not exist")
    from matplotlib import rc_context

    fig = path_figure(world, run, title=title)
    # Light compression: the default (level 6) takes longer than drawing, for a file 1.5x smaller.
    # Glyphs unhinted (a text is a pixel or two narrower): hinting them is a third of the cost of
    # the text, the plot's largest part. A long path is rasterized 1,000 vertices at a time: a
    # fifth faster for a path whose laps overlap (Agg sorts fewer cells at once); at the joins of
    # the chunks a few pixels differ by a shade.
    with rc_context({"text.hinting": "no_hinting", "agg.path.chunksize": 1000}):
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", pil_kwargs={"compress_level": 1}))


def drawn_vertices(fig: Figure) -> int:
    """How many vertices of the path ``fig`` draws (a point where the colour changes counts twice)."""
    total = 0
    for ax in fig.axes:
        for line in ax.get_lines():
            if line.get_gid() in PATH_GIDS:
                total += int(np.count_nonzero(np.isfinite(np.asarray(line.get_xdata(), dtype=float))))
    return total
