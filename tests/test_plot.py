"""The plot of a run: what it shows and says, and the thinning that keeps it fast."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.figure import Figure
from matplotlib.patches import Circle

import situated.delivery.plot
from situated.cli import main
from situated.delivery.plot import (
    PATH_GIDS,
    RunPath,
    Visit,
    colour_runs,
    drawn_vertices,
    path_figure,
    plot_path,
    thin,
)
from situated.geometry import Point, Segment
from situated.world import Pose, World

# --- thinning -----------------------------------------------------------------------------------

coords = st.floats(min_value=-100, max_value=100, allow_nan=False, allow_infinity=False)
free_paths = st.lists(st.tuples(coords, coords, st.booleans()), min_size=1, max_size=120)


@st.composite
def robot_paths(draw: st.DrawFn) -> list[tuple[float, float, bool]]:
    """Paths like the robot's: unit steps, turning by 0 or +-18 degrees, the whisker in runs."""
    n = draw(st.integers(min_value=1, max_value=300))
    turns = draw(st.lists(st.sampled_from([-18.0, 0.0, 0.0, 18.0]), min_size=n, max_size=n))
    whisker = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    hold = draw(st.integers(min_value=1, max_value=20))
    x = y = heading = 0.0
    out = []
    for k in range(n):
        out.append((x, y, whisker[k // hold * hold]))
        heading += turns[k]
        x += math.cos(math.radians(heading))
        y += math.sin(math.radians(heading))
    return out


paths = free_paths | robot_paths()
tolerances = st.floats(min_value=1e-3, max_value=20)


def arrays(path: list[tuple[float, float, bool]]) -> tuple[Any, Any, Any]:
    x, y, w = zip(*path, strict=True)
    return np.array(x, dtype=float), np.array(y, dtype=float), np.array(w, dtype=bool)


def distance(px: float, py: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    """From (px, py) to the segment a-b, computed plainly."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - a[0]) * dx + (py - a[1]) * dy) / length2))
    return math.hypot(px - (a[0] + t * dx), py - (a[1] + t * dy))


def slack(tolerance: float, x: Any, y: Any) -> float:
    """Rounding allowed on top of the tolerance, in proportion to the coordinates' size."""
    return tolerance + 1e-9 * (1 + float(np.max(np.abs(x))) + float(np.max(np.abs(y))))


@settings(max_examples=150, deadline=None)
@given(paths, tolerances)
def test_thinning_keeps_ends_and_every_whisker_change(path, tolerance):
    """The thinned path keeps the first and last points and every point where the whisker changes."""
    x, y, w = arrays(path)
    index = thin(x, y, w, tolerance)
    assert list(index) == sorted(set(index.tolist()))
    assert index[0] == 0
    assert index[-1] == len(path) - 1
    changes = {k for k in range(1, len(path)) if w[k] != w[k - 1]}
    assert changes <= set(index.tolist())


@settings(max_examples=150, deadline=None)
@given(paths, tolerances, st.sampled_from([1, 2, 64]))
def test_every_dropped_point_lies_within_tolerance_of_the_thinned_path(path, tolerance, rounds):
    """Each point left out is within the tolerance of the thinned segment drawn in its place."""
    x, y, w = arrays(path)
    index = thin(x, y, w, tolerance, max_rounds=rounds).tolist()
    limit = slack(tolerance, x, y)
    for a, b in itertools.pairwise(index):
        for i in range(a + 1, b):
            assert distance(x[i], y[i], (x[a], y[a]), (x[b], y[b])) <= limit


@settings(max_examples=100, deadline=None)
@given(paths, tolerances)
def test_the_thinned_path_lies_within_tolerance_of_the_full_one(path, tolerance):
    """Every point drawn, vertices and points along segments alike, is near the full path."""
    x, y, w = arrays(path)
    index = thin(x, y, w, tolerance).tolist()
    full = list(zip(x.tolist(), y.tolist(), strict=True))
    limit = slack(tolerance, x, y)
    for a, b in itertools.pairwise(index):
        for t in (0.0, 0.3, 0.5, 0.8, 1.0):
            px, py = x[a] + t * (x[b] - x[a]), y[a] + t * (y[b] - y[a])
            near = min(distance(px, py, p, q) for p, q in zip(full, full[1:] or full, strict=False))
            assert near <= limit


def test_a_straight_run_is_drawn_as_its_two_ends():
    """A thousand points on a line, whisker off throughout, come down to the two ends."""
    x = np.arange(1000, dtype=float)
    index = thin(x, 0.5 * x, np.zeros(1000, dtype=bool), 0.01)
    assert index.tolist() == [0, 999]


def test_a_path_that_turns_back_on_itself_keeps_the_turn():
    """Out along a line and back: the far end is kept, though it lies on the line between the ends."""
    x = np.array([0.0, 5.0, 10.0, 5.0, 1.0])
    index = thin(x, np.zeros(5), np.zeros(5, dtype=bool), 0.1)
    assert 2 in index.tolist()


def pieces(xy: Any) -> list[Any]:
    """The polylines of an array whose runs are separated by NaN rows."""
    if len(xy) == 0:
        return []
    out, start = [], 0
    breaks = np.flatnonzero(np.isnan(xy[:, 0])).tolist()
    for stop in [*breaks, len(xy)]:
        out.append(xy[start:stop])
        start = stop + 1
    return out


@settings(max_examples=150, deadline=None)
@given(paths, tolerances)
def test_colour_runs_draw_each_segment_once_in_the_whisker_colour_at_its_start(path, tolerance):
    """The two polylines hold the thinned path's segments, each in the whisker's colour at its start."""
    x, y, w = arrays(path)
    index = thin(x, y, w, tolerance)
    expected: dict[bool, list[tuple[float, ...]]] = {False: [], True: []}
    for a, b in itertools.pairwise(index.tolist()):
        expected[bool(w[a])].append((x[a], y[a], x[b], y[b]))
    for colour, xy in zip((False, True), colour_runs(x, y, w, index), strict=True):
        got = []
        for piece in pieces(xy):
            assert len(piece) >= 2  # no empty run, no doubled separator
            got += [(*piece[k], *piece[k + 1]) for k in range(len(piece) - 1)]
        assert sorted(got) == sorted(expected[colour])


# --- the picture of a run -----------------------------------------------------------------------


def texts_of(fig: Figure) -> list[str]:
    """Every piece of text the figure shows."""
    ax = fig.axes[0]
    legend = ax.get_legend()
    return [
        ax.get_title(),
        ax.get_xlabel(),
        ax.get_ylabel(),
        *(t.get_text() for t in ax.texts),
        *([] if legend is None else [t.get_text() for t in legend.get_texts()]),
    ]


def by_gid(fig: Figure, gid: str) -> Any:
    ax = fig.axes[0]
    found = [a for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, gid
    return found[0]


@pytest.fixture
def figures(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """The figures `situated run` draws in this test, as it saves them."""
    drawn: list[Figure] = []
    build = situated.delivery.plot.path_figure

    def keep(*args: Any, **kwargs: Any) -> Figure:
        fig = build(*args, **kwargs)
        drawn.append(fig)
        return fig

    monkeypatch.setattr(situated.delivery.plot, "path_figure", keep)
    return drawn


def plot_of(capsys, tmp_path: Path, figures: list[Figure], *args: str) -> tuple[Figure, dict[str, Any]]:
    """Run `situated run ARGS --json` with a plot; the figure and the JSON outcome."""
    png = tmp_path / "p.png"
    assert main(["run", *args, "--plot", str(png), "--json"]) == 0
    outcome = json.loads(capsys.readouterr().out)
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert len(figures) == 1
    return figures[0], outcome


def test_default_plot_explains_itself(capsys, tmp_path, figures):
    """Axes in world units; a title with world, plan and outcome; numbered stops; each arrival's tick."""
    fig, outcome = plot_of(capsys, tmp_path, figures)
    texts = texts_of(fig)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (world units)"
    assert ax.get_ylabel() == "y (world units)"
    title = ax.get_title()
    assert "default" in title
    assert f"stopped after {outcome['ticks']} ticks: plan finished" in title
    assert "o109 → storage → o109 → o103" in title
    assert {"o109: stops 1, 3", "storage: stop 2", "o103: stop 4", "mail (not in plan)"} <= set(texts)
    table = by_gid(fig, "stops").get_text()
    for k, arrival in enumerate(outcome["arrived"], start=1):
        assert f"{k} {arrival['location']:<7}  arrived, tick {arrival['tick']}" in table
    assert any("whisker touching a wall" in t and "steers left" in t for t in texts)


def test_arrivals_are_marked_where_they_happened(capsys, tmp_path, figures):
    """One marker per arrival, each within the arrive-within distance of its stop, drawn as a circle."""
    fig, outcome = plot_of(capsys, tmp_path, figures)
    xs, ys = by_gid(fig, "arrivals").get_data()
    assert len(xs) == len(outcome["arrived"])
    world = {"o109": (100, 10), "storage": (101, 51), "o103": (50, 10)}
    for x, y, arrival in zip(xs, ys, outcome["arrived"], strict=True):
        lx, ly = world[arrival["location"]]
        assert math.hypot(x - lx, y - ly) < 3.0  # the shipped world's arrive_within
    for name, (lx, ly) in world.items():
        circle = by_gid(fig, f"arrive-within:{name}")
        assert isinstance(circle, Circle)
        assert circle.get_radius() == 3.0
        assert tuple(circle.center) == (lx, ly)


def test_a_location_outside_the_plan_is_hollow_grey_without_a_circle(capsys, tmp_path, figures):
    """Mail, outside the default plan: a hollow grey marker, no stop number, no arrive-within circle."""
    fig, _ = plot_of(capsys, tmp_path, figures)
    marker = by_gid(fig, "other:mail")
    assert marker.get_markerfacecolor() == "none"
    assert not [a for a in fig.axes[0].get_children() if a.get_gid() == "arrive-within:mail"]
    assert not [t for t in texts_of(fig) if t.startswith("mail: stop")]


def test_the_trap_plot_says_it_crashed(capsys, tmp_path, figures):
    """In the trap world the title says crashed, the crash is marked, and the goal is not reached."""
    fig, outcome = plot_of(capsys, tmp_path, figures, "trap")
    assert outcome["outcome"] == "crashed"
    assert f"stopped after {outcome['ticks']} ticks: crashed" in fig.axes[0].get_title()
    by_gid(fig, "crash")
    assert "1 goal  not reached" in by_gid(fig, "stops").get_text()


def test_a_tick_limit_is_named_in_the_title(capsys, tmp_path, figures):
    """A run cut short by --steps says so."""
    fig, _ = plot_of(capsys, tmp_path, figures, "--steps", "50")
    assert "stopped after 50 ticks: tick limit reached" in fig.axes[0].get_title()
    assert "1 o109     not reached" in by_gid(fig, "stops").get_text()


def test_give_ups_are_marked_and_listed_apart_from_arrivals(capsys, tmp_path, figures):
    """A world whose robot gives up: give-ups get their own marker, the table and title say gave up."""
    world = tmp_path / "w.yaml"
    world.write_text(
        "locations: {near: [0, 20], far: [0, 500]}\n"
        "plan: [near, far]\n"
        "controller: {give_up_after: 40, arrive_within: 2.5}\n",
        encoding="utf-8",
    )
    fig, outcome = plot_of(capsys, tmp_path, figures, str(world))
    assert outcome["outcome"] == "gave_up"
    assert "gave up on far" in fig.axes[0].get_title()
    gave_up = outcome["gave_up"][0]
    assert f"2 far   gave up, tick {gave_up['tick']}" in by_gid(fig, "stops").get_text()
    assert len(by_gid(fig, "give-ups").get_xdata()) == 1
    assert by_gid(fig, "arrive-within:near").get_radius() == 2.5


def test_a_long_plan_is_counted_not_listed():
    """A 100-stop plan: the title, the labels and the table name a few stops and count the rest."""
    world = World([Segment(Point(5, -5), Point(5, 5))], {"a": Point(0, 0), "b": Point(10, 0)}, Pose(0, 0, 0))
    plan = ("a", "b") * 50
    arrived = tuple(Visit(plan[k], 10 * k + 5, 0.0, 0.0) for k in range(30))
    run = RunPath(
        [0.0, 10.0], [0.0, 0.0], [False, False], plan=plan, arrived=arrived, outcome="tick limit reached"
    )
    fig = path_figure(world, run)
    texts = texts_of(fig)
    assert "a: stops 1, 3, 5, …" in texts
    assert "→ … (100 stops)" in fig.axes[0].get_title()
    table = by_gid(fig, "stops").get_text().splitlines()
    assert len(table) < 15
    assert " 30 b  arrived, tick 295" in table
    assert " 31 a  not reached" in table
    assert any("more, not reached" in line for line in table)


def test_a_long_run_is_drawn_with_fewer_points_than_ticks(tmp_path):
    """A 3,000-tick run along straight lines is drawn with a handful of vertices, whisker runs kept."""
    n = 3000
    x = np.concatenate([np.arange(n // 2, dtype=float), np.full(n - n // 2, n / 2 - 1)])
    y = np.concatenate([np.zeros(n // 2), np.arange(n - n // 2, dtype=float)])
    w = (np.arange(n) // 700) % 2 == 1
    fig = path_figure(World(), RunPath(x, y, w))
    assert drawn_vertices(fig) < 20
    off, on = (by_gid(fig, gid) for gid in PATH_GIDS)
    assert np.isnan(off.get_xdata()).any()  # two runs with the whisker off
    assert len(on.get_xdata()) > 0


def test_plot_path_still_takes_a_list_of_percepts(tmp_path):
    """The viewer's export passes the body's percepts; that still writes a PNG."""
    from situated.delivery import BodyPercept

    percepts = [BodyPercept(float(k), 0.0, 0.0, k % 5 == 0, False) for k in range(50)]
    out = tmp_path / "p.png"
    plot_path(World(), percepts, out, title="snapshot")
    assert out.read_bytes().startswith(b"\x89PNG")


def test_a_run_of_no_ticks_is_drawn(capsys, tmp_path, figures):
    """--steps 0 gives a plot of the world with no path, not an error."""
    fig, _ = plot_of(capsys, tmp_path, figures, "--steps", "0")
    assert drawn_vertices(fig) == 0
    assert "stopped after 0 ticks" in fig.axes[0].get_title()
