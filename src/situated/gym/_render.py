"""Drawing a world and its robots into an RGB array (numpy only), and showing it in a window."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from situated.world import World

__all__ = ["Bounds", "bounds_of", "draw"]

Bounds = tuple[float, float, float, float]
"""min x, min y, max x, max y"""

_WALL = (40, 40, 40)
_GOAL = (220, 120, 0)
_ROBOT = (30, 90, 220)
_WHISKER = (200, 30, 30)


def bounds_of(world: World, margin: float = 10.0) -> Bounds:
    """A box around the world's walls, locations and start."""
    xs = [world.start.x]
    ys = [world.start.y]
    for s in world.walls.values():
        xs += [s.start.x, s.end.x]
        ys += [s.start.y, s.end.y]
    for p in world.locations.values():
        xs.append(p.x)
        ys.append(p.y)
    return min(xs) - margin, min(ys) - margin, max(xs) + margin, max(ys) + margin


def _line(
    img: npt.NDArray[np.uint8], a: tuple[float, float], b: tuple[float, float], colour: tuple[int, ...]
) -> None:
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 2
    xs = np.linspace(a[0], b[0], n).round().astype(int)
    ys = np.linspace(a[1], b[1], n).round().astype(int)
    keep = (xs >= 0) & (xs < img.shape[1]) & (ys >= 0) & (ys < img.shape[0])
    img[ys[keep], xs[keep]] = colour


def draw(  # noqa: PLR0913 - plain numbers and arrays, as in situated.geometry
    world: World,
    bounds: Bounds,
    robots: Sequence[tuple[float, float, float, bool]],
    goals: Sequence[tuple[float, float]],
    *,
    size: int = 256,
    whisker_length: float = 6.0,
    whisker_angle: float = 30.0,
) -> npt.NDArray[np.uint8]:
    """An image (size x size x 3, uint8) of the walls, goals and robots (x, y, heading, whisker on)."""
    x0, y0, x1, y1 = bounds
    scale = (size - 1) / max(x1 - x0, y1 - y0, 1e-9)
    img = np.full((size, size, 3), 255, dtype=np.uint8)

    def px(x: float, y: float) -> tuple[float, float]:
        return (x - x0) * scale, (size - 1) - (y - y0) * scale

    for s in world.walls.values():
        _line(img, px(s.start.x, s.start.y), px(s.end.x, s.end.y), _WALL)
    for gx, gy in goals:
        cx, cy = px(gx, gy)
        _line(img, (cx - 3, cy), (cx + 3, cy), _GOAL)
        _line(img, (cx, cy - 3), (cx, cy + 3), _GOAL)
    for x, y, heading, whisker in robots:
        cx, cy = px(x, y)
        for d in range(-2, 3):
            _line(img, (cx - 2, cy + d), (cx + 2, cy + d), _ROBOT)
        angle = np.radians(heading - whisker_angle)
        end = px(x + whisker_length * float(np.cos(angle)), y + whisker_length * float(np.sin(angle)))
        _line(img, (cx, cy), end, _WHISKER if whisker else _ROBOT)
    return img


#: Matplotlib's backends that draw off screen (the one picked on a machine without a display is Agg).
_OFF_SCREEN = frozenset({"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"})


class Window:
    """A matplotlib window for ``render_mode="human"``, opened on first use.

    Without a display matplotlib picks its off-screen Agg backend: then each
    frame is drawn into the figure, nothing is shown, and no time is spent
    waiting for a window to refresh.
    """

    def __init__(self, title: str) -> None:
        """Remember the title; nothing opens yet."""
        self.title = title
        self._image: object = None
        self._on_screen = False

    def show(self, frame: npt.NDArray[np.uint8], fps: float) -> None:
        """Draw ``frame`` and let the window refresh."""
        import matplotlib.pyplot as plt

        if self._image is None:
            _, ax = plt.subplots(num=self.title)
            ax.set_axis_off()
            self._image = ax.imshow(frame)
            self._on_screen = plt.get_backend().lower() not in _OFF_SCREEN
            if self._on_screen:
                plt.show(block=False)
        else:
            self._image.set_data(frame)  # type: ignore[attr-defined]
        if self._on_screen:
            plt.pause(1.0 / fps)
        else:
            plt.figure(self.title).canvas.draw()

    @property
    def figure_open(self) -> bool:
        """Whether the window's figure exists."""
        import matplotlib.pyplot as plt

        return self._image is not None and plt.fignum_exists(self.title)

    def close(self) -> None:
        """Close the window if it is open."""
        if self._image is not None:
            import matplotlib.pyplot as plt

            plt.close(self.title)
            self._image = None
