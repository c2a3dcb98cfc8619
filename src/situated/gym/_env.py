"""``situated/Delivery-v0``: the delivery robot's body as a Gymnasium environment, and its goal variant."""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from situated.delivery import BodyConfig, BodyPercept, MiddleConfig, MiddleLayer, Steer, body_in
from situated.delivery.steering import goal_direction
from situated.geometry import Point
from situated.world import World
from situated.world_script import WorldScript

from ._render import Bounds, Window, bounds_of, draw

__all__ = ["ACTIONS", "DeliveryEnv", "DeliveryGoalEnv", "ended", "observation_space"]

Obs = npt.NDArray[np.float32]

#: The actions of ``Discrete(3)``, by index.
ACTIONS = (Steer.LEFT, Steer.STRAIGHT, Steer.RIGHT)

ARRIVE_REWARD = 10.0
CRASH_REWARD = -10.0
TICK_REWARD = -0.01
PROGRESS_REWARD = 0.1
"""Per unit of distance gained on the goal."""


def observation_space() -> spaces.Box:
    """Whisker (0 or 1), x, y, compass, goal bearing relative to the heading (degrees), goal distance."""
    inf = np.inf
    return spaces.Box(
        low=np.array([0, -inf, -inf, 0, -180, 0], dtype=np.float32),
        high=np.array([1, inf, inf, 360, 180, inf], dtype=np.float32),
        dtype=np.float32,
    )


def observe(p: BodyPercept, goal: Point) -> Obs:
    """The observation for percept ``p`` and ``goal``."""
    return np.array(
        [
            float(p.whisker),
            p.x,
            p.y,
            p.compass,
            goal_direction(p.x, p.y, p.compass, goal),
            math.hypot(goal.x - p.x, goal.y - p.y),
        ],
        dtype=np.float32,
    )


def ended(terminated: bool, steps: int, max_steps: int) -> tuple[bool, bool]:
    """``(terminated, truncated)``: an episode that ends on its last step is terminated, not truncated.

    Gymnasium allows both flags at once; situated sets one, as its vector
    env's kernel does, so a learner never bootstraps from a state that ended.
    """
    return terminated, not terminated and steps >= max_steps


def resolve_world(world: World | str | None) -> World | None:
    """A world object from a shipped name, a file path, or itself; ``None`` stays ``None`` (generated)."""
    return resolve_scenario(world, None)[0]


def resolve_scenario(
    world: World | str | None, script: WorldScript | None
) -> tuple[World | None, WorldScript]:
    """The world, as :func:`resolve_world`, and its events: ``script``, else a world file's own."""
    if world is None or isinstance(world, World):
        return world, script if script is not None else WorldScript()
    from situated.delivery.scenario import load_scenario

    sc = load_scenario(world)
    return sc.world, script if script is not None else sc.script


class DeliveryEnv(gym.Env[Obs, np.int64]):
    """The delivery robot's body, steered by the agent: it learns the middle layer.

    **Observation** (``Box``, float32): whisker on (0 or 1), x, y, compass in
    degrees, the goal's bearing relative to the heading in degrees (the
    middle layer's d, in [-180, 180), positive is to the left) and the goal's
    distance.

    **Action** ``Discrete(3)``: 0 left, 1 straight, 2 right (:data:`ACTIONS`).

    **Reward** per step: -0.01, plus 0.1 per unit of distance gained on the
    goal; +10 on arriving (within ``arrive_within`` of the goal), -10 on crashing.

    **Termination**: arrived or crashed. **Truncation**: after ``max_steps``, unless
    the same step terminates (then it is terminated only).

    ``reset(seed=...)`` draws a generated world (:func:`situated.batch.worlds.random_world`)
    with a random start and goal, or, when ``world`` is given, a random goal
    among its locations from its start pose; the same seed gives the same episode.

    **Rendering**: ``rgb_array`` returns a 256 x 256 RGB image; ``human`` shows
    it in a matplotlib window at every reset and step. On a machine without a
    display matplotlib falls back to its off-screen Agg backend, and ``human``
    then draws into the figure without showing anything (and without waiting).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}  # noqa: RUF012 - Gymnasium's shape

    def __init__(  # noqa: PLR0913 - keyword-only options, as Gymnasium's envs take them
        self,
        world: World | str | None = None,
        *,
        render_mode: str | None = None,
        max_steps: int = 500,
        body: BodyConfig | None = None,
        arrive_within: float = 3.0,
        script: WorldScript | None = None,
    ) -> None:
        """``world`` is a World, a shipped name or file, or ``None`` for a generated world per episode.

        The world changes by ``script`` (by default a world file's ``events:``) as the steps go, each
        event before the observation of its tick; a reset brings the world back to its start.
        """
        self._fixed, self.script = resolve_scenario(world, script)
        self.render_mode = render_mode
        self.max_steps = max_steps
        self.body_config = body if body is not None else BodyConfig()
        self.arrive_within = arrive_within
        self.observation_space = observation_space()  # type: ignore[assignment]
        self.action_space = spaces.Discrete(3)
        self._window: Window | None = None
        self._new_world(self._fixed if self._fixed is not None else _generated(0))

    def _new_world(self, world: World) -> None:
        self.world = world
        self.body = body_in(world, self.body_config, self.script if world is self._fixed else None)
        self.bounds: Bounds = bounds_of(world)
        names = sorted(world.locations)
        self._goal_name = names[0] if names else ""
        self.goal = world.locations[names[0]] if names else Point(world.start.x, world.start.y)

    def _draw_episode(self) -> None:
        rng = self.np_random
        if self._fixed is None:
            self._new_world(_generated(int(rng.integers(2**31))))
        self.body.reset()
        names = sorted(self.world.locations)
        self._goal_name = names[int(rng.integers(len(names)))]
        self.goal = self.world.locations[self._goal_name]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        """Start an episode; the same seed draws the same world and goal."""
        super().reset(seed=seed, options=options)
        self._draw_episode()
        self.steps = 0
        p = self.body.sense()
        self._dist = math.hypot(self.goal.x - p.x, self.goal.y - p.y)
        if self.render_mode == "human":
            self.render()
        return observe(p, self.goal), {"goal": (self.goal.x, self.goal.y)}

    def step(self, action: np.int64) -> tuple[Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        """Steer by ``action`` for one tick."""
        self.body.act(ACTIONS[int(action)])
        self._follow_goal()
        self.steps += 1
        p = self.body.sense()
        obs = observe(p, self.goal)
        dist = float(math.hypot(self.goal.x - p.x, self.goal.y - p.y))
        reward = TICK_REWARD + PROGRESS_REWARD * (self._dist - dist)
        self._dist = dist
        arrived = dist < self.arrive_within
        if arrived:
            reward += ARRIVE_REWARD
        if p.crashed:
            reward += CRASH_REWARD
        if self.render_mode == "human":
            self.render()
        info = {"arrived": arrived, "crashed": p.crashed}
        return obs, reward, *ended(arrived or p.crashed, self.steps, self.max_steps), info

    def _follow_goal(self) -> None:
        """A scripted goal may have moved: the task's goal is the location, wherever it is now."""
        if self.script:
            self.goal = self.world.locations.get(self._goal_name, self.goal)

    def frame(self) -> npt.NDArray[np.uint8]:
        """The current scene as an RGB array."""
        p = self.body.sense()
        cfg = self.body_config
        return draw(
            self.world,
            self.bounds,
            [(p.x, p.y, p.compass, p.whisker)],
            [(self.goal.x, self.goal.y)],
            whisker_length=cfg.whisker_length,
            whisker_angle=cfg.whisker_angle,
        )

    def render(self) -> npt.NDArray[np.uint8] | None:
        """``rgb_array``: return the frame; ``human``: show it in a window."""
        if self.render_mode == "rgb_array":
            return self.frame()
        if self.render_mode == "human":
            if self._window is None:
                self._window = Window("situated/Delivery-v0")
            self._window.show(self.frame(), self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Close the window, if any."""
        if self._window is not None:
            self._window.close()
            self._window = None


def _generated(seed: int) -> World:
    from situated.batch.worlds import random_world

    return random_world(seed)


class DeliveryGoalEnv(DeliveryEnv):
    """The goal variant: the action is a goal position for the middle layer; the agent learns the top layer.

    **Action** ``Box(2)``: a goal position within the world's bounds (the
    same space for the env's life, so ``action_space.seed`` holds across
    resets; generated worlds all share one arena's bounds). Each step
    runs the middle layer and the body for ``ticks_per_action`` ticks (fewer if
    the episode ends), with the seed's semantics.

    **Observation**, **termination** and **truncation** are those of
    :class:`DeliveryEnv` (the goal is the task's goal, not the action).
    ``max_steps`` counts actions.

    **Reward** per step: -0.01 per tick run, plus 0.1 per unit of distance gained
    on the task's goal; +10 on arriving at it, -10 on crashing.
    """

    def __init__(  # noqa: PLR0913 - plain numbers and arrays, as in situated.geometry
        self,
        world: World | str | None = None,
        *,
        render_mode: str | None = None,
        max_steps: int = 100,
        ticks_per_action: int = 10,
        body: BodyConfig | None = None,
        middle: MiddleConfig | None = None,
        script: WorldScript | None = None,
    ) -> None:
        """As :class:`DeliveryEnv`; ``middle`` configures the middle layer the actions go to."""
        self.middle_config = middle if middle is not None else MiddleConfig(give_up_after=None)
        self.ticks_per_action = ticks_per_action
        super().__init__(
            world,
            render_mode=render_mode,
            max_steps=max_steps,
            body=body,
            arrive_within=self.middle_config.arrive_within,
            script=script,
        )
        # Built once: a space made anew at each reset would lose the seed its user gave it
        # (``env.action_space.seed(0)``). Every generated world is the same arena, so its bounds hold
        # for all of them.
        x0, y0, x1, y1 = self.bounds
        self.action_space = spaces.Box(  # type: ignore[assignment]
            low=np.array([x0, y0], dtype=np.float32),
            high=np.array([x1, y1], dtype=np.float32),
            dtype=np.float32,
        )

    def _new_world(self, world: World) -> None:
        super()._new_world(world)
        self.middle = MiddleLayer(self.body, self.middle_config)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        """Start an episode; the middle layer starts with no goal."""
        obs, info = super().reset(seed=seed, options=options)
        self.middle.state = self.middle.initial_state()
        return obs, info

    def step(self, action: Any) -> tuple[Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        """Send goal position ``action`` to the middle layer and run ``ticks_per_action`` ticks."""
        target = Point(float(action[0]), float(action[1]))
        reward = 0.0
        arrived = False
        p = self.body.sense()
        for _ in range(self.ticks_per_action):
            p = self.body.sense()
            state = self.middle.state
            self.middle.perceive(state, p)
            command, self.middle.state = self.middle.step(state, p, target)
            self.body.act(command)
            self._follow_goal()
            p = self.body.sense()
            dist = math.hypot(self.goal.x - p.x, self.goal.y - p.y)
            reward += TICK_REWARD + PROGRESS_REWARD * (self._dist - dist)
            self._dist = dist
            arrived = dist < self.arrive_within
            if arrived or p.crashed:
                break
        if arrived:
            reward += ARRIVE_REWARD
        if p.crashed:
            reward += CRASH_REWARD
        self.steps += 1
        if self.render_mode == "human":
            self.render()
        info = {"arrived": arrived, "crashed": p.crashed}
        return observe(p, self.goal), reward, *ended(arrived or p.crashed, self.steps, self.max_steps), info
