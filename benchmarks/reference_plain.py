"""A plain reference implementation of the delivery robot: one function, no framework, no traces.

It is the fastest straightforward Python we know for the book's robot and
plan: locals only, every wall tested every tick, the middle and top layers
folded into the loop. ``bench_delivery.py`` runs it in the same process as
situated, so the two figures can be compared as a ratio on a noisy machine.
"""

from __future__ import annotations

import math

WALLS = (((20.0, 0.0), (30.0, 20.0)), ((70.0, -5.0), (70.0, 25.0)))
LOCATIONS = {"mail": (-5.0, 10.0), "o103": (50.0, 10.0), "o109": (100.0, 10.0), "storage": (101.0, 51.0)}
PLAN = ("o109", "storage", "o109", "o103")


def _cross(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float) -> bool:
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    return d1 * d2 <= 0 and d3 * d4 <= 0


def run(max_ticks: int = 5000) -> int:  # noqa: C901 - one fused loop is the point
    """Run the default plan; return the number of body ticks."""
    cos, sin, radians, atan2, degrees, hypot = (
        math.cos,
        math.sin,
        math.radians,
        math.atan2,
        math.degrees,
        math.hypot,
    )
    x, y, heading = 0.0, 0.0, 90.0
    to_do = list(PLAN)
    goal: tuple[float, float] | None = None
    tick = 0
    while tick < max_ticks:
        tick += 1
        a = radians(heading - 30)
        ex, ey = x + 6 * cos(a), y + 6 * sin(a)
        whisker = False
        for (cx, cy), (dx, dy) in WALLS:
            if _cross(x, y, ex, ey, cx, cy, dx, dy):
                whisker = True
                break
        if goal is None or hypot(goal[0] - x, goal[1] - y) < 3.0:
            if not to_do:
                return tick
            goal = LOCATIONS[to_do.pop(0)]
        if whisker:
            heading += 18
        else:
            d = (degrees(atan2(goal[1] - y, goal[0] - x)) - heading + 540) % 360 - 180
            if d > 11:
                heading += 18
            elif d < -11:
                heading -= 18
        heading %= 360
        a = radians(heading)
        nx, ny = x + cos(a), y + sin(a)
        for (cx, cy), (dx, dy) in WALLS:
            if _cross(x, y, nx, ny, cx, cy, dx, dy):
                return tick
        x, y = nx, ny
    return max_ticks
