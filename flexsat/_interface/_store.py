"""The Monte Carlo results store: a Zarr (v3) directory that survives interruption and damage.

Layout (xarray-readable: ``xarray.open_zarr(path, consolidated=False)``, or
``flexsat.open_monte_carlo``): dimension ``sample`` (and ``time`` for the coarse series); one
Zarr chunk along ``sample`` per run chunk, so run chunk ``i`` writes its own Zarr chunk files
(``NAME/c/i`` and ``NAME/c/i/0...`` under each array's folder) and no two chunks ever share a
file. Beside the Zarr hierarchy, in ``_progress/`` (no ``zarr.json``: Zarr and xarray ignore
it): the skeleton's record ``skeleton``, one done-marker ``chunk_NNNNNN`` per finished run chunk
and the writer's lock file ``LOCK``.

Crash safety: the whole skeleton (arrays filled with their fill values, coordinates, attributes,
its record) is built in a temporary folder beside the store, ``.NAME.XXXXXXXX``, and renamed into
place in one rename, so a store either exists complete or not at all; an interrupted command line
waits for the rename or prevents it (``_files.rename_pending``) before it removes its
temporaries. ``--overwrite`` first renames the old store aside (``.NAME.old.XXXXXXXX``), in one
rename too, then removes it: a stop leaves the old store whole or none. A chunk's results are
written first (every Zarr chunk file, even one of fill values only); then the chunk is marked
done by its marker, a JSON file written to a temporary name, flushed, fsynced and renamed. A run
killed at any moment (kill -9 included) leaves at worst a chunk with data but no mark, which
readers skip (``flexsat._interface._montecarlo._open``) and a resumed run recomputes and
overwrites with the same values; and temporaries beside the store, which the next run on it
removes (``_store_lock.remove_leftovers``).

Integrity: the skeleton's record holds the size and SHA-256 of every metadata file
(``zarr.json``) and of the coordinates' chunk files; a chunk's marker holds those of every Zarr
chunk file the run chunk wrote. ``verify`` compares the files with their records (sizes and
hashes: one read of the store), so a deleted, truncated or altered file is found, never read as
fill values or as a codec error. A resumed run recomputes the damaged chunks, rewrites the
coordinates and rebuilds a lost array ``zarr.json`` when this Zarr rebuilds the recorded bytes;
the root ``zarr.json`` (the run's configuration) and the skeleton's record cannot be rebuilt.

One writer at a time: ``flexsat._interface._store_lock`` (``flock`` on the store's folder, and on
a sibling ``.NAME.lock`` while a store is created or replaced).
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path

from .._numerics._stop_points import reached, register
from ._files import register_temporary, release_temporary, rename_pending
from ._store_lock import PROGRESS, WriterLock, lock_folder, writer
from ._store_records import (
    digest,
    file_problem,
    files_record,
    metadata_record,
    write_json,
)

SKELETON = "skeleton"
FORMAT = "flexsat-montecarlo-2"
OLD_FORMATS = ("flexsat-montecarlo-1",)  # done-markers without checksums


# The instants of a store's life at which the reliability tests stop a run.
SKELETON_BUILT = register("store.skeleton_built", "the skeleton's arrays built in its temporary")
SKELETON_RENAMING = register(
    "store.skeleton_renaming", "the skeleton complete, just before its rename"
)
SKELETON_PLACED = register("store.skeleton_placed", "just after the skeleton's rename into place")
OLD_SETTING_ASIDE = register(
    "store.old_setting_aside", "--overwrite: just before the old store's rename aside"
)
OLD_SET_ASIDE = register("store.old_set_aside", "--overwrite: the old store renamed aside")
OLD_HALF_REMOVED = register("store.old_half_removed", "--overwrite: half the old store removed")
CHUNK_PARTLY_WRITTEN = register(
    "store.chunk_partly_written", "half of a chunk's arrays written, not marked done"
)
CHUNK_MARKED = register("store.chunk_marked", "a chunk's done-marker just written")

# What this process has done to each store (absolute path -> "replacing": the old store is
# being set aside and removed for --overwrite; "created": a new store is in place), for the
# message of an interrupted command line.
_STAGES: dict[str, str] = {}


def stage(path: Path) -> str | None:
    """What this process has done to the store at `path` (None: nothing; see ``_STAGES``)."""
    return _STAGES.get(os.path.abspath(path))


def _set_stage(path: Path, what: str) -> None:
    _STAGES[os.path.abspath(path)] = what


def _zarr():
    import zarr

    return zarr


# --- the skeleton ----------------------------------------------------------------------------


def _build_arrays(root: Path, variables: dict, chunk_size: int):
    # "w-": in the (empty) folder as it is. "w" would remove and recreate it, losing its lock.
    group = _zarr().open_group(root, mode="w-", zarr_format=3)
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
    """Build the store's skeleton in a temporary folder and rename it into place (one rename).

    **Arguments:** `variables`: name -> (dims, shape, dtype, fill_value, attrs); the first dim of
    each is ``sample`` unless the variable is a coordinate of another dim; `attrs`: the group's
    attributes; `initial`: name -> values written before the store appears (coordinates);
    `lock`: the caller's ``WriterLock`` (holding the creation lock), which locks the temporary
    folder, so that the store is locked from the instant it appears.

    **Raises:** ``ValueError`` if another process created the store meanwhile.
    """
    path = Path(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    register_temporary(tmp)  # removed by an interrupted command line on its way out
    try:
        if lock is not None:
            lock.hold_store(tmp)
        group = _build_arrays(tmp, variables, chunk_size)
        group.attrs.update(attrs)
        initial = initial or {}
        for name, values in initial.items():
            _filled(group[name])[:] = values
        reached(SKELETON_BUILT)
        (tmp / PROGRESS).mkdir()
        record = {
            "metadata": metadata_record(tmp, variables),
            "initial": files_record(tmp, group, initial, None),
        }
        write_json(tmp / PROGRESS / SKELETON, record)
        if lock is not None:
            lock.name_holder(tmp)
        reached(SKELETON_RENAMING)
        try:
            rename_pending(tmp, path, then=lambda: _set_stage(path, "created"))
        except OSError as err:
            if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
            raise ValueError(
                f"store {path} is in use by {writer(path) or 'another process'} (created "
                "meanwhile); wait for it or stop it"
            ) from None
        if lock is not None:
            lock.release_creation()
        reached(SKELETON_PLACED)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        release_temporary(tmp)


def remove_store(path: Path) -> None:
    """Remove the store `path` (held by this process): renamed aside first, in one rename, so
    that a stop leaves the old store whole or none (then its remains, ``.NAME.old.XXXXXXXX``, are
    removed by this interrupted command line, or by the next run on the store)."""
    path = Path(path)
    aside = Path(tempfile.mkdtemp(prefix=f".{path.name}.old.", dir=path.parent))
    register_temporary(aside)
    reached(OLD_SETTING_ASIDE)
    _set_stage(path, "replacing")
    rename_pending(path, aside, pending=True)  # over the empty folder: atomic
    reached(OLD_SET_ASIDE)
    entries = sorted(aside.iterdir())
    for i, entry in enumerate(entries):
        if i == len(entries) // 2:
            reached(OLD_HALF_REMOVED)
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()
    aside.rmdir()
    release_temporary(aside)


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
    for i, (name, values) in enumerate(data.items()):
        if i == len(data) // 2:
            reached(CHUNK_PARTLY_WRITTEN)
        _filled(group[name])[start:stop] = values


def _marker(path: Path, chunk: int) -> Path:
    return Path(path) / PROGRESS / f"chunk_{chunk:06d}"


def mark_done(path: Path, chunk: int, names) -> None:
    """Mark run chunk `chunk` done, atomically, with the sizes and hashes of the Zarr chunk files
    of the arrays `names` that it wrote."""
    path = Path(path)
    files = files_record(path, open_group(path), names, chunk)
    write_json(_marker(path, chunk), {"chunk": chunk, "files": files})
    reached(CHUNK_MARKED)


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


def verify(path: Path, chunks=None) -> Damage:
    """Compare the store's files with their records (sizes and SHA-256 hashes): the metadata,
    the coordinates and the done chunks (`chunks`: those of them to check; default all).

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
    for chunk in sorted(done_chunks(path) if chunks is None else chunks):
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
    fd = lock_folder(tmp)  # in use: not a leftover of a killed run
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
        os.close(fd)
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


def open_dataset(path: Path):
    """The store as an ``xarray.Dataset`` (lazy, dask-backed: one dask chunk per Zarr chunk)."""
    import xarray as xr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return xr.open_zarr(Path(path), consolidated=False, chunks={})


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
    "remove_store",
    "rewrite_initial",
    "stage",
    "unmark",
    "verify",
    "write_chunk",
    "writer",
]
