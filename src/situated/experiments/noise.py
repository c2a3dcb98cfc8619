"""Bodies that are not perfect: the three controllers as the noise grows.

The noise at level 1 is :data:`BASE`; level k multiplies every magnitude by
k. At every level, level 0 included, walls bump the robot (stop and turn it) rather than crash it, so runs go
on long enough for dead reckoning to drift. A location counts as reached only
if the body is truly there when the controller says it has arrived: a
controller that is lost believes it has arrived where it has not. The world-model controller trusts
each position and compass reading only a little (:data:`FILTER`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from situated.delivery import BodyPercept, MiddleConfig, PlanReport, TopLayer, plan_finished
from situated.delivery.agents import Agent, BeliefConfig, BeliefState, DeadReckoningState, agent_robot
from situated.delivery.noise import Contact, NoiseConfig, NoisyBody
from situated.layer import Layer
from situated.runner import Runner
from situated.tables import Scalar

from ._episodes import GENERATED_PLAN, ending_of, generated_world, mean, run_all
from ._registry import Result
from ._summary import endings_present, number, share_cells, text_table
from .state import LEG

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["BASE", "FILTER", "run"]

#: Noise level 1.
BASE = NoiseConfig(
    slip=3.0,
    speed=0.1,
    position=1.0,
    compass=5.0,
    whisker_miss=0.05,
    whisker_ghost=0.01,
    contact=Contact.BUMP,
    bump_turn=90.0,
)
#: The world-model controller's pose filter.
FILTER = BeliefConfig(position_gain=0.2, compass_gain=0.2)
STEPS = 2000
#: A location counts as truly reached when the body is this close as the controller says it arrived.
ARRIVED = MiddleConfig().arrive_within
#: Ticks of the pose-error curves in the plot.
CURVE = 400


@dataclass(frozen=True, slots=True)
class _Job:
    agent: Agent
    level: float
    world: int


def _pose_error(top: TopLayer, body: NoisyBody) -> float:
    """How far the controller's idea of its position is from the body's true position."""
    middle = top.below
    state = middle.state if isinstance(middle, Layer) else None
    if isinstance(state, DeadReckoningState | BeliefState):
        x, y = state.x, state.y
    else:  # the reactive controller believes its position reading
        reading: BodyPercept = body.sense()
        x, y = reading.x, reading.y
    return math.hypot(x - body.x, y - body.y)


def _episode(job: _Job) -> tuple[dict[str, Scalar], list[float]]:
    world = generated_world(job.world)
    noise = replace(BASE.scaled(job.level), seed=7919 * job.world + 1)
    top = agent_robot(
        job.agent, world, GENERATED_PLAN, middle=MiddleConfig(give_up_after=LEG), noise=noise, belief=FILTER
    )
    body = top.body
    assert isinstance(body, NoisyBody)  # noqa: S101 - agent_robot builds a NoisyBody when given noise
    runner: Runner[PlanReport] = Runner(top)
    errors = []
    claimed = reached = 0
    finished = False
    for _ in range(STEPS):
        x, y = body.x, body.y  # where the body truly is when it senses this tick
        report = runner.step()
        errors.append(_pose_error(top, body))
        if report is not None and report.arrived is not None:
            claimed += 1
            goal = world.location(report.arrived)
            reached += math.hypot(goal.x - x, goal.y - y) < ARRIVED
        if report is not None and plan_finished(report):
            finished = report.done
            break
    crashed = bool(body.crashed)
    success = reached == len(GENERATED_PLAN) and not crashed
    row: dict[str, Scalar] = {"agent": job.agent.value, "level": job.level, "world": job.world}
    row["success"] = success
    row["crashed"] = crashed
    row["claimed"] = claimed
    row["reached"] = reached
    row["ticks"] = runner.tick
    row["mean_pose_error"] = mean(errors)
    row["final_pose_error"] = errors[-1] if errors else math.nan
    ending = ending_of(crashed=crashed, success=success, finished=finished, lost=claimed > reached)
    row["ending"] = ending.value
    return row, errors[:CURVE]


def run(quick: bool, workers: int) -> Result:
    """Every controller at every noise level in every world."""
    levels = [0.0, 0.5, 1.0, 2.0] if quick else [0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0]
    worlds = range(6) if quick else range(60)
    jobs = [_Job(a, lv, w) for a in Agent for lv in levels for w in worlds]
    done = run_all(_episode, jobs, workers)
    rows = [r for r, _ in done]
    columns: dict[str, list[Scalar]] = {k: [r[k] for r in rows] for k in rows[0]}
    groups: dict[tuple[str, float], list[dict[str, Scalar]]] = defaultdict(list)
    curves: dict[tuple[str, float], list[list[float]]] = defaultdict(list)
    for (r, c), job in zip(done, jobs, strict=True):
        groups[job.agent.value, job.level].append(r)
        curves[job.agent.value, job.level].append(c)
    stats = {
        k: (
            mean(r["success"] for r in g),
            mean(r["crashed"] for r in g),
            mean(r["mean_pose_error"] for r in g),
        )
        for k, g in groups.items()
    }
    summary = [
        f"{len(worlds)} generated worlds; level 1 = {_describe(BASE)}; walls bump; leg limit {LEG}",
        "share of runs by ending (lost: it said it had arrived where it was not);",
        "error: mean distance between the believed and the true position (units)",
    ]
    endings = endings_present(str(r["ending"]) for r in rows)
    table = []
    for a in Agent:
        for lv in levels:
            cells = share_cells((str(r["ending"]) for r in groups[a.value, lv]), endings)
            table.append([a.value, f"{lv:g}", *cells, number(stats[a.value, lv][2], ".1f")])
    summary.extend(text_table(["controller", "level", *(e.value for e in endings), "error"], table))
    mean_curves = {k: _mean_curve(v) for k, v in curves.items()}
    return Result(columns, tuple(summary), lambda fig: _draw(fig, stats, mean_curves, levels, len(worlds)))


def _describe(n: NoiseConfig) -> str:
    return (
        f"slip {n.slip:g} deg/turn, speed {n.speed:.0%}, position {n.position:g}, compass {n.compass:g} deg,"
        f" whisker miss {n.whisker_miss:.0%} / ghost {n.whisker_ghost:.0%}"
    )


def _mean_curve(curves: list[list[float]]) -> list[float]:
    """The mean over runs at each tick, while at least half of the runs are still going."""
    out = []
    for t in range(CURVE):
        vals = [c[t] for c in curves if t < len(c)]
        if 2 * len(vals) < len(curves):
            break
        out.append(sum(vals) / len(vals))
    return out


def _draw(
    fig: Figure,
    stats: dict[tuple[str, float], tuple[float, float, float]],
    curves: dict[tuple[str, float], list[float]],
    levels: list[float],
    n: int,
) -> None:
    ok, err, drift = fig.subplots(1, 3)
    for a, style in zip(Agent, ("o-", "s-", "^-"), strict=True):
        ok.plot(levels, [stats[a.value, lv][0] for lv in levels], style, label=a.value)
        err.plot(levels, [stats[a.value, lv][2] for lv in levels], style, label=a.value)
    ok.set_title("plan truly completed")
    ok.set_ylim(-0.03, 1.03)
    ok.yaxis.set_major_formatter("{x:.0%}")
    err.set_title("mean error of the believed position (units)")
    for ax in (ok, err):
        ax.set_xlabel("noise level")
        ax.grid(visible=True, alpha=0.3)
    ok.legend(fontsize=8)
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    top = max(levels) or 1.0
    for lv in levels:
        colour = cmap(0.85 * lv / top)
        drift.plot(
            curves[Agent.DEAD_RECKONING.value, lv], color=colour, label=f"dead reckoning, level {lv:g}"
        )
        drift.plot(curves[Agent.BELIEF.value, lv], color=colour, linestyle=":")
    drift.set_title("position error over a run (dotted: world model)")
    drift.set_xlabel("tick")
    drift.grid(visible=True, alpha=0.3)
    drift.legend(fontsize=7)
    fig.suptitle(f"Noisy bodies: actuator and sensor noise, and bumps ({n} generated worlds)")
