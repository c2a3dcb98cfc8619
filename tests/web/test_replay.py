"""Replays and stepping back: a recorded run shown again equals the live run, tick for tick."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from webtools import local_client

from situated.cli import main
from situated.delivery.recording import METADATA_KEY, read_recording, sidecar_of
from situated.delivery.scenario import load_scenario
from situated.tables import table_columns
from situated.web import ControllerKind, Session, create_app
from situated.web.replay import ReplaySession
from situated.web.rewind import Rewind
from strategies import scripted_world_files

pq = pytest.importorskip("pyarrow.parquet")

STEPS = 160
_slow = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _shown(s: Session) -> dict[str, Any]:
    """What a page is shown of the run at the session's tick: world, pose, plan and the level panels."""
    frame = s.frame(s.attach())
    shown = {k: frame[k] for k in ("tick", "world", "robot", "goal", "plan", "levels")}
    # The world's version counts its changes, which a page only compares with its own.
    shown["world"] = {k: v for k, v in frame["world"].items() if k != "version"}
    return shown


def _record(folder: Path, data: dict[str, Any], suffix: str, *extra: str) -> tuple[Path, Path]:
    world = folder / "world.yaml"
    world.write_text(yaml.safe_dump(data), encoding="utf-8")
    trace = folder / f"run{suffix}"
    args = ["run", str(world), "--no-plot", "--steps", str(STEPS), "--trace", str(trace), *extra]
    assert main(args) == 0
    return world, trace


@_slow
@given(
    data=scripted_world_files(),
    suffix=st.sampled_from([".parquet", ".csv"]),
    ticks=st.lists(st.integers(0, STEPS), min_size=1, max_size=4),
)
def test_replay_shows_the_live_run_at_every_tick(data, suffix, ticks):
    """A replay's world, pose, plan and panels at tick t, in any order of seeks, are the live run's at t."""
    with tempfile.TemporaryDirectory() as folder:
        world, trace = _record(Path(folder), data, suffix)
        replay = ReplaySession(trace)
        for tick in ticks:
            t = min(tick, replay.last_tick)
            live = Session(load_scenario(world))
            live.seek(t)
            replay.seek(t)
            assert _shown(replay) == _shown(live)


def test_a_rule_controller_replays(tmp_path):
    """A run of the rule controller, with its periods, replays: the panels show its fluents at the tick."""
    trace = tmp_path / "rules.parquet"
    args = ["run", "moving_target", "--controller", "rules", "--no-plot", "--trace", str(trace)]
    assert main([*args, "--middle-period", "2"]) == 0
    rec = read_recording(trace)
    assert (rec.controller, rec.middle_period, rec.top_period) == ("rules", 2, 2)
    replay = ReplaySession(trace)
    replay.seek(41)
    assert replay.runner.tick == 41
    assert "goal_loc" in replay.level_panels()[-1]["state"]
    replay.seek(7)
    assert replay.runner.tick == 7


def _same_run(a: Session, b: Session) -> bool:
    tick = a.runner.tick
    return tick == b.runner.tick and table_columns(a.runner.boundaries, tick) == table_columns(
        b.runner.boundaries, tick
    )


@_slow
@given(
    data=scripted_world_files(),
    stop=st.integers(1, 400),
    back=st.lists(st.integers(0, 400), min_size=1, max_size=3),
    edit_at=st.integers(0, 400),
    controller=st.sampled_from(list(ControllerKind)),
)
def test_stepping_back_then_forward_gives_the_same_trace(data, stop, back, edit_at, controller):
    """Stepping back to any tick and forward again gives the trace of never stepping back, bit for bit.

    A wall drawn from the page at one tick is drawn again at that tick on the way forward; the
    snapshots are few and close, so they are thinned on the way.
    """
    from situated.delivery.scenario import parse_scenario

    edit = json.dumps({"type": "add_wall", "start": [5, -30], "end": [5, 30]})

    def session() -> Session:
        s = Session(parse_scenario(data, "drawn"), controller=controller)
        s.rewind = Rewind(capacity=4, spacing=7)
        s.reset()  # the new rewind keeps the world the robot is built on
        return s

    def made(s: Session) -> Session:
        s.advance(min(edit_at, stop))
        if s.runner.tick == edit_at:
            s.carry_out(edit, s.attach())
        s.advance(stop - s.runner.tick)
        return s

    straight = made(session())
    stepped = made(session())
    end = stepped.runner.tick
    for t in back:
        stepped.seek(min(t, end))
        assert stepped.runner.tick == min(t, end)
    stepped.seek(end)
    assert _same_run(stepped, straight)
    assert list(stepped.world.walls) == list(straight.world.walls)
    assert len(stepped.rewind.snapshots) <= 4


def test_a_new_edit_after_stepping_back_drops_the_edits_ahead():
    """Going back before an edit and editing again takes another way: the old edit is not made again."""
    s = Session(load_scenario("default"))
    s.advance(50)
    s.carry_out(json.dumps({"type": "add_wall", "start": [10, 10], "end": [20, 10]}), s.attach())
    walls = set(s.world.walls)
    s.advance(30)
    s.seek(20)
    assert set(s.world.walls) != walls  # the wall is not there yet at tick 20
    s.seek(80)
    assert set(s.world.walls) == walls  # and is drawn again on the way forward
    s.seek(20)
    s.carry_out(json.dumps({"type": "move_location", "name": "o109", "at": [90, 10]}), s.attach())
    s.seek(80)
    assert set(s.world.walls) != walls
    assert s.world.location("o109").x == 90


def test_memory_stays_bounded_in_a_long_run():
    """However long the run, the snapshots stay at most the capacity and still reach tick 0."""
    s = Session(load_scenario("default"))
    s.rewind = Rewind(capacity=5, spacing=3)
    s.reset()
    while s.runner.tick < 250 and s.advance(17):
        pass
    assert len(s.rewind.snapshots) <= 5
    assert s.rewind.first_tick == 0
    s.seek(1)
    assert s.runner.tick == 1


def test_traces_with_recordings_read_as_before(tmp_path):
    """Pandas reads a recorded trace as one row per tick with the same columns; the recording is beside it."""
    for suffix in (".parquet", ".csv"):
        trace = tmp_path / f"run{suffix}"
        assert main(["run", "default", "--no-plot", "--trace", str(trace)]) == 0
        table = pd.read_parquet(trace) if suffix == ".parquet" else pd.read_csv(trace)
        assert list(table["tick"]) == list(range(1, len(table) + 1))
        assert list(table.columns)[:3] == ["tick", "body.percept.x", "body.percept.y"]
        rec = read_recording(trace)
        assert rec.ticks == len(table)
    assert METADATA_KEY in pq.read_metadata(tmp_path / "run.parquet").metadata
    assert json.loads(sidecar_of(tmp_path / "run.csv").read_text())["trace"]["rows"] == rec.ticks


def test_the_viewers_recording_with_its_edits_replays(tmp_path, session):
    """The page's recording export, with a wall drawn and the plan edited, replays as the run went."""
    from situated.delivery.recording import world_source

    session.world_source = world_source("default")
    session.advance(40)
    session.carry_out(json.dumps({"type": "add_wall", "start": [30, 20], "end": [30, 40]}), session.attach())
    session.carry_out(json.dumps({"type": "plan_insert", "name": "o103", "index": 0}), session.attach())
    session.advance(200)
    with local_client(create_app(session)) as client:
        reply = client.get("/export/recording.parquet")
    assert reply.status_code == 200
    path = tmp_path / "recording.parquet"
    path.write_bytes(reply.content)
    replay = ReplaySession(path)
    assert replay.last_tick == session.runner.tick
    for t in (240, 39, 41):
        live = Session(load_scenario("default"))
        live.advance(min(t, 40))
        if t > 40:
            live.carry_out(
                json.dumps({"type": "add_wall", "start": [30, 20], "end": [30, 40]}), live.attach()
            )
            live.carry_out(json.dumps({"type": "plan_insert", "name": "o103", "index": 0}), live.attach())
            live.advance(t - 40)
        replay.seek(t)
        assert _shown(replay) == _shown(live)


def test_a_replay_cannot_be_edited(tmp_path):
    """Edits from a page are refused with one line; reset goes back to tick 0."""
    trace = tmp_path / "run.parquet"
    assert main(["run", "default", "--no-plot", "--trace", str(trace)]) == 0
    replay = ReplaySession(trace)
    w = replay.attach()
    replay.seek(30)
    replay.carry_out(json.dumps({"type": "add_wall", "start": [1, 1], "end": [2, 2]}), w)
    assert "cannot be edited" in w.outbox[-1]["message"]
    replay.carry_out(json.dumps({"type": "reset"}), w)
    assert replay.runner.tick == 0
    replay.carry_out(json.dumps({"type": "play"}), w)
    replay.advance(10**6)
    assert replay.runner.tick == replay.last_tick
    assert "end of the recording" in replay.message or replay.status.value == "finished"


def test_a_replay_seeks_far_ahead_through_its_snapshots(tmp_path):
    """A replay goes from tick 0 to near the end of a long run in one seek, to where stepping there goes."""
    from webtools import endless_world

    world = tmp_path / "endless.yaml"
    world.write_text(yaml.safe_dump(endless_world()), encoding="utf-8")
    trace = tmp_path / "run.parquet"
    assert main(["run", str(world), "--no-plot", "--steps", "25000", "--trace", str(trace)]) == 0
    replay = ReplaySession(trace)
    replay.seek(24_321)
    assert replay.runner.tick == 24_321
    live = Session(load_scenario(world))
    while live.runner.tick < 24_321:
        live.seek(min(24_321, live.runner.tick + 10_000))
    assert _shown(replay)["robot"] == _shown(live)["robot"]
    assert _shown(replay)["levels"] == _shown(live)["levels"]
    replay.seek(3)
    path = replay.runner.boundaries[0].percepts
    assert (replay.runner.tick, path.start, len(path)) == (3, 1, 3)  # back at the start, the whole path again
