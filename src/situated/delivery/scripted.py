"""The delivery robot's body in a scripted world: it plays the world's events as the ticks go by.

The body is where a tick ends: after its act at tick ``t`` it applies the
events of tick ``t + 1``, and its reset (before tick 1) brings the world back
to its start and applies tick 1's. So every engine that steps the body (the
runner with any controller, the environments) sees each edit before the body
senses at the edit's tick, and sensing stays free of side effects.
"""

from __future__ import annotations

from situated.world import World
from situated.world_script import ScriptPlayer, WorldScript

from .body import BodyConfig, DeliveryBody, Steer
from .noise import NoiseConfig, NoisyBody

__all__ = ["ScriptedBody", "ScriptedNoisyBody", "body_in"]


class ScriptedBody(DeliveryBody):
    """A :class:`DeliveryBody` whose world changes by ``script`` (see the module's docstring)."""

    def __init__(
        self, world: World, config: BodyConfig | None = None, script: WorldScript | None = None
    ) -> None:
        """Place the body at the world's start pose, the world at its start with tick 1's events applied."""
        #: Plays the script on the world; its ``tick`` is the last tick whose events are applied.
        self.player = ScriptPlayer(world, script if script is not None else WorldScript())
        super().__init__(world, config)

    def reset(self) -> None:
        """Back to the world's start (before tick 1's events, then with them) and the start pose."""
        self.player.reset()
        super().reset()

    def act(self, command: Steer) -> None:
        """Turn and move (or crash), then apply the next tick's events."""
        super().act(command)
        self.player.advance(self.player.tick + 1)


class ScriptedNoisyBody(NoisyBody):
    """A :class:`NoisyBody` whose world changes by ``script``, as :class:`ScriptedBody`'s does."""

    def __init__(
        self,
        world: World,
        config: BodyConfig | None = None,
        noise: NoiseConfig | None = None,
        script: WorldScript | None = None,
    ) -> None:
        """Place the body at the world's start pose, the world at its start with tick 1's events applied."""
        self.player = ScriptPlayer(world, script if script is not None else WorldScript())
        super().__init__(world, config, noise)

    def reset(self) -> None:
        """Back to the world's start and the start pose, with the random numbers back at their seed."""
        self.player.reset()
        super().reset()

    def act(self, command: Steer) -> None:
        """Turn and move (or crash), with noise, then apply the next tick's events."""
        super().act(command)
        self.player.advance(self.player.tick + 1)


def body_in(
    world: World,
    config: BodyConfig | None = None,
    script: WorldScript | None = None,
    noise: NoiseConfig | None = None,
) -> DeliveryBody:
    """The body for ``world``: one that plays ``script`` when it has events, noisy when ``noise`` is given."""
    if script:
        if noise is None:
            return ScriptedBody(world, config, script)
        return ScriptedNoisyBody(world, config, noise, script)
    return DeliveryBody(world, config) if noise is None else NoisyBody(world, config, noise)
