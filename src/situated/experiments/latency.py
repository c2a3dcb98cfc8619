"""Time for thinking: a perceive-reason-act pipeline against a hierarchy, as latency grows.

The pipeline is one controller on the body; its latency delays every command,
the whisker's left turn included. The hierarchy is the seed's: a middle layer
that reacts at once, under a top layer whose latency delays only its choice
of the next goal. Both follow the same plan through the same generated worlds.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import TYPE_CHECKING

from situated.delivery.pipeline import hierarchy_robot, pipeline_robot
from situated.runner import Runner
from situated.tables import Scalar

from ._episodes import GENERATED_PLAN, generated_world, mean, outcome_of, run_all, run_until_done
from ._registry import Result
from ._summary import MISSING_NOTE, endings_present, number, share_cells, text_table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["ARCHITECTURES", "run"]

ARCHITECTURES = ("pipeline", "hierarchy")
STEPS = 3000


@dataclass(frozen=True, slots=True)
class _Job:
    architecture: str
    latency: int
    world: int


def _episode(job: _Job) -> dict[str, Scalar]:
    world = generated_world(job.world)
    build = pipeline_robot if job.architecture == "pipeline" else hierarchy_robot
    runner = Runner(build(world, GENERATED_PLAN, latency=job.latency))
    run_until_done(runner, STEPS)
    row: dict[str, Scalar] = {"architecture": job.architecture, "latency": job.latency, "world": job.world}
    row.update(outcome_of(runner, len(GENERATED_PLAN)).row())
    return row


def run(quick: bool, workers: int) -> Result:
    """Every architecture at every latency in every world."""
    latencies = [0, 2, 4, 6, 8, 10] if quick else list(range(11))
    worlds = range(12) if quick else range(100)
    jobs = [_Job(a, lat, w) for a in ARCHITECTURES for lat in latencies for w in worlds]
    rows = run_all(_episode, jobs, workers)
    columns: dict[str, list[Scalar]] = {k: [r[k] for r in rows] for k in rows[0]}
    stats = _stats(rows)
    return Result(
        columns,
        tuple(_summary(rows, latencies, len(worlds))),
        lambda fig: _draw(fig, stats, latencies, len(worlds)),
    )


def _summary(rows: list[dict[str, Scalar]], latencies: list[int], n: int) -> list[str]:
    """A line per latency and architecture: the share of each ending, and mean ticks of completed runs."""
    endings = endings_present(str(r["ending"]) for r in rows)
    lines = [
        f"{n} generated worlds, plan {', '.join(GENERATED_PLAN)}; latency in ticks; share of runs by ending;"
    ]
    lines.append(f"ticks: mean over completed runs ({MISSING_NOTE})")
    table = []
    for lat in latencies:
        for a in ARCHITECTURES:
            group = [r for r in rows if r["architecture"] == a and r["latency"] == lat]
            ticks = mean(r["ticks"] for r in group if r["success"])
            table.append(
                [a, str(lat), *share_cells((str(r["ending"]) for r in group), endings), number(ticks, ".0f")]
            )
    header = ["architecture", "latency", *(e.value for e in endings), "ticks"]
    lines.extend(text_table(header, table))
    return lines


def _stats(rows: list[dict[str, Scalar]]) -> dict[tuple[str, int], tuple[float, float, float]]:
    groups: dict[tuple[str, int], list[dict[str, Scalar]]] = defaultdict(list)
    for r in rows:
        groups[str(r["architecture"]), int(r["latency"] or 0)].append(r)
    return {
        key: (
            mean(r["success"] for r in g),
            mean(r["crashed"] for r in g),
            mean(r["ticks"] for r in g if r["success"]),
        )
        for key, g in groups.items()
    }


def _draw(
    fig: Figure, stats: dict[tuple[str, int], tuple[float, float, float]], latencies: list[int], n: int
) -> None:
    axes = fig.subplots(1, 3)
    titles = ("plan completed", "crashed", "ticks to finish (completed runs)")
    for k, ax in enumerate(axes):
        for a, style in zip(ARCHITECTURES, ("o-", "s-"), strict=True):
            ax.plot(latencies, [stats[a, lat][k] for lat in latencies], style, label=a)
        ax.set_title(titles[k])
        ax.set_xlabel("latency (ticks)")
        ax.grid(visible=True, alpha=0.3)
        if k < 2:
            ax.set_ylim(-0.03, 1.03)
            ax.yaxis.set_major_formatter("{x:.0%}")
    axes[0].legend()
    fig.suptitle(f"Pipeline against hierarchy as the time to think grows ({n} generated worlds)")
