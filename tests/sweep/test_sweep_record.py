"""``situated sweep`` recording episodes as traces that ``situated serve --replay`` opens."""

from __future__ import annotations

import pandas as pd
import pytest

from situated.cli import main
from situated.delivery.recording import read_recording
from situated.sweep import expand, load_spec

pytest.importorskip("starlette", reason="replaying needs the web extra")

from situated.web.replay import ReplaySession

SPEC = """\
worlds: [default, {generate: maze, size: 3, seed: 4}]
plans: [null]
parameters:
  straight_within: [5, 11]
seeds: [0, 1]
start_jitter: 1.5
max_ticks: 600
record: [5]
"""


def test_a_sweep_records_the_episodes_asked_for_and_they_replay(tmp_path):
    """Episodes named by record: and --record are written as traces that replay as the table says."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "results.parquet"
    assert main(["sweep", str(spec), "-o", str(out), "--no-plot", "--workers", "1", "--record", "2"]) == 0
    table = pd.read_parquet(out)
    episodes = expand(load_spec(spec), tmp_path)
    folder = tmp_path / "results.parquet.traces"
    assert sorted(p.name for p in folder.iterdir()) == ["episode-2.parquet", "episode-5.parquet"]
    for n in (2, 5):
        trace = folder / f"episode-{n}.parquet"
        rec = read_recording(trace)
        row = table[table.episode == episodes[n].id].iloc[0]
        assert rec.ticks == row.ticks  # the single-robot engine's run is the batch's, tick for tick
        columns = pd.read_parquet(trace).columns
        assert {"middle.belief.leg_ticks", "top.belief.to_do"} <= set(columns)  # the layers' states too
        replay = ReplaySession(trace)  # checks every cell of every row against the replay
        assert replay.checked == rec.ticks
        replay.seek(rec.ticks)
        assert replay.runner.tick == rec.ticks
        assert round(replay.runner.boundaries[0].percepts.data[-1].x, 9) == round(
            pd.read_parquet(trace)["body.percept.x"].iloc[-1], 9
        )


@pytest.mark.parametrize(
    ("args", "text", "expected"),
    [
        (["--record", "8"], "", "--record.0: episode 8, but the sweep has 8"),
        ([], "record: [99]\n", "record.0: episode 99"),
        ([], "record: [-1]\n", "record.0"),
    ],
)
def test_recording_an_episode_the_sweep_lacks_is_one_line(tmp_path, capsys, args, text, expected):
    """An episode number the sweep does not have is refused before anything runs, in one line."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.replace("record: [5]\n", text))
    assert main(["sweep", str(spec), "--no-plot", *args]) == 2
    err = capsys.readouterr().err
    assert expected in err
    assert err.count("\n") == 1
    assert not (tmp_path / "spec.parquet").exists()
