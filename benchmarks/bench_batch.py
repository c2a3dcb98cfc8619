"""Robot-ticks per second of the batched engine: N robots in the default world, and 2 against 10,000 walls.

Run: ``python benchmarks/bench_batch.py [--repeats 5]``. The kernel is compiled
(or loaded from numba's cache) before anything is timed.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from situated.batch import Batch, RobotSpec
from situated.batch.worlds import office_floor
from situated.scenario import load_scenario
from situated.world import Pose, World


def rate(make: callable, ticks: int, repeats: int) -> float:  # type: ignore[valid-type]
    rates = []
    for _ in range(repeats):
        batch = make()
        start = time.perf_counter()
        batch.run(ticks)
        elapsed = time.perf_counter() - start
        stepped = np.where(batch.end_tick > 0, batch.end_tick, batch.tick).sum()
        rates.append(stepped / elapsed)
    return statistics.median(rates)


def default_batch(n: int) -> Batch:
    sc = load_scenario("default")
    rng = np.random.default_rng(n)
    # Starts scattered round the world's start, whole-degree headings as in world files.
    starts = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.integers(0, 360, n)])
    return Batch.replicate(sc.world, sc.plan * 5, n, starts=starts)


def floor_batch(world: World, n: int) -> Batch:
    rng = np.random.default_rng(0)
    names = sorted(world.locations)
    robots = []
    for _ in range(n):
        p = world.locations[names[rng.integers(len(names))]]
        plan = tuple(names[j] for j in rng.integers(len(names), size=5))
        robots.append(RobotSpec(plan, start=Pose(p.x, p.y, float(rng.integers(0, 360)))))
    return Batch(world, robots)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    default_batch(4).run(10)  # compile or load the kernel outside the timings
    for n in (1, 64, 4096, 65536):
        r = rate(lambda n=n: default_batch(n), 1400, args.repeats if n < 65536 else max(1, args.repeats // 2))
        print(f"default world, N = {n:>6,}: {r:>14,.0f} robot-ticks/s")
    floor = office_floor(50, 50)
    two = rate(lambda: default_batch(4096), 1400, args.repeats)
    many = rate(lambda: floor_batch(floor, 4096), 1400, args.repeats)
    print(f"2 walls, N = 4,096:      {two:>14,.0f} robot-ticks/s")
    label = f"{len(floor.walls):,} walls (office floor), N = 4,096:"
    print(f"{label} {many:>14,.0f} robot-ticks/s ({many / two:.2f} of 2 walls)")


if __name__ == "__main__":
    main()
