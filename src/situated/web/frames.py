"""What each watching page is sent: its frames, and the pieces they are made of.

Pages are :class:`Watcher` objects. The simulation never waits for one: it
only marks a watcher's next frame as due. Each watcher's sender takes the
*latest* state when it is ready, so a slow page gets fewer frames (each
carrying every path point since its last one), and never holds the
simulation back.
"""

from __future__ import annotations

import asyncio
import collections
import itertools
import math
import operator
from collections.abc import Callable
from typing import Any

from situated.delivery import BodyPercept, DeliveryBody, PlanView
from situated.runner import Boundary
from situated.trace import Trace
from situated.web import protocol as msg
from situated.web.describe import describe_body, describe_state, format_value
from situated.web.timelines import LevelView
from situated.world import World

__all__ = [
    "MAX_FPS",
    "MAX_FPS_FULL_SPEED",
    "MAX_FRAME_POINTS",
    "MAX_FRAME_POINTS_FULL_SPEED",
    "OUTBOX_SIZE",
    "Cache",
    "Watcher",
    "level_panels",
    "path_since",
    "plan_json",
    "robot_json",
    "world_json",
]

#: Most frames per second sent to one page.
MAX_FPS = 60.0
#: Most frames per second sent to one page at full speed. A frame there covers thousands of ticks, so
#: one picture is unrelated to the next and more show nothing more; each costs the server and the browser.
MAX_FPS_FULL_SPEED = 10.0
#: Most path points in one frame; more are thinned, keeping whisker and crash marks.
MAX_FRAME_POINTS = 2000
#: Most path points in one frame at full speed, where a frame covers thousands of ticks.
MAX_FRAME_POINTS_FULL_SPEED = 500
#: Most replies (errors, timelines) waiting for one page; older ones are dropped.
OUTBOX_SIZE = 64

# A body percept's fields, and the factors of the path's encoding (see path_since).
_X, _Y, _WHISKER, _CRASHED = (operator.itemgetter(k) for k in (0, 1, 3, 4))
_HUNDRED = 100.0
_TWO = 2


class Watcher:
    """One page watching the session: its next frame is due when ``wake`` is set."""

    def __init__(self, number: int) -> None:
        """A new page has seen nothing yet."""
        self.number = number
        self.wake = asyncio.Event()
        self.wake.set()  # its first frame is due at once
        self.frame_due = True
        self.outbox: collections.deque[dict[str, Any]] = collections.deque(maxlen=OUTBOX_SIZE)
        self.epoch = -1  # the run (since the last reset) its path belongs to
        self.path_tick = 0  # the last tick whose path point it has
        self.world_version = -1

    def post(self, message: dict[str, Any]) -> None:
        """Queue a reply; the oldest is dropped if the page is too far behind."""
        self.outbox.append(message)
        self.wake.set()

    def notify(self) -> None:
        """Mark a frame as due."""
        self.frame_due = True
        self.wake.set()


class Cache:
    """Values made once for every page that asks while their stamp stays the same."""

    def __init__(self) -> None:
        """Nothing made yet."""
        self._made: dict[str, tuple[object, Any]] = {}

    def get(self, key: str, stamp: object, make: Callable[[], Any]) -> Any:
        """The value under ``key`` made at ``stamp``, making it if the stamp changed."""
        hit = self._made.get(key)
        if hit is not None and hit[0] == stamp:
            return hit[1]
        value = make()
        self._made[key] = (stamp, value)
        return value

    def clear(self) -> None:
        """Forget every value (a new robot was built)."""
        self._made.clear()


def world_json(w: World) -> dict[str, Any]:
    """The world's walls, locations and start pose."""
    return {
        "version": w.version,
        "walls": [
            {"id": k, "start": [s.start.x, s.start.y], "end": [s.end.x, s.end.y]} for k, s in w.walls.items()
        ],
        "locations": [{"name": k, "at": [p.x, p.y]} for k, p in w.locations.items()],
        "start": {"x": w.start.x, "y": w.start.y, "heading": w.start.heading},
    }


def robot_json(body: DeliveryBody) -> dict[str, Any]:
    """The robot's pose and its whisker, as the map draws them."""
    p = body.sense()
    cfg = body.config
    angle = math.radians(body.heading - cfg.whisker_angle)
    return {
        "x": body.x,
        "y": body.y,
        "heading": body.heading,
        "whisker": p.whisker,
        "crashed": p.crashed,
        "whisker_end": [
            body.x + cfg.whisker_length * math.cos(angle),
            body.y + cfg.whisker_length * math.sin(angle),
        ],
    }


def plan_json(view: PlanView) -> dict[str, Any]:
    """The goal the map rings and the plan the editor lists, from the top layer's :class:`PlanView`."""
    at = view.goal_at
    # A plan can be long (a world file may list thousands of legs); pages see its head.
    head = ([view.goal] if view.goal is not None else []) + list(view.to_do[: msg.MAX_PLAN])
    return {
        "goal": None if at is None else {"name": view.goal, "at": [at.x, at.y]},
        "plan": head[: msg.MAX_PLAN],
        "plan_length": len(view.to_do) + view.started,
        "plan_started": view.started,
    }


def path_since(trace: Trace[BodyPercept], tick: int, limit: int = MAX_FRAME_POINTS) -> tuple[list[int], int]:
    """Flat ``[x, y, flags, ...]`` for the path points after ``tick``; flags 1 = whisker, 2 = crashed.

    ``x`` and ``y`` are in hundredths of a unit, as integers: they encode
    several times faster than floats. More than ``limit`` points are
    thinned to one per bucket of ticks (its last), flagged if the whisker
    was on anywhere in the bucket. At full speed a frame covers thousands
    of ticks, so the work per tick is all slicing and ``map``, in C.
    """
    data, period = trace.data, trace.period
    first = max(0, (tick - trace.start) // period + 1)
    n = len(data) - first
    if n <= 0:
        return [], tick
    last_tick = trace.start + (len(data) - 1) * period
    stride = max(1, math.ceil(n / limit))
    if stride == 1:
        picks = data[first:]
        whiskers: list[int] = list(map(_WHISKER, picks))
    else:
        # The last point of each bucket, and the very last point when the final bucket is short.
        picks = data[first + stride - 1 :: stride]
        if n % stride:
            picks.append(data[-1])
        whiskers = [0] * len(picks)
        for i in itertools.compress(range(n), map(_WHISKER, data[first:])):
            whiskers[i // stride] = 1
    out = [0] * (3 * len(picks))
    out[0::3] = map(round, map(_HUNDRED.__mul__, map(_X, picks)))
    out[1::3] = map(round, map(_HUNDRED.__mul__, map(_Y, picks)))
    out[2::3] = map(operator.add, whiskers, map(_TWO.__mul__, map(_CRASHED, picks)))
    return out, last_tick


def _last(trace: Trace[Any] | None) -> object:
    if trace is None or not trace.data:
        return None
    return trace.data[-1]


def level_panels(levels: tuple[LevelView, ...], boundaries: tuple[Boundary, ...]) -> list[dict[str, Any]]:
    """For each level, bottom first: its latest traffic across both boundaries and its belief state."""
    panels = []
    for v in levels:
        above = boundaries[v.above]
        below = boundaries[v.below] if v.below is not None else None
        state = describe_body(v.level) if below is None else describe_state(v.level, v.level.state)
        panels.append(
            {
                "name": v.name,
                "percept_below": None if below is None else format_value(_last(below.percepts)),
                "command_below": None if below is None else format_value(_last(below.commands)),
                "percept_up": format_value(_last(above.percepts)),
                "command_above": format_value(_last(above.commands)),
                "state": state,
            }
        )
    return panels
