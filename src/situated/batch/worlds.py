"""Generated worlds: office floors and mazes with thousands of walls, and small random worlds.

Each takes a seed, so the same arguments always give the same world.
"""

from __future__ import annotations

import random

from situated.errors import SituatedError
from situated.geometry import Point, Segment
from situated.world import MAX_LOCATIONS, MAX_WALLS, Pose, World

from ._bulk import bulk_world

__all__ = ["maze", "office_floor", "random_world"]


def _check_size(what: str, walls: int, locations: int) -> None:
    """Refuse, before building anything, a world beyond the limits every world keeps to."""
    if walls > MAX_WALLS:
        raise SituatedError(f"{what} would have {walls:,} walls; a world may hold at most {MAX_WALLS:,}")
    if locations > MAX_LOCATIONS:
        raise SituatedError(
            f"{what} would have {locations:,} locations; a world may hold at most {MAX_LOCATIONS:,}"
        )


def office_floor(
    rooms_x: int, rooms_y: int, *, room: float = 20.0, door: float = 6.0, seed: int = 0
) -> World:
    """A grid of ``rooms_x`` by ``rooms_y`` square rooms, each wall with a door gap somewhere along it.

    Every inner wall between two rooms is two segments either side of its door;
    the outer walls are closed. Locations ``room-I-J`` mark each room's centre,
    and the robot starts in room (0, 0) heading north. A 36 x 36 floor has
    about 5,000 walls, 50 x 50 about 10,000.
    """
    # Inner walls are two segments (either side of the door), outer walls one.
    inner = (rooms_x - 1) * rooms_y + (rooms_y - 1) * rooms_x
    _check_size(
        f"an office floor of {rooms_x} x {rooms_y} rooms",
        2 * inner + 2 * (rooms_x + rooms_y),
        rooms_x * rooms_y,
    )
    rng = random.Random(seed)  # noqa: S311 - simulation seeds, not secrets
    walls: list[Segment] = []

    def wall(x0: float, y0: float, x1: float, y1: float, *, gap: bool) -> None:
        if not gap:
            walls.append(Segment(Point(x0, y0), Point(x1, y1)))
            return
        length = abs(x1 - x0) + abs(y1 - y0)
        a = rng.uniform(1.0, length - door - 1.0)
        ux, uy = (x1 - x0) / length, (y1 - y0) / length
        walls.append(Segment(Point(x0, y0), Point(x0 + ux * a, y0 + uy * a)))
        walls.append(Segment(Point(x0 + ux * (a + door), y0 + uy * (a + door)), Point(x1, y1)))

    for i in range(rooms_x + 1):
        for j in range(rooms_y):
            wall(i * room, j * room, i * room, (j + 1) * room, gap=0 < i < rooms_x)
    for j in range(rooms_y + 1):
        for i in range(rooms_x):
            wall(i * room, j * room, (i + 1) * room, j * room, gap=0 < j < rooms_y)
    locations = {
        f"room-{i}-{j}": Point((i + 0.5) * room, (j + 0.5) * room)
        for i in range(rooms_x)
        for j in range(rooms_y)
    }
    return bulk_world(walls, locations, Pose(room / 2, room / 2, 90.0))


def maze(cells_x: int, cells_y: int, *, cell: float = 12.0, seed: int = 0) -> World:
    """A perfect maze (one path between any two cells) carved by a randomised depth-first search.

    A ``cells_x`` by ``cells_y`` maze has about ``cells_x * cells_y`` walls
    (100 x 100 gives about 10,000). Locations ``cell-I-J`` mark the cells'
    centres; the robot starts in cell (0, 0) heading north.
    """
    # A perfect maze removes one wall per cell but the first from the 2 * cells + 2 it starts with.
    cells = max(0, cells_x) * max(0, cells_y)
    _check_size(f"a maze of {cells_x} x {cells_y} cells", cells + 3, cells)
    rng = random.Random(seed)  # noqa: S311 - simulation seeds, not secrets
    # Walls still standing: east wall of (i, j) and north wall of (i, j).
    east = [[True] * cells_y for _ in range(cells_x)]
    north = [[True] * cells_y for _ in range(cells_x)]
    seen = [[False] * cells_y for _ in range(cells_x)]
    stack = [(0, 0)]
    seen[0][0] = True
    while stack:
        i, j = stack[-1]
        options = [
            (a, b)
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1))
            if 0 <= a < cells_x and 0 <= b < cells_y and not seen[a][b]
        ]
        if not options:
            stack.pop()
            continue
        a, b = rng.choice(options)
        if a != i:
            east[min(a, i)][j] = False
        else:
            north[i][min(b, j)] = False
        seen[a][b] = True
        stack.append((a, b))
    walls = [
        Segment(Point(0, 0), Point(cells_x * cell, 0)),
        Segment(Point(0, 0), Point(0, cells_y * cell)),
    ]
    for i in range(cells_x):
        for j in range(cells_y):
            if east[i][j]:
                walls.append(Segment(Point((i + 1) * cell, j * cell), Point((i + 1) * cell, (j + 1) * cell)))
            if north[i][j]:
                walls.append(Segment(Point(i * cell, (j + 1) * cell), Point((i + 1) * cell, (j + 1) * cell)))
    locations = {
        f"cell-{i}-{j}": Point((i + 0.5) * cell, (j + 0.5) * cell)
        for i in range(cells_x)
        for j in range(cells_y)
    }
    return bulk_world(walls, locations, Pose(cell / 2, cell / 2, 90.0))


def random_world(seed: int, *, size: float = 100.0, boxes: int = 4, goals: int = 3) -> World:
    """A square arena of side ``size`` with a few box obstacles and ``goals`` locations ``g0``, ``g1``, ...

    The start pose and the locations are kept clear of the boxes.
    """
    _check_size("a random world", 4 + 4 * boxes, goals)
    rng = random.Random(seed)  # noqa: S311 - simulation seeds, not secrets
    world = World(
        [
            Segment(Point(0, 0), Point(size, 0)),
            Segment(Point(size, 0), Point(size, size)),
            Segment(Point(size, size), Point(0, size)),
            Segment(Point(0, size), Point(0, 0)),
        ]
    )
    placed: list[tuple[float, float, float, float]] = []
    for b in range(boxes):
        w, h = rng.uniform(0.05, 0.2) * size, rng.uniform(0.05, 0.2) * size
        x, y = rng.uniform(0.1 * size, 0.9 * size - w), rng.uniform(0.1 * size, 0.9 * size - h)
        placed.append((x, y, x + w, y + h))
        world.add_obstacle([(x, y), (x + w, y), (x + w, y + h), (x, y + h)], f"box-{b}")

    def free_point(margin: float) -> tuple[float, float]:
        for _ in range(1000):
            px, py = rng.uniform(margin, size - margin), rng.uniform(margin, size - margin)
            if all(
                not (x0 - margin < px < x1 + margin and y0 - margin < py < y1 + margin)
                for x0, y0, x1, y1 in placed
            ):
                return px, py
        return size / 2, size / 2  # pragma: no cover - the boxes cover at most a fraction of the arena

    sx, sy = free_point(0.08 * size)
    world.start = Pose(sx, sy, rng.uniform(0.0, 360.0))
    for g in range(goals):
        world.set_location(f"g{g}", free_point(0.05 * size))
    return world
