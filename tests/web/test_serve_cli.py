"""`situated serve`: its one-line errors, and a clean stop on Ctrl-C."""

from __future__ import annotations

import signal
import urllib.error
import urllib.request

import pytest
from click.testing import CliRunner
from livetools import serve_process

from situated.errors import SituatedError
from situated.web.cli import serve

#: Longest wait for the server to start or stop, in seconds.
LIMIT = 30


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["no-such-world.yaml"], "no such world file"),
        (["--plan", "o109,attic"], "unknown location 'attic'"),
        (["--plan", ","], "--plan"),
    ],
)
def test_bad_input_is_a_one_line_error(args, expected):
    """A missing world or an unknown plan location is reported in one line, before anything listens."""
    result = CliRunner().invoke(serve, args)
    assert isinstance(result.exception, SituatedError)
    assert expected in str(result.exception)
    assert "\n" not in str(result.exception)


def test_bad_options_exit_with_status_2():
    """Options out of range, an unknown controller, or a host name that is none are usage errors (exit 2)."""
    result = CliRunner().invoke(serve, ["--port", "70000"])
    assert result.exit_code == 2
    for name in ("*", "evil.example/x", "a b", "*evil", ""):
        result = CliRunner().invoke(serve, ["--allow-host", name])
        assert result.exit_code == 2, name
        assert "--allow-host" in result.output
    result = CliRunner().invoke(serve, ["--speed", "nan"])
    assert result.exit_code == 2
    result = CliRunner().invoke(serve, ["--controller", "lisp"])
    assert result.exit_code == 2
    assert "python" in result.output
    assert "rules" in result.output


def status(url: str, host: str) -> int:
    """The status of a GET of ``url`` asking for ``host``."""
    request = urllib.request.Request(url, headers={"Host": host})  # noqa: S310 - our own server on 127.0.0.1
    try:
        with urllib.request.urlopen(request, timeout=LIMIT) as reply:  # noqa: S310 - our own server
            return int(reply.status)
    except urllib.error.HTTPError as err:
        return err.code


def test_ctrl_c_stops_the_server_cleanly():
    """The server prints its 127.0.0.1 address, serves the page, and exits 0 without a traceback on SIGINT.

    It answers under its own names and ``--allow-host``'s, and refuses any other with 403.
    """
    with serve_process("--play", "--allow-host", "robot.lan") as (proc, url):
        with urllib.request.urlopen(url, timeout=LIMIT) as page:  # noqa: S310 - our own server on 127.0.0.1
            assert b"situated" in page.read()
        port = url.rstrip("/").rsplit(":", 1)[1]
        world = url + "export/world.yaml"
        assert [status(world, f"{name}:{port}") for name in ("localhost", "127.0.0.1", "robot.lan")] == [
            200
        ] * 3
        assert status(world, f"evil.example:{port}") == 403
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=LIMIT)
    assert proc.returncode == 0
    assert "Traceback" not in err
    assert "stopped" in out
