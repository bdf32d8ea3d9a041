"""Scratch folders for extracted FMUs that a killed run cannot leave behind.

Usage::

    scratch = Scratch.create()        # <tmp>/bench-fmu-XXXXXXXX, owned by this process
    ...                               # extract, load, run
    scratch.remove()                  # or let it be garbage-collected

Every folder holds a lock file that its owner keeps locked (``flock``) for the folder's
lifetime.  The kernel drops that lock when the owner dies, however it dies (SIGKILL included),
so the first :meth:`Scratch.create` of the next bench process removes every ``bench-fmu-*``
folder whose lock it can take (:func:`reap`) -- a folder whose owner is alive stays locked and is
never touched, and no process id is trusted (ids are reused).

Decisions (ours):

- a folder is created under a hidden name, locked, then renamed into place, so a
  ``bench-fmu-*`` folder without a held lock is always dead (no window between the folder and
  its lock);
- folders without a lock file (older bench versions, or a process killed between creating the
  hidden folder and its lock file) are left alone: bench removes only what it can prove dead;
- without ``fcntl`` (Windows) folders are still removed at exit and on collection, but a killed
  run's folder is not reaped.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import weakref
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

#: name prefix of every scratch folder (extracted FMUs and FMU builds)
PREFIX = "bench-fmu-"
#: the lock file inside each folder
LOCK = ".bench-owner"
#: a hidden (not yet renamed) folder is only reaped after this long [s]: its owner may be
#: between ``mkdtemp`` and taking the lock
HIDDEN_GRACE_S = 60.0

_reaped: set[str] = set()  # temp roots already reaped by this process


class Scratch:
    """A private folder under the temp directory, removed on :meth:`remove`, on collection and
    at exit, and reaped by the next bench process if this one is killed.

    Attributes
    ----------
    path : Path
        The folder.
    """

    def __init__(self, path: Path, lock_fd: int | None):
        self.path = path
        self._finalizer = weakref.finalize(self, _remove, str(path), lock_fd)

    @classmethod
    def create(cls, prefix: str = PREFIX, root: str | os.PathLike | None = None) -> "Scratch":
        """Make a new scratch folder (after reaping dead ones under ``root``, once per process).

        Parameters
        ----------
        prefix : str
            Folder name prefix; must start with :data:`PREFIX` to be reaped.
        root : path, optional
            Parent folder (default :func:`tempfile.gettempdir`).
        """
        root = Path(root if root is not None else tempfile.gettempdir())
        if str(root) not in _reaped:
            _reaped.add(str(root))
            reap(root)
        hidden = Path(tempfile.mkdtemp(prefix="." + prefix, dir=root))
        fd = None
        try:
            if fcntl is not None:
                fd = os.open(hidden / LOCK, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o600)
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                os.write(fd, f"{os.getpid()}\n".encode())  # for people looking; never trusted
            path = root / hidden.name[1:]
            os.rename(hidden, path)
        except BaseException:
            _remove(str(hidden), fd)
            raise
        return cls(path, fd)

    def remove(self) -> None:
        """Delete the folder now (idempotent)."""
        self._finalizer()

    @property
    def alive(self) -> bool:
        """The folder has not been removed yet."""
        return self._finalizer.alive


def _remove(path: str, fd: int | None) -> None:
    shutil.rmtree(path, ignore_errors=True)
    if fd is not None:
        try:
            os.close(fd)  # releases the lock after the folder is gone
        except OSError:
            pass


def reap(root: str | os.PathLike | None = None) -> list[Path]:
    """Remove the scratch folders under ``root`` whose owner is dead.

    A folder is dead when its lock file exists and its lock can be taken.  Returns the removed
    folders.  Never raises: a folder that cannot be inspected or removed is left.
    """
    if fcntl is None:  # pragma: no cover - Windows
        return []
    root = Path(root if root is not None else tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(root))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        name = entry.name
        hidden = name.startswith("." + PREFIX)
        if not (name.startswith(PREFIX) or hidden):
            continue
        try:
            if not entry.is_dir(follow_symlinks=False):
                continue
            if hidden and now - entry.stat(follow_symlinks=False).st_mtime < HIDDEN_GRACE_S:
                continue
            fd = os.open(os.path.join(entry.path, LOCK), os.O_RDWR | os.O_CLOEXEC | os.O_NOFOLLOW)
        except OSError:
            continue  # no lock file (not ours to judge) or unreadable
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)  # held: the owner is alive
            continue
        try:
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
        finally:
            os.close(fd)
    return removed
