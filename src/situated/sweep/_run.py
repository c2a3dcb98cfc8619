"""Running a sweep's episodes: in batches on the batched engine, in processes or on Ray, resumably."""

from __future__ import annotations

import math
import os
import random
import signal
import sys
import threading
import time
import uuid
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from situated.delivery import BodyConfig, MiddleConfig
from situated.errors import SituatedError
from situated.world import Pose, World
from situated.world_script import WorldScript

from ._spec import PARAMETERS, Episode

__all__ = ["COLUMNS", "Submit", "done_ids", "run_episodes", "run_task", "write_results"]

Row = dict[str, Any]
Submit = Callable[[list[Episode]], Future[list[Row]]]
"""Starts one task (a batch of episodes) and returns its rows' future."""

#: The table's columns after the parameters.
COLUMNS = ("reached", "n_reached", "ticks", "crashed", "timed_out", "path_length", "whisker_ticks", "error")


def load_world(key: str) -> tuple[World, tuple[str, ...], WorldScript | None]:
    """The world an episode names, its own plan (a generated world's: all its locations) and its events."""
    if key.startswith("generate:"):
        from situated.batch import worlds

        _, kind, size, seed = key.split(":")
        if kind == "random_world":
            world = worlds.random_world(int(seed))
        elif kind == "office_floor":
            world = worlds.office_floor(int(size), int(size), seed=int(seed))
        else:
            world = worlds.maze(int(size), int(size), seed=int(seed))
        return world, tuple(sorted(world.locations)), None
    from situated.delivery.scenario import load_scenario

    scenario = load_scenario(key)
    return scenario.world, scenario.plan or tuple(sorted(scenario.world.locations)), scenario.script


def _base_row(ep: Episode) -> Row:
    row: Row = {
        "episode": ep.id,
        "world": ep.world,
        "plan": None if ep.plan is None else ",".join(ep.plan),
        "seed": ep.seed,
    }
    params = dict(PARAMETERS)
    params.update(dict(ep.params))
    row.update(params)
    return row


def _robot(ep: Episode, world: World, default_plan: tuple[str, ...]) -> Any:
    from situated.batch import RobotSpec

    p: dict[str, Any] = dict(PARAMETERS)
    p.update(dict(ep.params))
    body = BodyConfig(p["speed"], p["turn"], p["whisker_angle"], p["whisker_length"])
    middle = MiddleConfig(p["straight_within"], p["arrive_within"], p["give_up_after"])
    plan = ep.plan if ep.plan is not None else default_plan
    start = world.start
    if ep.start_jitter > 0:
        rng = random.Random(ep.seed)  # noqa: S311 - simulation seeds, not secrets
        j = ep.start_jitter
        start = Pose(
            start.x + rng.uniform(-j, j), start.y + rng.uniform(-j, j), start.heading + rng.uniform(-j, j)
        )
    world.check_plan(plan)
    return RobotSpec(tuple(plan), 0, start, body, middle, ep.max_ticks)


def run_task(episodes: Sequence[Episode]) -> list[Row]:
    """Run episodes that share a world as one batch; an episode that fails gets its error in its row."""
    rows = [_base_row(ep) for ep in episodes]
    try:
        world, default_plan, script = load_world(episodes[0].world)
    except (SituatedError, OSError, ValueError) as err:
        for row in rows:
            row["error"] = f"{type(err).__name__}: {err}"
        return rows
    specs: list[Any] = []
    good: list[int] = []
    for i, ep in enumerate(episodes):
        try:
            specs.append(_robot(ep, world, default_plan))
            good.append(i)
        except (SituatedError, TypeError, ValueError) as err:
            rows[i]["error"] = f"{type(err).__name__}: {err}"
    if not specs:
        return rows
    from situated.batch import Batch, EventKind, Outcome

    try:
        batch = Batch(world, specs, script)
        events = batch.run_until_done()
    except Exception as err:  # noqa: BLE001 - an episode's failure is recorded, the sweep goes on
        for i in good:
            rows[i]["error"] = f"{type(err).__name__}: {err}"
        return rows
    reached: list[list[str]] = [[] for _ in specs]
    for e in events.of(EventKind.ARRIVED):
        reached[e.robot].append(e.location or "")
    outcome = batch.outcome.tolist()
    ticks = batch.end_tick.tolist()
    path = batch.path_length.tolist()
    wt = batch.whisker_ticks.tolist()
    for j, i in enumerate(good):
        rows[i].update(
            reached=",".join(reached[j]),
            n_reached=len(reached[j]),
            ticks=ticks[j],
            crashed=outcome[j] == Outcome.CRASHED,
            timed_out=outcome[j] == Outcome.TIMED_OUT,
            path_length=path[j],
            whisker_ticks=wt[j],
            error=None,
        )
    return rows


def tasks_of(episodes: Sequence[Episode], chunk: int) -> list[list[Episode]]:
    """Group episodes by world into tasks of at most ``chunk``."""
    by_world: dict[str, list[Episode]] = {}
    for ep in episodes:
        by_world.setdefault(ep.world, []).append(ep)
    return [eps[i : i + chunk] for eps in by_world.values() for i in range(0, len(eps), chunk)]


def parts_dir(output: Path) -> Path:
    """Where finished tasks are kept until the sweep completes."""
    return output.with_name(output.name + ".parts")


def done_ids(output: Path) -> set[str]:
    """Episodes already recorded, in the final table or in finished parts."""
    import pyarrow.parquet as pq

    ids: set[str] = set()
    files = sorted(parts_dir(output).glob("*.parquet")) if parts_dir(output).is_dir() else []
    if output.is_file():
        files.append(output)
    for f in files:
        ids.update(pq.read_table(f, columns=["episode"]).column("episode").to_pylist())
    return ids


def _write_part(output: Path, rows: list[Row]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = parts_dir(output)
    d.mkdir(parents=True, exist_ok=True)
    name = uuid.uuid4().hex
    tmp = d / f".{name}.tmp"
    pq.write_table(pa.Table.from_pylist(_complete(rows)), tmp)
    tmp.replace(d / f"{name}.parquet")  # a part is either whole or absent


def _complete(rows: list[Row]) -> list[Row]:
    for row in rows:
        for c in COLUMNS:
            row.setdefault(c, None)
    return rows


def run_episodes(
    episodes: Sequence[Episode],
    output: Path,
    *,
    submit: Submit,
    chunk: int,
    progress: Callable[[int], None],
) -> None:
    """Run what is not done yet, writing each finished task as a part next to ``output``."""
    done = done_ids(output)
    todo = [ep for ep in episodes if ep.id not in done]
    progress(len(episodes) - len(todo))
    pending = {submit(task) for task in tasks_of(todo, chunk)}
    while pending:
        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
        for fut in finished:
            rows = fut.result()
            _write_part(output, rows)
            progress(len(rows))


def write_results(output: Path, episodes: Sequence[Episode]) -> int:
    """Join the parts into ``output`` (atomically), a row per episode in the sweep's order; return rows.

    Done in Arrow, not row by row in Python: a million rows stay a few hundred MB.
    """
    import numpy as np
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from situated._files import atomic_write

    tables = []
    d = parts_dir(output)
    files = sorted(d.glob("*.parquet")) if d.is_dir() else []
    if output.is_file():
        tables.append(pq.read_table(output))
    tables += [pq.read_table(f) for f in files]
    if tables:
        table = pa.concat_tables(tables, promote_options="default")
        order = pc.index_in(table.column("episode"), value_set=pa.array([ep.id for ep in episodes]))
        keep = pc.is_valid(order)
        table, order = table.filter(keep), order.filter(keep)
        # A stable sort: of an episode's rows (in the old table and in a part), the first stays.
        by_order = pc.sort_indices(order).to_numpy()
        position = order.to_numpy()[by_order]
        first = np.ones(len(position), dtype=np.bool_)
        first[1:] = position[1:] != position[:-1]
        table = table.take(pa.array(by_order[first]))
    else:
        table = pa.table({})
    atomic_write(output, lambda tmp: pq.write_table(table, tmp))
    for f in files:
        f.unlink()
    if d.is_dir():
        for f in d.iterdir():
            f.unlink()
        d.rmdir()
    return int(table.num_rows)


#: How often a worker checks that its sweep is still there, where the kernel cannot tell it.
PARENT_POLL_SECONDS = 1.0
_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def die_with_parent(parent: int) -> None:
    """Worker initializer: end this worker when the sweep process ``parent`` ends, even by SIGKILL.

    A killed sweep cannot shut its pool down, and its workers (each with the
    engine and a world loaded) would run on. On Linux the kernel sends the
    worker SIGKILL when its parent dies (``PR_SET_PDEATHSIG``); a thread that
    watches the parent's pid covers other systems, and a parent that died
    before either was in place.
    """
    if sys.platform == "linux":
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - a libc without prctl; the thread remains
            pass
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="sweep-parent", daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)  # no clean-up to do: the sweep that wanted the results is gone


def local_pool(workers: int) -> Generator[Submit, None, None]:
    """A process pool's submit function (a generator, so the pool closes after use)."""
    import multiprocessing

    with ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(),),
    ) as pool:
        yield lambda task: pool.submit(run_task, task)


def ray_pool(address: str | None) -> Generator[Submit, None, None]:
    """Ray's: a local Ray when ``address`` is ``None``, else the cluster at ``address``."""
    try:
        import ray
    except ModuleNotFoundError as err:
        raise SituatedError(f"'situated sweep --ray' needs {err.name}: pip install 'situated[ray]'") from None

    if address is None:
        ray.init(
            num_cpus=os.cpu_count() or 2,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    else:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(run_task)
        yield lambda task: remote.remote(task).future()
    finally:
        ray.shutdown()


def summary_plot(output: Path, plot: Path, varied: Sequence[str]) -> None:
    """Mean locations reached against each varied parameter, or a histogram of ticks if none varies."""
    import matplotlib as mpl

    mpl.use("Agg")
    import matplotlib.pyplot as plt
    import pyarrow.parquet as pq

    rows = pq.read_table(output, columns=sorted({"error", "ticks", "n_reached", *varied})).to_pylist()
    ok = [r for r in rows if r["error"] is None]
    panels = list(varied) or ["ticks"]
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2), squeeze=False)
    for ax, name in zip(axes[0], panels, strict=True):
        if name == "ticks":
            ax.hist([r["ticks"] for r in ok], bins=20)
            ax.set_xlabel("ticks")
            ax.set_ylabel("episodes")
            continue
        groups: dict[float, list[int]] = {}
        for r in ok:
            groups.setdefault(r[name] if r[name] is not None else math.inf, []).append(r["n_reached"])
        xs = sorted(groups)
        ax.plot(xs, [sum(groups[x]) / len(groups[x]) for x in xs], marker="o")
        ax.set_xlabel(name)
        ax.set_ylabel("mean locations reached")
    fig.suptitle(f"{len(rows)} episodes, {len(rows) - len(ok)} errors")
    fig.tight_layout()
    from situated._files import atomic_write

    try:
        atomic_write(plot, lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)
