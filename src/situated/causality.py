"""Checking that a transduction is causal: commands up to t depend only on percepts up to t."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from situated.controller import Controller, transduce
from situated.errors import SituatedError
from situated.trace import Trace

__all__ = ["CausalityError", "CausalityViolation", "check_causality", "suffix_variants"]

P = TypeVar("P")
C = TypeVar("C")


@dataclass(frozen=True, slots=True)
class CausalityViolation:
    """Changing percepts after ``changed_after`` changed the command at ``tick``."""

    changed_after: int
    tick: int
    original: object
    changed: object


class CausalityError(SituatedError):
    """A transduction's commands depended on future percepts."""

    def __init__(self, violation: CausalityViolation) -> None:
        """Describe ``violation`` in one line."""
        v = violation
        super().__init__(
            f"not causal: changing percepts after tick {v.changed_after} changed the command"
            f" at tick {v.tick} from {v.original!r} to {v.changed!r}"
        )
        self.violation = violation


def suffix_variants(percepts: Trace[P], alternatives: Sequence[P]) -> Iterator[tuple[int, Trace[P]]]:
    """For every tick t and alternative a, the trace with every percept after t replaced by a.

    Also yields, for every t, the trace whose suffix after t is reversed, so a
    transduction that peeks at a later percept is caught even when the
    alternatives happen to equal it.
    """
    values = percepts.data
    for k, t in enumerate(percepts.ticks):
        head = values[: k + 1]
        rest = len(values) - k - 1
        if rest == 0:
            continue
        for a in alternatives:
            yield t, Trace([*head, *([a] * rest)], start=percepts.start, period=percepts.period)
        yield (
            t,
            Trace([*head, *reversed(values[k + 1 :])], start=percepts.start, period=percepts.period),
        )


def _as_transduction(
    subject: Controller[Any, P, C] | Callable[[Trace[P]], Trace[C]],
) -> Callable[[Trace[P]], Trace[C]]:
    if isinstance(subject, Controller):
        controller: Controller[Any, P, C] = subject
        return lambda trace: transduce(controller, trace)
    return subject


def check_causality(
    subject: Controller[Any, P, C] | Callable[[Trace[P]], Trace[C]],
    percepts: Trace[P],
    alternatives: Sequence[P] = (),
    variants: Iterable[tuple[int, Trace[P]]] | None = None,
) -> None:
    """Raise :class:`CausalityError` if changing percepts after some t changes a command up to t.

    ``subject`` is a controller or any function from percept traces to command
    traces. ``variants`` are pairs (t, trace) where ``trace`` agrees with
    ``percepts`` up to t; by default they are :func:`suffix_variants`.
    """
    run = _as_transduction(subject)
    base = run(percepts)
    pairs = suffix_variants(percepts, alternatives) if variants is None else variants
    for t, variant in pairs:
        changed = run(variant)
        for tick in percepts.ticks:
            if tick > t:
                break
            if base[tick] != changed[tick]:
                raise CausalityError(CausalityViolation(t, tick, base[tick], changed[tick]))
