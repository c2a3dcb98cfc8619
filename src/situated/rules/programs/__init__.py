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

import hashlib
import importlib.util
import os
import pickle
import tempfile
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


def _cache_dir() -> Path:
    """Where parsed programs are kept: ``$SITUATED_CACHE_DIR``, else the user's cache directory."""
    given = os.environ.get("SITUATED_CACHE_DIR")
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "situated" / "rules"


def load_shipped(names: Sequence[str]) -> Program:
    """The shipped programs ``names`` read as one program, as :func:`~situated.rules.load_program` does.

    Parsing builds a parser first, which takes longer than anything else a
    short run does; so the parsed program is kept in the user's cache
    directory, under a key made of the files' text and of the parser's own
    source, and read back from there the next time. A cache that cannot be
    read or written is simply not used.
    """
    paths = [program_path(n) for n in names]
    key = hashlib.sha256()
    # What makes a program of text, found without importing the parser (and the library it uses).
    spec = importlib.util.find_spec("situated.rules.parser")
    reader = Path(str(spec.origin if spec is not None else ""))
    for path in (*paths, reader, reader.with_name("terms.py"), reader.with_name("grammar.lark")):
        key.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    cached = _cache_dir() / f"{key.hexdigest()}.pickle"
    try:
        # Written by this function only, in the user's own cache directory.
        program = pickle.loads(cached.read_bytes())  # noqa: S301
        if isinstance(program, Program):
            return program
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError, ValueError):
        pass
    from situated.rules.parser import load_program

    program = load_program(paths)
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        # Whole or not at all: written aside, then renamed into place.
        with tempfile.NamedTemporaryFile(dir=cached.parent, delete=False, suffix=".tmp") as f:
            f.write(pickle.dumps(program))
        Path(f.name).replace(cached)
    except (OSError, pickle.PicklingError, RecursionError):
        pass
    return program
