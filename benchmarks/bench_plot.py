"""Seconds to draw `situated run`'s plot of a long run: the default plan repeated 250 times.

The run (about 55,000 ticks) is simulated once; then the plot is drawn and
written as `situated run` does it (the path taken from the body's percepts,
the figure built, the PNG written), several times. Prints, as medians over the
repeats, the wall time and CPU time of a plot (CPU time is the steadier on a
shared machine), the time to build the figure before it is drawn, and how many
of the path's points were drawn after thinning.

For scale, the plot as it was drawn before (every tick's segment in a
LineCollection, no labels: ``reference_plot`` below) is measured in the same
repeats, taking turns, and the ratio of the two is printed; so is the same
picture written with matplotlib's default rendering settings (hinted glyphs,
the path rasterized in one piece: ``default_rendering`` below), which
``plot_path`` changes. The first plot of
each, which imports matplotlib and loads its fonts, is not counted.

Usage: python benchmarks/bench_plot.py [--repeats 7] [--loops 250]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from situated import Runner
from situated.delivery import BodyPercept, delivery_robot, plan_finished
from situated.delivery.plot import RunPath, Visit, drawn_vertices, path_figure, plot_path
from situated.delivery.scenario import load_scenario
from situated.world import World


def reference_plot(world: World, percepts: Sequence[BodyPercept], path: Path) -> None:
    """The plot before it explained itself: one LineCollection segment per tick, walls, locations."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for seg in world.walls.values():
        ax.plot([seg.start.x, seg.end.x], [seg.start.y, seg.end.y], color="black", linewidth=2.5)
    for name, p in world.locations.items():
        ax.plot(p.x, p.y, marker="o", color="tab:green", markersize=6)
        ax.annotate(name, (p.x, p.y), textcoords="offset points", xytext=(5, 5), fontsize=9)
    xs = [world.start.x, *(p.x for p in percepts)]
    ys = [world.start.y, *(p.y for p in percepts)]
    whisk = [False, *(p.whisker for p in percepts)]
    segments = [((xs[i], ys[i]), (xs[i + 1], ys[i + 1])) for i in range(len(xs) - 1)]
    colours = ["tab:red" if whisk[i + 1] else "tab:blue" for i in range(len(segments))]
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.6))
    ax.legend(handles=[], loc="best", fontsize=8)
    ax.set_title("Simulation of the Robot")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.margins(0.08)
    ax.grid(visible=True, alpha=0.3)
    fig.savefig(path, format="png")


def default_rendering(world: World, run: RunPath, path: Path) -> None:
    """``plot_path`` without its rendering settings: the same figure, saved as matplotlib would."""
    fig = path_figure(world, run)
    fig.savefig(path, format="png", pil_kwargs={"compress_level": 1})


def timed(job: object) -> tuple[float, float]:
    """Wall and CPU seconds of ``job()``."""
    c0, t0 = time.process_time(), time.perf_counter()
    job()  # type: ignore[operator]
    return time.perf_counter() - t0, time.process_time() - c0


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

    def run_path() -> RunPath:
        return RunPath.from_percepts(
            percepts,
            plan=plan,
            arrived=arrived,
            outcome="plan finished",
            ticks=runner.tick,
            world_name=sc.source,
            arrive_within=sc.middle.arrive_within,
        )

    walls: list[float] = []
    cpus: list[float] = []
    figures: list[float] = []
    before: list[float] = []
    defaults: list[float] = []
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "path.png"
        for repeat in range(args.repeats + 1):
            wall, cpu = timed(lambda: plot_path(sc.world, run_path(), out))
            figure, _ = timed(lambda: path_figure(sc.world, run_path()))
            _, reference = timed(lambda: reference_plot(sc.world, percepts, out))
            _, default = timed(lambda: default_rendering(sc.world, run_path(), out))
            if repeat:  # the first of each imports matplotlib and loads its fonts
                walls.append(wall)
                cpus.append(cpu)
                figures.append(figure)
                before.append(reference)
                defaults.append(default)
    drawn = drawn_vertices(path_figure(sc.world, run_path()))
    print(
        f"default plan x {args.loops}: {runner.tick:,} ticks (simulated in {simulated:.2f} s),"
        f" {args.repeats} repeats (median), load average {os.getloadavg()[0]:.2f}"
    )
    print(f"  plot, wall clock     {statistics.median(walls):6.3f} s")
    print(f"  plot, CPU            {statistics.median(cpus):6.3f} s")
    print(f"  figure, built        {statistics.median(figures):6.3f} s (wall clock, before it is drawn)")
    print(f"  reference plot, CPU  {statistics.median(before):6.3f} s (the plot as it was before)")
    ratio = statistics.median(c / b for c, b in zip(cpus, before, strict=True))
    print(f"  plot / reference     {ratio:6.2f}x CPU (median of the repeats' ratios)")
    print(f"  default rendering    {statistics.median(defaults):6.3f} s CPU (matplotlib's settings)")
    ratio = statistics.median(c / d for c, d in zip(cpus, defaults, strict=True))
    print(f"  plot / default       {ratio:6.2f}x CPU (median of the repeats' ratios)")
    print(f"  points drawn: {drawn:,} for {len(percepts):,} ticks ({drawn / max(1, len(percepts)):.1%})")


if __name__ == "__main__":
    main()
