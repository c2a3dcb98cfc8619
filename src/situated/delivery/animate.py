"""A run as an animation: the path growing, the whisker, arrivals and the middle layer's goal.

``situated run --animate run.gif`` (or ``run.mp4``) writes one. A GIF is
made with Pillow (which comes with matplotlib); an MP4 needs the ``ffmpeg``
program, which matplotlib's FFMpegWriter drives. Each frame is drawn from
the same pieces as the PNG of :mod:`situated.delivery.plot`.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from situated._files import atomic_write, check_output
from situated.delivery import BodyConfig
from situated.delivery.plot import (
    ARRIVED,
    COLOURS,
    CRASH,
    GAVE_UP,
    MARGINS,
    WHISKER_OFF,
    WHISKER_ON,
    Floats,
    Indices,
    RunPath,
    _arrays,
    _bounds,
    _draw_world,
    _frame_axes,
    _legend,
    _title,
    _tolerance,
    colour_runs,
    thin,
)
from situated.errors import SituatedError
from situated.trace import Trace
from situated.world import World

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from PIL import Image

__all__ = [
    "DEFAULT_FPS",
    "MAX_FRAMES",
    "SUFFIXES",
    "check_animation",
    "frame_indices",
    "goals_at",
    "write_animation",
]

#: The file kinds written, by suffix.
SUFFIXES = (".gif", ".mp4")
DEFAULT_FPS = 15
#: Without ``--stride``, the stride is chosen so that a run has at most this many frames.
AUTO_FRAMES = 150
#: At most this many frames are drawn, whatever the stride: Pillow holds all of a GIF's frames in memory
#: (a quarter of a megabyte each).
MAX_FRAMES = 1000
#: Seconds the last frame is held.
HOLD_END = 2.0
#: Colours in a GIF's one palette.
GIF_COLOURS = 256
GOAL = "tab:pink"
ROBOT = "black"
WHISKER = "0.4"
MOVING_COLOURS = (GOAL, ROBOT, WHISKER)


def _ffmpeg() -> str | None:
    from matplotlib import rcParams

    return shutil.which(str(rcParams["animation.ffmpeg_path"]))


def check_animation(path: Path) -> None:
    """Fail now, in one line, if ``path`` is not a kind of animation that can be written there."""
    if path.suffix.lower() not in SUFFIXES:
        raise SituatedError(
            f"{path}: an animation is a .gif or .mp4 file, not {path.suffix or 'no suffix'!r}"
        )
    if path.suffix.lower() == ".mp4" and _ffmpeg() is None:
        raise SituatedError(
            f"{path}: writing MP4 needs the ffmpeg program on PATH: install ffmpeg"
            " (apt install ffmpeg, brew install ffmpeg, conda install ffmpeg), or write a .gif"
        )
    check_output(path)


def frame_indices(points: int, stride: int | None = None) -> Indices:
    """The points drawn as frames: every ``stride``-th, and the last (``None``: at most 150 frames)."""
    if points <= 0:
        return np.zeros(0, dtype=np.intp)
    if stride is None:
        stride = max(1, math.ceil(points / AUTO_FRAMES))
    if stride < 1:
        raise SituatedError(f"--stride: expected a positive number of ticks, got {stride}")
    frames = np.arange(0, points, stride, dtype=np.intp)
    if frames[-1] != points - 1:
        frames = np.append(frames, points - 1)
    if frames.size > MAX_FRAMES:
        least = math.ceil(points / (MAX_FRAMES - 1))
        raise SituatedError(
            f"--stride {stride}: {frames.size} frames, more than the {MAX_FRAMES} an animation may have"
            f" (use --stride {least} or more)"
        )
    return frames


def goals_at(commands: Trace[Any], ticks: Sequence[int] | Indices) -> tuple[Floats, Floats]:
    """The goal in effect at each of ``ticks``: the latest command in ``commands`` (NaN for none).

    ``commands`` is what the top layer told the middle layer (``runner.boundaries[1].commands``
    for the delivery robot): a position with ``x`` and ``y``, or ``None``.
    """
    n = len(commands)
    gx = np.full(n + 1, np.nan)
    gy = np.full(n + 1, np.nan)
    for k, goal in enumerate(commands.data):
        x, y = getattr(goal, "x", None), getattr(goal, "y", None)
        if isinstance(x, int | float) and isinstance(y, int | float):
            gx[k + 1], gy[k + 1] = x, y
    t = np.asarray(ticks, dtype=np.int64)
    at = np.clip(np.where(t >= commands.start, (t - commands.start) // commands.period + 1, 0), 0, n)
    return gx[at], gy[at]


class _Frames:
    """The figure of an animation and the artists that change from frame to frame."""

    def __init__(self, world: World, run: RunPath, body: BodyConfig) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D

        self.run = run
        self.x, self.y, self.w = _arrays(run)
        self.heading = None if run.heading is None else np.asarray(run.heading, dtype=np.float64)
        self.goal_x = None if run.goal_x is None else np.asarray(run.goal_x, dtype=np.float64)
        self.goal_y = None if run.goal_y is None else np.asarray(run.goal_y, dtype=np.float64)
        self.body = body
        fig = Figure(figsize=(8.4, 4.6), dpi=80)
        fig.subplots_adjust(**MARGINS)
        FigureCanvasAgg(fig)
        self.fig: Figure = fig
        ax = fig.add_subplot()
        bounds = _bounds(world, self.x, self.y, run)
        _draw_world(ax, world, run, bounds)
        self.index = thin(self.x, self.y, self.w, _tolerance(fig, ax, bounds))
        # Drawn on every frame over a copy of the rest (animated: left out of the figure's own draw).
        (self.off,) = ax.plot([], [], color=WHISKER_OFF, linewidth=1.4, zorder=1, animated=True)
        (self.on,) = ax.plot([], [], color=WHISKER_ON, linewidth=1.8, zorder=1.5, animated=True)
        (self.to_goal,) = ax.plot([], [], color=GOAL, linestyle=":", linewidth=1.2, zorder=2, animated=True)
        (self.arrived,) = ax.plot(
            [], [], marker="D", markersize=5, color=ARRIVED, linestyle="none", zorder=5, animated=True
        )
        (self.gave_up,) = ax.plot(
            [], [], marker="x", markersize=8, mew=2, color=GAVE_UP, linestyle="none", zorder=5, animated=True
        )
        (self.goal,) = ax.plot(
            [], [], marker="*", markersize=13, color=GOAL, linestyle="none", zorder=6, animated=True
        )
        (self.whisker,) = ax.plot([], [], linewidth=2, solid_capstyle="round", zorder=6, animated=True)
        (self.crash,) = ax.plot(
            [], [], marker="X", color=CRASH, markersize=14, linestyle="none", zorder=8, animated=True
        )
        (self.robot,) = ax.plot(
            [], [], marker="o", markersize=7, color=ROBOT, linestyle="none", zorder=7, animated=True
        )
        self.status = ax.text(
            0.01,
            0.99,
            "",
            transform=ax.transAxes,
            va="top",
            fontsize=9,
            family="monospace",
            zorder=8,
            animated=True,
        )
        self.moving = (
            self.off,
            self.on,
            self.to_goal,
            self.arrived,
            self.gave_up,
            self.goal,
            self.whisker,
            self.robot,
            self.crash,
            self.status,
        )
        self.ax = ax
        moving = [
            Line2D([], [], marker="o", color=ROBOT, linestyle="none", label="robot"),
            Line2D([], [], color=WHISKER, linewidth=2, label="whisker (red: touching)"),
            Line2D([], [], marker="*", color=GOAL, linestyle=":", label="middle layer's goal"),
        ]
        _legend(ax, run, crashed=run.crashed, moving=moving)
        ax.set_title(_title(run), fontsize=10, y=1.0, pad=6)
        _frame_axes(ax, bounds)
        self.events = sorted(
            [(v.tick, "arrived at", v) for v in run.arrived]
            + [(v.tick, "gave up on", v) for v in run.gave_up],
            key=lambda e: e[0],
        )
        # The still parts are laid out and drawn once; each frame starts from a copy of them.
        fig.canvas.draw()
        self.still = fig.canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]

    def show(self, i: int) -> None:
        """Set the artists for point ``i``: the path up to it, the robot there, events so far."""
        x, y, w, run = self.x, self.y, self.w, self.run
        k = int(np.searchsorted(self.index, i, side="right"))
        index = self.index[:k]
        if index.size == 0 or index[-1] != i:
            index = np.append(index, i)
        off, on = colour_runs(x, y, w, index)
        self.off.set_data(off[:, 0], off[:, 1])
        self.on.set_data(on[:, 0], on[:, 1])
        tick = run.tick_at(i)
        done = [e for e in self.events if e[0] <= tick]
        arrived = [e[2] for e in done if e[1] == "arrived at"]
        gave_up = [e[2] for e in done if e[1] == "gave up on"]
        self.arrived.set_data([v.x for v in arrived], [v.y for v in arrived])
        self.gave_up.set_data([v.x for v in gave_up], [v.y for v in gave_up])
        self.robot.set_data([x[i]], [y[i]])
        if self.heading is not None:
            angle = math.radians(self.heading[i] - self.body.whisker_angle)
            length = self.body.whisker_length
            self.whisker.set_data(
                [x[i], x[i] + length * math.cos(angle)], [y[i], y[i] + length * math.sin(angle)]
            )
            self.whisker.set_color(WHISKER_ON if w[i] else WHISKER)
        gx = np.nan if self.goal_x is None else self.goal_x[i]
        gy = np.nan if self.goal_y is None else self.goal_y[i]
        if math.isfinite(gx) and math.isfinite(gy):
            self.goal.set_data([gx], [gy])
            self.to_goal.set_data([x[i], gx], [y[i], gy])
        else:
            self.goal.set_data([], [])
            self.to_goal.set_data([], [])
        lines = [f"tick {tick}"]
        if done:
            t, what, v = done[-1]
            lines.append(
                f"tick {t}: {what} {v.location} ({len(done)} of {len(run.plan) or len(self.events)})"
            )
        if run.crashed and i == x.size - 1:
            lines.append("crashed")
            self.crash.set_data([x[i]], [y[i]])
        else:
            self.crash.set_data([], [])
        self.status.set_text("\n".join(lines))

    def frame(self, i: int) -> Image.Image:
        """The picture at point ``i`` as an RGB image: the moving parts over a copy of the still ones."""
        from PIL import Image

        self.show(i)
        canvas = self.fig.canvas
        canvas.restore_region(self.still)  # type: ignore[attr-defined]
        for artist in self.moving:
            self.ax.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[attr-defined]
        return Image.fromarray(rgba[:, :, :3].copy(), "RGB")


def write_animation(  # noqa: PLR0913 - fps, stride and the body's whisker are each a user's choice
    world: World,
    run: RunPath,
    path: Path,
    *,
    fps: int = DEFAULT_FPS,
    stride: int | None = None,
    body: BodyConfig | None = None,
) -> int:
    """Write ``run`` as an animated GIF or MP4 (by ``path``'s suffix); the number of frames.

    A frame every ``stride`` recorded ticks, and the last one, which is held
    for two seconds. The file is written whole or not at all.
    """
    if fps < 1:
        raise SituatedError(f"--fps: expected a positive number of frames a second, got {fps}")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        check_animation(path)
    frames = frame_indices(len(run.x), stride)
    if frames.size == 0:
        raise SituatedError(f"{path}: the run has no ticks to animate")
    drawing = _Frames(world, run, body if body is not None else BodyConfig())
    if suffix == ".gif":
        atomic_write(path, lambda tmp: _write_gif(drawing, frames, fps, tmp))
    else:
        atomic_write(path, lambda tmp: _write_mp4(drawing, frames, fps, tmp, path))
    return int(frames.size)


def _write_gif(drawing: _Frames, frames: Indices, fps: int, tmp: Path) -> None:
    """Every frame with one palette, so that what does not change is the same pixels in each.

    Not matplotlib's PillowWriter: it lets Pillow choose a palette per frame,
    so the still parts flicker and every frame is stored whole; and it cannot
    be told the format of a file whose name (a temporary one) has no ``.gif``.
    """
    from PIL import Image

    palette = _palette(drawing, frames)

    def image(i: int) -> Image.Image:
        return drawing.frame(i).quantize(palette=palette, dither=Image.Dither.NONE)

    # Browsers show a GIF frame shorter than 20 ms for 100 ms.
    ms = max(20, round(1000 / fps))
    durations = [ms] * (frames.size - 1) + [max(ms, round(HOLD_END * 1000))]
    image(int(frames[0])).save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=(image(int(i)) for i in frames[1:]),
        duration=durations,
        loop=0,
        optimize=False,
    )


def _palette(drawing: _Frames, frames: Indices) -> Image.Image:
    """A palette for every frame: the pictures' own colours, then the commonest in a few frames."""
    from matplotlib.colors import to_rgb
    from PIL import Image

    samples = [drawing.frame(int(i)) for i in frames[[0, frames.size // 2, -1]]]
    rgb = np.concatenate([np.asarray(im, dtype=np.uint32).reshape(-1, 3) for im in samples])
    packed = (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
    values, counts = np.unique(packed, return_counts=True)
    own = [tuple(round(255 * c) for c in to_rgb(name)) for name in (*COLOURS, *MOVING_COLOURS)]
    chosen = list(dict.fromkeys((r << 16) | (g << 8) | b for r, g, b in own))
    for v in values[np.argsort(-counts, kind="stable")].tolist():
        if len(chosen) >= GIF_COLOURS:
            break
        if v not in chosen:
            chosen.append(v)
    flat = [channel for v in chosen for channel in ((v >> 16) & 255, (v >> 8) & 255, v & 255)]
    palette = Image.new("P", (1, 1))
    palette.putpalette(flat + flat[-3:] * (256 - len(chosen)))
    return palette


def _write_mp4(drawing: _Frames, frames: Indices, fps: int, tmp: Path, path: Path) -> None:
    """Frames drawn as for a GIF, handed to ffmpeg through matplotlib's FFMpegWriter.

    The writer grabs a frame by saving a figure; the figure it is given holds
    only the finished frame as an image, so that saving it costs a copy, not a
    redraw of every label.
    """
    from matplotlib.animation import FFMpegWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if _ffmpeg() is None:
        check_animation(path)  # the one-line error saying what to install
    first = np.asarray(drawing.frame(int(frames[0])))
    dpi = drawing.fig.dpi
    screen = Figure(figsize=(first.shape[1] / dpi, first.shape[0] / dpi), dpi=dpi)
    FigureCanvasAgg(screen)
    image = screen.figimage(first, origin="upper")
    # -f: the temporary file's name does not end in .mp4, from which ffmpeg would take the format.
    writer = FFMpegWriter(fps=fps, codec="h264", extra_args=["-f", "mp4"])
    with writer.saving(screen, str(tmp), dpi):
        for i in frames:
            image.set_data(np.asarray(drawing.frame(int(i))))
            writer.grab_frame()
        for _ in range(round(HOLD_END * fps)):
            writer.grab_frame()
