"""The session: plan edits as belief-state edits, bounded memory, full-speed batches, and the state panels."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from typing import NamedTuple

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from webtools import endless_world, open_world, session_for

from situated.delivery import DeliveryBody, MiddleLayer, TopLayer
from situated.delivery.scenario import load_scenario
from situated.errors import SituatedError
from situated.rules.layer import RuleBelief
from situated.web import ControllerKind, Session
from situated.web.describe import describe_state, format_value
from situated.web.session import MAX_FRAME_POINTS_FULL_SPEED, OUTBOX_SIZE, Status
from toys import Counter


def test_a_location_added_to_a_finished_plan_is_visited():
    """After the plan is finished, a new location put in the plan is reached when play resumes."""
    s = session_for(open_world())
    s.advance(1000)
    assert s.status is Status.FINISHED
    s.world.set_location("b", (0, 40))
    s.set_plan([*s.plan_list(), "b"])
    s.advance(1000)
    assert s.status is Status.FINISHED
    arrived = [r.arrived for r in s.runner.boundaries[-1].percepts.data if r.arrived]
    # Still standing at a, the middle layer reports arriving there once more, and b is taken next.
    assert arrived == ["a", "a", "b"]


def test_a_new_goal_is_not_mistaken_for_an_arrival():
    """Putting a new location first, while the robot stands at its last goal, sends it to the new one."""
    s = session_for(open_world())
    s.advance(1000)
    s.world.set_location("b", (0, 40))
    s.set_plan(["b", *s.plan_list()])
    s.advance(1000)
    arrived = [r.arrived for r in s.runner.boundaries[-1].percepts.data if r.arrived]
    assert arrived == ["a", "b", "a"]


def test_reset_restarts_the_starting_plan_without_deleted_locations():
    """Reset goes back to tick 0 and the starting plan, leaving out locations deleted since."""
    s = session_for(open_world(plan=["a", "home"]))
    s.advance(5)
    s.set_plan(["a"])
    s.world.remove_location("home")
    s.reset()
    assert s.runner.tick == 0
    assert s.plan_list() == ["a"]


def test_a_failing_tick_pauses_with_an_error_instead_of_raising():
    """When a tick cannot run (its goal was deleted behind the session's back), the session says why."""
    s = session_for(open_world())
    watcher = s.attach()
    s.advance(3)
    s.world.remove_location("a")
    assert s.advance(10) == 0
    assert s.status is Status.FAILED
    assert "'a'" in watcher.outbox[-1]["message"]


def test_the_endless_world_never_ends():
    """The tests' endless world repeats itself exactly: the robot's loop around a comes back to the same pose.

    A run that returns to the same state (pose, goal, plan) goes round the same loop forever, so
    no machine is fast enough to see it finish, as one that reached a goal far away did.
    """
    s = session_for(endless_world())
    s.advance(200)
    poses = [(p.x, p.y, p.compass) for p in s.runner.boundaries[0].percepts.data]
    loop = next(n for n in range(1, 100) if poses[-1] == poses[-1 - n])
    assert poses[-60:] == poses[-60 - loop : len(poses) - loop]
    assert s.plan_list() == ["a"]
    assert s.advance(5000) == 5000
    assert s.status is Status.PAUSED


def test_history_is_bounded():
    """A long run keeps only about ``history`` ticks of traces, and the exports start there."""
    s = session_for(endless_world(), history=1000)
    for _ in range(10):
        s.advance(1000)
    body_trace = s.runner.boundaries[0].percepts
    assert 1000 <= len(body_trace) <= 2100
    assert body_trace.start + len(body_trace) - 1 == s.runner.tick == 10_000
    assert s.timeline("top", 0, 1)["rows"][0][0] == body_trace.start


def test_full_speed_frames_are_thinned_and_the_loop_yields():
    """At full speed the loop runs batches and a frame carries at most MAX_FRAME_POINTS_FULL_SPEED points."""
    s = session_for(endless_world(), speed=None)
    watcher = s.attach()

    async def watch() -> tuple[int, int]:
        loop = asyncio.create_task(s.run())
        s.status = Status.PLAYING
        s._changed.set()
        frames = 0
        while s.runner.tick < 20_000 and frames < 10_000:
            await watcher.wake.wait()
            watcher.wake.clear()
            frames += 1
        points = len(s.frame(watcher)["path"]["points"]) // 3
        loop.cancel()
        return frames, points

    frames, points = asyncio.run(watch())
    assert frames >= 1
    assert 1 <= points <= MAX_FRAME_POINTS_FULL_SPEED + 1


def test_a_page_that_never_reads_does_not_hold_the_simulation_back():
    """The loop runs on at full speed past a page that reads nothing, whose queue stays bounded."""
    s = session_for(endless_world(), speed=None)
    stuck = s.attach()
    for k in range(3 * OUTBOX_SIZE):
        stuck.post({"type": "error", "message": str(k)})

    async def run_until(ticks: int) -> None:
        observer = s.attach()  # woken after every slice, like every page
        loop = asyncio.create_task(s.run())
        s.status = Status.PLAYING
        s._changed.set()
        while s.runner.tick < ticks:
            await observer.wake.wait()
            observer.wake.clear()
        loop.cancel()

    asyncio.run(run_until(20_000))
    assert len(stuck.outbox) == OUTBOX_SIZE
    assert stuck.outbox[0]["message"] == str(2 * OUTBOX_SIZE)  # the oldest went first
    assert stuck.frame_due
    # Its next frame carries the whole run since it last looked, thinned.
    points = s.frame(stuck)["path"]["points"]
    assert 3 <= len(points) <= 3 * (MAX_FRAME_POINTS_FULL_SPEED + 1)


def test_a_thinned_path_keeps_the_last_point_and_every_whisker_mark():
    """Thinning picks each bucket's last point, ends at the robot, and flags buckets the whisker was on in."""
    s = session_for()
    s.advance(400)
    percepts = s.runner.boundaries[0].percepts.data
    points, last = s._path_since(0, limit=37)
    xs, flags = points[0::3], points[2::3]
    stride = -(-len(percepts) // 37)
    assert last == s.runner.tick
    assert xs[-1] == round(percepts[-1].x * 100)
    assert len(xs) == -(-len(percepts) // stride)
    on = {i // stride for i, p in enumerate(percepts) if p.whisker}
    assert on, "the default world's first legs touch a wall"
    assert {i for i, f in enumerate(flags) if f & 1} == on


def rule_session() -> Session:
    """The default world with the rules controller."""
    return Session(load_scenario("default"), controller=ControllerKind.RULES)


def test_the_rules_controller_shows_its_plan_and_fluents():
    """With rule layers, the plan comes from the to_do and goal_loc fluents and each panel lists fluents."""
    s = rule_session()
    assert s.plan_list() == ["o109", "storage", "o109", "o103"]
    s.advance(5)
    assert isinstance(s.top.state, RuleBelief)
    assert s.plan_list() == ["o109", "storage", "o109", "o103"]
    frame = s.frame(s.attach())
    assert frame["plan_started"] is True
    assert frame["goal"] == {"name": "o109", "at": [100.0, 10.0]}
    top = next(p for p in frame["levels"] if p["name"] == "top")
    assert {"to_do", "goal_pos"} <= set(top["state"])
    assert "storage" in top["state"]["to_do"]
    middle = next(p for p in frame["levels"] if p["name"] == "middle")
    assert "goal_pos" in middle["state"]


def test_the_rules_controller_refuses_plan_edits_and_resets_to_its_plan():
    """Plan edits are refused with a reason (to_do lives in the rules), and reset starts the rules again."""
    s = rule_session()
    s.advance(300)
    with pytest.raises(SituatedError, match="rules controller"):
        s.set_plan(["storage"])
    assert s.hello()["plan_editable"] is False
    s.reset()
    assert s.runner.tick == 0
    assert s.plan_list() == ["o109", "storage", "o109", "o103"]
    s.advance(5)
    assert s.plan_list()[0] == "o109"


class Pose(NamedTuple):
    x: float
    facing: str


@dataclass(frozen=True)
class Memory:
    seen: tuple[str, ...]
    count: int


class Described:
    def describe_state(self, state):
        return {"fluent": f"val({state})"}


@pytest.mark.parametrize(
    ("level", "state", "expected"),
    [
        (object(), Pose(1.5, "north"), {"x": "1.50", "facing": "north"}),
        (object(), Memory(("a", "b"), 2), {"seen": "[a, b]", "count": "2"}),
        (object(), 42, {"state": "42"}),
        (Described(), 7, {"fluent": "val(7)"}),
    ],
)
def test_describe_state(level, state, expected):
    """A layer's own describe_state wins; else dataclass and NamedTuple fields; else str."""
    assert describe_state(level, state) == expected


def test_format_value_is_one_short_line():
    """Long or multi-line values are cut to one line."""
    text = format_value("x\n" * 1000)
    assert "\n" not in text
    assert len(text) <= 240


def _scripted(controller: ControllerKind = ControllerKind.PYTHON) -> Session:
    """The open world with a barrier across the way from tick 25 to tick 40."""
    events = [
        {"at": 25, "add_wall": {"id": "barrier", "wall": [[35, -12], [35, 12]]}},
        {"at": 40, "remove_wall": {"id": "barrier"}},
    ]
    return session_for(open_world(events=events), controller=controller)


@pytest.mark.parametrize("controller", [ControllerKind.PYTHON, ControllerKind.RULES])
def test_viewer_plays_events_and_shows_them_on_the_body_timeline(controller):
    """The viewer applies a world's events on their ticks, and the body's timeline names them."""
    s = _scripted(controller)
    s.advance(23)
    assert "barrier" not in s.world.walls
    s.advance(1)  # tick 24 ends with tick 25's events, before the body senses at 25
    assert "barrier" in s.world.walls
    s.advance(15)
    assert "barrier" not in s.world.walls
    s.advance(1)
    timeline = s.timeline("body", 0, 45)
    assert timeline["columns"][-1] == "world events before the tick"
    named = {row[0]: row[-1] for row in timeline["rows"] if row[-1]}
    assert named == {25: "add_wall barrier", 40: "remove_wall barrier"}


@pytest.mark.parametrize("controller", [ControllerKind.PYTHON, ControllerKind.RULES])
def test_viewer_edits_on_top_of_events_and_reset_replays_them(controller):
    """A page's edit that takes away what an event needs skips that event; reset undoes the events only."""
    s = _scripted(controller)
    s.advance(30)
    s.world.remove_wall("barrier")  # the page removes the event's wall before the event does
    s.world.set_location("home", (5, 5))  # and moves a location no event touches
    s.advance(20)
    assert s.runner.tick == 50 and "barrier" not in s.world.walls
    s.reset()
    assert "barrier" not in s.world.walls and s.world.locations["home"].x == 5
    s.advance(24)
    assert "barrier" in s.world.walls


PLAN_KEYS = ("goal", "plan", "plan_length", "plan_started")
DEFAULT_LOCATIONS = sorted(load_scenario("default").world.locations)


@settings(max_examples=8, deadline=None)
@given(st.lists(st.sampled_from(DEFAULT_LOCATIONS), max_size=4), st.lists(st.integers(1, 60), max_size=4))
def test_both_controllers_show_the_same_plan_and_goal_in_their_frames(plan, steps):
    """Python and rule top layers on the same plan give frames with the same goal and plan, step by step."""
    sessions = [session_for(plan=plan, controller=kind) for kind in ControllerKind]
    for ticks in [0, *steps]:
        frames = []
        for s in sessions:
            s.advance(ticks)
            frame = s.frame(s.attach())
            frames.append({k: frame[k] for k in PLAN_KEYS})
        assert frames[0] == frames[1]


@settings(max_examples=8, deadline=None)
@given(st.lists(st.sampled_from(DEFAULT_LOCATIONS), min_size=1, max_size=4))
def test_a_plan_edit_is_carried_out_or_refused_as_the_hello_says(names):
    """The hello says if the plan may be edited; a plan insert then takes, or fails with that reason."""
    editable = {}
    for kind in ControllerKind:
        s = session_for(controller=kind)
        s.advance(5)
        hello = s.hello()
        editable[kind] = hello["plan_editable"]
        before = s.plan_list()
        edit = s.parse(f'{{"type": "plan_insert", "name": "{names[0]}", "index": 1}}')
        if hello["plan_editable"]:
            s.handle(edit)
            assert s.plan_list() == [before[0], names[0], *before[1:]]
        else:
            with pytest.raises(SituatedError) as refused:
                s.handle(edit)
            assert str(refused.value) == hello["plan_readonly_reason"]
            assert s.plan_list() == before
    assert editable == {ControllerKind.PYTHON: True, ControllerKind.RULES: False}


def test_a_robot_whose_top_layer_cannot_describe_its_plan_is_refused_in_one_line():
    """A robot builder whose top layer lacks the PlanLayer methods is refused, naming what it lacks."""

    def bare_robot(world, plan, *, body=None, middle=None):
        return MiddleLayer(DeliveryBody(world, body), middle)

    with pytest.raises(SituatedError, match=r"no plan_view, plan_editing, set_plan, describe_state") as err:
        Session(load_scenario("default"), robot=bare_robot)
    assert "\n" not in str(err.value)


def test_a_robot_on_another_body_is_refused_in_one_line():
    """The map draws a delivery robot: a top layer standing on another kind of body is refused, saying so."""

    def counting_robot(world, plan, *, body=None, middle=None):
        return TopLayer(Counter(), plan, world.locations)

    with pytest.raises(SituatedError, match="DeliveryBody") as err:
        Session(load_scenario("default"), robot=counting_robot)
    assert "\n" not in str(err.value)
