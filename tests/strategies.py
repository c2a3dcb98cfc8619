"""Hypothesis strategies shared by the tests."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from situated import Point, Segment, Trace

# Small integer coordinates make float arithmetic exact, so the geometry can be
# compared with an exact rational reference.
coord = st.integers(min_value=-20, max_value=20).map(float)
points = st.builds(Point, coord, coord)
segments = st.builds(Segment, points, points)

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
headings = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)


def traces(values: st.SearchStrategy[object], max_size: int = 12) -> st.SearchStrategy[Trace[object]]:
    """Percept traces from tick 1 with values drawn from ``values``."""
    return st.lists(values, min_size=1, max_size=max_size).map(Trace)


# A world for the delivery robot: a few walls away from the start, and locations.
far_coord = st.integers(min_value=-60, max_value=120).map(float)
wall_lists = st.lists(
    st.tuples(far_coord, far_coord, far_coord, far_coord).filter(
        # keep walls clear of the start pose so the robot does not start inside one
        lambda w: min(abs(w[0]), abs(w[2])) > 8 or min(abs(w[1]), abs(w[3])) > 8
    ),
    max_size=4,
)
location_maps = st.dictionaries(
    st.sampled_from(["a", "b", "c", "d"]), st.tuples(far_coord, far_coord), min_size=1, max_size=4
)

# Walls of every size, for the wall index: short ones among the query points near the origin,
# far ones anywhere in the world's range, and long ones passing near the origin from far away.
WORLD_LIMIT = 1e6  # situated.world.MAX_COORDINATE
_anywhere = st.floats(min_value=-WORLD_LIMIT, max_value=WORLD_LIMIT, allow_nan=False)
_near = st.floats(min_value=-30, max_value=30, allow_nan=False)


def _through(ox: float, oy: float, angle: float, r0: float, r1: float) -> Segment:
    """A wall from ``r0`` on one side of (ox, oy) to ``r1`` on the other, along ``angle`` degrees."""
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))

    def clip(v: float) -> float:
        return max(-WORLD_LIMIT, min(WORLD_LIMIT, v))

    return Segment(Point(clip(ox - r0 * c), clip(oy - r0 * s)), Point(clip(ox + r1 * c), clip(oy + r1 * s)))


index_walls = st.one_of(
    st.builds(Segment, st.builds(Point, _near, _near), st.builds(Point, _near, _near)),
    st.builds(Segment, st.builds(Point, _anywhere, _anywhere), st.builds(Point, _anywhere, _anywhere)),
    st.builds(
        _through,
        _near,
        _near,
        st.floats(0, 360),
        st.floats(0, WORLD_LIMIT * 1.5),
        st.floats(0, WORLD_LIMIT * 1.5),
    ),
)

# Host names as a Host header carries them, for the viewer's check of which names it answers to.
host_labels = st.from_regex(r"[a-z0-9]([a-z0-9-]{0,10}[a-z0-9])?", fullmatch=True)
host_names = st.lists(host_labels, min_size=1, max_size=4).map(".".join)


_small = st.integers(min_value=-30, max_value=130)
_xy = st.tuples(_small, _small).map(list)
_wall = st.tuples(_xy, _xy).filter(lambda w: w[0] != w[1]).map(list)


@st.composite
def scripted_world_files(draw: st.DrawFn, *, moving_plan: bool = True) -> dict[str, object]:  # noqa: C901 - one branch per edit
    """The data of a world file with ``events:``: walls, obstacles and locations edited over 150 ticks.

    Every script is valid for its world: only what events added is removed,
    and the plan's locations stay (with ``moving_plan`` they move, some along a path).
    """
    walls = draw(st.lists(_wall, max_size=5))
    locations = {"a": draw(_xy), "b": draw(_xy)}
    plan = draw(st.lists(st.sampled_from(["a", "b"]), min_size=1, max_size=3))
    have = [f"wall-{i}" for i in range(len(walls))]
    added: list[str] = []
    obstacles: list[str] = []
    extra: list[str] = []
    events: list[dict[str, object]] = []
    for n, tick in enumerate(sorted(draw(st.lists(st.integers(1, 150), max_size=8)))):
        kinds = ["add_wall", "add_obstacle", "add_location"] + ["move_location"] * (
            moving_plan or bool(extra)
        )
        kinds += ["move_wall"] * bool(have) + ["remove_wall"] * bool(added)
        kinds += ["remove_obstacle"] * bool(obstacles) + ["remove_location"] * bool(extra)
        kind = draw(st.sampled_from(kinds))
        if kind == "add_wall":
            added.append(f"w{n}")
            have.append(f"w{n}")
            edit: dict[str, object] = {"id": f"w{n}", "wall": draw(_wall)}
        elif kind == "move_wall":
            edit = {"id": draw(st.sampled_from(have)), "to": draw(_wall)}
        elif kind == "remove_wall":
            gone = draw(st.sampled_from(added))
            added.remove(gone)
            have.remove(gone)
            edit = {"id": gone}
        elif kind == "add_obstacle":
            obstacles.append(f"box{n}")
            edit = {"name": f"box{n}", "corners": draw(st.lists(_xy, min_size=2, max_size=4))}
        elif kind == "remove_obstacle":
            edit = {"name": obstacles.pop(draw(st.integers(0, len(obstacles) - 1)))}
        elif kind == "add_location":
            extra.append(f"x{n}")
            edit = {"name": f"x{n}", "position": draw(_xy)}
        elif kind == "move_location":
            edit = {"name": draw(st.sampled_from(["a", "b"] * moving_plan + extra)), "to": draw(_xy)}
        else:
            edit = {"name": extra.pop(draw(st.integers(0, len(extra) - 1)))}
        events.append({"at": tick, kind: edit})
    if moving_plan and draw(st.booleans()):  # a moving target
        follow = {
            "name": draw(st.sampled_from(["a", "b"])),
            "path": draw(st.lists(_xy, min_size=1, max_size=3)),
            "speed": draw(st.sampled_from([0.0, 0.25, 0.5, 1.5])),
            "back_and_forth": draw(st.booleans()),
        }
        timing = draw(st.sampled_from([{}, {"from": 20, "every": 3}, {"every": 7, "until": 90}]))
        events.insert(draw(st.integers(0, len(events))), {**timing, "follow": follow})
    if walls and draw(st.booleans()):  # a wall that keeps moving, on a period
        seg = draw(_wall)
        events.append(
            {
                "every": draw(st.integers(1, 40)),
                "from": draw(st.integers(1, 60)),
                "move_wall": {"id": "wall-0", "to": seg},
            }
        )
    return {"walls": walls, "locations": locations, "plan": plan, "events": events}
