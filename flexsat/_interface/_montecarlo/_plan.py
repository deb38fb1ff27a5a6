"""How a study's samples are stepped (``montecarlo.step``): the ``StepPlan``, the probe that
chooses it (``step_plan``: fixed steps checked against adaptive ones on the first chunk), and
``run_chunk``, a chunk computed under the study's plan in any process.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import jax.numpy as jnp
import numpy as np

from ..._numerics._settings import EXPONENTIAL_SOLVERS
from ..._physics._coefficients import coefficients
from ..._physics._observables import observables
from ._build import MonteCarloRun, prepare
from ._chunks import _chunk_inputs, _compute_chunk, _solve_chunk, _take

# The fixed-step plan's acceptance of its probe sample (the accuracy the solver tests hold the
# default settings to: ``tests/numerics/test_solver_accuracy.py``; tighter for tighter
# tolerances), the factor by which a sample's local errors may exceed the probe's before it is
# integrated again adaptively, and how often the step count is doubled (from a quarter of the
# probe's adaptive steps) before the plan falls back to adaptive steps.
PROBE_ANGLE_TOLERANCE_RAD = 1e-6
PROBE_TIP_TOLERANCE = 0.01
ERROR_RATIO_MARGIN = 2.0
PROBE_DOUBLINGS = 4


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
        return StepPlan(
            note="step plan: adaptive steps (no sample of the first chunk ran adaptively, to "
            "check fixed steps against)"
        )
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
        f"step plan: adaptive steps, a median {median_steps} per run (fixed steps at fewer did "
        "not reproduce the first chunk to tolerance)"
    )
    # Where the booms stay excited, the explicit reference may take fewer steps: measure it on
    # the same chunk and say so.
    _, code_d, steps_d, _ = (np.asarray(r) for r in _solve_chunk(run, models, solver="dopri8"))
    done = [k for k in rows if code_d[k] == 0]
    if done:
        median_d = int(np.median(steps_d[done]))
        note += f"; solver = 'dopri8' would take {median_d}"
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


__all__ = ["StepPlan", "probe_tolerances", "run_chunk", "step_plan"]
