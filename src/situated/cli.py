"""The ``situated`` command line."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from situated.delivery import BodyPercept, PlanReport, delivery_robot, plan_finished
from situated.errors import SituatedError
from situated.runner import Runner
from situated.scenario import Scenario, load_scenario

__all__ = ["main"]

EXIT_USAGE = 2


@dataclass(frozen=True, slots=True)
class RunSummary:
    """What ``situated run`` reports."""

    arrived: list[tuple[str, int]]
    gave_up: list[tuple[str, int]]
    ticks: int
    crashed: bool
    final: BodyPercept | None

    def as_json(self) -> dict[str, Any]:
        """The ``--json`` object."""
        final = None
        if self.final is not None:
            final = {"x": self.final.x, "y": self.final.y, "heading": self.final.compass}
        return {
            "arrived": [{"location": name, "tick": t} for name, t in self.arrived],
            "gave_up": [{"location": name, "tick": t} for name, t in self.gave_up],
            "ticks": self.ticks,
            "crashed": self.crashed,
            "final": final,
        }


def summarise(runner: Runner[PlanReport]) -> RunSummary:
    """Read arrivals, give-ups and the final pose off a finished run's traces."""
    reports = runner.boundaries[-1].percepts
    arrived = [(r.arrived, t) for t, r in reports.items() if r.arrived is not None]
    gave_up = [(r.gave_up, t) for t, r in reports.items() if r.gave_up is not None]
    body = runner.body.sense()
    return RunSummary(arrived, gave_up, runner.tick, bool(body.crashed), body)


def _parse_plan(text: str | None, scenario: Scenario) -> tuple[str, ...]:
    if text is None:
        return scenario.plan
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise SituatedError("--plan: expected comma-separated location names, e.g. o109,storage")
    for name in names:
        if name not in scenario.world.locations:
            known = ", ".join(sorted(scenario.world.locations)) or "none"
            raise SituatedError(f"--plan: unknown location {name!r} (the world has: {known})")
    return names


class LazyGroup(click.Group):
    """A command group whose heavier subcommands are imported only when used.

    ``situated serve`` needs the web extra and ``situated sweep`` the batched
    engine; ``situated run`` should start without importing either.
    """

    def __init__(self, *args: Any, lazy: dict[str, str] | None = None, **kwargs: Any) -> None:
        """``lazy`` maps a command name to ``"module:attribute"``."""
        super().__init__(*args, **kwargs)
        self.lazy = dict(lazy or {})

    def list_commands(self, ctx: click.Context) -> list[str]:
        """Eager and lazy commands, sorted."""
        return sorted({*super().list_commands(ctx), *self.lazy})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        """Import a lazy command on first use."""
        target = self.lazy.get(cmd_name)
        if target is None:
            return super().get_command(ctx, cmd_name)
        module_name, attr = target.split(":")
        import importlib

        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            extra = LAZY_EXTRAS.get(cmd_name, cmd_name)
            raise click.ClickException(
                f"'situated {cmd_name}' needs {err.name}: pip install 'situated[{extra}]'"
            ) from None
        command: click.Command = getattr(module, attr)
        return command


#: Subcommands that live beside the modules they drive.
LAZY_COMMANDS: dict[str, str] = {}
#: The extra that brings each lazy command's dependencies.
LAZY_EXTRAS: dict[str, str] = {}


@click.group(cls=LazyGroup, lazy=LAZY_COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="situated")
def cli() -> None:
    """Situated robots: bodies, controllers and hierarchies of layers (Poole & Mackworth, ch. 2)."""


@cli.command()
@click.argument("world", default="default", metavar="[WORLD]")
@click.option("--plan", help="Comma-separated location names; the world's own plan by default.")
@click.option("--steps", type=click.IntRange(min=0), default=5000, show_default=True, help="Tick limit.")
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=Path("path.png"),
    show_default=True,
    help="Write a PNG of the path here.",
)
@click.option("--no-plot", is_flag=True, help="Do not write the plot.")
@click.option(
    "--trace",
    "trace_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write every boundary's traces as CSV (or Parquet for .parquet).",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object with the outcome.")
@click.option("--middle-period", type=click.IntRange(min=1), default=1, show_default=True)
@click.option("--top-period", type=click.IntRange(min=1), default=1, show_default=True)
def run(
    world: str,
    plan: str | None,
    steps: int,
    plot_path: Path,
    no_plot: bool,
    trace_path: Path | None,
    as_json: bool,
    middle_period: int,
    top_period: int,
) -> None:
    """Simulate the delivery robot in WORLD: a YAML file, or a shipped world (default, trap).

    The run ends when the plan is finished, the robot crashes, or --steps ticks pass.
    """
    scenario = load_scenario(world)
    names = _parse_plan(plan, scenario)
    top = delivery_robot(
        scenario.world,
        names,
        body=scenario.body,
        middle=scenario.middle,
        middle_period=middle_period,
        top_period=top_period * middle_period,
    )
    runner = Runner(top)
    runner.run(steps, plan_finished)
    summary = summarise(runner)
    # Outputs are written only after the run succeeded, each one whole or not at all.
    if trace_path is not None:
        from situated.tables import table_columns, write_table

        write_table(trace_path, table_columns(runner.boundaries, runner.tick))
    if not no_plot:
        from situated.plot import plot_path as draw

        draw(scenario.world, runner.boundaries[0].percepts.data, plot_path, crashed=summary.crashed)
    if as_json:
        click.echo(json.dumps(summary.as_json()))
        return
    _print_summary(summary, names, scenario, plot_path if not no_plot else None, trace_path)


def _print_summary(
    summary: RunSummary,
    plan: Sequence[str],
    scenario: Scenario,
    plot: Path | None,
    trace: Path | None,
) -> None:
    click.echo(f"world: {scenario.source}; plan: {', '.join(plan)}")
    for name, t in summary.arrived:
        click.echo(f"  tick {t:5d}  arrived at {name}")
    for name, t in summary.gave_up:
        click.echo(f"  tick {t:5d}  gave up on {name}")
    f = summary.final
    end = "crashed" if summary.crashed else "stopped"
    if f is not None:
        click.echo(f"{end} after {summary.ticks} ticks at ({f.x:.2f}, {f.y:.2f}) heading {f.compass:.1f}")
    if plot is not None:
        click.echo(f"plot: {plot}")
    if trace is not None:
        click.echo(f"trace: {trace}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; errors are one line on stderr with exit status 2."""
    try:
        cli.main(
            args=list(argv) if argv is not None else None,
            prog_name="situated",
            standalone_mode=False,
        )
    except click.exceptions.Exit as done:
        return int(done.exit_code)
    except click.ClickException as err:
        click.echo(f"situated: error: {err.format_message()}", err=True)
        return EXIT_USAGE
    except click.exceptions.Abort:
        click.echo("situated: aborted", err=True)
        return 1
    except SituatedError as err:
        click.echo(f"situated: error: {err}", err=True)
        return EXIT_USAGE
    return 0


if __name__ == "__main__":
    sys.exit(main())
