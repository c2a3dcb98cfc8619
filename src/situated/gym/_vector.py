"""A native ``gymnasium.vector.VectorEnv`` of :class:`DeliveryEnv`, stepped by the batched engine's kernel."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from situated.batch import envs as k
from situated.batch.envs import wall_index
from situated.delivery import BodyConfig
from situated.errors import SituatedError
from situated.world import World
from situated.world_script import WorldScript

from ._env import (
    ARRIVE_REWARD,
    CRASH_REWARD,
    PROGRESS_REWARD,
    TICK_REWARD,
    observation_space,
    resolve_scenario,
)
from ._render import bounds_of, draw

__all__ = ["DeliveryVectorEnv"]

F32 = npt.NDArray[np.float32]

PARALLEL_ENVS = 32768
"""From this many sub-environments a step is shared between threads.

Waking the second thread costs about 50 us here, a serial step of 1,024
sub-environments about 80 us, and a thread that waits for a straggler loses
what the split saved: measured alternately, the parallel kernel was slower at
1,024 and at 8,192 sub-environments.
"""
PICK_BLOCK = 65536
"""Goal picks drawn from the generator at a time."""


class DeliveryVectorEnv(gym.vector.VectorEnv[F32, npt.NDArray[np.int64], npt.NDArray[Any]]):
    """``num_envs`` copies of ``DeliveryEnv(world)`` in one world, as arrays, stepped in one compiled call.

    In a world with ``events:``, each sub-environment's world is the one
    ``DeliveryEnv`` would have at that sub-environment's step (its own clock,
    from its last reset), its goal included.

    Observations, actions, rewards, termination and truncation are those of
    :class:`DeliveryEnv` with a fixed world (start at its start pose, a random
    goal among its locations). Sub-environments that end are reset at their
    next step (Gymnasium's ``NEXT_STEP`` autoreset): that step returns the new
    episode's first observation with reward 0.

    With ``render_mode="rgb_array"``, :meth:`render` returns one frame per
    sub-environment, as ``SyncVectorEnv`` does.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 - Gymnasium's shape
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 30,
    }

    def __init__(  # noqa: PLR0913 - plain numbers and arrays, as in situated.geometry
        self,
        num_envs: int,
        world: World | str = "default",
        *,
        max_steps: int = 500,
        body: BodyConfig | None = None,
        arrive_within: float = 3.0,
        render_mode: str | None = None,
        script: WorldScript | None = None,
    ) -> None:
        """``num_envs`` robots in ``world`` (a World, a shipped name or a file), changed by ``script``.

        ``script`` defaults to a world file's ``events:``.
        """
        resolved, script = resolve_scenario(world, script)
        if resolved is None or not resolved.locations:
            raise SituatedError("DeliveryVectorEnv needs a world with at least one location")
        self.world = resolved
        self.num_envs = num_envs
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.arrive_within = arrive_within
        cfg = body if body is not None else BodyConfig()
        self.body_config = cfg
        self._cfg = np.array(
            [
                cfg.speed,
                cfg.turn,
                cfg.whisker_angle,
                cfg.whisker_length,
                arrive_within,
                max_steps,
                TICK_REWARD,
                PROGRESS_REWARD,
                ARRIVE_REWARD,
                CRASH_REWARD,
            ]
        )
        self._table = k.vector_table(np.array([[cfg.speed, cfg.whisker_angle, cfg.whisker_length]]))
        self._vers = np.zeros((1, 4), dtype=np.int64)
        # A scripted world: each sub-environment is at its own tick, in the world as the script has it
        # then, and the timeline keeps every tick's walls and goals for one compiled call to step them all.
        self._timeline = k.Timeline(resolved, script, cfg.speed, cfg.whisker_length) if script else None
        if self._timeline is not None:
            grid = self._timeline.grid
            self._goals = self._timeline.goals
            self._cells, self._walls = self._timeline.cells, self._timeline.walls  # replaced at each step
        else:
            grid, cells, walls = wall_index(resolved, cfg.speed, cfg.whisker_length)
            self._cells = cells
            self._walls = walls if walls.shape[0] else np.zeros((1, k.N_WALL))
            names = sorted(resolved.locations)
            self._goals = np.array([[resolved.locations[n].x, resolved.locations[n].y] for n in names])
        self._gf = np.array([grid[:3]])
        self._gi = np.array([(*grid[3:], 0)], dtype=np.int64)
        self.single_observation_space = observation_space()
        self.single_action_space = spaces.Discrete(3)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._pose = np.zeros((num_envs, 3))
        self._state = np.zeros((num_envs, 3), dtype=np.int64)  # crashed, whisker on, steps
        self._goal = np.zeros((num_envs, 2))
        self._dist = np.zeros(num_envs)
        self._restart = np.zeros(num_envs, dtype=np.bool_)
        self._goal_of = np.zeros(num_envs, dtype=np.int64)  # in a scripted world: each goal's index
        self._picks = np.zeros(0, dtype=np.int64)  # goal indices drawn ahead (see _step)
        self._pick_at = 0
        self._start_pose = resolved.start
        self._start = np.array([self._start_pose.x, self._start_pose.y, self._start_pose.heading])

    def _step(
        self, actions: npt.NDArray[np.int64]
    ) -> tuple[F32, npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Restart the sub-environments flagged in ``_restart`` (goals from ``np_random``), then step all.

        Goals are drawn ahead in blocks and handed out by the kernel, in
        sub-environment order: drawing and mask-assigning them here at every
        step that ended an episode took longer than the step itself.
        """
        n = self.num_envs
        if self._pick_at + n > self._picks.shape[0]:
            self._picks = self.np_random.integers(len(self._goals), size=max(PICK_BLOCK, n))
            self._pick_at = 0
        if self.world.start is not self._start_pose:  # the world's start pose was set anew
            self._start_pose = self.world.start
            self._start = np.array([self._start_pose.x, self._start_pose.y, self._start_pose.heading])
        # Fresh arrays each step: a caller may keep what a step returned.
        obs = np.empty((n, 6), dtype=np.float32)
        reward = np.empty(n)
        terminated = np.empty(n, dtype=np.bool_)
        truncated = np.empty(n, dtype=np.bool_)
        step_arrays = (
            actions,
            self._restart,
            self._pose,
            self._state,
            self._goal,
            self._dist,
            self._cfg,
            self._table,
            self._gf,
            self._gi,
            self._cells,
            self._walls,
            self._vers,
            obs,
            reward,
            terminated,
            truncated,
        )
        restart_from = (self._goals, self._start, self._picks, self._pick_at)
        if self._timeline is not None:
            self._step_scripted(step_arrays, restart_from)
        elif n >= PARALLEL_ENVS:
            self._pick_at = k.start_envs(self._restart, self._pose, self._state, self._goal, *restart_from)
            k.prefer_workqueue()
            k.step_envs_parallel(*step_arrays)
        else:
            self._pick_at = k.step_envs(*step_arrays, *restart_from)
        return obs, reward, terminated, truncated, {}

    def _step_scripted(self, step_arrays: tuple[Any, ...], restart_from: tuple[Any, ...]) -> None:
        """:meth:`_step` in a scripted world: restarts, goals and walls at each one's tick, the step."""
        timeline = self._timeline
        assert timeline is not None  # noqa: S101 - only called with one
        restarting = self._restart.copy()
        at = self._pick_at
        self._pick_at = k.start_envs(self._restart, self._pose, self._state, self._goal, *restart_from)
        self._goal_of[restarting] = self._picks[at : self._pick_at]
        # A step acts at tick steps + 1 and observes at steps + 2 (a restart observes at tick 1).
        ticks = self._state[:, 2] + 2 - restarting
        timeline.extend(int(ticks.max()))
        if timeline.moving:
            self._goal[:] = timeline.goals_at(ticks, self._goal_of)
        arrays = list(step_arrays)
        arrays[10:13] = (timeline.cells, timeline.walls, timeline.vers)
        k.step_envs_started(*arrays)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[F32, dict[str, Any]]:
        """Start every sub-environment; the same seed draws the same goals."""
        super().reset(seed=seed, options=options)
        self._picks = self._picks[:0]  # draw afresh from the (re)seeded generator
        self._pick_at = 0
        self._restart[:] = True
        obs, *_ = self._step(np.full(self.num_envs, -1, dtype=np.int64))
        return obs, {}

    def step(
        self, actions: npt.NDArray[np.int64]
    ) -> tuple[F32, npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any], dict[str, Any]]:
        """Steer every robot one tick (restarting those that ended at the previous step)."""
        return self._step(np.asarray(actions, dtype=np.int64).reshape(self.num_envs))

    def render(self) -> tuple[npt.NDArray[np.uint8], ...] | None:
        """``rgb_array``: each sub-environment's frame (its robot and goal); otherwise nothing."""
        if self.render_mode != "rgb_array":
            return None
        bounds = bounds_of(self.world)
        wlen, wangle = self.body_config.whisker_length, self.body_config.whisker_angle
        return tuple(
            draw(
                self.world,
                bounds,
                [(float(x), float(y), float(h), bool(on))],
                [(float(gx), float(gy))],
                whisker_length=wlen,
                whisker_angle=wangle,
            )
            for (x, y, h), (_, on, _), (gx, gy) in zip(
                self._pose.tolist(), self._state.tolist(), self._goal.tolist(), strict=True
            )
        )
