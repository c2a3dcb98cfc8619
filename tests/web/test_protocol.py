"""The server's WebSocket protocol and HTTP routes, driven with Starlette's test client."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from webtools import frame_where, local_client, open_world, receive, request, session_for

from situated.cli import main
from situated.delivery.scenario import load_scenario
from situated.web import ControllerKind, Session, create_app
from situated.web.protocol import MAX_MESSAGE_BYTES


def test_hello_then_a_frame_with_the_world(client):
    """A new page is told the hierarchy, then gets a frame with the world, the robot and the plan."""
    with client.websocket_connect("/ws") as ws:
        hello = receive(ws, "hello")
        assert [level["name"] for level in hello["levels"]] == ["body", "middle", "top"]
        assert hello["hierarchy"] == "<top<middle<body>>>"
        frame = receive(ws, "frame")
        assert frame["tick"] == 0
        assert {loc["name"] for loc in frame["world"]["locations"]} == {"mail", "o103", "o109", "storage"}
        assert frame["plan"] == ["o109", "storage", "o109", "o103"]
        assert frame["robot"]["heading"] == 90


def test_step_runs_ticks_and_sends_the_path(client):
    """A step message runs that many ticks; the frame carries one path point per tick."""
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        frame = request(ws, {"type": "step", "ticks": 40})
        assert frame["tick"] == 40
        assert len(frame["path"]["points"]) == 3 * 40
        assert frame["goal"] == {"name": "o109", "at": [100.0, 10.0]}
        middle = next(p for p in frame["levels"] if p["name"] == "middle")
        assert middle["command_above"] == "(100, 10)"
        assert middle["command_below"] in {"left", "straight", "right"}
        assert set(middle["state"]) == {"goal", "leg_ticks"}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("{not json", "malformed JSON"),
        ("[1, 2]", "object"),
        ('{"type": "fly"}', "unknown message type"),
        ('{"ticks": 3}', "needs a 'type'"),
        ('{"type": "step", "ticks": 0}', "ticks"),
        ('{"type": "step", "ticks": 99999999}', "ticks"),
        ('{"type": "play", "then": "pause"}', "extra"),
        ('{"type": "add_wall", "start": [0, NaN], "end": [1, 1]}', "finite"),
        ('{"type": "add_wall", "start": [0, Infinity], "end": [1, 1]}', "finite"),
        ('{"type": "add_wall", "start": [0, 1e400], "end": [1, 1]}', "finite"),
        ('{"type": "add_wall", "start": [0, 1e9], "end": [1, 1]}', "less than or equal"),
        ('{"type": "add_wall", "start": [0, "1"], "end": [1, 1]}', "valid number"),
        ('{"type": "speed", "ticks_per_second": -5}', "greater than 0"),
        ('{"type": "add_location", "name": "", "at": [1, 1]}', "name"),
        ('{"type": "add_location", "name": "o109", "at": [1, 1]}', "already a location"),
    ],
)
def test_malformed_messages_are_answered_with_an_error(client, text, expected):
    """Each malformed message gets a one-line error naming the problem, and the world is unchanged."""
    with client.websocket_connect("/ws") as ws:
        before = receive(ws, "frame")["world"]
        ws.send_text(text)
        error = receive(ws, "error")
        assert expected in error["message"]
        assert "\n" not in error["message"]
        after = request(ws, {"type": "step"})
        assert after["tick"] == 1
        assert after.get("world", before) == before


def test_oversized_message_is_refused(client):
    """A message over the size limit is answered with an error and not parsed."""
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        big = json.dumps(
            {"type": "add_location", "name": "x", "at": [1, 1], "ref": 1, "pad": "y" * MAX_MESSAGE_BYTES}
        )
        ws.send_text(big)
        error = receive(ws, "error")
        assert "too long" in error["message"]


@pytest.mark.parametrize(
    ("message", "expected"),
    [
        ({"type": "move_location", "name": "nowhere", "at": [1, 1]}, "unknown location 'nowhere'"),
        ({"type": "remove_location", "name": "nowhere"}, "unknown location"),
        ({"type": "move_wall", "id": "wall-99", "start": [0, 0], "end": [1, 1]}, "unknown wall 'wall-99'"),
        ({"type": "remove_wall", "id": "wall-99"}, "unknown wall"),
        ({"type": "plan_insert", "name": "nowhere"}, "unknown location"),
        ({"type": "plan_remove", "index": 1, "name": "o103"}, "the plan changed meanwhile"),
        ({"type": "plan_move", "index": 0, "name": "o109", "to": 9}, "to:"),
        ({"type": "timeline", "level": "brain", "first_row": 0, "count": 5}, "unknown level 'brain'"),
        ({"type": "remove_location", "name": "storage"}, "in the plan"),
    ],
)
def test_unknown_names_are_answered_with_an_error(client, session, message, expected):
    """Messages naming walls, locations, plan entries or levels that do not exist change nothing."""
    walls, locations = dict(session.world.walls), dict(session.world.locations)
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        error = request(ws, {**message, "ref": 7}, "error")
        assert expected in error["message"]
        assert error["ref"] == 7
    assert dict(session.world.walls) == walls
    assert dict(session.world.locations) == locations
    assert session.plan_list() == ["o109", "storage", "o109", "o103"]


def test_a_bad_message_leaves_other_pages_and_the_simulation_alone(client):
    """One page's garbage is answered on that page only; another page keeps stepping the same run."""
    with client.websocket_connect("/ws") as good, client.websocket_connect("/ws") as bad:
        receive(good, "frame")
        receive(bad, "frame")
        bad.send_text('{"type": "add_wall", "start": [NaN, 0], "end": [1, 1]}')
        receive(bad, "error")
        for expected in (5, 10):
            good.send_text(json.dumps({"type": "step", "ticks": 5}))
            frame_where(good, lambda f, t=expected: f["tick"] == t)
        assert frame_where(bad, lambda f: f["tick"] == 10)["status"] == "paused"


def test_an_edit_on_one_page_reaches_the_other(client):
    """A wall added and a location moved by one page show in the next frame of another page."""
    with client.websocket_connect("/ws") as one, client.websocket_connect("/ws") as two:
        receive(one, "frame")
        receive(two, "frame")
        one.send_text(json.dumps({"type": "add_wall", "start": [40, -5], "end": [40, 5]}))
        one.send_text(json.dumps({"type": "move_location", "name": "o103", "at": [55, 12]}))
        for _ in range(10):
            frame = receive(two, "frame")
            world = frame.get("world")
            if world and any(loc["at"] == [55.0, 12.0] for loc in world["locations"]):
                break
        else:
            pytest.fail("the other page never saw the moved location")
        assert {"id": "wall-2", "start": [40.0, -5.0], "end": [40.0, 5.0]} in world["walls"]


def test_plan_edits_are_the_top_layers_belief_state(client, session):
    """Inserting, moving and removing plan entries changes the top layer's to_do and goal."""
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        request(ws, {"type": "step", "ticks": 3})
        assert session.top.state.goal == "o109"
        frame = request(ws, {"type": "plan_insert", "name": "mail", "index": 1})
        assert frame["plan"] == ["o109", "mail", "storage", "o109", "o103"]
        frame = request(ws, {"type": "plan_move", "index": 1, "name": "mail", "to": 0})
        assert frame["plan"] == ["mail", "o109", "storage", "o109", "o103"]
        assert frame["goal"]["name"] == "mail"
        frame = request(ws, {"type": "plan_remove", "index": 4, "name": "o103"})
        assert session.top.state.to_do == ("o109", "storage", "o109")


def test_timeline_rows(client):
    """A timeline request returns one row per tick the level ran, with its traffic as text."""
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        request(ws, {"type": "step", "ticks": 30})
        reply = request(ws, {"type": "timeline", "level": "top", "first_row": 25, "count": 10}, "timeline")
        assert reply["total_rows"] == 30
        assert [row[0] for row in reply["rows"]] == [26, 27, 28, 29, 30]
        assert reply["rows"][0][2] == "(100, 10)"  # the goal position the top layer sent below
        assert reply["rows"][0][4].startswith("PlanReport(")


def test_timeline_newest_rows(client):
    """A timeline request with no first row gets the newest rows, as a timeline following the run shows."""
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        request(ws, {"type": "step", "ticks": 30})
        reply = request(ws, {"type": "timeline", "level": "top", "first_row": None, "count": 4}, "timeline")
        assert reply["first_row"] == 26
        assert [row[0] for row in reply["rows"]] == [27, 28, 29, 30]


def test_static_files_only(client):
    """The page's own files are served; nothing else on disk can be reached."""
    page = client.get("/")
    assert page.status_code == 200
    assert "situated" in page.text
    assert page.headers["content-security-policy"].startswith("default-src 'self'")
    script = client.get("/static/app.js")
    assert script.status_code == 200
    assert script.headers["content-type"].startswith("text/javascript")
    for path in (
        "/static/../server.py",
        "/static/%2e%2e/server.py",
        "/static/..%2fserver.py",
        "/static/__init__.py",
        "/etc/passwd",
        "/static//etc/passwd",
        "/../../pyproject.toml",
    ):
        assert client.get(path).status_code == 404, path


def test_world_export_loads_again(client, session, tmp_path: Path):
    """The exported world file loads with load_scenario and has the edited walls and locations."""
    session.world.add_wall((40, -5), (40, 5))
    session.world.set_location("dock", (12.5, -3))
    text = client.get("/export/world.yaml").text
    path = tmp_path / "world.yaml"
    path.write_text(text, encoding="utf-8")
    again = load_scenario(path)
    assert list(again.world.walls.values()) == list(session.world.walls.values())
    assert dict(again.world.locations) == dict(session.world.locations)
    assert again.plan == ("o109", "storage", "o109", "o103")


def test_trace_export_matches_situated_run(client, tmp_path: Path, capsys):
    """The exported traces are byte for byte what `situated run --trace` writes for the same ticks."""
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        request(ws, {"type": "step", "ticks": 120})
    exported = client.get("/export/trace.csv")
    assert exported.headers["content-disposition"] == 'attachment; filename="trace.csv"'
    path = tmp_path / "run.csv"
    assert main(["run", "--steps", "120", "--no-plot", "--trace", str(path)]) == 0
    capsys.readouterr()
    assert exported.content == path.read_bytes()


def test_png_snapshot(client):
    """The snapshot export is a PNG image."""
    reply = client.get("/export/snapshot.png")
    assert reply.status_code == 200
    assert reply.content.startswith(b"\x89PNG\r\n\x1a\n")


def test_speed_and_reset_messages(client, session: Session):
    """Speed sets ticks per second (null for full speed); reset goes back to tick 0 keeping world edits."""
    with client.websocket_connect("/ws") as ws:
        receive(ws, "frame")
        assert request(ws, {"type": "speed", "ticks_per_second": None})["speed"] is None
        assert request(ws, {"type": "speed", "ticks_per_second": 12.5})["speed"] == 12.5
        request(ws, {"type": "step", "ticks": 10})
        request(ws, {"type": "add_location", "name": "dock", "at": [5, 5]})
        frame = request(ws, {"type": "reset"})
        assert frame["tick"] == 0
        assert frame["path"]["reset"] is True
        assert "dock" in session.world.locations


def test_open_world_fixture_runs():
    """The small world used by the browser tests reaches its one location."""
    s = session_for(open_world())
    s.advance(500)
    assert s.status.value == "finished"
    assert local_client(create_app(s)).get("/").status_code == 200


def test_the_rules_controller_answers_plan_edits_with_an_error():
    """With rule layers a plan edit is answered with an error naming why, and the simulation goes on."""
    session = Session(load_scenario("default"), controller=ControllerKind.RULES)
    with local_client(create_app(session)) as client, client.websocket_connect("/ws") as ws:
        hello = receive(ws, "hello")
        assert hello["controller"] == "rules"
        assert hello["plan_editable"] is False
        error = request(ws, {"type": "plan_insert", "name": "storage", "ref": 7}, "error")
        assert error["ref"] == 7
        assert "rules controller" in error["message"]
        ws.send_text(json.dumps({"type": "step", "ticks": 30}))
        frame = frame_where(ws, lambda f: f["tick"] == 30)
        assert frame["plan"] == ["o109", "storage", "o109", "o103"]
        assert frame["goal"]["name"] == "o109"
