"""Microseconds per tick for the delivery robot's middle and top layers as the seed's rules.

Runs plans in the default world through the real hierarchy, once with both
controller layers as rule programs and once with the Python layers, in the
same process, and prints medians over repeats:

* µs per tick of the whole run (body included), for rules and for Python;
* µs per tick of the two controller layers, the whole run less the body alone
  (the body replaying the same steering).

The plans are the default plan (4 locations) and the same repeated 10 and
1,000 times (40 and 4,000 locations); each row says how many ticks it ran.
A tick's cost should not depend on either. Building the engines (checking
and compiling the programs) is timed apart; each whole run starts with a
reset, which builds fresh engines from the compiled programs.

    python benchmarks/bench_rules.py [--repeats 7] [--ticks 20000]

``--ticks`` caps the runs (the 4,000-location plan takes about 280,000 ticks
to finish); ``--ticks 0`` runs every plan to its end.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Sequence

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


def whole(top: VirtualBody[PlanReport, None], steps: int) -> Callable[[], int]:
    def job() -> int:
        runner = Runner(top, record=True)
        runner.reset()
        return runner.run(steps, plan_finished).ticks

    return job


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--ticks", type=int, default=20000, help="cap on a run's ticks (0: none)")
    args = parser.parse_args()
    sc = load_scenario("default")
    steps = args.ticks or 10**9

    start = time.perf_counter()
    rule_robot(sc.world, sc.plan)
    build_ms = (time.perf_counter() - start) * 1e3
    print(f"building the rule engines: {build_ms:.0f} ms (once); median of {args.repeats} runs")
    columns = ("locations", "ticks", "rules", "Python", "body", "rules-body", "Py-body")
    widths = (9, 7, 8, 8, 6, 10, 8)
    print(" ".join(f"{c:>{w}}" for c, w in zip(columns, widths, strict=True)))
    for times in (1, 10, 1000):
        plan: Sequence[str] = list(sc.plan) * times
        rules_top = rule_robot(sc.world, plan)
        python_top = delivery_robot(sc.world, plan)
        probe = Runner(delivery_robot(sc.world, plan))
        probe.run(steps, plan_finished)
        script = probe.boundary("body").commands.data

        def body_alone(script: list[object] = script) -> int:
            body = DeliveryBody(sc.world)
            for command in script:
                body.sense()
                body.act(command)  # type: ignore[arg-type]
            return len(script)

        repeats = args.repeats if len(script) <= 50_000 else 1
        rules = per_tick(whole(rules_top, steps), repeats)
        python = per_tick(whole(python_top, steps), repeats)
        body = per_tick(body_alone, repeats)
        print(
            f"{len(plan):9d} {len(script):7d} {rules:8.1f} {python:8.1f} {body:6.1f}"
            f" {rules - body:10.1f} {python - body:8.1f}"
        )
    print("(us per tick; rules-body and Py-body: the two controller layers alone)")


if __name__ == "__main__":
    main()
