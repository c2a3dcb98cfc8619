"""A PettingZoo ``ParallelEnv``: several delivery robots in one world, each whisker feeling the others."""

from __future__ import annotations

import functools
import math
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from situated.delivery import BodyConfig, DeliveryBody
from situated.geometry import Point
from situated.world import World
from situated.world_script import ScriptPlayer, WorldScript

from ._env import (
    ACTIONS,
    ARRIVE_REWARD,
    CRASH_REWARD,
    PROGRESS_REWARD,
    TICK_REWARD,
    Obs,
    ended,
    observation_space,
    observe,
    resolve_scenario,
)
from ._render import bounds_of, draw

__all__ = ["DeliveryParallelEnv"]


def _segment_near_disc(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, r: float) -> bool:  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    vx, vy = bx - ax, by - ay
    length2 = vx * vx + vy * vy
    u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((cx - ax) * vx + (cy - ay) * vy) / length2))
    return math.hypot(cx - (ax + u * vx), cy - (ay + u * vy)) <= r


class DeliveryParallelEnv(ParallelEnv[str, Obs, np.int64]):  # type: ignore[misc]
    """``robots`` delivery robots in one world, steered at once; each is a disc the others' whiskers feel.

    Agents are ``robot_0``, ``robot_1``, .... Each has the observation,
    action and reward of :class:`DeliveryEnv` and its own goal (a random
    location). A robot is a disc of radius ``radius``: another robot's whisker
    is on when it touches the disc, and a move that ends inside another
    robot's disc is a crash. A robot that arrives or crashes leaves the
    episode; the rest are truncated after ``max_steps``. Robots start side by side
    west of the world's start pose, ``spacing`` apart.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "situated_delivery_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 30,
    }

    def __init__(  # noqa: PLR0913 - plain numbers and arrays, as in situated.geometry
        self,
        robots: int = 3,
        world: World | str = "default",
        *,
        max_steps: int = 300,
        radius: float = 1.0,
        spacing: float = 4.0,
        body: BodyConfig | None = None,
        render_mode: str | None = None,
        script: WorldScript | None = None,
    ) -> None:
        """``robots`` robots in ``world`` (a World, a shipped name or a file), changing by ``script``.

        ``script`` defaults to a world file's ``events:``; the events of a tick come after every robot
        has acted at the tick before.
        """
        resolved, script = resolve_scenario(world, script)
        assert resolved is not None  # noqa: S101 - resolve_scenario keeps None only for None
        # One player for the shared world: its events come after every robot has acted.
        self._player = ScriptPlayer(resolved, script) if script else None
        self.world = resolved
        self.possible_agents = [f"robot_{i}" for i in range(robots)]
        self.agents: list[str] = []
        self.max_steps = max_steps
        self.radius = radius
        self.spacing = spacing
        self.body_config = body if body is not None else BodyConfig()
        self.render_mode = render_mode
        self._bodies = {a: DeliveryBody(resolved, self.body_config) for a in self.possible_agents}
        self._goals: dict[str, Point] = {}
        self._dist: dict[str, float] = {}
        self._rng: np.random.Generator | None = None

    @functools.cache  # noqa: B019 - one space per agent for the env's lifetime, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """That of :class:`DeliveryEnv`."""
        del agent
        return observation_space()

    @functools.cache  # noqa: B019 - as above
    def action_space(self, agent: str) -> spaces.Space[Any]:
        """``Discrete(3)``: left, straight, right."""
        del agent
        return spaces.Discrete(3)

    def _whisker(self, agent: str) -> bool:
        body = self._bodies[agent]
        p = body.sense()
        if p.whisker:
            return True
        a = math.radians(p.compass - self.body_config.whisker_angle)
        ex = p.x + self.body_config.whisker_length * math.cos(a)
        ey = p.y + self.body_config.whisker_length * math.sin(a)
        return any(
            _segment_near_disc(p.x, p.y, ex, ey, self._bodies[o].x, self._bodies[o].y, self.radius)
            for o in self.agents
            if o != agent
        )

    def _obs(self, agent: str) -> Obs:
        p = self._bodies[agent].sense()._replace(whisker=self._whisker(agent))
        return observe(p, self._goals[agent])

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Obs], dict[str, dict[str, Any]]]:
        """Place the robots and draw their goals; the same seed draws the same goals, and then the same."""
        del options
        if seed is not None or self._rng is None:
            # Reseeded only when asked, as Gymnasium's reset does: a later reset() goes on drawing from
            # the seeded stream, so a seeded run of several episodes repeats.
            self._rng = np.random.default_rng(seed)
        rng = self._rng
        self.agents = list(self.possible_agents)
        if self._player is not None:
            self._player.reset()
        names = sorted(self.world.locations)
        start = self.world.start
        for i, agent in enumerate(self.agents):
            body = self._bodies[agent]
            body.reset()
            body.x = start.x - i * self.spacing
            goal = (
                self.world.locations[names[int(rng.integers(len(names)))]]
                if names
                else Point(start.x, start.y)
            )
            self._goals[agent] = goal
            self._dist[agent] = math.hypot(goal.x - body.x, goal.y - body.y)
        self._steps = 0
        return {a: self._obs(a) for a in self.agents}, {a: {} for a in self.agents}

    def step(
        self, actions: dict[str, np.int64]
    ) -> tuple[dict[str, Obs], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]:
        """Steer every robot still in the episode by its action."""
        self._steps += 1
        for agent in self.agents:
            body = self._bodies[agent]
            before = (body.x, body.y)
            body.act(ACTIONS[int(actions[agent])])
            others = [self._bodies[o] for o in self.agents if o != agent]
            if any(math.hypot(body.x - o.x, body.y - o.y) < 2 * self.radius for o in others):
                body.x, body.y = before
                body.crashed = True
        if self._player is not None:
            self._player.advance(self._player.tick + 1)
        obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for agent in self.agents:
            body = self._bodies[agent]
            goal = self._goals[agent]
            dist = math.hypot(goal.x - body.x, goal.y - body.y)
            arrived = dist < 3.0
            reward = TICK_REWARD + PROGRESS_REWARD * (self._dist[agent] - dist)
            reward += ARRIVE_REWARD * arrived + CRASH_REWARD * body.crashed
            self._dist[agent] = dist
            obs[agent] = self._obs(agent)
            rewards[agent] = float(reward)
            terms[agent], truncs[agent] = ended(bool(arrived or body.crashed), self._steps, self.max_steps)
            infos[agent] = {"arrived": arrived, "crashed": body.crashed}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def render(self) -> Any:
        """An RGB array of the world and the robots still in the episode."""
        if self.render_mode != "rgb_array":
            return None
        robots = []
        for a in self.agents:
            p = self._bodies[a].sense()
            robots.append((p.x, p.y, p.compass, self._whisker(a)))
        goals = [(self._goals[a].x, self._goals[a].y) for a in self.agents]
        return draw(self.world, bounds_of(self.world), robots, goals)

    def close(self) -> None:
        """Nothing to release."""
