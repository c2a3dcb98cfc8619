"""Pickling and copying the values the mypyc build compiles: rebuilt through ``__init__``.

Python restores a pickled or copied object by making an empty one and setting
its attributes. A compiled frozen dataclass refuses that (its ``__setattr__``
raises ``FrozenInstanceError``), and a compiled class has no ``__dict__`` to
fill. Registering a reducer with :mod:`copyreg` (the standard library's hook
for this, which ``pickle``, ``copy`` and cloudpickle all consult) rebuilds
each value by calling its class with its fields instead, for every compiled
value class at once. Run from source the classes would not need it; the
reducer gives the same values either way.
"""

from __future__ import annotations

import copyreg
import dataclasses
from collections.abc import Callable
from typing import Any

__all__ = ["rebuilt_by_init"]


def _reducer(names: tuple[str, ...]) -> Callable[[Any], tuple[Any, ...]]:
    def reduce(value: Any) -> tuple[Any, ...]:
        return (type(value), tuple(getattr(value, name) for name in names))

    return reduce


def rebuilt_by_init(cls: type, *names: str) -> None:
    """Pickle and copy ``cls`` as ``cls(*(value.name for name in names))``.

    ``names`` defaults to a dataclass's fields, in order.
    """
    if not names:
        names = tuple(f.name for f in dataclasses.fields(cls))
    copyreg.pickle(cls, _reducer(names))
