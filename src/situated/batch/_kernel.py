"""The compiled kernels of the batched engine (numba).

Every float operation here is the one :mod:`situated.delivery` performs, in the
same order, so a robot stepped here takes the single-robot engine's commands
and reaches its positions bit for bit (CPython and numba both call the C
library's ``cos``, ``sin`` and ``atan2``; numba does not contract ``a*b - c*d``
into fused multiply-adds unless asked to with ``fastmath``, which is never used).

Robots do not sense each other, so each robot is stepped through all the
ticks of a call before the next one (robot-major order): its state stays in
registers, and the two cores split the robots between them with ``prange``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

F = TypeVar("F", bound=Callable[..., Any])


def prefer_workqueue() -> None:
    """Before the first parallel kernel runs, choose numba's own work queue, unless someone else chose.

    Numba picks one threading layer per process, when parallel code first
    runs, so importing this module must not pick it: a program that imports
    ``situated.batch`` and runs its own parallel numba code keeps numba's
    default. The work queue is chosen only here, just before this package's
    first parallel call, and only if no layer is running yet and neither
    ``NUMBA_THREADING_LAYER`` nor ``numba.config.THREADING_LAYER`` names one
    (OpenMP measured slower on these kernels, ``docs/batch.md``).
    """
    try:
        numba.threading_layer()  # type: ignore[attr-defined]
    except ValueError:  # no threading layer launched yet
        if "NUMBA_THREADING_LAYER" not in os.environ and numba.config.THREADING_LAYER == "default":  # type: ignore[attr-defined]
            numba.config.THREADING_LAYER = "workqueue"  # type: ignore[attr-defined]


EPS = 1e-9
"""How close to a threshold a decision must be to count as a tie."""
_EPS2 = EPS * EPS
_D2R = math.pi / 180.0  # CPython's math.radians multiplies by this constant
_R2D = 180.0 / math.pi  # and math.degrees by this one

# Columns of the per-robot float state.
X, Y, H, PGX, PGY = range(5)
N_FSTATE = 5
# Columns of the per-robot integer state.
(
    CRASHED,
    ACTIVE,
    HAS_PREV,
    LEG,
    TODO,
    GOAL,
    MOVES,
    WHISKER_TICKS,
    OUTCOME,
    END_TICK,
    LAST_CMD,
    TIE_TICK,
    TIE_KIND,
    TIE_COUNT,
    STOP_TICK,
    ARRIVALS,
) = range(16)
N_ISTATE = 16
# Columns of the per-robot float parameters.
SPEED, TURN, WANGLE, WLEN, WITHIN, ARRIVE = range(6)
N_FPARAM = 6
# Columns of the per-robot integer parameters.
GIVE_UP, MAX_TICKS, PLAN_OFF, PLAN_LEN, WORLD, GROUP = range(6)
N_IPARAM = 6
# Columns of a wall row in the grid's cells.
N_WALL = 9  # cx, cy, dx, dy, minx, maxx, miny, maxy, length
# Per-world grid parameters (float) and offsets (int).
G_OX, G_OY, G_CELL = range(3)
G_NX, G_NY, G_OFF = range(3)

# Commands, as the kernel writes them.
CMD_NONE, CMD_LEFT, CMD_STRAIGHT, CMD_RIGHT = -1, 0, 1, 2
# Event kinds: bit flags, so a caller can ask to stop on several.
EV_ARRIVED, EV_GAVE_UP, EV_CRASHED, EV_DONE, EV_TIMED_OUT, EV_TIE, EV_WORLD_EDITED = (1, 2, 4, 8, 16, 32, 64)
# Outcomes.
OUT_RUNNING, OUT_DONE, OUT_CRASHED, OUT_TIMED_OUT = range(4)
# What a tie was about.
TIE_WHISKER, TIE_CRASH, TIE_STEER, TIE_ARRIVE = range(1, 5)


# IEEE division (no zero checks, as parallel=True implies): every divisor here is non-zero or guarded,
# so results are CPython's, and the checks' branches cost the serial kernels about half their speed.
def _jit(fn: F) -> F:
    return cast("F", numba.njit(cache=True, nogil=True, error_model="numpy")(fn))


def _pjit(fn: F) -> F:
    return cast("F", numba.njit(cache=True, nogil=True, parallel=True)(fn))


@_jit
def _within(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> bool:  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


@_jit
def _dist2(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    vx = bx - ax
    vy = by - ay
    length2 = vx * vx + vy * vy
    u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * vx + (py - ay) * vy) / length2))
    ex = px - (ax + u * vx)
    ey = py - (ay + u * vy)
    return ex * ex + ey * ey


@_jit
def hits(  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    ax: float,
    ay: float,
    bx: float,
    by: float,
    lab: float,
    walls: np.ndarray,
    lo: int,
    hi: int,
) -> tuple[bool, bool]:
    """Whether segment AB (of length ``lab``) touches a wall in ``walls[lo:hi]``, and whether that is a tie.

    A tie is an answer that moving either segment by 1e-9 could change: the
    segments pass within 1e-9 of each other without a robust crossing.
    """
    lox, hix = (ax, bx) if ax <= bx else (bx, ax)
    loy, hiy = (ay, by) if ay <= by else (by, ay)
    hit = False
    fragile = False
    tab = EPS * lab
    for k in range(lo, hi):
        minx = walls[k, 4]
        maxx = walls[k, 5]
        miny = walls[k, 6]
        maxy = walls[k, 7]
        if maxx < lox - EPS or minx > hix + EPS or maxy < loy - EPS or miny > hiy + EPS:
            continue
        cx = walls[k, 0]
        cy = walls[k, 1]
        dx = walls[k, 2]
        dy = walls[k, 3]
        tcd = EPS * walls[k, 8]
        d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
        d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
        d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
        weak = False
        if abs(d1) <= tcd or abs(d2) <= tcd or abs(d3) <= tab or abs(d4) <= tab:
            weak = (
                min(
                    _dist2(ax, ay, cx, cy, dx, dy),
                    _dist2(bx, by, cx, cy, dx, dy),
                    _dist2(cx, cy, ax, ay, bx, by),
                    _dist2(dx, dy, ax, ay, bx, by),
                )
                < _EPS2
            )
        fragile = fragile or weak
        # The core's exact decision, operation for operation.
        if maxx < lox or minx > hix or maxy < loy or miny > hiy:
            continue
        if (d1 > 0 and d2 > 0) or (d1 < 0 and d2 < 0):
            continue
        if (d3 > 0 and d4 > 0) or (d3 < 0 and d4 < 0):
            continue
        this = (d1 != 0 and d2 != 0 and d3 != 0 and d4 != 0) or (
            (d1 == 0 and _within(cx, cy, dx, dy, ax, ay))
            or (d2 == 0 and _within(cx, cy, dx, dy, bx, by))
            or (d3 == 0 and _within(ax, ay, bx, by, cx, cy))
            or (d4 == 0 and _within(ax, ay, bx, by, dx, dy))
        )
        if this:
            if not weak:
                return True, False
            hit = True
    return hit, fragile


@_jit
def cell_range(  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    x: float,
    y: float,
    w: int,
    gf: np.ndarray,
    gi: np.ndarray,
    cells: np.ndarray,
) -> tuple[int, int, int]:
    """World ``w``'s wall rows for the cell holding (x, y): ``lo:near`` for a move, ``lo:hi`` for a whisker.

    Outside the grid, the range is the world's last cell: the walls that reach
    beyond the grid (usually none).
    """
    cell = gf[w, G_CELL]
    fi = math.floor((x - gf[w, G_OX]) / cell)
    fj = math.floor((y - gf[w, G_OY]) / cell)
    nx = gi[w, G_NX]
    ny = gi[w, G_NY]
    c = gi[w, G_OFF] + nx * ny
    if fi >= 0 and fj >= 0 and fi < nx and fj < ny:
        c = gi[w, G_OFF] + int(fi) * ny + int(fj)
    return cells[c, 0], cells[c, 1], cells[c, 2]


@_jit
def mod360(a: float) -> float:
    """Python's ``a % 360.0``, bit for bit, without the C library's ``fmod`` in the common ranges.

    For ``a`` in [360, 720] the subtraction is exact (Sterbenz's lemma), and
    for ``a`` in [-360, 0) Python's own rule is ``fmod(a, 360) + 360`` with
    ``fmod(a, 360) == a``.
    """
    if 0.0 <= a < 360.0:
        return a
    if 360.0 <= a < 720.0:
        return a - 360.0
    if -360.0 < a < 0.0:
        return a + 360.0
    return a % 360.0


@_jit
def normalize(h: float) -> float:
    """The core's ``normalize_heading``."""
    r = mod360(h)
    return 0.0 if r >= 360.0 else r


@_jit
def vectors(h: float, speed: float, wangle: float, wlen: float) -> tuple[float, float, float, float]:
    """The body's move and whisker vectors at heading ``h``, as ``DeliveryBody`` computes them."""
    move = h * _D2R
    wh = (h - wangle) * _D2R
    return speed * math.cos(move), speed * math.sin(move), wlen * math.cos(wh), wlen * math.sin(wh)


@_jit
def vector_table(params: np.ndarray) -> np.ndarray:
    """Move and whisker vectors at every whole-degree heading, for each (speed, whisker angle, length)."""
    out = np.empty((params.shape[0], 360, 4))
    for g in range(params.shape[0]):
        for d in range(360):
            v = vectors(float(d), params[g, 0], params[g, 1], params[g, 2])
            out[g, d, 0] = v[0]
            out[g, d, 1] = v[1]
            out[g, d, 2] = v[2]
            out[g, d, 3] = v[3]
    return out


@_jit
def _vectors_at(  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    h: float, table: np.ndarray, grp: int, speed: float, wangle: float, wlen: float
) -> tuple[float, float, float, float]:
    # Headings are usually whole degrees (a whole start heading turned by whole degrees).
    if 0.0 <= h < 360.0:
        d = int(h)
        if d == h:
            return table[grp, d, 0], table[grp, d, 1], table[grp, d, 2], table[grp, d, 3]
    return vectors(h, speed, wangle, wlen)


@_jit
def _event(ev: np.ndarray, ev_count: np.ndarray, i: int, t: int, kind: int, loc: int) -> None:  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    k = ev_count[i]
    if k < ev.shape[1]:
        ev[i, k, 0] = t
        ev[i, k, 1] = kind
        ev[i, k, 2] = loc
        ev_count[i] = k + 1


@_jit
def _tie(ist: np.ndarray, ev: np.ndarray, ev_count: np.ndarray, i: int, t: int, kind: int) -> None:  # noqa: PLR0913, PLR0917 - plain numbers and arrays, as in situated.geometry
    if ist[i, TIE_COUNT] == 0:
        ist[i, TIE_TICK] = t
        ist[i, TIE_KIND] = kind
        _event(ev, ev_count, i, t, EV_TIE, kind)
    ist[i, TIE_COUNT] += 1


def _inline_copy(fn: F) -> F:
    """A copy of the jitted ``fn`` whose body numba puts in place of each call."""
    return cast("F", numba.njit(nogil=True, error_model="numpy", inline="always")(cast("Any", fn).py_func))


# No reference counting in the robot loop: it allocates nothing, and the counts numba keeps on
# the arrays it hands to inlined helpers cost about a tenth of a tick.
_NO_REFCOUNTS: dict[str, Any] = {"_nrt": False}


def _jit_uncounted(fn: F) -> F:
    """:func:`_jit` without reference counting, for functions that allocate nothing."""
    return cast("F", numba.njit(cache=True, nogil=True, error_model="numpy", **_NO_REFCOUNTS)(fn))


# The robot loop's and the vector env's copies of hits and _vectors_at: a call passes the walls
# array field by field, up to twice a tick.
_hits_inline = _inline_copy(hits)
_vectors_inline = _inline_copy(_vectors_at)


@_jit_uncounted
def _run_one(  # noqa: C901, PLR0912, PLR0913, PLR0915, PLR0917 - the hot loop of the batched engine, kept in one piece
    i: int,
    t0: int,
    t_end: int,
    stop_mask: int,
    fst: np.ndarray,
    ist: np.ndarray,
    fpar: np.ndarray,
    ipar: np.ndarray,
    plans: np.ndarray,
    loc_xy: np.ndarray,
    gf: np.ndarray,
    gi: np.ndarray,
    cells: np.ndarray,
    walls: np.ndarray,
    vers: np.ndarray,
    table: np.ndarray,
    ev: np.ndarray,
    ev_count: np.ndarray,
    cmd_log: np.ndarray,
) -> None:
    """Robot ``i``'s ticks ``t0 + 1`` to ``t_end`` (see :func:`run_robots`)."""
    x = fst[i, X]
    y = fst[i, Y]
    h = fst[i, H]
    pgx = fst[i, PGX]
    pgy = fst[i, PGY]
    crashed = ist[i, CRASHED] != 0
    has_prev = ist[i, HAS_PREV] != 0
    leg = ist[i, LEG]
    todo = ist[i, TODO]
    goal = ist[i, GOAL]
    moves = ist[i, MOVES]
    wticks = ist[i, WHISKER_TICKS]
    arrivals = ist[i, ARRIVALS]
    cmd = ist[i, LAST_CMD]
    speed = fpar[i, SPEED]
    turn = fpar[i, TURN]
    wangle = fpar[i, WANGLE]
    wlen = fpar[i, WLEN]
    within = fpar[i, WITHIN]
    arrive = fpar[i, ARRIVE]
    # Beyond this squared distance the goal is neither reached nor a tie, and the square root can wait.
    far = arrive * (1.0 + 1e-9) + 1e-6
    far2 = far * far
    # For the steering's quick test (see below): the threshold's direction.
    quick = speed > 0.0 and 0.0 < within < 180.0
    cw = math.cos(within * _D2R)
    sw = math.sin(within * _D2R)
    give_up = ipar[i, GIVE_UP]
    max_ticks = ipar[i, MAX_TICKS]
    poff = ipar[i, PLAN_OFF]
    plen = ipar[i, PLAN_LEN]
    w = ipar[i, WORLD]
    grp = ipar[i, GROUP]
    # The world's grid, and the goal's position: neither changes during a call.
    ox = gf[w, G_OX]
    oy = gf[w, G_OY]
    cell = gf[w, G_CELL]
    gnx = gi[w, G_NX]
    gny = gi[w, G_NY]
    goff = gi[w, G_OFF]
    gout = goff + gnx * gny  # the cell for points outside the grid
    gx = loc_xy[goal, 0] if goal >= 0 else 0.0
    gy = loc_xy[goal, 1] if goal >= 0 else 0.0
    log = cmd_log.shape[1] >= t_end - t0
    active = True
    mvx, mvy, wvx, wvy = _vectors_inline(h, table, grp, speed, wangle, wlen)
    # Whole-degree headings turned by whole degrees stay whole: the table's row is then kept as an index.
    td = int(turn) if 0.0 <= turn < 360.0 and int(turn) == turn else -1
    hd = int(h) if 0.0 <= h < 360.0 and int(h) == h else -1
    whole = td >= 0 and hd >= 0
    ist[i, STOP_TICK] = 0
    vcell = -1  # the last versioned cell the robot was in, and its version then
    vlast = 0
    for t in range(t0 + 1, t_end + 1):
        kinds = 0
        # (1) The body senses: the whisker, at the current pose, in the cell cell_range finds.
        fi = math.floor((x - ox) / cell)
        fj = math.floor((y - oy) / cell)
        c = gout
        if 0 <= fi < gnx and 0 <= fj < gny:
            c = goff + int(fi) * gny + int(fj)
        lo = cells[c, 0]
        near = cells[c, 1]
        hi = cells[c, 2]
        if lo < 0:  # a cell that scripted edits within this call rewrite: its rows as at tick t
            v = -1 - lo
            if c == vcell:  # ticks only go forward: on from the version of the tick before
                v = vlast
            while vers[v + 1, 0] <= t:
                v += 1
            lo = vers[v, 1]
            near = vers[v, 2]
            hi = vers[v, 3]
            vcell = c
            vlast = v
        whisker = False
        if hi > lo:
            whisker, weak = _hits_inline(x, y, x + wvx, y + wvy, wlen, walls, lo, hi)
            if weak:
                _tie(ist, ev, ev_count, i, t, TIE_WHISKER)
                kinds |= EV_TIE
        wticks += whisker
        # (2) The middle layer perceives, against the previous goal.
        arrived = False
        if has_prev:
            dx = x - pgx
            dy = y - pgy
            d2 = dx * dx + dy * dy
            if d2 <= far2:
                dist = math.sqrt(d2)
                arrived = dist < arrive
                if abs(dist - arrive) <= EPS:
                    _tie(ist, ev, ev_count, i, t, TIE_ARRIVE)
                    kinds |= EV_TIE
        gave_up = has_prev and give_up > 0 and leg >= give_up
        # (3) The top layer perceives and steps.
        finished = False
        if arrived or gave_up:
            if arrived:
                arrivals += 1
                kinds |= EV_ARRIVED
                _event(ev, ev_count, i, t, EV_ARRIVED, plans[poff + todo - 1])
            else:
                kinds |= EV_GAVE_UP
                _event(ev, ev_count, i, t, EV_GAVE_UP, plans[poff + todo - 1])
            finished = todo >= plen or crashed
            if todo < plen:
                goal = plans[poff + todo]
                todo += 1
                gx = loc_xy[goal, 0]
                gy = loc_xy[goal, 1]
        elif crashed:
            finished = True
        elif goal < 0:
            if todo < plen:
                goal = plans[poff + todo]
                todo += 1
                gx = loc_xy[goal, 0]
                gy = loc_xy[goal, 1]
            else:
                finished = True
        # (4) The middle layer steps: remember the goal, choose the steering.
        have = goal >= 0
        if have == has_prev and (not have or (gx == pgx and gy == pgy)):
            leg += 1
        else:
            has_prev = have
            pgx = gx if have else 0.0
            pgy = gy if have else 0.0
            leg = 1
        # The goal's direction against the heading (the move vector), by products:
        # u and v are |g| cos and sin of the bearing, a and b sin(bearing -/+ within).
        # Where they are 1e-7 clear of every threshold (thousands of times the
        # 1e-9 that makes a tie, millions of times their rounding) they decide as
        # atan2 would; only otherwise is the bearing computed, as the core does.
        ex = gx - x
        ey = gy - y
        u = ex * mvx + ey * mvy
        v = ey * mvx - ex * mvy
        m = 1e-7 * (abs(u) + abs(v))
        a = v * cw - u * sw
        b = v * cw + u * sw
        go_left = (v > m) & (a > m)
        go_right = (v < -m) & (b < -m)
        go_straight = (a < -m) & (b > m) & ((u > 0.0) | (abs(v) > m))
        if whisker:
            cmd = CMD_LEFT
        elif not have:
            cmd = CMD_STRAIGHT
        elif quick and go_left:
            cmd = CMD_LEFT
        elif quick and go_right:
            cmd = CMD_RIGHT
        elif quick and go_straight:
            cmd = CMD_STRAIGHT
        else:
            d = mod360(math.atan2(ey, ex) * _R2D - h + 540.0) - 180.0
            if abs(d - within) <= EPS or abs(d + within) <= EPS or d < -180.0 + EPS or d > 180.0 - EPS:
                _tie(ist, ev, ev_count, i, t, TIE_STEER)
                kinds |= EV_TIE
            if d > within:
                cmd = CMD_LEFT
            elif d < -within:
                cmd = CMD_RIGHT
            else:
                cmd = CMD_STRAIGHT
        if log:
            cmd_log[i, t - t0 - 1] = cmd
        # (5) The body acts: turn, then move unless the move touches a wall.
        if not crashed:
            nh = h
            nd = hd
            if cmd == CMD_LEFT:
                nh = h + turn
                if nh >= 360.0:
                    nh = normalize(nh)
                nd = hd + td
                if nd >= 360:
                    nd -= 360
            elif cmd == CMD_RIGHT:
                nh = h - turn
                if nh < 0.0:
                    nh = normalize(nh)
                nd = hd - td
                if nd < 0:
                    nd += 360
            if whole:
                nmvx = table[grp, nd, 0]
                nmvy = table[grp, nd, 1]
                nwvx = table[grp, nd, 2]
                nwvy = table[grp, nd, 3]
            else:
                nmvx, nmvy, nwvx, nwvy = _vectors_inline(nh, table, grp, speed, wangle, wlen)
            nx = x + nmvx
            ny = y + nmvy
            hit = False
            if near > lo:
                hit, weak = _hits_inline(x, y, nx, ny, speed, walls, lo, near)
                if weak:
                    _tie(ist, ev, ev_count, i, t, TIE_CRASH)
                    kinds |= EV_TIE
            if hit:
                crashed = True
            else:
                x = nx
                y = ny
                h = nh
                hd = nd
                mvx, mvy, wvx, wvy = nmvx, nmvy, nwvx, nwvy
                moves += 1
        if finished:
            kinds |= EV_CRASHED if crashed else EV_DONE
            _event(ev, ev_count, i, t, EV_CRASHED if crashed else EV_DONE, -1)
            ist[i, OUTCOME] = OUT_CRASHED if crashed else OUT_DONE
            ist[i, END_TICK] = t
            active = False
        elif t >= max_ticks:
            kinds |= EV_TIMED_OUT
            _event(ev, ev_count, i, t, EV_TIMED_OUT, -1)
            ist[i, OUTCOME] = OUT_TIMED_OUT
            ist[i, END_TICK] = t
            active = False
        if kinds & stop_mask:
            ist[i, STOP_TICK] = t
            break
        if not active:
            break
    fst[i, X] = x
    fst[i, Y] = y
    fst[i, H] = h
    fst[i, PGX] = pgx
    fst[i, PGY] = pgy
    ist[i, ACTIVE] = active
    ist[i, CRASHED] = crashed
    ist[i, HAS_PREV] = has_prev
    ist[i, LEG] = leg
    ist[i, TODO] = todo
    ist[i, GOAL] = goal
    ist[i, MOVES] = moves
    ist[i, WHISKER_TICKS] = wticks
    ist[i, ARRIVALS] = arrivals
    ist[i, LAST_CMD] = cmd


@_pjit
def run_robots(  # noqa: PLR0913, PLR0917 - plain arrays in
    t0: int,
    t_end: int,
    stop_mask: int,
    fst: np.ndarray,
    ist: np.ndarray,
    fpar: np.ndarray,
    ipar: np.ndarray,
    plans: np.ndarray,
    loc_xy: np.ndarray,
    gf: np.ndarray,
    gi: np.ndarray,
    cells: np.ndarray,
    walls: np.ndarray,
    vers: np.ndarray,
    table: np.ndarray,
    ev: np.ndarray,
    ev_count: np.ndarray,
    cmd_log: np.ndarray,
    order: np.ndarray,
) -> None:
    """Step every active robot through ticks ``t0 + 1`` to ``t_end``, the three layers each tick.

    A robot stops early after a tick with an event in ``stop_mask``
    (``ist[i, STOP_TICK]`` says when), when its plan is finished, when it has
    crashed, or at its tick limit. ``cmd_log``, when it has a column per tick,
    receives every command. Robots are stepped in ``order`` (any permutation:
    they do not see each other); robots near each other in it share the walls
    in the cache.

    ``cells`` rows are (first wall row, end of the near rows, end of the
    rows), except that a cell whose first row is ``-1 - v`` (negative) is one
    that world edits due within the call rewrite: at tick ``t`` it has the
    rows of the last of ``vers[v], vers[v + 1], ...`` (rows: first tick,
    first row, end of the near rows, end of the rows) whose first tick is at
    most ``t``; a row whose first tick is beyond every tick ends the list.
    The edits leave their old rows in ``walls``, so one call runs through them.
    """
    for q in numba.prange(order.shape[0]):
        i = order[q]
        if ist[i, ACTIVE] != 0:
            _run_one(
                i,
                t0,
                t_end,
                stop_mask,
                fst,
                ist,
                fpar,
                ipar,
                plans,
                loc_xy,
                gf,
                gi,
                cells,
                walls,
                vers,
                table,
                ev,
                ev_count,
                cmd_log,
            )


@_jit
def gather_events(
    ev: np.ndarray, ev_count: np.ndarray, t0: int, t_end: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The events of ticks ``t0 + 1`` to ``t_end`` in ``ev``, by tick, then robot, then as recorded.

    A counting sort on the tick: a sort of the whole list cost about a tenth of a call.
    """
    starts = np.zeros(t_end - t0 + 2, dtype=np.int64)
    for i in range(ev.shape[0]):
        for j in range(ev_count[i]):
            starts[ev[i, j, 0] - t0] += 1
    total = 0
    for d in range(starts.shape[0]):
        c = starts[d]
        starts[d] = total
        total += c
    tick = np.empty(total, dtype=np.int64)
    robot = np.empty(total, dtype=np.int64)
    kind = np.empty(total, dtype=np.int64)
    code = np.empty(total, dtype=np.int64)
    for i in range(ev.shape[0]):
        for j in range(ev_count[i]):
            d = ev[i, j, 0] - t0
            r = starts[d]
            starts[d] = r + 1
            tick[r] = ev[i, j, 0]
            robot[r] = i
            kind[r] = ev[i, j, 1]
            code[r] = ev[i, j, 2]
    return tick, robot, kind, code


@_jit
def _y_span(ax: float, ay: float, bx: float, by: float, xlo: float, xhi: float) -> tuple[float, float]:  # noqa: PLR0913, PLR0917 - plain numbers, as in situated.geometry
    """The lowest and highest y of segment AB's points with x in [xlo, xhi] (all of AB's if none)."""
    if ax > bx:
        ax, ay, bx, by = bx, by, ax, ay
    lo = max(xlo, ax)
    hi = min(xhi, bx)
    if bx == ax or lo > hi:
        return min(ay, by), max(ay, by)
    ya = ay + (by - ay) * ((lo - ax) / (bx - ax))
    yb = ay + (by - ay) * ((hi - ax) / (bx - ax))
    return min(ya, yb), max(ya, yb)


@_jit
def _grid_pass(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    segs: np.ndarray,
    reach: float,
    near: float,
    cell: float,
    ox: float,
    oy: float,
    ny: int,
    nx: int,
    fill: np.ndarray,
    rows: np.ndarray,
) -> int:
    """Count each cell's walls within ``near`` and within ``reach`` into ``fill``, or, given room, write them.

    Counting: ``fill[c, 0]`` and ``fill[c, 1]`` gain the near and the other
    walls. Writing: ``fill[c]`` holds where the cell's next near and next
    other wall go, and each wall's row is written there. Cell ``nx * ny``
    is the one for points outside the grid: it lists, as near, every wall
    that may reach beyond the grid. Only cells along a wall are examined
    (returned: how many), so a wall costs in proportion to its length within
    the grid, not to its bounding box.
    """
    diag = cell * 0.7072 + 1e-6
    slack = reach + diag
    slack2 = slack * slack
    near2 = (near + diag) * (near + diag)
    write = rows.shape[0] > 0
    # A wall this far inside the grid's edge (and half a cell more, for rounding) is out of reach from beyond.
    in_lox = ox + 0.5 * cell + reach
    in_hix = ox + nx * cell - 0.5 * cell - reach
    in_loy = oy + 0.5 * cell + reach
    in_hiy = oy + ny * cell - 0.5 * cell - reach
    examined = 0
    for k in range(segs.shape[0]):
        cx, cy, dx, dy = segs[k, 0], segs[k, 1], segs[k, 2], segs[k, 3]
        minx, maxx, miny, maxy = min(cx, dx), max(cx, dx), min(cy, dy), max(cy, dy)
        i0 = max(0, math.floor((minx - reach - ox) / cell))
        i1 = min(nx - 1, math.floor((maxx + reach - ox) / cell))
        j0 = max(0, math.floor((miny - reach - oy) / cell))
        j1 = min(ny - 1, math.floor((maxy + reach - oy) / cell))
        # Where a column is taller than the wall's neighbourhood in it can be, only the cells
        # within slack of the wall's part in the column's strip are examined (a cell of margin).
        narrow = j1 - j0 > 2.0 * slack / cell + 4.0
        outside = not (minx >= in_lox and maxx <= in_hix and miny >= in_loy and maxy <= in_hiy)
        for i in range(i0, i1 + 1):
            px = ox + (i + 0.5) * cell
            ja = j0
            jb = j1
            if narrow:
                ylo, yhi = _y_span(cx, cy, dx, dy, px - slack, px + slack)
                ja = max(j0, math.floor((ylo - slack - oy) / cell) - 1)
                jb = min(j1, math.floor((yhi + slack - oy) / cell) + 1)
            for j in range(ja, jb + 1):
                examined += 1
                d2 = _dist2(px, oy + (j + 0.5) * cell, cx, cy, dx, dy)
                if d2 > slack2:
                    continue
                _grid_put(fill, rows, i * ny + j, 0 if d2 <= near2 else 1, write, cx, cy, dx, dy)
        if outside:
            _grid_put(fill, rows, nx * ny, 0, write, cx, cy, dx, dy)
    return examined


@_jit
def _grid_put(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    fill: np.ndarray,
    rows: np.ndarray,
    c: int,
    side: int,
    write: bool,
    cx: float,
    cy: float,
    dx: float,
    dy: float,
) -> None:
    """Count the wall CD in cell ``c``'s ``side`` (0 near, 1 other), or write its row there."""
    if not write:
        fill[c, side] += 1
        return
    r = fill[c, side]
    fill[c, side] = r + 1
    rows[r, 0] = cx
    rows[r, 1] = cy
    rows[r, 2] = dx
    rows[r, 3] = dy
    rows[r, 4] = min(cx, dx)
    rows[r, 5] = max(cx, dx)
    rows[r, 6] = min(cy, dy)
    rows[r, 7] = max(cy, dy)
    rows[r, 8] = math.sqrt((dx - cx) * (dx - cx) + (dy - cy) * (dy - cy))


def build_grid(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    segs: np.ndarray,
    reach: float,
    near: float,
    cell: float,
    ox: float,
    oy: float,
    nx: int,
    ny: int,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Index walls ``segs`` (rows cx, cy, dx, dy) by grid cell, in compressed sparse rows.

    A cell lists every wall that may be within ``reach`` of one of its points
    (the whisker's length), those that may be within ``near`` (a move's
    length) first. A point of a cell is within a distance of a wall only if
    the cell's centre is within that distance plus half the cell's diagonal
    (with a margin for rounding). One more cell, ``nx * ny``, is for points
    outside the grid: it lists every wall that may reach beyond the grid, all
    as near. Returns ``cells``, ``nx * ny + 2`` rows of (first wall row, end
    of the near walls, end of its walls; the last row marks the end), the wall
    rows, one per (cell, wall) pair, each with its bounding box and length, and
    the number of cells examined.
    """
    n = nx * ny + 1
    counts = np.zeros((n, 2), dtype=np.int64)
    examined = _grid_pass(segs, reach, near, cell, ox, oy, ny, nx, counts, np.empty((0, N_WALL)))
    cells = np.zeros((n + 1, 3), dtype=np.int64)
    cells[1:, 0] = np.cumsum(counts.sum(axis=1))
    cells[:-1, 1] = cells[:-1, 0] + counts[:, 0]
    cells[:-1, 2] = cells[1:, 0]
    cells[-1, 1] = cells[-1, 0]
    cells[-1, 2] = cells[-1, 0]
    rows = np.empty((int(cells[-1, 0]), N_WALL), dtype=np.float64)
    if rows.shape[0]:
        fill = cells[:-1].copy()
        _grid_pass(segs, reach, near, cell, ox, oy, ny, nx, fill, rows)
    return cells, rows, int(examined)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _version(vers: np.ndarray, v: int, t: int) -> tuple[int, int, int]:
    """A versioned cell's rows at tick ``t``, from its first version ``vers[v]`` (see :func:`run_robots`)."""
    while vers[v + 1, 0] <= t:
        v += 1
    return vers[v, 1], vers[v, 2], vers[v, 3]


# Inlined into both loops, and inlining in turn the wall index lookup and the wall tests (as the robot
# loop does): calls passed the arrays field by field, with reference counts, and cost four fifths of a step.
@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _env_step(  # noqa: C901, PLR0912, PLR0913, PLR0915, PLR0917 - one sub-environment's whole step, read top to bottom
    i: int,
    actions: np.ndarray,
    restart: np.ndarray,
    pose: np.ndarray,
    state: np.ndarray,
    goal: np.ndarray,
    dist: np.ndarray,
    cfg: np.ndarray,
    table: np.ndarray,
    gf: np.ndarray,
    gi: np.ndarray,
    cells: np.ndarray,
    walls: np.ndarray,
    vers: np.ndarray,
    obs: np.ndarray,
    reward: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
) -> None:
    """Sub-environment ``i``'s step (see :func:`step_envs`)."""
    speed, turn, wangle, wlen = cfg[0], cfg[1], cfg[2], cfg[3]
    arrive_within, max_steps = cfg[4], cfg[5]
    r_tick, r_progress, r_arrive, r_crash = cfg[6], cfg[7], cfg[8], cfg[9]
    # cell_range, inlined (one world: row 0 of the grid).
    ox = gf[0, G_OX]
    oy = gf[0, G_OY]
    cell = gf[0, G_CELL]
    gnx = gi[0, G_NX]
    gny = gi[0, G_NY]
    goff = gi[0, G_OFF]
    gout = goff + gnx * gny  # the cell for points outside the grid
    x = pose[i, 0]
    y = pose[i, 1]
    h = pose[i, 2]
    fresh = restart[i]
    a = -1 if fresh else actions[i]
    crashed = state[i, 0] != 0
    if a >= 0 and not crashed:
        nh = h
        if a == CMD_LEFT:
            nh = h + turn
            if nh >= 360.0:
                nh = normalize(nh)
        elif a == CMD_RIGHT:
            nh = h - turn
            if nh < 0.0:
                nh = normalize(nh)
        mvx, mvy, _, _ = _vectors_inline(nh, table, 0, speed, wangle, wlen)
        nx = x + mvx
        ny = y + mvy
        fi = math.floor((x - ox) / cell)
        fj = math.floor((y - oy) / cell)
        c = gout
        if fi >= 0 and fj >= 0 and fi < gnx and fj < gny:
            c = goff + int(fi) * gny + int(fj)
        lo = cells[c, 0]
        near = cells[c, 1]
        if lo < 0:  # a scripted world's cell with versions (see run_robots): its rows at this tick
            lo, near, _ = _version(vers, -1 - lo, state[i, 2] + 1)
        hit = False
        if near > lo:
            hit, _ = _hits_inline(x, y, nx, ny, speed, walls, lo, near)
        if hit:
            crashed = True
        else:
            x = nx
            y = ny
            h = nh
            pose[i, 0] = x
            pose[i, 1] = y
            pose[i, 2] = h
    _, _, wvx, wvy = _vectors_inline(h, table, 0, speed, wangle, wlen)
    fi = math.floor((x - ox) / cell)
    fj = math.floor((y - oy) / cell)
    c = gout
    if fi >= 0 and fj >= 0 and fi < gnx and fj < gny:
        c = goff + int(fi) * gny + int(fj)
    lo = cells[c, 0]
    hi = cells[c, 2]
    steps = state[i, 2] if fresh else state[i, 2] + 1
    if lo < 0:
        lo, _, hi = _version(vers, -1 - lo, steps + 1)
    on = False
    if hi > lo:
        on, _ = _hits_inline(x, y, x + wvx, y + wvy, wlen, walls, lo, hi)
    state[i, 0] = crashed
    state[i, 1] = on
    state[i, 2] = steps
    dx = goal[i, 0] - x
    dy = goal[i, 1] - y
    d = math.hypot(dx, dy)
    rel = mod360(math.atan2(dy, dx) * _R2D - h + 540.0) - 180.0
    obs[i, 0] = 1.0 if on else 0.0
    obs[i, 1] = x
    obs[i, 2] = y
    obs[i, 3] = h
    obs[i, 4] = rel
    obs[i, 5] = d
    arrived = not fresh and d < arrive_within
    crash = not fresh and crashed
    if fresh:
        reward[i] = 0.0
    else:
        reward[i] = (
            r_tick + r_progress * (dist[i] - d) + (r_arrive if arrived else 0.0) + (r_crash if crash else 0.0)
        )
    dist[i] = d
    ended = arrived or crash
    cut = not fresh and not ended and steps >= max_steps
    terminated[i] = ended
    truncated[i] = cut
    restart[i] = ended or cut


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _start_env(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    i: int,
    pose: np.ndarray,
    state: np.ndarray,
    goal: np.ndarray,
    goals: np.ndarray,
    start: np.ndarray,
    g: int,
) -> None:
    pose[i, 0] = start[0]
    pose[i, 1] = start[1]
    pose[i, 2] = start[2]
    state[i, 0] = 0
    state[i, 1] = 0
    state[i, 2] = 0
    goal[i, 0] = goals[g, 0]
    goal[i, 1] = goals[g, 1]


@_jit
def start_envs(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    restart: np.ndarray,
    pose: np.ndarray,
    state: np.ndarray,
    goal: np.ndarray,
    goals: np.ndarray,
    start: np.ndarray,
    picks: np.ndarray,
    at: int,
) -> int:
    """Put each sub-environment with ``restart`` set at pose ``start``, with goal ``goals[picks[at]]``.

    Sub-environments take the picks in index order from ``at`` on; the
    return value is the first pick not taken. The caller makes sure
    ``picks`` has one left for every sub-environment.
    """
    for i in range(restart.shape[0]):
        if restart[i]:
            _start_env(i, pose, state, goal, goals, start, picks[at])
            at += 1
    return at


@_jit_uncounted
def step_envs(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    actions: np.ndarray,
    restart: np.ndarray,
    pose: np.ndarray,
    state: np.ndarray,
    goal: np.ndarray,
    dist: np.ndarray,
    cfg: np.ndarray,
    table: np.ndarray,
    gf: np.ndarray,
    gi: np.ndarray,
    cells: np.ndarray,
    walls: np.ndarray,
    vers: np.ndarray,
    obs: np.ndarray,
    reward: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    goals: np.ndarray,
    start: np.ndarray,
    picks: np.ndarray,
    at: int,
) -> int:
    """:func:`start_envs`, then one step of N ``DeliveryEnv`` bodies: act on ``actions``, sense, observe.

    Actions are 0 left, 1 straight, 2 right.
    ``pose`` rows are x, y, heading; ``state`` rows are crashed, whisker on,
    steps taken; ``cfg`` is speed, turn, whisker angle, whisker length,
    arrival distance, step limit, and the rewards per tick, per unit gained,
    for arriving and for crashing; ``table`` is :func:`vector_table` for
    them; ``gf``, ``gi``, ``cells``, ``walls`` and ``vers`` are the wall index
    (a scripted world's cells have versions, as in :func:`run_robots`, by the
    sub-environment's tick: its steps taken plus one). A
    sub-environment with ``restart`` set is first reset as
    :func:`start_envs` does (``goals``, ``start``, ``picks``, ``at``; the
    return value is the first pick not taken): it stands still, and gets its
    first observation with reward 0. On return ``restart`` says which ended
    (and restart at the next step), and ``dist`` holds each goal's new
    distance.
    """
    for i in range(pose.shape[0]):
        if restart[i]:
            _start_env(i, pose, state, goal, goals, start, picks[at])
            at += 1
        _env_step(
            i,
            actions,
            restart,
            pose,
            state,
            goal,
            dist,
            cfg,
            table,
            gf,
            gi,
            cells,
            walls,
            vers,
            obs,
            reward,
            terminated,
            truncated,
        )
    return at


@_pjit
def step_envs_parallel(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    actions: np.ndarray,
    restart: np.ndarray,
    pose: np.ndarray,
    state: np.ndarray,
    goal: np.ndarray,
    dist: np.ndarray,
    cfg: np.ndarray,
    table: np.ndarray,
    gf: np.ndarray,
    gi: np.ndarray,
    cells: np.ndarray,
    walls: np.ndarray,
    vers: np.ndarray,
    obs: np.ndarray,
    reward: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
) -> None:
    """:func:`step_envs` without its :func:`start_envs` part, the two cores sharing the sub-environments."""
    for i in numba.prange(pose.shape[0]):
        _env_step(
            i,
            actions,
            restart,
            pose,
            state,
            goal,
            dist,
            cfg,
            table,
            gf,
            gi,
            cells,
            walls,
            vers,
            obs,
            reward,
            terminated,
            truncated,
        )


@_jit_uncounted
def step_envs_started(  # noqa: PLR0913, PLR0917 - plain arrays in, plain arrays out
    actions: np.ndarray,
    restart: np.ndarray,
    pose: np.ndarray,
    state: np.ndarray,
    goal: np.ndarray,
    dist: np.ndarray,
    cfg: np.ndarray,
    table: np.ndarray,
    gf: np.ndarray,
    gi: np.ndarray,
    cells: np.ndarray,
    walls: np.ndarray,
    vers: np.ndarray,
    obs: np.ndarray,
    reward: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
) -> None:
    """:func:`step_envs` without its :func:`start_envs` part, on one thread (restarts done by the caller)."""
    for i in range(pose.shape[0]):
        _env_step(
            i,
            actions,
            restart,
            pose,
            state,
            goal,
            dist,
            cfg,
            table,
            gf,
            gi,
            cells,
            walls,
            vers,
            obs,
            reward,
            terminated,
            truncated,
        )


@_jit
def _same_wall(rows: np.ndarray, r: int, segs: np.ndarray, k: int) -> bool:
    same: bool = (
        rows[r, 0] == segs[k, 0]
        and rows[r, 1] == segs[k, 1]
        and rows[r, 2] == segs[k, 2]
        and rows[r, 3] == segs[k, 3]
    )
    return same


@_jit
def patch_grid(  # noqa: C901, PLR0912, PLR0913, PLR0917 - plain arrays in, plain arrays out
    cells: np.ndarray,
    rows: np.ndarray,
    used: int,
    old: np.ndarray,
    new: np.ndarray,
    reach: float,
    near: float,
    cell: float,
    ox: float,
    oy: float,
    nx: int,
    ny: int,
    goff: int,
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """Take walls ``old`` out of a world's cells and put ``new`` in, rewriting only the cells they touch.

    ``cells[goff:goff + nx * ny + 1]`` are the world's (see :func:`build_grid`);
    each touched cell's rows are written afresh after row ``used`` of ``rows``,
    and its old rows are left as garbage. Returns the new end of the used rows,
    how many rows became garbage, the touched cells (world-local indices) and
    their (first row, end of near rows, end of rows) before; or (-1, 0, ...),
    changing nothing, when ``rows`` has too little room.
    """
    n = nx * ny + 1
    none = np.empty((0, N_WALL))
    touched = np.zeros((n, 2), dtype=np.int64)
    _grid_pass(old, reach, near, cell, ox, oy, ny, nx, touched, none)
    added = np.zeros((n, 2), dtype=np.int64)
    _grid_pass(new, reach, near, cell, ox, oy, ny, nx, added, none)
    cs = np.nonzero(touched[:, 0] + touched[:, 1] + added[:, 0] + added[:, 1])[0]
    starts = np.zeros(len(cs) + 1, dtype=np.int64)
    for m in range(len(cs)):
        c = goff + cs[m]
        starts[m + 1] = starts[m] + cells[c, 2] - cells[c, 0]
    # Which of each touched cell's rows stay: all but one row per old wall listed there.
    keep = np.ones(starts[-1], dtype=np.bool_)
    total = 0
    for m in range(len(cs)):
        c = goff + cs[m]
        lo, hi = cells[c, 0], cells[c, 2]
        for k in range(old.shape[0]):
            for r in range(lo, hi):
                if keep[starts[m] + r - lo] and _same_wall(rows, r, old, k):
                    keep[starts[m] + r - lo] = False
                    break
        total += int(keep[starts[m] : starts[m + 1]].sum()) + added[cs[m], 0] + added[cs[m], 1]
    before = np.empty((len(cs), 3), dtype=np.int64)
    for m in range(len(cs)):
        for j in range(3):
            before[m, j] = cells[goff + cs[m], j]
    if used + total > rows.shape[0]:
        return -1, 0, cs, before
    fill = np.zeros((n, 2), dtype=np.int64)
    garbage = 0
    for m in range(len(cs)):
        c = goff + cs[m]
        lo, nr, hi = cells[c, 0], cells[c, 1], cells[c, 2]
        garbage += hi - lo
        start = used
        for r in range(lo, nr):
            if keep[starts[m] + r - lo]:
                rows[used] = rows[r]
                used += 1
        fill[cs[m], 0] = used
        used += added[cs[m], 0]
        split = used
        for r in range(nr, hi):
            if keep[starts[m] + r - lo]:
                rows[used] = rows[r]
                used += 1
        fill[cs[m], 1] = used
        used += added[cs[m], 1]
        cells[c, 0] = start
        cells[c, 1] = split
        cells[c, 2] = used
    if new.shape[0]:
        _grid_pass(new, reach, near, cell, ox, oy, ny, nx, fill, rows)
    return used, garbage, cs, before
