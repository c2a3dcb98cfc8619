"""What a vector of Gymnasium sub-environments needs of the batched engine: its public surface for them.

:class:`situated.gym.DeliveryVectorEnv` steps all its sub-environments in
one compiled call through these (``from situated.batch import envs``: a plain
import, so a missing numba is a ``ModuleNotFoundError`` the caller can name):

- :func:`wall_index` indexes a world's walls for a body's moves and whiskers;
- :func:`vector_table` holds the body's numbers as the kernel reads them;
- :func:`start_envs` restarts the flagged sub-environments, and
  :func:`step_envs`, :func:`step_envs_parallel` and :func:`step_envs_started`
  step them (the arrays are described in :mod:`situated.batch._kernel`);
- :class:`Timeline` keeps a scripted world's walls and goals at every tick,
  for sub-environments each at its own tick;
- :func:`prefer_workqueue` picks numba's threading layer before the first
  parallel step, unless something else chose one.

The kernel and the wall index's internals stay private to :mod:`situated.batch`.
"""

from __future__ import annotations

from ._engine import wall_index
from ._kernel import (
    N_WALL,
    prefer_workqueue,
    start_envs,
    step_envs,
    step_envs_parallel,
    step_envs_started,
    vector_table,
)
from ._timeline import Timeline

__all__ = [
    "N_WALL",
    "Timeline",
    "prefer_workqueue",
    "start_envs",
    "step_envs",
    "step_envs_parallel",
    "step_envs_started",
    "vector_table",
    "wall_index",
]
