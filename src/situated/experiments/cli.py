"""``situated experiment NAME``: run one of the seed's arguments and write its plot and table."""

from __future__ import annotations

from pathlib import Path

import click

from ._episodes import workers_default
from ._registry import EXPERIMENTS, run_experiment

__all__ = ["experiment"]


@click.command()
@click.argument("name", type=click.Choice(list(EXPERIMENTS)))
@click.option("--quick", is_flag=True, help="A small size that runs in well under a minute (for CI).")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path(),
    show_default=True,
    help="Folder for NAME.png and the table (created if missing).",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["csv", "parquet"]),
    default="csv",
    show_default=True,
    help="Table format.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Worker processes for the episodes (default: up to 2, one per core).",
)
def experiment(name: str, quick: bool, out: Path, fmt: str, workers: int | None) -> None:
    """Run experiment NAME (latency, state, noise); write NAME.png and NAME.csv; print a summary."""
    done = run_experiment(name, out, quick=quick, workers=workers or workers_default(), fmt=fmt)
    click.echo(f"{name}: {EXPERIMENTS[name].claim}")
    for line in done.result.summary:
        click.echo(f"  {line}")
    click.echo(f"plot: {done.plot}")
    click.echo(f"table: {done.table}")
