"""A plain reference implementation of the delivery robot: no framework, no traces.

It is what a careful programmer writes in an afternoon: one class per layer,
tuples for percepts, every wall tested every tick. ``bench_delivery.py`` runs
it in the same process as situated, so the two figures can be compared as a
ratio on a noisy machine.
"""

from __future__ import annotations

import math

WALLS = (((20.0, 0.0), (30.0, 20.0)), ((70.0, -5.0), (70.0, 25.0)))
LOCATIONS = {"mail": (-5.0, 10.0), "o103": (50.0, 10.0), "o109": (100.0, 10.0), "storage": (101.0, 51.0)}
PLAN = ("o109", "storage", "o109", "o103")


def _orient(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _on(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> bool:
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


def _cross(
    p: tuple[float, float], q: tuple[float, float], r: tuple[float, float], s: tuple[float, float]
) -> bool:
    d1 = _orient(*r, *s, *p)
    d2 = _orient(*r, *s, *q)
    d3 = _orient(*p, *q, *r)
    d4 = _orient(*p, *q, *s)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return True
    return (
        (d1 == 0 and _on(*r, *s, *p))
        or (d2 == 0 and _on(*r, *s, *q))
        or (d3 == 0 and _on(*p, *q, *r))
        or (d4 == 0 and _on(*p, *q, *s))
    )


class Body:
    def __init__(self) -> None:
        self.x, self.y, self.heading, self.crashed = 0.0, 0.0, 90.0, False

    def percept(self) -> tuple[float, float, float, bool, bool]:
        a = math.radians(self.heading - 30)
        end = (self.x + 6 * math.cos(a), self.y + 6 * math.sin(a))
        whisker = any(_cross((self.x, self.y), end, w0, w1) for w0, w1 in WALLS)
        return self.x, self.y, self.heading, whisker, self.crashed

    def do(self, steer: str) -> None:
        if self.crashed:
            return
        h = (self.heading + {"left": 18, "straight": 0, "right": -18}[steer]) % 360
        a = math.radians(h)
        nxt = (self.x + math.cos(a), self.y + math.sin(a))
        if any(_cross((self.x, self.y), nxt, w0, w1) for w0, w1 in WALLS):
            self.crashed = True
            return
        (self.x, self.y), self.heading = nxt, h


class Middle:
    def __init__(self, body: Body) -> None:
        self.body, self.goal = body, None

    def arrived(self) -> bool:
        x, y, _, _, _ = self.body.percept()
        return self.goal is not None and math.hypot(self.goal[0] - x, self.goal[1] - y) < 3.0

    def do(self, goal: tuple[float, float]) -> None:
        x, y, compass, whisker, _ = self.body.percept()
        self.goal = goal
        if whisker:
            steer = "left"
        else:
            d = (math.degrees(math.atan2(goal[1] - y, goal[0] - x)) - compass + 540) % 360 - 180
            steer = "left" if d > 11 else "right" if d < -11 else "straight"
        self.body.do(steer)


def run(max_ticks: int = 5000) -> int:
    """Run the default plan; return the number of body ticks."""
    middle = Middle(Body())
    to_do = list(PLAN)
    goal = None
    for tick in range(1, max_ticks + 1):
        if goal is None or middle.arrived():
            if not to_do:
                return tick
            goal = LOCATIONS[to_do.pop(0)]
        middle.do(goal)
        if middle.body.crashed:
            return tick
    return max_ticks
