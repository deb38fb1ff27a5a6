"""A run's store (``flexsat._interface._store``): its schema (the variables, their units and
fill values, the run's attributes), its creation, the check of an existing store before a run
resumes it, the repair of what can be repaired, and the writing of a finished chunk.
"""

from __future__ import annotations

import hashlib
import shutil
import warnings
from pathlib import Path

import numpy as np

from ..._studies._montecarlo_kernel import RESULT_CODES, SERIES, SUMMARIES
from ..._version import __version__
from .. import _store
from .._store_lock import remove_leftovers
from ._build import MonteCarloRun
from ._plan import StepPlan


def _fingerprint(config_toml: str) -> str:
    return hashlib.sha256(config_toml.encode()).hexdigest()


def _store_variables(run: MonteCarloRun) -> tuple[dict, dict]:
    s = run.settings
    n = s.samples
    f8, fill = "float64", np.nan
    variables: dict = {
        "sample": (("sample",), (n,), "int64", -1, {"long_name": "sample index"}),
    }
    coords = {}
    for name, (units, long_name) in SUMMARIES.items():
        variables[name] = (("sample",), (n,), f8, fill, {"units": units, "long_name": long_name})
    variables["captured"] = (
        ("sample",),
        (n,),
        "bool",
        False,
        {"long_name": f"captured: succeeded, final libration < {s.capture_threshold:g} rad"},
    )
    variables["result"] = (
        ("sample",),
        (n,),
        "int16",
        -1,
        {"long_name": "result code (0 success, -1 not run)", "codes": _codes_attr()},
    )
    variables["num_steps"] = (("sample",), (n,), "int64", -1, {"long_name": "solver steps"})
    variables["failure"] = (("sample",), (n,), str, "", {"long_name": "why the sample failed"})
    nt = len(run.series_index)
    if nt:
        times = run.ts[run.series_index]
        variables["time"] = (("time",), (nt,), f8, fill, {"units": "s", "long_name": "time"})
        coords["time"] = times
        for name, (units, long_name) in SERIES.items():
            variables[name] = (
                ("sample", "time"),
                (n, nt),
                f8,
                fill,
                {"units": units, "long_name": long_name},
            )
    for d in s.dispersions:
        shape = run.nominal[d.path].shape
        dims = ("sample", *(f"{d.path}_component" for _ in shape))
        variables[d.path] = (
            dims,
            (n, *shape),
            f8,
            fill,
            {
                "long_name": f"dispersed {d.path} ({d.distribution})",
                "distribution": d.distribution,
                "distribution_parameters": str(dict(d.params)),
            },
        )
    return variables, coords


def _codes_attr() -> dict:
    return {str(k): v for k, v in RESULT_CODES.items()}


_START_OVER = "start over with `flexsat montecarlo CONFIG --out STORE --overwrite`"


def _leftover(path: Path) -> bool:
    """Whether `path` is a folder that an interrupted creation by an older flexsat left: empty,
    or holding only ``_progress/LOCK``."""
    try:
        names = {e.name for e in path.iterdir()}
        if not names <= {_store.PROGRESS}:
            return False
        return not names or {e.name for e in (path / _store.PROGRESS).iterdir()} <= {"LOCK"}
    except OSError:
        return False


def _note_leftovers(path: Path, lock: _store.WriterLock) -> None:
    """Remove (and warn of) what killed runs left beside the store: a stale creation lock
    (``lock.notes``) and temporary folders. `lock` holds the creation lock."""
    for note in [*lock.notes, *remove_leftovers(path)]:
        warnings.warn(f"store {path}: {note}", stacklevel=4)
    lock.notes.clear()


def _check_store(
    path: Path, config_toml: str, overwrite: bool, lock: _store.WriterLock
) -> dict | None:
    """Check (or, with `overwrite`, remove) an existing store at `path`, taking its writer's
    `lock`; its attributes when it holds this run (to resume), None when a new store is to be
    created (then `lock` holds the creation lock). What killed runs left beside the store is
    removed, with a warning.

    **Raises:** ``ValueError`` for a store of another run, of an older format or with damaged
    root metadata, a path that is not a store, or a store in use by another process;
    ``FileNotFoundError`` for a missing output folder.
    """
    fingerprint = _fingerprint(config_toml)
    if path.exists() and overwrite:
        if not _store.is_store(path) and not _leftover(path):
            raise ValueError(
                f"{path}: exists and is not a flexsat Monte Carlo store; not removing it"
            )
        lock.hold_store()
        lock.hold_creation()
        _note_leftovers(path, lock)
        _store.remove_store(path)
    if not path.exists() or _leftover(path):
        if not path.parent.is_dir():
            raise FileNotFoundError(f"output folder not found: {path.parent} (for {path})")
        lock.hold_creation()
        if not path.exists() or _leftover(path):
            _note_leftovers(path, lock)
            if path.exists():  # nothing of value: the skeleton's rename replaces an empty one
                if any(path.iterdir()):
                    warnings.warn(
                        f"store {path}: removed the empty store folder an interrupted run left",
                        stacklevel=3,
                    )
                shutil.rmtree(path)
            return None
        # Another process created it while this one waited for the creation lock.
    if not _store.is_store(path):
        raise ValueError(f"{path}: exists and is not a flexsat Monte Carlo store")
    lock.hold_store()
    if not lock.holds_creation():
        try:  # to clean what a run killed while it created or replaced the store left
            lock.hold_creation()
        except ValueError:
            pass  # another process is about to find the store there, and ask for its lock
    if lock.holds_creation():
        _note_leftovers(path, lock)
    lock.release_creation()
    try:
        attrs = _store.read_attrs(path)
    except ValueError as err:
        raise ValueError(f"store {path}: {err}: damaged beyond repair; {_START_OVER}") from None
    if attrs.get("format") in _store.OLD_FORMATS:
        raise ValueError(
            f"store {path}: written by an older flexsat (format {attrs['format']}, without "
            f"checksums) and cannot be resumed; {_START_OVER}, or use another --out"
        )
    if attrs.get("format") != _store.FORMAT or attrs.get("fingerprint") != fingerprint:
        raise ValueError(
            f"{path}: holds a run of a different configuration (or chunk size); "
            "use another --out, or --overwrite to start afresh"
        )
    return attrs


def _chunk_list(chunks) -> str:
    chunks = sorted(chunks)
    head = ", ".join(str(c) for c in chunks[:10])
    return head + (f" and {len(chunks) - 10} more" if len(chunks) > 10 else "")


def _repair(path: Path, run: MonteCarloRun) -> None:
    """Verify a store to be resumed (held by this process) and repair what can be: rebuild
    lost array metadata, rewrite the coordinates, unmark the damaged chunks (to be
    recomputed); warn of each.

    **Raises:** ``ValueError`` for damage beyond repair (the root metadata, the skeleton's
    record, array metadata this Zarr does not rebuild byte for byte).
    """
    try:
        damage = _store.verify(path)
    except ValueError as err:
        raise ValueError(f"store {path}: {err}: damaged beyond repair; {_START_OVER}") from None
    variables, coords = _store_variables(run)
    if damage.metadata:
        failed = _store.rebuild_metadata(
            path, list(damage.metadata), variables, run.settings.chunk_size
        )
        if failed:
            raise ValueError(
                f"store {path}: {path / failed[0]} is damaged ({damage.metadata[failed[0]]}) "
                f"and cannot be rebuilt by this version of Zarr: damaged beyond repair; "
                f"{_START_OVER}"
            )
        listed = ", ".join(f"{f} ({p})" for f, p in damage.metadata.items())
        warnings.warn(f"store {path}: rebuilt damaged metadata {listed}", stacklevel=3)
    if damage.initial:
        coords["sample"] = np.arange(run.settings.samples)
        _store.rewrite_initial(path, {n: coords[n] for n in damage.initial})
        listed = ", ".join(f"{n} ({p})" for n, p in damage.initial.items())
        warnings.warn(f"store {path}: rewrote damaged coordinates {listed}", stacklevel=3)
    if damage.chunks:
        reasons = sorted(
            {
                f"{name}: {problem.split(' c/')[0]}"
                for found in damage.chunks.values()
                for name, problem in found
            }
        )
        _store.unmark(path, damage.chunks)
        warnings.warn(
            f"store {path}: chunks {_chunk_list(damage.chunks)} damaged ({'; '.join(reasons)}); "
            "recomputing them",
            stacklevel=3,
        )


def _create_store(
    path: Path, run: MonteCarloRun, config_toml: str, plan: StepPlan, lock: _store.WriterLock
) -> None:
    variables, coords = _store_variables(run)
    attrs = {
        "title": "flexsat Monte Carlo results",
        "format": _store.FORMAT,
        "fingerprint": _fingerprint(config_toml),
        "config_toml": config_toml,
        "flexsat_version": __version__,
        "samples": run.settings.samples,
        "chunk_size": run.settings.chunk_size,
        "n_chunks": run.n_chunks,
        "seed": run.settings.seed,
        "capture_threshold_rad": run.settings.capture_threshold,
        "duration_s": float(run.ts[-1]),
        "orbital_period_s": float(run.config.orbit.period),
        "n_modes": int(run.config.satellite.n_modes),
        **plan.as_attrs(),
    }
    coords["sample"] = np.arange(run.settings.samples)
    _store.create_store(path, variables, attrs, run.settings.chunk_size, initial=coords, lock=lock)


def _save(path: Path, run: MonteCarloRun, chunk: int, data: dict) -> None:
    start, stop = run.chunk_range(chunk)
    _store.write_chunk(path, start, stop, data)
    _store.mark_done(path, chunk, data)
