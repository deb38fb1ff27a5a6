"""Files the product writes: atomically, and only to paths checked before the work starts.

Every file flexsat writes (results, figures, JSON, the Monte Carlo store's records) goes through
``atomic_output``: the content is written to a temporary file in the target's folder, flushed
and synced to disk, then renamed over the target (``os.replace``, atomic on POSIX). A process
killed at any instant (``kill -9`` included) leaves either the old file or the complete new one
under the final name, never a partial file; the temporary (``.NAME.XXXX.tmp.SUFFIX``) is removed
on any error or interruption that Python sees.

Formats are rendered in memory first (``write_bytes``: NetCDF, PNG, ``.npz``, ``.mat``, JSON), so
that a full disk or another failure of the file system meets only this module's plain writes,
never a library midway through its own file (HDF5 on a full disk used to crash the process).
Any ``OSError`` on the way (creating, writing, syncing, renaming) becomes one ``WriteError``,
``cannot write r.nc: no space left on device (the previous r.nc is kept)``: the file and the
cause, the old file untouched, the temporary removed.

``check_outputs`` refuses, before any computation, output paths that cannot work: a folder that
does not exist or is not writable, a path that is a directory, an output that is one of the
inputs (the configuration, a data file), lies inside an input directory (a Monte Carlo store) or
is another output of the same command.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot sync a directory; the rename itself is still atomic
    finally:
        os.close(fd)


# The temporaries being written now, and whether the process is closing (``abandon``).
_PENDING: set[Path] = set()
_PENDING_LOCK = threading.Lock()
_CLOSING = threading.Event()


def register_temporary(path: Path) -> None:
    """Count `path` (a temporary file or folder) among those ``abandon`` removes."""
    with _PENDING_LOCK:
        if _CLOSING.is_set():
            raise KeyboardInterrupt("the process is closing")
        _PENDING.add(Path(path))


def release_temporary(path: Path) -> None:
    with _PENDING_LOCK:
        _PENDING.discard(Path(path))


def rename_pending(src: Path, dst: Path, *, pending: bool = False, then=None) -> None:
    """Rename `src` to `dst` (``os.rename``: atomic) as one step against ``abandon``: either the
    rename happens before ``abandon`` starts (which waits for it), or not at all (a process
    already closing raises ``KeyboardInterrupt`` instead). `src` stops being a temporary;
    with `pending`, `dst` becomes one (an old store set aside to be removed). `then` (a
    callable) runs right after the rename, still before any ``abandon``.

    **Raises:** ``KeyboardInterrupt`` if the process is closing; ``OSError`` from the rename.
    """
    with _PENDING_LOCK:
        if _CLOSING.is_set():
            raise KeyboardInterrupt("the process is closing")
        os.rename(src, dst)
        _PENDING.discard(Path(src))
        if pending:
            _PENDING.add(Path(dst))
        if then is not None:
            then()
    _fsync_dir(Path(dst).parent)


def abandon() -> list[Path]:
    """Remove every temporary still being written, and refuse new ones: for a process about to
    exit on an interruption (``os._exit``), so that it leaves no partial output behind."""
    with _PENDING_LOCK:
        _CLOSING.set()
        pending = sorted(_PENDING)
        _PENDING.clear()
    for path in pending:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                path.unlink()
    return pending


class WriteError(OSError):
    """A file that could not be written, said in one line: ``cannot write PATH: CAUSE``, and
    ``(the previous NAME is kept)`` where there was one. `errno`, `strerror` and `filename` are
    those of the ``OSError`` behind it."""

    def __init__(self, path: Path, err: OSError, existed: bool):
        cause = err.strerror or " ".join(str(err).split()) or type(err).__name__
        cause = cause[:1].lower() + cause[1:]
        text = f"cannot write {path}: {cause}"
        if existed:
            text += f" (the previous {path.name} is kept)"
        super().__init__(err.errno, text, str(path))
        self.text = text

    def __str__(self) -> str:
        return self.text


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Context manager: yields a temporary path beside `path`; write the file there.

    On a normal exit the temporary is synced and renamed over `path` (with the permissions a
    newly created file gets); on an exception (``KeyboardInterrupt`` included) it is removed
    and `path` is untouched. The temporary keeps `path`'s suffix, so that writers which infer
    the format from the name (matplotlib, xarray) pick the right one.

    **Raises:** ``WriteError`` (an ``OSError``) for any ``OSError`` of the file system on the
    way, the body's included.
    """
    path = Path(path)
    folder = path.parent
    existed = path.exists()
    tmp = None
    try:
        fd, name = tempfile.mkstemp(
            prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=folder
        )
        os.close(fd)
        tmp = Path(name)
        register_temporary(tmp)
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException as err:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink()
        if isinstance(err, OSError) and not isinstance(err, WriteError):
            raise WriteError(path, err, existed) from err
        raise
    finally:
        if tmp is not None:
            release_temporary(tmp)
    _fsync_dir(folder)


_PIECE = 1 << 22  # bytes per write call: a failure is seen within a few MB


def _write(tmp: Path, data) -> None:
    """The one low-level write of the package's files: `data` (bytes-like) into `tmp`."""
    view = memoryview(data).cast("B")
    with open(tmp, "wb") as fh:
        for start in range(0, len(view), _PIECE):
            fh.write(view[start : start + _PIECE])
        fh.flush()


def write_bytes(path: str | Path, data) -> Path:
    """Write `data` (bytes-like) to `path` atomically (``atomic_output``).

    **Raises:** ``WriteError`` naming `path` and the cause (a full disk, say).
    """
    path = Path(path)
    with atomic_output(path) as tmp:
        _write(tmp, data)
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically (``atomic_output``)."""
    return write_bytes(path, text.encode("utf-8"))


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def _inside(path: Path, folder: Path) -> bool:
    """Whether `path` lies inside the directory `folder` (symbolic links followed)."""
    if not folder.is_dir():
        return False
    try:
        return path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a symbolic-link loop: judged by the names alone
        return path.absolute().is_relative_to(folder.absolute())


def check_inputs_outside(store: str | Path, inputs: dict[str, str | Path | None]) -> None:
    """Refuse inputs inside the directory `store` that the command is about to remove and
    create again (``montecarlo --overwrite``), which would lose them.

    **Raises:** ``ValueError`` naming the input and the store.
    """
    store = Path(store)
    for name, value in inputs.items():
        if value is not None and _inside(Path(value), store):
            raise ValueError(
                f"--out {store}: holds the {name} {value} this command reads, and --overwrite "
                "would remove it; move the file out of the store"
            )


def check_outputs(
    outputs: dict[str, str | Path | None], inputs: dict[str, str | Path | None] | None = None
) -> None:
    """Refuse unusable output paths before any work, with one line naming the option.

    **Arguments:**

    - `outputs`: option name (``"--out"``) -> the path it writes (None: not written).
    - `inputs`: option name (``"config"``) -> a file or a directory (a Monte Carlo store) the
      command reads (None: none).

    **Raises:** ``ValueError`` if an output is a directory, is one of the inputs, lies inside
    an input directory (``report STORE --plot STORE/zarr.json`` would overwrite the store's
    metadata), or is another output; ``FileNotFoundError`` if its folder does not exist;
    ``PermissionError`` if the folder is not writable (or the file exists and is not).
    """
    seen: dict[str, Path] = {}
    ins = {k: Path(v) for k, v in (inputs or {}).items() if v is not None}
    for option, value in outputs.items():
        if value is None:
            continue
        path = Path(value)
        if path.is_dir():
            raise ValueError(f"{option} {path}: is a directory, not a file")
        folder = path.parent
        if not folder.is_dir():
            raise FileNotFoundError(f"{option} {path}: output folder not found: {folder}")
        for name, other in ins.items():
            if _same(path, other):
                raise ValueError(f"{option} {path}: is the {name} this command reads")
            if _inside(path, other):
                raise ValueError(
                    f"{option} {path}: lies inside the {name} {other} this command reads; "
                    "write it elsewhere"
                )
        for name, other in seen.items():
            if _same(path, other):
                raise ValueError(f"{option} {path}: is also the {name} file of this command")
        try:  # a real probe: permission bits say nothing to root or on a read-only mount
            fd, probe = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".probe", dir=folder)
        except OSError as err:
            raise PermissionError(
                f"{option} {path}: cannot write in the folder {folder} ({err.strerror})"
            ) from None
        os.close(fd)
        os.unlink(probe)
        if path.exists() and not os.access(path, os.W_OK):
            raise PermissionError(f"{option} {path}: the file exists and is read-only")
        seen[option] = path


__all__ = [
    "WriteError",
    "abandon",
    "atomic_output",
    "check_inputs_outside",
    "check_outputs",
    "register_temporary",
    "release_temporary",
    "rename_pending",
    "write_bytes",
    "write_text",
]
