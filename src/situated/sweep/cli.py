"""``situated sweep SPEC.yaml``: many episodes over worlds, plans, parameters and seeds."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import click

from situated.errors import SituatedError

from ._run import local_pool, ray_pool, run_episodes, summary_plot, write_results
from ._spec import expand, load_spec

__all__ = ["sweep"]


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
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True, help="Local processes.")
@click.option(
    "--chunk",
    type=click.IntRange(min=1),
    default=64,
    show_default=True,
    help="Episodes per task (one batch).",
)
@click.option("--no-plot", is_flag=True, help="Do not write the summary plot.")
def sweep(  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    spec_file: Path, output: Path | None, ray_address: str | None, workers: int, chunk: int, no_plot: bool
) -> None:
    """Run the episodes of SPEC.yaml; write one Parquet row per episode and a summary plot.

    A sweep that is stopped and run again skips the episodes it already did.
    """
    spec = load_spec(spec_file)
    episodes = expand(spec, spec_file.parent)
    out = output or (spec_file.parent / spec.output if spec.output else spec_file.with_suffix(".parquet"))
    pool = (
        local_pool(workers)
        if ray_address is None
        else ray_pool(None if ray_address == "local" else ray_address)
    )
    submit = next(pool)
    try:
        with click.progressbar(length=len(episodes), label="episodes", file=sys.stderr) as bar:
            advance: Callable[[int], None] = bar.update
            run_episodes(episodes, out, submit=submit, chunk=chunk, progress=advance)
    finally:
        close = getattr(pool, "close", None)  # the pools are generators: closing shuts them down
        if close is not None:
            close()
    rows = write_results(out, episodes)
    errors = 0
    import pyarrow.parquet as pq

    errors = sum(e is not None for e in pq.read_table(out, columns=["error"]).column("error").to_pylist())
    if not no_plot:
        varied = [n for n, v in spec.parameters.items() if not isinstance(v, list) or len(v) > 1]
        try:
            summary_plot(out, out.with_suffix(".png"), varied)
        except (OSError, ValueError) as err:
            raise SituatedError(f"{out.with_suffix('.png')}: cannot write the plot: {err}") from None
    click.echo(f"{rows} episodes ({errors} with errors) -> {out}")
