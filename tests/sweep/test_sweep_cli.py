"""``situated sweep``: tables, errors, resuming and Ray."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from situated.cli import main

SPEC = """\
worlds: [default, trap]
plans: [null, [o109, o103]]
parameters:
  straight_within: [5, 11]
  whisker_length: [4, 6]
seeds: [0, 1]
start_jitter: 1.0
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    return path


def test_sweep_writes_a_row_per_episode(tmp_path):
    """A grid sweep writes one row per episode, records failing episodes' errors, and writes a plot."""
    spec = write(tmp_path, SPEC)
    assert main(["sweep", str(spec)]) == 0
    table = pd.read_parquet(tmp_path / "spec.parquet")
    assert len(table) == 2 * 2 * 2 * 2 * 2 and table.episode.is_unique
    errors = table[table.error.notna()]
    assert len(errors) == 8 and errors.error.str.contains("o109").all()  # trap has no o109
    default = table[(table.world == "default") & table.plan.isna()]
    assert (default.n_reached >= 1).any()
    assert (tmp_path / "spec.png").stat().st_size > 0


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("parameters: {turn: [x]}", "parameters.turn"),
        ("parameters: {colour: [1]}", "parameters.colour"),
        ("worlds: []", "worlds"),
        ("sample: sideways", "sample"),
        ("worlds: [default\n", "malformed YAML"),
    ],
)
def test_bad_spec_is_one_line(tmp_path, capsys, text, where):
    """A bad spec is one line on stderr naming the file and key, with exit status 2."""
    spec = write(tmp_path, text)
    assert main(["sweep", str(spec)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(spec) in err and where in err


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
    assert len(table) == 2 * 2 * 2 * 2 * 8 and table.episode.is_unique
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
