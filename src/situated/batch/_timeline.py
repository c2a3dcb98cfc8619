"""A scripted world's walls and locations at every tick so far, for sub-environments each at its own tick."""

from __future__ import annotations

import copy

import numpy as np
import numpy.typing as npt

from situated.geometry import Point, Segment
from situated.world import World
from situated.world_script import AddObstacle, AddWall, MoveWall, ScriptPlayer, WorldScript

from . import _kernel as k
from ._engine import _grid_shape

__all__ = ["Timeline"]

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
_LAST_TICK = np.iinfo(np.int64).max
_SPARE = 4096  # wall rows of room made at a time for the cells the edits rewrite


def _rows(segs: list[Segment]) -> F64:
    return np.asarray([(s.start.x, s.start.y, s.end.x, s.end.y) for s in segs], dtype=np.float64).reshape(
        len(segs), 4
    )


def _script_points(script: WorldScript) -> list[Point]:
    """Every wall end the script may put in the world (so that the grid covers them all)."""
    points: list[Point] = []
    for e in script.events:
        edit = e.edit
        if isinstance(edit, AddWall | MoveWall):
            points += [edit.start, edit.end]
        elif isinstance(edit, AddObstacle):
            points += list(edit.corners)
    return points


class Timeline:
    """A private copy of a scripted world played forward, keeping the wall index and locations of every tick.

    The wall index is the batched engine's (one world), its cells rewritten
    by each edit with the old rows kept, and with versions by tick (see
    :func:`situated.batch._kernel.run_robots`), so that one compiled call
    steps sub-environments at different ticks, each in the world as the
    script has it at its tick. Goals are the locations at tick 1, in name
    order; :meth:`goals_at` gives each one's position at a tick (where a
    location is gone, where it was last).
    """

    def __init__(self, world: World, script: WorldScript, move: float, whisker: float) -> None:
        """Play ``script`` on a copy of ``world`` (to tick 1), for moves ``move`` and whiskers ``whisker``."""
        self.world = copy.deepcopy(world)
        self.player = ScriptPlayer(self.world, script)
        self.player.reset()
        self._near = move * 1.01 + 1e-6
        self._reach = max(move, whisker) * 1.01 + 1e-6
        w = self.world
        self._segs = dict(w.walls)
        now = list(w.walls.values())
        ends = _script_points(script)
        every = _rows(now)
        if ends:
            extra = np.asarray([(p.x, p.y, p.x, p.y) for p in ends], dtype=np.float64)
            every = np.concatenate([every, extra])
        spots = [(w.start.x, w.start.y), *((p.x, p.y) for p in w.locations.values())]
        self.grid = _grid_shape(every, self._reach, np.asarray(spots, dtype=np.float64).reshape(-1, 2))
        ox, oy, cell, nx, ny = self.grid
        if nx:
            cells, rows, _ = k.build_grid(_rows(now), self._reach, self._near, cell, ox, oy, nx, ny)
        else:
            cells, rows = np.zeros((2, 3), dtype=np.int64), np.zeros((0, k.N_WALL))
        self._plain = cells  # the latest rows of every cell
        self._used = rows.shape[0]
        self.walls = np.zeros((self._used + _SPARE, k.N_WALL))
        self.walls[: self._used] = rows
        self.cells = cells.copy()  # the kernel's: versioned cells marked (see _mark)
        self.vers = np.zeros((1, 4), dtype=np.int64)
        self._after: list[I64] = []  # (cell, first tick, rows) of each rewrite
        self._before: dict[int, I64] = {}  # each rewritten cell's rows at tick 1
        self.names = tuple(sorted(w.locations))
        first = np.asarray([(w.locations[n].x, w.locations[n].y) for n in self.names], dtype=np.float64)
        self._loc = {n: i for i, n in enumerate(self.names)}
        self._loc_ticks = np.ones(1, dtype=np.int64)
        self._loc_pos = first.reshape(1, len(self.names), 2)
        self._loc_count = 1
        self.moving = False
        """Whether a goal's position has changed yet."""

    @property
    def goals(self) -> F64:
        """The goals' positions at tick 1."""
        goals: F64 = self._loc_pos[0]
        return goals

    def extend(self, tick: int) -> None:
        """Play the script up to ``tick`` (if not yet), keeping every tick's walls and goals."""
        player = self.player
        walls_changed = False
        while player.tick < tick:
            due = player.script.next_after(player.tick)
            if due is None or due > tick:
                player.advance(tick)  # no event in between
                break
            changes = player.advance(due)
            if changes.walls and self.grid[3]:
                self._patch(changes.walls, due)
                walls_changed = True
            if changes.locations:
                self._move_goals(changes.locations, due)
        if walls_changed:
            self._mark()

    def goals_at(self, ticks: I64, goals: I64) -> F64:
        """The positions of goals ``goals`` (indices into :attr:`names`) at ``ticks``."""
        n = self._loc_count
        v = np.searchsorted(self._loc_ticks[:n], ticks, side="right") - 1
        at: F64 = self._loc_pos[v, goals]
        return at

    def _patch(self, ids: tuple[str, ...], t: int) -> None:
        """Rewrite the cells of walls ``ids`` (edited before tick ``t``), keeping the rows before."""
        now = self.world.walls
        old = [self._segs.pop(i) for i in ids if i in self._segs]
        new = [now[i] for i in ids if i in now]
        self._segs.update((i, now[i]) for i in ids if i in now)
        ox, oy, cell, nx, ny = self.grid
        args = (_rows(old), _rows(new), self._reach, self._near, cell, ox, oy, nx, ny, 0)
        used, _, touched, before = k.patch_grid(self._plain, self.walls, self._used, *args)
        if used < 0:  # out of room: make more, every row (the old ones too) where it is
            more = np.zeros((2 * self.walls.shape[0] + _SPARE, k.N_WALL))
            more[: self._used] = self.walls[: self._used]
            self.walls = more
            used, _, touched, before = k.patch_grid(self._plain, self.walls, self._used, *args)
        self._used = used
        touched = touched.astype(np.int64)
        for c, rows in zip(touched.tolist(), before, strict=True):
            self._before.setdefault(c, rows.copy())
        ticks = np.full(len(touched), t, dtype=np.int64)
        self._after.append(np.column_stack([touched, ticks, self._plain[touched]]))

    def _mark(self) -> None:
        """The kernel's cells and versions for the rewrites so far."""
        after = np.concatenate(self._after)
        cells = np.asarray(sorted(self._before), dtype=np.int64)
        first = np.asarray([self._before[c] for c in cells.tolist()], dtype=np.int64).reshape(-1, 3)
        base = np.column_stack([cells, np.full(len(cells), -1), first])
        rec = np.concatenate([base, after])
        rec = rec[np.lexsort((rec[:, 1], rec[:, 0]))]  # by cell, then tick; stable, so edits stay in order
        _, start, count = np.unique(rec[:, 0], return_index=True, return_counts=True)
        group = np.repeat(np.arange(len(cells)), count)
        vers = np.zeros((len(rec) + len(cells), 4), dtype=np.int64)
        vers[np.arange(len(rec)) + group] = rec[:, 1:]
        vers[start + count + np.arange(len(cells)), 0] = _LAST_TICK
        marked = self._plain.copy()
        marked[cells, 0] = -1 - (start + np.arange(len(cells)))
        self.vers, self.cells = vers, marked

    def _move_goals(self, names: tuple[str, ...], t: int) -> None:
        """Note the goals' positions from tick ``t`` on (a goal that is gone stays where it was)."""
        locations = self.world.locations
        row = self._loc_pos[self._loc_count - 1].copy()
        for name in names:
            i = self._loc.get(name)
            p = locations.get(name)
            if i is not None and p is not None:
                row[i] = (p.x, p.y)
        if np.array_equal(row, self._loc_pos[self._loc_count - 1]):
            return
        self.moving = True
        n = self._loc_count
        if n == self._loc_ticks.shape[0]:  # room for twice as many
            self._loc_ticks = np.concatenate([self._loc_ticks, np.zeros(n, dtype=np.int64)])
            self._loc_pos = np.concatenate([self._loc_pos, np.zeros_like(self._loc_pos)])
        self._loc_ticks[n] = t
        self._loc_pos[n] = row
        self._loc_count = n + 1
