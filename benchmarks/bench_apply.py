"""Milliseconds to check and apply a rule program from the page, and the tick rate of a rules session.

Times, each the median of a few runs, on the default world after 50 ticks:

* applying the shipped middle layer (``rules_apply``: parse, ``check_program``,
  build the layer, swap it in, keeping the fluent history);
* applying a program near the 128 KiB bound (the shipped middle layer with
  as many extra facts as fit);
* a rejected program (a syntax error), which is only parsed;
* ticks per second of ``Session.advance`` with the rules controller, the
  watchdog guarding each call, beside the same run without a session.

Both wall-clock and CPU (thread) milliseconds are printed: on a shared
machine the CPU figure is the steadier one.

    python benchmarks/bench_apply.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from situated import Runner
from situated.delivery import plan_finished
from situated.delivery.bundle import MAX_PROGRAM_BYTES, shipped_text
from situated.delivery.rules import rule_robot
from situated.delivery.scenario import load_scenario
from situated.web import ControllerKind, Session
from situated.web.frames import Watcher


def timed(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall-clock and CPU milliseconds of ``fn``."""
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.thread_time()
        fn()
        cpu.append((time.thread_time() - c) * 1000)
        wall.append((time.perf_counter() - w) * 1000)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    shipped = shipped_text("middle")
    big = shipped
    i = 0
    while len((big + f"pad({i}).\n").encode()) < MAX_PROGRAM_BYTES - 64:
        big += f"pad({i}).\n"
        i += 1
    broken = shipped.replace("steer(left, T) <- whisker_sensor(on, T).", "steer(left, T) <-")
    session = Session(load_scenario("default"), controller=ControllerKind.RULES, speed=None)
    session.advance(50)
    watcher = Watcher(1)

    def apply(text: str) -> Callable[[], None]:
        message = json.dumps({"type": "rules_apply", "layer": "middle", "text": text})

        def run() -> None:
            session.carry_out(message, watcher)
            reply = watcher.outbox.pop()
            assert reply["type"] == "rules_checked", reply  # noqa: S101 - a benchmark's own check

        return run

    for name, text in (
        ("shipped middle", shipped),
        (f"{len(big.encode()) // 1024} KiB", big),
        ("syntax error", broken),
    ):
        wall, cpu = timed(apply(text), args.repeats)
        print(f"apply {name:>16}: {wall:7.1f} ms wall, {cpu:7.1f} ms CPU")

    ticks = 3000
    endless = Path(__file__).parent / "endless.yaml"

    def served() -> None:
        s = Session(load_scenario(endless), controller=ControllerKind.RULES, speed=None)
        assert s.advance(ticks) == ticks  # noqa: S101 - a benchmark's own check

    def bare() -> None:
        sc = load_scenario(endless)
        robot = rule_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle)
        assert Runner(robot).run(ticks, plan_finished).ticks == ticks  # noqa: S101 - a benchmark's own check

    for name, fn in (("session (watched)", served), ("bare runner", bare)):
        wall, _ = timed(fn, args.repeats)
        print(f"{name:>18}: {ticks / wall * 1000:9,.0f} ticks/s ({ticks} ticks of benchmarks/endless.yaml)")


if __name__ == "__main__":
    main()
