"""A native ``gymnasium.vector.VectorEnv`` of :class:`DeliveryEnv`, stepped by the batched engine's kernel."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from situated.batch import _kernel as k
from situated.batch._engine import wall_index
from situated.delivery import BodyConfig
from situated.errors import SituatedError
from situated.world import World

from ._env import ARRIVE_REWARD, CRASH_REWARD, PROGRESS_REWARD, TICK_REWARD, observation_space, resolve_world

__all__ = ["DeliveryVectorEnv"]

F32 = npt.NDArray[np.float32]


class DeliveryVectorEnv(gym.vector.VectorEnv[F32, npt.NDArray[np.int64], npt.NDArray[Any]]):
    """``num_envs`` copies of ``DeliveryEnv(world)`` in one world, as arrays, stepped in one compiled call.

    Observations, actions, rewards, termination and truncation are those of
    :class:`DeliveryEnv` with a fixed world (start at its start pose, a random
    goal among its locations). Sub-environments that end are reset at their
    next step (Gymnasium's ``NEXT_STEP`` autoreset): that step returns the new
    episode's first observation with reward 0.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012 - Gymnasium's shape

    def __init__(  # noqa: PLR0913 - plain numbers and arrays, as in situated.geometry
        self,
        num_envs: int,
        world: World | str = "default",
        *,
        max_steps: int = 500,
        body: BodyConfig | None = None,
        arrive_within: float = 3.0,
        render_mode: str | None = None,
    ) -> None:
        """``num_envs`` robots in ``world`` (a World, a shipped name or a file)."""
        resolved = resolve_world(world)
        if resolved is None or not resolved.locations:
            raise SituatedError("DeliveryVectorEnv needs a world with at least one location")
        self.world = resolved
        self.num_envs = num_envs
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.arrive_within = arrive_within
        cfg = body if body is not None else BodyConfig()
        self._cfg = np.array([cfg.speed, cfg.turn, cfg.whisker_angle, cfg.whisker_length])
        grid, self._cell_start, walls = wall_index(resolved, max(cfg.speed, cfg.whisker_length))
        self._gf = np.array([grid[:3]])
        self._gi = np.array([(*grid[3:], 0)], dtype=np.int64)
        self._walls = walls if walls.shape[0] else np.zeros((1, k.N_WALL))
        names = sorted(resolved.locations)
        self._goals = np.array([[resolved.locations[n].x, resolved.locations[n].y] for n in names])
        self.single_observation_space = observation_space()
        self.single_action_space = spaces.Discrete(3)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._pose = np.zeros((num_envs, 3))
        self._crashed = np.zeros(num_envs, dtype=np.bool_)
        self._whisker = np.zeros(num_envs, dtype=np.bool_)
        self._goal = np.zeros((num_envs, 2))
        self._dist = np.zeros(num_envs)
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._restart = np.zeros(num_envs, dtype=np.bool_)

    def _start(self, which: npt.NDArray[np.bool_]) -> None:
        s = self.world.start
        self._pose[which] = (s.x, s.y, s.heading)
        self._crashed[which] = False
        self._steps[which] = 0
        picks = self.np_random.integers(len(self._goals), size=int(which.sum()))
        self._goal[which] = self._goals[picks]

    def _sense_only(self) -> None:
        stand = np.full(self.num_envs, -1, dtype=np.int64)
        k.step_bodies(
            stand,
            self._pose,
            self._crashed,
            self._whisker,
            self._cfg,
            self._gf,
            self._gi,
            self._cell_start,
            self._walls,
        )

    def _observe(self) -> tuple[F32, npt.NDArray[np.float64]]:
        dx = self._goal[:, 0] - self._pose[:, 0]
        dy = self._goal[:, 1] - self._pose[:, 1]
        dist = np.hypot(dx, dy)
        bearing = np.degrees(np.arctan2(dy, dx))
        rel = (bearing - self._pose[:, 2] + 540.0) % 360.0 - 180.0
        obs = np.column_stack([self._whisker, self._pose, rel, dist]).astype(np.float32)
        return obs, dist

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[F32, dict[str, Any]]:
        """Start every sub-environment; the same seed draws the same goals."""
        super().reset(seed=seed, options=options)
        self._start(np.ones(self.num_envs, dtype=np.bool_))
        self._restart[:] = False
        self._sense_only()
        obs, self._dist = self._observe()
        return obs, {}

    def step(
        self, actions: npt.NDArray[np.int64]
    ) -> tuple[F32, npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any], dict[str, Any]]:
        """Steer every robot one tick (restarting those that ended at the previous step)."""
        acts = np.asarray(actions, dtype=np.int64).copy()
        restart = self._restart
        if restart.any():
            self._start(restart)
            acts[restart] = -1
        k.step_bodies(
            acts,
            self._pose,
            self._crashed,
            self._whisker,
            self._cfg,
            self._gf,
            self._gi,
            self._cell_start,
            self._walls,
        )
        self._steps[~restart] += 1
        obs, dist = self._observe()
        arrived = (dist < self.arrive_within) & ~restart
        crashed = self._crashed & ~restart
        reward = TICK_REWARD + PROGRESS_REWARD * (self._dist - dist)
        reward += ARRIVE_REWARD * arrived + CRASH_REWARD * crashed
        reward[restart] = 0.0
        self._dist = dist
        terminated = arrived | crashed
        truncated = (self._steps >= self.max_steps) & ~restart & ~terminated
        self._restart = terminated | truncated
        return obs, reward, terminated, truncated, {}
