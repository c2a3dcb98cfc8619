"""A delivery body that is not perfect: actuator noise, sensor noise and uncontrolled reactions.

The seed says "the body can also have reactions that are not controlled".
:class:`NoisyBody` is a :class:`DeliveryBody` whose turns slip, whose speed
varies, whose position, compass and whisker readings are noisy, and which,
on hitting a wall, either crashes (as the exact body does) or bumps: it stops
and is turned. All of it is seeded and all of it is off by default; with the
default :class:`NoiseConfig` the body moves and senses exactly as
:class:`DeliveryBody` does.

Sensing has no side effects: the noise on the reading at a tick is drawn
when the body arrives at that tick (on :meth:`~NoisyBody.reset` and at the end
of :meth:`~NoisyBody.act`), so reading twice gives the same percept.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, fields
from enum import Enum

from situated.errors import SituatedError
from situated.geometry import normalize_heading, segment_hits_any
from situated.world import World

from .body import BodyConfig, BodyPercept, DeliveryBody, Steer, move_vector

__all__ = ["Contact", "NoiseConfig", "NoisyBody"]


class Contact(Enum):
    """What happens when a move would cross a wall: an uncontrolled reaction of the body."""

    CRASH = "crash"
    """The body stops for good and its percept says it crashed (the exact body's reaction)."""
    BUMP = "bump"
    """The body does not move this tick and is turned by ``bump_turn`` degrees; it can go on."""


_PROBABILITIES = ("whisker_miss", "whisker_ghost")


@dataclass(frozen=True, slots=True)
class NoiseConfig:
    """How imperfect the body is; every number defaults to 0 (no noise).

    Standard deviations are of normal distributions, in the units named.
    """

    slip: float = 0.0
    """Heading slip per turn, degrees (standard deviation), added to every LEFT or RIGHT turn."""
    speed: float = 0.0
    """Speed variation as a fraction of the speed (standard deviation); a move is never backwards."""
    position: float = 0.0
    """Noise on the sensed x and y, units (standard deviation)."""
    compass: float = 0.0
    """Noise on the sensed compass heading, degrees (standard deviation)."""
    whisker_miss: float = 0.0
    """Probability that a whisker touching a wall reads off (a false negative)."""
    whisker_ghost: float = 0.0
    """Probability that a whisker touching nothing reads on (a false positive)."""
    contact: Contact = Contact.CRASH
    """The body's reaction when a move would cross a wall."""
    bump_turn: float = 90.0
    """Degrees a bump turns the body, counter-clockwise positive."""
    seed: int = 0
    """Seed of the body's own random numbers; the same seed gives the same run."""

    def __post_init__(self) -> None:
        """Reject non-finite, negative and out-of-range numbers."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in {"contact", "seed"}:
                continue
            if not math.isfinite(value):
                raise SituatedError(f"noise.{f.name}: expected a finite number, got {value!r}")
            if f.name != "bump_turn" and value < 0:
                raise SituatedError(f"noise.{f.name}: expected a non-negative number, got {value!r}")
            if f.name in _PROBABILITIES and value > 1:
                raise SituatedError(f"noise.{f.name}: expected a probability in [0, 1], got {value!r}")
        if not isinstance(self.contact, Contact):
            raise SituatedError(f"noise.contact: expected crash or bump, got {self.contact!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise SituatedError(f"noise.seed: expected a whole number, got {self.seed!r}")

    @property
    def actuators_exact(self) -> bool:
        """Turns and moves are exactly the commanded ones."""
        return self.slip == 0 and self.speed == 0

    @property
    def sensors_exact(self) -> bool:
        """Readings are exactly the body's state."""
        return self.position == 0 and self.compass == 0 and self.whisker_miss == 0 and self.whisker_ghost == 0

    def scaled(self, level: float) -> NoiseConfig:
        """Every noise magnitude multiplied by ``level`` (probabilities capped at 1)."""
        return NoiseConfig(
            slip=self.slip * level,
            speed=self.speed * level,
            position=self.position * level,
            compass=self.compass * level,
            whisker_miss=min(1.0, self.whisker_miss * level),
            whisker_ghost=min(1.0, self.whisker_ghost * level),
            contact=self.contact,
            bump_turn=self.bump_turn,
            seed=self.seed,
        )


_LEFT = Steer.LEFT
_RIGHT = Steer.RIGHT
_new_percept = tuple.__new__
#: A noisy move is at most this many times the speed, so the wall grid's reach covers it.
_MAX_STRETCH = 2.0
_MAX_CACHED = 4096


class NoisyBody(DeliveryBody):
    """A :class:`DeliveryBody` with seeded actuator and sensor noise, and a configurable contact reaction."""

    name = "body"

    def __init__(
        self, world: World, config: BodyConfig | None = None, noise: NoiseConfig | None = None
    ) -> None:
        """Place the body at the world's start pose; ``noise`` defaults to none at all."""
        self.noise = noise if noise is not None else NoiseConfig()
        self._rng = random.Random(self.noise.seed)  # noqa: S311 - simulated noise, not cryptography
        self._reading = (0.0, 0.0, 0.0, 1.0)
        self._exact = self.noise.actuators_exact and self.noise.contact is Contact.CRASH
        super().__init__(world, config)

    def reset(self) -> None:
        """Back to the start pose, with the random numbers back at their seed."""
        super().reset()
        self._rng = random.Random(self.noise.seed)  # noqa: S311 - simulated noise, not cryptography
        self._draw_reading()

    def _draw_reading(self) -> None:
        """Draw the sensor noise for the reading at the tick the body has just reached."""
        n = self.noise
        if n.sensors_exact:
            return
        g = self._rng.gauss
        self._reading = (
            g(0.0, n.position) if n.position else 0.0,
            g(0.0, n.position) if n.position else 0.0,
            g(0.0, n.compass) if n.compass else 0.0,
            self._rng.random() if n.whisker_miss or n.whisker_ghost else 1.0,
        )

    def _regrid(self) -> None:
        """As the exact body, with room in the wall grid for a stretched move."""
        cfg = self.config
        reach = max(cfg.speed * _MAX_STRETCH, cfg.whisker_length) * 1.01 + 1e-6
        self._use_grid(self.world.wall_grid(reach, max(1.0, reach / 2)))

    def true_percept(self) -> BodyPercept:
        """What exact sensors would report now."""
        return DeliveryBody.sense(self)

    def sense(self) -> BodyPercept:
        """The exact percept with this tick's sensor noise on it."""
        exact = DeliveryBody.sense(self)
        n = self.noise
        if n.sensors_exact:
            return exact
        dx, dy, dc, u = self._reading
        whisker = exact[3]
        if (whisker and u < n.whisker_miss) or (not whisker and u < n.whisker_ghost):
            whisker = not whisker
        percept: BodyPercept = _new_percept(
            BodyPercept,
            (exact[0] + dx, exact[1] + dy, normalize_heading(exact[2] + dc), whisker, exact[4]),
        )
        return percept

    def act(self, command: Steer) -> None:
        """Turn (with slip) and move (with speed variation), crashing or bumping at a wall; draw new noise."""
        if self._exact:
            super().act(command)
        elif not self.crashed:
            self._noisy_act(command)
        self._draw_reading()

    def _noisy_act(self, command: Steer) -> None:
        n, cfg, rng = self.noise, self.config, self._rng
        heading = self.heading
        if command is _LEFT or command is _RIGHT:
            turn = cfg.turn + (rng.gauss(0.0, n.slip) if n.slip else 0.0)
            heading = normalize_heading(heading + turn if command is _LEFT else heading - turn)
        stretch = 1.0 + rng.gauss(0.0, n.speed) if n.speed else 1.0
        step = cfg.speed * min(_MAX_STRETCH, max(0.0, stretch))
        if len(self._vectors) > _MAX_CACHED:
            self._vectors.clear()  # noisy headings rarely repeat; sensing caches one per heading
        mx, my = move_vector(heading, step)
        x, y = self.x, self.y
        nx, ny = x + mx, y + my
        if self.world.version != self._grid_version:
            self._regrid()
        walls = self._walls_near(x, y)
        if walls is not None and segment_hits_any(x, y, nx, ny, walls):
            if n.contact is Contact.CRASH:
                self.crashed = True
            else:
                self.heading = normalize_heading(heading + n.bump_turn)
            return
        self.x, self.y, self.heading = nx, ny, heading
        self._walls_near(nx, ny)
