"""Batched Monte Carlo dispersion runs: vmapped chunks, a crash-safe store, Dask scale-out.

A run is a ``Config`` with a ``[montecarlo]`` table (``flexsat._sampling``). Its samples are cut
into chunks of ``chunk_size``; each chunk is one call of one compiled program: ``flexsat.solve``
vmapped over the stacked ``Satellite``, ``Orbit`` and ``InitialConditions`` of its samples (the
last chunk is padded to the same shape, so a run compiles once per process). A model that no
dispersion touches (the satellite of a study of initial states and orbits, say) is passed once
instead of stacked, which makes the force evaluation's matrix products act on the whole chunk at
once. Memory is bounded by the chunk size. Each sample gives:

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

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _store
from ._attitude import dcm_from_quat, nominal_dcm
from ._coefficients import coefficients
from ._dynamics import tip_positions
from ._sampling import DISPERSIBLE, MonteCarloSettings
from ._simulate import solve

# result code -> (name, meaning). 0..: diffrax's results as flexsat names them; INVALID: the
# drawn parameters were out of the model's range (never integrated).
_DIFFRAX_RESULTS = (
    "successful",
    "max_steps_reached",
    "dt_min_reached",
    "event_occurred",
    "nonfinite",
    "singular",
    "breakdown",
    "stagnation",
    "nonlinear_max_steps_reached",
    "nonlinear_divergence",
    "max_steps_rejected",
    "internal_error",
)
_DIFFRAX_RESULTS = tuple(n for n in _DIFFRAX_RESULTS if hasattr(diffrax.RESULTS, n))
CODE_OTHER = len(_DIFFRAX_RESULTS)  # a diffrax result not listed above
CODE_NONFINITE_STATE = CODE_OTHER + 1  # "successful" but a non-finite state was saved
CODE_INVALID = 100
_REASONS = {
    "max_steps_reached": "max_steps reached (raise simulation.max_steps or loosen rtol/atol)",
    "event_occurred": (
        "the boom deformation left the range of the small-deformation (second-order) model "
        "(mass matrix nearly singular) or the state became non-finite"
    ),
}
RESULT_CODES: dict[int, str] = {i: n for i, n in enumerate(_DIFFRAX_RESULTS)}
RESULT_CODES[CODE_OTHER] = "other_solver_failure"
RESULT_CODES[CODE_NONFINITE_STATE] = "nonfinite_state"
RESULT_CODES[CODE_INVALID] = "invalid_parameters"

SUMMARIES = {
    "max_pointing_error": ("rad", "largest pointing error (local-vertical axis tilt)"),
    "rms_pointing_error": ("rad", "RMS pointing error over the run"),
    "max_tip_deflection": ("m", "largest tip displacement of either boom"),
    "final_libration_amplitude": ("rad", "largest pointing error over the final window"),
    "t_reached": ("s", "last save time reached by the integration"),
}
SERIES = {
    "pointing_error": ("rad", "pointing error (local-vertical axis tilt)"),
    "pitch": ("rad", "pitch angle from the nominal orientation"),
    "yaw": ("rad", "yaw angle from the nominal orientation"),
    "roll": ("rad", "roll angle from the nominal orientation"),
    "tip_deflection": ("m", "largest tip displacement of either boom"),
}


@dataclasses.dataclass(frozen=True)
class MonteCarloRun:
    """Everything a chunk needs, built once per process from the configuration text."""

    config: object  # flexsat.config.Config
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
    for path, (model, field) in DISPERSIBLE.items():
        obj = {"satellite": cfg.satellite, "orbit": cfg.orbit, "initial": cfg.initial}[model]
        for part in field.split("."):
            obj = getattr(obj, part)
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
    from .config import parse_config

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


def _replace(module, **changes):
    """A copy of an equinox Module with fields changed, through its constructor (so checked)."""
    kwargs = {f.name: getattr(module, f.name) for f in dataclasses.fields(module)}
    kwargs.update(changes)
    return type(module)(**kwargs)


def sample_models(run: MonteCarloRun, values: dict[str, np.ndarray]):
    """The (satellite, orbit, initial) of one sample's dispersed values (path -> value).

    **Raises:** ``ValueError`` (the models' own one-line message) if a value is out of range.
    """
    cfg = run.config
    changes: dict[str, dict] = {"hub": {}, "booms": {}, "orbit": {}, "initial": {}}
    for path, value in values.items():
        model, field = DISPERSIBLE[path]
        key = field.split(".")[0] if model == "satellite" else model
        name = field.split(".")[-1]
        changes[key][name] = value
    sat = cfg.satellite
    if changes["hub"] or changes["booms"]:
        sat = _replace(
            sat,
            hub=_replace(sat.hub, **changes["hub"]) if changes["hub"] else sat.hub,
            booms=_replace(sat.booms, **changes["booms"]) if changes["booms"] else sat.booms,
        )
    orbit = _replace(cfg.orbit, **changes["orbit"]) if changes["orbit"] else cfg.orbit
    ic = _replace(cfg.initial, **changes["initial"]) if changes["initial"] else cfg.initial
    return sat, orbit, ic


def draw_samples(config_toml: str, indices) -> dict[str, np.ndarray]:
    """The dispersed parameter values of samples `indices` (path -> (len, *shape) array)."""
    run = prepare(config_toml)
    return run.settings.draw(run.nominal, indices)


def _pointing_axis(orientation: str):
    c_nom = np.asarray(nominal_dcm(orientation))
    axis = int(np.argmax(np.abs(c_nom[:, 2])))
    return axis, float(np.sign(c_nom[axis, 2]))


def _stack(trees):
    return jax.tree.map(lambda *xs: jnp.asarray(np.stack([np.asarray(x) for x in xs])), *trees)


def _model_axes(shared: tuple[bool, bool]):
    """vmap axes of (satellite, orbit): ``None`` for a model shared by every sample."""
    return tuple(None if s else 0 for s in shared)


@eqx.filter_jit
def _solve_batch(sats, orbits, ics, ts, solver_kw, shared=(False, False), model_tables=None):
    """The compiled chunk, part 1: ``solve`` vmapped over the samples (leading axis).

    `model_tables` (static): the configuration's optional model tables
    (``flexsat.config.present_model_tables``), or ``None``. Their control law and environment
    loads are built inside the program for each sample's own satellite and orbit
    (``flexsat.config.model_tables``), so that a dispersed tip mass or stiffness changes the
    mode shapes the loads use, and a dispersed orbit the orbital rate of the control law.

    `shared` (static): whether the satellite and the orbit are one model for the whole chunk
    (no dispersed parameter changes them) rather than stacked per sample. A shared satellite
    has one set of coefficient matrices, so under vmap the force evaluation's matrix products
    act on the whole chunk at once (matrix-matrix products) instead of one small product per
    sample.
    """

    def one(sat, orbit, ic):
        loads, torque_law = (), None
        if model_tables is not None:
            from .config import model_tables as build

            loads, torque_law = build(model_tables, sat, orbit)
        ys, result, steps = solve(
            sat, orbit, ic, ts, torque_law=torque_law, loads=loads, **dict(solver_kw)
        )
        codes = jnp.stack([result == getattr(diffrax.RESULTS, n) for n in _DIFFRAX_RESULTS])
        code = jnp.where(jnp.any(codes), jnp.argmax(codes), CODE_OTHER)
        return ys, code, steps

    return jax.vmap(one, in_axes=(*_model_axes(shared), 0))(sats, orbits, ics)


@eqx.filter_jit
def _summarise_batch(
    sats, ics, ys, code, ts, series_index, final_mask, threshold, shared_satellite=False
):
    """The compiled chunk, part 2: summaries and coarse series of the saved states.

    (Two programs rather than one: together they compile in well under the time XLA takes for
    the fused program.)
    """
    axis, sign = _pointing_axis(ics.orientation)
    c_nom = jnp.asarray(nominal_dcm(ics.orientation))

    def one(sat, ys, code):
        finite = jnp.all(jnp.isfinite(ys), axis=1)
        code = jnp.where((code == 0) & ~jnp.all(finite), CODE_NONFINITE_STATE, code)
        ys_safe = jnp.where(finite[:, None], ys, ys[0][None])
        coeffs = coefficients(sat)
        big_n = coeffs.n_coordinates
        undeformed = coeffs.roots + coeffs.length * coeffs.axes

        def per_save(y):
            dcm = dcm_from_quat(y[:4])
            row = dcm[axis]
            err = jnp.arctan2(jnp.sqrt(row[0] ** 2 + row[1] ** 2), sign * row[2])
            cs = c_nom.T @ dcm
            yaw = jnp.arcsin(jnp.clip(cs[0, 1], -1.0, 1.0))
            pitch = jnp.arctan2(-cs[0, 2], cs[0, 0])
            roll = jnp.arctan2(-cs[2, 1], cs[1, 1])
            tips = tip_positions(coeffs, y[7 : 7 + big_n]) - undeformed
            defl = jnp.max(jnp.sqrt(jnp.sum(tips**2, axis=-1)))
            return err, pitch, yaw, roll, defl

        err, pitch, yaw, roll, defl = jax.vmap(per_save)(ys_safe)
        nan = jnp.nan
        w = finite.astype(ys.dtype)
        final = jnp.where(final_mask & finite, err, -jnp.inf)
        final_amp = jnp.where(jnp.any(final_mask & finite), jnp.max(final), nan)
        any_finite = jnp.any(finite)

        def masked_max(v):  # NaN when no save was reached
            return jnp.where(any_finite, jnp.max(jnp.where(finite, v, -jnp.inf)), nan)

        summaries = {
            "max_pointing_error": masked_max(err),
            "rms_pointing_error": jnp.sqrt(jnp.sum(w * err**2) / jnp.sum(w)),
            "max_tip_deflection": masked_max(defl),
            "final_libration_amplitude": final_amp,
            "t_reached": masked_max(ts),
            "captured": (code == 0) & (final_amp < threshold),
            "result": code,
        }
        series = {
            name: jnp.where(finite[series_index], v[series_index], nan)
            for name, v in zip(SERIES, (err, pitch, yaw, roll, defl))
        }
        return summaries, series

    return jax.vmap(one, in_axes=(None if shared_satellite else 0, 0, 0))(sats, ys, code)


def _failure_text(code: int, t_reached: float, duration: float) -> str:
    if code == 0:
        return ""
    name = RESULT_CODES.get(code, "other_solver_failure")
    if code == CODE_NONFINITE_STATE:
        text = "the state became non-finite"
    elif name in _REASONS:
        text = _REASONS[name]
    elif name in _DIFFRAX_RESULTS:
        msg = diffrax.RESULTS[getattr(diffrax.RESULTS, name)]
        text = " ".join(msg.split("\n\n")[0].split())
    else:
        text = "the solver stopped"
    if not np.isfinite(t_reached):
        return f"{name}: {text} (stopped before the first save)"
    return f"{name}: {text} (stopped after t = {t_reached:.6g} s of {duration:.6g} s)"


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
    fallback = sample_models(run, {p: run.nominal[p] for p in values})
    for k in range(len(indices)):
        try:
            models.append(sample_models(run, {p: v[k] for p, v in values.items()}))
        except ValueError as err:
            invalid[k] = " ".join(str(err).split())
            models.append(fallback)
    # Pad to the chunk shape with copies of the last sample: one compiled program per run.
    models += [models[-1]] * (settings.chunk_size - len(models))
    sats, orbits, ics = zip(*models)
    # Models no dispersion touches are passed once rather than stacked (see _solve_batch).
    shared = run.shared_models
    sats = fallback[0] if shared[0] else _stack(sats)
    orbits = fallback[1] if shared[1] else _stack(orbits)
    ics = _stack(ics)
    solver_kw = (
        ("rtol", float(cfg.rtol)),
        ("atol", float(cfg.atol)),
        ("solver", cfg.solver),
        ("max_steps", int(cfg.max_steps)),
    )
    ts = jnp.asarray(run.ts)
    from .config import present_model_tables

    # Only the model tables are static: other keys (the seed, the sample count) would compile
    # the program again.
    tables = present_model_tables(cfg.raw) or None
    ys, code, steps = _solve_batch(sats, orbits, ics, ts, solver_kw, shared, tables)
    summaries, series = _summarise_batch(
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
            _failure_text(int(c), float(t), float(run.ts[-1]))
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
    from . import __version__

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
    # programs are cached per process (the jit caches of ``_solve_batch`` and
    # ``_summarise_batch``), so each worker compiles once.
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
    "draw_samples",
    "monte_carlo",
    "open_monte_carlo",
    "prepare",
    "run_chunk",
    "sample_models",
]
