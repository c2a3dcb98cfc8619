"""Many Gymnasium sub-environments of one world, stepped by the batched engine's kernel.

This is the surface :class:`situated.gym.DeliveryVectorEnv` steps through
(``from situated.batch.envs import EnvWorld``: a plain import, so a missing
numba is a ``ModuleNotFoundError`` the caller can name); the kernel and the
wall index stay private to :mod:`situated.batch`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from situated.delivery import BodyConfig
from situated.world import World

from . import _kernel as k
from ._engine import wall_index

__all__ = ["EnvWorld"]

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]
F32 = npt.NDArray[np.float32]


@dataclass(frozen=True, eq=False)
class EnvWorld:
    """One world and body as the kernel's sub-environment step reads them: the wall index and body vectors."""

    table: F64
    grid_floats: F64
    grid_ints: I64
    cells: I64
    walls: F64

    @classmethod
    def of(cls, world: World, body: BodyConfig) -> EnvWorld:
        """``world``'s walls indexed for ``body``'s moves and whiskers."""
        grid, cells, walls = wall_index(world, body.speed, body.whisker_length)
        return cls(
            table=k.vector_table(np.array([[body.speed, body.whisker_angle, body.whisker_length]])),
            grid_floats=np.array([grid[:3]]),
            grid_ints=np.array([(*grid[3:], 0)], dtype=np.int64),
            cells=cells,
            # The kernel indexes the first wall row even in a world without walls.
            walls=walls if walls.shape[0] else np.zeros((1, k.N_WALL)),
        )

    def step(
        self,
        envs: tuple[I64, B, F64, I64, F64, F64, F64],
        out: tuple[F32, F64, B, B],
        restart_from: tuple[F64, F64, I64, int],
        *,
        parallel: bool,
    ) -> int:
        """Restart the flagged sub-environments, then step them all once; returns the first pick not taken.

        ``envs`` is (actions, restart, pose, state, goal, dist, cfg), ``out``
        is (obs, reward, terminated, truncated), ``restart_from`` is (goals,
        start, picks, at), all as :func:`situated.batch._kernel.step_envs`
        describes them. With ``parallel``, the step is shared between threads.
        """
        restart, pose, state, goal = envs[1:5]
        index = (self.table, self.grid_floats, self.grid_ints, self.cells, self.walls)
        if parallel:
            at = k.start_envs(restart, pose, state, goal, *restart_from)
            k.prefer_workqueue()
            k.step_envs_parallel(*envs, *index, *out)
            return int(at)
        return int(k.step_envs(*envs, *index, *out, *restart_from))
