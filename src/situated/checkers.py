"""Public checkers for bodies, layers and controllers, in the spirit of Gymnasium's ``check_env``.

Run them on anything you write before you trust a simulation with it; the
test suite runs them on everything situated ships.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from situated.body import Body
from situated.causality import check_causality
from situated.controller import Controller, transduce
from situated.errors import SituatedError
from situated.layer import Layer, LayerPercept
from situated.runner import Runner
from situated.trace import Trace

__all__ = ["CheckError", "check_body", "check_controller", "check_hierarchy", "check_layer"]

P = TypeVar("P")
C = TypeVar("C")


class CheckError(SituatedError):
    """A body, layer or controller broke a rule the framework relies on."""


def _fail(who: object, message: str) -> CheckError:
    return CheckError(f"{who!r}: {message}")


def check_body(make_body: Callable[[], Body[Any, C]], commands: Sequence[C], ticks: int = 60) -> None:
    """Check a body: sensing has no side effects, acting is deterministic, reset restores the start.

    ``make_body`` builds a fresh body each call; ``commands`` are cycled through for ``ticks``.
    """
    body = make_body()
    if not isinstance(body, Body):
        raise _fail(body, "is not a situated.Body")
    if not commands:
        raise CheckError("check_body needs at least one command to try")
    script = [commands[i % len(commands)] for i in range(ticks)]

    def percepts(b: Body[Any, C]) -> list[object]:
        seen = []
        for c in script:
            first = b.sense()
            if b.sense() != first:
                raise _fail(
                    b,
                    "sensing twice in a row gave different percepts; sense() must not change anything",
                )
            seen.append(first)
            b.act(c)
        return seen

    a = percepts(body)
    if percepts(make_body()) != a:
        raise _fail(
            body,
            "two fresh bodies given the same commands sensed differently; a body must be deterministic",
        )
    body.reset()
    if body.sense() != a[0]:
        raise _fail(body, "reset() did not return the body to its first percept")
    merged = body.merge(a[0], a[-1])
    if type(merged) is not type(a[-1]):
        raise _fail(body, f"merge() returned a {type(merged).__name__}, not a percept")


def check_controller(
    controller: Controller[Any, P, Any], percepts: Trace[P], alternatives: Sequence[P] = ()
) -> None:
    """Check a controller: deterministic, and causal on ``percepts`` with the given alternative percepts."""
    if transduce(controller, percepts) != transduce(controller, percepts):
        raise _fail(controller, "gave different commands for the same percept trace")
    check_causality(controller, percepts, alternatives)


def check_layer(
    layer: Layer[Any, Any, Any, Any, Any],
    percepts: Sequence[Any],
    commands: Sequence[Any],
) -> None:
    """Check a layer on sample percepts from below and commands from above.

    Its period is a positive whole number; ``perceive``, ``command`` and
    ``transition`` are deterministic and leave the state they are given
    untouched; ``step`` agrees with ``command`` and ``transition``; and the
    layer, read as a controller, is causal.

    A layer whose belief state is a store that grows in place (it sets
    ``mutable_state = True``, as rule layers do) is checked by behaviour
    instead: two fresh states given the same percepts and commands must
    produce the same outputs, tick by tick.
    """
    if not isinstance(layer, Layer):
        raise _fail(layer, "is not a situated.Layer")
    if isinstance(layer.period, bool) or not isinstance(layer.period, int) or layer.period < 1:
        raise _fail(layer, f"period must be a positive whole number of ticks, got {layer.period!r}")
    if not percepts or not commands:
        raise CheckError("check_layer needs at least one percept and one command to try")
    ticks = max(len(percepts), len(commands)) * 2
    script = [(percepts[k % len(percepts)], commands[k % len(commands)]) for k in range(ticks)]
    alternatives = [LayerPercept(p, c) for p in percepts[:3] for c in commands[:3]]
    trace = Trace([LayerPercept(p, c) for p, c in script])
    if layer.mutable_state:
        _check_growing_layer(layer, script)
        check_causality(layer.as_controller(), trace, alternatives)
        return
    if layer.initial_state() != layer.initial_state():
        raise _fail(layer, "initial_state() is not deterministic")
    state = layer.initial_state()
    for p, c in script:
        before = copy.deepcopy(state)
        up = layer.perceive(state, p)
        down = layer.command(state, p, c)
        nxt = layer.transition(state, p, c)
        if state != before:
            raise _fail(layer, "changed the state it was given; return a new state from transition() instead")
        if layer.perceive(state, p) != up or layer.command(state, p, c) != down:
            raise _fail(layer, "perceive() or command() is not deterministic")
        if layer.step(state, p, c) != (down, nxt):
            raise _fail(layer, "step() disagrees with command() and transition()")
        _check_merge(layer, up)
        state = nxt
    check_causality(layer.as_controller(), trace, alternatives)


def _check_merge(layer: Layer[Any, Any, Any, Any, Any], up: object) -> None:
    merged = layer.merge(up, up)
    if type(merged) is not type(up):
        raise _fail(layer, f"merge() returned a {type(merged).__name__}, not a percept")


def _check_growing_layer(layer: Layer[Any, Any, Any, Any, Any], script: Sequence[tuple[Any, Any]]) -> None:
    def outputs(use_step: bool) -> list[tuple[object, object]]:
        state = layer.initial_state()
        seen = []
        for p, c in script:
            up = layer.perceive(state, p)
            if use_step:
                down, state = layer.step(state, p, c)
            else:
                down = layer.command(state, p, c)
                state = layer.transition(state, p, c)
            _check_merge(layer, up)
            seen.append((up, down))
        return seen

    first = outputs(use_step=True)
    if outputs(use_step=True) != first:
        raise _fail(layer, "two fresh states given the same percepts and commands behaved differently")
    if outputs(use_step=False) != first:
        raise _fail(layer, "step() disagrees with command() and transition()")


def check_hierarchy(top: Layer[Any, Any, Any, Any, Any] | Body[Any, Any]) -> None:
    """Check a stack: a body at the bottom, and each layer's period a multiple of the one below."""
    try:
        Runner(top, record=False)
    except (TypeError, ValueError) as err:
        raise CheckError(str(err)) from None
