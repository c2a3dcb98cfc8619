"""Rule programs as layers: a rule layer plugs in wherever a Python layer does.

Every run of the layer is one tick T of its program, numbered in base ticks
(a layer with period 5 runs at T = 1, 6, 11, ...):

1. up pass (:meth:`RuleLayer.perceive`): the percept from below enters as
   facts for T, and the outputs sent up are queried;
2. down pass (:meth:`RuleLayer.step`): the command from above enters as
   facts for T, the command sent down is queried, and the assignments for T
   that nobody asked for are derived: the tick becomes history.

What goes in and comes out is translated by a :class:`RuleIO`, which knows
the Python percept and command types on either side.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.layer import Layer
from situated.rules._runtime import same, to_surface
from situated.rules.engine import CompiledProgram, Engine, External
from situated.rules.errors import RuleError
from situated.rules.terms import Program, format_term
from situated.trace import FIRST_TICK

__all__ = ["RuleBelief", "RuleIO", "RuleLayer"]

PB = TypeVar("PB")
CB = TypeVar("CB")
PA = TypeVar("PA")
CA = TypeVar("CA")


class RuleIO(ABC, Generic[PB, CB, PA, CA]):
    """Translates between a layer's Python percepts and commands and its program's facts.

    One is made per engine (see :meth:`RuleLayer.make_io`), so it may compile
    its queries once in ``__init__``.
    """

    def __init__(self, engine: Engine) -> None:
        """Keep the engine; subclasses compile their queries here."""
        self.engine = engine

    @abstractmethod
    def percept_in(self, percept: PB, tick: int) -> None:
        """Enter the percept from below as facts (or input fluent assignments) for ``tick``."""

    @abstractmethod
    def command_in(self, command: CA, tick: int) -> None:
        """Enter the command from above for ``tick``."""

    @abstractmethod
    def percept_out(self, percept: PB, tick: int) -> PA:
        """Query what the layer tells the layer above at ``tick``."""

    @abstractmethod
    def command_out(self, tick: int) -> CB:
        """Query the command sent below at ``tick``."""


@dataclass(eq=False)
class RuleBelief:
    """A rule layer's belief state: its program's fluent history, which only grows.

    ``tick`` is the last tick the layer completed; the history at and before
    it is never rewritten.
    """

    engine: Engine
    io: RuleIO[Any, Any, Any, Any]
    tick: int = 0
    commanded: int = field(default=0, repr=False)
    due: int = field(default=FIRST_TICK, repr=False)  # the tick the layer runs next
    period: int = field(default=1, repr=False)  # the layer's, read here quickly
    # Each fluent's name and the text of its latest value, with that value: a plan of thousands of
    # entries is written out again only when it changes, not at every tick a trace or a panel reads it.
    _texts: dict[Any, tuple[object, str, str]] = field(default_factory=dict, repr=False)

    def describe(self) -> dict[str, str]:
        """The latest value of every fluent, for viewers."""
        texts = self._texts
        out: dict[str, str] = {}
        for key, history in self.engine.fluents.table().items():
            value = history.lv[-1]
            known = texts.get(key)
            if known is None or known[0] is not value:  # a term is never changed in place
                if known is not None and same(known[0], value):  # assigned again, the same
                    known = (value, known[1], known[2])
                else:
                    # As the rule language writes terms (SWI-Prolog's way), e.g. [goto(o109),goto(o103)].
                    known = (value, format_term(to_surface(key)), format_term(to_surface(value)))
                texts[key] = known
            out[known[1]] = known[2]
        return out


class RuleLayer(Layer[RuleBelief, PB, CB, PA, CA]):
    """A layer whose controller is a rule program; subclasses give :meth:`make_io`."""

    #: The belief state is a store that grows in place (see :class:`RuleBelief`),
    #: so the checkers compare behaviour rather than states.
    mutable_state = True

    def __init__(
        self,
        below: VirtualBody[PB, CB],
        program: Program | CompiledProgram,
        *,
        externals: Mapping[str, External] | None = None,
        period: int = 1,
        name: str | None = None,
    ) -> None:
        """Run ``program`` as a layer on ``below``; ``externals`` supply Python predicates.

        The program is checked and compiled once, here; every reset builds a fresh engine from it.
        """
        try:
            self.compiled = (
                program if isinstance(program, CompiledProgram) else CompiledProgram(program, externals)
            )
        except RuleError as err:
            raise SituatedError(str(err)) from None
        self.program = self.compiled.program
        super().__init__(below, period=period, name=name)

    @abstractmethod
    def make_io(self, engine: Engine) -> RuleIO[PB, CB, PA, CA]:
        """The translator for a fresh engine."""

    def initial_state(self) -> RuleBelief:
        """A fresh engine: the program's time-0 assignments, nothing else."""
        try:
            engine = Engine(self.compiled)
            return RuleBelief(engine, self.make_io(engine), period=self.period)
        except RuleError as err:
            raise SituatedError(str(err)) from None

    def _enter(self, belief: RuleBelief, percept: PB) -> int:
        """Start this run's tick with the percept from below, once; the tick."""
        t = belief.due
        if belief.engine.tick < t:
            belief.engine.begin_tick(t)
            belief.io.percept_in(percept, t)
        return t

    def perceive(self, state: RuleBelief, percept: PB) -> PA:
        """Enter the percept for this tick and query what is sent up."""
        t = state.due
        try:
            engine = state.engine
            if engine.tick < t:  # _enter, written out: the runner's hot path
                engine.begin_tick(t)
                state.io.percept_in(percept, t)
            out: PA = state.io.percept_out(percept, t)
        except RuleError as err:
            raise SituatedError(str(err)) from None
        return out

    def command(self, state: RuleBelief, percept: PB, command: CA) -> CB:
        """Enter the command from above, then query the command sent down."""
        try:
            t = self._enter(state, percept)
            if state.commanded < t:
                state.io.command_in(command, t)
                state.commanded = t
            out: CB = state.io.command_out(t)
        except RuleError as err:
            raise SituatedError(str(err)) from None
        return out

    def transition(self, state: RuleBelief, percept: PB, command: CA) -> RuleBelief:
        """Derive what nobody asked for at this tick; the belief is the same, grown store."""
        try:
            t = self._enter(state, percept)
            if state.commanded < t:
                state.io.command_in(command, t)
                state.commanded = t
            state.engine.derive()
        except RuleError as err:
            raise SituatedError(str(err)) from None
        state.tick = t
        state.due = t + state.period
        return state

    def step(self, state: RuleBelief, percept: PB, command: CA) -> tuple[CB, RuleBelief]:
        """Both at once: the command down, then the tick becomes history (the runner's hot path)."""
        t = state.due
        try:
            engine, io = state.engine, state.io
            if engine.tick < t:  # _enter, written out: the runner's hot path
                engine.begin_tick(t)
                io.percept_in(percept, t)
            if state.commanded < t:
                io.command_in(command, t)
                state.commanded = t
            out: CB = io.command_out(t)
            engine.derive()
        except RuleError as err:
            raise SituatedError(str(err)) from None
        state.tick = t
        state.due = t + state.period
        return out, state
