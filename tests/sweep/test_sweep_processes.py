"""``situated sweep`` in its own processes: the example, missing extras, terminals, locks and kills."""

from __future__ import annotations

import contextlib
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import situated.sweep

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
BATCH_DOC = ROOT / "docs" / "batch.md"

# The sweep as a user runs it: a new interpreter running the `situated` command's entry point.
SITUATED = "import sys; from situated.cli import main; sys.exit(main(sys.argv[1:]))"

HIDE = """\
import sys
class _Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {hidden!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, _Hide())
"""

LONG = """\
worlds: [default, trap]
parameters:
  straight_within: [5, 11]
  whisker_length: [4, 6]
seeds: [{seeds}]
start_jitter: 1.0
"""


def situated_cmd(*args: str, hidden: frozenset[str] = frozenset()) -> list[str]:
    """The command line running ``situated ARGS`` in a fresh interpreter, with ``hidden`` modules missing."""
    code = (HIDE.format(hidden=set(hidden)) if hidden else "") + SITUATED
    return [sys.executable, "-c", code, *args]


def run(*args: str, cwd: Path, hidden: frozenset[str] = frozenset()) -> subprocess.CompletedProcess[str]:
    return subprocess.run(  # noqa: S603 - our own interpreter and arguments
        situated_cmd(*args, hidden=hidden),
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        stdin=subprocess.DEVNULL,
    )


def documented_commands() -> list[str]:
    """The ``situated sweep`` command lines in docs/batch.md's sweep section."""
    text = BATCH_DOC.read_text("utf-8")
    section = text[text.index("## Sweeps") :]
    blocks = re.findall(r"```(?:console|sh|shell)\n(.*?)```", section, re.DOTALL)
    return [
        line.removeprefix("$ ").strip() for b in blocks for line in b.splitlines() if "situated sweep" in line
    ]


def test_the_docs_show_the_example_spec_as_shipped():
    """The spec shown in docs/batch.md is examples/sweep.yaml byte for byte, and the docs give its command."""
    text = BATCH_DOC.read_text("utf-8")
    shown = re.findall(r"```yaml\n# examples/sweep.yaml\n(.*?)```", text, re.DOTALL)
    assert shown == [(EXAMPLES / "sweep.yaml").read_text("utf-8")]
    assert "situated sweep examples/sweep.yaml -o results.parquet" in documented_commands()


def test_the_shipped_example_runs_as_documented_with_no_errors(tmp_path):
    """The documented command on examples/sweep.yaml writes every episode, no error, nothing on stderr."""
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    [command] = [c for c in documented_commands() if "examples/sweep.yaml" in c]
    argv = shlex.split(command)
    assert argv[0] == "situated"
    done = run(*argv[1:], cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # no progress bar's bare label when stderr is not a terminal
    table = pd.read_parquet(tmp_path / "results.parquet")
    assert len(table) == 24 and table.error.isna().all() and (table.n_reached > 0).any()
    assert done.stdout == "24 episodes (0 with errors) -> results.parquet\n"
    assert (tmp_path / "results.png").stat().st_size > 0


def test_the_docstrings_spec_runs_with_no_errors(tmp_path):
    """The spec in situated.sweep's docstring is valid and runs with no episode in error."""
    doc = situated.sweep.__doc__ or ""
    block = doc.split("::\n\n", 1)[1].split("\n\n", 1)[0]
    spec = tmp_path / "doc.yaml"
    spec.write_text("\n".join(line.removeprefix("    ") for line in block.splitlines()) + "\n")
    done = run("sweep", str(spec), "--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "(0 with errors)" in done.stdout
    assert pd.read_parquet(tmp_path / "results.parquet").error.isna().all()


@pytest.mark.parametrize("hidden", ["pyarrow", "numba", "numpy", "filelock"])
def test_a_missing_extra_is_one_line_like_serves(tmp_path, hidden):
    """Without a module of the sweep extra, `situated sweep` names the extra as serve does, same exit."""
    (tmp_path / "spec.yaml").write_text("worlds: [default]\n")
    done = run("sweep", "spec.yaml", cwd=tmp_path, hidden=frozenset({hidden}))
    assert done.stderr == f"situated: error: 'situated sweep' needs {hidden}: pip install 'situated[sweep]'\n"
    serve = run("serve", cwd=tmp_path, hidden=frozenset({"starlette"}))
    assert serve.stderr == "situated: error: 'situated serve' needs starlette: pip install 'situated[web]'\n"
    assert done.returncode == serve.returncode == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"]


def test_ray_missing_is_one_line(tmp_path):
    """`situated sweep --ray` without Ray names the ray extra in one line."""
    (tmp_path / "spec.yaml").write_text("worlds: [default]\n")
    done = run("sweep", "spec.yaml", "--ray", cwd=tmp_path, hidden=frozenset({"ray"}))
    assert done.returncode == 2
    assert done.stderr == "situated: error: 'situated sweep --ray' needs ray: pip install 'situated[ray]'\n"


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pseudo-terminal")
def test_progress_is_shown_on_a_terminal(tmp_path):
    """With stderr on a terminal the sweep draws its progress bar, up to 100%."""
    (tmp_path / "spec.yaml").write_text("worlds: [default]\nseeds: [0, 1, 2]\n")
    leader, follower = os.openpty()
    try:
        proc = subprocess.Popen(  # noqa: S603 - our own interpreter and arguments
            situated_cmd("sweep", "spec.yaml", "--no-plot"),
            cwd=tmp_path,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=follower,
        )
        os.close(follower)
        follower = -1
        seen = b""
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the terminal closed: the sweep has ended
                break
            if not chunk:
                break
            seen += chunk
        assert proc.wait(timeout=600) == 0
    finally:
        os.close(leader)
        if follower >= 0:
            os.close(follower)
    assert b"episodes" in seen and b"100%" in seen


# A sweep that, after writing its first part, waits until the file ``go`` exists: it is still
# writing while the test looks, however fast the machine.
HOLD = """\
import time
from pathlib import Path
from situated.sweep import _run
_write = _run._write_part
def _write_then_wait(output, rows):
    _write(output, rows)
    while not Path("go").exists():
        time.sleep(0.01)
_run._write_part = _write_then_wait
"""


def _start(tmp_path: Path, *args: str, hold: bool = False) -> subprocess.Popen[str]:
    cmd = situated_cmd(*args)
    if hold:
        cmd[2] = HOLD + cmd[2]
    return subprocess.Popen(  # noqa: S603 - our own interpreter and arguments
        cmd,
        cwd=tmp_path,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for_parts(parts: Path, proc: subprocess.Popen[str], at_least: int = 1) -> None:
    """Wait until the sweep ``proc`` has written ``at_least`` parts (so it holds its lock and is working)."""
    deadline = time.monotonic() + 300
    while len(list(parts.glob("*.parquet"))) < at_least if parts.is_dir() else True:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the sweep wrote no part"
        time.sleep(0.05)


def _kill_group(proc: subprocess.Popen[str]) -> None:
    """End whatever is left of a sweep started by a test (its own session)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate()


def test_a_second_sweep_on_the_same_output_is_refused(tmp_path):
    """While one sweep writes an output, a second (even by another name for it) is refused; no row is lost."""
    (tmp_path / "first.yaml").write_text(LONG.format(seeds="0, 1, 2, 3, 4, 5, 6, 7"))
    (tmp_path / "second.yaml").write_text(LONG.format(seeds="20, 21"))
    (tmp_path / "alias.parquet").symlink_to("out.parquet")
    first = _start(
        tmp_path, "sweep", "first.yaml", "-o", "out.parquet", "--chunk", "2", "--workers", "1", hold=True
    )
    try:
        _wait_for_parts(tmp_path / "out.parquet.parts", first)
        for target in ["out.parquet", "alias.parquet"]:
            second = run("sweep", "second.yaml", "-o", target, "--no-plot", cwd=tmp_path)
            assert second.returncode == 2
            assert second.stderr.count("\n") == 1 and "another sweep is writing it" in second.stderr
            assert target in second.stderr
        (tmp_path / "go").touch()
        out, err = first.communicate(timeout=600)
    finally:
        _kill_group(first)
    assert first.returncode == 0, err
    table = pd.read_parquet(tmp_path / "out.parquet")
    assert len(table) == 2 * 2 * 2 * 8 and table.episode.is_unique and table.error.isna().all()
    assert out == "64 episodes (0 with errors) -> out.parquet\n"


def _descendants(pid: int) -> set[int]:
    """The processes below ``pid``, read from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended while we looked
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found: set[int] = set()
    todo = [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a running process (a zombie, dead but not yet reaped, holds nothing)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")
def test_workers_die_with_a_killed_sweep(tmp_path):
    """SIGKILL to the sweep alone (not its group) ends its worker processes too."""
    (tmp_path / "spec.yaml").write_text(LONG.format(seeds=", ".join(map(str, range(32)))))
    sweep = _start(tmp_path, "sweep", "spec.yaml", "--chunk", "2", "--workers", "2", "--no-plot")
    try:
        _wait_for_parts(tmp_path / "spec.parquet.parts", sweep, at_least=2)
        workers = _descendants(sweep.pid)
        assert len(workers) >= 2
        sweep.send_signal(signal.SIGKILL)
        sweep.wait()
        # Bounded, not timed: the kernel kills them at once; the fallback thread looks every second.
        deadline = time.monotonic() + 60
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = {p for p in workers if _alive(p)}
    finally:
        _kill_group(sweep)
    assert not left, f"workers still running after their sweep was killed: {sorted(left)}"
