"""``situated sweep SPEC.yaml``: many episodes over worlds, plans, parameters and seeds."""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Callable, Generator, Iterator
from contextlib import contextmanager
from pathlib import Path

import click

from situated._files import check_output
from situated.errors import SituatedError

__all__ = ["sweep"]

#: What every sweep needs, from the ``sweep`` extra: the engine (numpy, numba), the table (pyarrow), the lock.
NEEDS = ("numpy", "numba", "pyarrow", "filelock")

for _name in NEEDS:
    # Checked, not imported: numba takes a second to import, and the workers import it anyway. A
    # ModuleNotFoundError here is what `situated`'s lazy command group turns into its one-line
    # "needs the extra" error, as for `situated serve`.
    if importlib.util.find_spec(_name) is None:
        raise ModuleNotFoundError(f"No module named {_name!r}", name=_name)

from ._record import check_record, record_episodes, traces_dir  # noqa: E402
from ._run import Submit, done_ids, local_pool, ray_pool, run_episodes, summary_plot, write_results  # noqa: E402 - after the check
from ._spec import Episode, expand, load_spec  # noqa: E402

#: Each worker holds the engine and a world (about 160 MB); more workers than CPUs only add memory.
MAX_WORKERS = max(2, os.cpu_count() or 1)


@contextmanager
def output_lock(shown: Path, out: Path) -> Iterator[None]:
    """Hold ``OUT.lock`` beside the real ``out`` for the whole sweep: no other sweep writes its files.

    ``filelock`` takes an advisory lock (``flock``) on the file: the kernel
    lets it go when the holder ends, even by SIGKILL, so a killed sweep never
    leaves a stale lock. The empty lock file itself stays.
    """
    from filelock import FileLock, Timeout

    path = out.with_name(out.name + ".lock")
    try:
        # Created here first: filelock would create missing folders, and report a folder it cannot
        # write in (such as /proc) as a lock it could not acquire.
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666))
    except OSError as err:
        raise SituatedError(f"{shown}: cannot create its lock file {path}: {err.strerror or err}") from None
    lock = FileLock(path, blocking=False)
    try:
        lock.acquire()
    except Timeout:
        raise SituatedError(
            f"{shown}: another sweep is writing it (it holds {path}); wait for it or choose another --output"
        ) from None
    try:
        yield
    finally:
        lock.release()


@click.command()
@click.argument("spec_file", metavar="SPEC.yaml", type=click.Path(path_type=Path))
@click.option(
    "--output",
    "-o",
    type=click.Path(path_type=Path),
    help="Parquet table (default: the spec's output, or SPEC.parquet).",
)
@click.option(
    "--ray",
    "ray_address",
    is_flag=False,
    flag_value="local",
    default=None,
    metavar="[ADDRESS]",
    help="Run on Ray: a local Ray, or the cluster at ADDRESS.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1, max=MAX_WORKERS),
    default=2,
    show_default=True,
    help="Local processes (at most the number of CPUs, or 2).",
)
@click.option(
    "--chunk",
    type=click.IntRange(min=1),
    default=64,
    show_default=True,
    help="Episodes per task (one batch).",
)
@click.option("--no-plot", is_flag=True, help="Do not write the summary plot.")
@click.option(
    "--record",
    "record",
    multiple=True,
    type=click.IntRange(min=0),
    metavar="N",
    help="Record episode N (from 0, in the sweep's order) as OUT.traces/episode-N.parquet (repeatable).",
)
def sweep(  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    spec_file: Path,
    output: Path | None,
    ray_address: str | None,
    workers: int,
    chunk: int,
    no_plot: bool,
    record: tuple[int, ...],
) -> None:
    """Run the episodes of SPEC.yaml; write one Parquet row per episode and a summary plot.

    A sweep that is stopped and run again skips the episodes it already did.
    Two sweeps cannot write the same output at once: the second is refused.
    """
    spec = load_spec(spec_file)
    shown = output or (spec_file.parent / spec.output if spec.output else spec_file.with_suffix(".parquet"))
    check_output(shown)
    # The real path: the lock, the parts and the table are the same files however the output is named.
    out = Path(os.path.realpath(shown))
    plot = out.with_suffix(".png")
    if not no_plot:
        check_output(plot)
    with output_lock(shown, out):
        episodes = expand(spec, spec_file.parent)
        check_record(spec.record, len(episodes), f"{spec_file}: record")
        check_record(record, len(episodes), "--record")
        _refuse_other_rows(shown, out, episodes)
        _run(episodes, out, ray_address, workers, chunk)
        rows = write_results(out, episodes)
        import pyarrow.parquet as pq

        errors = rows - pq.read_table(out, columns=["error"]).column("error").null_count
        if not no_plot:
            varied = [n for n, v in spec.varied().items() if not isinstance(v, list) or len(v) > 1]
            try:
                summary_plot(out, plot, varied)
            except (OSError, ValueError) as err:
                raise SituatedError(f"{plot}: cannot write the plot: {err}") from None
        # Recorded after the table, inside the lock: the traces are OUT's, and no other sweep writes them.
        recorded = record_episodes(episodes, [*spec.record, *record], out)
    click.echo(f"{rows} episodes ({errors} with errors) -> {shown}")
    if recorded:
        click.echo(f"{len(recorded)} recorded as traces -> {traces_dir(shown)}")


def _refuse_other_rows(shown: Path, out: Path, episodes: list[Episode]) -> None:
    """Refuse an output that holds rows this sweep would drop: another sweep's results are not lost."""
    done = done_ids(out)
    if not done:
        return
    other = len(done - {ep.id for ep in episodes})
    if other:
        raise SituatedError(
            f"{shown}: holds {other:,} rows of another sweep (or of another version of this one);"
            " choose another --output, or delete it to start again"
        )


def _run(episodes: list[Episode], out: Path, ray_address: str | None, workers: int, chunk: int) -> None:
    pool: Generator[Submit, None, None] = (
        local_pool(workers)
        if ray_address is None
        else ray_pool(None if ray_address == "local" else ray_address)
    )
    submit = next(pool)
    try:
        # A bar only for a person watching: to a file or a pipe it would be a bare label.
        if sys.stderr.isatty():
            with click.progressbar(length=len(episodes), label="episodes", file=sys.stderr) as bar:
                advance: Callable[[int], None] = bar.update
                run_episodes(episodes, out, submit=submit, chunk=chunk, progress=advance)
        else:
            run_episodes(episodes, out, submit=submit, chunk=chunk, progress=lambda _: None)
    finally:
        pool.close()  # the pools are generators: closing shuts them down
