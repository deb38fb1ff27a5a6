"""The compiled Monte Carlo chunk: ``solve`` vmapped over the samples of a chunk, and the
summaries and coarse series of each sample computed inside the program.

A chunk is a batch of samples of one study: their satellites, orbits and initial conditions
stacked along a leading axis (a model that no dispersion touches is passed once, shared by the
chunk, so that the force evaluation's matrix products act on the whole chunk at once). The
configured loads and control law are the same Modules for every sample: they read the mode
shapes, stiffness and orbital rate from each sample's own coefficients and orbit. Each sample
gives:

- summaries: `max_pointing_error`, `rms_pointing_error` (rad; ``_observables.pointing_error``),
  `max_tip_deflection` (m, the largest tip displacement of either boom over the run: the
  largest ``_observables.max_tip_deflection_norm``),
  `final_libration_amplitude` (rad, the largest pointing error over the final window of the
  run), `captured` (the run succeeded and the final libration amplitude is below the capture
  threshold; otherwise the satellite tumbled), `num_steps`, `t_reached` (s, the last save
  reached);
- `result` (``RESULT_CODES``; 0 success) and a failure text;
- optionally a coarse time series (`pointing_error`, `pitch`, `yaw`, `roll`,
  `max_tip_deflection_norm`) on a subset of the save times. `max_tip_deflection_norm` (m, the
  larger of the two booms' tip displacements at each save) was called `tip_deflection`, the
  name the results file gives the (time, boom, 3) deflection vectors; for one release the
  series is also written under that old name (``DEPRECATED_SERIES``), which will then go.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics._settings import SolverSettings
from .._numerics._simulate import solve_with_error_ratio
from .._physics._coefficients import coefficients
from .._physics._observables import max_tip_deflection_norm, state_observables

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
    "max_tip_deflection_norm": ("m", "largest tip displacement of either boom"),
    # The series' old name, written for one release (``DEPRECATED_SERIES``).
    "tip_deflection": (
        "m",
        "deprecated: the same as max_tip_deflection_norm (largest tip displacement of either "
        "boom); will be removed",
    ),
}
# Old series name -> its new name: each old one is written too, a copy, for one release.
DEPRECATED_SERIES = {"tip_deflection": "max_tip_deflection_norm"}


def stack(trees):
    return jax.tree.map(lambda *xs: jnp.asarray(np.stack([np.asarray(x) for x in xs])), *trees)


def _model_axes(shared: tuple[bool, bool]):
    """vmap axes of (satellite, orbit): ``None`` for a model shared by every sample."""
    return tuple(None if s else 0 for s in shared)


@eqx.filter_jit
def solve_batch(sats, orbits, ics, ts, settings: SolverSettings, shared, torque_law=None, loads=()):
    """The compiled chunk, part 1: ``solve`` vmapped over the samples (leading axis).

    `shared` (static): whether the satellite and the orbit are one model for the whole chunk
    (no dispersed parameter changes them) rather than stacked per sample. A shared satellite
    has one set of coefficient matrices, so under vmap the force evaluation's matrix products
    act on the whole chunk at once (matrix-matrix products) instead of one small product per
    sample. `torque_law` and `loads` are shared by every sample (they read each sample's own
    coefficients and orbit).

    **Returns:** `(ys, code, num_steps, error_ratio)` per sample: saved states, result code
    (``RESULT_CODES``), steps taken, and the largest local error estimate relative to the
    tolerance (``ExpRK4``; NaN for the other solvers).
    """

    def one(sat, orbit, ic):
        ys, result, steps, ratio = solve_with_error_ratio(
            sat, orbit, ic, ts, settings, torque_law, loads, per_sample=not all(shared)
        )
        codes = jnp.stack([result == getattr(diffrax.RESULTS, n) for n in _DIFFRAX_RESULTS])
        code = jnp.where(jnp.any(codes), jnp.argmax(codes), CODE_OTHER)
        return ys, code, steps, ratio

    return jax.vmap(one, in_axes=(*_model_axes(shared), 0))(sats, orbits, ics)


@eqx.filter_jit
def summarise_batch(
    sats, ics, ys, code, ts, series_index, final_mask, threshold, shared_satellite=False
):
    """The compiled chunk, part 2: summaries and coarse series of the saved states.

    (Two programs rather than one: together they compile in well under the time XLA takes for
    the fused program.)
    """
    orientation = ics.orientation

    def one(sat, ys, code):
        finite = jnp.all(jnp.isfinite(ys), axis=1)
        code = jnp.where((code == 0) & ~jnp.all(finite), CODE_NONFINITE_STATE, code)
        ys_safe = jnp.where(finite[:, None], ys, ys[0][None])
        coeffs = coefficients(sat)

        def per_save(y):
            obs = state_observables(coeffs, y, orientation)
            defl = max_tip_deflection_norm(obs["tip_deflection"])
            return obs["pointing_error"], obs["pitch"], obs["yaw"], obs["roll"], defl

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
        values = {
            "pointing_error": err,
            "pitch": pitch,
            "yaw": yaw,
            "roll": roll,
            "max_tip_deflection_norm": defl,
        }
        values.update({old: values[new] for old, new in DEPRECATED_SERIES.items()})
        series = {
            name: jnp.where(finite[series_index], values[name][series_index], nan)
            for name in SERIES
        }
        return summaries, series

    return jax.vmap(one, in_axes=(None if shared_satellite else 0, 0, 0))(sats, ys, code)


def failure_text(code: int, t_reached: float, duration: float) -> str:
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
