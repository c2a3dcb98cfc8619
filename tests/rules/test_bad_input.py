"""Bad rule input on the command line: one line naming file:line:column, exit 2, nothing half-written."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import pytest

from situated.cli import main
from situated.delivery.rules import MIDDLE_PROGRAMS

ONE_ERROR = re.compile(r"situated: error: (?P<where>[^:\n]+:\d+:\d+): (?P<message>[^\n]*)\n\Z")


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def one_error(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[str, str]:
    """Run the command; it must fail with exit status 2 and one error line. (where, message)."""
    code, out, err = run_cli(capsys, *args)
    assert code == 2, (out, err)
    match = ONE_ERROR.fullmatch(err)
    assert match is not None, err
    assert "Traceback" not in err
    return match["where"], match["message"]


def shipped_middle() -> list[str]:
    """``--middle-rules`` options naming the shipped middle layer's files."""
    programs = resources.files("situated.delivery.programs")
    return [arg for name in MIDDLE_PROGRAMS for arg in ("--middle-rules", str(programs.joinpath(name)))]


def write(path: Path, text: str | bytes) -> str:
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return str(path)


def long_program(size: int) -> str:
    """Facts and rules of the kind a map gives, ``size`` characters or a little more."""
    clauses = []
    length, i = 0, 0
    while length < size:
        clauses.append(f"edge(n{i}, n{i + 1}, {i * 0.5}).\n")
        clauses.append(f"reach{i % 50}(X, Y) <- edge(X, Z, _), edge(Z, Y, W), W > 1.\n")
        length += len(clauses[-1]) + len(clauses[-2])
        i += 1
    return "".join(clauses)


BAD_LAST_CLAUSE = "oops(X) <- edge(X, Y, _) edge(Y).\n"


def test_a_syntax_error_at_the_end_of_a_5mb_file_names_its_line(capsys, tmp_path):
    """The last clause of a 5 MB file is misspelt: rules check names its line and column."""
    text = long_program(5_000_000)
    bad = write(tmp_path / "big.pl", text + BAD_LAST_CLAUSE)
    where, message = one_error(capsys, "rules", "check", bad)
    assert where == f"{bad}:{text.count(chr(10)) + 1}:26"
    assert message == "syntax error at 'edge': expected one of an operator or '.'"


def test_a_syntax_error_at_the_end_of_a_long_file_stops_every_command(capsys, tmp_path):
    """Simulating and running with --middle-rules report the same line, before running anything."""
    text = long_program(200_000)
    good = write(tmp_path / "good.pl", text)
    code, _, err = run_cli(capsys, "rules", "check", good)
    assert (code, err) == (0, "1 file(s): 0 error(s), 0 warning(s)\n")
    bad = write(tmp_path / "bad.pl", text + BAD_LAST_CLAUSE)
    for args in (
        ["rules", "simulate", bad, "--to", "1", "--show", "edge(n1, X, _)"],
        ["run", "--no-plot", "--middle-rules", bad],
    ):
        where, _ = one_error(capsys, *args)
        assert where == f"{bad}:{text.count(chr(10)) + 1}:26"


@pytest.mark.parametrize(
    ("data", "where", "fragment"),
    [
        (b"p(a).\nq(b) <- p('caf\xe9').\n", "2:15", "not UTF-8 text: byte 0xe9"),
        (b"p(a).\n\xff\xfe", "2:1", "not UTF-8 text: byte 0xff"),
        (b"p(a).\x00\n", "1:6", "U+0000: not a character"),
        (b"p(a).\n/* never closed\np(b).\n", "2:1", "comment is not closed"),
        (b"p(a).\np('never closed).\n", "2:3", "quoted atom is not closed"),
        (b"p(" + b"9" * 3000 + b").\n", "1:3", "integers are limited to 8192 bits"),
        (b"p(X) <- X is 1.0e400.\n", "1:14", "the float is too large"),
        (b"q <- " + b"\\+ " * 100_000 + b"true.\n", "1:306", "goals nested more than 100 deep"),
        (b"p(X) <- X = f(.\n", "1:15", "syntax error at '.': expected a term"),
    ],
)
def test_unreadable_files_are_one_line_errors(capsys, tmp_path, data, where, fragment):
    """Bytes that are not the rule language are reported where they are, by every command."""
    bad = write(tmp_path / "bad.pl", data)
    for args in (
        ["rules", "check", bad],
        ["rules", "simulate", bad, "--to", "0", "--show", "p(X)"],
        ["run", "--no-plot", "--middle-rules", bad, *shipped_middle()],
    ):
        got, message = one_error(capsys, *args)
        assert got == f"{bad}:{where}"
        assert fragment in message


def test_missing_files_and_directories_are_one_line_errors(capsys, tmp_path):
    """A file that does not exist is refused at 1:1; a directory is refused by name."""
    missing = tmp_path / "missing.pl"
    where, message = one_error(capsys, "rules", "check", str(missing))
    assert where == f"{missing}:1:1"
    assert message.startswith("cannot read the file")
    code, _, err = run_cli(capsys, "rules", "check", str(tmp_path))
    assert code == 2
    assert err.count("\n") == 1
    assert "is a directory" in err


@pytest.mark.parametrize(
    ("clause", "fragment"),
    [
        ("big(X) <- X is 2 ^ 1000000.", "integer overflow"),
        ("big(X) <- X is 10.0 ** 400.", "float overflow"),
        ("big(X) <- Y = 1.0e308, X is Y * 10.", "float overflow"),
        ("big(X) <- X is 2.0 ^ 2000.", "float overflow"),
        ("big(X) <- E = Y + 1, Y = E, X is E.", "cyclic term"),
        ("big(X) <- X is Y + 1.", "Y is unbound"),
    ],
)
def test_arithmetic_out_of_range_is_a_one_line_error(capsys, tmp_path, clause, fragment):
    """Evaluation errors name the clause's file, line and column; nothing is computed for minutes."""
    program = write(tmp_path / "pow.pl", f"% a comment\n{clause}\n")
    where, message = one_error(capsys, "rules", "simulate", program, "--to", "3", "--show", "big(X)")
    assert where.startswith(f"{program}:2:")
    assert fragment in message


def test_a_failing_middle_layer_leaves_no_trace_or_plot(capsys, tmp_path):
    """A middle layer whose arithmetic overflows at tick 40 stops the run before anything is written."""
    boom = write(tmp_path / "boom.pl", "steer(left, T) <- T > 40, X is 2 ^ 1000000, X > 0.\n")
    trace, plot = tmp_path / "t.csv", tmp_path / "p.png"
    where, message = one_error(
        capsys, "run", "--trace", str(trace), "--plot", str(plot), "--middle-rules", boom, *shipped_middle()
    )
    assert where == f"{boom}:1:27"
    assert "integer overflow" in message
    assert not trace.exists()
    assert not plot.exists()


def test_cyclic_answers_are_one_line_errors(capsys, tmp_path):
    """X = f(X) makes a cyclic term: printing it is refused in one line, never an endless line."""
    program = write(tmp_path / "c.pl", "loop(X) <- X = f(X).\nsame <- X = f(X), Y = f(Y), X = Y.\n")
    code, out, _ = run_cli(capsys, "rules", "simulate", program, "--to", "0", "--show", "same")
    assert (code, out) == (0, "0: yes\n")
    where, message = one_error(capsys, "rules", "simulate", program, "--to", "0", "--show", "loop(X)")
    assert where == "<query>:1:1"
    assert "cyclic term" in message


def test_deep_and_long_terms_are_not_errors(capsys, tmp_path):
    """A term nested 100,000 deep, a list of 100,000 items and a long atom are read and printed."""
    program = write(
        tmp_path / "big.pl",
        f"deep({'f(' * 100_000}a{')' * 100_000}).\n"
        f"long([{', '.join(['x'] * 100_000)}]).\n"
        f"atom('{'a' * 1_000_000}').\n",
    )
    code, _, err = run_cli(capsys, "rules", "check", program)
    assert (code, err) == (0, "1 file(s): 0 error(s), 0 warning(s)\n")
    code, out, _ = run_cli(
        capsys, "rules", "simulate", program, "--to", "0", "--show", "deep(X)", "--show", "long([_, _ | L])"
    )
    assert code == 0
    assert out.startswith("0: X=" + "f(" * 1000)
    assert out.endswith("a" + ")" * 100_000 + " | L=[" + "x, " * 99_997 + "x]\n")


def test_a_bad_show_goal_is_a_one_line_error(capsys, tmp_path):
    """A --show goal that does not parse is reported as <query>, with its column."""
    program = write(tmp_path / "p.pl", "p(a).\n")
    where, message = one_error(capsys, "rules", "simulate", program, "--to", "0", "--show", "p(X")
    assert where == "<query>:1:4"
    assert "end of input" in message
