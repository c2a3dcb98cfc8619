"""Seconds to read and check large rule files, as ``situated rules check`` does.

Writes a rule file of about 5 MB (facts and rules of the kind a map or a
plan gives: ``edge/3`` facts and ``reach/2`` rules), then times, each the
median of a few runs:

* reading it (``load_program``: lexing, parsing, building clauses and goals);
* checking it (``check_program``: undefined predicates, singletons, arithmetic);
* the same file with a syntax error in its last clause, which is reported
  after reading the whole file;
* one term nested 100,000 deep, and one list of 100,000 items.

Both wall-clock and CPU (process) seconds are printed: on a shared machine
the CPU figure is the steadier one.

    python benchmarks/bench_rule_files.py [--megabytes 5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from situated.rules import RuleSyntaxError, check_program, load_program


def program_text(megabytes: float) -> str:
    lines = [":- input blocked/1.\n"]
    size, i = 0, 0
    while size < megabytes * 1_000_000:
        line = (
            f"edge(n{i}, n{i + 1}, {i * 0.5}).\n"
            f"reach{i % 50}(X, Y) <- edge(X, Z, _), edge(Z, Y, W), W > {i % 7}, \\+ blocked(X).\n"
        )
        lines.append(line)
        size += len(line)
        i += 1
    return "".join(lines)


def timed(job: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median (wall, CPU) seconds of ``job``."""
    walls, cpus = [], []
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        job()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return statistics.median(walls), statistics.median(cpus)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    text = program_text(args.megabytes)
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "big.pl"
        big.write_text(text)
        bad = Path(tmp) / "bad.pl"
        bad.write_text(text + "oops(X) <- edge(X, Y, _) edge(Y).\n")
        deep = Path(tmp) / "deep.pl"
        deep.write_text("deep(" + "f(" * 100_000 + "a" + ")" * 100_000 + ").\n")
        long = Path(tmp) / "long.pl"
        long.write_text("long([" + ", ".join(f"a{i}" for i in range(100_000)) + "]).\n")

        program = load_program([big])

        def read_bad() -> None:
            try:
                load_program([bad])
            except RuleSyntaxError:
                return
            raise AssertionError("the syntax error was not found")

        rows = [
            (
                f"read {big.stat().st_size / 1e6:.1f} MB ({len(program.clauses)} clauses)",
                lambda: load_program([big]),
            ),
            ("check it", lambda: check_program(program)),
            ("read it with an error in the last clause", read_bad),
            ("read a term nested 100,000 deep", lambda: load_program([deep])),
            ("read a list of 100,000 items", lambda: load_program([long])),
        ]
        print(f"median of {args.repeats} runs: wall-clock s, CPU s")
        for label, job in rows:
            wall, cpu = timed(job, args.repeats)
            print(f"  {label:48s} {wall:7.2f} {cpu:7.2f}")


if __name__ == "__main__":
    main()
