"""Gymnasium and PettingZoo environments for the delivery robot (the ``gym`` extra).

Importing this module registers:

* ``situated/Delivery-v0``: :class:`DeliveryEnv`, the body steered by the agent;
* ``situated/DeliveryGoal-v0``: :class:`DeliveryGoalEnv`, goal positions for the middle layer;

and ``gymnasium.make_vec("situated/Delivery-v0", num_envs=N, vectorization_mode="vector_entry_point")``
gives the native :class:`DeliveryVectorEnv`. :class:`DeliveryParallelEnv` is
the PettingZoo environment with several robots in one world.
"""

from __future__ import annotations

try:
    import gymnasium as _gymnasium
except ModuleNotFoundError as err:  # pragma: no cover - depends on the installation
    from situated.errors import SituatedError

    raise SituatedError(f"situated.gym needs {err.name}: pip install 'situated[gym]'") from None

from ._env import ACTIONS as ACTIONS
from ._env import DeliveryEnv as DeliveryEnv
from ._env import DeliveryGoalEnv as DeliveryGoalEnv

__all__ = [
    "ACTIONS",
    "DeliveryEnv",
    "DeliveryGoalEnv",
    "DeliveryParallelEnv",
    "DeliveryVectorEnv",
    "register_envs",
]


def register_envs() -> None:
    """Register the environments with Gymnasium (done on import; safe to repeat)."""
    registry = _gymnasium.envs.registration.registry
    if "situated/Delivery-v0" not in registry:
        _gymnasium.register(
            id="situated/Delivery-v0",
            entry_point="situated.gym._env:DeliveryEnv",
            vector_entry_point="situated.gym._vector:DeliveryVectorEnv",
        )
    if "situated/DeliveryGoal-v0" not in registry:
        _gymnasium.register(id="situated/DeliveryGoal-v0", entry_point="situated.gym._env:DeliveryGoalEnv")


register_envs()


def __getattr__(name: str) -> object:
    """Import the vector and PettingZoo environments only when asked for."""
    if name == "DeliveryVectorEnv":
        from ._vector import DeliveryVectorEnv

        return DeliveryVectorEnv
    if name == "DeliveryParallelEnv":
        from ._parallel import DeliveryParallelEnv

        return DeliveryParallelEnv
    raise AttributeError(name)
