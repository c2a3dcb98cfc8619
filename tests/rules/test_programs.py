"""The shipped programs: the seed's layers as rules match the Python formulas tick for tick."""

from __future__ import annotations

import math

import pytest

from situated import Runner
from situated.delivery import delivery_robot, plan_finished
from situated.delivery.programs import PROGRAMS, program_path
from situated.delivery.scenario import load_scenario
from situated.rules import Engine, check_program, companions, load_program

LOCATIONS = {"mail": (-5.0, 10.0), "o103": (50.0, 10.0), "o109": (100.0, 10.0), "storage": (101.0, 51.0)}
WALLS = (((20.0, 0.0), (30.0, 20.0)), ((70.0, -5.0), (70.0, 25.0)))


def _middle() -> Engine:
    return Engine(
        load_program([program_path("delivery_middle.pl"), program_path("delivery_missing.pl")]),
        {"straight_within/1": [(11.0,)], "arrive_within/1": [(3.0,)]},
    )


def _top() -> Engine:
    return Engine(
        load_program([program_path("delivery_top.pl"), program_path("delivery_startup.pl")]),
        externals={"at/2": LOCATIONS.items},
    )


@pytest.mark.parametrize("name", PROGRAMS)
def test_shipped_programs_check_clean(name):
    """Every shipped program checks with no error and no warning, alone or with the files its header names."""
    path = program_path(name)
    files = [path, *companions(path)]
    assert all(f.exists() for f in files)
    assert [str(d) for d in check_program(load_program(files))] == []


def _python_steer(x, y, compass, whisker, goal):
    if whisker:
        return "left"
    if goal is None:
        return "straight"
    d = (math.degrees(math.atan2(goal[1] - y, goal[0] - x)) - compass + 540.0) % 360.0 - 180.0
    return "left" if d > 11 else "right" if d < -11 else "straight"


def _crosses(p, q):
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    return any(
        orient(r, s, p) * orient(r, s, q) < 0 and orient(p, q, r) * orient(p, q, s) < 0 for r, s in WALLS
    )


def test_rule_layers_match_the_python_formulas_tick_for_tick():
    """The seed's middle and top layers as rules choose the same steering and goals as Python."""
    middle, top = _middle(), _top()
    steer_q, arrived_q = middle.compile_query("steer(D, T)"), middle.compile_query("arrived(T)")
    goal_q = top.compile_query("val(goal_pos, C, T)")
    x, y, heading = 0.0, 0.0, 90.0
    plan, goal, prev_goal, visited = ["o109", "storage", "o109", "o103"], None, None, []
    for t in range(1, 700):
        a = math.radians(heading - 30)
        whisker = _crosses((x, y), (x + 6 * math.cos(a), y + 6 * math.sin(a)))
        middle.begin_tick(t)
        middle.add_fact("whisker_sensor", ("on" if whisker else "off", t))
        middle.add_fact("robot_pos", ((x, y), t))
        middle.assign_input("compass", heading)
        arrived = arrived_q.holds(T=t)
        assert arrived == (
            prev_goal is not None and math.sqrt((x - prev_goal[0]) ** 2 + (y - prev_goal[1]) ** 2) < 3.0
        )
        top.begin_tick(t)
        if arrived:
            top.add_fact("arrived", (t,))
        if (t == 1 or arrived) and plan:
            goal = LOCATIONS[plan.pop(0)]
            visited.append(goal)
        answer = goal_q.first(T=t)
        assert answer is not None
        assert answer["C"] == goal
        middle.assign_input("goal_pos", answer["C"])
        (steer,) = steer_q.all(T=t)
        assert steer["D"] == _python_steer(x, y, heading, whisker, goal)
        prev_goal = goal
        heading = (heading + {"left": 18, "straight": 0, "right": -18}[str(steer["D"])]) % 360
        x, y = x + math.cos(math.radians(heading)), y + math.sin(math.radians(heading))
    assert visited == [LOCATIONS[n] for n in ("o109", "storage", "o109", "o103")]


def test_whole_system_program_reproduces_situated_run():
    """The whole-system program, written as the seed writes axioms, runs exactly as `situated run` does."""
    sc = load_scenario("default")
    runner = Runner(delivery_robot(sc.world, sc.plan))
    runner.run(5000, plan_finished)
    poses = runner.boundary("body").percepts.data
    arrivals = [t for t, r in enumerate(runner.boundaries[-1].percepts.data, start=1) if r.arrived]
    engine = Engine(load_program([program_path("whole_system.pl")]))
    arrived = []
    shows = ["val(robot_pos, (X, Y), T)", "val(compass, C, T)", "arrived(T)"]
    for step, pose in zip(engine.simulate(1, len(poses), shows), poses, strict=True):
        ((position,), (heading,), arrival) = step.answers
        assert abs(position["X"] - pose.x) <= 1e-9 and abs(position["Y"] - pose.y) <= 1e-9
        assert heading["C"] == pose.compass
        if arrival and step.tick > 1:  # at tick 1, the seed's start-up says arrived(1)
            arrived.append(step.tick)
    assert arrived == arrivals == [127, 168, 213, 281]


def test_simulate_windows_equal_the_whole_run():
    """Simulating from any tick shows exactly the whole run's lines for those ticks."""
    program = load_program([program_path("whole_system.pl")])
    shows = ["val(robot_pos, (X, Y), T)", "val(goal_pos, G, T)"]
    whole = [str(s) for s in Engine(program).simulate(0, 200, shows)]
    for start, end in ((0, 3), (120, 160), (199, 200)):
        window = [str(s) for s in Engine(program).simulate(start, end, shows)]
        assert window == whole[start : end + 1]


def test_simulate_prints_one_line_a_tick():
    """Each simulated tick formats as one line with the shown goals' bindings."""
    engine = Engine(load_program([program_path("whole_system.pl")]))
    lines = [str(s) for s in engine.simulate(0, 2, ["val(robot_pos, (X, Y), T)"])]
    assert lines[0] == "0: no"
    assert lines[1] == "1: X=0.0, Y=0.0"
    assert lines[2].startswith("2: X=")
