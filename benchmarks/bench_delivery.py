"""Body ticks per second for the delivery robot over many runs of the default plan.

Prints, as medians over several repeats (the machines are shared and noisy):

* the full three-level hierarchy with trace recording on (the headline figure);
* the same with recording off;
* the body alone, replaying the steering commands of a full run;
* the plain reference implementation in ``reference_plain.py``, measured in
  the same process, and the ratio of the headline figure to it.

Usage: python benchmarks/bench_delivery.py [--runs 200] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import reference_plain
from situated import Runner
from situated.delivery import DeliveryBody, delivery_robot, plan_finished
from situated.scenario import load_scenario


def ticks_per_second(job: Callable[[], int], runs: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        ticks = sum(job() for _ in range(runs))
        rates.append(ticks / (time.perf_counter() - start))
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200, help="runs of the default plan per repeat")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    sc = load_scenario("default")

    def full(*, record: bool) -> Callable[[], int]:
        def job() -> int:
            top = delivery_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle)
            return Runner(top, record=record).run(5000, plan_finished).ticks

        return job

    probe = Runner(delivery_robot(sc.world, sc.plan))
    probe.run(5000, plan_finished)
    script = probe.boundary("body").commands.data

    def body_alone() -> int:
        body = DeliveryBody(sc.world, sc.body)
        sense, act = body.sense, body.act
        for command in script:
            sense()
            act(command)
        return len(script)

    figures = {
        "hierarchy, traces on": ticks_per_second(full(record=True), args.runs, args.repeats),
        "hierarchy, traces off": ticks_per_second(full(record=False), args.runs, args.repeats),
        "body alone": ticks_per_second(body_alone, args.runs, args.repeats),
        "plain reference (no traces)": ticks_per_second(reference_plain.run, args.runs, args.repeats),
    }
    print(
        f"default plan: {len(script)} body ticks per run, {args.runs} runs x {args.repeats} repeats (median)"
    )
    for name, rate in figures.items():
        print(f"  {name:<28} {rate:>10,.0f} body ticks/s")
    ratio = figures["hierarchy, traces on"] / figures["plain reference (no traces)"]
    print(f"  hierarchy with traces / plain reference: {ratio:.2f}x")


if __name__ == "__main__":
    main()
