"""The Monte Carlo results store: a Zarr (v3) directory that survives interruption.

Layout (xarray-readable: ``xarray.open_zarr(path, consolidated=False)``, or
``flexsat.open_monte_carlo``): dimension ``sample`` (and ``time`` for the coarse series); one
Zarr chunk along ``sample`` per run chunk, so every run chunk writes its own Zarr chunk files
and no two chunks ever share a file.

Crash safety: the whole skeleton (arrays filled with their fill values, attributes) is built in a
temporary directory and renamed into place, so a store either exists complete or not at all. A
chunk's results are written first; then the chunk is marked done by an empty file
``_progress/chunk_NNNNNN`` created by an atomic rename. A run killed at any moment (kill -9
included) leaves at worst a chunk with data but no mark, which a resumed run simply recomputes
and overwrites with the same values. Markers live outside the Zarr hierarchy (no ``zarr.json``),
which Zarr and xarray ignore.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

PROGRESS = "_progress"
FORMAT = "flexsat-montecarlo-1"


def _zarr():
    import zarr

    return zarr


def create_store(
    path: Path, variables: dict, attrs: dict, chunk_size: int, initial: dict | None = None
) -> None:
    """Build the store's skeleton atomically.

    **Arguments:** `variables`: name -> (dims, shape, dtype, fill_value, attrs); the first dim of
    each is ``sample`` unless the variable is a coordinate of another dim; `attrs`: the group's
    attributes; `initial`: name -> values written before the store appears (coordinates).
    """
    zarr = _zarr()
    path = Path(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        root = tmp / "store.zarr"
        group = zarr.open_group(root, mode="w", zarr_format=3)
        for name, (dims, shape, dtype, fill, var_attrs) in variables.items():
            chunks = tuple(
                min(chunk_size, s) if d == "sample" else max(s, 1) for d, s in zip(dims, shape)
            )
            arr = group.create_array(
                name,
                shape=shape,
                chunks=chunks,
                dtype=dtype,
                fill_value=fill,
                dimension_names=dims,
                attributes=var_attrs,
            )
            del arr
        group.attrs.update(attrs)
        for name, values in (initial or {}).items():
            group[name][:] = values
        (root / PROGRESS).mkdir()
        os.replace(root, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def open_group(path: Path, mode: str = "r"):
    return _zarr().open_group(Path(path), mode=mode, zarr_format=3)


def is_store(path: Path) -> bool:
    path = Path(path)
    return (path / "zarr.json").is_file() and (path / PROGRESS).is_dir()


def read_attrs(path: Path) -> dict:
    return dict(open_group(path).attrs)


def write_chunk(path: Path, start: int, stop: int, data: dict) -> None:
    """Write rows ``start:stop`` of each variable in `data` (name -> array)."""
    group = open_group(path, mode="r+")
    for name, values in data.items():
        group[name][start:stop] = values


def _marker(path: Path, chunk: int) -> Path:
    return Path(path) / PROGRESS / f"chunk_{chunk:06d}"


def mark_done(path: Path, chunk: int) -> None:
    """Mark a chunk done, atomically (write a temporary file, then rename it)."""
    final = _marker(path, chunk)
    tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, final)


def done_chunks(path: Path) -> set[int]:
    out = set()
    for entry in os.listdir(Path(path) / PROGRESS):
        if entry.startswith("chunk_"):
            out.add(int(entry[len("chunk_") :]))
    return out


def open_dataset(path: Path):
    """The store as an ``xarray.Dataset`` (lazy, dask-backed)."""
    import xarray as xr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return xr.open_zarr(Path(path), consolidated=False)


def empty_like_fill(dtype) -> object:
    dtype = np.dtype(dtype) if dtype is not str else dtype
    if dtype is str:
        return ""
    if np.issubdtype(dtype, np.floating):
        return np.nan
    if dtype == np.bool_:
        return False
    return -1


__all__ = [
    "FORMAT",
    "create_store",
    "done_chunks",
    "is_store",
    "mark_done",
    "open_dataset",
    "open_group",
    "read_attrs",
    "write_chunk",
]
