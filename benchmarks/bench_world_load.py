"""What a world costs: loading large world files, memory per wall, and one huge wall added to a running world.

Prints, for generated world files of 10,000 to 100,000 walls (half plain
walls, half the edges of 4-corner obstacles):

* the time ``load_scenario`` takes, and the file's size;
* bytes per wall: the peak while loading and what the loaded world keeps, and
  what the wall grid a body builds keeps (tracemalloc, in a second load);
* the time to add one wall from (-1e6, -1e6) to (1e6, 1e6) to a world whose
  grid is built (as the viewer does), and to build the batched engine's wall
  index afterwards; and the time to add 3,000 obstacles one at a time.

Run: ``python benchmarks/bench_world_load.py [--sizes 10000,100000]``.
The figures are medians of ``--repeats`` runs (the timings; memory does not vary).
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

from situated.batch._engine import wall_index
from situated.delivery import DeliveryBody
from situated.delivery.scenario import load_scenario
from situated.world import World


def world_file(path: Path, walls: int, seed: int = 0) -> None:
    """Write a world of ``walls`` walls in a 2,000-unit square: half plain walls, half box obstacles."""
    rng = random.Random(seed)  # noqa: S311 - generated worlds, not secrets
    lines = ["walls:"]
    for _ in range(walls // 2):
        x, y = rng.uniform(0, 2000), rng.uniform(0, 2000)
        lines.append(
            f"  - [[{x:.2f}, {y:.2f}], [{x + rng.uniform(-8, 8):.2f}, {y + rng.uniform(-8, 8):.2f}]]"
        )
    lines.append("obstacles:")
    for _ in range(walls // 8):
        x, y, w = rng.uniform(0, 2000), rng.uniform(0, 2000), rng.uniform(1, 5)
        corners = [(x, y), (x + w, y), (x + w, y + w), (x, y + w)]
        lines.append(f"  - corners: [{', '.join(f'[{cx:.2f}, {cy:.2f}]' for cx, cy in corners)}]")
    lines.append("locations: {a: [1000, 1000]}")
    path.write_text("\n".join(lines) + "\n")


def seconds(job: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        job()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def memory(path: Path) -> tuple[float, float, float, int]:
    """Peak and kept bytes per wall of loading ``path``, the grid's bytes per wall, and the wall count."""
    tracemalloc.start()
    sc = load_scenario(path)
    kept, peak = tracemalloc.get_traced_memory()
    walls = len(sc.world.walls)
    DeliveryBody(sc.world).sense()  # builds the grid
    grid = tracemalloc.get_traced_memory()[0] - kept
    tracemalloc.stop()
    return peak / walls, kept / walls, grid / walls, walls


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10000,50000,100000", help="comma-separated wall counts")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        for size in (int(s) for s in args.sizes.split(",")):
            path = Path(tmp) / f"w{size}.yaml"
            world_file(path, size)
            took = seconds(lambda path=path: load_scenario(path), args.repeats)
            peak, kept, grid, walls = memory(path)
            print(
                f"{walls:>7,} walls ({path.stat().st_size / 1e6:4.1f} MB): load {took:6.2f} s;"
                f" bytes per wall: {peak:,.0f} peak, {kept:,.0f} kept, {grid:,.0f} in the wall grid"
            )

    def huge_wall() -> None:
        world = load_scenario("default").world
        body = DeliveryBody(world)
        body.sense()  # the grid is built
        start = time.perf_counter()
        world.add_wall((-1e6, -1e6), (1e6, 1e6))
        body.sense()  # and used
        timings["add"].append(time.perf_counter() - start)
        start = time.perf_counter()
        wall_index(world, 1.0, 6.0)
        timings["index"].append(time.perf_counter() - start)

    timings: dict[str, list[float]] = {"add": [], "index": []}
    wall_index(load_scenario("default").world, 1.0, 6.0)  # compile or load the kernels outside the timings
    for _ in range(args.repeats):
        huge_wall()
    add, index = (statistics.median(timings[key]) * 1e3 for key in ("add", "index"))
    print(f"one wall (-1e6, -1e6)-(1e6, 1e6) added to the default world: {add:.2f} ms")
    print(f"the batched engine's wall index of that world, built afresh: {index:.1f} ms")

    def obstacles() -> None:
        world = World()
        DeliveryBody(world).sense()
        for i in range(3000):
            x, y = (i % 60) * 10.0, (i // 60) * 10.0
            world.add_obstacle([(x, y), (x + 3, y), (x + 3, y + 3), (x, y + 3)])

    print(f"3,000 obstacles added one at a time: {seconds(obstacles, args.repeats):.2f} s")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
