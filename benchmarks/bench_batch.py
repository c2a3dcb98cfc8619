"""Robot-ticks per second of the batched engine: N robots in the default world, and 2 against 10,000 walls.

Run: ``python benchmarks/bench_batch.py [--repeats 5] [--events-only]``.

* The kernel is compiled (or loaded from numba's cache) and every batch is
  built before its clock starts: the figures are stepping only.
* A robot-tick is a tick at which a robot was still going: a robot that
  finishes, crashes or times out stops counting at its last tick.
* Each figure is the median over ``--repeats`` runs (half as many at N = 65,536).
  Beside the wall-clock rate (the targets' measure) is the rate per CPU-second
  the process got (both cores' time added up): on a machine that others are
  using too, it says what the engine does with the time it is given.
* The 10,000-wall world is a 50 x 50 office floor whose doors (14 of each
  room's 20 units) let the delivery robot through; each robot tours 60
  neighbouring rooms, so robots drive among walls for over 1,000 ticks
  instead of crashing within a few dozen. Its runs alternate with the
  two-wall runs, and the ratio is the median of the pairs' ratios, so a
  change in the machine's load hits both sides alike.
* With events: the same batches in a scripted world one of whose walls moves
  every 100 ticks (one event every 200 ticks shifts it a unit east, another
  moves it back), against the same world without events, run alternately; the
  ratio is the median of the pairs' ratios. In the office floor the wall is
  one of a room's in the middle of the floor. Beside it, the same world
  without events run in calls of 100 ticks: what splitting the run at the
  events costs by itself.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from situated.batch import Batch, RobotSpec
from situated.batch.worlds import office_floor
from situated.delivery.scenario import load_scenario
from situated.geometry import Point
from situated.world import Pose, World
from situated.world_script import MoveWall, ScriptEvent, WorldScript

TICKS = 1400
ROOMS = 50
STEPS = ((1, 0), (0, 1), (-1, 0), (0, -1))


def rate(batch: Batch, ticks: int = TICKS, call: int | None = None) -> tuple[float, float]:
    """Robot-ticks per second and per CPU-second of running ``ticks`` ticks (in calls of ``call``)."""
    start, cpu = time.perf_counter(), time.process_time()
    if call is None:
        batch.run(ticks)
    else:
        for _ in range(ticks // call):
            batch.run(call)
    elapsed, used = time.perf_counter() - start, time.process_time() - cpu
    stepped = float(np.where(batch.end_tick > 0, batch.end_tick, batch.tick).sum())
    return stepped / elapsed, stepped / max(used, 1e-9)


def medians(rates: list[tuple[float, float]]) -> tuple[float, float]:
    """The median of each column."""
    return statistics.median(r for r, _ in rates), statistics.median(c for _, c in rates)


def median_rate(make: Callable[[], Batch], repeats: int) -> tuple[float, float]:
    """The median rates of ``repeats`` runs, each on a fresh batch."""
    return medians([rate(make()) for _ in range(repeats)])


def shifting(world: World, wall_id: str) -> WorldScript:
    """Events moving ``wall_id`` a unit east at ticks 100, 300, ... and back at 200, 400, ...."""
    seg = world.walls[wall_id]
    east = MoveWall(wall_id, Point(seg.start.x + 1, seg.start.y), Point(seg.end.x + 1, seg.end.y))
    back = MoveWall(wall_id, seg.start, seg.end)
    return WorldScript((ScriptEvent(east, 100, 200), ScriptEvent(back, 200, 200)))


def default_batch(n: int, *, events: bool = False) -> Batch:
    """``n`` robots doing the default plan five times over, from starts scattered round the world's start.

    With ``events``, the wall ``wall-1`` moves every 100 ticks.
    """
    sc = load_scenario("default")
    rng = np.random.default_rng(n)
    # Whole-degree headings, as in world files.
    starts = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.integers(0, 360, n)])
    if not events:
        return Batch.replicate(sc.world, sc.plan * 5, n, starts=starts)
    poses = [Pose(float(x), float(y), float(h)) for x, y, h in starts.tolist()]
    specs = [RobotSpec(sc.plan * 5, start=p) for p in poses]
    return Batch(sc.world, specs, shifting(sc.world, "wall-1"))


def office_batch(world: World, n: int, legs: int = 60, *, events: bool = False) -> Batch:
    """``n`` robots, each touring ``legs`` neighbouring rooms of the office floor from a random room.

    With ``events``, a copy of the floor is used, one of whose walls in the middle moves every 100 ticks.
    """
    rng = np.random.default_rng(0)
    robots = []
    for _ in range(n):
        i, j = (int(v) for v in rng.integers(0, ROOMS, 2))
        start = world.locations[f"room-{i}-{j}"]
        plan = []
        for step in rng.integers(len(STEPS), size=legs).tolist():
            di, dj = STEPS[step]
            i, j = min(ROOMS - 1, max(0, i + di)), min(ROOMS - 1, max(0, j + dj))
            plan.append(f"room-{i}-{j}")
        robots.append(RobotSpec(tuple(plan), start=Pose(start.x, start.y, float(rng.integers(0, 360)))))
    if not events:
        return Batch(world, robots)
    copy = World(world.walls.values(), world.locations, world.start)
    middle = next(i for i, seg in copy.walls.items() if seg.start == Point(ROOMS * 10.0, ROOMS * 10.0))
    return Batch(copy, robots, shifting(copy, middle))


def with_events(name: str, make: Callable[..., Batch], repeats: int) -> None:
    """Print the rates with an event every 100 ticks, without, and without in calls of 100 ticks; ratios.

    Each ratio is the median of the ratios of runs made one after the other.
    """
    plain: list[tuple[float, float]] = []
    scripted: list[tuple[float, float]] = []
    split: list[tuple[float, float]] = []
    for _ in range(repeats):
        plain.append(rate(make(events=False)))
        scripted.append(rate(make(events=True)))
        split.append(rate(make(events=False), call=100))
    ratio = statistics.median(e[0] / p[0] for e, p in zip(scripted, plain, strict=True))
    split_ratio = statistics.median(e[0] / p[0] for e, p in zip(split, plain, strict=True))
    (rp, _), (re, _) = medians(plain), medians(scripted)
    print(f"{name}, N = 4,096, no events: {rp:>13,.0f} robot-ticks/s")
    print(f"{name}, N = 4,096, a wall moved every 100 ticks: {re:>13,.0f} robot-ticks/s")
    print(f"{name}, with events / without: {ratio:.2f}")
    print(f"{name}, no events but run in calls of 100 ticks / in one call: {split_ratio:.2f}")


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--events-only", action="store_true", help="only the figures with events")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    default_batch(4).run(10)  # compile or load the kernels outside the timings
    default_batch(4, events=True).run(110)
    floor = office_floor(ROOMS, ROOMS, door=14.0)
    if not args.events_only:
        without_events(floor, args.repeats)
    with_events("default world", lambda *, events: default_batch(4096, events=events), args.repeats)
    with_events("office floor", lambda *, events: office_batch(floor, 4096, events=events), args.repeats)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


def without_events(floor: World, repeats: int) -> None:
    """Print the rates in the default world at each N, and against the office floor's 10,000 walls."""
    for n in (1, 64, 4096, 65536):
        reps = repeats if n < 65536 else max(1, repeats // 2)
        r, c = median_rate(lambda n=n: default_batch(n), reps)
        print(f"default world (2 walls), N = {n:>6,}: {r:>13,.0f} robot-ticks/s ({c:,.0f} per CPU-s)")
    two: list[tuple[float, float]] = []
    many: list[tuple[float, float]] = []
    for _ in range(repeats):
        two.append(rate(default_batch(4096)))
        many.append(rate(office_batch(floor, 4096)))
    ratio = statistics.median(m[0] / t[0] for m, t in zip(many, two, strict=True))
    cpu_ratio = statistics.median(m[1] / t[1] for m, t in zip(many, two, strict=True))
    (r2, c2), (rm, cm) = medians(two), medians(many)
    print(f"2 walls (default world), N = 4,096: {r2:>12,.0f} robot-ticks/s ({c2:,.0f} per CPU-s)")
    label = f"{len(floor.walls):,} walls (office floor), N = 4,096:"
    print(f"{label} {rm:>11,.0f} robot-ticks/s ({cm:,.0f} per CPU-s)")
    print(f"10,000 walls / 2 walls: {ratio:.2f} (per CPU-s: {cpu_ratio:.2f})")


if __name__ == "__main__":
    main()
