"""Layers: controllers that treat the layer below as a virtual body.

Every base tick has two passes (see ``docs/ticks.md``):

1. percepts flow up: each layer that runs tells the one above what it
   perceives, from its own state and the percept from below
   (:meth:`Layer.perceive`);
2. commands flow down: each layer that runs computes its command to the layer
   below and its next state, from its state, the percept from below and the
   command from above (:meth:`Layer.command`, :meth:`Layer.transition`).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

from mypy_extensions import mypyc_attr

from situated.body import Body, VirtualBody, name_of, set_name_and_period
from situated.controller import Controller

__all__ = ["Layer", "LayerController", "LayerPercept", "check_latency"]

S = TypeVar("S")
PB = TypeVar("PB")  # percept from below
CB = TypeVar("CB")  # command to below
PA = TypeVar("PA")  # percept to above
CA = TypeVar("CA")  # command from above


def check_latency(latency: object) -> None:
    """Raise ``ValueError`` unless ``latency`` is a non-negative whole number of ticks."""
    if isinstance(latency, bool) or not isinstance(latency, int) or latency < 0:
        raise ValueError(f"a layer's latency must be a non-negative whole number of ticks, got {latency!r}")


@mypyc_attr(allow_interpreted_subclasses=True)
class Layer(VirtualBody[PA, CA], Generic[S, PB, CB, PA, CA]):
    """A controller in a hierarchy, and a virtual body for the layer above it.

    Subclasses give :meth:`initial_state`, :meth:`perceive`, :meth:`command` and
    :meth:`transition`. They may override :meth:`step` to compute the last two
    together, and :meth:`merge` to keep events for a slower layer above. The
    constructor makes no state: :meth:`reset` does (and a runner, when it is
    built), so a subclass may set its fields before or after ``super().__init__``.

    A layer can take time to decide: its ``latency`` is the number of base
    ticks between the percept it acts on and the moment its command takes
    effect below. Meanwhile the previous effective command holds (at first,
    :meth:`initial_command`), and the commands decided in between queue up.
    """

    #: Base ticks from the percept a command is decided on to the tick the command takes effect.
    latency: int = 0
    #: Subclasses name themselves; a layer without a name is named after its class.
    name = ""
    #: ``True`` for a layer whose belief state is a store that changes in place (a rule layer's):
    #: :func:`~situated.check_layer` then checks it by behaviour instead of comparing states.
    #: A class attribute, so a class that says ``mutable_state = True`` is read as it says.
    mutable_state: ClassVar[bool] = False

    def __init__(
        self,
        below: VirtualBody[PB, CB],
        *,
        period: int = 1,
        latency: int = 0,
        name: str | None = None,
    ) -> None:
        """Stack this layer on ``below``, running every ``period`` ticks, its commands ``latency`` late."""
        if isinstance(period, bool) or not isinstance(period, int) or period < 1:
            raise ValueError(f"a layer's period must be a positive whole number of ticks, got {period!r}")
        check_latency(latency)
        self.below = below
        self.latency = latency
        set_name_and_period(self, name if name is not None else name_of(self) or type(self).__name__, period)
        # No state yet: as in Gymnasium, state is made at reset (reset(), or a Runner built on the
        # hierarchy), not here, so a subclass may set what initial_state() reads after super().__init__.

    #: The current belief state, made by :meth:`reset` (a :class:`~situated.Runner` resets its layers'
    #: states when it is built) and kept up to date by the runner.
    state: S

    @abstractmethod
    def initial_state(self) -> S:
        """The belief state before the first tick."""

    @abstractmethod
    def perceive(self, state: S, percept: PB) -> PA:
        """What this layer tells the layer above, given the percept from below."""

    @abstractmethod
    def command(self, state: S, percept: PB, command: CA) -> CB:
        """χ: the command to the layer below."""

    @abstractmethod
    def transition(self, state: S, percept: PB, command: CA) -> S:
        """σ: the next belief state."""

    def initial_command(self) -> CB | None:
        """What the layer below receives before this layer's first command takes effect.

        It matters only when ``latency`` is above 0; the default is ``None``.
        """
        return None

    def step(self, state: S, percept: PB, command: CA) -> tuple[CB, S]:
        """The command to the layer below and the next state, together."""
        return self.command(state, percept, command), self.transition(state, percept, command)

    def reset(self) -> None:
        """Return this layer and everything below it to their initial states."""
        self.state = self.initial_state()
        below = self.below
        if isinstance(below, Layer | Body):
            below.reset()

    @property
    def body(self) -> Body[object, object]:
        """The real body at the bottom of the stack."""
        return self.below.body

    def as_controller(self) -> LayerController[S, PB, CB, PA, CA]:
        """Read this layer as a plain controller, for the causality checker."""
        return LayerController(self)

    def __repr__(self) -> str:
        """Nested like Gymnasium wrappers: ``<Top<Middle<DeliveryBody>>>``."""
        return f"<{name_of(self)}{self.below!r}>"


# Generic dataclasses cannot be mypyc native classes; these are not on the hot path.
@mypyc_attr(native_class=False)
@dataclass(frozen=True)
class LayerPercept(Generic[PB, CA]):
    """What a layer observes in one tick when seen as a plain controller."""

    below: PB
    above: CA


@mypyc_attr(native_class=False)
@dataclass(frozen=True)
class LayerController(Controller[Any, LayerPercept[PB, CA], tuple[CB, PA]], Generic[S, PB, CB, PA, CA]):
    """A layer read as a controller: its percept is (percept from below, command from above).

    Its command is (command to below, percept to above).
    """

    layer: Layer[S, PB, CB, PA, CA]

    def initial_state(self) -> S:
        """The layer's initial state."""
        return self.layer.initial_state()

    def transition(self, state: S, percept: LayerPercept[PB, CA]) -> S:
        """The layer's σ."""
        return self.layer.transition(state, percept.below, percept.above)

    def command(self, state: S, percept: LayerPercept[PB, CA]) -> tuple[CB, PA]:
        """The layer's χ together with what it perceives."""
        return (
            self.layer.command(state, percept.below, percept.above),
            self.layer.perceive(state, percept.below),
        )
