"""The ``situated`` command line."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from situated.body import VirtualBody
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
LAZY_COMMANDS: dict[str, str] = {
    "serve": "situated.web.cli:serve",
    "sweep": "situated.sweep.cli:sweep",
    "experiment": "situated.experiments.cli:experiment",
}
#: The extra that brings each lazy command's dependencies.
LAZY_EXTRAS: dict[str, str] = {"serve": "web", "sweep": "sweep"}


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
@click.option(
    "--top-period",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Middle-layer ticks per top-layer tick.",
)
@click.option(
    "--controller",
    type=click.Choice(["python", "rules"]),
    default="python",
    show_default=True,
    help="Run the middle and top layers in Python, or from the seed's rules.",
)
@click.option(
    "--middle-rules",
    multiple=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Rule files replacing the shipped middle layer (repeat for several); implies --controller rules.",
)
@click.option(
    "--top-rules",
    multiple=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Rule files replacing the shipped top layer (repeat for several); implies --controller rules.",
)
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
    controller: str,
    middle_rules: tuple[Path, ...],
    top_rules: tuple[Path, ...],
) -> None:
    """Simulate the delivery robot in WORLD: a YAML file, or a shipped world (default, trap).

    The run ends when the plan is finished, the robot crashes, or --steps ticks pass.
    """
    scenario = load_scenario(world)
    names = _parse_plan(plan, scenario)
    top: VirtualBody[PlanReport, None]
    if controller == "rules" or middle_rules or top_rules:
        top, names = _rule_robot(
            scenario, names, plan is not None, middle_rules, top_rules, middle_period, top_period
        )
    else:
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


def _rule_robot(
    scenario: Scenario,
    plan: tuple[str, ...],
    plan_given: bool,
    middle_files: tuple[Path, ...],
    top_files: tuple[Path, ...],
    middle_period: int,
    top_period: int,
) -> tuple[VirtualBody[PlanReport, None], tuple[str, ...]]:
    from situated.delivery.rules import load_rules, rule_robot, startup_plan

    middle_program = load_rules(middle_files) if middle_files else None
    top_program = load_rules(top_files) if top_files else None
    own_plan = startup_plan(top_program) if top_program is not None else None
    if own_plan is not None:
        if plan_given:
            raise SituatedError("--plan: the --top-rules files assign to_do at time 0 themselves")
        scenario.world.check_plan(own_plan)
    top = rule_robot(
        scenario.world,
        None if own_plan is not None else plan,
        middle_program=middle_program,
        top_program=top_program,
        body=scenario.body,
        middle=scenario.middle,
        middle_period=middle_period,
        top_period=top_period * middle_period,
    )
    return top, own_plan if own_plan is not None else plan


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


@cli.group()
def rules() -> None:
    """Check rule programs, and run whole-system programs."""


@rules.command("check")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
def rules_check(files: tuple[Path, ...]) -> None:
    """Load FILES as one program and report its errors and warnings (exit status 2 on errors).

    A file whose header says "Goes with: other.pl" is checked with those files too, as it is run.
    """
    from situated.delivery.rules import load_rules
    from situated.rules import check_program, companions

    given = list(files)
    for f in files:
        for other in companions(f):
            if other not in given:
                given.append(other)
                click.echo(f"{f}: goes with {other} (its header says so); checking them together", err=True)
    diagnostics = check_program(load_rules(given))
    for d in diagnostics:
        click.echo(str(d))
    errors = sum(d.severity == "error" for d in diagnostics)
    warnings = len(diagnostics) - errors
    click.echo(f"{len(given)} file(s): {errors} error(s), {warnings} warning(s)", err=True)
    if errors:
        raise click.exceptions.Exit(EXIT_USAGE)


@rules.command("simulate")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--from",
    "from_tick",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="First tick to print.",
)
@click.option(
    "--to", "to_tick", type=click.IntRange(min=0), required=True, help="Last tick to run and print."
)
@click.option(
    "--show", "shows", multiple=True, required=True, help="A goal whose bindings to print each tick."
)
def rules_simulate(files: tuple[Path, ...], from_tick: int, to_tick: int, shows: tuple[str, ...]) -> None:
    """Run a whole-system program (robot and environment as rules); print --show's bindings, a line a tick.

    The program always runs from tick 0; only ticks --from to --to are printed,
    so a window shows exactly the lines of the whole run.
    """
    from situated.delivery.rules import load_rules
    from situated.rules import Engine, RuleError

    if to_tick < from_tick:
        raise SituatedError(f"--to {to_tick} is before --from {from_tick}")
    try:
        engine = Engine(load_rules(files))
        queries = [engine.compile_query(goal) for goal in shows]
        for step in engine.simulate(from_tick, to_tick, queries):
            click.echo(str(step))
    except RuleError as err:
        raise SituatedError(str(err)) from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; errors are one line on stderr with exit status 2."""
    try:
        code = cli.main(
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
    # Without standalone mode click returns a command's exit status instead of exiting.
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
