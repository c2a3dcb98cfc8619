"""Belief states traced by the runner: each layer's state after each of its ticks, kept as a value."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Boundary, Runner
from situated.delivery import delivery_robot, plan_finished
from situated.delivery.rules import rule_robot
from situated.delivery.scenario import load_scenario
from situated.rules.terms import format_term, to_term
from situated.runner import belief_value
from situated.tables import table_columns
from toys import Counter, EventCounter, Threshold


def toy(periods: tuple[int, int], latency: int, **options: Any) -> Runner[Any]:
    """Three levels: the middle every periods[0] ticks; the top slower, its commands latency ticks late."""
    top = EventCounter(Threshold(Counter(), period=periods[0]), period=periods[0] * periods[1])
    top.latency = latency
    return Runner(top, **options)


def stepped_states(runner: Runner[Any], ticks: int) -> list[dict[int, Any]]:
    """Each layer's state after each tick it ran, read off the layers a tick at a time."""
    states: list[dict[int, Any]] = [{} for _ in runner.layers]
    for _ in range(ticks):
        runner.step()
        for i, layer in enumerate(runner.layers):
            if (runner.tick - 1) % layer.period == 0:
                state = layer.state
                states[i][runner.tick] = belief_value(state) if layer.mutable_state else state
    return states


class Collect:
    """A recorder that keeps the belief traces it is handed."""

    def __init__(self) -> None:
        self.chunks: list[tuple[range, tuple[Boundary, ...]]] = []

    def record(self, ticks: range, boundaries: tuple[Boundary, ...], /) -> None:
        self.chunks.append((ticks, boundaries))

    def beliefs(self) -> list[dict[int, Any]]:
        """Each layer's belief states over all chunks, by tick."""
        layers = [i for i, b in enumerate(self.chunks[0][1]) if b.beliefs is not None]
        out: list[dict[int, Any]] = [{} for _ in layers]
        for _, bs in self.chunks:
            for k, i in enumerate(layers):
                trace = bs[i].beliefs
                assert trace is not None
                out[k].update(trace.items())
        return out


periods = st.tuples(st.integers(1, 4), st.integers(1, 3))


@settings(max_examples=40, deadline=None)
@given(periods, st.integers(0, 3), st.integers(0, 80))
def test_belief_traces_are_the_layers_states_after_each_of_their_ticks(ps, latency, ticks):
    """With trace_beliefs, each layer's trace holds its state after each tick it ran, at its own period."""
    runner = toy(ps, latency, trace_beliefs=True)
    want = stepped_states(toy(ps, latency), ticks)
    runner.run(ticks)
    assert [dict(t.items()) for t in runner.beliefs] == want
    assert [t.period for t in runner.beliefs] == [layer.period for layer in runner.layers]
    assert [b.beliefs is None for b in runner.boundaries] == [True, False, False]


@settings(max_examples=40, deadline=None)
@given(periods, st.integers(0, 2), st.integers(1, 30), st.lists(st.integers(0, 90), min_size=1, max_size=4))
def test_recorders_get_every_belief_state_once_and_the_runner_forgets_them(ps, latency, chunk, runs):
    """Handed over in chunks, the belief traces join up to the whole run's; keep=0 holds none after."""
    collect = Collect()
    runner = toy(ps, latency, trace_beliefs=True, keep=0, recorders=[collect], chunk=chunk)
    whole = toy(ps, latency, trace_beliefs=True)
    for n in runs:
        runner.run(n)
        whole.run(n)
        assert all(len(t) == 0 for t in runner.beliefs)
    if collect.chunks:
        assert collect.beliefs() == [dict(t.items()) for t in whole.beliefs]
        for _, bs in collect.chunks:
            assert all(len(b.beliefs or ()) <= chunk for b in bs)


def test_a_runner_traces_no_beliefs_unless_asked():
    """By default no boundary has a belief trace, and the table has no belief column."""
    runner = toy((2, 2), 0)
    runner.run(20)
    assert runner.beliefs == ()
    assert all(b.beliefs is None for b in runner.boundaries)
    assert not [name for name in table_columns(runner.boundaries, runner.tick) if ".belief" in name]
    with pytest.raises(ValueError, match="record=False"):
        toy((1, 1), 0, record=False, trace_beliefs=True)


def test_a_rule_layers_belief_is_kept_as_it_was_at_its_tick():
    """A rule layer's state grows in place; its trace keeps each tick's fluents, unchanged by later ticks."""
    sc = load_scenario("default")
    runner = Runner(rule_robot(sc.world, sc.plan, middle_period=2, top_period=4), trace_beliefs=True)
    want = stepped_states(Runner(rule_robot(sc.world, sc.plan, middle_period=2, top_period=4)), 60)
    runner.run(30, plan_finished)
    early = [dict(t.items()) for t in runner.beliefs]
    runner.run(30, plan_finished)
    got = [dict(t.items()) for t in runner.beliefs]
    assert got == want
    assert [{t: got[i][t] for t in early[i]} for i in range(2)] == early
    middle = got[0]
    assert middle[1] != middle[59]  # the compass fluent turned
    assert all(isinstance(v, dict) and all(isinstance(x, str) for x in v.values()) for v in middle.values())


@pytest.mark.parametrize("controller", ["python", "rules"])
def test_belief_columns_are_the_layers_states(controller):
    """Each belief column holds a layer's state field at its ticks: to_do as names joined by a space."""
    sc = load_scenario("default")
    build = delivery_robot if controller == "python" else rule_robot
    runner = Runner(build(sc.world, sc.plan, middle_period=3, top_period=6), trace_beliefs=True)
    runner.run(500, plan_finished)
    columns = table_columns(runner.boundaries, runner.tick)
    states = stepped_states(Runner(build(sc.world, sc.plan, middle_period=3, top_period=6)), runner.tick)
    middle, top = states
    names = [n for n in columns if ".belief" in n]
    if controller == "python":
        assert names == [
            "middle.belief.goal.x",
            "middle.belief.goal.y",
            "middle.belief.leg_ticks",
            "top.belief.to_do",
            "top.belief.goal",
        ]
    else:
        assert names[:3] == ["middle.belief.compass", "middle.belief.goal_pos", "middle.belief.leg_start"]
        assert "top.belief.to_do" in names
    for row, tick in enumerate(columns["tick"]):
        for name in names:
            level, _, field = name.split(".", 2)
            state = (middle if level == "middle" else top).get(tick)
            if state is None:
                assert columns[name][row] is None, (tick, name)
            elif controller == "rules":
                assert columns[name][row] == state[field], (tick, name)
            elif field == "to_do":
                assert columns[name][row] == " ".join(state.to_do)
            elif field.startswith("goal."):
                assert columns[name][row] == getattr(state.goal, field[5:])
            else:
                assert columns[name][row] == getattr(state, field), (tick, name)


def test_a_rule_layers_description_is_each_fluents_latest_value_at_every_tick():
    """describe(), which writes a fluent's text again only when it changes, gives the store's terms afresh."""
    sc = load_scenario("default")
    runner = Runner(rule_robot(sc.world, sc.plan, top_period=3))
    texts = []
    for _ in range(300):
        runner.step()
        for layer in runner.layers:
            store = layer.state.engine.fluents
            fresh = {format_term(to_term(f)): format_term(to_term(store.latest(f))) for f in store.fluents()}
            assert layer.state.describe() == fresh
            texts.append(fresh)
    assert len({t["to_do"] for t in texts if "to_do" in t}) >= 3  # the plan changed on the way
