"""Scripted worlds: timed edits of a :class:`~situated.world.World`, applied on the same tick by every engine.

A script is a tuple of :class:`ScriptEvent`, each an edit and when it happens:
once at a tick, or every so many ticks from a first tick until a last one.
An event at tick ``t`` is applied before the body senses at tick ``t``: the
robot's percepts at ``t``, and everything decided from them, see the edited
world. Events due at one tick are applied in the order the script lists them.

The edits go through the world's public edit methods, so a single robot, the
batched engine and the environments all see the same walls and locations.
Only moves may repeat: a repeated event never adds anything, so no script
makes a world grow while it runs.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Final

from situated.errors import SituatedError
from situated.geometry import Point, Segment
from situated.trace import FIRST_TICK
from situated.world import MAX_LOCATIONS, MAX_WALLS, World

__all__ = [
    "MAX_EVENTS",
    "MAX_TICK",
    "AddLocation",
    "AddObstacle",
    "AddWall",
    "Changes",
    "FollowPath",
    "MoveLocation",
    "MoveWall",
    "RemoveLocation",
    "RemoveObstacle",
    "RemoveWall",
    "ScriptEvent",
    "ScriptPlayer",
    "WorldEdit",
    "WorldScript",
    "check_script",
    "describe",
    "scripted_column",
]

#: The most events a script may hold.
MAX_EVENTS: Final = 100_000
#: The latest tick an event may name.
MAX_TICK: Final = 10**12


@dataclass(frozen=True, slots=True)
class AddWall:
    """Add the wall ``id`` from ``start`` to ``end``."""

    id: str
    start: Point
    end: Point


@dataclass(frozen=True, slots=True)
class MoveWall:
    """Move the wall ``id`` to new endpoints."""

    id: str
    start: Point
    end: Point


@dataclass(frozen=True, slots=True)
class RemoveWall:
    """Remove the wall ``id``."""

    id: str


@dataclass(frozen=True, slots=True)
class AddObstacle:
    """Add the polygon ``name`` (its edges are the walls ``name.0``, ``name.1``, ...)."""

    name: str
    corners: tuple[Point, ...]

    @property
    def edges(self) -> int:
        """How many walls the obstacle is (two corners make one)."""
        return len(self.corners) if len(self.corners) > 2 else 1


@dataclass(frozen=True, slots=True)
class RemoveObstacle:
    """Remove the obstacle ``name``: every wall ``name.0``, ``name.1``, ...."""

    name: str


@dataclass(frozen=True, slots=True)
class AddLocation:
    """Create the location ``name``."""

    name: str
    position: Point


@dataclass(frozen=True, slots=True)
class MoveLocation:
    """Move the location ``name``."""

    name: str
    position: Point


@dataclass(frozen=True, slots=True)
class RemoveLocation:
    """Remove the location ``name``."""

    name: str


@dataclass(frozen=True, slots=True)
class FollowPath:
    """Move the location ``name`` along the polyline ``path`` at ``speed`` units per tick: a moving target.

    At the event's first tick the location is at the path's first point; it
    stops at the last one, or with ``back_and_forth`` turns back and forth
    along the path for as long as the event repeats.
    """

    name: str
    path: tuple[Point, ...]
    speed: float
    back_and_forth: bool = False
    # The distance along the path at each of its points, computed once.
    _along: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Measure the path once: a position costs a search, not a walk along every segment."""
        pts = self.path
        if not pts:
            raise SituatedError("a path needs at least one point")
        along = [0.0]
        for a, b in itertools.pairwise(pts):
            along.append(along[-1] + math.hypot(b.x - a.x, b.y - a.y))
        object.__setattr__(self, "_along", tuple(along))

    def position(self, ticks: int) -> Point:
        """Where the location is ``ticks`` ticks after the event's first tick."""
        along, pts = self._along, self.path
        total = along[-1]
        d = self.speed * ticks
        if total == 0.0:
            return pts[0]
        if self.back_and_forth:
            d = math.fmod(d, 2.0 * total)
            if d > total:
                d = 2.0 * total - d
        if d >= total:
            return pts[-1]
        k = bisect.bisect_right(along, d) - 1  # the segment from point k, where along[k] <= d < along[k + 1]
        a, b = pts[k], pts[k + 1]
        u = (d - along[k]) / (along[k + 1] - along[k])
        return Point(a.x + (b.x - a.x) * u, a.y + (b.y - a.y) * u)


WorldEdit = (
    AddWall
    | MoveWall
    | RemoveWall
    | AddObstacle
    | RemoveObstacle
    | AddLocation
    | MoveLocation
    | RemoveLocation
    | FollowPath
)
#: The edits that may repeat: they move what exists and add nothing.
_REPEATABLE: Final = (MoveWall, MoveLocation, FollowPath)


@dataclass(frozen=True, slots=True)
class ScriptEvent:
    """``edit`` at tick ``first``, and, with ``every``, every ``every`` ticks after it up to ``until``."""

    edit: WorldEdit
    first: int
    every: int | None = None
    until: int | None = None
    """The last tick the event may happen at; ``None`` for as long as the run lasts."""

    def __post_init__(self) -> None:
        """Refuse ticks out of range and repeated edits that would add or remove."""
        if not FIRST_TICK <= self.first <= MAX_TICK:
            raise SituatedError(
                f"an event's tick must be from {FIRST_TICK} to {MAX_TICK:,}, got {self.first}"
            )
        if self.every is not None and not 1 <= self.every <= MAX_TICK:
            raise SituatedError(f"every: expected a number of ticks from 1 to {MAX_TICK:,}, got {self.every}")
        if self.until is not None and self.until < self.first:
            raise SituatedError(f"until: tick {self.until} is before the first tick {self.first}")
        if self.every is not None and not isinstance(self.edit, _REPEATABLE):
            raise SituatedError("every: only move_wall, move_location and follow may repeat")

    def happens_at(self, tick: int) -> bool:
        """Whether the event is applied before tick ``tick``."""
        if self.every is None:
            return tick == self.first
        return (
            self.first <= tick
            and (self.until is None or tick <= self.until)
            and (tick - self.first) % self.every == 0
        )

    def next_after(self, tick: int) -> int | None:
        """The first tick after ``tick`` at which the event happens, or ``None``."""
        if tick < self.first:
            return self.first
        if self.every is None:
            return None
        t = self.first + ((tick - self.first) // self.every + 1) * self.every
        return t if self.until is None or t <= self.until else None

    def last(self) -> int | None:
        """The last tick the event happens at (``None``: it never stops)."""
        if self.every is None:
            return self.first
        if self.until is None:
            return None
        return self.first + (self.until - self.first) // self.every * self.every


@dataclass(frozen=True, slots=True)
class WorldScript:
    """A world's timed edits, in the order they are listed (which orders those due at one tick)."""

    events: tuple[ScriptEvent, ...] = ()

    def __post_init__(self) -> None:
        """Refuse more than :data:`MAX_EVENTS` events."""
        if len(self.events) > MAX_EVENTS:
            raise SituatedError(f"events: {len(self.events):,}; a script may hold at most {MAX_EVENTS:,}")

    def __bool__(self) -> bool:
        """Whether the script has any event."""
        return bool(self.events)

    def next_after(self, tick: int) -> int | None:
        """The first tick after ``tick`` with an event, or ``None``."""
        ticks = [t for e in self.events if (t := e.next_after(tick)) is not None]
        return min(ticks) if ticks else None

    def schedule(self, first: int, last: int) -> list[tuple[int, int]]:
        """The (tick, index) of every event from tick ``first`` to ``last``, in the order they are applied."""
        out: list[tuple[int, int]] = []
        for i, e in enumerate(self.events):
            t: int | None = e.first if e.first >= first else e.next_after(first - 1)
            while t is not None and t <= last:
                out.append((t, i))
                t = e.next_after(t)
        out.sort()
        return out


@dataclass(frozen=True, slots=True)
class Changes:
    """What one tick's events changed: wall ids and location names (each at most once)."""

    walls: tuple[str, ...] = ()
    locations: tuple[str, ...] = ()


_NO_CHANGES: Final = Changes()


def _wall_ids(edit: WorldEdit, world: World) -> list[str]:
    if isinstance(edit, AddWall | MoveWall | RemoveWall):
        return [edit.id]
    if isinstance(edit, AddObstacle):
        return [f"{edit.name}.{i}" for i in range(edit.edges)]
    if isinstance(edit, RemoveObstacle):
        ids: list[str] = []
        while f"{edit.name}.{len(ids)}" in world.walls:
            ids.append(f"{edit.name}.{len(ids)}")
        return ids
    return []


def _apply(edit: WorldEdit, world: World, ticks_since_first: int) -> None:  # noqa: C901 - one branch per edit
    """Make ``edit`` through the world's public edit methods."""
    if isinstance(edit, AddWall):
        world.add_wall(edit.start, edit.end, edit.id)
    elif isinstance(edit, MoveWall):
        world.move_wall(edit.id, edit.start, edit.end)
    elif isinstance(edit, RemoveWall):
        world.remove_wall(edit.id)
    elif isinstance(edit, AddObstacle):
        world.add_obstacle(edit.corners, edit.name)
    elif isinstance(edit, RemoveObstacle):
        ids = _wall_ids(edit, world)
        if not ids:
            raise SituatedError(f"unknown obstacle {edit.name!r}")
        for wall_id in ids:
            world.remove_wall(wall_id)
    elif isinstance(edit, AddLocation):
        if edit.name in world.locations:
            raise SituatedError(f"there is already a location {edit.name!r}")
        world.set_location(edit.name, edit.position)
    elif isinstance(edit, MoveLocation):
        world.location(edit.name)
        world.set_location(edit.name, edit.position)
    elif isinstance(edit, RemoveLocation):
        world.remove_location(edit.name)
    else:
        world.location(edit.name)
        world.set_location(edit.name, edit.position(ticks_since_first))


class ScriptPlayer:
    """Plays a script on a world: :meth:`reset` before tick 1, :meth:`advance` before each later tick.

    The player remembers what each wall and location its events touched was
    before they first touched it, and :meth:`reset` puts those back (through
    the public edit methods), so a run can start again; other edits, such as
    a viewer's, stay. A strict player (the default) raises when an event
    cannot be made; one that is not skips it and notes why in :attr:`skipped`.
    """

    def __init__(self, world: World, script: WorldScript, *, strict: bool = True) -> None:
        """Play ``script`` on ``world``, whose present walls and locations are its start."""
        self.world = world
        self.script = script
        self.strict = strict
        #: The latest events skipped by a player that is not strict: (tick, index, why).
        self.skipped: deque[tuple[int, int, str]] = deque(maxlen=100)
        # Walls and locations as they were before the events first touched them (None: absent).
        self._walls_before: dict[str, Segment | None] = {}
        self._locations_before: dict[str, Point | None] = {}
        self._once: dict[int, list[int]] = {}
        self._repeating: list[int] = []
        for i, e in enumerate(script.events):
            if e.every is None:
                self._once.setdefault(e.first, []).append(i)
            else:
                self._repeating.append(i)
        #: The last tick whose events have been applied.
        self.tick = FIRST_TICK - 1

    def reset(self) -> Changes:
        """Undo the events' edits, then apply the events of the first tick; say what changed."""
        undone = self.undo()
        self.tick = FIRST_TICK - 1
        applied = self.advance(FIRST_TICK)
        walls = dict.fromkeys((*undone.walls, *applied.walls))
        locations = dict.fromkeys((*undone.locations, *applied.locations))
        return Changes(tuple(walls), tuple(locations))

    def undo(self) -> Changes:
        """Put back what the events touched as it was before them; say what changed."""
        world = self.world
        walls, self._walls_before = self._walls_before, {}
        locations, self._locations_before = self._locations_before, {}
        for wall_id, seg in walls.items():
            now = world.walls.get(wall_id)
            if seg is None:
                if now is not None:
                    world.remove_wall(wall_id)
            elif now is None:
                world.add_wall(seg.start, seg.end, wall_id)
            elif now != seg:
                world.move_wall(wall_id, seg.start, seg.end)
        for name, p in locations.items():
            if p is None:
                if name in world.locations:
                    world.remove_location(name)
            elif world.locations.get(name) != p:
                world.set_location(name, p)
        return Changes(tuple(walls), tuple(locations))

    def due(self, tick: int) -> list[int]:
        """The indices of the events applied before ``tick``, in order."""
        once = self._once.get(tick)
        events = self.script.events
        repeating = [i for i in self._repeating if events[i].happens_at(tick)]
        if not repeating:
            return once or []
        return sorted((once or []) + repeating)

    def _remember(self, edit: WorldEdit, walls: dict[str, None], locations: dict[str, None]) -> None:
        """Note what ``edit`` touches in ``walls`` and ``locations``, and what it was before any event."""
        world = self.world
        for wall_id in _wall_ids(edit, world):
            walls[wall_id] = None
            if wall_id not in self._walls_before:
                self._walls_before[wall_id] = world.walls.get(wall_id)
        if isinstance(edit, AddLocation | MoveLocation | RemoveLocation | FollowPath):
            locations[edit.name] = None
            if edit.name not in self._locations_before:
                self._locations_before[edit.name] = world.locations.get(edit.name)

    def advance(self, tick: int) -> Changes:
        """Apply the events of every tick after the last one applied, up to ``tick``; say what changed."""
        if tick <= self.tick:
            return _NO_CHANGES
        if tick == self.tick + 1:
            indices = [(tick, i) for i in self.due(tick)]
        else:
            indices = self.script.schedule(self.tick + 1, tick)
        self.tick = tick
        if not indices:
            return _NO_CHANGES
        walls: dict[str, None] = {}
        locations: dict[str, None] = {}
        world = self.world
        events = self.script.events
        for t, i in indices:
            e = events[i]
            edit = e.edit
            self._remember(edit, walls, locations)
            try:
                _apply(edit, world, t - e.first)
            except SituatedError as err:
                if self.strict:
                    raise SituatedError(f"events.{i} at tick {t}: {err}") from None
                self.skipped.append((t, i, str(err)))
        return Changes(tuple(walls), tuple(locations))


def describe(edit: WorldEdit) -> str:
    """The edit in a few words, as a world file names it."""
    target = edit.id if isinstance(edit, AddWall | MoveWall | RemoveWall) else edit.name
    return f"{_key(edit)} {target}"


def scripted_column(body: object) -> Callable[[int], str] | None:
    """For a viewer: ``body``'s events at a tick, in words, or ``None`` for a body with no script.

    It also makes the body's player lenient (not strict), since a viewer's own
    edits may take away what an event needs.
    """
    player = getattr(body, "player", None)
    if not isinstance(player, ScriptPlayer) or not player.script:
        return None
    player.strict = False
    events = player.script.events
    return lambda tick: "; ".join(describe(events[i].edit) for i in player.due(tick))


# -- checking a script against its world before it runs ------------------------------------------------


def _key(edit: WorldEdit) -> str:
    return {
        AddWall: "add_wall",
        MoveWall: "move_wall",
        RemoveWall: "remove_wall",
        AddObstacle: "add_obstacle",
        RemoveObstacle: "remove_obstacle",
        AddLocation: "add_location",
        MoveLocation: "move_location",
        RemoveLocation: "remove_location",
        FollowPath: "follow",
    }[type(edit)]


def check_script(walls: Iterable[str], locations: Iterable[str], script: WorldScript) -> str | None:  # noqa: C901, PLR0911, PLR0912 - one branch per edit
    """Whether ``script`` can run on a world with these wall ids and locations: ``None``, or what is wrong.

    The script is played on the names alone (no geometry), in the order the
    events happen; the problem names the event's key (``events.3.move_wall.id:
    ...``). An event that repeats needs what it moves for as long as it repeats.
    """
    have_walls = set(walls)
    obstacles: dict[str, int] = {}
    for wall_id in have_walls:
        name, dot, last_part = wall_id.rpartition(".")
        if dot and last_part == "0":
            obstacles[name] = 0
    for name, edges in list(obstacles.items()):
        count = edges
        while f"{name}.{count}" in have_walls:
            count += 1
        obstacles[name] = count
    have_locations = set(locations)
    events = script.events
    # One-shot events in the order they happen; each repeating one is checked at its first tick,
    # and against every removal while it still repeats.
    order = sorted((e.first, i) for i, e in enumerate(events))
    repeating = [i for i, e in enumerate(events) if e.every is not None]

    def gone(name: str, tick: int, index: int, *, wall: bool) -> str | None:
        for j in repeating:
            e = events[j]
            target = e.edit.id if isinstance(e.edit, MoveWall) else e.edit.name  # type: ignore[union-attr]
            if wall != isinstance(e.edit, MoveWall) or target != name:
                continue
            last = e.last()
            started = e.first < tick or (e.first == tick and j < index)
            if started and (last is None or last > tick or (last == tick and j > index)):
                return f"events.{j} moves {name!r} after events.{index} removes it at tick {tick}"
        return None

    for tick, i in order:
        edit = events[i].edit
        where = f"events.{i}.{_key(edit)}"
        if isinstance(edit, AddWall):
            if edit.id in have_walls:
                return f"{where}.id: there is already a wall {edit.id!r} at tick {tick}"
            have_walls.add(edit.id)
        elif isinstance(edit, MoveWall | RemoveWall):
            if edit.id not in have_walls:
                return f"{where}.id: unknown wall {edit.id!r} at tick {tick}"
            if isinstance(edit, RemoveWall):
                have_walls.discard(edit.id)
                if (problem := gone(edit.id, tick, i, wall=True)) is not None:
                    return f"{where}.id: {problem}"
        elif isinstance(edit, AddObstacle):
            if edit.name in obstacles or any(f"{edit.name}.{k}" in have_walls for k in range(edit.edges)):
                return (
                    f"{where}.name: there is already an obstacle (or wall) named {edit.name!r} at tick {tick}"
                )
            obstacles[edit.name] = edit.edges
            have_walls.update(f"{edit.name}.{k}" for k in range(edit.edges))
        elif isinstance(edit, RemoveObstacle):
            if edit.name not in obstacles:
                return f"{where}.name: unknown obstacle {edit.name!r} at tick {tick}"
            count = obstacles.pop(edit.name)
            have_walls.difference_update(f"{edit.name}.{k}" for k in range(count))
        elif isinstance(edit, AddLocation):
            if edit.name in have_locations:
                return f"{where}.name: there is already a location {edit.name!r} at tick {tick}"
            have_locations.add(edit.name)
        elif isinstance(edit, RemoveLocation):
            if edit.name not in have_locations:
                return f"{where}.name: unknown location {edit.name!r} at tick {tick}"
            have_locations.discard(edit.name)
            if (problem := gone(edit.name, tick, i, wall=False)) is not None:
                return f"{where}.name: {problem}"
        elif edit.name not in have_locations:
            return f"{where}.name: unknown location {edit.name!r} at tick {tick}"
        if len(have_walls) > MAX_WALLS:
            return f"{where}: the world would hold {len(have_walls):,} walls; at most {MAX_WALLS:,}"
        if len(have_locations) > MAX_LOCATIONS:
            return (
                f"{where}: the world would hold {len(have_locations):,} locations; at most {MAX_LOCATIONS:,}"
            )
    return None
