"""Sensitivities: Jacobians of model outputs with respect to the physical parameters.

Outputs: ``frequencies`` (the 3 + 4n natural frequencies about the relative equilibrium,
ascending, rad/s), ``tip_deflection`` (the equilibrium tip deflection of boom 1, (3,), m),
``rms_pointing`` (the RMS of pitch, yaw and roll over a run, rad). Parameters: the names of
``flexsat._parameters.PHYSICAL_PARAMETERS`` (or any registry name). Each Jacobian is reported raw
(dy/dp, SI) and normalized, d ln y / d ln p = (p / y) dy/dp (NaN where p or y is zero).

Mode: forward (``jax.jacfwd``) when there are at least as many outputs as parameters, reverse
(``jax.jacrev``) otherwise; trajectory outputs use ``diffrax.ForwardMode`` in forward mode and
the checkpointed reverse adjoint in reverse mode.

The linearisation here is ``flexsat.state_matrix``'s, with the attitude perturbed as
quat_eq (x) normalize(1, dtheta / 2) instead of the exponential map: the two agree to first order,
so the state matrix is the same, but this one is smooth at dtheta = 0, so it can be
differentiated again with respect to the parameters.
"""

from __future__ import annotations

import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics._linear import equilibrium
from .._numerics._parameters import (
    PHYSICAL_PARAMETERS,
    get_vector,
    labels,
    model_tuple,
    parse_parameters,
    set_vector,
)
from .._numerics._settings import SolverSettings, resolve_settings
from .._numerics._simulate import solve
from .._physics._attitude import quat_conjugate, quat_multiply
from .._physics._checks import require_x64
from .._physics._coefficients import coefficients
from .._physics._dynamics import NoTorque, Params, vector_field
from .._physics._observables import pointing_angles
from .._physics._orbit import circular_orbit
from ._progress import reporter

OUTPUTS = ("frequencies", "tip_deflection", "rms_pointing")


def smooth_state_matrix(sat, orbit, orientation: str = "along_track"):
    """The linearised state matrix (as ``flexsat.state_matrix``), twice differentiable."""
    coeffs = coefficients(sat)
    circ = circular_orbit(orbit)
    eq = equilibrium(sat, circ, orientation, coeffs)
    params = Params(coeffs, circ, NoTorque())
    big_n = coeffs.n_coordinates

    def reduced(x):
        dth, w, q, qd = x[:3], x[3:6], x[6 : 6 + big_n], x[6 + big_n :]
        dq = jnp.concatenate([jnp.ones(1), 0.5 * dth])
        quat = quat_multiply(eq.quaternion, dq / jnp.sqrt(dq @ dq))
        y = jnp.concatenate([quat, w, q, qd, jnp.zeros(1)])
        dy = vector_field(0.0, y, params)
        dth_dot = 2.0 * quat_multiply(quat_conjugate(quat), dy[0:4])[1:]
        return jnp.concatenate([dth_dot, dy[4:7], dy[7 : 7 + big_n], dy[7 + big_n : 7 + 2 * big_n]])

    x0 = jnp.concatenate([jnp.zeros(3), eq.omega, eq.q, jnp.zeros(big_n)])
    return jax.jacfwd(reduced)(x0), eq


def natural_frequencies(sat, orbit, orientation: str = "along_track"):
    """The 3 + 4n natural frequencies |lambda| (rad/s), ascending, of the oscillatory modes
    (one per conjugate pair; differentiable for distinct eigenvalues)."""
    require_x64("natural_frequencies")
    amat, _ = smooth_state_matrix(sat, orbit, orientation)
    lam = jnp.linalg.eigvals(amat)
    n_dof = 3 + 4 * sat.n_modes
    # One of each conjugate pair: those with Im >= 0; real eigenvalues are pushed to the end.
    key = jnp.where(jnp.imag(lam) > 0, jnp.abs(lam), jnp.inf)
    order = jnp.argsort(key)[:n_dof]
    return jnp.abs(lam[order])


def rms_pointing(
    sat, orbit, ic, ts, *, settings=None, rtol=None, atol=None, solver=None, adjoint=None
):
    """sqrt(mean over ts of pitch^2 + yaw^2 + roll^2) (rad) of a run saved at ``ts``
    (`settings`, `rtol`, `atol`, `solver`: the solver, as in ``solve``)."""
    require_x64("rms_pointing")
    ys, result, _ = solve(
        sat, orbit, ic, ts, settings=settings, rtol=rtol, atol=atol, solver=solver, adjoint=adjoint
    )
    ang = pointing_angles(coefficients(sat), ys, ic.orientation)
    val = jnp.sqrt(jnp.mean(jnp.sum(ang**2, axis=1)))
    return jnp.where(result == diffrax.RESULTS.successful, val, jnp.nan)


@dataclasses.dataclass(frozen=True)
class Sensitivity:
    """Jacobian of outputs by parameters.

    `output_labels` (Y,), `parameter_labels` (P,), `values` (Y,) outputs, `parameters` (P,)
    their values, `jacobian` (Y, P) raw dy/dp (SI), `normalized` (Y, P) d ln y / d ln p,
    `mode` (``"forward"`` or ``"reverse"``).
    """

    output_labels: list
    parameter_labels: list
    values: np.ndarray
    parameters: np.ndarray
    jacobian: np.ndarray
    normalized: np.ndarray
    mode: str

    def ranked(self, output: str | int = 0) -> list[tuple[str, float, float]]:
        """(parameter, normalized, raw) for one output, by decreasing |normalized|."""
        i = self.output_labels.index(output) if isinstance(output, str) else int(output)
        rows = list(zip(self.parameter_labels, self.normalized[i], self.jacobian[i]))
        return sorted(rows, key=lambda r: -np.nan_to_num(abs(r[1]), nan=-1.0))

    def as_dict(self) -> dict:
        return {
            "outputs": {lab: float(v) for lab, v in zip(self.output_labels, self.values)},
            "parameters": {lab: float(v) for lab, v in zip(self.parameter_labels, self.parameters)},
            "jacobian": np.asarray(self.jacobian).tolist(),
            "normalized": np.where(np.isfinite(self.normalized), self.normalized, None).tolist(),
            "mode": self.mode,
        }


def _output_function(outputs, model, orientation, ts, settings, forward):
    def f(m):
        sat, orbit, ic = m
        parts = []
        for out in outputs:
            if out == "frequencies":
                parts.append(natural_frequencies(sat, orbit, orientation))
            elif out == "tip_deflection":
                eq = equilibrium(sat, circular_orbit(orbit), orientation)
                parts.append(eq.tip_deflection[0])
            else:
                adj = diffrax.ForwardMode() if forward else None
                val = rms_pointing(sat, orbit, ic, ts, settings=settings, adjoint=adj)
                parts.append(jnp.atleast_1d(val))
        return jnp.concatenate(parts)

    return f


@eqx.filter_jit
def _jac(theta, model, params, outputs, orientation, ts, settings, forward):
    f = _output_function(outputs, model, orientation, ts, settings, forward)

    def g(th):
        return f(set_vector(model, params, th))

    y = g(theta)
    jac = jax.jacfwd(g)(theta) if forward else jax.jacrev(g)(theta)
    return y, jac


def sensitivity(
    sat,
    orbit,
    ic=None,
    *,
    outputs=("frequencies", "tip_deflection"),
    params=PHYSICAL_PARAMETERS,
    orbits: float = 1.0,
    saves: int = 101,
    settings: SolverSettings | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    solver: str | None = None,
    mode: str | None = None,
    progress=False,
) -> Sensitivity:
    """Jacobian of chosen outputs with respect to parameters (see the module docstring).

    **Arguments:** `sat`, `orbit`, `ic` the model; `outputs` names from ``OUTPUTS``; `params`
    parameter names (default: every physical parameter); `orbits`, `saves` and `settings` (or
    `rtol`, `atol`, `solver` overriding it) the run for ``rms_pointing``; `mode` ``"forward"``/``"reverse"`` (default: by the
    shapes); `progress` ``True`` for a line on stderr before and after the Jacobian (its
    outputs and parameter block, then the time it took), or a callable taking those lines.

    **Raises:** ``ValueError`` for unknown outputs or parameters.
    """
    require_x64("sensitivity")
    model = model_tuple(sat, orbit, ic)
    if isinstance(outputs, str):
        outputs = [s.strip() for s in outputs.split(",") if s.strip()]
    outputs = tuple(outputs)
    if not outputs:
        raise ValueError("outputs: give at least one output")
    for out in outputs:
        if out not in OUTPUTS:
            raise ValueError(
                f"outputs: unknown output {out!r}; known outputs: {', '.join(OUTPUTS)}"
            )
    prm = parse_parameters(params, model)
    theta = get_vector(model, prm)
    n = sat.n_modes
    out_labels = []
    for out in outputs:
        if out == "frequencies":
            out_labels += [f"frequency[{i}]" for i in range(3 + 4 * n)]
        elif out == "tip_deflection":
            out_labels += [f"tip_deflection[{a}]" for a in ("x1", "x2", "x3")]
        else:
            out_labels.append("rms_pointing")
    if mode is None:
        mode = "forward" if len(out_labels) >= theta.shape[0] else "reverse"
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode = {mode!r}: must be 'forward' or 'reverse'")
    ts = jnp.linspace(0.0, float(orbits) * float(orbit.period), int(saves))
    ic_model = model[2]
    report = reporter(progress, "sensitivity")
    if report is not None:
        report(
            f"compiling and differentiating {len(out_labels)} outputs ({', '.join(outputs)}) "
            f"in {theta.shape[0]} parameters ({', '.join(labels(prm))}), {mode} mode ..."
        )
    y, jac = _jac(
        theta,
        model,
        prm,
        outputs,
        ic_model.orientation,
        ts,
        resolve_settings(settings, rtol=rtol, atol=atol, solver=solver),
        mode == "forward",
    )
    y, jac, p = np.asarray(y), np.asarray(jac), np.asarray(theta)
    if report is not None:
        report("Jacobian done")
    with np.errstate(divide="ignore", invalid="ignore"):
        norm = jac * p[None, :] / y[:, None]
    norm = np.where((p[None, :] != 0) & (y[:, None] != 0), norm, np.nan)
    return Sensitivity(out_labels, labels(prm), y, p, jac, norm, mode)


__all__ = ["OUTPUTS", "Sensitivity", "natural_frequencies", "rms_pointing", "sensitivity"]
