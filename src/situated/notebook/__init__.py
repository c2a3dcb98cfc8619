"""The live robot in a notebook: ``situated serve``'s viewer as a widget.

It needs ``pip install 'situated[notebook]'``.

:func:`show` returns a :class:`RobotWidget` for a world, a world file or a robot built in Python.
It draws the same view as the page of ``situated serve`` (the same JavaScript), and the kernel runs
the same :class:`~situated.web.Session`; the objects stay the notebook's own, so a cell that edits
the world or reads the traces works on what the widget shows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from situated.errors import SituatedError

try:
    import anywidget as _anywidget  # noqa: F401 - fail here, saying which extra to install
except ImportError as err:  # pragma: no cover - the extra is installed wherever the tests run
    raise ImportError("situated.notebook needs anywidget: pip install 'situated[notebook]'") from err

from situated.delivery import BodyConfig, MiddleConfig
from situated.delivery.scenario import Scenario, load_scenario
from situated.layer import Layer
from situated.notebook._session import IN_PYTHON, RobotSession
from situated.notebook._widget import RobotWidget as RobotWidget
from situated.web import ControllerKind, Session
from situated.web.session import NORMAL_SPEED
from situated.world import World

__all__ = ["RobotWidget", "show"]


def show(  # noqa: PLR0913 - the robot, its plan, and keyword-only settings
    robot_or_world: World | Scenario | Layer[Any, Any, Any, Any, Any] | str | Path = "default",
    plan: tuple[str, ...] | list[str] | None = None,
    *,
    speed: float | None = NORMAL_SPEED,
    play: bool = False,
    controller: str = "python",
    history: int = 200_000,
) -> RobotWidget:
    """A widget showing a robot, live: a world, a world file (or ``"default"``, ``"trap"``) or a robot.

    * A world (a :class:`~situated.World`, a :class:`~situated.delivery.scenario.Scenario` or a file):
      the delivery robot follows ``plan`` (the file's plan, or for a bare world every location
      in turn), its layers in Python or, with ``controller="rules"``, the seed's rules.
    * A robot: its top layer, built in Python on a :class:`~situated.delivery.DeliveryBody` (or a
      noisy one), with the delivery robot's layers, rule layers or layers of your own. It keeps its
      own plan, so ``plan`` must not be given.

    ``speed`` is ticks per second (``None``: as fast as it can); ``play`` starts it running.
    """
    settings: dict[str, Any] = {"speed": speed, "history": history}
    session: Session
    if isinstance(robot_or_world, Layer):
        if plan is not None:
            raise SituatedError("plan: a robot follows its own plan; give plan= with a world instead")
        if controller != "python":
            raise SituatedError("controller: a robot's layers are its own; give controller= with a world")
        session = RobotSession(robot_or_world, **settings)
    else:
        scenario = _scenario(robot_or_world, plan)
        try:
            kind = ControllerKind(controller)
        except ValueError:
            raise SituatedError(f"controller: expected 'python' or 'rules', got {controller!r}") from None
        session = Session(scenario, plan, controller=kind, **settings)
    widget = RobotWidget(session)
    if play:
        widget.play()
    return widget


def _scenario(place: World | Scenario | str | Path, plan: tuple[str, ...] | list[str] | None) -> Scenario:
    if isinstance(place, Scenario):
        return place
    if isinstance(place, World):
        return Scenario(
            place,
            tuple(place.locations) if plan is None else tuple(plan),
            BodyConfig(),
            MiddleConfig(),
            f"a world {IN_PYTHON}",
        )
    if isinstance(place, str | Path):
        return load_scenario(place)
    raise SituatedError(
        f"show: expected a world, a world file or a robot (a Layer), not {type(place).__name__}"
    )
