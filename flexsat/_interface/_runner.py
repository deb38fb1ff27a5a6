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
results are written by the caller into the store (``flexsat._interface._store``) chunk by chunk, under the
store's lock (one writer at a time). A run started again on the same store verifies it (each
done chunk's files against the sizes and hashes its marker recorded), recomputes the damaged
chunks and skips the intact ones; ``open_monte_carlo`` (``flexsat report``) refuses a damaged
store in one line rather than read fill values or codec errors.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import time
import tomllib
import warnings
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from . import _store
from .._numerics._parameters import BY_TOML_KEY
from .._numerics._settings import EXPONENTIAL_SOLVERS
from .._physics._checks import require_x64
from .._physics._coefficients import coefficients
from .._physics._observables import observables
from .._studies._montecarlo_kernel import (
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
from .._studies._sampling import DISPERSIBLE, MonteCarloSettings
from .._version import __version__
from ._config import Config, parse_config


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


def _chunk_models(run: MonteCarloRun, values: dict[str, np.ndarray], n: int):
    """The stacked (or shared) models of `n` samples' dispersed `values`, padded to the chunk
    size with copies of the last one (one compiled program per run), and {row: reason} of the
    samples whose values are out of the model's range (integrated at the nominal values)."""
    models, invalid = [], {}
    fallback = dispersed_models(run, {p: run.nominal[p] for p in values})
    for k in range(n):
        try:
            models.append(dispersed_models(run, {p: v[k] for p, v in values.items()}))
        except ValueError as err:
            invalid[k] = " ".join(str(err).split())
            models.append(fallback)
    models += [models[-1]] * (run.settings.chunk_size - len(models))
    sats, orbits, ics = zip(*models)
    # Models no dispersion touches are passed once rather than stacked (see solve_batch).
    shared = run.shared_models
    sats = fallback[0] if shared[0] else stack(sats)
    orbits = fallback[1] if shared[1] else stack(orbits)
    return (sats, orbits, stack(ics)), invalid


# The fixed-step plan's acceptance of its probe sample (the accuracy the solver tests hold the
# default settings to: ``tests/numerics/test_solver_accuracy.py``; tighter for tighter
# tolerances), the factor by which a sample's local errors may exceed the probe's before it is
# integrated again adaptively, and how often the step count is doubled (from a quarter of the
# probe's adaptive steps) before the plan falls back to adaptive steps.
PROBE_ANGLE_TOLERANCE_RAD = 1e-6
PROBE_TIP_TOLERANCE = 0.01
ERROR_RATIO_MARGIN = 2.0
PROBE_DOUBLINGS = 4
REDO_BATCH = 4  # samples per batch of the adaptive re-integration


def probe_tolerances(rtol: float) -> tuple[float, float]:
    """(angle (rad), tip deflection relative to its largest value) within which the probe's
    fixed-step run must reproduce its adaptive run: 1e-6 rad and 1% at the default rtol 1e-8,
    proportionally tighter below it."""
    return min(PROBE_ANGLE_TOLERANCE_RAD, 100 * rtol), min(PROBE_TIP_TOLERANCE, 1e6 * rtol)


@dataclasses.dataclass(frozen=True)
class StepPlan:
    """How a study's samples are stepped (``montecarlo.step``).

    `fixed_steps`: 0 for adaptive steps, else the equal steps of every sample's run;
    `error_ratio_limit`: a sample whose largest local error estimate (relative to the
    tolerance) exceeds this under fixed steps is integrated again with adaptive steps; the
    `probe_*` fields record the probe (the study's first chunk, ``step_plan``) that chose them:
    its median adaptive step count, and over its samples the largest fixed-step local error
    ratio and the largest angle (rad) and relative tip deflection differences from their
    adaptive runs.
    """

    fixed_steps: int = 0
    error_ratio_limit: float = float("inf")
    probe_adaptive_steps: int = 0
    probe_error_ratio: float = float("nan")
    probe_angle_difference_rad: float = float("nan")
    probe_tip_difference: float = float("nan")
    note: str = ""

    def as_attrs(self) -> dict:
        """As store attributes (JSON: non-finite numbers as None)."""
        out = {}
        for k, v in dataclasses.asdict(self).items():
            finite = not isinstance(v, float) or math.isfinite(v)
            out[f"step_plan_{k}"] = v if finite else None
        return out

    @classmethod
    def from_attrs(cls, attrs: dict) -> StepPlan | None:
        fields = {f.name for f in dataclasses.fields(cls)}
        found = {k[len("step_plan_") :]: v for k, v in attrs.items() if k.startswith("step_plan_")}
        if set(found) != fields:
            return None
        defaults = cls()
        return cls(**{k: getattr(defaults, k) if v is None else v for k, v in found.items()})


def _rung(steps: int) -> int:
    """The smallest step count >= `steps` on a ladder of ratio 2^(1/4) (multiples of 8): the
    step count is a static argument of the compiled chunk, so studies that differ only a
    little (another seed) share one compilation."""
    k = max(0, math.ceil(4 * math.log2(max(steps, 1) / 64)))
    return int(8 * math.ceil(64 * 2 ** (k / 4) / 8))


def _step_mode(run: MonteCarloRun) -> str:
    mode, solver = run.settings.step, run.config.settings.solver
    if mode == "auto":
        return "fixed" if solver in EXPONENTIAL_SOLVERS else "adaptive"
    if mode == "fixed" and solver not in EXPONENTIAL_SOLVERS:
        raise ValueError(
            f"montecarlo.step = 'fixed': fixed steps need simulation.solver = 'exprk4' (got "
            f"{solver!r}); use step = 'adaptive' or 'auto'"
        )
    return mode


def _angles_and_tips(run: MonteCarloRun, sat, ys):
    obs = observables(coefficients(sat), jnp.asarray(ys), run.config.initial.orientation)
    angles = np.stack([np.asarray(obs[k]) for k in ("pitch", "yaw", "roll")], axis=1)
    return angles, np.asarray(obs["tip_deflection"])


def _solve_chunk(run: MonteCarloRun, models, fixed_steps: int = 0, solver: str | None = None):
    """``solve_batch`` of a chunk's (stacked or shared) `models` with the study's settings,
    `fixed_steps` equal steps (0: adaptive) and optionally another `solver`."""
    cfg = run.config
    settings = cfg.settings.replace(fixed_steps=fixed_steps, solver=solver)
    return solve_batch(
        *models, jnp.asarray(run.ts), settings, run.shared_models, cfg.torque_law, cfg.loads
    )


def _take(tree, rows, stacked: bool):
    """Rows `rows` of a stacked model (a shared one as it is)."""
    return jax.tree.map(lambda x: x[rows], tree) if stacked else tree


def _adaptive_rows(run: MonteCarloRun, models, rows):
    """`rows` of a chunk integrated with adaptive steps, in batches of ``REDO_BATCH`` (a second,
    smaller compiled program: a batch costs as much as its slowest sample times its width)."""
    shared = run.shared_models
    sats, orbits, ics = models
    width = min(REDO_BATCH, run.settings.chunk_size)
    out = []
    for k in range(0, len(rows), width):
        group = list(rows[k : k + width])
        group += [group[-1]] * (width - len(group))
        idx = np.asarray(group)
        group_models = (
            _take(sats, idx, not shared[0]),
            _take(orbits, idx, not shared[1]),
            _take(ics, idx, True),
        )
        res = _solve_chunk(run, group_models)
        out.append([np.asarray(r)[: min(width, len(rows) - k)] for r in res])
    return [np.concatenate(parts) for parts in zip(*out)]


@functools.lru_cache(maxsize=8)
def step_plan(config_toml: str) -> StepPlan:
    """The study's ``StepPlan``: adaptive, or fixed steps chosen from a probe (cached per
    process).

    The probe is the study's first chunk (its samples whose draws are in range), integrated by
    the study's own compiled program: first with adaptive steps at the ``[simulation]``
    tolerance, a quarter of whose median step count (rounded up: ``_rung``) is the first guess
    N; then with N equal steps. The plan takes N when every probe sample's fixed-step run
    agrees with its adaptive run within ``probe_tolerances`` in pitch, yaw and roll and in the
    tip deflections, and doubles N otherwise (``PROBE_DOUBLINGS`` times, and never beyond the
    median adaptive step count; then it falls back to adaptive steps). Every sample's local
    error estimate is then compared with the largest of the probe's (``ERROR_RATIO_MARGIN``): a
    sample that is harder to integrate than every probe sample is integrated again adaptively,
    so no sample's accuracy rests on the probe alone.
    """
    run = prepare(config_toml)
    if _step_mode(run) == "adaptive":
        return StepPlan()
    cfg, shared = run.config, run.shared_models
    n, _, models, invalid = _chunk_inputs(run, 0)
    sats = models[0]
    ys_a, code_a, steps_a, _ = (np.asarray(r) for r in _solve_chunk(run, models))
    rows = [k for k in range(n) if k not in invalid and code_a[k] == 0]
    if not rows:
        return StepPlan(note="no sample of the first chunk ran adaptively: adaptive steps")
    references = [_angles_and_tips(run, _take(sats, k, not shared[0]), ys_a[k]) for k in rows]
    median_steps = int(np.median(steps_a[rows]))
    angle_tol, tip_tol = probe_tolerances(cfg.settings.rtol)
    n_steps = _rung(median_steps // 4)
    for _ in range(PROBE_DOUBLINGS + 1):
        if n_steps > median_steps:
            break  # more steps than the adaptive controller takes: no gain left
        ys_f, code_f, _, ratio_f = (np.asarray(r) for r in _solve_chunk(run, models, n_steps))
        angle_diff = tip_diff = 0.0
        ok = bool(np.all(code_f[rows] == 0))
        for k, (ref_angles, ref_tips) in zip(rows, references):
            if not ok:
                break
            angles, tips = _angles_and_tips(run, _take(sats, k, not shared[0]), ys_f[k])
            d = angles - ref_angles
            angle_diff = max(angle_diff, float(np.max(np.abs(np.arctan2(np.sin(d), np.cos(d))))))
            scale = max(float(np.max(np.abs(ref_tips))), 1e-300)
            tip_diff = max(tip_diff, float(np.max(np.abs(tips - ref_tips))) / scale)
            ok = angle_diff <= angle_tol and tip_diff <= tip_tol
        if ok:
            ratio = float(np.max(ratio_f[rows]))
            return StepPlan(
                fixed_steps=n_steps,
                error_ratio_limit=ERROR_RATIO_MARGIN * max(ratio, 1.0),
                probe_adaptive_steps=median_steps,
                probe_error_ratio=ratio,
                probe_angle_difference_rad=angle_diff,
                probe_tip_difference=tip_diff,
            )
        n_steps *= 2
    note = (
        "fixed steps fewer than the adaptive ones did not reproduce the first chunk's adaptive "
        "runs: adaptive steps"
    )
    # Where the booms stay excited, the explicit reference may take fewer steps: measure it on
    # the same chunk and say so.
    _, code_d, steps_d, _ = (np.asarray(r) for r in _solve_chunk(run, models, solver="dopri8"))
    done = [k for k in rows if code_d[k] == 0]
    if done:
        median_d = int(np.median(steps_d[done]))
        note += f" ({median_steps} per run; solver = 'dopri8' takes {median_d})"
        if 2 * median_d < median_steps:
            warnings.warn(
                f"this study's runs take a median {median_steps} steps with solver = "
                f"'{cfg.settings.solver}' and {median_d} with solver = 'dopri8' (its booms stay "
                "excited): set simulation.solver = 'dopri8' for this study",
                stacklevel=2,
            )
    return StepPlan(probe_adaptive_steps=median_steps, note=note)


def run_chunk(config_toml: str, chunk: int, plan: StepPlan | None = None) -> dict[str, np.ndarray]:
    """Compute one chunk (in any process): name -> array over its samples (rows start:stop).

    `plan`: the study's ``StepPlan`` (default ``step_plan(config_toml)``, computed once per
    process). Requires 64-bit JAX (``jax_enable_x64``); see ``monte_carlo``.
    """
    run = prepare(config_toml)
    plan = step_plan(config_toml) if plan is None else plan
    return _compute_chunk(run, plan, _chunk_inputs(run, chunk))


def _chunk_inputs(run: MonteCarloRun, chunk: int):
    """The host-side work of a chunk: its drawn values and stacked models (see ``_chunk_models``)."""
    start, stop = run.chunk_range(chunk)
    n = stop - start
    values = run.settings.draw(run.nominal, np.arange(start, stop))
    return n, values, *_chunk_models(run, values, n)


def _compute_chunk(run: MonteCarloRun, plan: StepPlan, inputs) -> dict[str, np.ndarray]:
    n, values, models, invalid = inputs
    sats, _, ics = models
    settings, ts, shared = run.settings, jnp.asarray(run.ts), run.shared_models
    ys, code, steps, ratio = _solve_chunk(run, models, plan.fixed_steps)
    if plan.fixed_steps:
        # Samples harder to integrate than the probe (or failed under fixed steps): again,
        # with adaptive steps.
        redo = np.array(~(ratio <= plan.error_ratio_limit) | (code != 0))
        redo[n:] = False
        redo[list(invalid)] = False
        rows = np.flatnonzero(redo)
        if len(rows):
            ys_a, code_a, steps_a, _ = _adaptive_rows(run, models, rows)
            ys = jnp.asarray(ys).at[rows].set(ys_a)
            code = jnp.asarray(code).at[rows].set(code_a)
            steps = jnp.asarray(steps).at[rows].set(steps_a)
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
    # The coarse series, when the study keeps any (``series_saves = 0``: summaries only).
    for name, v in series.items() if len(run.series_index) else ():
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


_START_OVER = "start over with `flexsat montecarlo CONFIG --out STORE --overwrite`"


def _check_store(
    path: Path, config_toml: str, overwrite: bool, lock: _store.WriterLock
) -> dict | None:
    """Check (or, with `overwrite`, remove) an existing store at `path`, taking its writer's
    `lock`; its attributes when it holds this run (to resume), None when a new store is to be
    created (then `lock` holds the creation lock).

    **Raises:** ``ValueError`` for a store of another run, of an older format or with damaged
    root metadata, a path that is not a store, or a store in use by another process;
    ``FileNotFoundError`` for a missing output folder.
    """
    fingerprint = _fingerprint(config_toml)
    if path.exists() and overwrite:
        if not _store.is_store(path):
            raise ValueError(
                f"{path}: exists and is not a flexsat Monte Carlo store; not removing it"
            )
        lock.hold_store()
        lock.hold_creation()
        import shutil

        shutil.rmtree(path)
    if not path.exists():
        if not path.parent.is_dir():
            raise FileNotFoundError(f"output folder not found: {path.parent} (for {path})")
        lock.hold_creation()
        if not path.exists():
            return None
        # Another process created it while this one waited for the creation lock.
    if not _store.is_store(path):
        raise ValueError(f"{path}: exists and is not a flexsat Monte Carlo store")
    lock.hold_store()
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


def _dask_task(config_toml: str, chunk: int, plan: StepPlan):
    # Dask workers are separate processes: they must enable float64 themselves. The compiled
    # programs are cached per process (the jit caches of ``solve_batch`` and
    # ``summarise_batch``), so each worker compiles once.
    jax.config.update("jax_enable_x64", True)
    return chunk, run_chunk(config_toml, chunk, plan)


def _dask_plan(config_toml: str) -> StepPlan:
    jax.config.update("jax_enable_x64", True)
    return step_plan(config_toml)


def _run_dask(client, path, run, config_toml, plan, todo, on_done: Callable) -> None:
    from distributed import as_completed

    n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
    window = 2 * n_workers  # bound the results in flight (memory flat in the sample count)
    pending = list(todo)
    prefix = f"flexsat-mc-{_fingerprint(config_toml)[:12]}-{time.time_ns()}"

    def submit(chunk):
        return client.submit(
            _dask_task, config_toml, chunk, plan, key=f"{prefix}-{chunk}", pure=False
        )

    futures = as_completed([submit(pending.pop(0)) for _ in range(min(window, len(pending)))])
    for fut in futures:
        chunk, data = fut.result()
        fut.release()
        _save(path, run, chunk, data)
        on_done(chunk, data)
        if pending:
            futures.add(submit(pending.pop(0)))


def _run_local(path: Path, run: MonteCarloRun, plan: StepPlan, todo, on_done: Callable) -> None:
    """The chunks `todo` in this process, as a pipeline: while one chunk is integrated (XLA
    runs without the GIL), a helper thread builds the next chunk's models and another writes
    the finished one to the store. Whatever happens (an error, Ctrl-C), every chunk computed
    is written and marked before this returns or raises."""
    from concurrent.futures import ThreadPoolExecutor

    def save(chunk, data):
        _save(path, run, chunk, data)
        on_done(chunk, data)

    with (
        ThreadPoolExecutor(1, thread_name_prefix="flexsat-mc-inputs") as inputs_pool,
        ThreadPoolExecutor(1, thread_name_prefix="flexsat-mc-store") as store_pool,
    ):
        writes = []
        try:
            upcoming = inputs_pool.submit(_chunk_inputs, run, todo[0]) if todo else None
            for i, chunk in enumerate(todo):
                inputs = upcoming.result()
                if i + 1 < len(todo):
                    upcoming = inputs_pool.submit(_chunk_inputs, run, todo[i + 1])
                data = _compute_chunk(run, plan, inputs)
                writes.append(store_pool.submit(save, chunk, data))
                # At most one write in flight: a failing store stops the run at once.
                while len(writes) > 1:
                    writes.pop(0).result()
        finally:
            for w in writes:
                w.result()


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
    - `store`: the store's directory (created; if it holds this same run, the run resumes: the
      store is verified first, a damaged chunk is recomputed and lost array metadata rebuilt,
      with a warning, and only the chunks not yet marked done are computed). The run holds
      the store's lock throughout: a second run on the same store fails at once.
    - `scheduler`: address of a Dask distributed scheduler (``tcp://host:8786``), or
    - `client`: a ``distributed.Client`` to use, or
    - `workers`: run on a local pool of this many worker processes (a Dask ``LocalCluster``);
      none of the three: run in this process.
    - `progress`: show a progress bar (samples done, rate, ETA).
    - `overwrite`: discard an existing store of this path first.

    **Returns:** the store as an ``xarray.Dataset`` (``open_monte_carlo``).

    **Raises:** ``ValueError`` for an invalid configuration, a store of another run (or of an
    older format), a store in use by another process, a store damaged beyond repair (its root
    metadata), or 32-bit JAX in this process (in-process runs need
    ``jax.config.update("jax_enable_x64", True)``).
    """
    local = scheduler is None and client is None and workers is None
    if local:  # the workers of a cluster enable 64-bit JAX themselves
        require_x64("monte_carlo")
    config_toml = config if isinstance(config, str) else config.to_toml()
    run = prepare(config_toml)
    path = Path(store)
    from tqdm.auto import tqdm

    def execute(cl, attrs, lock) -> None:
        plan = None if attrs is None else StepPlan.from_attrs(attrs)
        if plan is None:
            if progress and _step_mode(run) == "fixed":
                tqdm.write("monte carlo: choosing the fixed step from the first chunk ...")
            if cl is None:
                plan = step_plan(config_toml)
            else:
                plan = cl.submit(_dask_plan, config_toml, pure=False).result()
            if progress and plan.note:
                tqdm.write(f"monte carlo: {plan.note}")
            if progress and plan.fixed_steps:
                tqdm.write(
                    f"monte carlo: {plan.fixed_steps} fixed steps per run (first chunk: median "
                    f"{plan.probe_adaptive_steps} adaptive steps, differences "
                    f"{plan.probe_angle_difference_rad:.1e} rad, "
                    f"{100 * plan.probe_tip_difference:.2g}% of the tip deflection)"
                )
        if attrs is None:
            _create_store(path, run, config_toml, plan, lock)
        done = _store.done_chunks(path)
        todo = [c for c in range(run.n_chunks) if c not in done]
        already = sum(run.chunk_range(c)[1] - run.chunk_range(c)[0] for c in done)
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
            if cl is None:
                _run_local(path, run, plan, todo, on_done)
            else:
                _run_dask(cl, path, run, config_toml, plan, todo, on_done)
        finally:
            bar.close()

    # One writer at a time, for the whole run; the Dask paths write from this process too
    # (workers only compute), so this lock covers them.
    with _store.WriterLock(path) as lock:
        attrs = _check_store(path, config_toml, overwrite, lock)
        if attrs is not None:
            _repair(path, run)
        if local:
            execute(None, attrs, lock)
        elif client is not None:
            execute(client, attrs, lock)
        elif scheduler is not None:
            from distributed import Client

            with Client(scheduler) as cl:
                execute(cl, attrs, lock)
        else:
            from distributed import Client, LocalCluster

            with (
                LocalCluster(
                    n_workers=int(workers), threads_per_worker=1, processes=True
                ) as cluster,
                Client(cluster) as cl,
            ):
                execute(cl, attrs, lock)
    return open_monte_carlo(path)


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
    recorded (``flexsat._interface._store``).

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
        raise ValueError(f"store {path}: cannot be read ({_one_line(err)})") from None
    except Exception as err:  # noqa: BLE001  (zarr, numcodecs, xarray: any error is one line)
        raise ValueError(f"store {path}: cannot be read ({_one_line(err)})") from None
    ds.attrs["chunks_done"] = n_done
    ds.attrs["complete"] = int(n_done == int(ds.attrs["n_chunks"]))
    return ds


def _one_line(err: BaseException) -> str:
    return f"{type(err).__name__}: {' '.join(str(err).split())}"


__all__ = [
    "RESULT_CODES",
    "MonteCarloRun",
    "dispersed_models",
    "draw_samples",
    "monte_carlo",
    "open_monte_carlo",
    "prepare",
    "run_chunk",
    "step_plan",
    "StepPlan",
]
