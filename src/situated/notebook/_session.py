"""The web viewer's :class:`~situated.web.Session`, running a robot built in Python.

``situated serve`` builds its robot from a world file. A notebook may instead hand over a robot of
its own: a :class:`~situated.delivery.TopLayer` on a noisy body, a rule robot, or a layer of the
user's own (the README's ``Shuttle``) on the delivery robot's middle layer. Its objects are kept,
never copied or built again: what the notebook's cells do to them is what the widget shows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from situated.delivery import (
    DeliveryBody,
    MiddleConfig,
    PlanEditing,
    PlanLayer,
    PlanView,
    as_plan_layer,
)
from situated.delivery.scenario import Scenario
from situated.errors import SituatedError
from situated.layer import Layer
from situated.runner import Runner, StopReason
from situated.web import Session, Status, timelines
from situated.web.describe import format_value
from situated.world_script import scripted_column

__all__ = ["RobotSession", "scenario_of"]

#: What a world or robot built in Python is called in the viewer's title.
IN_PYTHON = "built in Python"


def scenario_of(robot: Layer[Any, Any, Any, Any, Any]) -> Scenario:
    """The scenario a robot stands in: its body's world and numbers, its middle layer's, its plan."""
    body = robot.body
    if not isinstance(body, DeliveryBody):
        raise SituatedError(
            f"the widget draws a delivery robot's body (a DeliveryBody), not {type(body).__name__}"
        )
    # The arrive-within circle and the panels read the middle layer's numbers, wherever they sit.
    middle = next(
        (
            c
            for c in (getattr(level, "config", None) for level in _levels(robot))
            if isinstance(c, MiddleConfig)
        ),
        None,
    )
    robot.reset()  # its state is made at reset (the session's runner resets it again: the same state)
    plan = _plan_layer(robot).plan_view().entries
    return Scenario(
        body.world,
        tuple(plan),
        body.config,
        middle if middle is not None else MiddleConfig(),
        f"{type(robot).__name__} {IN_PYTHON}",
    )


def _levels(robot: Layer[Any, Any, Any, Any, Any]) -> list[object]:
    out: list[object] = []
    level: object = robot
    while isinstance(level, Layer):
        out.append(level)
        level = level.below
    return out


class _NoPlan:
    """The plan panel's view of a top layer that follows no plan of locations (the README's Shuttle)."""

    def plan_view(self) -> PlanView:
        return PlanView(None, None, ())

    def plan_editing(self) -> PlanEditing:
        return PlanEditing(editable=False, reason="this top layer follows no plan of locations")

    def set_plan(self, names: Sequence[str]) -> None:
        raise SituatedError(f"cannot follow {list(names)}: {self.plan_editing().reason}")

    def describe_state(self, state: Any) -> Mapping[str, object]:
        return {"state": state}


def _plan_layer(robot: object) -> PlanLayer:
    """``robot`` as the viewer's plan panel sees it; one with no plan methods shows an empty plan."""
    try:
        return as_plan_layer(robot)
    except SituatedError:
        return _NoPlan()


class RobotSession(Session):
    """A session whose robot is the one given, kept as it is: reset resets it, never builds another.

    A top layer that reports no plan (a layer of the user's own) runs until its body crashes; its
    panel and the trace show what it does, and the plan panel is empty.
    """

    def __init__(self, robot: Layer[Any, Any, Any, Any, Any], **settings: Any) -> None:
        """Run ``robot``; ``settings`` are :class:`~situated.web.Session`'s keywords."""
        self.robot = robot
        self._runner: Runner[Any] | None = None
        super().__init__(scenario_of(robot), **settings)

    def _build(self, plan: Sequence[str]) -> None:
        """Take the robot as it is the first time; after that, reset it (Reset calls this)."""
        del plan  # the robot's plan is its own
        if self._runner is not None:
            self._runner.reset()
            self._cache.clear()
            return
        self.top = _plan_layer(self.robot)
        self._runner = self.runner = Runner(self.robot)
        body = self.runner.body
        assert isinstance(body, DeliveryBody)  # noqa: S101 - checked by scenario_of
        self._body = body
        self._events = scripted_column(body)
        self._cache.clear()
        self.levels = timelines.levels_of(self.runner)

    @property
    def plans(self) -> bool:
        """Whether the robot's top layer follows a plan of locations (the delivery robot's does)."""
        return not isinstance(self.top, _NoPlan)

    def advance(self, ticks: int) -> int:
        """Run up to ``ticks`` ticks; a robot without a plan stops only when its body crashes."""
        if self.plans:
            return super().advance(ticks)
        runner = self.runner
        body = self._body
        try:
            result = runner.run(ticks, lambda _: body.crashed)
        except SituatedError as err:
            self._stop(Status.FAILED, str(err))
            self._broadcast({"type": "error", "message": f"tick {runner.tick + 1}: {err}"})
            return 0
        self.pacer.ticks_run += result.ticks
        if result.reason is StopReason.UNTIL:
            self._stop(Status.CRASHED, f"crashed at tick {runner.tick}: {format_value(result.report)}")
        timelines.forget_old_ticks(runner, self.history)
        return result.ticks
