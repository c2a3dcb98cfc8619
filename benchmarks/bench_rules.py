"""Microseconds per tick for the delivery robot's middle and top layers as the seed's rules.

Runs the default plan in the default world through the real hierarchy, once
with both controller layers as rule programs and once with the Python
layers, in the same process, and prints medians over repeats:

* µs per tick of the whole run (body included), for rules and for Python;
* µs per tick of the body alone, replaying the same steering;
* µs per tick of the two controller layers, the whole run less the body.

Building the engines (parsing and compiling the programs) is timed apart;
each whole run starts with a reset, which builds fresh engines from the
cached, already checked programs.

    python benchmarks/bench_rules.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

from situated import Runner, VirtualBody
from situated.delivery import DeliveryBody, PlanReport, delivery_robot, plan_finished
from situated.delivery.rules import rule_robot
from situated.scenario import load_scenario


def per_tick(job: Callable[[], int], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        ticks = job()
        times.append((time.perf_counter() - start) / ticks * 1e6)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    sc = load_scenario("default")

    start = time.perf_counter()
    rules_top = rule_robot(sc.world, sc.plan)
    build_ms = (time.perf_counter() - start) * 1e3
    python_top = delivery_robot(sc.world, sc.plan)

    def whole(top: VirtualBody[PlanReport, None]) -> Callable[[], int]:
        def job() -> int:
            runner = Runner(top)
            runner.reset()
            return runner.run(5000, plan_finished).ticks

        return job

    probe = Runner(delivery_robot(sc.world, sc.plan))
    probe.run(5000, plan_finished)
    script = probe.boundary("body").commands.data

    def body_alone() -> int:
        body = DeliveryBody(sc.world)
        for command in script:
            body.sense()
            body.act(command)
        return len(script)

    resets = []
    for _ in range(args.repeats):
        runner = Runner(rules_top)
        start = time.perf_counter()
        runner.reset()
        resets.append((time.perf_counter() - start) * 1e3)
    reset_ms = statistics.median(resets)

    rules = per_tick(whole(rules_top), args.repeats)
    python = per_tick(whole(python_top), args.repeats)
    body = per_tick(body_alone, args.repeats)
    print(f"default plan, {len(script)} ticks, median of {args.repeats} runs")
    print(f"  building the rule engines: {build_ms:.0f} ms (once)")
    print(f"  a reset (fresh engines):   {reset_ms:.1f} ms, in every whole run below")
    print(f"  whole run, rule layers:    {rules:8.1f} us/tick")
    print(f"  whole run, Python layers:  {python:8.1f} us/tick")
    print(f"  body alone:                {body:8.1f} us/tick")
    print(f"  middle + top as rules:     {rules - body:8.1f} us/tick")
    print(f"  middle + top in Python:    {python - body:8.1f} us/tick")


if __name__ == "__main__":
    main()
