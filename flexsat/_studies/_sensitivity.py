"""Sensitivities: Jacobians of model outputs with respect to the physical parameters.

Outputs: ``frequencies`` (the 3 + 4n natural frequencies about the relative equilibrium,
ascending, rad/s; labelled ``frequency[1]`` .. ``frequency[3 + 4n]``, numbered from 1 as in the
``modes`` table), ``tip_deflection`` (the equilibrium tip deflection of boom 1, (3,), m),
``rms_pointing`` (the RMS of pitch, yaw and roll over a run, rad). Parameters: the names of
``flexsat._numerics._parameters.PHYSICAL_PARAMETERS`` (or any registry name). Each Jacobian is reported raw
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
import re
import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics._inputs import check_model
from .._numerics._linear import equilibrium
from .._numerics._parameters import (
    PHYSICAL_PARAMETERS,
    get_vector,
    labels,
    model_tuple,
    parse_parameters,
    set_vector,
    unit_of,
)
from .._numerics._settings import SolverSettings, resolve_settings
from .._numerics._stop_points import reached as at_stop_point
from .._numerics._stop_points import register
from .._numerics._simulate import solve
from .._physics._attitude import quat_conjugate, quat_multiply
from .._physics._checks import require_x64
from .._physics._coefficients import coefficients
from .._physics._dynamics import NoTorque, Params, vector_field
from .._physics._observables import pointing_angles
from .._physics._orbit import circular_orbit
from .._numerics._progress import reporter

OUTPUTS = ("frequencies", "tip_deflection", "rms_pointing")

STARTING = register(
    "sensitivity.starting", "sensitivity: checked, before its derivatives are compiled"
)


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
    check_model("natural_frequencies", sat, orbit, in_program=False)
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


_OUTPUT_UNITS = {"frequency": "rad/s", "tip_deflection": "m", "rms_pointing": "rad"}
_FREQUENCY_RE = re.compile(r"^\s*frequency\s*\[\s*(-?\d+)\s*\]")
_WARNED_NUMBERING: list[bool] = []


def ratio_units(num: str, den: str) -> str:
    """The unit of num / den as text: ``"rad/s"`` / ``"kg"`` -> ``"rad/s/kg"``, ``"m"`` / ``"m"``
    -> ``"1"``; a compound denominator in parentheses (``"rad/s/(N m^2)"``)."""
    if den == "1":
        return num
    if num == den:
        return "1"
    den_text = f"({den})" if (" " in den or "/" in den) else den
    return f"1/{den_text}" if num == "1" else f"{num}/{den_text}"


@dataclasses.dataclass(frozen=True)
class Sensitivity:
    """Jacobian of outputs by parameters.

    `output_labels` (Y,), `parameter_labels` (P,), `values` (Y,) outputs, `parameters` (P,)
    their values, `jacobian` (Y, P) raw dy/dp (SI), `normalized` (Y, P) d ln y / d ln p,
    `mode` (``"forward"`` or ``"reverse"``), `output_names` (Y,) the labels with the mode's name
    (``"frequency[4] (in-plane symmetric bending)"``), `output_units` (Y,), `parameter_units`
    (P,) SI units (``"1"``: dimensionless).

    Numbering: the frequencies are ``frequency[1]`` .. ``frequency[3 + 4n]``, counted from 1 in
    the order of the ``modes`` table (ascending), so ``frequency[k]`` is the mode numbered k
    there. (flexsat 0.1.0 counted from 0: its ``frequency[3]`` is this
    ``frequency[4]``.)
    """

    output_labels: list
    parameter_labels: list
    values: np.ndarray
    parameters: np.ndarray
    jacobian: np.ndarray
    normalized: np.ndarray
    mode: str
    output_names: list | None = None
    output_units: list | None = None
    parameter_units: list | None = None

    def index(self, output: str | int) -> int:
        """The row of an output: a label (``"frequency[4]"``, 1-based as the ``modes`` table;
        ``"frequency[4] (label)"`` is accepted too) or an int (the 0-based Python position).

        **Raises:** ``ValueError`` for an unknown label or an index out of range, naming the
        range.
        """
        n_freq = sum(lab.startswith("frequency[") for lab in self.output_labels)
        if isinstance(output, (int, np.integer)):
            if not -len(self.output_labels) <= int(output) < len(self.output_labels):
                raise ValueError(
                    f"output index {output}: out of range 0 .. {len(self.output_labels) - 1}"
                )
            return int(output)
        text = str(output).strip()
        m = _FREQUENCY_RE.match(text)
        if m is not None:
            k = int(m.group(1))
            if n_freq == 0:
                raise ValueError(f"{text!r}: no frequencies among the outputs")
            if not 1 <= k <= n_freq:
                raise ValueError(
                    f"{text!r}: mode index out of range; the modes are numbered from 1, as in "
                    f"the modes table: frequency[1] .. frequency[{n_freq}]"
                )
            return self.output_labels.index(f"frequency[{k}]")
        if text in self.output_labels:
            return self.output_labels.index(text)
        raise ValueError(f"{text!r}: not an output ({', '.join(self.output_labels)})")

    def name(self, output: str | int) -> str:
        """The label of an output with its mode's name, e.g.
        ``"frequency[4] (in-plane symmetric bending)"``."""
        i = self.index(output)
        return (self.output_names or self.output_labels)[i]

    def ranked(self, output: str | int = 0) -> list[tuple[str, float, float]]:
        """(parameter, normalized, raw) for one output, by decreasing |normalized|.

        `output`: a label, ``"frequency[k]"`` counted from 1 as in the ``modes`` table, or an int,
        the 0-based position in ``output_labels`` (unchanged). A ``"frequency[k]"`` string warns
        once (``FutureWarning``) that the numbering now counts from 1 (in flexsat 0.1.0 it meant
        the mode k + 1).
        """
        if isinstance(output, str) and _FREQUENCY_RE.match(output) and not _WARNED_NUMBERING:
            _WARNED_NUMBERING.append(True)
            warnings.warn(
                f"Sensitivity.ranked({output!r}): frequencies are numbered from 1, as in the "
                "modes table (flexsat 0.1.0 counted from 0): "
                f"{output!r} is {self.name(output)!r}",
                FutureWarning,
                stacklevel=2,
            )
        i = self.index(output)
        rows = list(zip(self.parameter_labels, self.normalized[i], self.jacobian[i]))
        return sorted(rows, key=lambda r: -np.nan_to_num(abs(r[1]), nan=-1.0))

    def as_dict(self) -> dict:
        out_units = self.output_units or ["?"] * len(self.output_labels)
        par_units = self.parameter_units or ["?"] * len(self.parameter_labels)
        return {
            "outputs": {lab: float(v) for lab, v in zip(self.output_labels, self.values)},
            "parameters": {lab: float(v) for lab, v in zip(self.parameter_labels, self.parameters)},
            "jacobian": np.asarray(self.jacobian).tolist(),
            "normalized": np.where(np.isfinite(self.normalized), self.normalized, None).tolist(),
            "mode": self.mode,
            "output_labels": list(self.output_labels),
            "output_names": list(self.output_names or self.output_labels),
            "parameter_labels": list(self.parameter_labels),
            "units": {
                "outputs": dict(zip(self.output_labels, out_units)),
                "parameters": dict(zip(self.parameter_labels, par_units)),
                # jacobian[i][j] = d outputs[i] / d parameters[j], in these units
                "jacobian": [[ratio_units(u, v) for v in par_units] for u in out_units],
                "normalized": "1",
            },
        }


def _frequency_labels(sat, orbit, orientation, count: int) -> list[str]:
    """The ``modes`` labels of the frequencies in ``natural_frequencies``' order (oscillatory
    modes ascending, then any real eigenvalues)."""
    from .._numerics._linear import modes

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unstable or elliptic case warns in modes
        m = modes(sat, circular_orbit(orbit), orientation)
    real = m.is_real
    labs = [lab for lab, r in zip(m.labels, real) if not r]
    labs += [f"{lab}, real root" for lab, r in zip(m.labels, real) if r]
    return (labs + ["?"] * count)[:count]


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


def parse_outputs(outputs) -> tuple[str, ...]:
    """The names of `outputs` (a comma-separated string or a sequence), each one of ``OUTPUTS``.

    **Raises:** ``ValueError`` (one line) for none or an unknown one.
    """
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
    return outputs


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
    parameter names (default: every physical parameter); `orbits`, `saves` and `settings` the
    run for ``rms_pointing`` (``settings=`` is the way to pass solver settings; `rtol`, `atol`,
    `solver` are shorthand overriding its fields, ``resolve_settings``); `mode`
    ``"forward"``/``"reverse"`` (default: by the shapes); `progress` ``True`` for a line on
    stderr before and after the Jacobian (its outputs and parameter block, then the time it
    took), or a callable taking those lines.

    **Raises:** ``ValueError`` for unknown outputs or parameters.
    """
    require_x64("sensitivity")
    model = model_tuple(sat, orbit, ic)
    check_model("sensitivity", *model)
    outputs = parse_outputs(outputs)
    prm = parse_parameters(params, model)
    at_stop_point(STARTING)
    theta = get_vector(model, prm)
    n = sat.n_modes
    out_labels, out_names = [], []
    for out in outputs:
        if out == "frequencies":
            count = 3 + 4 * n
            labs = [f"frequency[{i}]" for i in range(1, count + 1)]  # from 1, as modes
            mode_labels = _frequency_labels(sat, orbit, model[2].orientation, count)
            out_labels += labs
            out_names += [f"{lab} ({m})" for lab, m in zip(labs, mode_labels)]
        elif out == "tip_deflection":
            labs = [f"tip_deflection[{a}]" for a in ("x1", "x2", "x3")]
            out_labels += labs
            out_names += [f"{lab} (boom 1, equilibrium, body axes)" for lab in labs]
        else:
            out_labels.append("rms_pointing")
            out_names.append("rms_pointing (RMS of pitch, yaw, roll over the run)")
    out_units = [_OUTPUT_UNITS[lab.split("[")[0]] for lab in out_labels]
    if mode is None:
        mode = "forward" if len(out_labels) >= theta.shape[0] else "reverse"
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode = {mode!r}: must be 'forward' or 'reverse'")
    ts = jnp.linspace(0.0, float(orbits) * float(orbit.period), int(saves))
    ic_model = model[2]
    report = reporter(progress, "sensitivity", total=2)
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
        report.close()
    with np.errstate(divide="ignore", invalid="ignore"):
        norm = jac * p[None, :] / y[:, None]
    norm = np.where((p[None, :] != 0) & (y[:, None] != 0), norm, np.nan)
    par_labels = labels(prm)
    par_units = [unit_of(lab) for lab in par_labels]
    return Sensitivity(
        out_labels, par_labels, y, p, jac, norm, mode, out_names, out_units, par_units
    )


__all__ = [
    "OUTPUTS",
    "Sensitivity",
    "natural_frequencies",
    "parse_outputs",
    "rms_pointing",
    "sensitivity",
]
