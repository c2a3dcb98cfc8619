"""Recording chosen episodes of a sweep as traces that ``situated serve --replay`` opens.

The sweep runs its episodes on the batched engine, which keeps no traces. An
episode asked for (the spec's ``record:`` or ``--record``) is run again by
the single-robot engine, which the batched one equals tick for tick, and
written as ``OUT.traces/episode-N.parquet`` beside the sweep's table: whole
or absent, with its recording (:mod:`situated.delivery.recording`) and the
layers' belief states (as ``situated run --trace --beliefs`` writes them).
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from situated.delivery import BodyConfig, MiddleConfig, delivery_robot, plan_finished
from situated.delivery.bundle import dump_yaml, world_file_data
from situated.delivery.recording import Recording, WorldSource, record_trace, world_source
from situated.errors import SituatedError
from situated.runner import Runner
from situated.world import Pose, World

from ._run import load_world
from ._spec import PARAMETERS, Episode

__all__ = ["check_record", "record_episodes", "traces_dir"]


def traces_dir(output: Path) -> Path:
    """Where a sweep's recorded episodes go: ``OUT.traces`` beside its table."""
    return output.with_name(output.name + ".traces")


def check_record(indices: Sequence[int], episodes: int, where: str) -> None:
    """Refuse an episode number the sweep does not have, naming it."""
    for i, n in enumerate(indices):
        if not 0 <= n < episodes:
            raise SituatedError(
                f"{where}.{i}: episode {n}, but the sweep has {episodes:,} (numbered 0 to {episodes - 1:,})"
            )


def _world_text(world: World, plan: Sequence[str]) -> str:
    """A generated world as a world file (it has no events)."""
    data, _ = world_file_data(world, plan)
    return dump_yaml(data)


def recording_of(ep: Episode) -> Recording:
    """How the single-robot engine runs ``ep``: its world, plan, numbers and (jittered) start."""
    world, default_plan, _ = load_world(ep.world)
    if ep.world.startswith("generate:"):
        source = WorldSource(ep.world, _world_text(world, default_plan))
    else:
        source = world_source(ep.world)
    p: dict[str, Any] = dict(PARAMETERS)
    p.update(dict(ep.params))
    start = world.start
    if ep.start_jitter > 0:  # as the sweep's batch does (situated.sweep._run._robot)
        rng = random.Random(ep.seed)  # noqa: S311 - simulation seeds, not secrets
        j = ep.start_jitter
        start = Pose(
            start.x + rng.uniform(-j, j), start.y + rng.uniform(-j, j), start.heading + rng.uniform(-j, j)
        )
    return Recording(
        source,
        tuple(ep.plan if ep.plan is not None else default_plan),
        "python",
        BodyConfig(p["speed"], p["turn"], p["whisker_angle"], p["whisker_length"]),
        MiddleConfig(p["straight_within"], p["arrive_within"], p["give_up_after"]),
        start=start,
    )


def record_episode(ep: Episode, path: Path) -> int:
    """Run ``ep`` on the single-robot engine and write its trace to ``path``; return its ticks."""
    rec = recording_of(ep)
    sc = rec.scenario()
    plan = sc.plan

    def simulate(writer: Any) -> tuple[Runner[Any], int]:
        top = delivery_robot(sc.world, plan, body=sc.body, middle=sc.middle, script=sc.script)
        # An episode is recorded once, after the sweep: its belief states cost little more.
        runner = Runner(top, keep=0, recorders=[writer], trace_beliefs=True)
        runner.run(ep.max_ticks, plan_finished)
        return runner, runner.tick

    _, ticks = record_trace(path, rec, simulate)
    return int(ticks)


def record_episodes(episodes: Sequence[Episode], indices: Sequence[int], output: Path) -> list[Path]:
    """Record each episode numbered in ``indices`` beside ``output``; return the files written."""
    folder = traces_dir(output)
    if indices:
        folder.mkdir(exist_ok=True)
    written = []
    for n in dict.fromkeys(indices):
        path = folder / f"episode-{n}.parquet"
        record_episode(episodes[n], path)
        written.append(path)
    return written
