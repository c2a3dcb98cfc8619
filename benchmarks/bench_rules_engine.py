"""Microseconds per tick of the seed's middle and top layers as rules, in situated's rule engine.

The delivery robot follows the default plan in the default world: a small
body written here feeds the middle layer's engine its percepts every tick,
the top layer's engine gets ``arrived`` and sends ``goal_pos`` down, and the
middle layer's ``steer`` moves the body. The figure is the median over
several repeats of the time per tick spent in the two engines (the body is
timed separately and left out).

    python benchmarks/bench_rules_engine.py [--ticks 1000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from situated.rules import Engine, load_program, program_path

WALLS = (((20.0, 0.0), (30.0, 20.0)), ((70.0, -5.0), (70.0, 25.0)))
LOCATIONS = {"mail": (-5.0, 10.0), "o103": (50.0, 10.0), "o109": (100.0, 10.0), "storage": (101.0, 51.0)}


def _orient(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _crosses(p: tuple[float, float], q: tuple[float, float]) -> bool:
    for r, s in WALLS:
        d1, d2 = _orient(r, s, p), _orient(r, s, q)
        d3, d4 = _orient(p, q, r), _orient(p, q, s)
        if d1 * d2 < 0 and d3 * d4 < 0:
            return True
    return False


class Body:
    """The book's body: turn 18 degrees or not, move 1; a whisker 30 degrees right, length 6."""

    def __init__(self) -> None:
        self.x, self.y, self.heading = 0.0, 0.0, 90.0

    def whisker(self) -> bool:
        a = math.radians(self.heading - 30)
        return _crosses((self.x, self.y), (self.x + 6 * math.cos(a), self.y + 6 * math.sin(a)))

    def act(self, steer: str) -> None:
        self.heading = (self.heading + {"left": 18, "straight": 0, "right": -18}[steer]) % 360
        a = math.radians(self.heading)
        self.x += math.cos(a)
        self.y += math.sin(a)


def run(ticks: int) -> tuple[float, float, int]:
    """(seconds in the engines, seconds in the body, goals the top layer set)."""
    middle = Engine(load_program([program_path("delivery_middle.pl"), program_path("delivery_missing.pl")]))
    top = Engine(
        load_program([program_path("delivery_top.pl"), program_path("delivery_startup.pl")]),
        externals={"at/2": LOCATIONS.items},
    )
    steer_q = middle.compile_query("steer(D, T)")
    arrived_q = middle.compile_query("arrived(T)")
    goal_q = top.compile_query("val(goal_pos, C, T)")
    body = Body()
    rules = physics = 0.0
    goals: list[object] = []
    clock = time.perf_counter
    for t in range(1, ticks + 1):
        t0 = clock()
        whisker = body.whisker()
        t1 = clock()
        middle.begin_tick(t)
        middle.add_fact("whisker_sensor", ("on" if whisker else "off", t))
        middle.add_fact("robot_pos", ((body.x, body.y), t))
        middle.assign_input("compass", body.heading)
        arrived = arrived_q.holds(T=t)
        top.begin_tick(t)
        if arrived:
            top.add_fact("arrived", (t,))
        goal = goal_q.first(T=t)
        if goal is not None:
            if not goals or goals[-1] != goal["C"]:
                goals.append(goal["C"])
            middle.assign_input("goal_pos", goal["C"])
        answer = steer_q.first(T=t)
        steer = "straight" if answer is None else str(answer["D"])
        t2 = clock()
        body.act(steer)
        t3 = clock()
        rules += t2 - t1
        physics += (t1 - t0) + (t3 - t2)
    return rules, physics, len(goals)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    per_tick = []
    goals = 0
    for _ in range(args.repeats):
        rules, _, goals = run(args.ticks)
        per_tick.append(rules / args.ticks * 1e6)
    print(f"rules engine, middle + top layers: {statistics.median(per_tick):.1f} µs/tick (median)")
    print(f"  best {min(per_tick):.1f} µs/tick; {args.ticks} ticks x {args.repeats}; goals set: {goals}")


if __name__ == "__main__":
    main()
