"""Safe writing of an output folder: lock, manifest, staging, atomic replace.

The report commands write several files into a folder the user names
(``report.md``, ``report.html``, ``figures/*.png``). The rules, kept by
`OutputDir`:

- A run never deletes or overwrites a file it did not write itself. What a
  run wrote is listed, with each file's SHA-256, in the manifest
  ``DIR/.modalctl-manifest.json``. A later run overwrites or deletes a file
  only if it lies inside ``DIR`` and its current hash is the one the
  manifest recorded. A file at one of the run's own paths that the
  manifest does not vouch for is *foreign*: the run refuses
  (`OutputConflictError`) unless ``force=True``, which allows overwriting
  such a file at one of the run's own paths, and never deletes anything
  else. Without a manifest, the caller's ``adopt`` function may vouch for
  files by their content (reports written before manifests existed carry
  modalctl's generator marker).
- Writing is atomic per run: every file is first written in full into a
  staging folder ``DIR/.modalctl-tmp-<id>/`` (the same file system, so
  `os.replace` is a rename), then moved into place with `os.replace`, the
  manifest last; if anything fails or is interrupted before the manifest is
  in place, every file already moved is put back, so the previous complete
  output survives. Files of the previous run that this run does not
  rewrite are removed only after the new manifest is in place.
- A run holds the lock ``DIR/.modalctl.lock`` (created with
  ``O_CREAT | O_EXCL``; it holds the pid, host name and start time); a
  second run into the same folder fails with `OutputLockedError` naming the
  holder. A lock is stale, and is replaced, only when its host is this host
  and no process with its pid is running; otherwise it is never broken (a
  lock of a crashed run on another host has to be deleted by hand).

Nothing here keeps process-wide state: every call works on the folder it is
given. The functions `_write_file` and `_replace` are the only places that
write and move files, so that tests can inject faults there.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import stat
import tempfile
import time
from pathlib import Path, PurePosixPath
from typing import Callable, Mapping

from .._core.exceptions import OutputConflictError, OutputLockedError

__all__ = ["OutputDir", "OutputConflictError", "OutputLockedError", "sha256",
           "sha256_file", "acquire_lock", "release_lock", "read_manifest",
           "MANIFEST_NAME", "LOCK_NAME", "STAGING_PREFIX"]

#: File names inside the output folder (reserved for modalctl).
MANIFEST_NAME = ".modalctl-manifest.json"
LOCK_NAME = ".modalctl.lock"
STAGING_PREFIX = ".modalctl-tmp-"
_MANIFEST_FORMAT = 1


# ---------------------------------------------------------------------------
# Hashing and the two primitives that touch the disk (fault-injection points)
# ---------------------------------------------------------------------------

def sha256(data: bytes) -> str:
    """Hex SHA-256 of `data`."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | Path) -> str | None:
    """Hex SHA-256 of a regular file (no symlink followed), or None.

    None when `path` does not exist or is not a regular file (a symlink, a
    directory, a FIFO, ...): such a path never matches a manifest entry.
    """
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(st.st_mode):
        return None
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_file(path: Path, data: bytes) -> None:
    """Create `path` (must not exist) holding `data`, flushed to disk.

    ``O_EXCL`` and mode 0o666: the file is new and the umask applies.
    """
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def _replace(src: Path, dst: Path) -> None:
    """Move `src` onto `dst` atomically (`os.replace`)."""
    os.replace(src, dst)


# ---------------------------------------------------------------------------
# The lock
# ---------------------------------------------------------------------------

def _pid_running(pid: int) -> bool:
    """Whether a process with this pid exists on this host."""
    if pid <= 0:
        return True             # not a real pid: do not treat the lock as stale
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True             # exists (another user's) or cannot tell
    return True


def _describe_holder(raw: bytes) -> tuple[str, dict | None]:
    try:
        info = json.loads(raw.decode("utf-8"))
        if not isinstance(info, dict):
            raise ValueError
        pid = int(info["pid"])
        host = str(info["host"])
        since = str(info.get("time", "?"))
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        return "an unreadable lock (a run may be starting)", None
    return f"pid {pid} on {host} since {since}", {"pid": pid, "host": host}


def acquire_lock(directory: str | Path, command: str = "modalctl") -> bytes:
    """Create ``directory/.modalctl.lock`` exclusively.

    Parameters
    ----------
    directory : str or Path
        An existing folder.
    command : str, optional
        What holds the lock (recorded in the lock file).

    Returns
    -------
    bytes
        The lock file's content, the token `release_lock` needs.

    Raises
    ------
    OutputLockedError
        If another run holds the lock. A lock whose host is this host and
        whose pid is not running is stale: it is replaced once. A lock of
        another host, or one that cannot be read, is never broken.
    """
    path = Path(directory) / LOCK_NAME
    token = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                        "command": command,
                        # unique, so that release_lock never takes another's
                        "id": os.urandom(8).hex()}).encode("utf-8")
    for attempt in range(2):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            try:
                raw = path.read_bytes()
            except FileNotFoundError:
                continue            # released meanwhile: try again
            except OSError:
                raw = b""
            who, info = _describe_holder(raw)
            if (attempt == 0 and info is not None
                    and info["host"] == socket.gethostname()
                    and not _pid_running(info["pid"])
                    and _break_stale_lock(path, raw)):
                continue
            raise OutputLockedError(
                f"{Path(directory)} is in use by another modalctl run ({who}); "
                f"wait for it to finish, or delete {path} if no run is using "
                f"the folder", str(path)) from None
        try:
            os.write(fd, token)
        finally:
            os.close(fd)
        return token
    raise OutputLockedError(f"{Path(directory)}: could not take the "
                            f"lock {path}", str(path))


def _break_stale_lock(path: Path, raw: bytes) -> bool:
    """Remove a stale lock only if it still holds `raw` (another run may have
    replaced it meanwhile)."""
    aside = path.with_name(f"{LOCK_NAME}.stale-{os.getpid()}")
    try:
        os.replace(path, aside)
    except FileNotFoundError:
        return True
    if aside.read_bytes() == raw:
        aside.unlink()
        return True
    # A live lock was moved aside: put it back unless a new one exists.
    try:
        os.link(aside, path)
    except OSError:
        pass
    aside.unlink()
    return False


def release_lock(directory: str | Path, token: bytes) -> None:
    """Delete ``directory/.modalctl.lock`` if it is still the one `token` made."""
    path = Path(directory) / LOCK_NAME
    try:
        if path.read_bytes() == token:
            path.unlink()
    except FileNotFoundError:
        pass


# ---------------------------------------------------------------------------
# The manifest
# ---------------------------------------------------------------------------

def _check_rel(rel: str) -> str:
    """A relative POSIX path inside the folder (no '..', not absolute)."""
    p = PurePosixPath(rel)
    if (not rel or p.is_absolute() or ".." in p.parts or "\\" in rel
            or p.parts[0].startswith(STAGING_PREFIX)
            or str(p) in (MANIFEST_NAME, LOCK_NAME)):
        raise ValueError(f"output path {rel!r} must be a relative path inside "
                         f"the folder (not a modalctl reserved name)")
    return str(p)


def read_manifest(directory: str | Path) -> dict | None:
    """What the last run into `directory` wrote: {relative path: sha256}.

    Returns None when there is no manifest, or when it cannot be read or
    parsed (then it vouches for nothing). Entries that are not plain
    relative paths inside the folder, or whose hash is malformed, are
    dropped: they are never deleted.
    """
    path = Path(directory) / MANIFEST_NAME
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(data, dict):
        return None
    out = {}
    for group in ("files", "stale"):
        entries = data.get(group, {})
        if not isinstance(entries, dict):
            continue
        for rel, digest in entries.items():
            try:
                rel = _check_rel(rel)
            except (ValueError, TypeError):
                continue
            if isinstance(digest, str) and len(digest) == 64:
                out.setdefault(rel, digest)
    return out


def _manifest_bytes(files: Mapping[str, str], stale: Mapping[str, str],
                    generator: str) -> bytes:
    return (json.dumps({"format": _MANIFEST_FORMAT, "generator": generator,
                        "files": dict(files), "stale": dict(stale)},
                       indent=1, sort_keys=True) + "\n").encode("utf-8")


# ---------------------------------------------------------------------------
# The output folder
# ---------------------------------------------------------------------------

class OutputDir:
    """An output folder written safely; a context manager holding its lock.

    Parameters
    ----------
    path : str or Path
        The folder (created if missing).
    force : bool, optional
        Overwrite a foreign file at one of the run's own paths (default
        False: refuse with `OutputConflictError`). Never deletes anything
        else.
    reserved : sequence of str, optional
        Paths (relative to `path`) the run will certainly write; checked for
        foreign files on entering, before the run's work starts.
    adopt : callable, optional
        ``adopt(path) -> {relative path: sha256}``, called when the folder has
        no manifest: the files it vouches for count as written by modalctl.
    generator : str, optional
        Recorded in the manifest and the lock.

    Raises
    ------
    TypeError
        If `force` is not a bool.
    OutputConflictError, OutputLockedError
        On entering: a foreign file at a `reserved` path, `path` is not a
        folder, or another run holds the lock.

    Examples
    --------
    >>> with OutputDir(folder) as out:                     # doctest: +SKIP
    ...     out.commit({"report.md": b"...", "figures/a.png": png})
    """

    def __init__(self, path: str | Path, *, force: bool = False,
                 reserved: tuple = (), adopt: Callable[[Path], dict] | None = None,
                 generator: str = "modalctl"):
        if not isinstance(force, bool):
            raise TypeError(f"force must be True or False, got {force!r}")
        self.path = Path(path)
        self.force = force
        self.reserved = tuple(_check_rel(r) for r in reserved)
        self.adopt = adopt
        self.generator = generator
        self._token: bytes | None = None
        self._known: dict = {}

    # -- lock ---------------------------------------------------------------
    def __enter__(self) -> OutputDir:
        if os.path.lexists(self.path) and not self.path.is_dir():
            raise OutputConflictError(f"{self.path} exists and is "
                                      f"not a folder", str(self.path))
        self.path.mkdir(parents=True, exist_ok=True)
        self._token = acquire_lock(self.path, self.generator)
        try:
            self._known = self._vouched()
            self._check({rel: None for rel in self.reserved})
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._release()

    def _release(self) -> None:
        if self._token is not None:
            release_lock(self.path, self._token)
            self._token = None

    # -- what is ours -------------------------------------------------------
    def _vouched(self) -> dict:
        known = read_manifest(self.path)
        if known is None:
            known = dict(self.adopt(self.path)) if self.adopt is not None else {}
        return known

    def _inside(self, rel: str) -> Path | None:
        """The path of `rel` if every parent is a real folder inside ours."""
        target = self.path / rel
        root = os.path.realpath(self.path)
        parent = os.path.realpath(target.parent)
        if parent != root and not parent.startswith(root + os.sep):
            return None
        for p in list(target.parents)[:len(PurePosixPath(rel).parts) - 1]:
            if os.path.islink(p):
                return None
        return target

    def _check(self, files: Mapping[str, bytes | None]) -> None:
        """Raise OutputConflictError for a foreign file at one of our paths."""
        for rel, data in files.items():
            target = self._inside(rel)
            if target is None:
                raise OutputConflictError(
                    f"{self.path / rel}: a folder on its path is a "
                    f"symbolic link or lies outside {self.path}; refusing to write "
                    f"there", str(self.path / rel))
            for parent in list(target.parents)[:len(PurePosixPath(rel).parts) - 1]:
                if os.path.lexists(parent) and not parent.is_dir():
                    raise OutputConflictError(
                        f"{parent} is a file that modalctl did not "
                        f"write, where the report needs a folder; move it away",
                        str(parent))
            try:
                st = os.lstat(target)
            except FileNotFoundError:
                continue
            if stat.S_ISDIR(st.st_mode):
                raise OutputConflictError(
                    f"{target} is a folder; the report writes a "
                    f"file there (force does not remove folders)", str(target))
            digest = sha256_file(target)
            if digest is not None and (self._known.get(rel) == digest or (
                    data is not None and digest == sha256(data))):
                continue
            if self.force:
                continue
            raise OutputConflictError(
                f"{target} exists and was not written by modalctl "
                f"(it is not in {MANIFEST_NAME} with its current content); "
                f"refusing to overwrite it: move it away, or use --force "
                f"(force=True) to overwrite it", str(target))

    # -- writing ------------------------------------------------------------
    def commit(self, files: Mapping[str, bytes]) -> list[Path]:
        """Write `files` ({relative path: bytes}) into the folder atomically.

        Every file is staged in ``.modalctl-tmp-<id>/``, then moved into
        place in the order given, the manifest last. On any error or
        interrupt before the manifest is in place, the files already moved
        are put back (the previous output survives) and the exception is
        re-raised. Afterwards the previous run's files that this run did not
        rewrite are deleted if their hash is still the recorded one.

        Returns
        -------
        list of Path
            The paths written, in order.

        Raises
        ------
        OutputConflictError
            If a foreign file sits at one of the paths (and not `force`).
        OSError
            If writing fails (the folder is left as it was).
        """
        if self._token is None:
            raise RuntimeError("OutputDir.commit needs the lock: use `with OutputDir(...)`")
        files = {_check_rel(rel): bytes(data) for rel, data in files.items()}
        self._check(files)
        digests = {rel: sha256(data) for rel, data in files.items()}
        # Previous files to remove once the new manifest is in place; they are
        # listed in it, so an interrupted removal is finished by the next run.
        stale = {}
        for rel, digest in self._known.items():
            if rel in files:
                continue
            target = self._inside(rel)
            if target is not None and sha256_file(target) == digest:
                stale[rel] = digest
        staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.path))
        try:
            new, old = staging / "new", staging / "old"
            order = list(files) + [MANIFEST_NAME]
            for rel in files:
                (new / rel).parent.mkdir(parents=True, exist_ok=True)
                _write_file(new / rel, files[rel])
            _write_file(new / MANIFEST_NAME,
                        _manifest_bytes(digests, stale, self.generator))
            for rel in order:
                (self.path / rel).parent.mkdir(parents=True, exist_ok=True)
            self._install(new, old, order)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        self._known = dict(digests)
        for rel, digest in stale.items():
            target = self._inside(rel)
            # Checked again just before deleting: a file changed since the
            # manifest recorded it is no longer ours.
            if target is not None and sha256_file(target) == digest:
                target.unlink()
        _fsync_dir(self.path)
        return [self.path / rel for rel in files]

    def _install(self, new: Path, old: Path, order: list) -> None:
        """os.replace each staged file into place; undo all on any failure."""
        done: list[tuple[Path, Path | None, tuple]] = []
        try:
            for rel in order:
                target = self.path / rel
                backup = None
                if os.path.lexists(target):
                    backup = old / rel
                    backup.parent.mkdir(parents=True, exist_ok=True)
                    _keep_copy(target, backup)
                st = os.lstat(new / rel)
                done.append((target, backup, (st.st_dev, st.st_ino)))
                _replace(new / rel, target)
        except BaseException:
            for target, backup, ident in reversed(done):
                try:
                    if backup is not None:
                        os.replace(backup, target)
                    elif _identity(target) == ident:
                        target.unlink()       # the file this run just placed
                except OSError:
                    pass
            raise


def _identity(path: Path) -> tuple | None:
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


def _keep_copy(target: Path, backup: Path) -> None:
    """A second name (hard link) or a copy of `target` to restore it from."""
    try:
        os.link(target, backup, follow_symlinks=False)
    except (OSError, NotImplementedError):
        shutil.copy2(target, backup, follow_symlinks=False)


def _fsync_dir(path: Path) -> None:
    """Flush a folder's entries (renames) to disk where the OS allows it."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
