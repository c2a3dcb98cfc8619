"""Body ticks per second for the delivery robot over many runs of the default plan.

Prints, as medians over several repeats (the machines are shared and noisy;
the configurations alternate within each repeat):

* the full three-level hierarchy with trace recording on (the headline figure);
* the same with recording off;
* the body alone, replaying the steering commands of a full run;
* the plain reference implementation in ``reference_plain.py``, measured in
  the same process, and the ratio of the headline figure to it.

Usage: python benchmarks/bench_delivery.py [--runs 200] [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import reference_plain
from situated import Runner
from situated.delivery import DeliveryBody, delivery_robot, plan_finished
from situated.delivery.scenario import load_scenario


def rate(job: Callable[[], int], runs: int) -> float:
    start = time.perf_counter()
    ticks = sum(job() for _ in range(runs))
    return ticks / (time.perf_counter() - start)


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

    jobs = {
        "hierarchy, traces on": full(record=True),
        "hierarchy, traces off": full(record=False),
        "body alone": body_alone,
        "plain reference (no traces)": reference_plain.run,
    }
    # The configurations take turns within each repeat, so a change in the
    # machine's load hits them all alike and the ratio stays meaningful.
    rates: dict[str, list[float]] = {name: [] for name in jobs}
    ratios = []
    for _ in range(args.repeats):
        for name, job in jobs.items():
            rates[name].append(rate(job, args.runs))
        ratios.append(rates["hierarchy, traces on"][-1] / rates["plain reference (no traces)"][-1])
    shape = f"{args.runs} runs x {args.repeats} repeats (median), load average {os.getloadavg()[0]:.2f}"
    print(f"default plan: {len(script)} body ticks per run, {shape}")
    for name, values in rates.items():
        print(f"  {name:<28} {statistics.median(values):>10,.0f} body ticks/s")
    print(f"  hierarchy with traces / plain reference: {statistics.median(ratios):.2f}x (median of repeats)")


if __name__ == "__main__":
    main()
