"""Fluents, straight from the seed's definitions of assign, was and val."""

from __future__ import annotations

import pytest

from situated.rules import Engine, parse_program

PROGRAM = """
:- input light, temp.
:- output light.
lamp(V, T) <- val(light, V, T).
before(V, T1, T) <- was(light, V, T1, T).
"""


@pytest.fixture
def engine() -> Engine:
    """An engine whose input fluent ``light`` is assigned on at 2, off at 5 (and twice at 7)."""
    e = Engine(parse_program(PROGRAM))
    for tick, values in ((2, ["on"]), (5, ["off"]), (7, ["dim", "bright", "dim"])):
        e.begin_tick(tick)
        for v in values:
            e.assign_input("light", v)
    return e


def test_val_is_the_latest_assignment_at_or_before_t(engine):
    """val(Fl, Val, T): assigned Val at T, or Val was its value before T."""
    assert engine.query("val(light, V, 2)") == [{"V": "on"}]
    assert engine.query("val(light, V, 4)") == [{"V": "on"}]
    assert engine.query("val(light, V, 5)") == [{"V": "off"}]
    assert engine.query("val(light, V, 6)") == [{"V": "off"}]


def test_was_is_the_latest_assignment_strictly_before_t(engine):
    """was(Fl, Val, T1, T): assigned Val at T1, the latest time before T it was assigned."""
    assert engine.query("was(light, V, T1, 5)") == [{"V": "on", "T1": 2}]
    assert engine.query("was(light, V, T1, 6)") == [{"V": "off", "T1": 5}]
    assert engine.query("was(light, on, 2, 5)") == [{}]
    assert engine.query("was(light, on, 1, 5)") == []


def test_was_at_the_first_assignment_fails(engine):
    """Nothing was assigned before the first assignment, so was fails at and before it."""
    assert engine.query("was(light, V, T1, 2)") == []
    assert engine.query("was(light, V, T1, 1)") == []
    assert engine.query("was(light, V, T1, 3)") == [{"V": "on", "T1": 2}]


def test_a_fluent_never_assigned_has_no_value(engine):
    """val, was and assign all fail for a fluent that was never assigned."""
    assert engine.query("val(temp, V, 9)") == []
    assert engine.query("was(temp, V, T1, 9)") == []
    assert engine.query("assign(temp, V, T)") == []
    assert engine.fluents.latest("temp") is None
    assert engine.query("val(light, V, 1)") == []


def test_two_assignments_at_one_tick_both_hold(engine):
    """Different values assigned at the same tick are both values, in order; a repeat is stored once."""
    assert engine.query("val(light, V, 7)") == [{"V": "dim"}, {"V": "bright"}]
    assert engine.query("was(light, V, T1, 8)") == [{"V": "dim", "T1": 7}, {"V": "bright", "T1": 7}]
    assert engine.fluents.assigned("light", 7) == ["dim", "bright"]


def test_assign_as_a_goal_reads_the_history(engine):
    """assign(Fl, Val, T) holds for each stored assignment, with T bound or not."""
    assert engine.query("assign(light, V, 5)") == [{"V": "off"}]
    assert [a["T"] for a in engine.query("assign(light, V, T)")] == [2, 5, 7, 7]


def test_latest_value_and_history(engine):
    """The store gives the latest value directly and the whole history on request."""
    assert engine.fluents.latest("light") == "bright"
    assert engine.fluents.latest_time("light") == 7
    assert engine.fluents.assignments("light") == [(2, "on"), (5, "off"), (7, "dim"), (7, "bright")]
    assert engine.fluents.was("light", 7) == (5, ["off"])


def test_rules_see_the_same_fluents(engine):
    """Rules calling val and was get the same answers as the queries."""
    assert engine.query("lamp(V, 6)") == [{"V": "off"}]
    assert engine.query("before(V, T1, 6)") == [{"V": "off", "T1": 5}]
