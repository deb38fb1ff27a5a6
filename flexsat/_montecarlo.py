"""Batched Monte Carlo dispersion runs: the runner (chunks, a crash-safe store, Dask scale-out).

A run is a ``Config`` with a ``[montecarlo]`` table (``flexsat._studies._sampling``). Its samples
are cut into chunks of ``chunk_size``; each chunk is one call of one compiled program
(``flexsat._studies._montecarlo``): ``flexsat.solve`` vmapped over the stacked ``Satellite``,
``Orbit`` and ``InitialConditions`` of its samples (the last chunk is padded to the same shape,
so a run compiles once per process). A model that no dispersion touches (the satellite of a
study of initial states and orbits, say) is passed once instead of stacked, which makes the
force evaluation's matrix products act on the whole chunk at once. Memory is bounded by the
chunk size. Each sample gives:

- summaries: `max_pointing_error`, `rms_pointing_error` (rad; the pointing error is the angle
  between the body axis that is nominally along the local vertical and the local vertical),
  `max_tip_deflection` (m, the largest tip displacement of either boom), `final_libration_amplitude`
  (rad, the largest pointing error over the final window of the run), `captured` (the run
  succeeded and the final libration amplitude is below ``capture_threshold``; otherwise the
  satellite tumbled), `num_steps`, `t_reached` (s, the last save reached);
- `result` (``RESULT_CODES``; 0 success) and `failure` (the reason, "" on success): a sample whose
  integration fails, or whose drawn parameters are out of range, is recorded and the run goes on;
- optionally a coarse time series (`pointing_error`, `pitch`, `yaw`, `roll`, `tip_deflection`)
  on ``series_saves`` of the solver's save times.

Summaries are computed on the ``[simulation]`` save grid (``saves`` points), inside the compiled
program, so only the summaries and the coarse series leave it.

Chunks are pure functions of (configuration, chunk index): they run in this process, on a local
process pool (``workers=K``, a Dask ``LocalCluster``) or on a Dask cluster (``scheduler=ADDRESS``);
results are written by the caller into the store (``flexsat._store``) chunk by chunk, and a run
started again on the same store skips the chunks already marked done.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import time
import tomllib
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from . import _store
from ._numerics._parameters import BY_TOML_KEY
from ._studies._montecarlo import (
    CODE_INVALID,
    RESULT_CODES,
    SERIES,
    SUMMARIES,
    failure_text,
    sample_models,
    solve_batch,
    stack,
    summarise_batch,
)
from ._studies._sampling import DISPERSIBLE, MonteCarloSettings
from ._version import __version__
from .config import Config, parse_config


@dataclasses.dataclass(frozen=True)
class MonteCarloRun:
    """Everything a chunk needs, built once per process from the configuration text."""

    config: Config
    settings: MonteCarloSettings
    nominal: dict
    ts: np.ndarray
    series_index: np.ndarray
    final_mask: np.ndarray

    @property
    def shared_models(self) -> tuple[bool, bool]:
        """Whether the satellite and the orbit are the same for every sample (no dispersion
        touches them): then a chunk passes them once instead of stacked per sample."""
        models = {DISPERSIBLE[d.path][0] for d in self.settings.dispersions}
        return "satellite" not in models, "orbit" not in models

    @property
    def n_chunks(self) -> int:
        return -(-self.settings.samples // self.settings.chunk_size)

    def chunk_range(self, chunk: int) -> tuple[int, int]:
        start = chunk * self.settings.chunk_size
        return start, min(start + self.settings.chunk_size, self.settings.samples)


_NEEDS_ROOT_SPRINGS = ("booms.root_stiffness", "booms.root_damping")


def _nominal_values(cfg) -> dict[str, np.ndarray]:
    out = {}
    for path in DISPERSIBLE:
        obj = BY_TOML_KEY[path].get((cfg.satellite, cfg.orbit, cfg.initial))
        if obj is None:  # modal_q / modal_qdot default: undeformed, at rest
            obj = np.zeros(cfg.satellite.n_coordinates)
        out[path] = np.asarray(obj, dtype=float)
    return out


@functools.lru_cache(maxsize=8)
def prepare(config_toml: str) -> MonteCarloRun:
    """The run of a configuration (TOML text with a ``[montecarlo]`` table); cached per process.

    **Raises:** ``ValueError`` if the configuration is invalid or has no ``[montecarlo]`` table,
    or a distribution's parameters do not fit the shape of the parameter they disperse.
    """
    cfg = parse_config(tomllib.loads(config_toml))
    if cfg.montecarlo is None:
        raise ValueError("config: a Monte Carlo run needs a [montecarlo] table")
    settings = cfg.montecarlo
    nominal = _nominal_values(cfg)
    for d in settings.dispersions:
        if d.path in _NEEDS_ROOT_SPRINGS and not cfg.satellite.booms.root_springs:
            raise ValueError(
                f"montecarlo.dispersions.{d.path}: the booms of this configuration are clamped; "
                "give booms.root_stiffness (rotational root springs) to disperse it"
            )
        shape = nominal[d.path].shape
        for k, v in d.params:
            try:
                np.broadcast_to(np.asarray(v), shape)
            except ValueError:
                raise ValueError(
                    f"montecarlo.dispersions.{d.path}.{k} = {v}: must be a number or have "
                    f"{shape[0] if shape else 1} entries (the shape of {d.path})"
                ) from None
    duration = cfg.total_duration_s
    ts = np.linspace(0.0, duration, cfg.saves)
    if settings.series_saves:
        series_index = np.unique(np.round(np.linspace(0, cfg.saves - 1, settings.series_saves)))
        series_index = series_index.astype(np.int64)
    else:
        series_index = np.zeros(0, np.int64)
    final_mask = ts >= (1.0 - settings.final_window) * duration - 1e-9 * duration
    return MonteCarloRun(cfg, settings, nominal, ts, series_index, final_mask)


def dispersed_models(run: MonteCarloRun, values: dict[str, np.ndarray]):
    """The (satellite, orbit, initial) of one sample's dispersed values (path -> value).

    **Raises:** ``ValueError`` (the models' own one-line message) if a value is out of range.
    """
    changes: dict[str, dict] = {"hub": {}, "booms": {}, "orbit": {}, "initial": {}}
    for path, value in values.items():
        model, field = DISPERSIBLE[path]
        key = field.split(".")[0] if model == "satellite" else model
        changes[key][field.split(".")[-1]] = value
    cfg = run.config
    return sample_models((cfg.satellite, cfg.orbit, cfg.initial), changes)


def draw_samples(config_toml: str, indices) -> dict[str, np.ndarray]:
    """The dispersed parameter values of samples `indices` (path -> (len, *shape) array)."""
    run = prepare(config_toml)
    return run.settings.draw(run.nominal, indices)


def run_chunk(config_toml: str, chunk: int) -> dict[str, np.ndarray]:
    """Compute one chunk (in any process): name -> array over its samples (rows start:stop).

    Requires 64-bit JAX (``jax_enable_x64``); see ``monte_carlo``.
    """
    run = prepare(config_toml)
    cfg, settings = run.config, run.settings
    start, stop = run.chunk_range(chunk)
    indices = np.arange(start, stop)
    values = settings.draw(run.nominal, indices)
    models, invalid = [], {}
    fallback = dispersed_models(run, {p: run.nominal[p] for p in values})
    for k in range(len(indices)):
        try:
            models.append(dispersed_models(run, {p: v[k] for p, v in values.items()}))
        except ValueError as err:
            invalid[k] = " ".join(str(err).split())
            models.append(fallback)
    # Pad to the chunk shape with copies of the last sample: one compiled program per run.
    models += [models[-1]] * (settings.chunk_size - len(models))
    sats, orbits, ics = zip(*models)
    # Models no dispersion touches are passed once rather than stacked (see solve_batch).
    shared = run.shared_models
    sats = fallback[0] if shared[0] else stack(sats)
    orbits = fallback[1] if shared[1] else stack(orbits)
    ics = stack(ics)
    ts = jnp.asarray(run.ts)
    ys, code, steps = solve_batch(
        sats, orbits, ics, ts, cfg.settings, shared, cfg.torque_law, cfg.loads
    )
    summaries, series = summarise_batch(
        sats,
        ics,
        ys,
        code,
        ts,
        jnp.asarray(run.series_index),
        jnp.asarray(run.final_mask),
        float(settings.capture_threshold),
        shared[0],
    )
    del ys
    n = len(indices)
    out = {name: np.array(v[:n]) for name, v in summaries.items()}
    out["num_steps"] = np.array(steps[:n])
    out["result"] = out["result"].astype(np.int16)
    out["num_steps"] = out["num_steps"].astype(np.int64)
    failure = np.array(
        [
            failure_text(int(c), float(t), float(run.ts[-1]))
            for c, t in zip(out["result"], out["t_reached"])
        ],
        dtype=object,
    )
    for k, reason in invalid.items():
        out["result"][k] = CODE_INVALID
        out["captured"][k] = False
        out["num_steps"][k] = 0
        failure[k] = f"invalid_parameters: {reason}"
        for name in SUMMARIES:
            out[name][k] = np.nan
    out["failure"] = failure.astype(str)
    for name, v in series.items():
        v = np.array(v[:n])
        v[list(invalid)] = np.nan
        out[name] = v
    for path, v in values.items():
        out[path] = v
    return out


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


def _init_store(path: Path, run: MonteCarloRun, config_toml: str, overwrite: bool) -> None:
    fingerprint = _fingerprint(config_toml)
    if path.exists() and overwrite:
        if not _store.is_store(path):
            raise ValueError(
                f"{path}: exists and is not a flexsat Monte Carlo store; not removing it"
            )
        import shutil

        shutil.rmtree(path)
    if path.exists():
        if not _store.is_store(path):
            raise ValueError(f"{path}: exists and is not a flexsat Monte Carlo store")
        attrs = _store.read_attrs(path)
        if attrs.get("format") != _store.FORMAT or attrs.get("fingerprint") != fingerprint:
            raise ValueError(
                f"{path}: holds a run of a different configuration (or chunk size); "
                "use another --out, or --overwrite to start afresh"
            )
        return
    if not path.parent.is_dir():
        raise FileNotFoundError(f"output folder not found: {path.parent} (for {path})")
    variables, coords = _store_variables(run)
    attrs = {
        "title": "flexsat Monte Carlo results",
        "format": _store.FORMAT,
        "fingerprint": fingerprint,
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
    }
    coords["sample"] = np.arange(run.settings.samples)
    _store.create_store(path, variables, attrs, run.settings.chunk_size, initial=coords)


def _save(path: Path, run: MonteCarloRun, chunk: int, data: dict) -> None:
    start, stop = run.chunk_range(chunk)
    _store.write_chunk(path, start, stop, data)
    _store.mark_done(path, chunk)


def _dask_task(config_toml: str, chunk: int):
    # Dask workers are separate processes: they must enable float64 themselves. The compiled
    # programs are cached per process (the jit caches of ``solve_batch`` and
    # ``summarise_batch``), so each worker compiles once.
    jax.config.update("jax_enable_x64", True)
    return chunk, run_chunk(config_toml, chunk)


def _run_dask(client, path, run, config_toml, todo, on_done: Callable) -> None:
    from distributed import as_completed

    n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
    window = 2 * n_workers  # bound the results in flight (memory flat in the sample count)
    pending = list(todo)
    prefix = f"flexsat-mc-{_fingerprint(config_toml)[:12]}-{time.time_ns()}"

    def submit(chunk):
        return client.submit(_dask_task, config_toml, chunk, key=f"{prefix}-{chunk}", pure=False)

    futures = as_completed([submit(pending.pop(0)) for _ in range(min(window, len(pending)))])
    for fut in futures:
        chunk, data = fut.result()
        fut.release()
        _save(path, run, chunk, data)
        on_done(chunk, data)
        if pending:
            futures.add(submit(pending.pop(0)))


def monte_carlo(
    config,
    store: str | Path,
    *,
    scheduler: str | None = None,
    client=None,
    workers: int | None = None,
    progress: bool = False,
    overwrite: bool = False,
):
    """Run (or resume) a Monte Carlo dispersion study into a Zarr store.

    **Arguments:**

    - `config`: a ``flexsat.config.Config`` with a ``[montecarlo]`` table, or its TOML text.
    - `store`: the store's directory (created; if it holds this same run, the run resumes and
      only the chunks not yet marked done are computed).
    - `scheduler`: address of a Dask distributed scheduler (``tcp://host:8786``), or
    - `client`: a ``distributed.Client`` to use, or
    - `workers`: run on a local pool of this many worker processes (a Dask ``LocalCluster``);
      none of the three: run in this process.
    - `progress`: show a progress bar (samples done, rate, ETA).
    - `overwrite`: discard an existing store of this path first.

    **Returns:** the store as an ``xarray.Dataset`` (``open_monte_carlo``).

    **Raises:** ``ValueError`` for an invalid configuration, a store of another run, or 32-bit
    JAX in this process (in-process runs need ``jax.config.update("jax_enable_x64", True)``).
    """
    config_toml = config if isinstance(config, str) else config.to_toml()
    run = prepare(config_toml)
    local = scheduler is None and client is None and workers is None
    if local and not jax.config.jax_enable_x64:
        raise ValueError(
            'flexsat Monte Carlo runs in float64: call jax.config.update("jax_enable_x64", True) '
            "first"
        )
    path = Path(store)
    _init_store(path, run, config_toml, overwrite)
    done = _store.done_chunks(path)
    todo = [c for c in range(run.n_chunks) if c not in done]
    already = sum(run.chunk_range(c)[1] - run.chunk_range(c)[0] for c in done)

    from tqdm.auto import tqdm

    bar = tqdm(
        total=run.settings.samples,
        initial=already,
        unit="sample",
        desc="monte carlo",
        disable=not progress,
        smoothing=0.1,
    )
    failed = [0]

    def on_done(chunk, data):
        start, stop = run.chunk_range(chunk)
        failed[0] += int(np.count_nonzero(data["result"] != 0))
        bar.update(stop - start)
        bar.set_postfix(failed=failed[0], refresh=False)

    try:
        if local:
            for chunk in todo:
                data = run_chunk(config_toml, chunk)
                _save(path, run, chunk, data)
                on_done(chunk, data)
        elif client is not None:
            _run_dask(client, path, run, config_toml, todo, on_done)
        else:
            from distributed import Client, LocalCluster

            if scheduler is not None:
                with Client(scheduler) as cl:
                    _run_dask(cl, path, run, config_toml, todo, on_done)
            else:
                with (
                    LocalCluster(
                        n_workers=int(workers), threads_per_worker=1, processes=True
                    ) as cluster,
                    Client(cluster) as cl,
                ):
                    _run_dask(cl, path, run, config_toml, todo, on_done)
    finally:
        bar.close()
    return open_monte_carlo(path)


def open_monte_carlo(store: str | Path):
    """A Monte Carlo store as an ``xarray.Dataset`` (dims ``sample`` and ``time``, lazy).

    The attribute ``complete`` says whether every chunk was marked done; ``chunks_done`` counts
    them.

    **Raises:** ``FileNotFoundError`` if there is no store; ``ValueError`` if it is not one.
    """
    path = Path(store)
    if not path.exists():
        raise FileNotFoundError(f"Monte Carlo store not found: {path}")
    if not _store.is_store(path):
        raise ValueError(f"{path}: not a flexsat Monte Carlo store")
    ds = _store.open_dataset(path)
    n_done = len(_store.done_chunks(path))
    ds.attrs["chunks_done"] = n_done
    ds.attrs["complete"] = int(n_done == int(ds.attrs["n_chunks"]))
    return ds


__all__ = [
    "RESULT_CODES",
    "MonteCarloRun",
    "dispersed_models",
    "draw_samples",
    "monte_carlo",
    "open_monte_carlo",
    "prepare",
    "run_chunk",
]
