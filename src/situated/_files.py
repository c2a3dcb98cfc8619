"""Writing output files whole or not at all, and reading input files within bounds.

Every file situated writes (plots, traces, tables, exports) goes through
:func:`atomic_write`:

* only regular files are written: a folder, a device (``/dev/full``), a FIFO
  or a socket at the path is refused, never replaced;
* a symbolic link is followed: the file it points to is replaced and the link
  stays, as a shell's ``>`` would do (a link to something that is not a regular
  file is refused like the thing itself);
* the new content goes to a temporary file beside the target and is moved over
  it only once complete, so an error half-way leaves the old file as it was;
* any error from the operating system (a missing folder, no permission, a
  read-only or full file system, ``/proc``) is a :class:`SituatedError`: one
  line naming the path.
"""

from __future__ import annotations

import os
import secrets
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Literal, overload

from situated.errors import SituatedError

__all__ = ["atomic_write", "check_output", "read_input"]

#: What each kind of non-regular file is called in an error.
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)
_TRIES = 16


def _why(err: OSError) -> str:
    return err.strerror or str(err) or type(err).__name__


def _target(path: Path) -> tuple[Path, int | None]:
    """The regular file writing ``path`` replaces (symlinks followed), and its mode if it exists."""
    # os.path.realpath, not Path.resolve: on Python 3.11 that raises RuntimeError on a symlink loop,
    # where realpath leaves the loop for stat() below to report.
    target = Path(os.path.realpath(path))
    try:
        st = target.stat()
    except FileNotFoundError:
        folder = target.parent
        if not folder.is_dir():
            raise SituatedError(f"{path}: folder {str(folder)!r} does not exist") from None
        return target, None
    except OSError as err:  # a symlink loop, a folder that cannot be searched, ...
        raise SituatedError(f"{path}: cannot write: {_why(err)}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
        via = f" (the link points to {target})" if path.is_symlink() else ""
        raise SituatedError(f"{path}: is {kind}{via}; only a regular file is written")
    return target, stat.S_IMODE(st.st_mode)


def _create_beside(path: Path, target: Path) -> tuple[int, Path]:
    """Create a new, empty temporary file in ``target``'s folder; its descriptor and path.

    Not ``tempfile.mkstemp``: that creates the file private (0600), and the
    only way to give it the usual mode afterwards is to read the umask, which
    changes it for every thread for a moment. ``os.open`` with mode 0666
    lets the kernel apply the umask itself.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(_TRIES):
        tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.part")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as err:
            raise SituatedError(
                f"{path}: cannot create a file in {str(target.parent)!r}: {_why(err)}"
            ) from None
    raise SituatedError(f"{path}: cannot create a temporary file in {str(target.parent)!r}")


def check_output(path: Path) -> None:
    """Fail now, with the error :func:`atomic_write` would give later, if ``path`` cannot be written.

    Creates and removes a temporary file beside the target, so a missing
    folder, a folder without write permission, a read-only file system or
    ``/proc`` is found before a long run rather than after it.
    """
    target, _ = _target(path)
    fd, tmp = _create_beside(path, target)
    os.close(fd)
    tmp.unlink(missing_ok=True)


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """Call ``write`` on a temporary file beside ``path``'s target, then move it into place.

    ``path`` ends up either complete or as it was before. An existing file
    keeps its permissions; a new one gets the mode any new file gets.
    """
    target, mode = _target(path)
    fd, tmp = _create_beside(path, target)
    try:
        try:
            if mode is not None:
                os.fchmod(fd, mode)
            write(tmp)
            os.fsync(fd)  # the data is on disk before the name points at it
            os.close(fd)
            fd = -1
            tmp.replace(target)
        except OSError as err:
            raise SituatedError(f"{path}: cannot write: {_why(err)}") from None
    except BaseException:
        if fd >= 0:
            os.close(fd)
        tmp.unlink(missing_ok=True)
        raise


@overload
def read_input(path: Path, *, what: str, limit: int, decode: Literal[True] = True) -> str: ...
@overload
def read_input(path: Path, *, what: str, limit: int, decode: Literal[False]) -> bytes: ...
def read_input(path: Path, *, what: str, limit: int, decode: bool = True) -> str | bytes:
    """The text of the regular file ``path``, at most ``limit`` bytes of UTF-8 (its bytes unless ``decode``).

    Errors are one line.

    A FIFO or a device would block or never end (``/dev/zero``), so only a
    regular file is read, and never more than ``limit`` bytes of it: what a
    command reads is bounded before it is parsed.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise SituatedError(f"{path}: no such {what}") from None
    except OSError as err:
        raise SituatedError(f"{path}: cannot read: {_why(err)}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
            raise SituatedError(f"{path}: is {kind}; a {what} must be a regular file")
        if st.st_size > limit:
            raise SituatedError(f"{path}: {st.st_size:,} bytes; a {what} may have at most {limit:,}")
        chunks: list[bytes] = []
        size = 0
        # Read to the end rather than trusting st_size: the file may grow while it is read.
        while chunk := os.read(fd, 1 << 20):
            size += len(chunk)
            if size > limit:
                raise SituatedError(f"{path}: over {limit:,} bytes; a {what} may have at most {limit:,}")
            chunks.append(chunk)
    except OSError as err:
        raise SituatedError(f"{path}: cannot read: {_why(err)}") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if not decode:
        return data
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        bad = data[err.start]
        raise SituatedError(f"{path}:{line}:{column}: not UTF-8 text (byte 0x{bad:02x})") from None
