"""Axioms edited live: programs checked and applied from the page, hostile ones stopped, runs exported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from webtools import local_client, receive, request, session_for

from situated.cli import main
from situated.delivery.bundle import MAX_PROGRAM_BYTES, open_bundle, shipped_text
from situated.delivery.scenario import load_scenario
from situated.rules import check_program, parse_program
from situated.web import ControllerKind, Session, create_app
from situated.web import export as web_export
from situated.web.axioms import WATCHDOG, LiveRules, RuleTimeout
from situated.web.frames import Watcher
from situated.web.protocol import MAX_MESSAGE_BYTES
from situated.web.scenario_export import scenario_files

#: The shipped middle layer with the straight-ahead threshold at 40 degrees instead of the world's 11.
WIDE = shipped_text("middle").replace("straight_within(W)", "W = 40")
#: The line of the shipped middle layer's first steer clause.
STEER_LINE = 1 + shipped_text("middle").splitlines().index("steer(left, T) <- whisker_sensor(on, T).")

# A middle layer that declares what the body sends, so that only its own rules can go wrong.
_HEAD = """:- input whisker_sensor/2, robot_pos/2, compass, goal_pos.
:- output steer/2, arrived/1.
arrived(T) <- whisker_sensor(never, T).
"""


def rules_session(world: str = "default", **kwargs: Any) -> Session:
    return Session(load_scenario(world), controller=ControllerKind.RULES, speed=None, **kwargs)


def apply(session: Session, text: str, layer: str = "middle") -> dict[str, Any]:
    """Send a rules_apply as a page would; the reply it gets."""
    w = Watcher(99)
    session.carry_out(json.dumps({"type": "rules_apply", "layer": layer, "text": text, "ref": 7}), w)
    (reply,) = [m for m in w.outbox if m["type"] in {"rules_checked", "error"}]
    return reply


def positions(session: Session) -> list[tuple[float, float]]:
    return [(p.x, p.y) for p in session.runner.boundaries[0].percepts.data]


def test_a_valid_program_replaces_the_layer_at_the_next_tick():
    """Applying the wider threshold at tick 20 leaves ticks 1-20 as they were and changes the path after."""
    plain, edited = rules_session(), rules_session()
    plain.advance(20)
    edited.advance(20)
    reply = apply(edited, WIDE)
    assert reply["ok"], reply
    assert reply["from_tick"] == 21
    plain.advance(400)
    edited.advance(400)
    assert positions(plain)[:20] == positions(edited)[:20]
    assert positions(plain) != positions(edited)
    assert edited.rules is not None
    assert edited.rules.texts["middle"] == WIDE


def test_the_new_program_keeps_the_fluent_history():
    """The replaced top layer keeps its to_do history: the robot goes on with its plan, not from its start."""
    s = rules_session()
    s.advance(150)  # past the first arrival (tick 127)
    engine = s.top.state.engine
    before = engine.fluents.assignments("to_do")
    reply = apply(s, shipped_text("top") + "\n% the same rules, applied again\n", "top")
    assert reply["ok"], reply
    after = s.top.state.engine
    assert after is not engine
    assert after.fluents.assignments("to_do") == before
    s.advance(5000)
    arrived = [r.arrived for r in s.runner.boundaries[-1].percepts.data if r.arrived]
    assert arrived == ["o109", "storage", "o109", "o103"]  # each once: the plan was not started again


def test_an_invalid_program_changes_nothing_and_is_reported_at_its_line():
    """A missing full stop is a syntax error at its line; the layer keeps its program and the run goes on."""
    s = rules_session()
    s.advance(10)
    program = s.top.below.program  # type: ignore[attr-defined]
    broken = shipped_text("middle").replace(
        "steer(left, T) <- whisker_sensor(on, T).", "steer(left, T) <- whisker_sensor(on, T)"
    )
    reply = apply(s, broken)
    assert not reply["ok"]
    (d,) = reply["diagnostics"]
    assert (d["severity"], d["line"]) == ("error", STEER_LINE + 1)  # the parser finds it at the next clause
    assert s.top.below.program is program  # type: ignore[attr-defined]
    assert s.advance(10) == 10
    assert s.rules is not None
    assert s.rules.texts["middle"] == shipped_text("middle")


def test_the_checks_are_those_of_rules_check(capsys, tmp_path):
    """Every error and warning `situated rules check` prints is in the reply, at the same line and column."""
    # A first line that is not a comment: the file has no "Goes with:" header for the command to follow.
    text = "\n" + shipped_text("middle") + "\nsteer(D, T) <- goal_si(D, T).\nunused(X, Y) <- true.\n"
    path = tmp_path / "middle"
    path.write_text(text)
    code = main(["rules", "check", str(path)])
    out, _ = capsys.readouterr()
    assert code == 2
    printed = [line.split(": ", 2) for line in out.replace(str(path), "middle").splitlines()]
    assert len(printed) == 3
    s = rules_session()
    reply = apply(s, text)
    assert not reply["ok"]
    got = [(f"middle:{d['line']}:{d['column']}", d["severity"], d["message"]) for d in reply["diagnostics"]]
    assert got == [(where, severity, message) for where, severity, message in printed]
    assert any(d["code"] == "undefined-predicate" for d in reply["diagnostics"])
    assert check_program(parse_program(text, "x"))  # the same function, so the same list


def test_a_program_with_warnings_only_is_applied_and_they_are_shown():
    """Warnings do not stop a program: it is applied and the warnings come back with their lines."""
    s = rules_session()
    s.advance(5)
    reply = apply(s, shipped_text("middle") + "\nunused(X, Y) <- true.\n")
    assert reply["ok"]
    assert {d["code"] for d in reply["diagnostics"]} == {"singleton"}


def test_an_external_the_layer_does_not_supply_is_refused():
    """A program declaring an external its layer does not supply is refused, at the declaration's line."""
    s = rules_session()
    s.advance(5)
    reply = apply(s, shipped_text("middle") + ":- external open_file/2.\n")
    assert not reply["ok"]
    assert any("open_file/2" in d["message"] for d in reply["diagnostics"])


def test_apply_before_the_first_tick_builds_the_robot_again():
    """At tick 0 the robot is built from the new program, time-0 assignments included, as a fresh run is."""
    s = rules_session()
    reply = apply(s, WIDE)
    assert reply["ok"]
    s.advance(5000)
    again = rules_session()
    assert again.rules is not None
    again.rules.texts["middle"] = WIDE
    again.reset()
    again.advance(5000)
    assert positions(s) == positions(again)


def test_reset_keeps_the_applied_program():
    """Reset starts again from tick 1 with the program applied, not the shipped one."""
    s = rules_session()
    s.advance(30)
    assert apply(s, WIDE)["ok"]
    s.reset()
    assert s.rules is not None
    assert [v.from_tick for v in s.rules.versions] == [1, 1]
    assert s.rules.texts["middle"] == WIDE


def test_every_page_is_sent_the_applied_program():
    """After an apply every page watching gets the new program, and a new page asks for it."""
    s = rules_session()
    other = s.attach()
    s.advance(3)
    assert apply(s, WIDE)["ok"]
    (programs,) = [m for m in other.outbox if m["type"] == "rules"]
    assert programs["layers"][0] == {"name": "middle", "text": WIDE, "from_tick": 4}
    asked = Watcher(5)
    s.carry_out(json.dumps({"type": "rules_get"}), asked)
    assert [m["type"] for m in asked.outbox] == ["rules"]


def test_the_python_controller_has_no_rule_editor():
    """With the Python controller the page is told there is no editor, and an apply is refused in one line."""
    s = session_for()
    assert s.hello()["rules_editor"] is False
    reply = apply(s, WIDE)
    assert reply["type"] == "error"
    assert "--controller rules" in reply["message"]


# -- hostile programs -------------------------------------------------------------------------------

HOSTILE_ACCEPTED = {
    # Text that would be Python if it reached eval or exec: here it is only atoms and strings.
    "python in atoms": _HEAD
    + "steer(straight, T) <- robot_pos(_, T).\n"
    + 'assign(\'__import__("os").system("touch PWNED")\', T, T) <- robot_pos(_, T).\n'
    + 'assign(f, \'x\\\'); open("PWNED", "w") #\', T) <- robot_pos(_, T).\n',
    "dunder predicates": _HEAD + "'__class__'(X) <- '__import__'(X).\n'__import__'(os).\n"
    "steer(straight, T) <- robot_pos(_, T) ∧ '__class__'(_).\n",
}
HOSTILE_REFUSED = {
    "open a file": (_HEAD + "steer(straight, T) <- robot_pos(_, T) ∧ open('/etc/passwd', _).\n", "open/2"),
    "call": (_HEAD + "steer(straight, T) <- robot_pos(_, T) ∧ call(halt).\n", "call/1"),
    "variable goal": (_HEAD + "steer(straight, T) <- robot_pos(G, T) ∧ G.\n", "variable"),
    "eval in arithmetic": (
        _HEAD + "steer(straight, T) <- robot_pos(_, T) ∧ X is eval(1) ∧ X > 0.\n",
        "eval/1",
    ),
    "undeclared external": (
        _HEAD + ":- external system/1.\nsteer(straight, T) <- robot_pos(_, T) ∧ system(ls).\n",
        "system/1",
    ),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_ACCEPTED))
def test_a_program_cannot_run_python(case, tmp_path, monkeypatch):
    """Text meant as Python stays rule-language atoms: the program runs and nothing is executed."""
    monkeypatch.chdir(tmp_path)
    s = rules_session()
    s.advance(2)
    reply = apply(s, HOSTILE_ACCEPTED[case])
    assert reply["ok"], reply
    s.advance(5)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("case", sorted(HOSTILE_REFUSED))
def test_a_program_can_only_call_what_its_layer_allows(case):
    """A call to anything but built-ins, its own predicates and its layer's externals is refused."""
    text, named = HOSTILE_REFUSED[case]
    s = rules_session()
    s.advance(2)
    reply = apply(s, text)
    assert not reply["ok"]
    assert any(named in d["message"] for d in reply["diagnostics"]), reply


RUNAWAY = {
    "infinite recursion": _HEAD + "steer(D, T) <- loop(D, T).\nloop(D, T) <- loop(D, T).\n",
    "a big power": _HEAD + "steer(straight, T) <- robot_pos(_, T) ∧ X is 2 ^ 1000000 ∧ X > 0.\n",
    "a term doubling each step": _HEAD + "steer(straight, T) <- robot_pos(_, T) ∧ grow(40, X) ∧ X = a.\n"
    "grow(0, a).\ngrow(N, f(X, X)) <- N > 0 ∧ M is N - 1 ∧ grow(M, X).\n",
    "a fluent of a huge term": _HEAD + "steer(straight, T) <- robot_pos(_, T).\n"
    "assign(big, X, T) <- robot_pos(_, T) ∧ grow(40, X).\n"
    "grow(0, a).\ngrow(N, f(X, X)) <- N > 0 ∧ M is N - 1 ∧ grow(M, X).\n",
    "a search of 2^40 steps": _HEAD
    + "steer(straight, T) <- robot_pos(_, T) ∧ "
    + " ∧ ".join(f"b(_A{i})" for i in range(40))
    + " ∧ fail.\nsteer(left, T) <- robot_pos(_, T).\nb(0).\nb(1).\n",
}


@pytest.mark.parametrize("case", sorted(RUNAWAY))
def test_a_runaway_program_stops_the_run_with_its_error(case):
    """A program that never finishes a tick is refused, or stops the run with one line; never the server."""
    s = rules_session()
    s.advance(2)
    reply = apply(s, RUNAWAY[case])
    if reply["ok"]:
        s.advance(50)
        assert s.status.value == "failed", s.status
        assert s.message
        assert "\n" not in s.message
    else:  # refused when it is built: a search the compiler writes out cannot be built in time
        assert reply["diagnostics"]
    # The session answers again: a valid program goes in, and the run goes on from where it stopped.
    assert apply(s, shipped_text("middle"))["ok"]
    s.reset()
    assert s.advance(10) == 10


def test_a_long_chain_of_fluents_is_checked_and_run_not_taken_for_a_runaway():
    """3,000 fluents each read from the next at the same tick: checked in linear time, applied, and run."""
    chain = "".join(f"assign(f{i}, V, T) <- val(f{i + 1}, V, T).\n" for i in range(3000))
    text = _HEAD + "steer(straight, T) <- robot_pos(_, T).\nassign(f3000, 1, T) <- T > 0.\n" + chain
    s = rules_session()
    s.advance(2)
    reply = apply(s, text)
    assert reply["ok"], reply
    assert s.advance(20) == 20
    assert s.status.value != "failed", s.message
    engine = s.runner.layers[0].state.engine if s.runner.layers[0].name == "middle" else None
    assert engine is None or engine.query("val(f0, V, 22)") == [{"V": 1}]


def test_a_program_past_the_size_bound_is_refused():
    """A program over MAX_PROGRAM_BYTES is refused in one line, and a 5 MB message before it is parsed."""
    s = rules_session()
    s.advance(2)
    reply = apply(s, "%" * (MAX_PROGRAM_BYTES + 1))
    assert reply["type"] == "error"
    assert "131072" in reply["message"]
    reply = apply(s, "% x\n" * (5 * 1024 * 1024 // 4))
    assert reply["type"] == "error"
    assert "message too long" in reply["message"]
    assert s.advance(3) == 3


def test_only_program_messages_may_be_long():
    """A message of another type past MAX_MESSAGE_BYTES is still refused, however it is padded."""
    s = rules_session()
    w = Watcher(1)
    padded = json.dumps({"type": "speed", "ticks_per_second": 10.0, "ref": 1}) + " " * (
        MAX_MESSAGE_BYTES + 10
    )
    s.carry_out(padded, w)
    (reply,) = list(w.outbox)
    assert reply["type"] == "error"
    assert "message too long" in reply["message"]


def test_a_second_page_is_served_while_a_runaway_program_is_stopped():
    """While one page's program runs away and is stopped, a second connection gets its frames and answers."""
    s = Session(load_scenario("default"), controller=ControllerKind.RULES, speed=None)
    with local_client(create_app(s)) as client, client.websocket_connect("/ws") as one:
        receive(one, "hello")
        with client.websocket_connect("/ws") as two:
            receive(two, "hello")
            request(one, {"type": "step", "ticks": 3})
            reply = request(
                one,
                {"type": "rules_apply", "layer": "middle", "text": RUNAWAY["a fluent of a huge term"]},
                "rules_checked",
            )
            assert reply["ok"]
            request(one, {"type": "step", "ticks": 5}, "error")  # stopped with its error
            frame = request(
                two, {"type": "timeline", "level": "body", "first_row": 0, "count": 2}, "timeline"
            )
            assert frame["type"] == "timeline"
            assert request(two, {"type": "rules_get"}, "rules")["layers"][0]["name"] == "middle"
            assert request(two, {"type": "rules_apply", "layer": "middle", "text": WIDE}, "rules_checked")[
                "ok"
            ]


def test_a_message_past_the_socket_bound_closes_the_connection():
    """A program message past the program bound, over the server's socket, is answered with the bound."""
    s = rules_session()
    with local_client(create_app(s)) as client, client.websocket_connect("/ws") as ws:
        receive(ws, "hello")
        huge = json.dumps({"type": "rules_apply", "layer": "middle", "text": "%" * (3 * MAX_PROGRAM_BYTES)})
        ws.send_text(huge)
        reply = receive(ws, "error")
        assert "message too long" in reply["message"]


# -- export --------------------------------------------------------------------------------------------


def _export_and_run(session: Session, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[str, str]:
    """The session's trace and the trace of `situated run` on its exported scenario, as CSV text."""
    with local_client(create_app(session)) as client:
        got = client.get("/export/scenario.zip")
    assert got.status_code == 200
    (tmp_path / "scenario.zip").write_bytes(got.content)
    live = web_export.trace_job(session)().decode()  # bytes as written: the same line endings
    trace = tmp_path / "run.csv"
    code = main(
        [
            "run",
            str(tmp_path / "scenario.zip"),
            "--no-plot",
            "--steps",
            str(session.runner.tick),
            "--trace",
            str(trace),
        ]
    )
    _, err = capsys.readouterr()
    assert code == 0, err
    return live, trace.read_bytes().decode()


@pytest.mark.parametrize("world", ["default", "closing_wall", "moving_target", "trap_closing"])
def test_an_exported_scenario_reproduces_its_run_bit_for_bit(world, tmp_path, capsys):
    """Programs applied at two ticks, scripted events: `situated run` on the export gives the live trace."""
    s = rules_session(world)
    s.advance(15)
    assert apply(s, WIDE)["ok"]
    s.advance(25)
    assert apply(s, shipped_text("top") + "% again\n", "top")["ok"]
    s.advance(5000)
    live, run = _export_and_run(s, tmp_path, capsys)
    assert live == run
    bundle = open_bundle(tmp_path / "scenario.zip")
    assert [(v.layer, v.from_tick) for v in bundle.versions] == [
        ("middle", 1),
        ("middle", 16),
        ("top", 1),
        ("top", 41),
    ]


def test_an_exported_python_run_reproduces_too(tmp_path, capsys):
    """A Python-controller session's scenario has no programs, and runs again as it ran."""
    s = session_for(speed=None)
    s.advance(5000)
    live, run = _export_and_run(s, tmp_path, capsys)
    assert live == run
    assert not open_bundle(tmp_path / "scenario.zip").rules


def test_a_world_edited_before_the_run_is_exported_as_edited(tmp_path, capsys):
    """A wall added and a location moved by hand before the first tick are in the exported world."""
    s = rules_session("closing_wall")
    s.world.add_wall((20, 5), (20, 15))
    s.world.set_location("goal", (60, 8))
    s.advance(5000)
    live, run = _export_and_run(s, tmp_path, capsys)
    assert live == run


def test_serving_an_exported_scenario_plays_the_programs_at_their_ticks(tmp_path, capsys):
    """`situated serve` on an export runs as the exported session did: each program swapped in at its tick."""
    s = rules_session("default")
    s.advance(15)
    assert apply(s, WIDE)["ok"]
    s.advance(5000)
    files, warnings = scenario_files(s)
    assert warnings == []
    from situated.delivery.bundle import write_bundle
    from situated.web.axioms import live_rules_for

    write_bundle(tmp_path / "s.zip", files)
    bundle = open_bundle(tmp_path / "s.zip")
    again = Session(
        bundle.scenario, controller=ControllerKind.RULES, speed=None, rules=live_rules_for(bundle, (), ())
    )
    while again.status.value in {"paused", "playing"} and again.runner.tick < 5000:
        again.advance(7)  # in slices, as the server runs it
    assert positions(again) == positions(s)
    again.reset()  # and again from the start, with the programs the export started with
    assert again.rules is not None
    assert again.rules.texts["middle"] == shipped_text("middle")
    again.advance(5000)
    assert positions(again) == positions(s)


def test_serve_takes_rule_files_and_scenarios(tmp_path):
    """`situated serve --middle-rules FILE` refuses a bad file in one line, before it listens."""
    bad = tmp_path / "bad.pl"
    bad.write_text("steer(left, T) <- ")
    done = subprocess.run(  # noqa: S603 - our own interpreter and module
        [sys.executable, "-m", "situated.cli", "serve", "--middle-rules", str(bad), "--port", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert f"{bad}:1:" in done.stderr


def test_live_rules_take_examples_files():
    """The example programs that ship load into the editor as one text each, and run."""
    live = LiveRules(Path("examples/my_middle.pl").read_text() + Path("examples/missing.pl").read_text())
    s = Session(load_scenario("examples/world.yaml"), controller=ControllerKind.RULES, speed=None, rules=live)
    assert s.advance(20) == 20


def _spin(seconds: float, progress: Any, patience: float) -> None:
    """Busy for ``seconds`` inside a watched block."""
    import time

    with WATCHDOG.watch(progress, patience):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pass


def test_the_watchdog_stops_a_block_that_makes_no_progress_and_only_it():
    """A busy block without progress gets RuleTimeout; one that ends first or makes progress gets none."""
    import time

    with pytest.raises(RuleTimeout):
        _spin(60, lambda: None, 0.2)  # only a broken watchdog lets it spin for a minute
    ticks = iter(range(10**9))
    _spin(1.0, lambda: next(ticks), 0.2)
    _spin(0, lambda: None, 0.2)
    end = time.monotonic() + 0.6  # nothing is raised after a block has ended
    while time.monotonic() < end:
        pass


def test_the_editor_ships_with_the_package_and_its_licence():
    """CodeMirror's files are in the package, served by the page's own table, with the licence beside them."""
    from importlib import resources

    from situated.web.server import _static_files

    served = _static_files()
    for name in (
        "editor.js",
        "codemirror.js",
        "codemirror.css",
        "codemirror-simple.js",
        "codemirror-lint.js",
    ):
        assert name in served
    licence = resources.files("situated.web").joinpath("static", "CODEMIRROR-LICENSE").read_text("utf-8")
    assert licence.startswith("MIT License")
    assert served["codemirror.js"][0].startswith(b"/* CodeMirror 5.65.19")


@pytest.mark.parametrize("back_to", [0, 5, 19, 20, 35])
def test_going_back_past_an_apply_runs_the_applied_program_again_at_its_tick(back_to):
    """A step back re-runs the first programs, each applied one swapped in at its tick: the same trace."""
    plain, stepped = rules_session(), rules_session()
    for s in (plain, stepped):
        s.advance(20)
        assert apply(s, WIDE)["ok"]
        s.advance(40)
    stepped.seek(back_to)
    assert stepped.runner.tick == back_to
    assert positions(stepped) == positions(plain)[:back_to]
    stepped.seek(60)
    plain.advance(300)
    stepped.advance(300)
    assert positions(stepped) == positions(plain)
    assert stepped.rules is not None
    assert [(v.layer, v.from_tick) for v in stepped.rules.versions] == [
        ("middle", 1),
        ("top", 1),
        ("middle", 21),
    ]
