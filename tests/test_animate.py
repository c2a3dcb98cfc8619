"""Animations of a run: `situated run --animate`, its frames, and its one-line errors."""

from __future__ import annotations

import itertools
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib import rcParams
from PIL import Image

from situated import Runner
from situated.cli import main
from situated.delivery import BodyConfig, delivery_robot, plan_finished
from situated.delivery.animate import AUTO_FRAMES, MAX_FRAMES, _Frames, frame_indices, goals_at
from situated.delivery.plot import RunPath
from situated.delivery.scenario import load_scenario
from situated.errors import SituatedError
from situated.geometry import Point
from situated.trace import Trace

LONG_PLAN = ",".join(["o109", "storage", "o109", "o103"] * 30)


def animate(capsys: pytest.CaptureFixture[str], out: Path, *args: str) -> tuple[int, str]:
    """Run `situated run --no-plot --animate OUT ARGS`; the status and stderr."""
    code = main(["run", "--no-plot", "--animate", str(out), *args])
    return code, capsys.readouterr().err


def test_the_default_run_animates_to_a_gif_that_loads(capsys, tmp_path):
    """`situated run --animate x.gif` writes a GIF that Pillow opens, with more than 10 frames that change."""
    out = tmp_path / "x.gif"
    code, err = animate(capsys, out)
    assert code == 0, err
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames > 10
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    assert (first != last).any()


def test_a_5000_tick_run_gives_a_gif_under_5_mb(capsys, tmp_path):
    """By default a 5,000-tick run is cut into at most about 150 frames, and the file stays under 5 MB."""
    out = tmp_path / "long.gif"
    code, err = animate(capsys, out, "--plan", LONG_PLAN, "--steps", "5000")
    assert code == 0, err
    assert out.stat().st_size < 5 * 2**20
    with Image.open(out) as gif:
        assert 10 < gif.n_frames <= AUTO_FRAMES + 1


def test_fps_and_stride_set_the_frames(capsys, tmp_path):
    """--stride 10 draws every tenth tick (and the last); --fps 10 shows each frame 100 ms."""
    out = tmp_path / "x.gif"
    code, err = animate(capsys, out, "--stride", "10", "--fps", "10")
    assert code == 0, err
    with Image.open(out) as gif:
        assert gif.n_frames == len(frame_indices(281, 10))  # the default run lasts 281 ticks
        assert gif.info["duration"] == 100


def test_the_same_run_gives_the_same_file(capsys, tmp_path):
    """Animations are deterministic: the same run writes the same bytes."""
    a, b = tmp_path / "a.gif", tmp_path / "b.gif"
    assert animate(capsys, a, "trap")[0] == 0
    assert animate(capsys, b, "trap")[0] == 0
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("name", ["x.avi", "x.png", "x", "x.gif.tmp"])
def test_a_bad_suffix_is_one_line_before_the_run(capsys, tmp_path, name):
    """An animation that is not .gif or .mp4 is refused in one line, exit 2, and nothing is written."""
    out = tmp_path / name
    code = main(["run", "--plot", str(tmp_path / "p.png"), "--animate", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.count("\n") == 1
    assert ".gif or .mp4" in captured.err
    assert not out.exists()
    assert not (tmp_path / "p.png").exists()  # refused before the run
    assert captured.out == ""


def test_a_missing_folder_is_one_line(capsys, tmp_path):
    """--animate into a folder that does not exist is one line naming it, exit 2."""
    code, err = animate(capsys, tmp_path / "no" / "x.gif")
    assert code == 2
    assert err.count("\n") == 1
    assert "does not exist" in err


def test_mp4_without_ffmpeg_says_what_to_install(capsys, tmp_path, monkeypatch):
    """Without the ffmpeg program an .mp4 is refused in one line that names ffmpeg, exit 2."""
    monkeypatch.setitem(rcParams, "animation.ffmpeg_path", str(tmp_path / "no-ffmpeg-here"))
    out = tmp_path / "x.mp4"
    code, err = animate(capsys, out)
    assert code == 2
    assert err.count("\n") == 1
    assert "install ffmpeg" in err
    assert not out.exists()


@pytest.mark.skipif(shutil.which(str(rcParams["animation.ffmpeg_path"])) is None, reason="needs ffmpeg")
def test_mp4_with_ffmpeg(capsys, tmp_path):
    """With ffmpeg installed, --animate x.mp4 writes an MP4 file."""
    out = tmp_path / "x.mp4"
    code, err = animate(capsys, out, "trap")
    assert code == 0, err
    assert out.read_bytes()[4:8] == b"ftyp"


def test_a_failed_animation_keeps_the_old_file(capsys, tmp_path):
    """A run with no ticks has nothing to animate: one line, exit 2, and the file there is kept."""
    out = tmp_path / "x.gif"
    out.write_bytes(b"old animation")
    code, err = animate(capsys, out, "--steps", "0")
    assert code == 2
    assert "no ticks" in err
    assert out.read_bytes() == b"old animation"


@pytest.mark.parametrize("option", [["--fps", "0"], ["--stride", "0"], ["--fps", "x"]])
def test_bad_fps_or_stride_is_one_line(capsys, tmp_path, option):
    """--fps and --stride take positive whole numbers."""
    code, err = animate(capsys, tmp_path / "x.gif", *option)
    assert code == 2
    assert err.count("\n") == 1
    assert option[0] in err


@given(st.integers(min_value=1, max_value=200_000), st.none() | st.integers(min_value=1, max_value=5000))
def test_frames_start_end_and_keep_their_stride(points, stride):
    """Frames run from the first point to the last, every stride points (at most 150 by default)."""
    if stride is not None and math.ceil(points / stride) + bool((points - 1) % stride) > MAX_FRAMES:
        with pytest.raises(SituatedError, match="--stride"):
            frame_indices(points, stride)
        return
    frames = frame_indices(points, stride).tolist()
    assert frames[0] == 0
    assert frames[-1] == points - 1
    assert all(a < b for a, b in itertools.pairwise(frames))
    step = stride if stride is not None else math.ceil(points / AUTO_FRAMES)
    assert all(f % step == 0 for f in frames[:-1])
    if stride is None:
        assert len(frames) <= AUTO_FRAMES + 1


commands = st.lists(
    st.none() | st.builds(Point, st.integers(-50, 50).map(float), st.integers(-50, 50).map(float))
)


@settings(deadline=None)
@given(
    commands,
    st.integers(min_value=1, max_value=4),
    st.integers(min_value=1, max_value=5),
    st.lists(st.integers(min_value=0, max_value=60)),
)
def test_the_goal_at_a_tick_is_the_latest_command(values, start, period, ticks):
    """goals_at gives, for each tick, the latest goal sent at or before it (NaN where there is none)."""
    trace = Trace(values, start=start, period=period)
    gx, gy = goals_at(trace, ticks)
    for tick, x, y in zip(ticks, gx.tolist(), gy.tolist(), strict=True):
        sent = [trace[t] for t in trace.ticks if t <= tick]
        latest = sent[-1] if sent else None
        if latest is None:
            assert math.isnan(x)
            assert math.isnan(y)
        else:
            assert (x, y) == (latest.x, latest.y)


def test_frames_show_the_whisker_and_the_middle_layers_goal():
    """Each frame draws the whisker from the robot as the body has it, and the goal the top layer sent."""
    sc = load_scenario("default")
    body = BodyConfig(whisker_angle=40.0, whisker_length=9.0)
    runner = Runner(delivery_robot(sc.world, sc.plan, body=body))
    runner.run(5000, plan_finished)
    trace = runner.boundaries[0].percepts
    gx, gy = goals_at(runner.boundaries[1].commands, trace.ticks)
    run = RunPath.from_percepts(trace.data, plan=sc.plan, goal_x=gx, goal_y=gy, arrive_within=3.0)
    frames = _Frames(sc.world, run, body)
    for i in (0, 50, 150, len(trace) - 1):
        p = trace.data[i]
        frames.show(i)
        (x0, x1), (y0, y1) = frames.whisker.get_data()
        assert (x0, y0) == (p.x, p.y)
        assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(9.0)
        angle = math.degrees(math.atan2(y1 - y0, x1 - x0))
        assert (angle - (p.compass - 40.0) + 180) % 360 - 180 == pytest.approx(0.0, abs=1e-6)
    frames.show(0)
    assert tuple(frames.goal.get_data()) == ([100.0], [10.0])  # o109, the first stop
    frames.show(150)  # between o109 (tick 127) and storage (tick 168)
    assert tuple(frames.goal.get_data()) == ([101.0], [51.0])
