"""The messages a page may send to the server, validated before anything acts on them.

Every message is one JSON object with a ``type``. It is checked for its
schema (no unknown keys, the right types), its size, finite numbers within
:data:`MAX_COORDINATE`, and names that exist in the world or the hierarchy at
the moment it arrives. A message that fails is answered with an error and
changes nothing.
"""

from __future__ import annotations

import json
from collections.abc import Collection
from dataclasses import dataclass
from typing import Annotated, Literal, TypeAlias

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    model_validator,
)

from situated.delivery.bundle import MAX_PROGRAM_BYTES
from situated.errors import SituatedError
from situated.world import MAX_LOCATIONS, World

__all__ = [
    "MAX_COORDINATE",
    "MAX_MESSAGE_BYTES",
    "MAX_PLAN",
    "MAX_PROGRAM_MESSAGE_BYTES",
    "MAX_STEP_TICKS",
    "MAX_TIMELINE_ROWS",
    "Message",
    "PlanSet",
    "ProtocolError",
    "RulesApply",
    "RulesGet",
    "parse_edit",
    "parse_message",
    "ref_of",
]

#: Longest message accepted, in bytes of UTF-8.
MAX_MESSAGE_BYTES = 16 * 1024
#: Longest ``rules_apply`` message, the only kind allowed past :data:`MAX_MESSAGE_BYTES`: a program of
#: at most :data:`~situated.delivery.bundle.MAX_PROGRAM_BYTES`, each byte escaped at most once in JSON.
MAX_PROGRAM_MESSAGE_BYTES = 2 * MAX_PROGRAM_BYTES + 1024
#: Largest absolute coordinate accepted for walls and locations.
MAX_COORDINATE = 1e6
#: Most ticks one "step" message may run (they run before the server answers anyone else).
MAX_STEP_TICKS = 10_000
#: Most rows one timeline request may ask for (a page shows a few dozen; each row takes the server ~50 µs).
MAX_TIMELINE_ROWS = 200
#: Longest plan the editor may build.
MAX_PLAN = 200
#: The latest tick a page may seek to.
MAX_SEEK_TICK = 10**12
#: Fastest speed a page may ask for, in ticks per second; ``null`` means as fast as possible.
MAX_SPEED = 1e6

Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE, strict=True)]
XY = tuple[Coordinate, Coordinate]
# Printable names without control characters: the world files allow any string key.
Name = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[^\x00-\x1f\x7f]+$")]
Index = Annotated[int, Field(ge=0, lt=MAX_PLAN, strict=True)]


class ProtocolError(SituatedError):
    """A message from a page was malformed, too big, or named something that does not exist."""


@dataclass(frozen=True, slots=True)
class Context:
    """What a message is checked against: the live world and the hierarchy's level names."""

    world: World
    levels: Collection[str]


def _context(info: ValidationInfo) -> Context:
    ctx = info.context
    if not isinstance(ctx, Context):  # pragma: no cover - parse_message always passes one
        raise TypeError("messages are validated with a protocol Context")
    return ctx


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    ref: Annotated[int, Field(ge=0, le=2**31, strict=True)] | None = None
    """Echoed in the error, if any, so a page can tell which of its messages failed."""


class Play(_Message):
    """Run the simulation at the current speed."""

    type: Literal["play"]


class Pause(_Message):
    """Stop running; the world can still be edited."""

    type: Literal["pause"]


class Step(_Message):
    """Pause, then run exactly ``ticks`` ticks (fewer if the plan finishes)."""

    type: Literal["step"]
    ticks: Annotated[int, Field(ge=1, le=MAX_STEP_TICKS, strict=True)] = 1


class Reset(_Message):
    """Put the robot back at the start with its starting plan; world edits are kept."""

    type: Literal["reset"]


class Speed(_Message):
    """Ticks per second; ``None`` runs as fast as the machine can."""

    type: Literal["speed"]
    ticks_per_second: Annotated[float, Field(gt=0, le=MAX_SPEED, allow_inf_nan=False)] | None


class AddWall(_Message):
    """A new wall segment; ``id`` names it (``None``: the world picks a free ``wall-N``).

    The server logs each wall a page adds with the id it was given, so that the edit made again
    (a step back's, a replay's, an exported scenario's event) makes the same wall.
    """

    type: Literal["add_wall"]
    start: XY
    end: XY
    id: Name | None = None

    @model_validator(mode="after")
    def _new(self, info: ValidationInfo) -> AddWall:
        if self.id is not None and self.id in _context(info).world.walls:
            raise ValueError(f"there is already a wall {self.id!r}")
        return self


class _NamedWall(_Message):
    id: Name

    @model_validator(mode="after")
    def _exists(self, info: ValidationInfo) -> _NamedWall:
        if self.id not in _context(info).world.walls:
            raise ValueError(f"unknown wall {self.id!r}")
        return self


class MoveWall(_NamedWall):
    """Move a wall to new end points (dragging the wall or one of its ends)."""

    type: Literal["move_wall"]
    start: XY
    end: XY


class RemoveWall(_NamedWall):
    """Delete a wall."""

    type: Literal["remove_wall"]


class AddLocation(_Message):
    """A new named location."""

    type: Literal["add_location"]
    name: Name
    at: XY

    @model_validator(mode="after")
    def _new(self, info: ValidationInfo) -> AddLocation:
        if self.name in _context(info).world.locations:
            raise ValueError(f"there is already a location {self.name!r}")
        return self


class _NamedLocation(_Message):
    name: Name

    @model_validator(mode="after")
    def _exists(self, info: ValidationInfo) -> _NamedLocation:
        locations = _context(info).world.locations
        if self.name not in locations:
            known = ", ".join(sorted(locations)) or "none"
            raise ValueError(f"unknown location {self.name!r} (the world has: {known})")
        return self


class MoveLocation(_NamedLocation):
    """Move a location; a robot heading for it heads for the new place at the next tick."""

    type: Literal["move_location"]
    at: XY


class RemoveLocation(_NamedLocation):
    """Delete a location (refused while it is in the plan)."""

    type: Literal["remove_location"]


class PlanInsert(_NamedLocation):
    """Put a location into the plan at ``index`` (the end when ``None``); index 0 is the current goal."""

    type: Literal["plan_insert"]
    index: Index | None = None


class PlanRemove(_Message):
    """Take the plan's entry at ``index`` out; ``name`` must be what is there now."""

    type: Literal["plan_remove"]
    index: Index
    name: Name


class PlanMove(_Message):
    """Move the plan's entry at ``index`` (which must be ``name``) to position ``to``."""

    type: Literal["plan_move"]
    index: Index
    name: Name
    to: Index


class PlanSet(_Message):
    """Make ``names`` the plan: the first is the current goal, the rest ``to_do``.

    The server logs the plan editor's edits in this form, the plan as the edit left it,
    so that the edit made again at its tick gives the same plan.
    """

    type: Literal["plan_set"]
    # A plan as long as the world's (a recording's may be): a page's message is bounded by its size.
    names: Annotated[list[Name], Field(max_length=MAX_LOCATIONS)]

    @model_validator(mode="after")
    def _exist(self, info: ValidationInfo) -> PlanSet:
        locations = _context(info).world.locations
        for i, name in enumerate(self.names):
            if name not in locations:
                raise ValueError(f"names.{i}: unknown location {name!r}")
        return self


class Timeline(_Message):
    """Ask for ``count`` rows of a level's traces from row ``first_row`` (0: its first tick still kept).

    ``first_row`` ``None`` asks for the newest ``count`` rows, as a timeline following the run shows them.
    """

    type: Literal["timeline"]
    level: Name
    first_row: Annotated[int, Field(ge=0, strict=True)] | None
    count: Annotated[int, Field(ge=1, le=MAX_TIMELINE_ROWS, strict=True)]

    @model_validator(mode="after")
    def _exists(self, info: ValidationInfo) -> Timeline:
        levels = _context(info).levels
        if self.level not in levels:
            raise ValueError(f"unknown level {self.level!r} (the hierarchy has: {', '.join(levels)})")
        return self


class RulesGet(_Message):
    """Ask for the rule layers' programs (with the rules controller)."""

    type: Literal["rules_get"]


class RulesApply(_Message):
    """Check a layer's program as ``situated rules check`` does; with no errors, run it from the next tick."""

    type: Literal["rules_apply"]
    layer: Literal["middle", "top"]
    text: Annotated[str, Field(max_length=MAX_PROGRAM_BYTES, strict=True)]


class Seek(_Message):
    """Pause, then go to ``tick``: back (through the session's snapshots) or forward (by running)."""

    type: Literal["seek"]
    tick: Annotated[int, Field(ge=0, le=MAX_SEEK_TICK, strict=True)]


Message: TypeAlias = Annotated[
    Play
    | Pause
    | Step
    | Reset
    | Speed
    | AddWall
    | MoveWall
    | RemoveWall
    | AddLocation
    | MoveLocation
    | RemoveLocation
    | PlanInsert
    | PlanRemove
    | PlanMove
    | PlanSet
    | Timeline
    | RulesGet
    | RulesApply
    | Seek,
    Field(discriminator="type"),
]

_ADAPTER: TypeAdapter[Message] = TypeAdapter(Message)


def _describe(err: ValidationError) -> str:
    first = err.errors(include_url=False)[0]
    where = ".".join(str(part) for part in first["loc"][1:])  # the first part is the message type's tag
    msg = str(first["msg"])
    if first["type"] == "union_tag_invalid":
        return f"unknown message type (expected one of: {first['ctx']['expected_tags']})"
    if first["type"] == "union_tag_not_found":
        return "a message needs a 'type'"
    msg = msg.removeprefix("Value error, ")
    msg = msg[:1].lower() + msg[1:]
    return f"{where}: {msg}" if where else msg


def ref_of(text: str | bytes) -> int | None:
    """The ``ref`` of a message that failed validation, if one can be read, to echo in the error."""
    if len(text) > MAX_PROGRAM_MESSAGE_BYTES:
        return None
    try:
        data = json.loads(text)
    except (ValueError, RecursionError):
        return None
    ref = data.get("ref") if isinstance(data, dict) else None
    return ref if isinstance(ref, int) and not isinstance(ref, bool) and 0 <= ref <= 2**31 else None


def _too_long(size: int) -> ProtocolError:
    bound = f"at most {MAX_MESSAGE_BYTES}, or {MAX_PROGRAM_MESSAGE_BYTES} for a rule program (rules_apply)"
    return ProtocolError(f"message too long: {size} bytes, {bound}")


def parse_edit(data: object, world: World, levels: Collection[str]) -> Message:
    """Validate a message already read from JSON (a recording's edit) as :func:`parse_message` does.

    The size bound is the recording's, not a page message's: a plan set may name thousands of locations.
    """
    try:
        return _ADAPTER.validate_python(data, context=Context(world, levels))
    except ValidationError as err:
        raise ProtocolError(_describe(err)) from None


def parse_message(text: str | bytes, world: World, levels: Collection[str]) -> Message:
    """Validate one message from a page against the live ``world`` and the hierarchy's ``levels``.

    Raises :class:`ProtocolError` with a one-line reason.
    """
    size = len(text) if isinstance(text, bytes) else len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_PROGRAM_MESSAGE_BYTES:
        raise _too_long(size)
    try:
        message = _ADAPTER.validate_json(text, context=Context(world, levels))
    except ValidationError as err:
        if size > MAX_MESSAGE_BYTES and err.errors()[0]["loc"][:1] != ("rules_apply",):
            raise _too_long(size) from None
        if err.errors()[0]["type"] == "json_invalid":
            raise ProtocolError("malformed JSON") from None
        raise ProtocolError(_describe(err)) from None
    if size > MAX_MESSAGE_BYTES and not isinstance(message, RulesApply):
        raise _too_long(size)
    return message
