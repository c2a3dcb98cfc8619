"""``situated sweep``: tables, bad specs and outputs, resuming and Ray."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from situated.cli import main
from situated.sweep import MAX_EPISODES, Episode, SweepSpec, count, expand, load_spec
from situated.sweep._run import run_task
from situated.sweep.cli import MAX_WORKERS

SPEC = """\
worlds: [default, trap]
plans: [null]
parameters:
  straight_within: [5, 11]
  whisker_length: [4, 6]
seeds: [0, 1]
start_jitter: 1.0
"""


def write(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_sweep_writes_a_row_per_episode(tmp_path):
    """A grid sweep writes one row per episode, in the sweep's order, with no errors, and writes a plot."""
    spec = write(tmp_path, SPEC)
    assert main(["sweep", str(spec)]) == 0
    table = pd.read_parquet(tmp_path / "spec.parquet")
    assert len(table) == 2 * 2 * 2 * 2 and table.episode.is_unique
    assert table.error.isna().all()
    assert list(table.episode) == [ep.id for ep in expand(load_spec(spec), tmp_path)]
    default = table[table.world == "default"]
    assert (default.n_reached >= 1).any()
    assert (tmp_path / "spec.png").stat().st_size > 0


def test_an_episode_that_fails_has_its_error_in_its_row():
    """An episode the engine cannot run (here a plan its world lacks) is a row with the error, not a crash."""
    good = Episode("default", None, (), 0, 0.0, 100)
    bad = Episode("default", ("nowhere",), (), 0, 0.0, 100)
    rows = run_task([good, bad])
    assert rows[0]["error"] is None and rows[0]["ticks"] > 0
    assert "nowhere" in rows[1]["error"]


BAD_SPECS = [
    ("parameters: {turn: [x]}", "parameters.turn.0"),
    ("parameters: {turn: {min: 1}}", "parameters.turn.max"),
    ("parameters: {turn: 5}", "parameters.turn"),
    ("parameters: {turn: []}", "parameters.turn"),
    ("parameters: {colour: [1]}", "parameters.colour"),
    ("parameters: {speed: [1.0e+308]}", "parameters.speed.0"),
    ("parameters: {speed: [-1]}", "parameters.speed.0"),
    ("parameters: {speed: [.inf]}", "parameters.speed.0"),
    ("parameters: {whisker_length: [0]}", "parameters.whisker_length.0"),
    ("parameters: {straight_within: [181]}", "parameters.straight_within.0"),
    ("parameters: {turn: [1, 361]}", "parameters.turn.1"),
    ("parameters: {give_up_after: [-5]}", "parameters.give_up_after.0"),
    ("parameters: {give_up_after: [1.0e+20]}", "parameters.give_up_after.0"),
    ("sample: random\nparameters: {turn: {min: 0, max: 1.0e+400}}", "parameters.turn.max"),
    ("sample: random\nparameters: {turn: {min: 9, max: 1}}", "parameters.turn"),
    ("parameters: {turn: {min: 1, max: 9}}", "parameters.turn"),
    ("worlds: []", "worlds"),
    ("worlds: [nowhere-world]", "worlds.0"),
    ("worlds: [{generate: maze, size: 0}]", "worlds.0.size"),
    ("worlds: [{generate: maze, seed: 100000000000000000000}]", "worlds.0.seed"),
    ("worlds: [{generate: moon}]", "worlds.0.generate"),
    ("sample: sideways", "sample"),
    ("samples: 1000000000000\nsample: random", "samples"),
    ("sample_seed: 100000000000000000000", "sample_seed"),
    ("max_ticks: 1.0e+20", "max_ticks"),
    ("max_ticks: 100000000000000000000", "max_ticks"),
    ("max_ticks: 0", "max_ticks"),
    ("seeds: [100000000000000000000]", "seeds.0"),
    ("seeds: [1.5]", "seeds.0"),
    ("seeds: []", "seeds"),
    ("start_jitter: 1.0e+308", "start_jitter"),
    ("plans: [[]]", "plans.0"),
    ("plans: [[o109, nowhere]]", "plans.0"),
    ("worlds: [default, trap]\nplans: [[o109, o103]]", "plans.0"),
    ("output: ''", "output"),
    ("seeds: [0]\nseeds: [1]", "seeds"),
    ("parameters: {turn: [1], turn: [2]}", "turn"),
    ("[1, 2]", "top level"),
    ("worlds: [default\n", "malformed YAML"),
]


@pytest.mark.parametrize(("text", "where"), BAD_SPECS)
def test_bad_spec_is_one_line(tmp_path, capsys, text, where):
    """A bad spec is one line on stderr naming the file and key, with exit status 2, and nothing written."""
    spec = write(tmp_path, text)
    assert main(["sweep", str(spec)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(spec) in err and where in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"]


def test_a_grid_too_large_is_counted_not_made(tmp_path, capsys):
    """A grid of 10^12 episodes is refused in one line from its count, before any episode is made."""
    axis = list(range(1, 101))
    spec = write(
        tmp_path,
        "parameters:\n"
        + "".join(
            f"  {n}: {axis}\n"
            for n in ("speed", "turn", "whisker_angle", "whisker_length", "straight_within", "arrive_within")
        ),
    )
    assert count(SweepSpec.model_validate(yaml.safe_load(spec.read_text()))) == 10**12
    assert main(["sweep", str(spec)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "1,000,000,000,000 episodes" in err and f"{MAX_EPISODES:,}" in err


def test_the_limit_itself_is_allowed():
    """A grid of exactly MAX_EPISODES episodes is counted as such and accepted by the checks."""
    spec = SweepSpec.model_validate(
        {"seeds": list(range(MAX_EPISODES // 10)), "parameters": {"turn": list(range(10))}}
    )
    assert count(spec) == MAX_EPISODES


def test_more_workers_than_cpus_is_refused(tmp_path, capsys):
    """A worker count beyond the CPUs (each worker costs memory, none adds speed) is one line, exit 2."""
    spec = write(tmp_path, "worlds: [default]")
    assert main(["sweep", str(spec), "--workers", str(MAX_WORKERS + 1)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--workers" in err


@pytest.mark.parametrize("kind", ["a folder", "a character device"])
def test_output_that_is_not_a_regular_file_is_refused(tmp_path, capsys, kind):
    """An output that is a folder or a device is refused in one line before anything runs."""
    spec = write(tmp_path, "worlds: [default]")
    target = tmp_path / "out.parquet" if kind == "a folder" else Path("/dev/null")
    if kind == "a folder":
        target.mkdir()
    assert main(["sweep", str(spec), "-o", str(target), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(target) in err and "regular file" in err


def test_output_in_a_missing_folder_is_refused(tmp_path, capsys):
    """An output whose folder does not exist is one line, and no folder is made."""
    spec = write(tmp_path, "worlds: [default]")
    target = tmp_path / "nowhere" / "out.parquet"
    assert main(["sweep", str(spec), "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err and not target.parent.exists()


def test_a_table_of_another_sweep_is_not_overwritten(tmp_path, capsys):
    """A sweep refuses an output holding rows it would drop, and leaves that table as it was."""
    first = write(tmp_path, "worlds: [default]\nparameters: {turn: [10, 18]}\n", "first.yaml")
    second = write(tmp_path, "worlds: [default]\nparameters: {turn: [25]}\n", "second.yaml")
    out = tmp_path / "shared.parquet"
    assert main(["sweep", str(first), "-o", str(out), "--no-plot"]) == 0
    before = out.read_bytes()
    capsys.readouterr()
    assert main(["sweep", str(second), "-o", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "2 rows of another sweep" in err
    assert out.read_bytes() == before
    assert main(["sweep", str(first), "-o", str(out), "--no-plot"]) == 0  # the same sweep again: all done
    assert len(pd.read_parquet(out)) == 2


# The sweep kills itself, its workers too, just after writing its second part. A kill timed by the
# test's clock could come after the whole sweep had finished, on a fast enough machine.
KILLED_AFTER_TWO_PARTS = """
import os, signal
from situated.sweep import _run
from situated.sweep.cli import sweep
write, written = _run._write_part, []
def write_then_die(*args, **kwargs):
    write(*args, **kwargs)
    written.append(1)
    if len(written) == 2:
        os.killpg(0, signal.SIGKILL)
_run._write_part = write_then_die
sweep()
"""


def test_killed_sweep_resumes_without_loss_or_repeats(tmp_path):
    """A sweep killed mid-way and run again ends with every episode exactly once."""
    spec = write(tmp_path, SPEC.replace("seeds: [0, 1]", "seeds: [0, 1, 2, 3, 4, 5, 6, 7]"))
    args = [str(spec), "--chunk", "2", "--workers", "1", "--no-plot"]
    cmd = [sys.executable, "-c", KILLED_AFTER_TWO_PARTS, *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)  # noqa: S603 - our own interpreter and arguments
    assert proc.wait() == -signal.SIGKILL
    parts = tmp_path / "spec.parquet.parts"
    done_before = len(list(parts.glob("*.parquet")))
    assert done_before >= 2 and not (tmp_path / "spec.parquet").exists()
    assert main(["sweep", str(spec), "--no-plot"]) == 0
    table = pd.read_parquet(tmp_path / "spec.parquet")
    assert len(table) == 2 * 2 * 2 * 8 and table.episode.is_unique
    assert not parts.exists()


def test_sweep_on_local_ray(tmp_path):
    """The same sweep on a local Ray gives the same table as local processes."""
    spec = write(tmp_path, "worlds: [default]\nparameters: {straight_within: [5, 11, 20]}\n")
    assert main(["sweep", str(spec), "--ray", "-o", str(tmp_path / "ray.parquet"), "--no-plot"]) == 0
    assert main(["sweep", str(spec), "-o", str(tmp_path / "local.parquet"), "--no-plot"]) == 0
    ray_table = pd.read_parquet(tmp_path / "ray.parquet").sort_values("episode").reset_index(drop=True)
    local = pd.read_parquet(tmp_path / "local.parquet").sort_values("episode").reset_index(drop=True)
    assert len(ray_table) == 3
    pd.testing.assert_frame_equal(ray_table, local)
