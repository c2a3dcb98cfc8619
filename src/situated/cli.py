"""The ``situated`` command line."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from itertools import compress, count, islice
from operator import is_not
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from situated._files import check_output
from situated.delivery import BodyPercept, PlanReport, delivery_robot, plan_finished
from situated.delivery.scenario import Scenario, load_scenario
from situated.errors import SituatedError
from situated.runner import Boundary, Recorder, Runner, RunResult
from situated.trace import Trace

if TYPE_CHECKING:
    from situated.delivery import TopLayer
    from situated.delivery.plot import PathRecorder, RunPath
    from situated.delivery.rules import TopRules

__all__ = ["Ending", "main"]

#: Exit statuses: bad input (one line), an internal error (one line; --debug shows the traceback),
#: Ctrl-C, and standard output closed early (``situated ... | head -1``), as for a process killed by
#: SIGINT or SIGPIPE.
EXIT_USAGE = 2
EXIT_INTERNAL = 1
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141
DEBUG_ENV = "SITUATED_DEBUG"
DEBUG_HINT = f"run 'situated --debug ...' or set {DEBUG_ENV}=1 for the traceback"


class Ending(Enum):
    """Why a run stopped."""

    FINISHED = "finished"
    """The plan is finished: its last location was reached."""
    GAVE_UP = "gave_up"
    """The plan is finished: the robot gave up on its last location."""
    CRASHED = "crashed"
    """The robot crashed into a wall."""
    TICK_LIMIT = "tick_limit"
    """``--steps`` ticks ran before the plan was finished."""

    @property
    def phrase(self) -> str:
        """The ending as ``situated run`` prints it."""
        return _PHRASES[self]


_PHRASES = {
    Ending.FINISHED: "plan finished",
    Ending.GAVE_UP: "gave up",
    Ending.CRASHED: "crashed",
    Ending.TICK_LIMIT: "tick limit reached",
}


@dataclass(frozen=True, slots=True)
class RunSummary:
    """What ``situated run`` reports."""

    arrived: list[tuple[str, int]]
    gave_up: list[tuple[str, int]]
    ticks: int
    crashed: bool
    final: BodyPercept | None
    ending: Ending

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
            "outcome": self.ending.value,
            "final": final,
        }


def ending_of(result: RunResult[PlanReport], crashed: bool) -> Ending:
    """Why a run stopped, from the top layer's last report and the body."""
    report = result.report
    if crashed:
        return Ending.CRASHED
    if report is None or not report.done:
        return Ending.TICK_LIMIT
    return Ending.GAVE_UP if report.gave_up is not None else Ending.FINISHED


class PlanEvents:
    """Arrivals and give-ups, collected from the top layer's reports as a run makes them.

    A recorder for the runner, so that a run keeps its events and not its traces.
    """

    def __init__(self) -> None:
        """Start with no events."""
        self.arrived: list[tuple[str, int]] = []
        self.gave_up: list[tuple[str, int]] = []

    def record(self, _ticks: range, boundaries: tuple[Boundary, ...], /) -> None:
        """Collect the events in the runner's latest chunk."""
        reports: Trace[PlanReport] = boundaries[-1].percepts
        data = reports.data
        # Reports come in runs of one object (the quiet report, mostly): look at each run once.
        starts = [0, *compress(count(1), map(is_not, islice(data, 1, None), data))]
        for start, end in zip(starts, [*starts[1:], len(data)], strict=True):
            r = data[start]
            if r.arrived is None and r.gave_up is None:
                continue
            for t in reports.ticks[start:end]:
                if r.arrived is not None:
                    self.arrived.append((r.arrived, t))
                if r.gave_up is not None:
                    self.gave_up.append((r.gave_up, t))


def summarise(runner: Runner[PlanReport], events: PlanEvents, result: RunResult[PlanReport]) -> RunSummary:
    """The outcome of a finished run: its events, the final pose and why it stopped."""
    body = runner.body.sense()
    crashed = bool(body.crashed)
    return RunSummary(events.arrived, events.gave_up, runner.tick, crashed, body, ending_of(result, crashed))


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


@dataclass(slots=True)
class CliOptions:
    """The options of ``situated`` itself that :func:`main` needs after a command has failed."""

    debug: bool = False


def _set_debug(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    if isinstance(ctx.obj, CliOptions):
        ctx.obj.debug = value


@click.group(cls=LazyGroup, lazy=LAZY_COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="situated")
@click.option(
    "--debug",
    is_flag=True,
    is_eager=True,
    expose_value=False,
    envvar=DEBUG_ENV,
    callback=_set_debug,
    help=f"Show the traceback of an internal error (or set {DEBUG_ENV}=1).",
)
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
    "--animate",
    "animate_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the run as an animation here (.gif, or .mp4 with ffmpeg).",
)
@click.option(
    "--fps",
    type=click.IntRange(min=1, max=50),
    default=15,
    show_default=True,
    help="Animation frames a second.",
)
@click.option(
    "--stride",
    type=click.IntRange(min=1),
    help="Ticks between animation frames [default: at most 150 frames].",
)
@click.option(
    "--trace",
    "trace_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write every boundary's traces as CSV (or Parquet for .parquet).",
)
@click.option(
    "--beliefs/--no-beliefs",
    default=False,
    show_default=True,
    help="With --trace, also write each layer's belief state after each of its ticks (about 20% more time).",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object with the outcome.")
@click.option(
    "--middle-period",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Body ticks per middle-layer tick.",
)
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
    animate_path: Path | None,
    fps: int,
    stride: int | None,
    trace_path: Path | None,
    beliefs: bool,
    as_json: bool,
    middle_period: int,
    top_period: int,
    controller: str,
    middle_rules: tuple[Path, ...],
    top_rules: tuple[Path, ...],
) -> None:
    """Simulate the delivery robot in WORLD: a YAML file, or a shipped world.

    The shipped worlds are default, trap, and three that change as the robot
    runs: moving_target, closing_wall and trap_closing (docs/scenarios.md).

    The run ends when the plan is finished, the robot crashes, or --steps ticks pass.
    """
    from situated.delivery.bundle import Bundle, is_bundle, open_bundle, run_scheduled

    # A world file, or a scenario folder or zip that the viewer's "Export scenario" wrote.
    bundle = open_bundle(world) if is_bundle(world) else Bundle(load_scenario(world))
    scenario = bundle.scenario
    names = _parse_plan(plan, scenario)
    _check_outputs(None if no_plot else plot_path, trace_path, animate_path, beliefs=beliefs)
    top: TopLayer | TopRules
    if bundle.rules:
        if middle_rules or top_rules:
            raise SituatedError(
                f"--middle-rules/--top-rules: {world} is a scenario with rule programs of its own"
            )
        top = bundle.robot(names, middle_period=middle_period, top_period=top_period * middle_period)
    elif controller == "rules" or middle_rules or top_rules:
        top = _rule_robot(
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
            script=scenario.script,
        )
    # The plan as the top layer holds it before the first tick (a --top-rules program may assign
    # its own): a layer's state is made at reset, which the runner does again before it runs.
    top.reset()
    names = top.plan_view().entries
    # A run keeps only what its outputs need: its events, the path for the plot, the trace written
    # as it goes. The animation draws the middle layer's goal too, so it keeps the traces.
    events = PlanEvents()
    recorders: list[Recorder] = [events]
    path = None
    if not no_plot and animate_path is None:
        from situated.delivery.plot import PathRecorder

        path = PathRecorder()
        recorders.append(path)

    def simulate(*more: Recorder) -> tuple[Runner[PlanReport], RunResult[PlanReport]]:
        keep = None if animate_path is not None else 0
        trace_beliefs = beliefs and trace_path is not None
        runner = Runner(top, keep=keep, recorders=[*recorders, *more], trace_beliefs=trace_beliefs)
        if bundle.later() or bundle.plan_changes:
            # Programs replaced and plans edited live: each made before its tick, as it was.
            return runner, run_scheduled(
                runner,
                top,
                steps,
                plan_finished,
                scenario.world,
                versions=bundle.later(),
                plan_changes=bundle.plan_changes,
            )
        return runner, runner.run(steps, plan_finished)

    if trace_path is None:
        runner, result = simulate()
    else:
        from situated.delivery.recording import record_trace

        # The trace is written as the run goes, and is whole (or left as it was) when it stops; with
        # it goes its recording, what `situated serve --replay` needs to show the run again.
        rec = _recording(
            world, bundle, names if plan is not None else None, controller, middle_rules, top_rules
        )
        rec = dataclasses.replace(rec, middle_period=middle_period, top_period=top_period * middle_period)
        runner, result = record_trace(trace_path, rec, simulate)
    summary = summarise(runner, events, result)
    if not no_plot or animate_path is not None:
        drawn = _run_path(scenario, runner, path, summary, names, goals=animate_path is not None)
        _draw(scenario, drawn, None if no_plot else plot_path, animate_path, fps, stride)
    if as_json:
        click.echo(json.dumps(summary.as_json()))
        return
    _print_summary(summary, names, scenario, plot_path if not no_plot else None, trace_path)


def _recording(
    world: str,
    bundle: Any,
    plan: tuple[str, ...] | None,
    controller: str,
    middle_rules: tuple[Path, ...],
    top_rules: tuple[Path, ...],
) -> Any:
    """How ``situated run`` made this run, for the trace's recording."""
    from situated.delivery.bundle import is_bundle

    if is_bundle(world):
        return _bundle_recording(bundle, world, plan)
    scenario = bundle.scenario
    from situated._files import read_input
    from situated.delivery.recording import Recording, RulesFile, world_source
    from situated.delivery.scenario import MAX_WORLD_FILE_BYTES

    def texts(files: tuple[Path, ...]) -> tuple[RulesFile, ...]:
        return tuple(
            RulesFile(str(f), read_input(f, what="rule file", limit=MAX_WORLD_FILE_BYTES)) for f in files
        )

    rules = controller == "rules" or bool(middle_rules or top_rules)
    own_plan = None
    if top_rules:
        from situated.delivery.rules import load_rules, startup_plan

        own_plan = startup_plan(load_rules(top_rules))
    return Recording(
        world_source(world),
        None if own_plan is not None else (plan if plan is not None else scenario.plan),
        "rules" if rules else "python",
        scenario.body,
        scenario.middle,
        middle_rules=texts(middle_rules),
        top_rules=texts(top_rules),
    )


def _bundle_recording(bundle: Any, name: str, plan: tuple[str, ...] | None) -> Any:
    """``rec`` for a scenario folder or zip: its world as a world file's text, its programs and plan changes.

    A plan change is recorded as the edit a viewer makes (``plan_set``), see ``PlanChange.as_edit``.
    """
    from situated.delivery.recording import Recording, bundle_world_source

    sc = bundle.scenario
    return Recording(
        bundle_world_source(bundle, name),
        plan if plan is not None else sc.plan,
        "rules" if bundle.rules else "python",
        sc.body,
        sc.middle,
        edits=tuple(c.as_edit() for c in bundle.plan_changes),
        programs=bundle.versions,
    )


def _check_outputs(
    plot: Path | None, trace: Path | None, animation: Path | None, *, beliefs: bool = False
) -> None:
    """Find a path that cannot be written before the run, not after it (and --beliefs without a trace)."""
    if beliefs and trace is None:
        raise SituatedError("--beliefs: the belief states are written into the trace; give --trace PATH too")
    for out in (plot, trace):
        if out is not None:
            check_output(out)
    if animation is not None:
        from situated.delivery.animate import check_animation

        check_animation(animation)


def _draw(
    scenario: Scenario,
    drawn: RunPath,
    plot: Path | None,
    animation: Path | None,
    fps: int,
    stride: int | None,
) -> None:
    """Write the plot and the animation that were asked for."""
    if plot is not None:
        from situated.delivery.plot import plot_path

        plot_path(scenario.world, drawn, plot)
    if animation is not None:
        from situated.delivery.animate import write_animation

        write_animation(scenario.world, drawn, animation, fps=fps, stride=stride, body=scenario.body)


def _run_path(
    scenario: Scenario,
    runner: Runner[PlanReport],
    path: PathRecorder | None,
    summary: RunSummary,
    plan: tuple[str, ...],
    *,
    goals: bool,
) -> RunPath:
    """What the plot and the animation draw of a finished run: the recorded path, arrivals, give-ups.

    With ``goals`` (the runner kept its traces), also the heading and the middle
    layer's goal at each tick: what the top layer told it.
    """
    from situated.delivery.plot import PathRecorder, RunPath, Visit
    from situated.trace import FIRST_TICK

    if path is None:  # the runner kept its traces
        path = PathRecorder(runner.boundaries[0].percepts.data)

    def visit(name: str, tick: int) -> Visit:
        return Visit(name, tick, *path.position(tick - FIRST_TICK))

    why = summary.ending.phrase
    if summary.ending is Ending.GAVE_UP and summary.gave_up:
        why = f"gave up on {summary.gave_up[-1][0]}"
    fields: dict[str, Any] = {}
    if goals:
        from situated.delivery.animate import goals_at

        trace = runner.boundaries[0].percepts
        fields["heading"] = RunPath.from_percepts(trace.data).heading
        commands = runner.boundaries[1].commands if len(runner.boundaries) > 2 else None
        if commands is not None:
            fields["goal_x"], fields["goal_y"] = goals_at(commands, trace.ticks)
    return path.run_path(
        plan=plan,
        arrived=tuple(visit(n, t) for n, t in summary.arrived if len(path)),
        gave_up=tuple(visit(n, t) for n, t in summary.gave_up if len(path)),
        outcome=why,
        crashed=summary.crashed,
        ticks=summary.ticks,
        world_name=scenario.source,
        arrive_within=scenario.middle.arrive_within,
        **fields,
    )


def _rule_robot(
    scenario: Scenario,
    plan: tuple[str, ...],
    plan_given: bool,
    middle_files: tuple[Path, ...],
    top_files: tuple[Path, ...],
    middle_period: int,
    top_period: int,
) -> TopRules:
    from situated.delivery.rules import load_rules, rule_robot, startup_plan

    middle_program = load_rules(middle_files) if middle_files else None
    top_program = load_rules(top_files) if top_files else None
    own_plan = startup_plan(top_program) if top_program is not None else None
    if own_plan is not None:
        if plan_given:
            raise SituatedError("--plan: the --top-rules files assign to_do at time 0 themselves")
        scenario.world.check_plan(own_plan)
    return rule_robot(
        scenario.world,
        None if own_plan is not None else plan,
        middle_program=middle_program,
        top_program=top_program,
        body=scenario.body,
        middle=scenario.middle,
        middle_period=middle_period,
        top_period=top_period * middle_period,
        script=scenario.script,
    )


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
    why = summary.ending.phrase
    if summary.ending is Ending.GAVE_UP and summary.gave_up:
        why = f"gave up on {summary.gave_up[-1][0]}"
    where = "" if f is None else f", at ({f.x:.2f}, {f.y:.2f}) heading {f.compass:.1f}"
    click.echo(f"stopped after {summary.ticks} ticks: {why}{where}")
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
    """Run the command line and return its exit status; no error ever shows a traceback by default.

    Bad input is one line on stderr and status 2. Anything unexpected is one
    line and status 1, with the traceback under ``--debug`` or
    ``SITUATED_DEBUG=1``. Ctrl-C is status 130; a closed standard output
    (``situated run | head -1``) ends the command quietly with status 141.
    """
    options = CliOptions()
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        # Not cli.main(): it turns Ctrl-C and a closed pipe into its own exits, with output of its own.
        with cli.make_context("situated", args, obj=options) as ctx:
            code = cli.invoke(ctx)
        sys.stdout.flush()  # a closed pipe shows here rather than as a traceback at exit
    except (Exception, KeyboardInterrupt) as err:  # noqa: BLE001 - the one place every failure is reported
        return _status(err, options)
    # Commands return None, or an exit status.
    return code if isinstance(code, int) else 0


def _status(err: BaseException, options: CliOptions) -> int:  # noqa: PLR0911 - one status per kind of failure
    """Report ``err`` in one line (and its traceback under --debug); the exit status for it."""
    if isinstance(err, click.exceptions.Exit):
        return int(err.exit_code)
    if isinstance(err, click.exceptions.NoArgsIsHelpError):
        err.show()  # a bare `situated` or `situated rules`: the help, as click shows it
        return err.exit_code
    if isinstance(err, click.ClickException):
        return _fail(f"error: {err.format_message()}", EXIT_USAGE)
    if isinstance(err, SituatedError):
        return _fail(f"error: {err}", EXIT_USAGE)
    if isinstance(err, BrokenPipeError):
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    if options.debug:
        traceback.print_exception(err)
    if isinstance(err, KeyboardInterrupt | click.exceptions.Abort):
        return _fail("interrupted", EXIT_INTERRUPTED)
    if isinstance(err, MemoryError):
        return _fail(f"error: out of memory ({DEBUG_HINT})", EXIT_INTERNAL)
    if isinstance(err, OSError) and err.filename is not None:
        # The system refused a file: the environment, like bad input, is the user's to fix.
        return _fail(f"error: {err.filename}: {err.strerror or err}", EXIT_USAGE)
    what = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
    return _fail(f"internal error: {what} ({DEBUG_HINT})", EXIT_INTERNAL)


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


def _fail(message: str, code: int) -> int:
    with contextlib.suppress(OSError):  # stderr is gone too: the status is all that is left
        click.echo(f"situated: {_one_line(message)}", err=True)
    return code


def _silence_stdout() -> None:
    """Point standard output at /dev/null, so that the interpreter's last flush does not fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return  # not a real file (a test's capture): nothing will be flushed at exit
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
