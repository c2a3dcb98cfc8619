"""What stepping back and replaying cost: live ticks with snapshots, a step back, a replay's check.

Prints, as medians over several repeats (the machine is shared and noisy; the
two sessions take turns within each repeat, first one then the other first):

* ticks per second of CPU time a live session runs at full speed (the default
  world, its plan repeated), with its snapshots (as ``situated serve`` runs)
  and with none taken, and their ratio;
* the time one step back takes (``seek`` to the tick before) late in a run;
* ticks per second a replay checks when it opens (``situated serve --replay``),
  on a run of a quarter as many ticks in ``benchmarks/endless.yaml``, traced
  without the layers' belief states and with them (``--beliefs``): it checks
  every cell of every row.

Usage: python benchmarks/bench_replay.py [--ticks 40000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import statistics
import tempfile
import time
from pathlib import Path

from situated.cli import main as situated
from situated.delivery.scenario import load_scenario
from situated.web import Session
from situated.web.replay import ReplaySession


def session(*, snapshots: bool) -> Session:
    sc = load_scenario("default")
    s = Session(dataclasses.replace(sc, plan=sc.plan * 200), speed=None)
    s.rewind.copyable = snapshots  # False: no snapshot is ever taken
    return s


def ticks_per_second(ticks: int, *, snapshots: bool) -> float:
    s = session(snapshots=snapshots)
    start = time.process_time()
    while s.runner.tick < ticks:
        s.advance(4096)  # about what the server runs between two looks at its pages
    return s.runner.tick / (time.process_time() - start)


def step_back_ms(ticks: int) -> float:
    s = session(snapshots=True)
    while s.runner.tick < ticks:
        s.advance(4096)
    times = []
    for _ in range(5):
        start = time.perf_counter()
        s.seek(s.runner.tick - 1)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def replay_rate(folder: Path, ticks: int, *, beliefs: bool = False) -> float:
    trace = folder / "run.parquet"
    world = str(Path(__file__).with_name("endless.yaml"))
    extra = ["--beliefs"] if beliefs else []
    situated(["run", world, "--no-plot", "--steps", str(ticks), "--trace", str(trace), *extra])
    start = time.perf_counter()
    replay = ReplaySession(trace)
    return replay.checked / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=40_000, help="ticks per live measurement")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with_, without, back, replays, believed = [], [], [], [], []
    ticks_per_second(args.ticks, snapshots=False)  # warm up: the first run in a process is slower
    with tempfile.TemporaryDirectory() as folder:
        for i in range(args.repeats):
            # Which goes first alternates: the first after a run that ended is the slower.
            for snapshots in (True, False) if i % 2 == 0 else (False, True):
                gc.collect()
                (with_ if snapshots else without).append(ticks_per_second(args.ticks, snapshots=snapshots))
            back.append(step_back_ms(args.ticks))
            replays.append(replay_rate(Path(folder), args.ticks // 4))
            believed.append(replay_rate(Path(folder), args.ticks // 4, beliefs=True))
    w, wo = statistics.median(with_), statistics.median(without)
    print(f"live session, full speed, with snapshots:  {w:12,.0f} ticks/s")
    print(f"live session, full speed, none taken:      {wo:12,.0f} ticks/s  (with/none: {w / wo:.3f})")
    print(f"one step back at tick ~{args.ticks:,}:          {statistics.median(back):12.1f} ms")
    print(f"replay opening (checking every tick):      {statistics.median(replays):12,.0f} ticks/s")
    print(f"  the same, a trace with belief states:    {statistics.median(believed):12,.0f} ticks/s")


if __name__ == "__main__":
    main()
