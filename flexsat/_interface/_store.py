"""The Monte Carlo results store: a Zarr (v3) directory that survives interruption and damage.

Layout (xarray-readable: ``xarray.open_zarr(path, consolidated=False)``, or
``flexsat.open_monte_carlo``): dimension ``sample`` (and ``time`` for the coarse series); one
Zarr chunk along ``sample`` per run chunk, so run chunk ``i`` writes its own Zarr chunk files
(``NAME/c/i`` and ``NAME/c/i/0...`` under each array's folder) and no two chunks ever share a
file. Beside the Zarr hierarchy, in ``_progress/`` (no ``zarr.json``: Zarr and xarray ignore
it): the skeleton's record ``skeleton``, one done-marker ``chunk_NNNNNN`` per finished run chunk
and the writer's lock file ``LOCK``.

Crash safety: the whole skeleton (arrays filled with their fill values, coordinates, attributes,
its record) is built in a temporary directory and renamed into place, so a store either exists
complete or not at all. A chunk's results are written first (every Zarr chunk file, even one of
fill values only); then the chunk is marked done by its marker, a JSON file written to a
temporary name, flushed, fsynced and renamed. A run killed at any moment (kill -9 included)
leaves at worst a chunk with data but no mark, which a resumed run recomputes and overwrites
with the same values.

Integrity: the skeleton's record holds the size and SHA-256 of every metadata file
(``zarr.json``) and of the coordinates' chunk files; a chunk's marker holds those of every Zarr
chunk file the run chunk wrote. ``verify`` compares the files with their records (sizes and
hashes: one read of the store), so a deleted, truncated or altered file is found, never read as
fill values or as a codec error. A resumed run recomputes the damaged chunks, rewrites the
coordinates and rebuilds a lost array ``zarr.json`` when this Zarr rebuilds the recorded bytes;
the root ``zarr.json`` (the run's configuration) and the skeleton's record cannot be rebuilt.

One writer at a time: a writer holds ``fcntl.flock`` on ``_progress/LOCK`` for its whole run
(and, while it creates or replaces the store, on the sibling ``.NAME.lock``); the kernel drops
the lock when the process dies, so a killed run never leaves a stale lock. The file names the
holder (host, pid, start time) for the message a second writer gets.
"""

from __future__ import annotations

import dataclasses
import datetime
import fcntl
import json
import os
import shutil
import socket
import tempfile
import warnings
from pathlib import Path

from ._files import register_temporary, release_temporary
from ._messages import flat
from ._store_records import (
    chunk_keys,
    digest,
    file_problem,
    files_record,
    metadata_record,
    write_json,
)

PROGRESS = "_progress"
SKELETON = "skeleton"
LOCK = "LOCK"
FORMAT = "flexsat-montecarlo-2"
OLD_FORMATS = ("flexsat-montecarlo-1",)  # done-markers without checksums


def _zarr():
    import zarr

    return zarr


# --- the skeleton ----------------------------------------------------------------------------


def _build_arrays(root: Path, variables: dict, chunk_size: int):
    group = _zarr().open_group(root, mode="w", zarr_format=3)
    for name, (dims, shape, dtype, fill, var_attrs) in variables.items():
        chunks = tuple(
            min(chunk_size, s) if d == "sample" else max(s, 1) for d, s in zip(dims, shape)
        )
        group.create_array(
            name,
            shape=shape,
            chunks=chunks,
            dtype=dtype,
            fill_value=fill,
            dimension_names=dims,
            attributes=var_attrs,
        )
    return group


def create_store(
    path: Path,
    variables: dict,
    attrs: dict,
    chunk_size: int,
    initial: dict | None = None,
    lock: WriterLock | None = None,
) -> None:
    """Build the store's skeleton atomically.

    **Arguments:** `variables`: name -> (dims, shape, dtype, fill_value, attrs); the first dim of
    each is ``sample`` unless the variable is a coordinate of another dim; `attrs`: the group's
    attributes; `initial`: name -> values written before the store appears (coordinates);
    `lock`: the caller's ``WriterLock`` (holding the creation lock), which takes the new store's
    lock before the store appears.
    """
    path = Path(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    register_temporary(tmp)  # removed by an interrupted command line on its way out
    try:
        root = tmp / "store.zarr"
        group = _build_arrays(root, variables, chunk_size)
        group.attrs.update(attrs)
        initial = initial or {}
        for name, values in initial.items():
            _filled(group[name])[:] = values
        (root / PROGRESS).mkdir()
        record = {
            "metadata": metadata_record(root, variables),
            "initial": files_record(root, group, initial, None),
        }
        write_json(root / PROGRESS / SKELETON, record)
        if lock is not None:
            lock.hold_store(root / PROGRESS / LOCK)
        os.replace(root, path)
        if lock is not None:
            lock.release_creation()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        release_temporary(tmp)


def open_group(path: Path, mode: str = "r"):
    return _zarr().open_group(Path(path), mode=mode, zarr_format=3)


def is_store(path: Path) -> bool:
    """Whether `path` is (or was: its root metadata may be damaged) a Monte Carlo store."""
    path = Path(path)
    if not (path / PROGRESS).is_dir():
        return False
    return (path / "zarr.json").is_file() or (path / PROGRESS / SKELETON).is_file()


def root_metadata_error(path: Path) -> str | None:
    """Why the store's root ``zarr.json`` cannot be read (None if it can)."""
    file = Path(path) / "zarr.json"
    try:
        meta = json.loads(file.read_bytes())
    except FileNotFoundError:
        return f"{file} is missing"
    except (OSError, ValueError) as err:
        return f"{file} is not valid JSON ({' '.join(str(err).split())})"
    if not isinstance(meta, dict) or not isinstance(meta.get("attributes"), dict):
        return f"{file} is not a Zarr group's metadata"
    return None


def read_attrs(path: Path) -> dict:
    """The store's attributes.

    **Raises:** ``ValueError`` naming the root ``zarr.json`` if it is missing or unreadable.
    """
    problem = root_metadata_error(path)
    if problem:
        raise ValueError(problem)
    return dict(json.loads((Path(path) / "zarr.json").read_bytes())["attributes"])


def _filled(arr):
    # Every Zarr chunk file is written, also one of fill values only, so that a missing file
    # always means damage.
    return arr.with_config({"write_empty_chunks": True})


def write_chunk(path: Path, start: int, stop: int, data: dict) -> None:
    """Write rows ``start:stop`` of each variable in `data` (name -> array)."""
    group = open_group(path, mode="r+")
    for name, values in data.items():
        _filled(group[name])[start:stop] = values


def _marker(path: Path, chunk: int) -> Path:
    return Path(path) / PROGRESS / f"chunk_{chunk:06d}"


def mark_done(path: Path, chunk: int, names) -> None:
    """Mark run chunk `chunk` done, atomically, with the sizes and hashes of the Zarr chunk files
    of the arrays `names` that it wrote."""
    path = Path(path)
    files = files_record(path, open_group(path), names, chunk)
    write_json(_marker(path, chunk), {"chunk": chunk, "files": files})


def unmark(path: Path, chunks) -> None:
    """Remove the done-markers of `chunks` (to be recomputed)."""
    for chunk in chunks:
        _marker(path, chunk).unlink(missing_ok=True)


def done_chunks(path: Path) -> set[int]:
    out = set()
    for entry in os.listdir(Path(path) / PROGRESS):
        if entry.startswith("chunk_"):
            out.add(int(entry[len("chunk_") :]))
    return out


# --- verification ----------------------------------------------------------------------------


@dataclasses.dataclass
class Damage:
    """What ``verify`` found: `metadata`: file (relative) -> problem of the array ``zarr.json``
    files; `initial`: array -> problem of the coordinates' chunk files; `chunks`: run chunk ->
    [(array, problem)] of the done chunks."""

    metadata: dict[str, str] = dataclasses.field(default_factory=dict)
    initial: dict[str, str] = dataclasses.field(default_factory=dict)
    chunks: dict[int, list[tuple[str, str]]] = dataclasses.field(default_factory=dict)

    def __bool__(self) -> bool:
        return bool(self.metadata or self.initial or self.chunks)


def read_skeleton(path: Path) -> dict:
    """The skeleton's record.

    **Raises:** ``ValueError`` naming the record if it is missing or unreadable.
    """
    file = Path(path) / PROGRESS / SKELETON
    try:
        record = json.loads(file.read_bytes())
        record["metadata"]["zarr.json"]
        record["initial"].items()
    except FileNotFoundError:
        raise ValueError(f"{file} is missing") from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        raise ValueError(f"{file} is unreadable ({' '.join(str(err).split())})") from None
    return record


def _chunk_damage(path: Path, chunk: int) -> list[tuple[str, str]]:
    file = _marker(path, chunk)
    try:
        record = json.loads(file.read_bytes())
        files = record["files"]
        items = [(name, key, rec) for name, keys in files.items() for key, rec in keys.items()]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return [("_progress", f"unreadable done-marker {file.name}")]
    out = []
    for name, key, rec in items:
        problem = file_problem(path / name / key, rec)
        if problem:
            out.append((name, f"{problem} {key}" if "chunk file" in problem else problem))
    return out


def verify(path: Path) -> Damage:
    """Compare the store's files with their records (sizes and SHA-256 hashes).

    **Returns:** the ``Damage`` found (empty: the store is intact).

    **Raises:** ``ValueError`` if the root ``zarr.json`` or the skeleton's record is missing or
    damaged: the store cannot be checked, nor repaired.
    """
    path = Path(path)
    problem = root_metadata_error(path)
    skeleton = read_skeleton(path)
    root_problem = file_problem(path / "zarr.json", skeleton["metadata"]["zarr.json"])
    if problem or root_problem:
        raise ValueError(problem or f"{path / 'zarr.json'} is damaged ({root_problem})")
    damage = Damage()
    for file, rec in skeleton["metadata"].items():
        if file != "zarr.json":
            problem = file_problem(path / file, rec)
            if problem:
                damage.metadata[file] = problem
    for name, keys in skeleton["initial"].items():
        for key, rec in keys.items():
            problem = file_problem(path / name / key, rec)
            if problem:
                damage.initial[name] = f"{problem} {key}" if "chunk file" in problem else problem
                break
    for chunk in sorted(done_chunks(path)):
        found = _chunk_damage(path, chunk)
        if found:
            damage.chunks[chunk] = found
    return damage


def rebuild_metadata(path: Path, files, variables: dict, chunk_size: int) -> list[str]:
    """Rebuild the array ``zarr.json`` `files` (relative to `path`) from `variables` (as for
    ``create_store``) where this Zarr writes the very bytes recorded at creation.

    **Returns:** the files that could not be rebuilt (their recorded bytes differ).
    """
    path = Path(path)
    recorded = read_skeleton(path)["metadata"]
    names = {f.rsplit("/", 1)[0] for f in files}
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.meta.", dir=path.parent))
    failed = []
    try:
        root = tmp / "store.zarr"
        _build_arrays(root, {n: variables[n] for n in names if n in variables}, chunk_size)
        for file in files:
            built = root / file
            if not built.is_file() or digest(built) != recorded.get(file):
                failed.append(file)
                continue
            (path / file).parent.mkdir(exist_ok=True)
            os.replace(built, path / file)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return failed


def rewrite_initial(path: Path, initial: dict) -> None:
    """Write the coordinates `initial` (name -> values) again and record their files."""
    path = Path(path)
    group = open_group(path, mode="r+")
    for name, values in initial.items():
        _filled(group[name])[:] = values
    record = read_skeleton(path)
    record["initial"].update(files_record(path, group, initial, None))
    write_json(path / PROGRESS / SKELETON, record)


def undone_problems(path: Path, n_chunks: int, names) -> list[tuple[int, str, str]]:
    """(chunk, array, error) of the chunks not marked done whose files (a run stopped while it
    wrote them) cannot be decoded."""
    path = Path(path)
    done = done_chunks(path)
    group = open_group(path)
    out = []
    for name in names:
        arr = group[name]
        for chunk in range(min(n_chunks, arr.cdata_shape[0] if arr.ndim else 0)):
            if chunk in done:
                continue
            keys = chunk_keys(arr, chunk)
            if not any((path / name / k).exists() for k in keys):
                continue
            rows = arr.chunks[0]
            try:
                arr[chunk * rows : (chunk + 1) * rows]
            except Exception as err:  # noqa: BLE001  (any codec error: the file is damaged)
                out.append((chunk, name, flat(err) or type(err).__name__))
    return out


def open_dataset(path: Path):
    """The store as an ``xarray.Dataset`` (lazy, dask-backed)."""
    import xarray as xr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return xr.open_zarr(Path(path), consolidated=False)


# --- one writer at a time ----------------------------------------------------------------------


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0))
        return f"pid {info['pid']} on host {info['host']} since {info['since']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


class WriterLock:
    """The lock of the one process that writes a store (see the module docstring).

    ``hold_store`` takes the store's lock file, ``hold_creation`` the sibling one that guards
    creating (or replacing) the store; both fail at once if another process holds them. Used as
    a context manager, which releases both.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.since = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        self._store_fd: int | None = None
        self._creation_fd: int | None = None

    @property
    def creation_file(self) -> Path:
        return self.path.parent / f".{self.path.name}.lock"

    def _take(self, file: Path) -> int:
        fd = os.open(file, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise ValueError(
                f"store {self.path} is in use by {holder}; wait for it or stop it"
            ) from None
        info = {"host": socket.gethostname(), "pid": os.getpid(), "since": self.since}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        return fd

    def hold_store(self, file: Path | None = None) -> None:
        """Take the store's lock (`file`: its lock file, default ``STORE/_progress/LOCK``)."""
        fd = self._take(self.path / PROGRESS / LOCK if file is None else file)
        if self._store_fd is not None:
            os.close(self._store_fd)
        self._store_fd = fd

    def hold_creation(self) -> None:
        if self._creation_fd is None:
            self._creation_fd = self._take(self.creation_file)

    def release_creation(self) -> None:
        if self._creation_fd is not None:
            # Unlinked while held: a process that opened it meanwhile finds the store existing
            # once it gets the lock, and then asks for the store's own lock.
            self.creation_file.unlink(missing_ok=True)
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


def writer(path: Path) -> str | None:
    """Who writes the store now ("pid P on host H since T"; None: nobody). It probes the lock
    for an instant, so it is for explaining a problem found, not for polling."""
    try:
        fd = os.open(Path(path) / PROGRESS / LOCK, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _holder(fd)
    finally:
        os.close(fd)  # releases the shared lock, if taken
    return None


__all__ = [
    "FORMAT",
    "Damage",
    "WriterLock",
    "create_store",
    "done_chunks",
    "is_store",
    "mark_done",
    "open_dataset",
    "open_group",
    "read_attrs",
    "read_skeleton",
    "rebuild_metadata",
    "rewrite_initial",
    "undone_problems",
    "unmark",
    "verify",
    "write_chunk",
    "writer",
]
