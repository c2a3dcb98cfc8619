"""Bodies: what a controller perceives through and acts on."""

from __future__ import annotations

from abc import abstractmethod
from typing import Any, Generic, TypeVar

from mypy_extensions import mypyc_attr

__all__ = ["Body", "VirtualBody", "name_of", "period_of", "set_name_and_period"]

P = TypeVar("P")
C = TypeVar("C")


@mypyc_attr(allow_interpreted_subclasses=True)
class VirtualBody(Generic[P, C]):
    """Anything a controller can sit on: a real body, or a layer seen from above.

    It gives percepts of type ``P`` and takes commands of type ``C``.
    """

    #: Shown in reprs and used to name trace columns.
    name: str = "body"
    #: Base ticks between two runs; a real body runs every tick.
    period: int = 1

    def merge(self, earlier: P, later: P) -> P:
        """Combine two percepts the layer above has not seen yet into one.

        The default keeps the later one. Override it when a percept carries
        events, such as "arrived", that must reach a slower layer: an event
        is kept until the layer above has seen it.
        """
        del earlier
        return later

    @property
    def body(self) -> Body[object, object]:
        """The real body at the bottom of the stack."""
        raise NotImplementedError


@mypyc_attr(allow_interpreted_subclasses=True)
class Body(VirtualBody[P, C]):
    """A robot's body: sensors give percepts, actuators take commands.

    Reactions nothing controls, such as a crash, happen inside :meth:`act`.
    """

    @abstractmethod
    def sense(self) -> P:
        """What the sensors report now. Sensing does not change the body or the world."""

    @abstractmethod
    def act(self, command: C) -> None:
        """Carry out ``command`` for one tick, including any uncontrolled reaction."""

    def reset(self) -> None:
        """Put the body back where it started. The default does nothing."""

    @property
    def body(self) -> Body[object, object]:
        """A body is its own bottom."""
        return self  # type: ignore[return-value]

    def __repr__(self) -> str:
        """Its name, in the nesting style of the layers above it."""
        return f"<{name_of(self)}>"


# When this module is compiled (see docs/speed.md), compiled code reads and
# writes an attribute of these classes in the instance's C struct. A Python
# subclass that sets ``name = "..."`` in its class body changes what Python's
# attribute lookup finds, not the struct, and a value compiled code then writes
# reaches only the struct. So names and periods are read and written through
# Python's attribute protocol, here and only here, which is right either way:
# these three functions are the one place the build shapes the core's code.


def name_of(level: VirtualBody[Any, Any]) -> str:
    """The level's ``name``, as Python's attribute lookup finds it."""
    name: str = getattr(level, "name")  # noqa: B009 - see the note above
    return name


def period_of(level: VirtualBody[Any, Any]) -> int:
    """The level's ``period``, as Python's attribute lookup finds it."""
    period: int = getattr(level, "period")  # noqa: B009 - see the note above
    return period


def set_name_and_period(level: VirtualBody[Any, Any], name: str, period: int) -> None:
    """Give the level its ``name`` and ``period`` where both compiled code and Python's lookup find them."""
    level.name = name
    level.period = period
    setattr(level, "name", name)  # noqa: B010 - see the note above
    setattr(level, "period", period)  # noqa: B010
