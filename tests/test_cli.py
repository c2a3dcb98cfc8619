"""The command line: the default run, its outputs, and its one-line errors."""

from __future__ import annotations

import errno
import importlib
import json
import os
import signal
import stat
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import click
import pandas as pd
import pytest

import situated.cli
import situated.delivery.worlds
from situated.cli import cli, main

WHOLE_SYSTEM = Path(situated.cli.__file__).parent / "delivery" / "programs" / "whole_system.pl"


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_outcome_of_the_default_run(capsys, tmp_path):
    """--json prints the arrivals in plan order, the tick count, the crash flag and the final pose."""
    code, out, _ = run_cli(capsys, "run", "--json", "--no-plot")
    assert code == 0
    result = json.loads(out)
    assert [a["location"] for a in result["arrived"]] == ["o109", "storage", "o109", "o103"]
    assert result["ticks"] == result["arrived"][-1]["tick"]
    assert result["crashed"] is False
    assert set(result["final"]) == {"x", "y", "heading"}


def test_default_run_writes_the_plot(capsys, tmp_path, monkeypatch):
    """With no arguments the default simulation runs and writes a PNG of the path."""
    monkeypatch.chdir(tmp_path)
    code, out, _ = run_cli(capsys, "run")
    assert code == 0
    assert "arrived at o103" in out
    png = (tmp_path / "path.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")


def test_trace_is_a_table_pandas_opens(capsys, tmp_path):
    """--trace writes one row per tick with every boundary's columns; pandas reads it directly."""
    trace = tmp_path / "t.csv"
    code, out, _ = run_cli(capsys, "run", "--json", "--no-plot", "--trace", str(trace), "--top-period", "5")
    assert code == 0
    df = pd.read_csv(trace)
    ticks = json.loads(out)["ticks"]
    assert list(df["tick"]) == list(range(1, ticks + 1))
    assert {
        "body.percept.x",
        "body.percept.whisker",
        "body.command",
        "middle.percept.arrived",
        "middle.command.x",
        "top.percept.done",
    } <= set(df.columns)
    assert set(df["body.command"]) <= {"left", "straight", "right"}
    # the top layer ran every fifth tick: its columns are empty in between
    assert df["middle.percept.arrived"].notna().sum() == len(range(1, ticks + 1, 5))


def test_trace_as_parquet(capsys, tmp_path):
    """A .parquet trace path writes Parquet with the same columns."""
    pytest.importorskip("pyarrow")
    trace = tmp_path / "t.parquet"
    assert run_cli(capsys, "run", "--no-plot", "--json", "--trace", str(trace))[0] == 0
    df = pd.read_parquet(trace)
    assert df["body.percept.crashed"].dtype == bool


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--plan", "o109,kitchen"], "unknown location 'kitchen'"),
        (["run", "missing.yaml"], "missing.yaml: no such world file"),
        (["run", "--steps", "-3"], "--steps"),
        (["run", "--top-period", "0"], "--top-period"),
        (["run", "--plan", ","], "--plan"),
        (["run", "--beliefs"], "--beliefs: the belief states are written into the trace"),
    ],
)
def test_errors_are_one_line_with_exit_status_2(capsys, tmp_path, monkeypatch, args, message):
    """Bad input gives exit status 2 and one line on stderr, and writes no plot."""
    monkeypatch.chdir(tmp_path)
    code, _out, err = run_cli(capsys, *args)
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "path.png").exists()


def test_malformed_world_file_error(capsys, tmp_path):
    """A malformed world file names the file and key; an existing trace file is left as it was."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: {speed: .nan}\n")
    trace = tmp_path / "t.csv"
    trace.write_text("keep me\n")
    code, _, err = run_cli(capsys, "run", str(bad), "--trace", str(trace))
    assert code == 2
    assert "bad.yaml: robot.speed" in err
    assert trace.read_text() == "keep me\n"


def test_console_script_exit_status_and_no_traceback(tmp_path):
    """The installed entry point exits 2 with one line and no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "situated.cli", "run", "--plan", "nowhere"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("situated: error:")
    assert "Traceback" not in proc.stderr


def test_output_into_missing_folder_is_an_error(capsys, tmp_path: Path):
    """Asking for a plot in a folder that does not exist is a one-line error."""
    code, _, err = run_cli(capsys, "run", "--plot", str(tmp_path / "no" / "p.png"))
    assert code == 2
    assert "does not exist" in err


# Why a run stopped.


def test_each_ending_is_named_in_text_and_json(capsys, tmp_path: Path):
    """The last line and --json's outcome say plan finished, crashed, gave up or tick limit reached."""
    gives_up = tmp_path / "gives_up.yaml"
    trap = (Path(situated.delivery.worlds.__file__).parent / "trap.yaml").read_text(encoding="utf-8")
    gives_up.write_text(trap + "controller: {give_up_after: 50}\n", encoding="utf-8")
    cases = [
        (["default"], "plan finished", "finished", 281),
        (["trap"], "crashed", "crashed", 101),
        ([str(gives_up)], "gave up on goal", "gave_up", 51),
        (["default", "--steps", "5"], "tick limit reached", "tick_limit", 5),
    ]
    for args, phrase, outcome, ticks in cases:
        code, out, _ = run_cli(capsys, "run", "--no-plot", *args)
        assert code == 0
        assert out.splitlines()[-1].startswith(f"stopped after {ticks} ticks: {phrase}, at (")
        code, out, _ = run_cli(capsys, "run", "--no-plot", "--json", *args)
        result = json.loads(out)
        assert (result["outcome"], result["ticks"]) == (outcome, ticks)
        assert result["crashed"] is (outcome == "crashed")


def test_the_trap_world_does_what_its_description_says(capsys):
    """`situated run trap`: the seed's robot never arrives; it crashes into the east wall at tick 101."""
    header = (Path(situated.delivery.worlds.__file__).parent / "trap.yaml").read_text(encoding="utf-8")
    assert "crashes, at\n# tick 101" in header
    code, out, _ = run_cli(capsys, "run", "trap", "--no-plot", "--json")
    result = json.loads(out)
    assert code == 0 and result["arrived"] == [] and result["outcome"] == "crashed"
    assert result["ticks"] == 101
    assert 59 < result["final"]["x"] < 60  # at the east wall x = 60, short of the goal at (90, 25)


# Output paths: only regular files, one line for every OS error, checked before the run.


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_args: object, **_kwargs: object) -> None:
        pytest.fail("the simulation ran before the output path was checked")

    monkeypatch.setattr(situated.cli, "delivery_robot", refuse)


@pytest.mark.parametrize("option", ["--plot", "--trace"])
def test_an_output_that_is_not_a_regular_file_is_refused_before_the_run(
    capsys, tmp_path, monkeypatch, option
):
    """A FIFO (or a link to one) at --plot or --trace is one line, exit 2, before simulating; it is kept."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    link = tmp_path / "link.csv"
    link.symlink_to(fifo)
    _no_simulation(monkeypatch)
    for path in (fifo, link):
        code, _, err = run_cli(capsys, "run", option, str(path))
        assert code == 2
        assert (
            err
            == f"situated: error: {path}: is a FIFO"
            + (f" (the link points to {fifo})" if path == link else "")
            + "; only a regular file is written\n"
        )
        assert stat.S_ISFIFO(fifo.stat().st_mode)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
@pytest.mark.parametrize("option", ["--plot", "--trace"])
def test_an_output_in_proc_is_one_line_before_the_run(capsys, monkeypatch, option):
    """`--plot /proc/x.png` or `--trace /proc/out.csv` is one line naming the path, exit 2, before the run."""
    _no_simulation(monkeypatch)
    path = "/proc/x.png" if option == "--plot" else "/proc/out.csv"
    code, _, err = run_cli(capsys, "run", option, path)
    assert code == 2
    assert err.startswith(f"situated: error: {path}: cannot create a file in '/proc'")
    assert err.count("\n") == 1


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_an_os_error_while_writing_is_one_line_and_leaves_the_old_files(capsys, tmp_path, monkeypatch, code):
    """A disk that fills or turns read-only while writing is one line naming the path; old outputs stay."""
    plot, trace = tmp_path / "p.png", tmp_path / "t.csv"
    plot.write_bytes(b"old plot")
    trace.write_text("old trace\n")

    def refuse(self: Path, target: Path) -> Path:
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(Path, "replace", refuse)
    status, _, err = run_cli(capsys, "run", "--plot", str(plot), "--trace", str(trace))
    monkeypatch.undo()
    assert status == 2
    assert err.startswith("situated: error: ") and err.count("\n") == 1
    assert f": cannot write: {os.strerror(code)}" in err and str(tmp_path) in err
    assert plot.read_bytes() == b"old plot" and trace.read_text() == "old trace\n"
    assert [p.name for p in tmp_path.iterdir()] == sorted(["p.png", "t.csv"]) or {
        p.name for p in tmp_path.iterdir()
    } == {"p.png", "t.csv"}


# No command prints a raw traceback.

#: The least each command needs to get past its own argument parsing.
COMMAND_ARGS: dict[str, list[str]] = {
    "run": ["--no-plot"],
    "rules check": ["x.pl"],
    "rules simulate": ["x.pl", "--to", "3", "--show", "p(X)"],
    "serve": [],
    "sweep": ["spec.yaml"],
    "experiment": ["latency"],
}


def _commands(
    group: click.Group, ctx: click.Context, prefix: str = ""
) -> Iterator[tuple[str, click.Command]]:
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        assert command is not None
        path = f"{prefix}{name}"
        yield path, command
        if isinstance(command, click.Group):
            yield from _commands(command, ctx, f"{path} ")


def all_commands() -> list[tuple[str, click.Command]]:
    """Every command and subcommand of `situated`, lazy ones included, by their full names."""
    with click.Context(cli) as ctx:
        return [("", cli), *_commands(cli, ctx)]


def leaf_commands() -> list[tuple[str, click.Command]]:
    return [(path, c) for path, c in all_commands() if not isinstance(c, click.Group)]


def test_every_command_is_covered_by_the_failure_tests():
    """The failure tests below know how to reach every command there is, so a new one cannot be missed."""
    assert {path for path, _ in leaf_commands()} == set(COMMAND_ARGS)


FAILURES = [
    (RuntimeError("boom"), 1, "internal error: RuntimeError: boom"),
    (ValueError("first\nsecond"), 1, "internal error: ValueError: first; second"),
    (RecursionError("maximum recursion depth exceeded"), 1, "internal error: RecursionError"),
    (MemoryError(), 1, "error: out of memory"),
    (OSError(errno.EIO, "I/O error"), 1, "internal error: OSError"),
    (KeyboardInterrupt(), 130, "interrupted"),
]


@pytest.mark.parametrize(("error", "status", "message"), FAILURES, ids=lambda v: type(v).__name__)
@pytest.mark.parametrize("command", list(COMMAND_ARGS))
def test_an_unexpected_exception_in_any_command_is_one_line(
    capsys, monkeypatch, command, error, status, message
):
    """Whatever a command raises, stderr gets one line and the status says what kind of failure it was."""
    target = dict(leaf_commands())[command]

    def fail(*_args: object, **_kwargs: object) -> None:
        raise error

    monkeypatch.setattr(target, "callback", fail)
    monkeypatch.delenv("SITUATED_DEBUG", raising=False)
    code, _, err = run_cli(capsys, *command.split(), *COMMAND_ARGS[command])
    assert code == status
    assert err.startswith(f"situated: {message}")
    assert err.count("\n") == 1 and "Traceback" not in err
    assert ("--debug" in err) == (status == 1)


@pytest.mark.parametrize("how", ["option", "environment"])
def test_debug_shows_the_traceback(capsys, monkeypatch, how):
    """`situated --debug` or SITUATED_DEBUG=1 prints the traceback, then the same one line and status."""
    monkeypatch.setattr(situated.cli, "load_scenario", _raise_runtime_error)
    args = ["run"]
    if how == "option":
        args.insert(0, "--debug")
    else:
        monkeypatch.setenv("SITUATED_DEBUG", "1")
    code, _, err = run_cli(capsys, *args)
    assert code == 1
    assert err.startswith("Traceback (most recent call last):")
    assert "in _raise_runtime_error" in err
    assert err.splitlines()[-1].startswith("situated: internal error: RuntimeError: injected")


def _raise_runtime_error(*_args: object, **_kwargs: object) -> None:
    raise RuntimeError("injected")


def test_debug_off_in_the_environment_keeps_the_one_line(capsys, monkeypatch):
    """SITUATED_DEBUG=0 is off: still one line, no traceback."""
    monkeypatch.setattr(situated.cli, "load_scenario", _raise_runtime_error)
    monkeypatch.setenv("SITUATED_DEBUG", "0")
    code, _, err = run_cli(capsys, "run")
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err


def _injections(tmp_path: Path) -> dict[str, tuple[str, str, list[str]]]:
    """For each command group, a function deep inside it to break, and the arguments that reach it."""
    rules = tmp_path / "r.pl"
    rules.write_text("p(1).\n", encoding="utf-8")
    spec = tmp_path / "spec.yaml"
    spec.write_text("worlds: [default]\n", encoding="utf-8")
    return {
        "run": ("situated.cli", "delivery_robot", ["run", "--no-plot"]),
        "rules check": ("situated.rules", "check_program", ["rules", "check", str(rules)]),
        "rules simulate": (
            "situated.rules",
            "Engine",
            ["rules", "simulate", str(rules), "--to", "2", "--show", "p(X)"],
        ),
        "serve": ("situated.web.cli", "load_scenario", ["serve"]),
        "sweep": ("situated.sweep.cli", "load_spec", ["sweep", str(spec)]),
        "experiment": ("situated.experiments.cli", "run_experiment", ["experiment", "latency", "--quick"]),
    }


@pytest.mark.parametrize("group", list(COMMAND_ARGS))
def test_a_failure_deep_inside_each_command_is_one_line(capsys, monkeypatch, tmp_path, group):
    """A RuntimeError from a function a command calls is one line, exit 1, with the --debug pointer."""
    module, name, args = _injections(tmp_path)[group]
    monkeypatch.setattr(importlib.import_module(module), name, _raise_runtime_error)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("SITUATED_DEBUG", raising=False)
    code, _, err = run_cli(capsys, *args)
    assert code == 1
    assert err == (
        "situated: internal error: RuntimeError: injected"
        " (run 'situated --debug ...' or set SITUATED_DEBUG=1 for the traceback)\n"
    )


def _situated(*args: str, **kwargs: Any) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if k != "SITUATED_DEBUG"}
    return subprocess.Popen(  # noqa: S603 - our own interpreter and module
        [sys.executable, "-m", "situated.cli", *args], text=True, env=env, **kwargs
    )


@pytest.mark.parametrize(
    "args",
    [
        ["run", "--no-plot"],
        ["rules", "simulate", str(WHOLE_SYSTEM), "--to", "3000", "--show", "val(robot_pos,(X,Y),T)"],
    ],
    ids=["run", "rules simulate"],
)
def test_a_closed_stdout_ends_quietly(args):
    """`situated ... | head -1`: with the reader gone, no traceback; status 141, as for SIGPIPE."""
    read, write = os.pipe()
    os.close(read)  # the reader has gone before the first line: every write fails
    try:
        proc = _situated(*args, stdout=write, stderr=subprocess.PIPE)
    finally:
        os.close(write)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 141
    assert err == ""


def test_ctrl_c_is_one_line_and_status_130():
    """SIGINT while a command runs (here, printing a long simulation) ends it with one line and status 130."""
    proc = _situated(
        "rules",
        "simulate",
        str(WHOLE_SYSTEM),
        "--to",
        "100000000",
        "--show",
        "val(robot_pos,(X,Y),T)",
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("0: ")  # the command is running
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130
    assert err == "situated: interrupted\n"


# Help for everything.


@pytest.mark.parametrize(("path", "command"), all_commands(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_command_and_option_has_help(path, command):
    """`--help` explains every command and each of its options; none is left bare."""
    assert (command.help or "").strip(), f"situated {path} has no help"
    bare = [
        p.opts[0]
        for p in command.params
        if isinstance(p, click.Option) and not p.hidden and not (p.help or "").strip()
    ]
    assert bare == [], f"situated {path}: options without help: {bare}"


@pytest.mark.parametrize("args", [[], ["rules"]])
def test_a_bare_group_shows_its_help(capsys, args):
    """`situated` or `situated rules` alone prints the group's help, as click does, rather than an error."""
    code, _, err = run_cli(capsys, *args)
    assert code == 2
    assert err.startswith("Usage: situated")
    assert "Commands:" in err and "situated: error" not in err


@pytest.mark.parametrize("command", [["run"], ["rules", "check"], ["run", "--middle-rules"]])
def test_an_input_that_is_a_fifo_is_refused_at_once(capsys, tmp_path: Path, command: list[str]):
    """A world or rule file that is a FIFO is one line and exit 2; reading it never waits for a writer."""
    fifo = tmp_path / "input"
    os.mkfifo(fifo)
    code, out, err = run_cli(capsys, *command, str(fifo), "--no-plot" if command[0] == "run" else "--")
    assert code == 2, (out, err)
    assert "regular file" in err
    assert err.count("\n") == 1
