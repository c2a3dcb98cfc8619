"""The book's delivery robot: a body, a middle layer and a top layer."""

from __future__ import annotations

from collections.abc import Sequence

from situated.world import World

from .body import BodyConfig, BodyPercept, DeliveryBody, Steer
from .middle import MiddleConfig, MiddleLayer, MiddleState, Progress
from .plan import PlanEditing, PlanLayer, PlanView, as_plan_layer, check_plan_layer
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
    "Steer",
    "TopLayer",
    "TopState",
    "as_plan_layer",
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
) -> TopLayer:
    """The three-level delivery robot in ``world``, following ``plan``; returns the top layer."""
    checked = world.check_plan(plan)
    return TopLayer(
        MiddleLayer(DeliveryBody(world, body), middle, period=middle_period),
        checked,
        world.locations,
        period=top_period,
    )
