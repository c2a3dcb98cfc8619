"""Episodes per second of one sweep run on local processes and on a local Ray.

Run: ``python benchmarks/bench_sweep.py [--repeats 3] [--workers 2] [--chunk 64]``
(needs the ``ray`` extra; a few minutes on two cores).

Both back ends run the same spec, as ``situated sweep`` does: episodes grouped
by world into batches of ``--chunk``, each batch written as a part, the parts
joined into one Parquet table (no plot). Each back end is started once and
warmed up (every worker has imported situated and loaded the compiled kernel)
before the clock starts; the start-up time is printed on its own. Figures are
medians over ``--repeats`` sweeps, each into a fresh output.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, wait
from pathlib import Path

from situated.sweep import Episode, expand, load_spec
from situated.sweep._run import local_pool, ray_pool, run_episodes, write_results

SPEC = """\
worlds: [default, {generate: office_floor, size: 4, seed: 0}, {generate: maze, size: 6, seed: 0}]
parameters:
  straight_within: [5, 11, 20]
  turn: [10, 18, 25]
  whisker_length: [4, 6]
seeds: {seeds}
start_jitter: 1.0
max_ticks: 3000
"""

Submit = Callable[[list[Episode]], Future[list[dict[str, object]]]]


def sweep_rate(submit: Submit, episodes: Sequence[Episode], chunk: int, where: Path) -> float:
    """Episodes per second of one whole sweep into a fresh table under ``where``."""
    out = where / f"sweep-{time.monotonic_ns()}.parquet"
    start = time.perf_counter()
    run_episodes(episodes, out, submit=submit, chunk=chunk, progress=lambda _: None)
    rows = write_results(out, episodes)
    elapsed = time.perf_counter() - start
    assert rows == len(episodes), f"{rows} rows for {len(episodes)} episodes"  # noqa: S101 - a broken sweep must not print a figure
    return rows / elapsed


def measure(
    name: str,
    pool: Iterator[Submit],
    episodes: Sequence[Episode],
    chunk: int,
    workers: int,
    repeats: int,
    where: Path,
) -> float:
    """Start ``pool``, warm every worker, then print and return the median episodes per second."""
    start = time.perf_counter()
    submit = next(pool)
    # A small batch per worker (and then some): each worker imports situated and loads the kernel.
    wait([submit(list(episodes[:2])) for _ in range(2 * workers)])
    ready = time.perf_counter() - start
    try:
        sweep_rate(submit, episodes, chunk, where)  # a whole sweep untimed: every world and path warmed
        rates = [sweep_rate(submit, episodes, chunk, where) for _ in range(repeats)]
    finally:
        pool.close()  # type: ignore[attr-defined]
    rate = statistics.median(rates)
    shown = ", ".join(f"{r:,.0f}" for r in rates)
    print(f"{name:<28} {rate:>8,.0f} episodes/s (runs: {shown}; start-up and warm-up {ready:.1f} s)")
    return rate


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--chunk", type=int, default=64)
    parser.add_argument("--seeds", type=int, default=40, help="Seeds in the spec (54 episodes each).")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        where = Path(tmp)
        spec_file = where / "spec.yaml"
        spec_file.write_text(SPEC.replace("{seeds}", str(list(range(args.seeds)))))
        episodes = expand(load_spec(spec_file), where)
        print(f"load average at start: {os.getloadavg()[0]:.2f}")
        print(f"{len(episodes)} episodes a sweep, {args.chunk} a batch")
        local = measure(
            f"local processes ({args.workers})",
            local_pool(args.workers),
            episodes,
            args.chunk,
            args.workers,
            args.repeats,
            where,
        )
        ray = measure(
            f"Ray (local, {os.cpu_count()} CPUs)",
            ray_pool(None),
            episodes,
            args.chunk,
            os.cpu_count() or 2,
            args.repeats,
            where,
        )
        print(f"Ray / local processes: {ray / local:.2f}")
        print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
