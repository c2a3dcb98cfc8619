"""The rule programs shipped with situated: the seed's delivery robot, and a whole system.

- ``delivery_middle.pl``: the seed's middle layer ("Code for the middle layer");
- ``delivery_top.pl``: the seed's top layer ("Code for the top layer");
- ``delivery_startup.pl``: the seed's start-up ("Simulation of the Robot");
- ``delivery_missing.pl``: the predicates the seed leaves out;
- ``delivery_give_up.pl`` and ``delivery_report.pl``: situated's extensions (giving up on
  a leg, and what the top layer reports to the runner), marked as not the seed's;
- ``whole_system.pl``: robot and environment in one program, for ``simulate``.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from pathlib import Path

from situated.rules.terms import Program

__all__ = ["PROGRAMS", "load_shipped", "program_path"]

PROGRAMS = (
    "delivery_middle.pl",
    "delivery_top.pl",
    "delivery_startup.pl",
    "delivery_missing.pl",
    "delivery_give_up.pl",
    "delivery_report.pl",
    "whole_system.pl",
)


def program_path(name: str) -> Path:
    """The path of a shipped program, e.g. ``program_path("delivery_middle.pl")``."""
    if name not in PROGRAMS:
        raise ValueError(f"no shipped rule program {name!r}; there are {', '.join(PROGRAMS)}")
    return Path(str(resources.files(__name__).joinpath(name)))


def load_shipped(names: Sequence[str]) -> Program:
    """The shipped programs ``names`` read as one program, as :func:`~situated.rules.load_program` does."""
    from situated.rules.parser import load_program

    return load_program([program_path(n) for n in names])
