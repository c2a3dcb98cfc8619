"""Controllers: a belief state, a state-transition function σ and a command function χ."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Generic, TypeVar

from situated.trace import FIRST_TICK, Trace

__all__ = ["Controller", "FunctionController", "Transduction", "transduce"]

S = TypeVar("S")
P = TypeVar("P")
C = TypeVar("C")

#: A transduction maps a percept trace to a command trace. It is causal when the
#: commands up to tick t depend only on the percepts up to t.
Transduction = Callable[[Trace[P]], Trace[C]]


class Controller(ABC, Generic[S, P, C]):
    """An implementation of a transduction, for discrete time.

    ``s[t+1] = transition(s[t], p[t])`` and ``c[t] = command(s[t], p[t])``,
    starting from ``initial_state()``.
    """

    @abstractmethod
    def initial_state(self) -> S:
        """The belief state before the first percept."""

    @abstractmethod
    def transition(self, state: S, percept: P) -> S:
        """σ: the belief state following ``state`` when ``percept`` is observed."""

    @abstractmethod
    def command(self, state: S, percept: P) -> C:
        """χ: the command issued in ``state`` when ``percept`` is observed."""


@dataclass(frozen=True, slots=True)
class FunctionController(Controller[S, P, C]):
    """A controller built from three plain functions."""

    initial: S
    sigma: Callable[[S, P], S]
    chi: Callable[[S, P], C]

    def initial_state(self) -> S:
        """The given initial state."""
        return self.initial

    def transition(self, state: S, percept: P) -> S:
        """Apply ``sigma``."""
        return self.sigma(state, percept)

    def command(self, state: S, percept: P) -> C:
        """Apply ``chi``."""
        return self.chi(state, percept)


def transduce(controller: Controller[S, P, C], percepts: Mapping[int, P]) -> Trace[C]:
    """Run ``controller`` over a percept trace and return its command trace."""
    ticks = sorted(percepts)
    start = ticks[0] if ticks else FIRST_TICK
    period = ticks[1] - ticks[0] if len(ticks) > 1 else 1
    state = controller.initial_state()
    commands: Trace[C] = Trace(start=start, period=period)
    for t in ticks:
        p = percepts[t]
        commands.append(controller.command(state, p))
        state = controller.transition(state, p)
    return commands
