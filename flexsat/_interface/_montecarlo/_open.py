"""Opening a Monte Carlo store for reading (``open_monte_carlo``, ``flexsat report``): verified
first, so that a damaged store is refused in one line rather than read as fill values or codec
errors, and read only where a chunk is marked done: a chunk being written (or left half written
by a stopped run) is never read, its samples read as not run.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from ..._studies._montecarlo_kernel import DEPRECATED_SERIES
from .. import _store
from .._messages import failure_text
from ._layout import _START_OVER, _chunk_list


def _verified(path: Path, attrs: dict, done: set[int]) -> None:
    """Raise one ``ValueError`` for the first damage ``_store.verify`` finds in a store to be
    read (its metadata, coordinates and the `done` chunks)."""
    again = f"run `flexsat montecarlo CONFIG --out {path}` again to repair it"
    if attrs.get("format") in _store.OLD_FORMATS:
        warnings.warn(
            f"store {path}: written by an older flexsat (format {attrs['format']}, without "
            "checksums); read without verification",
            stacklevel=3,
        )
        return
    if attrs.get("format") != _store.FORMAT:
        raise ValueError(f"store {path}: unknown store format {attrs.get('format')!r}")
    try:
        damage = _store.verify(path, done)
    except ValueError as err:
        raise ValueError(f"store {path}: {err}: damaged beyond repair; {_START_OVER}") from None
    if damage.metadata:
        file, problem = next(iter(damage.metadata.items()))
        raise ValueError(f"store {path}: {path / file} is damaged ({problem}); {again}")
    if damage.initial:
        name, problem = next(iter(damage.initial.items()))
        raise ValueError(f"store {path}: coordinate {name} is damaged ({problem}); {again}")
    if damage.chunks:
        chunk, ((name, problem), *_) = min(damage.chunks.items())
        more = sorted(damage.chunks)[1:]
        also = f" (chunks {_chunk_list(more)} too)" if more else ""
        raise ValueError(
            f"store {path}: chunk {chunk} of {name} is damaged ({problem}){also}; {again}"
        )


def _runs(done: set[int], n_chunks: int):
    """(is done, first chunk, chunk after the last) of each run of consecutive chunks alike."""
    start = 0
    for c in range(1, n_chunks + 1):
        if c == n_chunks or (c in done) != (start in done):
            yield start in done, start, c
            start = c


def _done_only(ds, path: Path, done: set[int]):
    """`ds` with every per-sample variable read from the `done` chunks only: the samples of
    the others hold their fill values (``result`` -1: not run), and their files are never read."""
    import dask.array as da

    rows, n_chunks = int(ds.attrs["chunk_size"]), int(ds.attrs["n_chunks"])
    if len(done) == n_chunks:
        return ds
    group = _store.open_group(path)
    for name, var in list(ds.data_vars.items()):
        if not var.dims or var.dims[0] != "sample":
            continue
        data, n = var.data, var.shape[0]
        parts = []
        for is_done, first, end in _runs(done, n_chunks):
            start, stop = first * rows, min(end * rows, n)
            if is_done:
                parts.append(data[start:stop])
            else:
                shape = (stop - start, *var.shape[1:])
                fill = group[name].fill_value
                parts.append(da.full(shape, fill, dtype=data.dtype, chunks=(rows, *shape[1:])))
        ds[name] = var.copy(data=da.concatenate(parts, axis=0))
    return ds


def open_monte_carlo(store: str | Path):
    """A Monte Carlo store as an ``xarray.Dataset`` (dims ``sample`` and ``time``, lazy),
    verified first: every file of the done chunks matches the size and hash its done-marker
    recorded (the docs' Reliability page).

    Only the chunks marked done are read: the samples of the others (not yet run, being
    written by a run now, or left half written by a stopped run) read as not run (``result``
    -1, their arrays' fill values). The attribute ``complete`` says whether every chunk was
    marked done; ``chunks_done`` and ``samples_done`` count what was read,
    ``chunks_skipped`` and ``samples_skipped`` what was not.

    **Raises:** ``FileNotFoundError`` if there is no store; ``ValueError`` (one line, naming the
    store) if it is not one, or is damaged (naming the chunk and array, or the file), or cannot
    be read.
    """
    path = Path(store)
    if not path.exists():
        raise FileNotFoundError(f"Monte Carlo store not found: {path}")
    if not _store.is_store(path):
        raise ValueError(f"{path}: not a flexsat Monte Carlo store")
    try:
        attrs = _store.read_attrs(path)
    except ValueError as err:
        raise ValueError(f"store {path}: {err}: damaged beyond repair; {_START_OVER}") from None
    try:
        # One listing of the done-markers, for the check and for the reading alike: a chunk
        # marked done later is not read (nor checked).
        done = _store.done_chunks(path)
        _verified(path, attrs, done)
        ds = _done_only(_store.open_dataset(path), path, done)
    except ValueError as err:
        if str(err).startswith(f"store {path}: "):
            raise
        raise ValueError(f"store {path}: cannot be read ({failure_text(err)})") from None
    except Exception as err:  # noqa: BLE001  (zarr, numcodecs, xarray: any error is one line)
        raise ValueError(f"store {path}: cannot be read ({failure_text(err)})") from None
    for old, new in DEPRECATED_SERIES.items():  # a store written before the series' new name
        if new not in ds and old in ds and ds[old].dims == ("sample", "time"):
            ds[new] = ds[old]
    n_chunks, rows, samples = (int(ds.attrs[k]) for k in ("n_chunks", "chunk_size", "samples"))
    n_done = len(done)
    samples_done = sum(min(rows, samples - c * rows) for c in done if c < n_chunks)
    ds.attrs["chunks_done"] = n_done
    ds.attrs["samples_done"] = samples_done
    ds.attrs["chunks_skipped"] = n_chunks - n_done
    ds.attrs["samples_skipped"] = samples - samples_done
    ds.attrs["complete"] = int(n_done == n_chunks)
    return ds


__all__ = ["open_monte_carlo"]
