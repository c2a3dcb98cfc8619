"""Rule-program layers in the hierarchy: the seed's axioms behave exactly as the Python layers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, Pose, Runner, Segment, World, check_layer
from situated.cli import main
from situated.delivery import (
    BodyPercept,
    DeliveryBody,
    MiddleConfig,
    MiddleLayer,
    Progress,
    TopLayer,
    delivery_robot,
    plan_finished,
)
from situated.delivery.programs import program_path
from situated.delivery.rules import MiddleRules, TopRules, rule_robot
from situated.delivery.scenario import load_scenario
from strategies import location_maps, wall_lists


def traces(runner: Runner) -> list[tuple[object, object]]:
    return [(b.percepts.data, b.commands.data if b.commands is not None else None) for b in runner.boundaries]


def run_both(world_name: str, **periods: int) -> tuple[Runner, Runner]:
    runs = []
    for build in (delivery_robot, rule_robot):
        sc = load_scenario(world_name)
        runner = Runner(build(sc.world, sc.plan, body=sc.body, middle=sc.middle, **periods))
        runner.run(3000, plan_finished)
        runs.append(runner)
    return runs[0], runs[1]


@pytest.mark.parametrize("world", ["default", "trap"])
def test_rule_layers_equal_python_layers_tick_for_tick(world):
    """On the shipped worlds the rule layers send exactly the Python layers' commands and reports."""
    python, rules = run_both(world)
    assert python.tick == rules.tick
    assert traces(python) == traces(rules)


def test_rule_layers_with_a_slow_top_layer():
    """With the top layer at period 5 the rule layers still match the Python layers."""
    python, rules = run_both("default", top_period=5)
    assert traces(python) == traces(rules)
    assert [r.arrived for r in rules.boundaries[-1].percepts.data if r.arrived] == [
        "o109",
        "storage",
        "o109",
        "o103",
    ]


@pytest.mark.parametrize("mix", ["rules-top", "rules-middle"])
def test_a_rule_layer_plugs_in_where_a_python_layer_does(mix):
    """One rule layer among Python layers gives the same run as all-Python layers."""
    sc = load_scenario("default")
    body = DeliveryBody(sc.world)
    if mix == "rules-top":
        top = TopRules(MiddleLayer(body), sc.world, sc.plan)
    else:
        top = TopLayer(MiddleRules(body), sc.plan, sc.world.locations)
    mixed = Runner(top)
    mixed.run(3000, plan_finished)
    python, _ = run_both("default")
    assert traces(mixed) == traces(python)


@settings(max_examples=12, deadline=None)
@given(wall_lists, location_maps, st.data())
def test_rule_layers_equal_python_layers_on_generated_worlds(walls, locations, data):
    """On generated worlds and plans every command is equal and positions agree within 1e-9."""
    plan = data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=3))
    runs = []
    for build in (delivery_robot, rule_robot):
        world = _world(walls, locations)
        runner = Runner(build(world, plan))
        runner.run(400, plan_finished)
        runs.append(runner)
    python, rules = runs
    assert python.boundary("body").commands.data == rules.boundary("body").commands.data
    assert python.boundary("middle").commands.data == rules.boundary("middle").commands.data
    for p, q in zip(python.boundary("body").percepts.data, rules.boundary("body").percepts.data, strict=True):
        assert abs(p.x - q.x) <= 1e-9 and abs(p.y - q.y) <= 1e-9


def _world(
    walls: list[tuple[float, float, float, float]], locations: dict[str, tuple[float, float]]
) -> World:
    return World(
        [Segment(Point(a, b), Point(c, d)) for a, b, c, d in walls],
        {k: Point(*v) for k, v in locations.items()},
        Pose(0, 0, 90),
    )


def _mixed(world: World, plan: list[str], mix: str, config: MiddleConfig, middle: int, top: int) -> Runner:
    """A run of the robot with each controller layer in Python (p) or rules (r): mix is middle, top."""
    body = DeliveryBody(world)
    below = (
        MiddleLayer(body, config, period=middle)
        if mix[0] == "p"
        else MiddleRules(body, config=config, period=middle)
    )
    layer = (
        TopLayer(below, plan, world.locations, period=middle * top)
        if mix[1] == "p"
        else TopRules(below, world, plan, period=middle * top)
    )
    runner = Runner(layer)
    runner.run(1500, plan_finished)
    return runner


controller_numbers = st.builds(
    MiddleConfig,
    straight_within=st.floats(min_value=0, max_value=40, allow_nan=False),
    arrive_within=st.floats(min_value=0.5, max_value=8, allow_nan=False),
    give_up_after=st.none() | st.integers(min_value=1, max_value=400),
)


@settings(max_examples=15, deadline=None)
@given(wall_lists, location_maps, controller_numbers, st.data())
def test_rule_layers_follow_the_worlds_controller_numbers(walls, locations, config, data):
    """Under drawn straight_within, arrive_within and give_up_after, rules equal Python tick for tick."""
    plan = data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=3))
    world = _world(walls, locations)
    python, rules = (_mixed(world, plan, mix, config, 1, 1) for mix in ("pp", "rr"))
    assert python.tick == rules.tick
    assert traces(python) == traces(rules)


@settings(max_examples=12, deadline=None)
@given(
    wall_lists,
    location_maps,
    st.integers(min_value=1, max_value=25),
    st.integers(min_value=1, max_value=25),
    st.data(),
)
def test_every_mix_of_rule_and_python_layers_runs_alike_at_any_periods(walls, locations, middle, top, data):
    """Middle and top layers at drawn periods, each in rules or Python: the same run tick for tick."""
    plan = data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=3))
    world = _world(walls, locations)
    runs = [_mixed(world, plan, mix, MiddleConfig(), middle, top) for mix in ("pp", "rr", "rp", "pr")]
    for run in runs[1:]:
        assert run.tick == runs[0].tick
        assert traces(run) == traces(runs[0])


@pytest.mark.parametrize("top_period", [7, 8, 9, 11, 12, 13, 14, 15, 17, 19, 23])
def test_a_slow_top_layer_sees_every_arrival_of_rule_layers(top_period):
    """At top periods where rule layers once lost arrivals, they finish when the Python layers do."""
    python, rules = run_both("default", top_period=top_period)
    assert python.tick == rules.tick
    assert traces(python) == traces(rules)


def test_cli_top_period_7_finishes_at_tick_288(capsys):
    """`situated run --top-period 7` finishes at tick 288 with either controller."""
    for controller in ("python", "rules"):
        assert main(["run", "--json", "--no-plot", "--top-period", "7", "--controller", controller]) == 0
        assert json.loads(capsys.readouterr().out)["ticks"] == 288


def test_shipped_rule_layers_pass_the_checkers():
    """The rule layers pass the same public layer checker as the Python ones."""
    sc = load_scenario("default")
    body = DeliveryBody(sc.world)
    percepts = [
        BodyPercept(0.0, 0.0, 90.0, False, False),
        BodyPercept(99.0, 9.0, 0.0, True, False),
        BodyPercept(50.0, 10.0, 180.0, False, True),
    ]
    check_layer(MiddleRules(body), percepts, [Point(100, 10), Point(50, 10), None])
    check_layer(
        TopRules(MiddleRules(body), sc.world, sc.plan),
        [Progress(), Progress(arrived=True), Progress(gave_up=True)],
        [None],
    )


def test_cli_runs_the_shipped_axioms(capsys):
    """`situated run --controller rules` gives the same outcome as the Python controller."""
    assert main(["run", "--json", "--no-plot"]) == 0
    python = json.loads(capsys.readouterr().out)
    assert main(["run", "--json", "--no-plot", "--controller", "rules"]) == 0
    rules = json.loads(capsys.readouterr().out)
    assert rules == python


def test_cli_takes_a_users_own_rule_files(capsys, tmp_path: Path):
    """A user's own top-layer files, with their own start-up plan, replace the shipped ones."""
    top = tmp_path / "top.pl"
    top.write_text(
        program_path("delivery_top.pl").read_text()
        + program_path("delivery_report.pl").read_text()
        + "assign(to_do, [goto(o103)], 0).\narrived(1).\n"
    )
    assert main(["run", "--json", "--no-plot", "--top-rules", str(top)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [a["location"] for a in result["arrived"]] == ["o103"]


def test_misspelled_predicate_is_reported_when_loading(capsys, tmp_path: Path):
    """The 1998 code's `fronsensor(on,T)` typo is reported at load time, in one line, exit status 2."""
    bad = tmp_path / "middle.pl"
    bad.write_text(
        program_path("delivery_middle.pl")
        .read_text()
        .replace("steer(left, T) <- whisker_sensor(on, T).", "steer(left, T) <- fronsensor(on, T).")
    )
    trace = tmp_path / "t.csv"
    trace.write_text("kept\n")
    code = main(
        [
            "run",
            "--no-plot",
            "--trace",
            str(trace),
            "--middle-rules",
            str(bad),
            "--middle-rules",
            str(program_path("delivery_missing.pl")),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert "fronsensor/2" in err and "middle.pl:" in err
    assert err.count("\n") == 1
    assert trace.read_text() == "kept\n"


def test_rules_check_reports_errors_and_passes_the_shipped_files(capsys, tmp_path: Path):
    """`situated rules check` is clean on the shipped programs and fails on an undefined predicate."""
    files = [
        str(program_path(f)) for f in ("delivery_middle.pl", "delivery_missing.pl", "delivery_give_up.pl")
    ]
    assert main(["rules", "check", *files]) == 0
    assert "0 error(s)" in capsys.readouterr().err
    bad = tmp_path / "bad.pl"
    bad.write_text("p(X) <- q(X).\n")
    assert main(["rules", "check", str(bad)]) == 2
    out = capsys.readouterr().out
    assert "bad.pl:1:" in out and "q/1" in out


def test_rules_simulate_prints_one_line_per_tick(capsys):
    """`situated rules simulate` runs the shipped whole-system program and prints a line a tick."""
    program = str(program_path("whole_system.pl"))
    code = main(
        ["rules", "simulate", program, "--from", "0", "--to", "20", "--show", "val(robot_pos, (X, Y), T)"]
    )
    assert code == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 21
    assert lines[0].startswith("0:") and lines[-1].startswith("20:")
    assert "X=" in lines[-1] and "Y=" in lines[-1]


def test_rules_check_takes_the_files_a_header_names(capsys):
    """A shipped file checked alone is checked with the files its header names, and says so."""
    middle = str(program_path("delivery_middle.pl"))
    assert main(["rules", "check", middle]) == 0
    err = capsys.readouterr().err
    assert "goes with" in err and "delivery_missing.pl" in err
    assert "0 error(s), 0 warning(s)" in err


def test_rules_simulate_windows_print_the_whole_runs_lines(capsys):
    """`rules simulate --from A --to B` prints exactly the whole run's lines for ticks A to B."""
    program = str(program_path("whole_system.pl"))
    show = ["--show", "val(robot_pos, (X, Y), T)", "--show", "val(goal_pos, G, T)"]
    assert main(["rules", "simulate", program, "--to", "170", *show]) == 0
    whole = capsys.readouterr().out.splitlines()
    assert main(["rules", "simulate", program, "--from", "120", "--to", "160", *show]) == 0
    assert capsys.readouterr().out.splitlines() == whole[120:161]


@pytest.mark.parametrize("times", [100, 1000])
def test_long_plans_run_under_the_rule_layers(capsys, times):
    """`situated run --controller rules` takes the default plan repeated 100 and 1,000 times."""
    plan = ",".join(["o109", "storage", "o109", "o103"] * times)
    args = ["run", "--json", "--no-plot", "--plan", plan, "--steps", "600"]
    assert main([*args, "--controller", "rules"]) == 0
    rules = json.loads(capsys.readouterr().out)
    assert main([*args, "--controller", "python"]) == 0
    assert rules == json.loads(capsys.readouterr().out)
