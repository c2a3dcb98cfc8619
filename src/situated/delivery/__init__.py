"""The book's delivery robot: a body, a middle layer and a top layer."""

from __future__ import annotations

from collections.abc import Sequence

from situated.world import World
from situated.world_script import WorldScript

from .body import BodyConfig, BodyPercept, DeliveryBody, Steer
from .middle import MiddleConfig, MiddleLayer, MiddleState, Progress
from .plan import PlanEditing, PlanLayer, PlanView, as_plan_layer, check_plan_layer
from .scripted import ScriptedBody, body_in
from .top import PlanReport, TopLayer, TopState, plan_finished

__all__ = [
    "BodyConfig",
    "BodyPercept",
    "DeliveryBody",
    "MiddleConfig",
    "MiddleLayer",
    "MiddleState",
    "PlanEditing",
    "PlanLayer",
    "PlanReport",
    "PlanView",
    "Progress",
    "ScriptedBody",
    "Steer",
    "TopLayer",
    "TopState",
    "as_plan_layer",
    "body_in",
    "check_plan_layer",
    "delivery_robot",
    "plan_finished",
]


def delivery_robot(  # noqa: PLR0913 - each number of the robot is a keyword a user may set
    world: World,
    plan: Sequence[str],
    *,
    body: BodyConfig | None = None,
    middle: MiddleConfig | None = None,
    middle_period: int = 1,
    top_period: int = 1,
    script: WorldScript | None = None,
) -> TopLayer:
    """The three-level delivery robot in ``world``, following ``plan``; returns the top layer.

    With ``script``, the world changes by its events as the robot runs (see :mod:`situated.world_script`).
    """
    checked = world.check_plan(plan)
    return TopLayer(
        MiddleLayer(body_in(world, body, script), middle, period=middle_period),
        checked,
        world.locations,
        period=top_period,
    )
