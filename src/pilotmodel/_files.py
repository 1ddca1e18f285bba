"""Atomic file writing (stdlib only): a crash never leaves half a result.

Writers write to a temporary file in the target's folder and rename it over
the target when, and only when, everything was written.

The target is what the user named: a symbolic link is followed and its target
file is replaced (the link stays a link); a target that exists and is not a
regular file (a folder, a FIFO, a device, a socket) is refused with a
:class:`~pilotmodel.errors.ParameterError` before anything is written, so a
device such as ``/dev/full`` is never replaced by a file.  Errors name the
user's path, never the temporary file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .errors import ParameterError

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "writable_target"]

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def writable_target(path: str | os.PathLike[str]) -> Path:
    """Return the regular file a write to ``path`` should replace (symbolic links followed).

    Raises ParameterError when ``path`` (or the file a link points to) exists and is not a
    regular file, naming what it is.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> writable_target(d / "new.csv").name
    'new.csv'
    >>> writable_target(d)
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: ... is a folder, not a regular file: give a file name to write
    """
    given = Path(path)
    target = Path(os.path.realpath(given)) if given.is_symlink() else given
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return target
    except OSError:
        return target  # e.g. a permission problem: the write itself will name it
    if stat.S_ISREG(mode):
        return target
    kind = next((what for test, what in _KINDS if test(mode)), "not a regular file")
    via = f" (through the link {given})" if target != given else ""
    raise ParameterError(f"{target}{via} is {kind}, not a regular file: give a file name to write")


def _named(exc: OSError, path: Path) -> OSError:
    """The same error, naming the user's ``path`` instead of a temporary file."""
    new = type(exc)(exc.errno or errno.EIO, exc.strerror or str(exc), str(path))
    return new


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], *, mode: str = "w", encoding: str | None = "utf-8",
                 newline: str | None = None) -> Iterator[IO]:  # type: ignore[type-arg]
    """Open a temporary file beside ``path``; rename it to ``path`` on success.

    On any exception the temporary file is removed and ``path`` is untouched.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(d / "x.txt") as fh:
    ...     _ = fh.write("hello")
    >>> (d / "x.txt").read_text()
    'hello'
    """
    target = writable_target(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise _named(exc, target) from None
    binary = "b" in mode
    try:
        # mkstemp makes the file 0600; give it the mode an ordinary open() would (umask).
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, mode, encoding=None if binary else encoding,
                       newline=None if binary else newline) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise _named(exc, target) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    """The process's umask, read without changing it (Linux), else by the set-and-restore idiom."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_write(path) as fh:
        fh.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path, mode="wb") as fh:
        fh.write(data)
