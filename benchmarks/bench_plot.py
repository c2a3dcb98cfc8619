"""Seconds to draw `situated run`'s plot of a long run: the default plan repeated 250 times.

The run (about 55,000 ticks) is simulated once; then the plot is drawn and
written as `situated run` does it (the path taken from the body's percepts,
the figure built, the PNG saved), several times. Prints the median wall time
and CPU time of a plot (CPU time is the steadier on a shared machine), the
parts, and how many of the path's points were drawn after thinning.

Usage: python benchmarks/bench_plot.py [--repeats 7] [--loops 250]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from situated import Runner
from situated.delivery import delivery_robot, plan_finished
from situated.plot import RunPath, Visit, drawn_vertices, path_figure
from situated.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--loops", type=int, default=250, help="times the default plan is repeated")
    args = parser.parse_args()
    sc = load_scenario("default")
    plan = sc.plan * args.loops
    runner = Runner(delivery_robot(sc.world, plan, body=sc.body, middle=sc.middle))
    started = time.perf_counter()
    runner.run(10**7, plan_finished)
    simulated = time.perf_counter() - started
    percepts = runner.boundaries[0].percepts.data
    reports = runner.boundaries[-1].percepts
    arrived = tuple(
        Visit(r.arrived, t, percepts[t - 1].x, percepts[t - 1].y) for t, r in reports.items() if r.arrived
    )
    path_figure(sc.world, RunPath.from_percepts(percepts[:10]))  # imports matplotlib: not part of the figure

    parts: dict[str, list[float]] = {"path from percepts": [], "figure": [], "PNG": [], "plot (wall)": []}
    cpu: list[float] = []
    drawn = 0
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "path.png"
        for _ in range(args.repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            run = RunPath.from_percepts(
                percepts,
                plan=plan,
                arrived=arrived,
                outcome="plan finished",
                world_name=sc.source,
                arrive_within=sc.middle.arrive_within,
            )
            t1 = time.perf_counter()
            fig = path_figure(sc.world, run)
            t2 = time.perf_counter()
            fig.savefig(out, format="png")
            t3, c3 = time.perf_counter(), time.process_time()
            parts["path from percepts"].append(t1 - t0)
            parts["figure"].append(t2 - t1)
            parts["PNG"].append(t3 - t2)
            parts["plot (wall)"].append(t3 - t0)
            cpu.append(c3 - c0)
            drawn = drawn_vertices(fig)
    print(
        f"default plan x {args.loops}: {runner.tick:,} ticks (simulated in {simulated:.2f} s),"
        f" {args.repeats} repeats (median), load average {os.getloadavg()[0]:.2f}"
    )
    for name, values in parts.items():
        print(f"  {name:<20} {statistics.median(values):7.3f} s")
    print(f"  {'plot (CPU)':<20} {statistics.median(cpu):7.3f} s")
    print(f"  points drawn: {drawn:,} of {len(percepts):,} ({drawn / max(1, len(percepts)):.1%})")


if __name__ == "__main__":
    main()
