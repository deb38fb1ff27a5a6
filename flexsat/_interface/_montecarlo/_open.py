"""Opening a Monte Carlo store for reading (``open_monte_carlo``, ``flexsat report``): verified
first, so that a damaged store is refused in one line rather than read as fill values or codec
errors.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from ..._studies._montecarlo_kernel import DEPRECATED_SERIES
from .. import _store
from .._messages import failure_text
from ._layout import _START_OVER, _chunk_list


def _verified(path: Path, attrs: dict) -> None:
    """Raise one ``ValueError`` for the first damage ``_store.verify`` finds in a store to be
    read, or for a chunk not yet done whose files cannot be decoded."""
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
        damage = _store.verify(path)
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
    record = _store.read_skeleton(path)
    names = [f.rsplit("/", 1)[0] for f in record["metadata"] if f != "zarr.json"]
    names = [n for n in names if n not in record["initial"]]
    unreadable = _store.undone_problems(path, int(attrs["n_chunks"]), names)
    if unreadable:
        chunk, name, error = unreadable[0]
        holder = _store.writer(path)
        if holder:
            why, fix = f"a run ({holder}) is writing it", "wait for that run, then report"
        else:
            why = "a run stopped while writing it"
            fix = f"run `flexsat montecarlo CONFIG --out {path}` again to complete it"
        raise ValueError(
            f"store {path}: chunk {chunk} of {name} (not yet done: {why}) cannot be read "
            f"({error}); {fix}"
        )


def open_monte_carlo(store: str | Path):
    """A Monte Carlo store as an ``xarray.Dataset`` (dims ``sample`` and ``time``, lazy),
    verified first: every file of the done chunks matches the size and hash its done-marker
    recorded (the docs' Reliability page).

    The attribute ``complete`` says whether every chunk was marked done; ``chunks_done`` counts
    them.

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
        _verified(path, attrs)
        ds = _store.open_dataset(path)
        n_done = len(_store.done_chunks(path))
    except ValueError as err:
        if str(err).startswith(f"store {path}: "):
            raise
        raise ValueError(f"store {path}: cannot be read ({failure_text(err)})") from None
    except Exception as err:  # noqa: BLE001  (zarr, numcodecs, xarray: any error is one line)
        raise ValueError(f"store {path}: cannot be read ({failure_text(err)})") from None
    for old, new in DEPRECATED_SERIES.items():  # a store written before the series' new name
        if new not in ds and old in ds and ds[old].dims == ("sample", "time"):
            ds[new] = ds[old]
    ds.attrs["chunks_done"] = n_done
    ds.attrs["complete"] = int(n_done == int(ds.attrs["n_chunks"]))
    return ds


__all__ = ["open_monte_carlo"]
