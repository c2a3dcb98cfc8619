"""Top layers describe their plan alike: the Python and the rule top layer give the same answers."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, Pose, Runner, Segment, World
from situated.checkers import CheckError
from situated.delivery import (
    PlanEditing,
    PlanView,
    TopLayer,
    TopState,
    check_plan_layer,
    delivery_robot,
    plan_finished,
)
from situated.delivery.rules import rule_robot
from situated.delivery.scenario import load_scenario
from situated.errors import SituatedError
from strategies import location_maps, wall_lists

BUILDERS = {"python": delivery_robot, "rules": rule_robot}


def world_of(
    walls: list[tuple[float, float, float, float]], locations: dict[str, tuple[float, float]]
) -> World:
    """A world with these walls and locations, the robot at the origin facing up."""
    return World(
        [Segment(Point(a, b), Point(c, d)) for a, b, c, d in walls],
        {k: Point(*v) for k, v in locations.items()},
        Pose(0, 0, 90),
    )


@settings(max_examples=12, deadline=None)
@given(wall_lists, location_maps, st.data())
def test_both_top_layers_show_the_same_plan_tick_for_tick(walls, locations, data):
    """On generated worlds and plans, the two top layers give the same PlanView at every tick."""
    plan = data.draw(st.lists(st.sampled_from(sorted(locations)), max_size=4))
    tops = [BUILDERS[kind](world_of(walls, locations), plan) for kind in BUILDERS]
    runners = [Runner(top, keep=0) for top in tops]
    python, rules = tops
    assert python.plan_view() == rules.plan_view() == PlanView(None, None, tuple(plan))
    for _ in range(300):
        reports = [runner.step() for runner in runners]
        assert reports[0] == reports[1]
        assert python.plan_view() == rules.plan_view()
        if reports[0] is not None and plan_finished(reports[0]):
            break


def test_the_goal_is_where_the_robot_heads():
    """Once the first tick ran, the goal is the plan's first location, at that location's position."""
    sc = load_scenario("default")
    for kind, build in BUILDERS.items():
        top = build(sc.world, sc.plan, body=sc.body, middle=sc.middle)
        Runner(top).run(3)
        view = top.plan_view()
        assert view.started, kind
        assert view.goal == sc.plan[0], kind
        assert view.goal_at == sc.world.locations[sc.plan[0]], kind
        assert view.entries == sc.plan, kind


@settings(max_examples=25, deadline=None)
@given(location_maps, st.data())
def test_both_top_layers_keep_the_plan_edit_contract(locations, data):
    """Either layer passes check_plan_layer on a plan drawn from its world, before and after it starts."""
    names = data.draw(st.lists(st.sampled_from(sorted(locations)), max_size=5))
    ticks = data.draw(st.integers(min_value=0, max_value=5))
    for build in BUILDERS.values():
        top = build(world_of([], locations), sorted(locations))
        Runner(top).run(ticks)
        check_plan_layer(top, names)


@settings(max_examples=25, deadline=None)
@given(location_maps, st.data())
def test_an_edited_python_plan_is_followed_and_a_rule_plan_is_refused(locations, data):
    """An edit takes (Python: goal first, then to_do) or is refused with its reason, the plan unchanged."""
    first = data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=4))
    names = data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=4))
    answers = {}
    for kind, build in BUILDERS.items():
        top = build(world_of([], locations), first)
        Runner(top).run(1)
        before = top.plan_view()
        editing = top.plan_editing()
        try:
            top.set_plan(names)
        except SituatedError as err:
            answers[kind] = str(err)
            assert top.plan_view() == before
        else:
            answers[kind] = top.plan_view()
        assert isinstance(editing, PlanEditing)
        assert editing.editable == isinstance(answers[kind], PlanView)
    assert answers["python"] == PlanView(names[0], locations_point(locations, names[0]), tuple(names[1:]))
    assert "rules controller" in answers["rules"]


def locations_point(locations: dict[str, tuple[float, float]], name: str) -> Point:
    """Where location ``name`` is."""
    return Point(*locations[name])


@pytest.mark.parametrize(
    ("kind", "why"), [("python", "unknown location 'nowhere'"), ("rules", "rules controller")]
)
def test_a_name_outside_the_world_is_refused_and_the_plan_kept(kind, why):
    """Setting a plan with a location the world lacks is one clear error, and the plan stays as it was."""
    sc = load_scenario("default")
    top = BUILDERS[kind](sc.world, sc.plan)
    Runner(top).run(2)
    before = top.plan_view()
    with pytest.raises(SituatedError, match=why):
        top.set_plan(["o109", "nowhere"])
    assert top.plan_view() == before


def test_a_new_goal_clears_the_middle_layers_remembered_goal():
    """When set_plan changes the goal, the middle layer starts its leg again; the same goal keeps it."""
    sc = load_scenario("default")
    top = delivery_robot(sc.world, sc.plan)
    Runner(top).run(20)
    middle = top.below
    remembered = middle.state
    assert remembered != middle.initial_state()
    top.set_plan([top.plan_view().goal, "storage"])
    assert middle.state == remembered
    top.set_plan(["o103", "storage"])
    assert middle.state == middle.initial_state()


def test_each_top_layer_describes_its_state_for_its_panel():
    """The Python layer's panel lists its two fluents; the rule layer's lists its program's fluents."""
    sc = load_scenario("default")
    python = delivery_robot(sc.world, sc.plan)
    rules = rule_robot(sc.world, sc.plan)
    Runner(rules).run(3)
    assert python.describe_state(TopState(("a", "b"), "c")) == {"to_do": ("a", "b"), "goal": "c"}
    assert {"to_do", "goal_pos", "goal_loc"} <= set(rules.describe_state(rules.state))


class _Forgetful(TopLayer):
    """A top layer whose edits are lost: the checker must notice."""

    def set_plan(self, names):
        """Accept the edit, and do nothing."""
        del names


class _Silent(TopLayer):
    """A top layer that refuses edits without saying why: the checker must notice."""

    def plan_editing(self):
        """Not editable, no reason."""
        return PlanEditing(editable=False)


@pytest.mark.parametrize(("layer", "complaint"), [(_Forgetful, "after set_plan"), (_Silent, "reason")])
def test_the_checker_catches_a_layer_that_breaks_the_contract(layer, complaint):
    """check_plan_layer rejects a layer that forgets an accepted edit, or refuses without a reason."""
    sc = load_scenario("default")
    top = layer(delivery_robot(sc.world, sc.plan).below, sc.plan, sc.world.locations)
    with pytest.raises(CheckError, match=complaint):
        check_plan_layer(top, ["storage"])
