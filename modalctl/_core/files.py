"""Opening untrusted files: regular files only, without blocking, bounded reads.

Record readers, design files and saved designs all open files a user names.
A FIFO would block the open, a device such as /dev/zero would never end, and
a path checked before opening may change before it is read; so the file is
opened non-blocking and checked with fstat on the open descriptor, and what
is read is what was checked. Symbolic links to regular files are followed.
"""

from __future__ import annotations

import os
import stat
import tempfile

__all__ = ["NotRegularFileError", "file_kind", "open_regular", "read_capped",
           "atomic_write"]


class NotRegularFileError(OSError):
    """A path that names a directory, FIFO, device or socket; `kind` says which."""

    def __init__(self, kind: str):
        super().__init__(kind)
        self.kind = kind


def file_kind(mode: int) -> str:
    """What a non-regular file of this st_mode is, in words ("a FIFO", ...)."""
    return ("a directory" if stat.S_ISDIR(mode)
            else "a FIFO" if stat.S_ISFIFO(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket" if stat.S_ISSOCK(mode)
            else "not a file")


def open_regular(path) -> tuple[int, os.stat_result]:
    """Open `path` read-only and non-blocking; return (fd, its fstat).

    Raises
    ------
    NotRegularFileError
        If `path` is not a regular file (the descriptor is closed).
    OSError
        If it cannot be opened (FileNotFoundError, PermissionError, ...).
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except IsADirectoryError:  # Windows; POSIX opens a directory read-only
        raise NotRegularFileError("a directory") from None
    try:
        info = os.fstat(fd)
    except BaseException:
        os.close(fd)
        raise
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise NotRegularFileError(file_kind(info.st_mode))
    return fd, info


def read_capped(fd: int, limit: int) -> bytes:
    """Read `fd` to its end, but at most ``limit + 1`` bytes.

    The size can change after fstat, so the caller compares the length with
    `limit`: more than `limit` bytes means the file is over its bound.
    """
    chunks, total = [], 0
    while total <= limit:
        chunk = os.read(fd, min(1 << 20, limit + 1 - total))
        if not chunk:
            break
        chunks.append(chunk)
        total += len(chunk)
    return b"".join(chunks)


def atomic_write(path, data: bytes) -> None:
    """Write `data` to `path` atomically: a temporary file beside it, then `os.replace`.

    A reader sees the old file or the complete new one, never a part; an
    interrupted write leaves at most a ``.tmp-*`` file (removed when the
    failure is an exception).
    """
    folder, name = os.path.split(os.fspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{name}-", dir=folder or ".")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
