"""The Monte Carlo store's integrity records (``flexsat._interface._store``): the size and
SHA-256 of a file, the records of an array's Zarr chunk files and of the metadata files, and why
a file differs from its record.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from pathlib import Path

from ._files import write_text


def digest(file: Path) -> dict | None:
    """{"size", "sha256"} of a file, None if there is none."""
    try:
        data = file.read_bytes()
    except FileNotFoundError:
        return None
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def write_json(file: Path, obj) -> None:
    """Write `obj` as JSON to `file` atomically (``flexsat._interface._files``)."""
    write_text(file, json.dumps(obj))


def chunk_keys(arr, chunk: int | None) -> list[str]:
    """The chunk keys (``c/i/0``, relative to the array's folder) of Zarr chunk `chunk` along
    the first dimension of `arr` (None: every chunk of the array)."""
    grid = [range(n) for n in arr.cdata_shape]
    if chunk is not None:
        grid[0] = [chunk] if chunk < arr.cdata_shape[0] else []
    return [arr.metadata.encode_chunk_key(coords) for coords in itertools.product(*grid)]


def files_record(path: Path, group, names, chunk: int | None) -> dict[str, dict]:
    """name -> {chunk key: digest} of the arrays `names` for Zarr chunk `chunk` (or all)."""
    out = {}
    for name in names:
        keys = chunk_keys(group[name], chunk)
        out[name] = {k: digest(path / name / k) for k in keys}
    return out


def metadata_record(path: Path, names) -> dict[str, dict]:
    files = ["zarr.json", *(f"{name}/zarr.json" for name in names)]
    return {f: digest(path / f) for f in files}


def file_problem(file: Path, recorded: dict | None) -> str | None:
    """Why `file` differs from its record (None: it does not)."""
    found = digest(file)
    if recorded is None:
        return None if found is None else "unexpected chunk file"
    if found is None:
        return "missing file" if file.name == "zarr.json" else "missing chunk file"
    if found["size"] != recorded["size"]:
        return f"size {found['size']} != {recorded['size']} recorded"
    if found["sha256"] != recorded["sha256"]:
        return "content differs from its recorded checksum"
    return None


__all__ = [
    "chunk_keys",
    "digest",
    "file_problem",
    "files_record",
    "metadata_record",
    "write_json",
]
