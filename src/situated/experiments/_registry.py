"""The experiments by name, and writing an experiment's plot and table."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from situated._files import atomic_write, check_output
from situated.errors import SituatedError
from situated.tables import Scalar, write_table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["EXPERIMENTS", "Experiment", "Result", "Written", "run_experiment"]


@dataclass(frozen=True, slots=True)
class Result:
    """What an experiment found: a table (one row per episode), a short summary, and its plot."""

    columns: dict[str, list[Scalar]]
    summary: tuple[str, ...]
    draw: Callable[[Figure], None]
    """Draws the plot on an empty figure."""


@dataclass(frozen=True, slots=True)
class Experiment:
    """One of the seed's arguments, runnable."""

    name: str
    claim: str
    """What the seed says, which the experiment puts to the test."""
    module: str
    """The module whose ``run(quick: bool, workers: int) -> Result`` runs it."""

    def run(self, *, quick: bool = False, workers: int = 1) -> Result:
        """Run every episode; ``quick`` is the small size CI runs (well under a minute)."""
        module = importlib.import_module(self.module)
        result: Result = module.run(quick, workers)
        return result


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            "latency",
            "High-level strategic reasoning takes more time than the reaction time needed to avoid"
            " obstacles; a hierarchy of controllers is better than a perceive-reason-act pipeline.",
            "situated.experiments.latency",
        ),
        Experiment(
            "state",
            "A purely reactive agent and a dead-reckoning agent neither work very well in complicated"
            " domains; the belief state is often best a model of the world.",
            "situated.experiments.state",
        ),
        Experiment(
            "noise",
            "The body can also have reactions that are not controlled: dead reckoning drifts on a"
            " noisy body, and perception is what corrects it.",
            "situated.experiments.noise",
        ),
    )
}


@dataclass(frozen=True, slots=True)
class Written:
    """An experiment's result and the files it was written to."""

    result: Result
    plot: Path
    table: Path


def run_experiment(
    name: str, out: Path, *, quick: bool = False, workers: int = 1, fmt: str = "csv"
) -> Written:
    """Run the experiment ``name`` and write ``out/NAME.png`` and ``out/NAME.csv`` (or ``.parquet``)."""
    try:
        experiment = EXPERIMENTS[name]
    except KeyError:
        known = ", ".join(EXPERIMENTS)
        raise SituatedError(f"unknown experiment {name!r} (there are: {known})") from None
    if fmt not in {"csv", "parquet"}:
        raise SituatedError(f"table format: expected csv or parquet, got {fmt!r}")
    if out.exists() and not out.is_dir():
        raise SituatedError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SituatedError(f"--out {out}: cannot create the folder: {err.strerror or err}") from None
    table = out / f"{name}.{fmt}"
    plot = out / f"{name}.png"
    # Both outputs are checked before the episodes run, not after.
    check_output(table)
    check_output(plot)
    result = experiment.run(quick=quick, workers=workers)
    write_table(table, result.columns)
    _write_plot(plot, result.draw)
    return Written(result, plot, table)


def _write_plot(path: Path, draw: Callable[[Figure], None]) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.2), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    draw(fig)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
