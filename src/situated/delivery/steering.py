"""The seed's steering rule, written once: towards the goal's direction, straight within ±``straight_within``.

With G the goal's direction from the robot and C its compass heading, both in
degrees, the seed's middle layer computes d = (G - C + 540) mod 360 - 180, the
signed turn from C onto G in [-180, 180), positive to the left; it steers
left when d > ``straight_within``, right when d < -``straight_within``, and
straight otherwise, and left whenever the whisker is on. The middle layer, the
pipeline and the controllers with a belief state all steer by these
functions. The batched engine's numba kernel, the rule programs and the plain
benchmark reference keep their own copies on purpose (compiled arrays, the
book's rules, a baseline with no framework); ``tests/test_decisions.py``
holds each of them equal to these.
"""

from __future__ import annotations

import math
from typing import Final

from situated.geometry import Point

from .body import Steer

__all__ = ["goal_direction", "heading_difference", "steer", "steer_towards"]

_LEFT: Final = Steer.LEFT
_STRAIGHT: Final = Steer.STRAIGHT
_RIGHT: Final = Steer.RIGHT
# Read once: compiled code would look a math function up in the module's dict on every call.
_atan2: Final = math.atan2
#: ``x * _DEGREES`` is ``math.degrees(x)`` bit for bit: CPython multiplies by the same constant.
_DEGREES: Final = 180.0 / math.pi


def heading_difference(goal: float, current: float) -> float:
    """The signed turn from heading ``current`` onto heading ``goal``, in ``[-180, 180)``; positive is left.

    This is the seed's ``(G - C + 540) mod 360 - 180``.
    """
    return (goal - current + 540.0) % 360.0 - 180.0


def goal_direction(x: float, y: float, compass: float, goal: Point) -> float:
    """The seed's d: the signed turn from ``compass`` onto the direction from (x, y) to ``goal``."""
    return heading_difference(_atan2(goal.y - y, goal.x - x) * _DEGREES, compass)


def steer_towards(x: float, y: float, compass: float, goal: Point, within: float) -> Steer:
    """The seed's ``goal_is``: left if d > ``within``, right if d < -``within``, else straight."""
    d = goal_direction(x, y, compass, goal)
    if d > within:
        return _LEFT
    if d < -within:
        return _RIGHT
    return _STRAIGHT


def steer(whisker: bool, x: float, y: float, compass: float, goal: Point | None, within: float) -> Steer:
    """The seed middle layer's command: left while the whisker is on, else straight or towards the goal."""
    if whisker:
        return _LEFT
    if goal is None:
        return _STRAIGHT
    return steer_towards(x, y, compass, goal, within)
