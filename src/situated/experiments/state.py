"""What should be in an agent's state: reactive, dead-reckoning and world-model controllers.

All three sit under the seed's top layer on an exact body, in the shipped
default and trap worlds and in generated worlds. Every leg may last up to
``LEG`` ticks (longer than the seed's 200, so that slow escapes count).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import TYPE_CHECKING

from situated.delivery import MiddleConfig
from situated.delivery.agents import Agent, agent_robot
from situated.delivery.scenario import load_scenario
from situated.runner import Runner
from situated.tables import Scalar

from ._episodes import GENERATED_PLAN, generated_world, mean, outcome_of, run_all, run_until_done
from ._registry import Result
from ._summary import MISSING_NOTE, endings_present, number, share_cells, text_table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["LEG", "run"]

LEG = 600
STEPS = 4000
SHIPPED = ("default", "trap")


@dataclass(frozen=True, slots=True)
class _Job:
    agent: Agent
    world: str
    """A shipped world's name, or a generated world's seed as text."""


def _robot(job: _Job) -> tuple[Runner[object], int]:
    middle = MiddleConfig(give_up_after=LEG)
    if job.world in SHIPPED:
        sc = load_scenario(job.world)
        world, plan, script = sc.world, sc.plan, sc.script
    else:
        world, plan, script = generated_world(int(job.world)), GENERATED_PLAN, None
    return Runner(agent_robot(job.agent, world, plan, middle=middle, script=script)), len(plan)  # type: ignore[arg-type]


def _episode(job: _Job) -> dict[str, Scalar]:
    runner, n = _robot(job)
    run_until_done(runner, STEPS)  # type: ignore[arg-type]
    row: dict[str, Scalar] = {"agent": job.agent.value, "world": job.world}
    row.update(outcome_of(runner, n).row())  # type: ignore[arg-type]
    return row


def _trap_path(agent: Agent) -> list[tuple[float, float]]:
    runner, _ = _robot(_Job(agent, "trap"))
    run_until_done(runner, STEPS)  # type: ignore[arg-type]
    start = load_scenario("trap").world.start
    return [(start.x, start.y), *((p.x, p.y) for p in runner.boundaries[0].percepts.data)]


def run(quick: bool, workers: int) -> Result:
    """Every controller in the shipped worlds and in the generated ones."""
    seeds = range(12) if quick else range(100)
    worlds = [*SHIPPED, *(str(s) for s in seeds)]
    jobs = [_Job(a, w) for a in Agent for w in worlds]
    rows = run_all(_episode, jobs, workers)
    columns: dict[str, list[Scalar]] = {k: [r[k] for r in rows] for k in rows[0]}
    by: dict[tuple[str, str], dict[str, Scalar]] = {(str(r["agent"]), str(r["world"])): r for r in rows}
    gen: dict[str, list[dict[str, Scalar]]] = defaultdict(list)
    for r in rows:
        if r["world"] not in SHIPPED:
            gen[str(r["agent"])].append(r)
    summary = _summary(rows, by, gen, len(seeds))
    paths = {a: _trap_path(a) for a in Agent}
    rates = {
        a: (mean(r["success"] for r in gen[a.value]), mean(r["crashed"] for r in gen[a.value])) for a in Agent
    }
    return Result(columns, tuple(summary), lambda fig: _draw(fig, paths, rates, len(seeds)))


def _summary(
    rows: list[dict[str, Scalar]],
    by: dict[tuple[str, str], dict[str, Scalar]],
    gen: dict[str, list[dict[str, Scalar]]],
    n: int,
) -> list[str]:
    """One line per controller: how each shipped world ended, and the generated worlds' endings."""
    endings = endings_present(str(r["ending"]) for r in rows if r["world"] not in SHIPPED)
    lines = [
        f"leg limit {LEG} ticks; in {n} generated worlds: share of runs by ending, and",
        f"ticks: mean over completed runs ({MISSING_NOTE})",
    ]
    table = []
    for a in Agent:
        shipped = [f"{by[a.value, w]['ending']} at tick {by[a.value, w]['ticks']}" for w in SHIPPED]
        g = gen[a.value]
        ticks = mean(r["ticks"] for r in g if r["success"])
        table.append(
            [a.value, *shipped, *share_cells((str(r["ending"]) for r in g), endings), number(ticks, ".0f")]
        )
    lines.extend(
        text_table(
            ["controller", *(f"{w} world" for w in SHIPPED), *(e.value for e in endings), "ticks"], table
        )
    )
    return lines


def _draw(
    fig: Figure,
    paths: dict[Agent, list[tuple[float, float]]],
    rates: dict[Agent, tuple[float, float]],
    n: int,
) -> None:
    trap, bars = fig.subplots(1, 2, width_ratios=(1.4, 1))
    world = load_scenario("trap").world
    for seg in world.walls.values():
        trap.plot([seg.start.x, seg.end.x], [seg.start.y, seg.end.y], color="black", linewidth=2.5)
    goal = world.location("goal")
    trap.plot(goal.x, goal.y, marker="o", color="tab:green", markersize=8, linestyle="none", label="goal")
    for agent, colour in zip(Agent, ("tab:blue", "tab:orange", "tab:purple"), strict=True):
        px, py = zip(*paths[agent], strict=True)
        trap.plot(px, py, color=colour, linewidth=1.3, label=agent.value)
        trap.plot(px[-1], py[-1], marker="s", color=colour, markersize=6)
    trap.set_aspect("equal", adjustable="datalim")
    trap.set_title("the trap world (square: where each run ended)")
    trap.legend(fontsize=8, loc="lower right")
    trap.grid(visible=True, alpha=0.3)
    names = [a.value for a in Agent]
    xs = list(range(len(names)))
    bars.bar([x - 0.2 for x in xs], [rates[a][0] for a in Agent], width=0.4, label="plan completed")
    bars.bar([x + 0.2 for x in xs], [rates[a][1] for a in Agent], width=0.4, label="crashed")
    bars.set_xticks(xs, names)
    bars.set_ylim(0, 1)
    bars.yaxis.set_major_formatter("{x:.0%}")
    bars.set_title(f"{n} generated worlds")
    bars.legend(fontsize=8)
    bars.grid(visible=True, axis="y", alpha=0.3)
    fig.suptitle("What should be in the state: no belief, an integrated pose, or a model of the world")
