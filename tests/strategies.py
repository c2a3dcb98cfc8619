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
