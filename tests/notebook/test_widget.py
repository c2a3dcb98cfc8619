"""The widget's kernel side: messages through the comm, the pacing loop, and cells editing what it shows."""

from __future__ import annotations

import asyncio
import shutil
import subprocess
import sys
from collections.abc import Awaitable, Callable
from typing import Any

import pytest

pytest.importorskip(
    "anywidget", reason="the notebook extra is not installed: pip install 'situated[notebook]'"
)

import yaml
from nbtools import from_front_end, messages, until, wire

from situated import Layer, Point
from situated.delivery import BodyConfig, DeliveryBody, MiddleLayer, Progress, TopLayer
from situated.delivery.noise import NoiseConfig, NoisyBody
from situated.delivery.scenario import load_scenario, parse_scenario
from situated.errors import SituatedError
from situated.notebook import RobotWidget, show
from situated.notebook._bundle import esm
from situated.web.export import animation_job


class Shuttle(Layer[int, Progress, Point, int, None]):
    """The README's Shuttle layer (examples/shuttle.py): back and forth between two points."""

    def __init__(self, below, a: Point, b: Point):
        self.ends = (a, b)
        super().__init__(below)

    def initial_state(self) -> int:
        return 0

    def perceive(self, trips: int, progress: Progress) -> int:
        return trips + progress.arrived

    def command(self, trips: int, progress: Progress, _: None) -> Point:
        return self.ends[self.transition(trips, progress, None) % 2]

    def transition(self, trips: int, progress: Progress, _: None) -> int:
        return trips + progress.arrived


def endless() -> Any:
    """A world whose run never ends: nothing counts as arriving and the robot never gives up."""
    return parse_scenario(
        {
            "locations": {"a": [60, 0], "home": [0, 0]},
            "start": {"x": 0, "y": 0, "heading": 0},
            "plan": ["a"],
            "controller": {"arrive_within": 0, "give_up_after": None},
        },
        "endless",
    )


def in_kernel(test: Callable[[], Awaitable[None]]) -> None:
    """Run ``test`` in an event loop, as a cell runs in ipykernel's."""
    asyncio.run(test())


def connected(widget: RobotWidget) -> Any:
    """A recording comm on ``widget``, and the view connected, as a front end does when it renders."""
    comm = wire(widget)
    from_front_end(widget, {"type": "connect"})
    return comm


def frames(comm) -> list[dict[str, Any]]:
    return messages(comm, "frame")


def test_a_view_gets_the_hello_then_a_whole_frame():
    """A view that connects gets the hello, then a frame carrying the world and the path from the start."""

    async def test() -> None:
        widget = show("default")
        comm = connected(widget)
        await until(lambda: frames(comm))
        kinds = [m["type"] for m, _ in comm.received]
        assert kinds[:2] == ["hello", "frame"]
        hello, frame = messages(comm, "hello")[0], frames(comm)[0]
        assert hello["hierarchy"] == "<top<middle<body>>>"
        assert frame["path"]["reset"] is True
        assert {loc["name"] for loc in frame["world"]["locations"]} == {"mail", "o103", "o109", "storage"}
        widget.close()

    in_kernel(test)


def test_play_from_the_view_runs_ticks_that_the_frames_show():
    """Play sent through the comm runs the session in the loop; the frames' ticks and path grow."""

    async def test() -> None:
        widget = show(endless(), speed=None)
        comm = connected(widget)
        from_front_end(widget, {"type": "play"})
        await until(lambda: len(frames(comm)) >= 3 and frames(comm)[-1]["tick"] > 0)
        ticks = [f["tick"] for f in frames(comm)]
        assert ticks == sorted(ticks)
        assert frames(comm)[-1]["status"] == "playing"
        assert sum(len(f["path"]["points"]) for f in frames(comm)) > 0
        from_front_end(widget, {"type": "pause"})
        await until(lambda: frames(comm)[-1]["status"] == "paused")
        assert widget.runner.tick >= frames(comm)[-1]["tick"]
        widget.close()

    in_kernel(test)


def test_a_wall_added_in_a_cell_while_playing_is_in_the_next_frames():
    """A cell's world.add_wall while it plays reaches the view with the next frame, and the robot meets it."""

    async def test() -> None:
        widget = show(endless(), speed=None, play=True)
        comm = connected(widget)
        await until(lambda: frames(comm))
        wall = widget.world.add_wall((60, -50), (60, 50))  # through a, which the robot circles for ever
        frame = await until(
            lambda: next((f for f in frames(comm) if "world" in f and len(f["world"]["walls"]) == 1), None)
        )
        assert frame["world"]["walls"][0]["id"] == wall
        await until(lambda: widget.session.status.value == "crashed" or widget.runner.body.crashed)
        widget.close()

    in_kernel(test)


def test_a_location_moved_in_a_cell_while_paused_is_shown():
    """A cell that moves a location while the widget is paused gets a frame showing it, unasked."""

    async def test() -> None:
        widget = show("default")
        comm = connected(widget)
        await until(lambda: frames(comm))
        widget.world.set_location("o109", (90.0, 25.0))

        def moved() -> bool:
            return any(
                loc == {"name": "o109", "at": [90.0, 25.0]}
                for f in frames(comm)
                for loc in f.get("world", {}).get("locations", [])
            )

        await until(moved)
        widget.close()

    in_kernel(test)


def test_ticks_run_by_a_cell_are_shown_and_readable():
    """A cell that runs the runner itself sees its traces and belief states, and the view gets the tick."""

    async def test() -> None:
        widget = show("default")
        comm = connected(widget)
        widget.runner.run(50)
        await until(lambda: frames(comm) and frames(comm)[-1]["tick"] == 50)
        assert len(widget.traces[0].percepts) == 50
        states = widget.belief_states
        assert list(states) == ["middle", "top"]
        assert states["top"].goal == "o109"
        widget.close()

    in_kernel(test)


def test_a_bad_message_is_answered_with_an_error_and_changes_nothing():
    """A message the protocol refuses gets an error naming its ref; the world is as it was."""

    async def test() -> None:
        widget = show("default")
        comm = connected(widget)
        version = widget.world.version
        from_front_end(widget, {"type": "move_location", "name": "nowhere", "at": [1, 2], "ref": 7})
        from_front_end(widget, {"type": "step", "ticks": 10**9, "ref": 8})
        errors = await until(lambda: len(messages(comm, "error")) >= 2 and messages(comm, "error"))
        assert [e["ref"] for e in errors] == [7, 8]
        assert "nowhere" in errors[0]["message"]
        assert widget.world.version == version
        assert widget.runner.tick == 0
        widget.close()

    in_kernel(test)


def test_a_timeline_request_is_answered_through_the_comm():
    """The layer panels' timeline request is answered to the view, as the server answers a page."""

    async def test() -> None:
        widget = show("default")
        comm = connected(widget)
        from_front_end(widget, {"type": "step", "ticks": 30})
        from_front_end(widget, {"type": "timeline", "level": "middle", "first_row": None, "count": 5})
        reply = await until(lambda: messages(comm, "timeline"))
        assert reply[0]["total_rows"] == 30
        assert [row[0] for row in reply[0]["rows"]] == [26, 27, 28, 29, 30]
        widget.close()

    in_kernel(test)


def test_exports_come_back_as_files_over_the_comm():
    """The export links ask the kernel; the world file and the GIF (as run --animate draws it) come back."""

    async def test() -> None:
        widget = show("default")
        comm = connected(widget)
        from_front_end(widget, {"type": "step", "ticks": 80})
        from_front_end(widget, {"type": "export", "name": "world.yaml"})
        files = await until(lambda: [(m, b) for m, b in comm.received if m["type"] == "file"])
        message, buffers = files[0]
        assert message == {"type": "file", "name": "world.yaml", "media": "application/yaml"}
        assert yaml.safe_load(buffers[0])["plan"] == ["o109", "storage", "o109", "o103"]
        from_front_end(widget, {"type": "export", "name": "run.gif"})
        gifs = await until(lambda: [b for m, b in comm.received if m.get("name") == "run.gif"])
        assert gifs[0][0] == animation_job(widget.session)()
        from_front_end(widget, {"type": "export", "name": "../secret"})
        error = await until(lambda: messages(comm, "error"))
        assert "no export '../secret'" in error[0]["message"]
        widget.close()

    in_kernel(test)


def test_save_animation_writes_the_gif(tmp_path):
    """save_animation writes the GIF the export sends, whole."""
    widget = show("default")
    widget.step(60)
    out = widget.save_animation(tmp_path / "run.gif")
    assert out.read_bytes() == animation_job(widget.session)()
    widget.close()


def test_a_second_view_starts_from_the_whole_path():
    """A view that connects later (the notebook reopened) gets a frame that starts the path again."""

    async def test() -> None:
        widget = show("default")
        comm = connected(widget)
        from_front_end(widget, {"type": "step", "ticks": 40})
        await until(lambda: frames(comm) and frames(comm)[-1]["tick"] == 40)
        from_front_end(widget, {"type": "connect"})
        frame = await until(
            lambda: messages(comm, "hello")[1:] and frames(comm)[-1]["path"]["reset"] and frames(comm)[-1]
        )
        assert len(frame["path"]["points"]) == 3 * 40
        assert "world" in frame
        widget.close()

    in_kernel(test)


def test_the_shuttle_layer_built_in_python_runs_in_the_widget():
    """The README's Shuttle on the delivery robot's middle layer plays; its trips are its live state."""

    async def test() -> None:
        world = load_scenario("default").world
        robot = Shuttle(MiddleLayer(DeliveryBody(world)), Point(50, 10), Point(100, 10))
        widget = show(robot, speed=None, play=True)
        comm = connected(widget)
        hello = await until(lambda: messages(comm, "hello"))
        assert hello[0]["hierarchy"] == "<Shuttle<middle<body>>>"
        await until(lambda: robot.state >= 4)
        assert widget.robot is robot
        assert widget.belief_states["Shuttle"] == robot.state
        assert frames(comm)[-1]["plan"] == []
        runner = widget.runner
        from_front_end(widget, {"type": "reset"})
        assert widget.runner is runner and runner.tick == 0 and robot.state == 0
        widget.close()

    in_kernel(test)


def test_a_noisy_body_and_a_rule_robot_can_be_shown():
    """A delivery robot on a noisy body, and the seed's rules, run in the widget like the shipped robot."""

    async def test() -> None:
        world = load_scenario("default").world
        body = NoisyBody(world, BodyConfig(), NoiseConfig(slip=2.0, seed=3))
        noisy = TopLayer(MiddleLayer(body), ["o109"], world.locations)
        widget = show(noisy)
        comm = connected(widget)
        from_front_end(widget, {"type": "step", "ticks": 25})
        await until(lambda: frames(comm) and frames(comm)[-1]["tick"] == 25)
        assert frames(comm)[-1]["plan"] == ["o109"]
        widget.close()
        rules = show("default", controller="rules")
        comm = connected(rules)
        hello = await until(lambda: messages(comm, "hello"))
        assert hello[0]["controller"] == "rules"
        from_front_end(rules, {"type": "step", "ticks": 25})
        await until(lambda: frames(comm) and frames(comm)[-1]["tick"] == 25)
        rules.close()

    in_kernel(test)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: show(
                Shuttle(MiddleLayer(DeliveryBody(load_scenario("default").world)), Point(0, 0), Point(9, 9)),
                ["o109"],
            ),
            "plan:",
        ),
        (lambda: show("default", controller="prolog"), "controller: expected 'python' or 'rules'"),
        (lambda: show(42), "show: expected a world, a world file or a robot"),
        (lambda: show("default", ["nowhere"]), "nowhere"),
    ],
)
def test_bad_arguments_are_one_line(call, message):
    """What show cannot show is a SituatedError that says what was expected."""
    with pytest.raises(SituatedError, match=message.replace("(", r"\(")):
        call()


def test_the_widget_code_is_the_viewers_modules_joined():
    """The widget's module holds the viewer's own files, with no import left for the front end to resolve."""
    code = esm()
    for name in ("view.js", "edit.js", "panels.js", "viewer.js"):
        assert "const __situated_" + name.removesuffix(".js") in code
    assert "\nimport " not in code
    assert "export default" in code
    node = shutil.which("node")
    if node is not None:
        command = [node, "--input-type=module", "--check"]
        check = subprocess.run(command, input=code, text=True, capture_output=True, check=False)  # noqa: S603
        assert check.returncode == 0, check.stderr


def test_the_core_and_the_viewer_never_import_the_widget():
    """Importing situated, its CLI and its web viewer loads neither situated.notebook nor anywidget."""
    code = (
        "import sys, situated, situated.cli, situated.web;"
        " print(any(m.startswith(('situated.notebook', 'anywidget')) for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)  # noqa: S603
    assert out.stdout.strip() == "False"
