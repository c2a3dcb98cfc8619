"""The batched engine: many delivery robots stepped in lockstep by a compiled kernel."""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from situated.delivery import BodyConfig, MiddleConfig, Steer
from situated.errors import SituatedError
from situated.geometry import Segment
from situated.world import Pose, World
from situated.world_script import (
    AddLocation,
    Changes,
    FollowPath,
    MoveLocation,
    RemoveLocation,
    ScriptPlayer,
    WorldScript,
)

from . import _kernel as k

__all__ = ["Batch", "Event", "EventKind", "Events", "Outcome", "RobotSpec", "TieKind", "wall_index"]

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
I8 = npt.NDArray[np.int8]
Bools = npt.NDArray[np.bool_]

#: The steering commands by the codes in :attr:`Batch.commands` (-1 is no command).
COMMANDS = (Steer.LEFT, Steer.STRAIGHT, Steer.RIGHT)
_MAX_CELLS = 4_000_000  # per world; a sparse, huge world gets coarser cells instead
_WINDOW_FROM = 1 << 18  # cells; a grid over all walls larger than this covers only those near the robots
_MARGIN_CELLS = 128  # cells of grid at least round the robots and their locations, when it does
_SORT_FROM = 256  # robots; fewer share little, and the sort would cost more than it saves
_CELL_PER_REACH = 0.5  # cells half the whisker's reach: fewer candidates a query, and more empty cells
# Room for wall rows beyond those in use, that scripted edits write the cells they touch into; the grid
# is built afresh once the rows left behind outnumber the live ones.
_SPARE_SHARE = 4
_SPARE_FROM = 4096
_RESORT_TICKS = 500  # ticks an order of the robots by cell is kept for (see Batch._order)
# Cell versions one call may hold (see Batch._fold): a call whose edits would rewrite more cells ends sooner.
_MAX_VERSIONS = 1 << 20
_LAST_TICK = np.iinfo(np.int64).max  # the first tick of the version that ends a cell's list
_LOCATION_EDITS = (AddLocation, MoveLocation, RemoveLocation, FollowPath)


class EventKind(IntFlag):
    """What happened to a robot at a tick; flags, so ``stop_on`` can name several."""

    ARRIVED = k.EV_ARRIVED
    """The middle layer reported arrival at the previous goal (the location is given)."""
    GAVE_UP = k.EV_GAVE_UP
    """The middle layer gave up on the leg (the location is given)."""
    CRASHED = k.EV_CRASHED
    """The top layer saw the crash; the robot stops (the move that crashed was the tick before)."""
    DONE = k.EV_DONE
    """The plan is finished: its last location reached or given up on."""
    TIMED_OUT = k.EV_TIMED_OUT
    """The robot reached its tick limit with its plan unfinished."""
    TIE = k.EV_TIE
    """A decision came within 1e-9 of its threshold (first one per robot; see :attr:`Batch.tie_count`)."""
    WORLD_EDITED = k.EV_WORLD_EDITED
    """A scheduled edit was applied before this tick (robot -1)."""


class Outcome(IntEnum):
    """How a robot's episode ended."""

    RUNNING = k.OUT_RUNNING
    """Not ended yet."""
    DONE = k.OUT_DONE
    """Its plan is finished."""
    CRASHED = k.OUT_CRASHED
    """It crashed into a wall."""
    TIMED_OUT = k.OUT_TIMED_OUT
    """It reached its tick limit."""


class TieKind(IntEnum):
    """Which decision a tie was about."""

    WHISKER = k.TIE_WHISKER
    """The whisker passed within 1e-9 of a wall."""
    CRASH = k.TIE_CRASH
    """The move passed within 1e-9 of a wall."""
    STEER = k.TIE_STEER
    """The goal's bearing was within 1e-9 of the straight-ahead threshold (or of the back)."""
    ARRIVE = k.TIE_ARRIVE
    """The distance to the goal was within 1e-9 of the arrival threshold."""


_NOTHING = EventKind(0)


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """One robot of a batch: its plan, world, start pose and numbers."""

    plan: tuple[str, ...]
    world: int = 0
    """Index into the batch's worlds."""
    start: Pose | None = None
    """``None`` starts at the world's start pose."""
    body: BodyConfig = field(default_factory=BodyConfig)
    middle: MiddleConfig = field(default_factory=MiddleConfig)
    max_ticks: int = 5000
    """The tick at which an unfinished robot times out."""


class Event(NamedTuple):
    """One event, as :class:`Events` yields them."""

    tick: int
    robot: int
    """The robot's index; -1 for a world edit."""
    kind: EventKind
    location: str | None = None
    """The location reached or given up on."""
    tie: TieKind | None = None


@dataclass(frozen=True)
class Events:
    """Events in tick order (robot order within a tick), as parallel arrays."""

    tick: I64
    robot: I64
    kind: I64
    code: I64
    """The location's index for arrivals and give-ups, the :class:`TieKind` for ties, else -1."""
    names: tuple[str, ...]
    """Location names by index."""

    def __len__(self) -> int:
        """How many events."""
        return len(self.tick)

    def __iter__(self) -> Iterator[Event]:
        """Each event as an :class:`Event`."""
        for t, r, kind, code in zip(
            self.tick.tolist(), self.robot.tolist(), self.kind.tolist(), self.code.tolist(), strict=True
        ):
            ek = EventKind(kind)
            loc = self.names[code] if ek in (EventKind.ARRIVED | EventKind.GAVE_UP) else None
            yield Event(t, r, ek, loc, TieKind(code) if ek is EventKind.TIE else None)

    def of(self, kind: EventKind) -> Events:
        """Only the events of ``kind`` (which may combine several)."""
        keep = (self.kind & int(kind)) != 0
        return Events(self.tick[keep], self.robot[keep], self.kind[keep], self.code[keep], self.names)

    @staticmethod
    def concat(parts: Sequence[Events], names: tuple[str, ...]) -> Events:
        """Join event lists that follow each other in time."""
        if not parts:
            e = np.zeros(0, dtype=np.int64)
            return Events(e, e, e, e, names)
        return Events(
            np.concatenate([p.tick for p in parts]),
            np.concatenate([p.robot for p in parts]),
            np.concatenate([p.kind for p in parts]),
            np.concatenate([p.code for p in parts]),
            names,
        )


@dataclass
class _WorldIndex:
    world: World
    version: int = -1
    wall_table: object = None
    cells: I64 = field(default_factory=lambda: np.zeros((2, 3), dtype=np.int64))
    rows: F64 = field(default_factory=lambda: np.zeros((0, k.N_WALL)))
    grid: tuple[float, float, float, int, int] = (0.0, 0.0, 1.0, 0, 0)
    names: dict[str, int] = field(default_factory=dict)
    """Location name -> global index; append-only, so plans' indices stay valid."""
    player: ScriptPlayer | None = None
    segs: dict[str, Segment] = field(default_factory=dict)
    """The walls the grid holds, by id (kept for a scripted world, to patch the grid)."""
    move: float = 1.0
    whisker: float = 1.0


def _grid_shape(segs: F64, reach: float, around: F64) -> tuple[float, float, float, int, int]:
    """The grid (origin, cell, columns, rows) over the walls, or over those near ``around`` (x, y rows).

    Cells are ``reach * _CELL_PER_REACH`` wide. Where that makes more than
    ``_WINDOW_FROM`` of them over all the walls (a wall far away, or a huge
    one), the grid covers only the walls near the points ``around``, where the
    robots are and go; and a grid that would still have more than
    ``_MAX_CELLS`` (a sparse, huge world) gets coarser cells.
    """
    if segs.shape[0] == 0:
        return 0.0, 0.0, 1.0, 0, 0
    lox = float(min(segs[:, 0].min(), segs[:, 2].min())) - reach
    hix = float(max(segs[:, 0].max(), segs[:, 2].max())) + reach
    loy = float(min(segs[:, 1].min(), segs[:, 3].min())) - reach
    hiy = float(max(segs[:, 1].max(), segs[:, 3].max())) + reach
    cell = reach * _CELL_PER_REACH
    if (hix - lox) * (hiy - loy) / (cell * cell) > _WINDOW_FROM and around.shape[0]:
        ax0, ay0 = (float(v) for v in around.min(axis=0))
        ax1, ay1 = (float(v) for v in around.max(axis=0))
        margin = max(ax1 - ax0, ay1 - ay0, _MARGIN_CELLS * cell)
        box = (max(lox, ax0 - margin), min(hix, ax1 + margin), max(loy, ay0 - margin), min(hiy, ay1 + margin))
        if box[0] > box[1] or box[2] > box[3]:  # no wall near: a grid of empty cells where the robots are
            box = (ax0 - margin, ax1 + margin, ay0 - margin, ay1 + margin)
        lox, hix, loy, hiy = box
    if (hix - lox) * (hiy - loy) / (cell * cell) > _MAX_CELLS:
        cell = math.sqrt((hix - lox) * (hiy - loy) / _MAX_CELLS)
    ox, oy = lox - cell, loy - cell
    return ox, oy, cell, int((hix - ox) / cell) + 2, int((hiy - oy) / cell) + 2


def wall_index(
    world: World, move: float, whisker: float, around: F64 | None = None
) -> tuple[tuple[float, float, float, int, int], I64, F64]:
    """The world's walls by grid cell, for moves up to ``move`` long and whiskers up to ``whisker``.

    Returns the grid (origin x, origin y, cell size, columns, rows), each
    cell's (first wall row, end of its near rows) and the wall rows (see
    :func:`_kernel.build_grid`). A move is tested against its cell's near
    rows only, a whisker against all of them; outside the grid, against the
    walls that reach beyond it (the cell after the grid's). Where walls lie
    far apart, the grid covers the neighbourhood of the world's start and
    locations and of the points ``around`` (x, y rows), such as the robots'
    positions.
    """
    rows = world.wall_table.rows
    segs = np.asarray([r[:4] for r in rows], dtype=np.float64).reshape(len(rows), 4)
    # The same margin as the single-robot body: missing a wall is never an option.
    near = move * 1.01 + 1e-6
    reach = max(move, whisker) * 1.01 + 1e-6
    points = [(world.start.x, world.start.y), *((p.x, p.y) for p in world.locations.values())]
    spots = np.asarray(points, dtype=np.float64).reshape(len(points), 2)
    if around is not None:
        spots = np.concatenate([spots, np.asarray(around, dtype=np.float64).reshape(-1, 2)])
    grid = _grid_shape(segs, reach, spots)
    ox, oy, cell, nx, ny = grid
    if not nx:
        return grid, np.zeros((2, 3), dtype=np.int64), np.zeros((0, k.N_WALL))
    cells, walls, _ = k.build_grid(segs, reach, near, cell, ox, oy, nx, ny)
    return grid, cells, walls


class Batch:
    """N delivery robots, each with its own plan, start pose, numbers and world, stepped together.

    Every tick runs the delivery robot's three layers for every robot that is
    still going, exactly as :func:`situated.delivery.delivery_robot` under a
    :class:`situated.Runner` would (all layers at period 1): the same
    commands, the same positions, and a robot stops at the tick the runner's
    ``plan_finished`` would stop it. Worlds may be edited between calls to
    :meth:`run` (or by :meth:`schedule`); robots see the edit at the next tick.
    """

    def __init__(
        self,
        worlds: World | Sequence[World],
        robots: Sequence[RobotSpec],
        scripts: WorldScript | Sequence[WorldScript | None] | None = None,
    ) -> None:
        """Prepare ``robots`` in ``worlds``, all at tick 0; ``scripts`` are the worlds' events, if any.

        A script's events are played on its world as a :class:`situated.delivery.ScriptedBody`
        would play them: those of tick ``t`` before the robots sense at ``t``.
        """
        self.worlds = (worlds,) if isinstance(worlds, World) else tuple(worlds)
        if not self.worlds:
            raise SituatedError("a batch needs at least one world")
        if scripts is None or isinstance(scripts, WorldScript):
            scripts = [scripts] + [None] * (len(self.worlds) - 1)
        if len(scripts) != len(self.worlds):
            raise SituatedError(f"{len(scripts)} scripts for {len(self.worlds)} worlds")
        self._index = [
            _WorldIndex(w, player=ScriptPlayer(w, sc) if sc else None)
            for w, sc in zip(self.worlds, scripts, strict=True)
        ]
        self._used = 0
        self._garbage = 0
        # While a call runs through scripted wall edits (see _fold): the cells each edit rewrote,
        # as (cell, first tick, first row, end of near rows, end of rows), and those cells' rows before.
        self._recording: tuple[list[I64], list[I64]] | None = None
        self._recorded = 0
        self._vers = np.zeros((1, 4), dtype=np.int64)
        # The cells _versions marked for the kernel, and their first rows (put back after the call).
        self._flagged = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        self._sorted: tuple[I64 | None, int] = (None, 0)
        self._names: list[str] = []
        self._loc_xy = np.zeros((0, 2))
        self._loc_ok = np.zeros(0, dtype=np.bool_)
        n = len(robots)
        self.n = n
        self.tick = 0
        self._fpar = np.zeros((n, k.N_FPARAM))
        self._ipar = np.zeros((n, k.N_IPARAM), dtype=np.int64)
        self._fst = np.zeros((n, k.N_FSTATE))
        self._ist = np.zeros((n, k.N_ISTATE), dtype=np.int64)
        plan_ids: dict[tuple[int, tuple[str, ...]], int] = {}
        flat: list[int] = []
        for i, spec in enumerate(robots):
            self._set_robot(i, spec, plan_ids, flat)
        self._plans = np.asarray(flat, dtype=np.int64) if flat else np.zeros(1, dtype=np.int64)
        self._cap = int(self._ipar[:, k.PLAN_LEN].max(initial=0)) + 3
        self._ev = np.empty((n, self._cap, 3), dtype=np.int64)
        groups, self._ipar[:, k.GROUP] = np.unique(
            self._fpar[:, [k.SPEED, k.WANGLE, k.WLEN]], axis=0, return_inverse=True
        )
        self._table = k.vector_table(np.ascontiguousarray(groups))
        self._schedule: list[tuple[int, int, Callable[[Batch], None]]] = []
        self._seq = 0
        self.commands: I8 = np.zeros((n, 0), dtype=np.int8)
        self._sync(force=True)

    @classmethod
    def replicate(  # noqa: PLR0913 - each keyword is a per-batch default a user may set
        cls,
        world: World,
        plan: Sequence[str],
        n: int,
        *,
        starts: npt.ArrayLike | None = None,
        body: BodyConfig | None = None,
        middle: MiddleConfig | None = None,
        max_ticks: int = 5000,
    ) -> Batch:
        """``n`` robots with one plan in one world; ``starts`` is an optional (n, 3) array of poses."""
        plan = tuple(plan)
        b = body if body is not None else BodyConfig()
        m = middle if middle is not None else MiddleConfig()
        poses: list[Pose | None] = [None] * n
        if starts is not None:
            arr = np.asarray(starts, dtype=np.float64).reshape(n, 3)
            poses = [Pose(float(x), float(y), float(h)) for x, y, h in arr.tolist()]
        return cls(world, [RobotSpec(plan, 0, p, b, m, max_ticks) for p in poses])

    # -- set-up ----------------------------------------------------------------

    def _location_index(self, w: int, name: str) -> int:
        idx = self._index[w]
        g = idx.names.get(name)
        if g is None:
            g = idx.names[name] = len(self._names)
            self._names.append(name)
        return g

    def _set_robot(
        self, i: int, spec: RobotSpec, plan_ids: dict[tuple[int, tuple[str, ...]], int], flat: list[int]
    ) -> None:
        if not 0 <= spec.world < len(self.worlds):
            raise SituatedError(f"robot {i}: world {spec.world} is not one of the batch's {len(self.worlds)}")
        world = self.worlds[spec.world]
        plan = world.check_plan(spec.plan)
        if spec.max_ticks < 1:
            raise SituatedError(f"robot {i}: max_ticks: expected a positive number of ticks")
        key = (spec.world, plan)
        off = plan_ids.get(key)
        if off is None:
            off = plan_ids[key] = len(flat)
            flat.extend(self._location_index(spec.world, name) for name in plan)
        b, m = spec.body, spec.middle
        self._fpar[i] = (
            b.speed,
            b.turn,
            b.whisker_angle,
            b.whisker_length,
            m.straight_within,
            m.arrive_within,
        )
        give_up = 0 if m.give_up_after is None else m.give_up_after
        self._ipar[i] = (give_up, spec.max_ticks, off, len(plan), spec.world, 0)
        start = spec.start if spec.start is not None else world.start
        fs = self._fst[i]
        fs[k.X], fs[k.Y], fs[k.H] = start.x, start.y, start.heading
        ist = self._ist[i]
        ist[k.ACTIVE] = 1
        ist[k.GOAL] = -1
        ist[k.LAST_CMD] = k.CMD_NONE

    def _sync(self, *, force: bool = False) -> None:
        """Bring the kernel's copy of every world up to date with its edits."""
        grids_changed = force
        locs_changed = force
        for w, idx in enumerate(self._index):
            world = idx.world
            if world.version == idx.version and not force:
                continue
            if world.wall_table is not idx.wall_table or force:
                self._build_grid(w, idx)
                grids_changed = True
            for name in world.locations:
                self._location_index(w, name)
            idx.version = world.version
            locs_changed = True
        if locs_changed:
            xy = np.zeros((max(1, len(self._names)), 2))
            ok = np.zeros(max(1, len(self._names)), dtype=np.bool_)
            for idx in self._index:
                for name, g in idx.names.items():
                    p = idx.world.locations.get(name)
                    if p is not None:
                        xy[g] = (p.x, p.y)
                        ok[g] = True
            self._loc_xy, self._loc_ok = xy, ok
            self._check_plans()
        if grids_changed:
            self._join_grids()

    def _build_grid(self, w: int, idx: _WorldIndex) -> None:
        idx.wall_table = idx.world.wall_table
        mine = self._ipar[:, k.WORLD] == w
        fp = self._fpar[mine]
        move = float(fp[:, k.SPEED].max(initial=1.0))
        whisker = float(fp[:, k.WLEN].max(initial=1.0))
        idx.grid, idx.cells, idx.rows = wall_index(idx.world, move, whisker, self._fst[mine][:, [k.X, k.Y]])
        idx.move, idx.whisker = move, whisker
        if idx.player is not None:
            idx.segs = dict(idx.world.walls)

    def _join_grids(self) -> None:
        nw = len(self._index)
        self._gf = np.zeros((nw, 3))
        self._gi = np.zeros((nw, 3), dtype=np.int64)
        cells_parts: list[I64] = []
        rows: list[F64] = []
        cells = 0
        row_off = 0
        for w, idx in enumerate(self._index):
            ox, oy, cell, nx, ny = idx.grid
            self._gf[w] = (ox, oy, cell)
            self._gi[w] = (nx, ny, cells)
            cells_parts.append(idx.cells[:-1] + row_off)
            rows.append(idx.rows)
            cells += nx * ny + 1  # and the cell for points outside the grid
            row_off += idx.rows.shape[0]
        cells_parts.append(np.asarray([[row_off, row_off, row_off]], dtype=np.int64))
        self._cells = np.ascontiguousarray(np.concatenate(cells_parts))
        spare = 0
        if any(idx.player is not None for idx in self._index):
            spare = max(_SPARE_FROM, row_off // _SPARE_SHARE)
        self._walls = np.zeros((max(1, row_off + spare), k.N_WALL))
        if row_off:
            np.concatenate(rows, out=self._walls[:row_off])
        self._used = row_off
        self._garbage = 0

    def _check_plans(self) -> None:
        """Every location still ahead of a running robot must still exist, as the top layer requires."""
        missing = ~self._loc_ok[self._plans]
        if not missing.any():
            return
        active = np.nonzero(self._ist[:, k.ACTIVE])[0]
        for i in active.tolist():
            off, plen = int(self._ipar[i, k.PLAN_OFF]), int(self._ipar[i, k.PLAN_LEN])
            first = off + max(0, int(self._ist[i, k.TODO]) - 1) if self._ist[i, k.GOAL] >= 0 else off
            for j in range(first, off + plen):
                if missing[j]:
                    name = self._names[int(self._plans[j])]
                    raise SituatedError(f"robot {i}: location {name!r} in the plan is no longer in the world")

    # -- running ---------------------------------------------------------------

    def schedule(self, tick: int, edit: Callable[[Batch], None]) -> None:
        """Call ``edit(batch)`` just before tick ``tick``; robots see its changes at ``tick``."""
        if tick <= self.tick:
            raise SituatedError(f"cannot schedule an edit for tick {tick}: the batch is at tick {self.tick}")
        heapq.heappush(self._schedule, (tick, self._seq, edit))
        self._seq += 1

    def run(self, ticks: int, *, stop_on: EventKind = _NOTHING, record_commands: bool = False) -> Events:  # noqa: C901, PLR0912 - the loop over chunks, read top to bottom
        """Run up to ``ticks`` ticks; return their events.

        The call returns early after a tick with an event in ``stop_on`` (every
        robot is then at that tick), or when no robot is still going.
        With ``record_commands``, :attr:`commands` holds each robot's command at
        each tick run (-1 where it did not run), one column per tick.
        """
        if ticks < 0:
            raise SituatedError(f"ticks must not be negative, got {ticks}")
        parts: list[Events] = []
        logs: list[I8] = []
        remaining = ticks
        while remaining > 0:
            edited = self._apply_edits()
            if edited:
                parts.append(edited)
            if not self._ist[:, k.ACTIVE].any():
                break
            limit = remaining
            if self._schedule:
                limit = min(limit, self._schedule[0][0] - 1 - self.tick)
            failed: SituatedError | None = None
            folded: list[int] = []
            if stop_on:
                limit = min(limit, self._next_script_tick(self.tick + 1) - 1 - self.tick)
            else:
                limit, folded, failed = self._fold(limit)
            try:
                ran, events, log = self._run_chunk(limit, int(stop_on), record=record_commands)
            finally:
                self._unfold()
            if folded:
                events = self._with_edits(events, folded)
            parts.append(events)
            if failed is not None:  # an event the kernel was to run past could not be made
                raise failed
            if record_commands:
                logs.append(log)
            remaining -= ran
            if ran < limit or (events.kind & int(stop_on)).any():
                break
        if record_commands:
            self.commands = np.concatenate(logs, axis=1) if logs else np.zeros((self.n, 0), dtype=np.int8)
        return Events.concat(parts, tuple(self._names))

    def run_until_done(self, *, stop_on: EventKind = _NOTHING, chunk: int = 10_000) -> Events:
        """Run until every robot has finished, crashed or timed out (or a ``stop_on`` event)."""
        parts: list[Events] = []
        while self._ist[:, k.ACTIVE].any():
            events = self.run(chunk, stop_on=stop_on)
            parts.append(events)
            if (events.kind & int(stop_on)).any():
                break
        return Events.concat(parts, tuple(self._names))

    def _play_scripts(self, tick: int) -> bool:
        """Apply the scripted events up to ``tick``, patching the kernel's copy of each world; whether any."""
        played = False
        for w, idx in enumerate(self._index):
            player = idx.player
            if player is None:
                continue
            stale = idx.version != idx.world.version
            changes = player.advance(tick)
            if not (changes.walls or changes.locations):
                continue
            played = True
            if not stale:
                self._patch(w, idx, changes, tick)
        return played

    def _next_script_tick(self, tick: int) -> int:
        """The first tick after ``tick`` with scripted events (a tick beyond every run if none)."""
        due = [idx.player.script.next_after(tick) for idx in self._index if idx.player is not None]
        return min((d for d in due if d is not None), default=_LAST_TICK)

    def _foldable(self, tick: int) -> bool:
        """Whether a call can run through tick ``tick``'s scripted events (walls only, in gridded worlds)."""
        for idx in self._index:
            player = idx.player
            if player is None or not player.script.events:
                continue
            due = player.due(tick)
            if not due:
                continue
            if idx.version != idx.world.version or not idx.grid[3]:
                return False
            if any(isinstance(player.script.events[i].edit, _LOCATION_EDITS) for i in due):
                return False
        return True

    def _fold(self, limit: int) -> tuple[int, list[int], SituatedError | None]:
        """Apply the scripted wall edits of the next ``limit`` ticks ahead, for one call to run through.

        Splitting a call at every event made each robot's walls come into the
        cache again at every call (a fifth of the time in a 10,000-wall world
        with an event every 100 ticks). Instead each edit rewrites its cells as
        usual, keeping the old rows, and the rewritten cells get versions by
        tick that the kernel reads (see :func:`_kernel.run_robots`). A tick
        whose events move a location, or that an event of fails, ends the call
        before it. Returns the call's length, the ticks with edits, and the
        error of the event that failed, if one did.
        """
        end = self.tick + limit
        tick = self.tick + 1
        folded: list[int] = []
        if not any(idx.player is not None for idx in self._index):
            return limit, folded, None
        self._recording = ([], [])
        self._recorded = 0
        while True:
            due = self._next_script_tick(tick)
            if due > end:
                break
            if not self._foldable(due) or self._recorded > _MAX_VERSIONS:
                end = due - 1
                break
            try:
                played = self._play_scripts(due)
            except SituatedError as err:
                return due - 1 - self.tick, folded, err
            if played:
                folded.append(due)
            tick = due
        return end - self.tick, folded, None

    def _unfold(self) -> None:
        """After a call: the rewritten cells keep their latest rows, and rows left behind may be collected."""
        self._recording = None
        flagged, first = self._flagged
        if len(flagged):
            self._cells[flagged, 0] = first
            self._flagged = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        self._collect()

    def _versions(self) -> None:
        """The cell versions of the recorded edits, in the kernel's form, for the call about to run."""
        if self._recording is None or not self._recording[0]:
            return
        after = np.concatenate(self._recording[0])
        before = np.concatenate(self._recording[1])
        cells, first = np.unique(before[:, 0], return_index=True)  # each cell's rows before its first edit
        base = np.column_stack([cells, np.full(len(cells), -1), before[first, 1:]])
        rec = np.concatenate([base, after])
        rec = rec[np.lexsort((rec[:, 1], rec[:, 0]))]  # by cell, then tick; stable, so edits stay in order
        _, start, count = np.unique(rec[:, 0], return_index=True, return_counts=True)
        group = np.repeat(np.arange(len(cells)), count)
        vers = np.zeros((len(rec) + len(cells), 4), dtype=np.int64)
        vers[np.arange(len(rec)) + group] = rec[:, 1:]
        vers[start + count + np.arange(len(cells)), 0] = _LAST_TICK
        self._vers = vers
        if not len(self._flagged[0]):
            self._flagged = (cells, self._cells[cells, 0].copy())
        self._cells[cells, 0] = -1 - (start + np.arange(len(cells)))

    def _with_edits(self, events: Events, ticks: list[int]) -> Events:
        """``events`` with a ``WORLD_EDITED`` event at each of ``ticks``, before the robots' of that tick."""
        t = np.asarray(ticks, dtype=np.int64)
        minus = np.full(len(ticks), -1, dtype=np.int64)
        kinds = np.full(len(ticks), k.EV_WORLD_EDITED, dtype=np.int64)
        tick = np.concatenate([t, events.tick])
        order = np.argsort(tick, kind="stable")
        return Events(
            tick[order],
            np.concatenate([minus, events.robot])[order],
            np.concatenate([kinds, events.kind])[order],
            np.concatenate([minus, events.code])[order],
            events.names,
        )

    def _patch(self, w: int, idx: _WorldIndex, changes: Changes, tick: int) -> None:
        """Bring world ``w``'s cells and locations up to date with ``changes``, touching only theirs."""
        world = idx.world
        if changes.walls:
            now = world.walls
            old = [idx.segs.pop(i) for i in changes.walls if i in idx.segs]
            new = [now[i] for i in changes.walls if i in now]
            idx.segs.update((i, now[i]) for i in changes.walls if i in now)
            self._patch_walls(w, idx, old, new, tick)
        if changes.locations:
            grow = [n for n in changes.locations if n not in idx.names and n in world.locations]
            for name in grow:
                self._location_index(w, name)
            if grow:
                size = max(1, len(self._names))
                xy, ok = np.zeros((size, 2)), np.zeros(size, dtype=np.bool_)
                xy[: len(self._loc_xy)], ok[: len(self._loc_ok)] = self._loc_xy, self._loc_ok
                self._loc_xy, self._loc_ok = xy, ok
            removed = False
            for name in changes.locations:
                g = idx.names.get(name)
                if g is None:
                    continue
                p = world.locations.get(name)
                if p is None:
                    self._loc_ok[g] = False
                    removed = True
                else:
                    self._loc_xy[g] = (p.x, p.y)
                    self._loc_ok[g] = True
            if removed:
                self._check_plans()
        idx.version = world.version

    def _patch_walls(
        self, w: int, idx: _WorldIndex, old: list[Segment], new: list[Segment], tick: int
    ) -> None:
        def rows(segs: list[Segment]) -> F64:
            return np.asarray(
                [(s.start.x, s.start.y, s.end.x, s.end.y) for s in segs], dtype=np.float64
            ).reshape(len(segs), 4)

        ox, oy, cell, nx, ny = idx.grid
        if not nx:  # a world with no walls had no grid: build one
            self._build_grid(w, idx)
            self._join_grids()
            return
        near = idx.move * 1.01 + 1e-6
        reach = max(idx.move, idx.whisker) * 1.01 + 1e-6
        goff = int(self._gi[w, k.G_OFF])
        args = (rows(old), rows(new), reach, near, cell, ox, oy, nx, ny, goff)
        used, garbage, touched, before = k.patch_grid(self._cells, self._walls, self._used, *args)
        if used < 0:  # out of room: make more, keeping the rows in use (and those left behind) where they are
            more = np.zeros((2 * self._walls.shape[0] + _SPARE_FROM, k.N_WALL))
            more[: self._used] = self._walls[: self._used]
            self._walls = more
            used, garbage, touched, before = k.patch_grid(self._cells, self._walls, self._used, *args)
        self._used = used
        self._garbage += garbage
        if self._recording is not None:
            g = touched.astype(np.int64) + goff
            ticks = np.full(len(g), tick, dtype=np.int64)
            self._recording[0].append(np.column_stack([g, ticks, self._cells[g, :3]]))
            self._recording[1].append(np.column_stack([g, before]))
            self._recorded += 2 * len(g)
        self._collect()

    def _collect(self) -> None:
        """Build the grids afresh once rows left behind outnumber live ones (not while a call needs them)."""
        if self._recording is None and self._garbage > max(self._used - self._garbage, _SPARE_FROM):
            # Mostly rows left behind: build every scripted world's grid afresh.
            for v, other in enumerate(self._index):
                if other.player is not None:
                    self._build_grid(v, other)
            self._join_grids()

    def _apply_edits(self) -> Events | None:
        ticks: list[int] = []
        if self._play_scripts(self.tick + 1):
            ticks.append(self.tick + 1)
        while self._schedule and self._schedule[0][0] == self.tick + 1:
            _, _, edit = heapq.heappop(self._schedule)
            edit(self)
            ticks.append(self.tick + 1)
        self._sync()
        if not ticks:
            return None
        t = np.asarray(ticks, dtype=np.int64)
        minus = np.full(len(ticks), -1, dtype=np.int64)
        return Events(t, minus, np.full(len(ticks), k.EV_WORLD_EDITED, dtype=np.int64), minus, ())

    def _kernel(self, t_end: int, mask: int, record: bool) -> tuple[npt.NDArray[np.int64], I64, I8]:
        # Kept from call to call: only the first ev_count[i] rows are read, and a fresh array would
        # fault in its pages again at every call (calls come every few ticks in a scripted world).
        ev = self._ev
        ev_count = np.zeros(self.n, dtype=np.int64)
        self._versions()
        log = np.full((self.n, t_end - self.tick if record else 0), k.CMD_NONE, dtype=np.int8)
        k.prefer_workqueue()
        k.run_robots(
            self.tick,
            t_end,
            mask,
            self._fst,
            self._ist,
            self._fpar,
            self._ipar,
            self._plans,
            self._loc_xy,
            self._gf,
            self._gi,
            self._cells,
            self._walls,
            self._vers,
            self._table,
            ev,
            ev_count,
            log,
            self._order(),
        )
        return ev, ev_count, log

    def _order(self) -> I64:
        """The robots by world and wall-grid cell, so that robots stepped one after the other share walls."""
        if self.n < _SORT_FROM:
            return np.arange(self.n, dtype=np.int64)
        # Robots move a unit or so a tick: an order a few hundred ticks old still groups them well,
        # and calls split by scripted events need not sort again each time.
        order, tick = self._sorted
        if order is not None and self.tick - tick < _RESORT_TICKS:
            return order
        w = self._ipar[:, k.WORLD]
        gf, gi = self._gf[w], self._gi[w]
        col = np.clip((self._fst[:, k.X] - gf[:, k.G_OX]) // gf[:, k.G_CELL], -1, gi[:, k.G_NX])
        row = np.clip((self._fst[:, k.Y] - gf[:, k.G_OY]) // gf[:, k.G_CELL], -1, gi[:, k.G_NY])
        key = gi[:, k.G_OFF] + (col.astype(np.int64) + 1) * (gi[:, k.G_NY] + 2) + row.astype(np.int64)
        order = np.argsort(key, kind="stable").astype(np.int64)
        self._sorted = (order, self.tick)
        return order

    def _run_chunk(self, limit: int, mask: int, *, record: bool) -> tuple[int, Events, I8]:
        t0 = self.tick
        if mask:
            saved = (self._fst.copy(), self._ist.copy())
        ev, ev_count, log = self._kernel(t0 + limit, mask, record)
        ran = limit
        if mask:
            stops = self._ist[:, k.STOP_TICK]
            stopped = stops[stops > 0]
            first = int(stopped.min()) if stopped.size else t0 + limit
            if first < t0 + limit:
                # Some robots ran past the first stop: replay everyone up to it.
                self._fst[:], self._ist[:] = saved
                ev, ev_count, log = self._kernel(first, 0, record)
                ran = first - t0
        self.tick = t0 + ran
        return ran, self._gather(ev, ev_count, t0, self.tick), log

    def _gather(self, ev: I64, ev_count: I64, t0: int, t_end: int) -> Events:
        tick, robot, kind, code = k.gather_events(ev, ev_count, t0, t_end)
        return Events(tick, robot, kind, code, tuple(self._names))

    # -- state -----------------------------------------------------------------

    @property
    def x(self) -> F64:
        """Each robot's x coordinate (a copy)."""
        return self._fst[:, k.X].copy()

    @property
    def y(self) -> F64:
        """Each robot's y coordinate (a copy)."""
        return self._fst[:, k.Y].copy()

    @property
    def heading(self) -> F64:
        """Each robot's compass heading in degrees, in [0, 360) (a copy)."""
        return self._fst[:, k.H].copy()

    @property
    def crashed(self) -> Bools:
        """Which robots have crashed."""
        crashed: Bools = self._ist[:, k.CRASHED] != 0
        return crashed

    @property
    def active(self) -> Bools:
        """Which robots are still going."""
        active: Bools = self._ist[:, k.ACTIVE] != 0
        return active

    @property
    def outcome(self) -> I64:
        """Each robot's :class:`Outcome` code."""
        return self._ist[:, k.OUTCOME].copy()

    @property
    def end_tick(self) -> I64:
        """The tick each robot's episode ended at (0 while it runs): the runner's tick count."""
        return self._ist[:, k.END_TICK].copy()

    @property
    def arrivals(self) -> I64:
        """How many locations each robot has reached."""
        return self._ist[:, k.ARRIVALS].copy()

    @property
    def moves(self) -> I64:
        """How many ticks each robot moved (did not crash or stand crashed)."""
        return self._ist[:, k.MOVES].copy()

    @property
    def path_length(self) -> F64:
        """Distance each robot travelled."""
        return self._ist[:, k.MOVES] * self._fpar[:, k.SPEED]

    @property
    def whisker_ticks(self) -> I64:
        """Ticks at which each robot's whisker was on."""
        return self._ist[:, k.WHISKER_TICKS].copy()

    @property
    def last_command(self) -> I64:
        """Each robot's latest command code (an index into :data:`COMMANDS`, -1 before its first tick)."""
        return self._ist[:, k.LAST_CMD].copy()

    @property
    def tie_tick(self) -> I64:
        """The tick of each robot's first tie (0 if none)."""
        return self._ist[:, k.TIE_TICK].copy()

    @property
    def tie_count(self) -> I64:
        """How many tied decisions each robot has met."""
        return self._ist[:, k.TIE_COUNT].copy()

    @property
    def location_names(self) -> tuple[str, ...]:
        """Location names by the index events use."""
        return tuple(self._names)

    def __repr__(self) -> str:
        """Size, tick and how many are still going."""
        going = int(self._ist[:, k.ACTIVE].sum())
        return f"Batch({self.n} robots, {len(self.worlds)} worlds, tick {self.tick}, {going} going)"
