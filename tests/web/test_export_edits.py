"""Runs edited by hand while the robot drives: exported as a scenario or a recording, they run as they ran."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from webtools import local_client

from situated.cli import main
from situated.delivery.bundle import open_bundle, shipped_text, write_bundle
from situated.delivery.recording import world_source
from situated.delivery.scenario import load_scenario
from situated.web import ControllerKind, Session, create_app
from situated.web import export as web_export
from situated.web.axioms import live_rules_for
from situated.web.replay import ReplaySession
from situated.web.scenario_export import plan_change_edits, scenario_files
from situated.web.session import Status

#: The shipped middle layer with the straight-ahead threshold at 40 degrees instead of the world's 11.
WIDE = shipped_text("middle").replace("straight_within(D)", "40 = D")

_slow = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])

coordinate = st.floats(-20, 140, allow_nan=False).map(lambda v: round(v, 1))
point = st.tuples(coordinate, coordinate)


@st.composite
def edit_messages(draw: st.DrawFn, plan_edits: bool) -> Any:
    """A function giving one page edit for the session's world as it is then (``None``: nothing fits)."""
    kinds = ["add_wall", "move_wall", "remove_wall", "add_location", "move_location", "remove_location"]
    if plan_edits:
        kinds += ["plan_insert", "plan_remove"]
    kind = draw(st.sampled_from(kinds))
    a, b, pick = draw(point), draw(point), draw(st.integers(0, 10**6))
    name = f"h{draw(st.integers(0, 99))}"

    def make(s: Session) -> dict[str, Any] | None:
        walls, locations = sorted(s.world.walls), sorted(s.world.locations)
        if kind == "add_wall":
            return {"type": kind, "start": list(a), "end": list(b)}
        if kind in {"move_wall", "remove_wall"}:
            if not walls:
                return None
            out: dict[str, Any] = {"type": kind, "id": walls[pick % len(walls)]}
            return out | ({"start": list(a), "end": list(b)} if kind == "move_wall" else {})
        if kind == "add_location":
            return None if name in s.world.locations else {"type": kind, "name": name, "at": list(a)}
        if kind in {"move_location", "remove_location", "plan_insert"}:
            there = locations[pick % len(locations)]
            return {"type": kind, "name": there} | ({"at": list(a)} if kind == "move_location" else {})
        plan = s.plan_list()
        return {"type": kind, "index": 0, "name": plan[0]} if plan else None

    return make


def _edited_session(
    world: str, controller: ControllerKind, steps: list[tuple[int, Any]], **kw: Any
) -> Session:
    """A session on ``world`` that runs each step's ticks, then makes its edit as a page would."""
    s = Session(
        load_scenario(world), controller=controller, speed=None, world_source=world_source(world), **kw
    )
    page = s.attach()
    for ticks, make in steps:
        _play(s, ticks)
        message = make(s)
        if message is not None:
            s.carry_out(json.dumps(message), page)  # one the session refuses changes nothing, as for a page
    _play(s, 60)
    return s


def _play(s: Session, ticks: int) -> None:
    """Run ``ticks`` ticks as Play would: not once the robot has crashed or the plan is finished."""
    if ticks and s.status in {Status.PAUSED, Status.PLAYING}:
        s.advance(ticks)


def _run_trace(bundle: Path, ticks: int, folder: Path) -> str:
    """The trace `situated run` writes for ``bundle`` over ``ticks`` ticks, as CSV text."""
    trace = folder / "run.csv"
    code = main(["run", str(bundle), "--no-plot", "--steps", str(ticks), "--trace", str(trace)])
    assert code == 0
    return trace.read_bytes().decode()  # as written: the same line endings


def _steps(plan_edits: bool) -> st.SearchStrategy[list[tuple[int, Any]]]:
    return st.lists(st.tuples(st.integers(0, 40), edit_messages(plan_edits)), min_size=1, max_size=6)


@_slow
@given(
    world=st.sampled_from(["default", "closing_wall", "moving_target"]),
    controller=st.sampled_from(list(ControllerKind)),
    data=st.data(),
)
def test_an_exported_run_with_hand_edits_runs_again_bit_for_bit(world, controller, data):
    """Walls, locations (in Python the plan too) edited at random ticks: the export's trace is the live."""
    steps = data.draw(_steps(controller is ControllerKind.PYTHON))
    s = _edited_session(world, controller, steps)
    files, warnings = scenario_files(s)
    with tempfile.TemporaryDirectory() as folder:
        write_bundle(Path(folder) / "scenario.zip", files)
        if not warnings:  # a world a world file cannot say exactly is exported with a warning
            live = web_export.trace_job(s)().decode()
            assert _run_trace(Path(folder) / "scenario.zip", s.runner.tick, Path(folder)) == live


@_slow
@given(data=st.data())
def test_serving_an_export_with_hand_edits_plays_them_again(data):
    """`situated serve` on the export runs the session's run; after a reset, the run again."""
    s = _edited_session("moving_target", ControllerKind.PYTHON, data.draw(_steps(plan_edits=True)))
    files, warnings = scenario_files(s)
    if warnings:
        return
    with tempfile.TemporaryDirectory() as folder:
        write_bundle(Path(folder) / "s", files)
        bundle = open_bundle(Path(folder) / "s")
    for _ in range(2):
        again = Session(bundle.scenario, speed=None, rules=live_rules_for(bundle, (), ()))
        again.rewind.schedule(plan_change_edits(bundle.plan_changes))
        for _ in range(2):
            while again.runner.tick < s.runner.tick and again.advance(s.runner.tick - again.runner.tick):
                pass
            assert list(again.runner.boundaries[0].percepts.data) == list(
                s.runner.boundaries[0].percepts.data
            )
            again.reset()


def test_edits_in_a_run_are_events_at_the_next_tick(tmp_path):
    """A wall drawn after tick 30 is an add_wall event at tick 31, with its id; a plan edit a plan change."""
    s = Session(load_scenario("closing_wall"), speed=None)
    page = s.attach()
    s.advance(30)
    s.carry_out(json.dumps({"type": "add_wall", "start": [50, -5], "end": [50, 5]}), page)
    s.carry_out(json.dumps({"type": "add_location", "name": "start", "at": [0, 0]}), page)
    s.carry_out(json.dumps({"type": "plan_insert", "name": "start", "index": 0}), page)
    s.advance(10)
    s.carry_out(json.dumps({"type": "move_location", "name": "goal", "at": [90, 12]}), page)
    files, warnings = scenario_files(s)
    assert warnings == []
    world = yaml.safe_load(files["world.yaml"])
    manifest = yaml.safe_load(files["scenario.yaml"])
    scripted = load_scenario("closing_wall").script.events
    hand = world["events"][len(scripted) :]
    assert hand == [
        {"at": 31, "add_wall": {"id": "wall-0", "wall": [[50.0, -5.0], [50.0, 5.0]]}},
        {"at": 31, "add_location": {"name": "start", "position": [0.0, 0.0]}},
        {"at": 41, "move_location": {"name": "goal", "to": [90.0, 12.0]}},
    ]
    assert manifest["plan_changes"] == [{"from_tick": 31, "plan": ["start", "goal"]}]
    assert [[50.0, -5.0], [50.0, 5.0]] not in world["walls"]  # not in the world the run starts in


@pytest.mark.parametrize(
    ("message", "error"),
    [
        ({"type": "add_wall", "start": [0, 0], "end": [1, 1], "id": "wall-0"}, "there is already a wall"),
        ({"type": "plan_set", "names": ["o109", "nowhere"]}, "names.1: unknown location 'nowhere'"),
        ({"type": "plan_set", "names": "o109"}, "names"),
    ],
)
def test_logged_edits_are_checked_as_page_messages(message, error):
    """A wall with an id in use, or a plan naming an unknown location, is refused and changes nothing."""
    s = Session(load_scenario("default"), speed=None)
    page = s.attach()
    before = (dict(s.world.walls), s.plan_list())
    s.carry_out(json.dumps(message), page)
    assert error in page.outbox[-1]["message"]
    assert (dict(s.world.walls), s.plan_list()) == before


def _recording(session: Session, folder: Path) -> Path:
    with local_client(create_app(session)) as client:
        reply = client.get("/export/recording.parquet")
    assert reply.status_code == 200, reply.text
    path = folder / "recording.parquet"
    path.write_bytes(reply.content)
    return path


def test_a_recording_holds_the_programs_applied_from_the_page(tmp_path):
    """The viewer's recording of a run whose middle program was replaced at tick 16 replays, checked."""
    pytest.importorskip("pyarrow")
    s = Session(
        load_scenario("default"),
        controller=ControllerKind.RULES,
        speed=None,
        world_source=world_source("default"),
    )
    s.advance(15)
    reply = s.handle(s.parse(json.dumps({"type": "rules_apply", "layer": "middle", "text": WIDE})))
    assert reply is not None
    assert reply["ok"]
    s.advance(300)
    replay = ReplaySession(_recording(s, tmp_path))
    assert replay.checked == s.runner.tick
    assert replay.recording.programs[-1].from_tick == 16
    replay.seek(s.runner.tick)
    assert list(replay.runner.boundaries[0].percepts.data) == list(s.runner.boundaries[0].percepts.data)


def test_a_served_scenario_can_be_recorded_and_replayed(tmp_path):
    """A session on an exported scenario (programs and plan changes) exports a recording that replays."""
    pytest.importorskip("pyarrow")
    s = Session(load_scenario("default"), speed=None)
    page = s.attach()
    s.advance(25)
    s.carry_out(json.dumps({"type": "plan_insert", "name": "storage", "index": 0}), page)
    s.advance(25)
    s.carry_out(json.dumps({"type": "add_wall", "start": [30, 20], "end": [30, 40]}), page)
    s.advance(200)
    files, warnings = scenario_files(s)
    assert warnings == []
    write_bundle(tmp_path / "s.zip", files)
    assert main(["run", str(tmp_path / "s.zip"), "--no-plot", "--trace", str(tmp_path / "t.parquet")]) == 0
    assert ReplaySession(tmp_path / "t.parquet").checked > 250
    bundle = open_bundle(tmp_path / "s.zip")
    from situated.delivery.recording import bundle_world_source

    served = Session(bundle.scenario, speed=None, world_source=bundle_world_source(bundle, "s.zip"))
    served.rewind.schedule(plan_change_edits(bundle.plan_changes))
    served.advance(250)
    replay = ReplaySession(_recording(served, tmp_path))
    assert replay.checked == 250


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ([{"from_tick": 5, "plan": ["nowhere"]}], "plan_changes.0.plan.0: unknown location 'nowhere'"),
        ([{"from_tick": 9, "plan": []}, {"from_tick": 5, "plan": []}], "from_tick must not decrease"),
        ([{"from_tick": 0, "plan": []}], "plan_changes.0.from_tick"),
        ([{"from_tick": 5}], "plan_changes.0.plan"),
    ],
)
def test_a_bad_plan_change_is_one_line_and_status_2(tmp_path, capsys, changes, message):
    """A scenario's plan_changes naming an unknown location, out of order, or incomplete: one line, exit 2."""
    s = Session(load_scenario("default"), speed=None)
    files, _ = scenario_files(s)
    manifest = yaml.safe_load(files["scenario.yaml"])
    manifest["plan_changes"] = changes
    files["scenario.yaml"] = yaml.safe_dump(manifest).encode()
    write_bundle(tmp_path / "s", files)
    capsys.readouterr()
    assert main(["run", str(tmp_path / "s"), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert message in err


def test_a_wall_a_file_cannot_number_is_written_with_its_id(tmp_path):
    """With wall-0 removed before the run, wall-1 keeps its id in the export, so events naming it find it."""
    s = Session(load_scenario("default"), speed=None)
    page = s.attach()
    s.carry_out(json.dumps({"type": "remove_wall", "id": "wall-0"}), page)
    s.advance(5)
    s.carry_out(json.dumps({"type": "move_wall", "id": "wall-1", "start": [50, 0], "end": [50, 9]}), page)
    s.advance(5)
    files, warnings = scenario_files(s)
    assert warnings == []
    world = yaml.safe_load(files["world.yaml"])
    assert [w["id"] for w in world["walls"] if isinstance(w, dict)] == ["wall-1"]
    write_bundle(tmp_path / "s", files)
    again = open_bundle(tmp_path / "s").scenario.world
    expected = dict(load_scenario("default").world.walls)
    del expected["wall-0"]
    assert dict(again.walls) == expected


def test_an_export_that_cannot_be_exact_says_so_in_the_scenario(monkeypatch):
    """A session that has forgotten its oldest edits exports what it has, and says so in scenario.yaml."""
    from situated.web import rewind

    monkeypatch.setattr(rewind, "MAX_LOGGED_EDITS", 3)
    s = Session(load_scenario("default"), speed=None)
    page = s.attach()
    s.advance(5)
    for x in range(5):
        s.carry_out(json.dumps({"type": "move_location", "name": "mail", "at": [x, 1]}), page)
    files, warnings = scenario_files(s)
    assert any("the first 2 edits of the run are forgotten" in w for w in warnings)
    comments = [line for line in files["scenario.yaml"].decode().splitlines() if line.startswith("# Warning")]
    assert comments == [f"# Warning: {w}." for w in warnings]
