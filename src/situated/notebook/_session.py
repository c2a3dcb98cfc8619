"""The web viewer's :class:`~situated.web.Session`, running a robot built in Python.

``situated serve`` builds its robot from a world file. A notebook may instead hand over a robot of
its own: a :class:`~situated.delivery.TopLayer` on a noisy body, a rule robot, or a layer of the
user's own (the README's ``Shuttle``) on the delivery robot's middle layer. Its objects are kept,
never copied or built again: what the notebook's cells do to them is what the widget shows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from situated.delivery import DeliveryBody, MiddleConfig, MiddleLayer, TopLayer
from situated.delivery.rules import TopRules
from situated.delivery.scenario import Scenario
from situated.errors import SituatedError
from situated.layer import Layer
from situated.runner import Runner, StopReason
from situated.web import Session, Status
from situated.web.describe import format_value
from situated.web.session import LevelView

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
    middle = next((level for level in _levels(robot) if isinstance(level, MiddleLayer)), None)
    plan = robot.plan if isinstance(robot, TopLayer) else ()
    return Scenario(
        body.world,
        tuple(plan),
        body.config,
        middle.config if middle is not None else MiddleConfig(),
        f"{type(robot).__name__} {IN_PYTHON}",
    )


def _levels(robot: Layer[Any, Any, Any, Any, Any]) -> list[object]:
    out: list[object] = []
    level: object = robot
    while isinstance(level, Layer):
        out.append(level)
        level = level.below
    return out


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
        """Take the robot as it is the first time; after that, reset it (Reset calls this for rules)."""
        if self._runner is not None:
            self._runner.reset()
            self._cache.clear()
            return
        robot = self.robot
        self.top = robot  # type: ignore[assignment]  # any layer: the overrides below handle the others
        self._runner = self.runner = Runner(robot)
        self._cache.clear()
        body = self.runner.body
        names = [body.name, *(layer.name for layer in self.runner.layers)]
        levels = (body, *self.runner.layers)
        self.levels = tuple(
            LevelView(name, level, None if i == 0 else i - 1, i)
            for i, (name, level) in enumerate(zip(names, levels, strict=True))
        )
        del plan  # the robot's plan is its own

    @property
    def plans(self) -> bool:
        """Whether the robot's top layer follows a plan of locations (the delivery robot's does)."""
        return isinstance(self.robot, TopLayer | TopRules)

    def _goal_and_to_do(self) -> tuple[str | None, Sequence[str]]:
        if self.plans:
            return super()._goal_and_to_do()
        return None, ()

    def advance(self, ticks: int) -> int:
        """Run up to ``ticks`` ticks; a robot without a plan stops only when its body crashes."""
        if self.plans:
            return super().advance(ticks)
        runner = self.runner
        body = runner.body
        assert isinstance(body, DeliveryBody)  # noqa: S101 - checked when the session was made
        try:
            result = runner.run(ticks, lambda _: body.crashed)
        except SituatedError as err:
            self._stop(Status.FAILED, str(err))
            self._broadcast({"type": "error", "message": f"tick {runner.tick + 1}: {err}"})
            return 0
        self._ticks_run += result.ticks
        if result.reason is StopReason.UNTIL:
            self._stop(Status.CRASHED, f"crashed at tick {runner.tick}: {format_value(result.report)}")
        self._forget_old_ticks()
        return result.ticks
