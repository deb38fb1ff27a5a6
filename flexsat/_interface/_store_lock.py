"""One writer per Monte Carlo store (``flexsat._interface._store``), and what killed runs leave
beside a store.

The store's lock is ``fcntl.flock`` on the store's folder itself, taken on the skeleton's
temporary folder before it is renamed into place (a rename keeps the lock: the folder is the
same). No file deleted by hand can let a second writer in, since the folder cannot go while the
store exists, and the kernel drops the lock when the process dies, so no killed run leaves a
stale store lock. ``_progress/LOCK`` only names the holder (host, pid, start time) for the
message a second writer gets.

While a process creates or replaces a store it also holds the creation lock: ``flock`` on the
sibling ``.NAME.lock``, which it removes when done. Once taken, the lock is checked to be the
file of that name still (a file removed or replaced meanwhile is let go and the new one taken).
A killed creator leaves that file, unlocked: the next run takes it over and says so. A creation
that loses its lock file anyway (deleted by hand) cannot replace a store another process
created meanwhile: the skeleton's rename fails on a folder that is not empty.

Temporaries beside a store, each ``.NAME.*`` and each locked (``flock``) by the process using
it: ``.NAME.XXXXXXXX`` (a skeleton being built; later the store itself), ``.NAME.old.XXXXXXXX``
(an old store being removed for ``--overwrite``), ``.NAME.meta.XXXXXXXX`` (metadata being
rebuilt). One found unlocked by a process holding the creation lock was left by a killed run:
``remove_leftovers`` removes it.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import json
import os
import shutil
import socket
from pathlib import Path

from ._files import register_temporary, release_temporary
from ._store_records import write_json

PROGRESS = "_progress"
LOCK = "LOCK"


def _holder_text(data: bytes) -> str:
    try:
        info = json.loads(data)
        return f"pid {info['pid']} on host {info['host']} since {info['since']}"
    except (ValueError, KeyError, TypeError):
        return "another process"


def holder(folder: Path) -> str:
    """Who holds the store `folder` by its ``_progress/LOCK`` ("another process" if unknown)."""
    try:
        return _holder_text((Path(folder) / PROGRESS / LOCK).read_bytes())
    except OSError:
        return "another process"


def lock_folder(folder: Path, shared: bool = False) -> int:
    """An open descriptor of `folder` holding ``flock`` on it (exclusive, or `shared`).

    **Raises:** ``BlockingIOError`` if another process holds it; ``OSError`` if `folder` cannot
    be opened.
    """
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
    except BaseException:
        os.close(fd)
        raise
    return fd


class WriterLock:
    """The lock of the one process that writes a store (see the module docstring).

    ``hold_store`` takes the store's lock, ``hold_creation`` the creation lock; both fail at
    once if another process holds them. ``notes`` collects what was found left by a killed run.
    Used as a context manager, which releases both.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.since = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        self.notes: list[str] = []
        self._store_fd: int | None = None
        self._creation_fd: int | None = None

    @property
    def creation_file(self) -> Path:
        return self.path.parent / f".{self.path.name}.lock"

    def _info(self) -> bytes:
        info = {"host": socket.gethostname(), "pid": os.getpid(), "since": self.since}
        return json.dumps(info).encode()

    def _in_use(self, who: str) -> ValueError:
        return ValueError(f"store {self.path} is in use by {who}; wait for it or stop it")

    def hold_store(self, folder: Path | None = None) -> None:
        """Take the store's lock (`folder`: the folder to lock, default the store; a skeleton's
        temporary folder, which becomes the store)."""
        folder = self.path if folder is None else Path(folder)
        try:
            fd = lock_folder(folder)
        except BlockingIOError:
            raise self._in_use(holder(folder)) from None
        if self._store_fd is not None:
            os.close(self._store_fd)
        self._store_fd = fd
        if (folder / PROGRESS).is_dir():
            self.name_holder(folder)

    def name_holder(self, folder: Path) -> None:
        """Write who holds the store `folder` (host, pid, start time) to ``_progress/LOCK``."""
        write_json(Path(folder) / PROGRESS / LOCK, json.loads(self._info()))

    def hold_creation(self) -> None:
        """Take the creation lock; a lock file left by a killed run is taken over (noted)."""
        while self._creation_fd is None:
            file, existed = self.creation_file, False
            try:
                fd = os.open(file, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                try:
                    fd = os.open(file, os.O_RDWR)
                except FileNotFoundError:
                    continue  # removed by its holder meanwhile: create it
                existed = True
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                who = _holder_text(os.pread(fd, 4096, 0))
                os.close(fd)
                raise self._in_use(who) from None
            try:
                same = os.stat(file).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # its holder removed it on release: take the file there is now
                os.close(fd)
                continue
            if existed:
                who = _holder_text(os.pread(fd, 4096, 0))
                self.notes.append(f"removed the stale lock {file.name} left by {who}, a run that was killed")
            os.ftruncate(fd, 0)
            os.pwrite(fd, self._info(), 0)
            self._creation_fd = fd
            register_temporary(file)  # an interrupted command line removes it on its way out

    def holds_creation(self) -> bool:
        return self._creation_fd is not None

    def release_creation(self) -> None:
        if self._creation_fd is not None:
            # Removed while held: a process that opened it meanwhile finds, once it has the
            # lock, that the name is gone, and takes the file there is then.
            self.creation_file.unlink(missing_ok=True)
            release_temporary(self.creation_file)
            os.close(self._creation_fd)
            self._creation_fd = None

    def release(self) -> None:
        self.release_creation()
        if self._store_fd is not None:
            os.close(self._store_fd)
            self._store_fd = None

    def __enter__(self) -> WriterLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def remove_leftovers(path: Path) -> list[str]:
    """Remove the temporary folders beside the store `path` (``.NAME.*``) that no process
    holds: those of killed runs. Call it holding the creation lock.

    **Returns:** a note for each one removed.
    """
    path = Path(path)
    notes = []
    prefix = f".{path.name}."
    for entry in sorted(path.parent.iterdir()):
        if not entry.name.startswith(prefix) or entry.is_symlink() or not entry.is_dir():
            continue
        try:
            fd = lock_folder(entry)
        except OSError:  # held by a live process (BlockingIOError), or gone meanwhile
            continue
        try:
            shutil.rmtree(entry, ignore_errors=True)
        finally:
            os.close(fd)
        notes.append(f"removed {entry.name}, a temporary folder left by a run that was killed")
    return notes


def writer(path: Path) -> str | None:
    """Who writes the store now ("pid P on host H since T"; None: nobody). It probes the lock
    for an instant, so it is for explaining a problem found, not for polling."""
    try:
        fd = lock_folder(Path(path), shared=True)
    except BlockingIOError:
        return holder(path)
    except OSError:
        return None
    with contextlib.suppress(OSError):
        os.close(fd)  # releases the shared lock
    return None


__all__ = ["WriterLock", "holder", "lock_folder", "remove_leftovers", "writer"]
