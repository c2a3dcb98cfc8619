"""Gymnasium and PettingZoo environments for the delivery robot (the ``gym`` extra).

Gymnasium 1.x finds third-party environments only once their module is
imported, so import this one (``gym.register_envs`` marks the import as used)::

    import gymnasium as gym
    import situated.gym

    gym.register_envs(situated.gym)
    env = gym.make("situated/Delivery-v0")

Importing it registers:

* ``situated/Delivery-v0``: :class:`DeliveryEnv`, the body steered by the agent;
* ``situated/DeliveryGoal-v0``: :class:`DeliveryGoalEnv`, goal positions for the middle layer;

and ``gym.make_vec("situated/Delivery-v0", num_envs=N, vectorization_mode="vector_entry_point")``
gives the native :class:`DeliveryVectorEnv` (it needs the ``fast`` extra too).
:class:`DeliveryParallelEnv` is the PettingZoo environment with several robots
in one world. All four are imported from here: ``from situated.gym import DeliveryVectorEnv``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

try:
    import gymnasium as _gymnasium
except ModuleNotFoundError as err:  # pragma: no cover - depends on the installation
    from situated.errors import SituatedError

    raise SituatedError(f"situated.gym needs {err.name}: pip install 'situated[gym]'") from None

from ._env import ACTIONS as ACTIONS
from ._env import DeliveryEnv as DeliveryEnv
from ._env import DeliveryGoalEnv as DeliveryGoalEnv

if TYPE_CHECKING:
    from ._parallel import DeliveryParallelEnv as DeliveryParallelEnv
    from ._vector import DeliveryVectorEnv as DeliveryVectorEnv

__all__ = [
    "ACTIONS",
    "DeliveryEnv",
    "DeliveryGoalEnv",
    "DeliveryParallelEnv",
    "DeliveryVectorEnv",
    "register_envs",
]

#: The lazily imported environments, their modules and the extra their dependencies come with:
#: numba (the vector env's kernel) and PettingZoo take a second to import.
_LAZY = {
    "DeliveryVectorEnv": ("._vector", "situated[gym,fast]"),
    "DeliveryParallelEnv": ("._parallel", "situated[gym]"),
}


def register_envs() -> None:
    """Register the environments with Gymnasium (done on import; safe to repeat)."""
    registry = _gymnasium.envs.registration.registry
    if "situated/Delivery-v0" not in registry:
        _gymnasium.register(
            id="situated/Delivery-v0",
            entry_point="situated.gym._env:DeliveryEnv",
            vector_entry_point="situated.gym:DeliveryVectorEnv",
        )
    if "situated/DeliveryGoal-v0" not in registry:
        _gymnasium.register(id="situated/DeliveryGoal-v0", entry_point="situated.gym._env:DeliveryGoalEnv")


register_envs()


def __getattr__(name: str) -> object:
    """Import the vector and PettingZoo environments when first asked for, naming a missing extra."""
    if name not in _LAZY:
        raise AttributeError(f"module 'situated.gym' has no attribute {name!r}")
    module_name, extra = _LAZY[name]
    import importlib

    try:
        module = importlib.import_module(module_name, __name__)
    except ModuleNotFoundError as err:
        from situated.errors import SituatedError

        raise SituatedError(f"situated.gym.{name} needs {err.name}: pip install '{extra}'") from None
    return getattr(module, name)
