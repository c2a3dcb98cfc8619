"""Running many episodes of the delivery task, in worker processes, and summarising them."""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any, TypeVar

from situated.delivery import PlanReport, plan_finished
from situated.runner import Runner
from situated.tables import Scalar
from situated.world import World

__all__ = [
    "GENERATED_PLAN",
    "Ending",
    "Outcome",
    "ending_of",
    "generated_world",
    "mean",
    "outcome_of",
    "run_all",
    "run_until_done",
    "workers_default",
]

T = TypeVar("T")
R = TypeVar("R")

#: The plan every generated world is given: its three locations in order.
GENERATED_PLAN = ("g0", "g1", "g2")


def generated_world(seed: int) -> World:
    """A generated arena (four boxes, three locations ``g0``..``g2``), the same for the same seed."""
    from situated.batch.worlds import random_world

    return random_world(seed)


class Ending(Enum):
    """How an episode ended: exactly one of these, so their shares add up to the whole."""

    DONE = "done"
    """Every location of the plan was reached, without a crash."""
    CRASHED = "crashed"
    """The robot crashed into a wall."""
    LOST = "lost"
    """The controller reported arriving somewhere the body was not (noise experiment only)."""
    GAVE_UP = "gave up"
    """The plan was finished, but at least one location was given up on."""
    OUT_OF_TIME = "out of time"
    """The episode's tick limit came before the end of the plan."""


@dataclass(frozen=True, slots=True)
class Outcome:
    """How one episode ended."""

    success: bool
    """Every location of the plan was reached, without a crash."""
    crashed: bool
    reached: int
    """Locations reached."""
    ticks: int
    ending: Ending

    def row(self) -> dict[str, Scalar]:
        """The outcome as table columns."""
        return {
            "success": self.success,
            "crashed": self.crashed,
            "reached": self.reached,
            "ticks": self.ticks,
            "ending": self.ending.value,
        }


def outcome_of(runner: Runner[PlanReport], plan_length: int) -> Outcome:
    """Read an episode's outcome off the top boundary's reports."""
    reports = runner.boundaries[-1].percepts.data
    reached = sum(1 for r in reports if r.arrived is not None)
    crashed = bool(runner.body.sense().crashed)
    success = reached == plan_length and not crashed
    finished = bool(reports) and reports[-1].done
    return Outcome(
        success, crashed, reached, runner.tick, ending_of(crashed=crashed, success=success, finished=finished)
    )


def ending_of(*, crashed: bool, success: bool, finished: bool, lost: bool = False) -> Ending:
    """The one ending of an episode; ``lost``: it reported an arrival where the body was not."""
    if crashed:
        return Ending.CRASHED
    if success:
        return Ending.DONE
    if lost:
        return Ending.LOST
    return Ending.GAVE_UP if finished else Ending.OUT_OF_TIME


def run_until_done(runner: Runner[PlanReport], steps: int) -> None:
    """Run to the end of the plan, a crash, or ``steps`` ticks."""
    runner.run(steps, plan_finished)


def workers_default() -> int:
    """Two worker processes where there are two cores (these machines have two)."""
    return max(1, min(2, os.cpu_count() or 1))


def _ignore_ctrl_c() -> None:
    # Ctrl-C reaches the whole process group; the parent stops the workers, which would
    # otherwise each print a KeyboardInterrupt traceback of their own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_all(task: Callable[[T], R], jobs: Sequence[T], workers: int) -> list[R]:
    """``task`` on every job, in order; in ``workers`` processes when more than one.

    A ``multiprocessing`` pool rather than ``concurrent.futures``: leaving its
    ``with`` block on an error or Ctrl-C terminates the workers at once,
    where a ``ProcessPoolExecutor`` would first finish the jobs already queued.
    """
    if workers <= 1 or len(jobs) < 2:
        return [task(j) for j in jobs]
    with multiprocessing.Pool(workers, initializer=_ignore_ctrl_c) as pool:
        return pool.map(task, jobs, chunksize=max(1, len(jobs) // (8 * workers)))


def mean(values: Iterable[Any]) -> float:
    """The mean of ``values`` (booleans count as 0 and 1); NaN for none."""
    xs = [float(v) for v in values]
    return sum(xs) / len(xs) if xs else math.nan
