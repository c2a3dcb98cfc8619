"""The batched engine: thousands of delivery robots stepped at once by a compiled kernel.

It needs the ``fast`` extra (numpy and numba)::

    from situated.batch import Batch
    from situated.delivery.scenario import load_scenario

    world = load_scenario("default").world
    batch = Batch.replicate(world, ["o109", "storage", "o109", "o103"], 4096)
    events = batch.run_until_done()

See ``docs/batch.md``. :mod:`situated.batch.worlds` (generated worlds) needs
neither numpy nor numba, so the engine is imported only when first used.
:mod:`situated.batch.envs` steps many Gymnasium sub-environments (``situated.gym``'s vector env).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ._engine import COMMANDS as COMMANDS
    from ._engine import Batch as Batch
    from ._engine import Event as Event
    from ._engine import EventKind as EventKind
    from ._engine import Events as Events
    from ._engine import Outcome as Outcome
    from ._engine import RobotSpec as RobotSpec
    from ._engine import TieKind as TieKind

__all__ = ["COMMANDS", "Batch", "Event", "EventKind", "Events", "Outcome", "RobotSpec", "TieKind"]


def __getattr__(name: str) -> object:
    """Import the engine (numpy, numba) on first use, naming the extra if they are missing."""
    if name not in __all__:
        raise AttributeError(name)
    try:
        from . import _engine
    except ModuleNotFoundError as err:  # pragma: no cover - depends on the installation
        from situated.errors import SituatedError

        raise SituatedError(f"situated.batch needs {err.name}: pip install 'situated[fast]'") from None
    return getattr(_engine, name)
