"""Ticks per second and peak memory of a long ``situated run``, with and without ``--trace`` and beliefs.

Each configuration runs ``situated run benchmarks/endless.yaml --steps N`` in a
fresh process (a world whose run never ends, so every run lasts N ticks) and
prints the ticks per second of the command, its wall-clock and CPU seconds
(on a shared machine the CPU time is the steadier figure), and the process's
peak resident memory. The configurations take turns, ``--repeats`` times, and
the medians are printed. The traced runs write CSV and Parquet into a
temporary folder, without the layers' belief states (``--no-beliefs``) and
with them (``--beliefs``); the last column is a traced run's CPU time with
beliefs against the same format's without.

Usage: python benchmarks/bench_trace.py [--steps 2000000] [--repeats 1] [--plot]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WORLD = Path(__file__).with_name("endless.yaml")


def child(args: list[str]) -> None:
    """Run the command line in this process; print its time and this process's peak memory as JSON."""
    from situated.cli import main

    start, cpu = time.perf_counter(), time.process_time()
    code = main(args)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kilobytes on Linux
    print(json.dumps({"code": code, "seconds": seconds, "cpu": cpu, "peak_mb": peak_kb / 1024}))


def measure(args: list[str]) -> dict[str, float]:
    out = subprocess.run(  # noqa: S603 - our own interpreter and script, with our arguments
        [sys.executable, __file__, "--child", json.dumps(args)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    result: dict[str, float] = json.loads(out.splitlines()[-1])
    if result["code"] != 0:
        raise SystemExit(f"situated run {' '.join(args)} exited with {result['code']}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2_000_000, help="ticks per run")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each configuration (medians)")
    parser.add_argument("--plot", action="store_true", help="also time a run that draws the plot")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(json.loads(args.child))
        return
    base = ["run", str(WORLD), "--steps", str(args.steps), "--json"]
    with tempfile.TemporaryDirectory(prefix="bench-trace-") as folder:
        configs = {"no outputs (--no-plot)": [*base, "--no-plot"]}
        for suffix in ("csv", "parquet"):
            for beliefs in ("--no-beliefs", "--beliefs"):
                trace = [*base, "--no-plot", "--trace", f"{folder}/t.{suffix}", beliefs]
                configs[f"--trace t.{suffix} {beliefs}"] = trace
        if args.plot:
            configs["--plot p.png"] = [*base, "--plot", f"{folder}/p.png"]
        results: dict[str, list[dict[str, float]]] = {name: [] for name in configs}
        for _ in range(args.repeats):
            for name, cli_args in configs.items():
                results[name].append(measure(cli_args))
    print(
        f"{args.steps:,} ticks of {WORLD.name}, {args.repeats} run(s) each (median),"
        f" load average {os.getloadavg()[0]:.2f}"
    )
    print(
        f"  {'':<32} {'ticks/s':>10} {'wall s':>7} {'CPU s':>7} {'CPU vs none':>11} {'peak MB':>8}"
        f" {'beliefs vs not':>14}"
    )
    untraced = None
    cpus: dict[str, float] = {}
    for name, runs in results.items():
        wall = statistics.median(r["seconds"] for r in runs)
        cpu = cpus[name] = statistics.median(r["cpu"] for r in runs)
        peak = max(r["peak_mb"] for r in runs)
        untraced = untraced or cpu
        without = cpus.get(name.replace("--beliefs", "--no-beliefs")) if name.endswith(" --beliefs") else None
        versus = f"{cpu / without:>13.2f}x" if without else ""
        print(
            f"  {name:<32} {args.steps / wall:>10,.0f} {wall:>7.1f} {cpu:>7.1f}"
            f" {cpu / untraced:>10.2f}x {peak:>8.0f} {versus}"
        )


if __name__ == "__main__":
    main()
