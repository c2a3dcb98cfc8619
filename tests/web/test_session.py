"""The session: plan edits as belief-state edits, bounded memory, full-speed batches, and the state panels."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from typing import NamedTuple

import pytest
from webtools import open_world, session_for

from situated.web.describe import describe_state, format_value
from situated.web.session import MAX_FRAME_POINTS, Status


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


def test_history_is_bounded():
    """A long run keeps only about ``history`` ticks of traces, and the exports start there."""
    s = session_for(open_world(locations={"a": [1e5, 0]}, controller={"give_up_after": None}), history=1000)
    for _ in range(10):
        s.advance(1000)
    body_trace = s.runner.boundaries[0].percepts
    assert 1000 <= len(body_trace) <= 2100
    assert body_trace.start + len(body_trace) - 1 == s.runner.tick == 10_000
    assert s.timeline("top", 0, 1)["rows"][0][0] == body_trace.start


def test_full_speed_frames_are_thinned_and_the_loop_yields():
    """At full speed the loop runs batches and a watcher's frame carries at most MAX_FRAME_POINTS points."""
    s = session_for(open_world(locations={"a": [1e5, 0]}, controller={"give_up_after": None}), speed=None)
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
    assert 1 <= points <= MAX_FRAME_POINTS + 1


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
