"""Output files: only regular files are written, whole or not at all, and every OS error is one line."""

from __future__ import annotations

import errno
import os
import socket
import stat
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from situated import SituatedError
from situated._files import atomic_write, check_output, read_input


def _fifo(path: Path) -> None:
    os.mkfifo(path)


def _device(path: Path) -> None:
    # A character device of our own, with /dev/null's numbers: a test that failed would replace
    # this node in tmp_path, never a real device.
    try:
        os.mknod(path, 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("creating a device node needs CAP_MKNOD")


def _socket(path: Path) -> None:
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(path))
    sock.close()  # the socket file stays


def _folder(path: Path) -> None:
    path.mkdir()


#: Everything at an output path that is not a regular file, and how an error names it.
NOT_FILES: dict[str, tuple[Callable[[Path], None], str]] = {
    "fifo": (_fifo, "is a FIFO"),
    "device": (_device, "is a character device"),
    "socket": (_socket, "is a socket"),
    "folder": (_folder, "is a folder"),
}


def _kind(path: Path) -> int:
    return stat.S_IFMT(path.lstat().st_mode)


def _leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(".part")]


def _png(tmp: Path) -> None:
    tmp.write_bytes(b"\x89PNG new")


@pytest.mark.parametrize("kind", list(NOT_FILES))
@pytest.mark.parametrize("through_link", [False, True])
def test_only_a_regular_file_is_ever_replaced(tmp_path: Path, kind: str, through_link: bool):
    """A FIFO, device, socket or folder at the path, or at the end of a link there, is refused, kept."""
    make, message = NOT_FILES[kind]
    thing = tmp_path / "thing"
    make(thing)
    before = _kind(thing)
    path = thing
    if through_link:
        path = tmp_path / "link.png"
        path.symlink_to(thing)
    with pytest.raises(SituatedError, match=message) as err:
        atomic_write(path, _png)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(SituatedError, match=message):
        check_output(path)
    assert _kind(thing) == before
    assert not through_link or path.is_symlink()
    assert _leftovers(tmp_path) == []


def test_a_symlink_is_followed_and_stays_a_link(tmp_path: Path):
    """Writing through a link replaces the file it points to; the link itself is kept."""
    target = tmp_path / "runs" / "42.png"
    target.parent.mkdir()
    target.write_bytes(b"old")
    link = tmp_path / "latest.png"
    link.symlink_to(target)
    atomic_write(link, _png)
    assert link.is_symlink() and link.resolve() == target
    assert target.read_bytes() == b"\x89PNG new"
    assert _leftovers(target.parent) == [] and _leftovers(tmp_path) == []


def test_a_dangling_symlink_creates_its_target(tmp_path: Path):
    """A link to a file that does not exist yet gets that file, as the shell's `>` would."""
    link = tmp_path / "out.csv"
    link.symlink_to(tmp_path / "real.csv")
    atomic_write(link, lambda tmp: tmp.write_text("a\n"))
    assert link.is_symlink()
    assert (tmp_path / "real.csv").read_text() == "a\n"


def test_a_symlink_loop_is_one_line(tmp_path: Path):
    """Two links pointing at each other give a one-line error, not a hang or a traceback."""
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(SituatedError, match=r"a\.png: cannot write"):
        atomic_write(a, _png)


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EIO, errno.EDQUOT])
def test_an_os_error_half_way_leaves_the_old_file(tmp_path: Path, code: int):
    """A full disk, read-only file system, refused permission or I/O error is one line; the old file stays."""
    path = tmp_path / "t.csv"
    path.write_text("keep me\n")

    def half(tmp: Path) -> None:
        tmp.write_text("half a ta")
        raise OSError(code, os.strerror(code))

    with pytest.raises(SituatedError) as err:
        atomic_write(path, half)
    assert str(err.value) == f"{path}: cannot write: {os.strerror(code)}"
    assert path.read_text() == "keep me\n"
    assert _leftovers(tmp_path) == []


def test_an_error_moving_the_file_into_place_leaves_the_old_file(tmp_path: Path, monkeypatch):
    """Even the last step, the rename, failing leaves the old file and no temporary one."""
    path = tmp_path / "p.png"
    path.write_bytes(b"old")

    def refuse(self: Path, target: Path) -> Path:
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(Path, "replace", refuse)
    with pytest.raises(SituatedError, match="Read-only file system"):
        atomic_write(path, _png)
    monkeypatch.undo()
    assert path.read_bytes() == b"old"
    assert _leftovers(tmp_path) == []


def test_an_error_that_is_not_the_systems_passes_through_and_cleans_up(tmp_path: Path):
    """A writer's own exception reaches the caller unchanged, and no temporary file is left."""

    def broken(tmp: Path) -> None:
        tmp.write_text("x")
        raise ValueError("writer bug")

    with pytest.raises(ValueError, match="writer bug"):
        atomic_write(tmp_path / "x.csv", broken)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_a_file_in_proc_is_one_line():
    """/proc takes no new files: the error names the path, before and when writing."""
    with pytest.raises(SituatedError, match=r"^/proc/x\.png: cannot create a file in '/proc'"):
        check_output(Path("/proc/x.png"))
    with pytest.raises(SituatedError, match=r"^/proc/x\.png: "):
        atomic_write(Path("/proc/x.png"), _png)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_a_folder_without_write_permission_is_one_line(tmp_path: Path):
    """A folder the user may not write into is found by the check, with the system's reason."""
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(SituatedError, match="Permission denied"):
            check_output(folder / "p.png")
    finally:
        folder.chmod(0o700)


def test_a_missing_folder_is_one_line(tmp_path: Path):
    """A path in a folder that does not exist names the folder."""
    with pytest.raises(SituatedError, match=r"folder .* does not exist"):
        check_output(tmp_path / "no" / "p.png")


def test_the_check_leaves_nothing_behind(tmp_path: Path):
    """Checking a path creates nothing: neither the file nor a temporary one."""
    check_output(tmp_path / "p.png")
    assert list(tmp_path.iterdir()) == []


@given(mode=st.integers(min_value=0o400, max_value=0o777).filter(lambda m: m & 0o200))
def test_a_replaced_file_keeps_its_permissions(tmp_path_factory: pytest.TempPathFactory, mode: int):
    """Rewriting an existing file keeps its mode bits, whatever they are."""
    path = tmp_path_factory.mktemp("mode") / "p.png"
    path.write_bytes(b"old")
    path.chmod(mode)
    atomic_write(path, _png)
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert path.read_bytes() == b"\x89PNG new"


def test_a_new_file_gets_the_mode_the_umask_gives(tmp_path: Path):
    """A new output file is not left private (0600) as a temporary file would be."""
    umask = os.umask(0o022)
    try:
        atomic_write(tmp_path / "new.png", _png)
    finally:
        os.umask(umask)
    assert stat.S_IMODE((tmp_path / "new.png").stat().st_mode) == 0o644


@pytest.mark.parametrize("kind", ["fifo", "folder", "device"])
def test_an_input_that_is_not_a_regular_file_is_refused_without_blocking(tmp_path: Path, kind: str):
    """Reading a FIFO, a folder or a device as an input file is one line, and never waits for a writer."""
    if kind == "fifo":
        path = tmp_path / "world.yaml"
        os.mkfifo(path)
    elif kind == "folder":
        path = tmp_path
    else:
        path = Path("/dev/zero")
    with pytest.raises(SituatedError, match="must be a regular file") as err:
        read_input(path, what="world file", limit=1000)
    assert "\n" not in str(err.value)


@given(size=st.integers(min_value=0, max_value=3000), limit=st.integers(min_value=0, max_value=3000))
def test_an_input_is_read_whole_or_refused_by_its_size(tmp_path_factory, size: int, limit: int):
    """An input file up to the limit is read whole; one byte over is refused with its size."""
    path = tmp_path_factory.mktemp("in") / "f.pl"
    path.write_text("a" * size)
    if size <= limit:
        assert read_input(path, what="rule file", limit=limit) == "a" * size
    else:
        with pytest.raises(SituatedError, match=f"at most {limit:,}"):
            read_input(path, what="rule file", limit=limit)


def test_an_input_that_is_not_utf8_names_its_line_and_column(tmp_path: Path):
    """Bytes that are not UTF-8 are reported at the line and column where they stand."""
    path = tmp_path / "w.yaml"
    path.write_bytes(b"walls: []\nlocations:\n  o1\xff: [1, 2]\n")
    with pytest.raises(SituatedError, match=r"w\.yaml:3:5: not UTF-8"):
        read_input(path, what="world file", limit=1000)


def test_a_missing_input_is_one_line(tmp_path: Path):
    """A missing input file says so, naming the path."""
    with pytest.raises(SituatedError, match="no such world file"):
        read_input(tmp_path / "nope.yaml", what="world file", limit=10)
