"""World files: YAML describing a world, a default plan and the robot's numbers.

A world file looks like this (every key but ``walls`` and ``locations`` is
optional)::

    walls:                      # segments [[x0, y0], [x1, y1]]
      - [[20, 0], [30, 20]]
    obstacles:                  # polygons, each stored as its edges
      - name: box
        corners: [[40, 40], [45, 40], [45, 45]]
    locations: {o109: [100, 10], storage: [101, 51]}
    start: {x: 0, y: 0, heading: 90}
    plan: [o109, storage]
    robot: {speed: 1, turn: 18, whisker_angle: 30, whisker_length: 6}
    controller: {straight_within: 11, arrive_within: 3, give_up_after: 200}

Files are validated; a bad one is reported in one line naming the file, the
key path and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from situated.delivery import BodyConfig, MiddleConfig
from situated.errors import SituatedError
from situated.geometry import Point, Segment
from situated.world import Pose, World

__all__ = ["SHIPPED_WORLDS", "Scenario", "load_scenario", "parse_scenario"]

#: Names accepted in place of a file path.
SHIPPED_WORLDS = ("default", "trap")

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
XY = tuple[Finite, Finite]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Start(_Strict):
    x: Finite = 0.0
    y: Finite = 0.0
    heading: Finite = 90.0


class _Obstacle(_Strict):
    name: str | None = None
    corners: list[XY] = Field(min_length=2)


class _Robot(_Strict):
    speed: NonNegative = 1.0
    turn: NonNegative = 18.0
    whisker_angle: NonNegative = 30.0
    whisker_length: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 6.0


class _Controller(_Strict):
    straight_within: NonNegative = 11.0
    arrive_within: NonNegative = 3.0
    give_up_after: Annotated[int, Field(ge=1, strict=True)] | None = 200


class _WorldFile(_Strict):
    walls: list[tuple[XY, XY]] = []
    obstacles: list[_Obstacle] = []
    locations: dict[str, XY] = {}
    start: _Start = _Start()
    plan: list[str] = []
    robot: _Robot = _Robot()
    controller: _Controller = _Controller()

    @field_validator("plan")
    @classmethod
    def _names(cls, plan: list[str]) -> list[str]:
        for name in plan:
            if not name:
                raise ValueError("location names must not be empty")
        return plan


@dataclass(frozen=True, slots=True)
class Scenario:
    """A world together with its default plan and the robot's numbers."""

    world: World
    plan: tuple[str, ...]
    body: BodyConfig
    middle: MiddleConfig
    source: str


def _describe(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    where = ".".join(str(part) for part in first["loc"]) or "(top level)"
    got = first.get("input")
    shown = "" if isinstance(got, dict | list) else f", got {got!r}"
    return f"{source}: {where}: {first['msg'].lower()}{shown}"


def parse_scenario(data: Any, source: str) -> Scenario:
    """Build a scenario from parsed YAML ``data``; ``source`` names it in errors."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SituatedError(f"{source}: expected a mapping of keys (walls, locations, ...) at the top level")
    try:
        spec = _WorldFile.model_validate(data)
    except ValidationError as err:
        raise SituatedError(_describe(err, source)) from None
    world = World(
        [Segment(Point(*a), Point(*b)) for a, b in spec.walls],
        {name: Point(*xy) for name, xy in spec.locations.items()},
        Pose(spec.start.x, spec.start.y, spec.start.heading),
    )
    for ob in spec.obstacles:
        world.add_obstacle(ob.corners, ob.name)
    for i, name in enumerate(spec.plan):
        if name not in spec.locations:
            known = ", ".join(sorted(spec.locations)) or "none"
            raise SituatedError(f"{source}: plan.{i}: unknown location {name!r} (the world has: {known})")
    return Scenario(
        world,
        tuple(spec.plan),
        BodyConfig(**spec.robot.model_dump()),
        MiddleConfig(**spec.controller.model_dump()),
        source,
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped world by name (``default``, ``trap``) or a YAML world file by path."""
    if isinstance(name_or_path, str) and name_or_path in SHIPPED_WORLDS:
        text = resources.files("situated.worlds").joinpath(f"{name_or_path}.yaml").read_text("utf-8")
        source = f"{name_or_path} (shipped)"
    else:
        path = Path(name_or_path)
        source = str(path)
        try:
            text = path.read_text("utf-8")
        except FileNotFoundError:
            shipped = ", ".join(SHIPPED_WORLDS)
            raise SituatedError(f"{source}: no such world file (shipped worlds: {shipped})") from None
        except (OSError, UnicodeDecodeError) as err:
            raise SituatedError(f"{source}: cannot read: {err}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or "malformed YAML"
        raise SituatedError(f"{source}{line}: malformed YAML: {problem}") from None
    return parse_scenario(data, source)
