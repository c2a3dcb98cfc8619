"""Building a large world in one go."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from situated.geometry import Point, Segment
from situated.world import Pose, World


def bulk_world(walls: Iterable[Segment], locations: Mapping[str, Point], start: Pose) -> World:
    """A world with ``walls`` (ids ``wall-0``, ...), prepared for hit tests once."""
    return World(walls, locations, start)
