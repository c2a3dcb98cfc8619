"""World files: YAML describing a world, a default plan and the robot's numbers.

A world file looks like this (every key but ``walls`` and ``locations`` is
optional)::

    walls:                      # segments [[x0, y0], [x1, y1]], or with an id {id: door, wall: ...}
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
key path or line and what was expected. Files are bounded: at most
:data:`MAX_WORLD_FILE_BYTES` bytes, :data:`situated.world.MAX_WALLS` walls
(obstacle edges included), :data:`situated.world.MAX_LOCATIONS` locations, and
no more YAML values than :data:`situated._yaml.MAX_VALUES` once aliases are
expanded; coordinates and distances are at most
:data:`situated.world.MAX_COORDINATE` in size.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Final

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from situated._files import read_input
from situated._yaml import load_yaml
from situated.delivery import BodyConfig, MiddleConfig
from situated.errors import SituatedError
from situated.geometry import Point, Segment
from situated.world import MAX_COORDINATE, MAX_DISTANCE, MAX_LOCATIONS, MAX_WALLS, Pose, World
from situated.world_script import (
    MAX_EVENTS,
    MAX_TICK,
    AddLocation,
    AddObstacle,
    AddWall,
    FollowPath,
    MoveLocation,
    MoveWall,
    RemoveLocation,
    RemoveObstacle,
    RemoveWall,
    ScriptEvent,
    WorldEdit,
    WorldScript,
    check_script,
)

__all__ = [
    "MAX_GIVE_UP_AFTER",
    "MAX_WORLD_FILE_BYTES",
    "SHIPPED_WORLDS",
    "Scenario",
    "load_scenario",
    "parse_scenario",
]

#: Names accepted in place of a file path.
SHIPPED_WORLDS = ("default", "trap", "moving_target", "closing_wall", "trap_closing")
#: The largest world file read, in bytes (a 100,000-wall world takes about 3 MB).
MAX_WORLD_FILE_BYTES: Final = 16 * 1024 * 1024
#: The most ticks a leg may be given before giving up (more than any run takes).
MAX_GIVE_UP_AFTER: Final = 10**12

Finite = Annotated[float, Field(allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE, allow_inf_nan=False)]
Distance = Annotated[float, Field(ge=0, le=MAX_DISTANCE, allow_inf_nan=False)]
Degrees = Annotated[float, Field(ge=0, le=360, allow_inf_nan=False)]
XY = tuple[Coordinate, Coordinate]
Tick = Annotated[int, Field(ge=1, le=MAX_TICK, strict=True)]
Name = Annotated[str, Field(min_length=1)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Start(_Strict):
    x: Coordinate = 0.0
    y: Coordinate = 0.0
    heading: Finite = 90.0


class _NamedWall(_Strict):
    id: Name
    wall: tuple[XY, XY]


#: Where a wall entry's form shows in a validation error's location (``walls.3.<form>.id``), left out.
_WALL_FORMS: Final = ("segment", "named")
#: A wall: a segment, named ``wall-N`` by its place among the segments; or a segment with an id of its own.
_WallEntry = Annotated[
    Annotated[tuple[XY, XY], Tag("segment")] | Annotated[_NamedWall, Tag("named")],
    Discriminator(lambda v: "named" if isinstance(v, dict | _NamedWall) else "segment"),
]


class _Obstacle(_Strict):
    name: Annotated[str, Field(min_length=1)] | None = None
    corners: list[XY] = Field(min_length=2)


class _Robot(_Strict):
    speed: Distance = 1.0
    turn: Degrees = 18.0
    whisker_angle: Degrees = 30.0
    whisker_length: Annotated[float, Field(gt=0, le=MAX_DISTANCE, allow_inf_nan=False)] = 6.0


class _Controller(_Strict):
    straight_within: Annotated[float, Field(ge=0, le=180, allow_inf_nan=False)] = 11.0
    arrive_within: Distance = 3.0
    give_up_after: Annotated[int, Field(ge=1, le=MAX_GIVE_UP_AFTER, strict=True)] | None = 200


class _NewWall(_Strict):
    id: Name
    wall: tuple[XY, XY]


class _WallMove(_Strict):
    id: Name
    to: tuple[XY, XY]


class _NewLocation(_Strict):
    name: Name
    position: XY


class _LocationMove(_Strict):
    name: Name
    to: XY


class _Id(_Strict):
    id: Name


class _Name(_Strict):
    name: Name


class _NamedObstacle(_Strict):
    name: Name
    corners: list[XY] = Field(min_length=2)


class _Follow(_Strict):
    name: Name
    path: list[XY] = Field(min_length=1)
    speed: Distance
    back_and_forth: bool = False


_EDIT_KEYS: Final = (
    "add_wall",
    "move_wall",
    "remove_wall",
    "add_obstacle",
    "remove_obstacle",
    "add_location",
    "move_location",
    "remove_location",
    "follow",
)


class _Event(_Strict):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
    at: Tick | None = None
    every: Tick | None = None
    from_: Tick | None = Field(None, alias="from")
    until: Tick | None = None
    add_wall: _NewWall | None = None
    move_wall: _WallMove | None = None
    remove_wall: _Id | None = None
    add_obstacle: _NamedObstacle | None = None
    remove_obstacle: _Name | None = None
    add_location: _NewLocation | None = None
    move_location: _LocationMove | None = None
    remove_location: _Name | None = None
    follow: _Follow | None = None

    @model_validator(mode="after")
    def _one_edit(self) -> _Event:
        given = [key for key in _EDIT_KEYS if getattr(self, key) is not None]
        if len(given) != 1:
            named = f" (got {', '.join(given)})" if given else ""
            raise ValueError(f"expected exactly one of {', '.join(_EDIT_KEYS)}{named}")
        repeats = given[0] in {"move_wall", "move_location", "follow"}
        if self.at is not None and (
            self.every is not None or self.from_ is not None or self.until is not None
        ):
            raise ValueError(
                "expected either at: (once) or every: with from: and until: (repeating), not both"
            )
        if self.every is not None and not repeats:
            raise ValueError(
                f"expected at: for {given[0]}: only move_wall, move_location and follow may repeat"
            )
        if self.at is None and self.every is None and given[0] != "follow":
            raise ValueError("expected at: (a tick) or every: (a number of ticks)")
        if self.until is not None and self.until < (self.from_ or 1):
            raise ValueError(f"expected until: at or after from: ({self.from_ or 1}), got {self.until}")
        return self

    def to_event(self) -> ScriptEvent:
        edit = self._edit()
        if self.at is not None:
            return ScriptEvent(edit, self.at)
        every = self.every if self.every is not None else 1  # a path is followed every tick by default
        return ScriptEvent(edit, self.from_ or 1, every, self.until)

    def _edit(self) -> WorldEdit:  # noqa: PLR0911 - one return per edit
        if self.add_wall is not None:
            return AddWall(self.add_wall.id, Point(*self.add_wall.wall[0]), Point(*self.add_wall.wall[1]))
        if self.move_wall is not None:
            return MoveWall(self.move_wall.id, Point(*self.move_wall.to[0]), Point(*self.move_wall.to[1]))
        if self.remove_wall is not None:
            return RemoveWall(self.remove_wall.id)
        if self.add_obstacle is not None:
            return AddObstacle(self.add_obstacle.name, tuple(Point(*c) for c in self.add_obstacle.corners))
        if self.remove_obstacle is not None:
            return RemoveObstacle(self.remove_obstacle.name)
        if self.add_location is not None:
            return AddLocation(self.add_location.name, Point(*self.add_location.position))
        if self.move_location is not None:
            return MoveLocation(self.move_location.name, Point(*self.move_location.to))
        if self.remove_location is not None:
            return RemoveLocation(self.remove_location.name)
        f = self.follow
        assert f is not None  # noqa: S101 - _one_edit made sure
        return FollowPath(f.name, tuple(Point(*p) for p in f.path), f.speed, f.back_and_forth)


class _WorldFile(_Strict):
    walls: list[_WallEntry] = []
    obstacles: list[_Obstacle] = []
    locations: dict[str, XY] = {}
    start: _Start = _Start()
    plan: list[str] = []
    robot: _Robot = _Robot()
    controller: _Controller = _Controller()
    events: list[_Event] = Field([], max_length=MAX_EVENTS)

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
    script: WorldScript = field(default_factory=WorldScript)
    """The world's timed edits (``events:``); empty for a world that does not change by itself."""


def _describe(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = list(first["loc"])
    if loc[:1] == ["walls"] and len(loc) > 2 and loc[2] in _WALL_FORMS:
        del loc[2]
    where = ".".join(str(part) for part in loc) or "(top level)"
    got = first.get("input")
    shown = "" if isinstance(got, dict | list) else f", got {got!r}"
    msg = first["msg"].lower().removeprefix("value error, ")
    return f"{source}: {where}: {msg}{shown}"


def _check_sizes(spec: _WorldFile, source: str) -> None:
    """Refuse a world beyond the limits, and two obstacles of one name, naming the key."""
    walls = len(spec.walls) + sum(len(ob.corners) if len(ob.corners) > 2 else 1 for ob in spec.obstacles)
    if walls > MAX_WALLS:
        raise SituatedError(
            f"{source}: walls and obstacles: {walls:,} walls; a world may hold at most {MAX_WALLS:,}"
        )
    if len(spec.locations) > MAX_LOCATIONS:
        raise SituatedError(
            f"{source}: locations: {len(spec.locations):,}; a world may hold at most {MAX_LOCATIONS:,}"
        )
    named: dict[str, int] = {}
    for i, ob in enumerate(spec.obstacles):
        if ob.name is None:
            continue
        first = named.setdefault(ob.name, i)
        if first != i:
            again = f"there is already an obstacle named {ob.name!r} (obstacles.{first})"
            raise SituatedError(f"{source}: obstacles.{i}.name: {again}")


def _world(spec: _WorldFile) -> World:
    """The file's walls, locations and start: segments named ``wall-0``, ... in order, then named walls."""
    world = World(
        [Segment(Point(*w[0]), Point(*w[1])) for w in spec.walls if not isinstance(w, _NamedWall)],
        {name: Point(*xy) for name, xy in spec.locations.items()},
        Pose(spec.start.x, spec.start.y, spec.start.heading),
    )
    plain = [i for i, w in enumerate(spec.walls) if not isinstance(w, _NamedWall)]
    named: dict[str, int] = {}
    for i, w in enumerate(spec.walls):
        if isinstance(w, _NamedWall):
            if w.id in named:
                raise SituatedError(f"walls.{i}.id: walls.{named[w.id]} is already called {w.id!r}")
            if w.id in world.walls:
                k = int(w.id.removeprefix("wall-"))
                raise SituatedError(
                    f"walls.{i}.id: {w.id!r} is the id of the plain segment walls.{plain[k]}"
                    f" (plain segments are wall-0, wall-1, ... in order); give this wall another id"
                )
            named[w.id] = i
            world.add_wall(Point(*w.wall[0]), Point(*w.wall[1]), w.id)
    return world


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
    _check_sizes(spec, source)
    for i, name in enumerate(spec.plan):
        if name not in spec.locations:
            known = ", ".join(sorted(spec.locations)) or "none"
            raise SituatedError(f"{source}: plan.{i}: unknown location {name!r} (the world has: {known})")
    try:
        world = _world(spec)
        for ob in spec.obstacles:
            world.add_obstacle(ob.corners, ob.name)
        body = BodyConfig(**spec.robot.model_dump())
        middle = MiddleConfig(**spec.controller.model_dump())
    except SituatedError as err:  # the schema should have caught it; still name the file
        raise SituatedError(f"{source}: {err}") from None
    script = WorldScript(tuple(e.to_event() for e in spec.events))
    problem = check_script(world.walls, world.locations, script)
    if problem is not None:
        raise SituatedError(f"{source}: {problem}")
    return Scenario(world, tuple(spec.plan), body, middle, source, script)


def _read(path: Path) -> str:
    """The file's text: a regular file of at most ``MAX_WORLD_FILE_BYTES`` (a FIFO or device is refused)."""
    if not path.exists() and not path.is_symlink():
        shipped = ", ".join(SHIPPED_WORLDS)
        raise SituatedError(f"{path}: no such world file (shipped worlds: {shipped})")
    return read_input(path, what="world file", limit=MAX_WORLD_FILE_BYTES)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped world by name (see :data:`SHIPPED_WORLDS`) or a YAML world file by path."""
    if isinstance(name_or_path, str) and name_or_path in SHIPPED_WORLDS:
        text = resources.files("situated.delivery.worlds").joinpath(f"{name_or_path}.yaml").read_text("utf-8")
        source = f"{name_or_path} (shipped)"
    else:
        path = Path(name_or_path)
        source = str(path)
        text = _read(path)
    return parse_scenario(load_yaml(text, source), source)
