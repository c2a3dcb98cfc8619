"""Hypothesis strategies shared by the tests."""

from __future__ import annotations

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

# Host names as a Host header carries them, for the viewer's check of which names it answers to.
host_labels = st.from_regex(r"[a-z0-9]([a-z0-9-]{0,10}[a-z0-9])?", fullmatch=True)
host_names = st.lists(host_labels, min_size=1, max_size=4).map(".".join)
