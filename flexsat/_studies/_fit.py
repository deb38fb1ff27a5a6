"""Identification: fit model parameters to observed time series by weighted least squares.

The misfit is

    L(p) = 1/2 sum_i r_i(p)^2 / m,    r_i = (y_model(t_i; p) - y_obs,i) / sigma_i,

over the m observed samples (any subset of ``pitch``, ``yaw``, ``roll``, ``omega``,
``tip_deflection``, ``modal_q``, ``modal_qdot`` at irregular times, NaN = missing). The model
values come from one ``flexsat.solve`` over the record, so the gradient runs through the whole
diffrax solve: checkpointed reverse mode (``RecursiveCheckpointAdjoint``) by default, whose cost
is a few forward solves whatever the number of parameters. With very few parameters and many
saves, forward mode (``diffrax.ForwardMode``) is cheaper for Jacobians, and it is what the
Gauss-Newton covariance uses; ``BacksolveAdjoint`` saves memory on very long records but its
gradients are only as accurate as the backward solve.

Parameters (``flexsat._numerics._parameters``) are optimized in an unconstrained space: positive ones in
log space, bounded ones through a logistic map between their bounds. Optimizers: L-BFGS
(``optax.lbfgs``, zoom line search) and Adam (``optax.adam``). Long records, whose single-shot
loss is rough in the frequency-like parameters (a wrong EJ puts the boom oscillation out of phase
after a few cycles), are fitted in a staged time window: the fit over the first fraction of the
record starts the fit over a longer one, up to the whole record.

At the estimate, the Gauss-Newton covariance is C = s^2 (J^T J)^-1 with J = dr/dp the Jacobian of
the weighted residuals in the physical parameters and s^2 = sum r^2 / (m - P) (or 1 with
``absolute_sigma=True``: the sigmas are the true noise levels).
"""

from __future__ import annotations

import dataclasses
import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics._inputs import check_model
from .._numerics._parameters import (
    Parameter,
    Transform,
    get_vector,
    labels,
    make_transform,
    model_tuple,
    parse_parameters,
    set_vector,
    unit_of,
)
from .._numerics._settings import SolverSettings, resolve_settings
from .._numerics._simulate import solve
from .._physics._checks import require_x64
from .._physics._coefficients import coefficients
from .._physics._observables import OBSERVABLES, observables
from ._optim import init_state, optimizer_by_name, optimizer_step
from .._numerics._progress import reporter

_ANGLES = ("pitch", "yaw", "roll")


class Observations(eqx.Module):
    """Observed time series on one strictly increasing time axis.

    `times` (T,) (s, from the initial conditions' epoch, >= 0); `values` {name: (T, ...)} with
    missing samples set to 0; `weights` {name: (T, ...)} = 1 / sigma, 0 where missing.
    """

    times: jax.Array
    values: dict
    weights: dict

    @property
    def variables(self) -> list[str]:
        return sorted(self.values)

    @property
    def n_data(self) -> int:
        return int(sum(np.count_nonzero(np.asarray(w)) for w in self.weights.values()))


def _expected_shape(name: str, n_coordinates: int | None):
    if name in _ANGLES:
        return ()
    if name == "omega":
        return (3,)
    if name == "tip_deflection":
        return (2, 3)
    return None if n_coordinates is None else (n_coordinates,)


def observations(times, data: dict, sigma=None, *, n_coordinates: int | None = None):
    """Build ``Observations`` from arrays.

    **Arguments:**

    - `times`: (T,) sample times (s), strictly increasing, >= 0.
    - `data`: {name: array (T, ...)}, names from ``OBSERVABLES``; NaN marks a missing sample.
      Unknown names are ignored only if they are not observables of the model at all (e.g. a
      results file's ``jacobi``); a variable with no finite sample is dropped.
    - `sigma`: the noise standard deviation, a number for all variables or {name: number};
      default: the RMS of the data of each group (angles together, rates, deflections, modal
      coordinates), so each group weighs about equally.
    - `n_coordinates`: 4n of the model, to check the shape of ``modal_q`` / ``modal_qdot``.

    **Raises:** ``ValueError`` (one line) for non-increasing or negative times, a variable of
    the wrong shape, or no usable variable.
    """
    t = np.asarray(times, float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"data.time must be a 1-D array of sample times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("data.time has non-finite entries")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(
            f"data.time must be strictly increasing: time[{i + 1}] = {t[i + 1]:g} s follows "
            f"time[{i}] = {t[i]:g} s"
        )
    if t[0] < 0:
        raise ValueError(f"data.time[0] = {t[0]:g} s: times must be >= 0 (from the initial epoch)")
    values, present = {}, {}
    for name, v in data.items():
        if name not in OBSERVABLES:
            continue
        a = np.asarray(v, float)
        shape = _expected_shape(name, n_coordinates)
        if a.shape[:1] != t.shape or (shape is not None and a.shape[1:] != shape):
            want = (t.size, *(shape if shape is not None else ("4n",)))
            raise ValueError(f"data.{name} has shape {a.shape}, expected {want}")
        finite = np.isfinite(a)
        if not finite.any():
            continue
        values[name], present[name] = np.where(finite, a, 0.0), finite
    if not values:
        raise ValueError(
            "data: no usable variables (need at least one of "
            f"{', '.join(OBSERVABLES)} with finite samples)"
        )
    sig = _default_sigma(values, present) if sigma is None else {}
    if sigma is not None:
        for name in values:
            s = sigma.get(name) if isinstance(sigma, dict) else sigma
            if s is None:
                s = _default_sigma(values, present)[name]
            if not (np.all(np.isfinite(s)) and np.all(np.asarray(s) > 0)):
                raise ValueError(f"sigma.{name} = {s!r}: must be > 0")
            sig[name] = s
    weights = {n: jnp.asarray(present[n] / np.asarray(sig[n], float)) for n in values}
    return Observations(jnp.asarray(t), {n: jnp.asarray(v) for n, v in values.items()}, weights)


def _default_sigma(values, present):
    groups = {"angles": _ANGLES, "omega": ("omega",), "tip": ("tip_deflection",)}
    out = {}
    for name in values:
        group = next((g for g in groups.values() if name in g), (name,))
        members = [m for m in group if m in values]
        sq = np.concatenate([values[m][present[m]].ravel() ** 2 for m in members])
        rms = float(np.sqrt(sq.mean())) if sq.size else 0.0
        out[name] = rms if rms > 0 else 1.0
    return out


def observations_from_dataset(ds, variables=None, sigma=None, *, n_coordinates=None):
    """``Observations`` from a results dataset (``flexsat.io`` layout; variables may be missing).

    `variables`: names to use (default: every observable in the dataset).

    **Raises:** ``ValueError`` if a requested variable is not an observable or not in the
    dataset, or as ``observations``.
    """
    if "time" not in ds.coords and "time" not in ds:
        raise ValueError("data: no time coordinate")
    names = [v for v in OBSERVABLES if v in ds] if variables is None else list(variables)
    for v in names:
        if v not in OBSERVABLES:
            raise ValueError(f"data: {v!r} is not an observable ({', '.join(OBSERVABLES)})")
        if v not in ds:
            raise ValueError(f"data: variable {v!r} is not in the data file")
    data = {v: np.asarray(ds[v], float) for v in names}
    return observations(np.asarray(ds["time"], float), data, sigma, n_coordinates=n_coordinates)


def predicted_observables(model, times, settings: SolverSettings | None = None) -> dict:
    """The ``OBSERVABLES`` of a model ``(sat, orbit, ic)`` at `times` (s): the curves a fit is
    judged by (``flexsat.plots.plot_fit``)."""
    sat, orbit, ic = model
    settings = resolve_settings(settings, default=FIT_SETTINGS)
    ys, _, _ = solve(sat, orbit, ic, jnp.asarray(times, float), settings=settings)
    return observables(coefficients(sat), ys, ic.orientation)


# The solver settings of a fit unless given (a smaller step budget than ``simulate``'s: a fit
# runs the same integration many times).
FIT_SETTINGS = SolverSettings(max_steps=200_000)


def _residuals(
    theta, model, params, obs: Observations, t_end, settings: SolverSettings, adjoint=None
):
    sat, orbit, ic = set_vector(model, params, theta)
    ts = jnp.minimum(obs.times, t_end)
    ys, result, _ = solve(
        sat,
        orbit,
        ic,
        ts,
        settings=settings,
        adjoint=adjoint,
    )
    pred = observables(coefficients(sat), ys, ic.orientation)
    r = residuals_of_observables(pred, obs, t_end)
    ok = result == diffrax.RESULTS.successful
    return jnp.where(ok, r, jnp.inf)


def residuals_of_observables(pred: dict, obs: Observations, t_end):
    """The weighted residuals (dimensionless, flat) of predicted observables `pred` (as
    ``observables`` gives them at ``obs.times``) against `obs`, zero after `t_end` (s)."""
    inwin = obs.times <= t_end
    parts = []
    for name in sorted(obs.values):
        w = obs.weights[name] * inwin.reshape((-1,) + (1,) * (obs.values[name].ndim - 1))
        parts.append(jnp.ravel((pred[name] - obs.values[name]) * w))
    return jnp.concatenate(parts)


def _loss_z(z, transform: Transform, model, params, obs, t_end, settings):
    r = _residuals(transform.to_physical(z), model, params, obs, t_end, settings)
    return loss_of_residuals(r, obs, t_end)


def loss_of_residuals(r, obs: Observations, t_end):
    """The misfit L = sum(r^2) / (2 m) of residuals `r` (``residuals_of_observables``), m the
    number of weighted data up to `t_end` (s)."""
    m = jnp.maximum(
        jnp.sum(
            jnp.concatenate(
                [
                    jnp.ravel(w * (obs.times <= t_end).reshape((-1,) + (1,) * (w.ndim - 1)))
                    for w in obs.weights.values()
                ]
            )
            > 0
        ),
        1,
    )
    return 0.5 * jnp.sum(r**2) / m


def misfit(
    sat,
    orbit,
    ic,
    obs: Observations,
    params,
    *,
    t_end=None,
    settings: SolverSettings | None = None,
    rtol=None,
    atol=None,
    solver=None,
    max_steps=None,
):
    """The fit objective L (dimensionless) at the model's current parameter values.

    Differentiable in every array of ``sat``, ``orbit``, ``ic`` (the gradient of L with respect
    to the fitted parameters is what ``fit`` descends). `params` as in ``fit`` (only used to
    check names); `t_end`: the end of the time window (s; default the whole record);
    `settings` (default ``FIT_SETTINGS``): the solver, the way to pass its settings; `rtol`,
    `atol`, `solver`, `max_steps` are shorthand overriding its fields (``resolve_settings``).
    """
    require_x64("misfit")
    settings = resolve_settings(
        settings, default=FIT_SETTINGS, rtol=rtol, atol=atol, solver=solver, max_steps=max_steps
    )
    model = model_tuple(sat, orbit, ic)
    prm = parse_parameters(params, model)
    t_end = obs.times[-1] if t_end is None else t_end
    theta = get_vector(model, prm)
    ident = Transform(
        jnp.zeros(theta.shape, bool),
        jnp.zeros(theta.shape),
        jnp.ones(theta.shape),
        jnp.zeros(theta.shape, bool),
    )
    return _loss_z(theta, ident, model, prm, obs, t_end, settings)


@eqx.filter_jit
def _step(opt, z, state, transform, model, params, obs, t_end, settings, is_lbfgs):
    def f(zz):
        return _loss_z(zz, transform, model, params, obs, t_end, settings)

    return optimizer_step(opt, z, state, f, is_lbfgs)


@eqx.filter_jit
def _jacobian(theta, model, params, obs, t_end, settings):
    def r(th):
        return _residuals(th, model, params, obs, t_end, settings, adjoint=diffrax.ForwardMode())

    return r(theta), jax.jacfwd(r)(theta)


@dataclasses.dataclass(frozen=True)
class FitResult:
    """The outcome of ``fit``.

    **Fields:** `labels` (parameter names, one per entry), `estimate`, `initial`,
    `standard_error` (Gauss-Newton), `covariance` (P, P), `loss_history` (the misfit at every
    iteration, all stages), `stage_ends` (window end of each stage, s), `converged` (the final
    stage met its tolerance before `max_steps`), `message`, `iterations`, `initial_loss`,
    `final_loss` (misfit over the whole record), `n_data`, `model` ((sat, orbit, ic) at the
    estimate).
    """

    labels: list
    estimate: np.ndarray
    initial: np.ndarray
    standard_error: np.ndarray
    covariance: np.ndarray
    loss_history: list
    stage_ends: list
    converged: bool
    message: str
    iterations: int
    initial_loss: float
    final_loss: float
    n_data: int
    model: tuple

    def as_dict(self) -> dict:
        return {
            "parameters": {
                lab: {
                    "estimate": float(e),
                    "standard_error": float(s),
                    "initial": float(i),
                }
                for lab, e, s, i in zip(
                    self.labels, self.estimate, self.standard_error, self.initial
                )
            },
            "covariance": np.asarray(self.covariance).tolist(),
            "loss_history": [float(x) for x in self.loss_history],
            "stage_ends_s": [float(x) for x in self.stage_ends],
            "converged": bool(self.converged),
            "message": self.message,
            "iterations": int(self.iterations),
            "initial_loss": float(self.initial_loss),
            "final_loss": float(self.final_loss),
            "n_data": int(self.n_data),
            "units": {
                "parameters": {lab: unit_of(lab) for lab in self.labels},
                "covariance": "unit of parameters[i] x unit of parameters[j]",
                "loss_history": "1 (half the mean of (residual / sigma)^2 over the data)",
                "initial_loss": "1",
                "final_loss": "1",
                "stage_ends_s": "s",
            },
        }

    def table(self) -> str:
        """A text table of estimate, standard error and initial guess."""
        w = max(12, *(len(lab) for lab in self.labels))
        lines = [f"{'parameter':<{w}}  {'estimate':>14}  {'std. error':>12}  {'initial':>14}"]
        for lab, e, s, i in zip(self.labels, self.estimate, self.standard_error, self.initial):
            lines.append(f"{lab:<{w}}  {e:14.8g}  {s:12.4g}  {i:14.8g}")
        return "\n".join(lines)


def fit(
    sat,
    orbit,
    ic,
    data,
    params,
    *,
    optimizer: str = "lbfgs",
    learning_rate: float = 0.05,
    max_steps: int = 100,
    stages=(1.0,),
    bounds: dict | None = None,
    sigma=None,
    gtol: float = 1e-6,
    ftol: float = 1e-11,
    absolute_sigma: bool = False,
    settings: SolverSettings | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    solver: str | None = None,
    max_solver_steps: int | None = None,
    progress=False,
) -> FitResult:
    """Estimate parameters from observed time series (weighted least squares, see module doc).

    **Arguments:**

    - `sat`, `orbit`, `ic`: the model; the values of the fitted parameters are the initial guess.
    - `data`: ``Observations``, or a results ``xarray.Dataset`` (``flexsat.io`` layout).
    - `params`: names to fit, a comma-separated string or a list (``PARAMETER_NAMES``).
    - `optimizer`: ``"lbfgs"`` (default) or ``"adam"`` (with `learning_rate`, in the
      transformed space: about the relative step of positive parameters).
    - `max_steps`: iterations per stage.
    - `progress`: ``True`` for a line per iteration on stderr (stage, iteration, loss,
      gradient; a bar on a terminal), or a callable taking that line; default off. The first
      iteration compiles (the stage ``compiling``), each stage's end and the standard errors
      after the last say so.
    - `stages`: increasing fractions of the record (ending at 1) for the staged time window.
    - `bounds`: {name or label: (lower, upper)}, ``None`` for an open side.
    - `sigma`: noise levels when `data` is a dataset (see ``observations``).
    - `gtol`, `ftol`: a stage has converged when the largest gradient entry (transformed space)
      is below ``gtol`` times the loss, or the loss falls by less than ``ftol`` (relative)
      three iterations running.
    - `absolute_sigma`: take the sigmas as the true noise (covariance not rescaled).
    - `settings`: the solver's ``SolverSettings`` (default ``FIT_SETTINGS``), the way to pass
      solver settings. `rtol`, `atol`, `solver` and `max_solver_steps` (the solver's
      ``max_steps``: `max_steps` here counts the optimizer's iterations) are shorthand that,
      where given, overrides its fields (``resolve_settings``).

    **Returns:** a ``FitResult``. A fit that does not converge warns (``UserWarning``) and
    returns its best point with ``converged = False``.

    **Raises:** ``ValueError`` (one line) for unknown or absent parameters, bad bounds, bad
    stages, data with no usable variable or non-increasing times.
    """
    require_x64("fit")
    model = model_tuple(sat, orbit, ic)
    check_model("fit", *model)
    prm: list[Parameter] = parse_parameters(params, model)
    if isinstance(data, Observations):
        obs = data
    else:
        obs = observations_from_dataset(data, sigma=sigma, n_coordinates=model[0].n_coordinates)
    stages = [float(s) for s in np.atleast_1d(stages)]
    if (
        not stages
        or any(not 0 < s <= 1 for s in stages)
        or np.any(np.diff(stages) <= 0)
        or stages[-1] != 1.0
    ):
        raise ValueError(f"stages = {stages}: must increase within (0, 1] and end at 1")
    if isinstance(max_steps, bool) or int(max_steps) < 1:
        raise ValueError(f"max_steps = {max_steps!r}: must be an integer >= 1")
    opt = optimizer_by_name(optimizer, float(learning_rate))
    is_lbfgs = optimizer == "lbfgs"
    settings = resolve_settings(
        settings,
        default=FIT_SETTINGS,
        rtol=rtol,
        atol=atol,
        solver=solver,
        max_steps=max_solver_steps,
    )
    x0 = np.asarray(get_vector(model, prm))
    transform = make_transform(prm, x0, bounds)
    z = transform.to_internal(jnp.asarray(x0))
    t_last = float(obs.times[-1])
    history, stage_ends, iterations = [], [], 0
    best_z, best_loss = z, np.inf
    converged, message = False, ""
    report = reporter(progress, "fit", total=len(stages) * int(max_steps), compiling=True)
    for n_stage, frac in enumerate(stages, start=1):
        t_end = jnp.asarray(frac * t_last)
        stage_ends.append(frac * t_last)
        state = init_state(opt, z)
        best_z, best_loss = z, np.inf
        stall, converged = 0, False
        prev = np.inf
        for it in range(int(max_steps)):
            z_new, state, value, grad = _step(
                opt, z, state, transform, model, prm, obs, t_end, settings, is_lbfgs
            )
            value = float(value)
            iterations += 1
            history.append(value)
            if report is not None:
                report(
                    f"stage {n_stage}/{len(stages)} iteration {it + 1}: loss {value:.6g}, "
                    f"max |grad| {float(jnp.max(jnp.abs(grad))):.3g}"
                )
            if not np.isfinite(value):
                message = f"the misfit became non-finite at iteration {it} (solver failure)"
                break
            if value < best_loss:
                best_z, best_loss = z, value
            gmax = float(jnp.max(jnp.abs(grad)))
            if gmax <= gtol * max(value, 1e-300):
                converged = True
                message = f"gradient tolerance met (max |grad| = {gmax:.3g})"
                break
            stall = stall + 1 if abs(prev - value) <= ftol * max(abs(value), 1e-300) else 0
            if stall >= 3:
                converged = True
                message = f"loss change below ftol = {ftol:g} for 3 iterations"
                break
            prev = value
            z = z_new
        else:
            message = f"max_steps = {max_steps} reached in the stage ending at {frac * t_last:g} s"
        z = best_z
        if report is not None:  # a stage that ended early: the bar on to the next stage
            report.update(n_stage * int(max_steps), f"stage {n_stage}/{len(stages)}: {message}")
    if report is not None:
        report.finish()
        report.stage("standard errors: the Jacobian of the residuals at the estimate")
    theta = transform.to_physical(best_z)
    r, jac = _jacobian(theta, model, prm, obs, jnp.asarray(t_last), settings)
    if report is not None:
        report.stage(None)
        report.close()
    r, jac = np.asarray(r), np.asarray(jac)
    n_data = obs.n_data
    n_p = theta.shape[0]
    jtj = jac.T @ jac
    s2 = 1.0 if absolute_sigma else float(r @ r) / max(n_data - n_p, 1)
    cov = s2 * np.linalg.pinv(jtj)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    final_loss = 0.5 * float(r @ r) / max(n_data, 1)
    if not converged:
        warnings.warn(
            f"fit did not converge: {message}; returning the best point found", stacklevel=2
        )
    return FitResult(
        labels=labels(prm),
        estimate=np.asarray(theta),
        initial=x0,
        standard_error=se,
        covariance=cov,
        loss_history=history,
        stage_ends=stage_ends,
        converged=bool(converged),
        message=message,
        iterations=iterations,
        initial_loss=history[0] if history else float("nan"),
        final_loss=final_loss,
        n_data=n_data,
        model=set_vector(model, prm, theta),
    )


__all__ = [
    "FitResult",
    "Observations",
    "fit",
    "misfit",
    "observations",
    "observations_from_dataset",
]
