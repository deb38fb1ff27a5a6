"""Time integration with diffrax: the one jit boundary around the solver, and the results.

``solve`` is the pure, differentiable and vmappable core (it returns the saved states and the
solver's result code); ``simulate`` is the user entry point: it checks the inputs, integrates,
raises ``IntegrationError`` saying when and why an integration failed, and returns a
``Trajectory`` whose derived outputs (angles, tip positions, Jacobi integral) are computed from
the saved states.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._attitude import dcm_from_quat, nominal_dcm, quat_from_dcm, quat_multiply
from ._coefficients import Coefficients, coefficients
from ._dynamics import (
    NoTorque,
    Params,
    jacobi_integral,
    loads_initial_aux,
    mass_matrix,
    schur_complement,
    split_state,
    tip_positions,
    vector_field,
)
from ._orbit import Orbit
from ._satellite import Satellite, _as_float_array, check_range

SOLVERS = {
    "dopri8": diffrax.Dopri8,
    "dopri5": diffrax.Dopri5,
    "tsit5": diffrax.Tsit5,
    "kvaerno5": diffrax.Kvaerno5,
}
IMPLICIT_SOLVERS = ("kvaerno5",)


class IntegrationError(RuntimeError):
    """An integration that did not reach its final time."""


class InitialConditions(eqx.Module):
    """Initial attitude and deformation.

    **Arguments:**

    - `angles`: [pitch, yaw, roll] (rad), offsets from the nominal orientation (2-3-1 sequence,
      see ``flexsat._attitude``).
    - `rates`: [w1, w2, w3] (rad/s), body rates relative to the orbital frame, body axes.
    - `q`: initial modal displacements (m), shape (4n,) or ``None`` for undeformed booms.
    - `qdot`: initial modal rates (m/s), shape (4n,) or ``None`` for zero.
    - `orientation`: ``"along_track"`` or ``"radial"`` (static).
    """

    angles: jax.Array = eqx.field(converter=_as_float_array, default=(0.0, 0.0, 0.0))
    rates: jax.Array = eqx.field(converter=_as_float_array, default=(0.0, 0.0, 0.0))
    q: jax.Array | None = None
    qdot: jax.Array | None = None
    orientation: str = eqx.field(static=True, default="along_track")

    def __check_init__(self):
        nominal_dcm(self.orientation)  # raises on an unknown orientation
        for name, v in (("attitude.angles", self.angles), ("attitude.rates", self.rates)):
            if np.shape(v) != (3,):
                raise ValueError(f"{name} must have 3 entries, got shape {np.shape(v)}")
            check_range(name, v)


def _axis_quat(axis: int, angle):
    e = jnp.zeros(3).at[axis].set(1.0)
    return jnp.concatenate([jnp.atleast_1d(jnp.cos(0.5 * angle)), jnp.sin(0.5 * angle) * e])


def quat_from_angles(pitch, yaw, roll, orientation: str = "along_track"):
    """The state quaternion of given pitch/yaw/roll (differentiable; matches ``dcm_from_angles``)."""
    qstar = quat_multiply(
        quat_multiply(_axis_quat(1, pitch), _axis_quat(2, yaw)), _axis_quat(0, roll)
    )
    qnom = jnp.asarray(quat_from_dcm(nominal_dcm(orientation)))
    return quat_multiply(qstar, qnom)


def initial_state(sat: Satellite, orbit: Orbit, ic: InitialConditions):
    """The flat state vector y0 (see ``flexsat._dynamics``)."""
    big_n = sat.n_coordinates
    for name, v in (("attitude.modal_q", ic.q), ("attitude.modal_qdot", ic.qdot)):
        if v is not None and np.shape(v) != (big_n,):
            raise ValueError(f"{name} must have 4n = {big_n} entries, got shape {np.shape(v)}")
    quat = quat_from_angles(ic.angles[0], ic.angles[1], ic.angles[2], ic.orientation)
    dcm = dcm_from_quat(quat)
    nu0 = orbit.true_anomaly
    omega = ic.rates + orbit.true_anomaly_rate(nu0) * dcm[:, 1]
    q = jnp.zeros(big_n) if ic.q is None else jnp.asarray(ic.q, float)
    qd = jnp.zeros(big_n) if ic.qdot is None else jnp.asarray(ic.qdot, float)
    return jnp.concatenate([quat, omega, q, qd, jnp.atleast_1d(nu0)])


@eqx.filter_jit
def solve(
    sat: Satellite,
    orbit: Orbit,
    ic: InitialConditions,
    ts,
    *,
    rtol=1e-8,
    atol=1e-10,
    solver: str = "dopri8",
    max_steps: int = 500_000,
    torque_law=None,
    loads=(),
    adjoint=None,
    progress: bool = False,
):
    """Integrate the equations of motion and return the states at times ``ts``.

    Pure and differentiable in every array of ``sat``, ``orbit`` and ``ic``; vmappable.

    **Arguments:**

    - `sat`, `orbit`, `ic`: the model and its initial conditions.
    - `ts`: increasing save times (s) from 0; the integration runs from 0 to ``ts[-1]``.
    - `rtol`, `atol`: PID step-size controller tolerances.
    - `solver`: one of ``SOLVERS`` (static). ``"kvaerno5"`` is implicit, for booms much faster
      than the orbit.
    - `max_steps`: step budget (static).
    - `torque_law`: callable Module ``(t, state, dcm, coeffs) -> torque (3,)`` in N m, body axes;
      ``None`` for no control torque.
    - `loads`: a tuple of ``flexsat.Load`` models (environment, controllers with states); their
      auxiliary states are appended to the state after the true anomaly.
    - `adjoint`: a diffrax adjoint; default ``RecursiveCheckpointAdjoint`` (checkpointed reverse
      mode).

    **Returns:** `(ys, result, num_steps)`: states (len(ts), 8 + 8n + M), diffrax's ``RESULTS`` code
    and the number of steps taken. Unreached saves are ``inf``.
    """
    if solver not in SOLVERS:
        raise ValueError(f"simulation.solver = {solver!r}: must be one of {', '.join(SOLVERS)}")
    coeffs = coefficients(sat)
    loads = tuple(loads)
    params = Params(coeffs, orbit, NoTorque() if torque_law is None else torque_law, loads)
    y0 = initial_state(sat, orbit, ic)
    if loads:
        y0 = jnp.concatenate([y0, loads_initial_aux(loads, coeffs, orbit)])
    ts = jnp.asarray(ts, float)
    if solver in IMPLICIT_SOLVERS:
        root = diffrax.VeryChord(rtol=rtol * 1e-2, atol=atol * 1e-2)
        slv = SOLVERS[solver](root_finder=root)
    else:
        slv = SOLVERS[solver]()
    det0 = _schur_det(coeffs, jnp.zeros(coeffs.n_coordinates))

    def out_of_range(t, y, args, **kwargs):
        # Stop before the second-order model's mass matrix becomes singular (deformation too
        # large for it) or the state stops being finite; ``simulate`` explains which.
        q = y[7 : 7 + coeffs.n_coordinates]
        return (_schur_det(coeffs, q) < 1e-6 * det0) | ~jnp.all(jnp.isfinite(y))

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        slv,
        t0=0.0,
        t1=ts[-1],
        dt0=None,
        y0=y0,
        args=params,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
        throw=False,
        progress_meter=diffrax.TqdmProgressMeter() if progress else diffrax.NoProgressMeter(),
        event=diffrax.Event(out_of_range),
    )
    return sol.ys, sol.result, sol.stats["num_steps"]


def _schur_det(coeffs: Coefficients, q):
    """det of the attitude Schur complement Theta - G A^-1 G^T of M(q) (> 0 iff M(q) is PD)."""
    s = schur_complement(coeffs, q)
    return s[0] @ jnp.cross(s[1], s[2])


@jax.jit
def _derived(coeffs: Coefficients, orbit: Orbit, ys, orientation_dcm, circular):
    def one(y):
        s = split_state(y, coeffs.n_coordinates)
        dcm = dcm_from_quat(s.quaternion)
        cs = orientation_dcm.T @ dcm
        yaw = jnp.arcsin(jnp.clip(cs[0, 1], -1.0, 1.0))
        pitch = jnp.arctan2(-cs[0, 2], cs[0, 0])
        roll = jnp.arctan2(-cs[2, 1], cs[1, 1])
        tips = tip_positions(coeffs, s.q)
        jac = jnp.where(circular, jacobi_integral(coeffs, orbit, y), jnp.nan)
        return dcm, jnp.stack([pitch, yaw, roll]), tips, jac

    return jax.vmap(one)(ys)


class Trajectory(eqx.Module):
    """Results of ``simulate``; arrays along a leading time axis. ``to_xarray()`` exports them.

    Fields: `time` (s), `quaternion` (T, 4), `dcm` (T, 3, 3) C[i, j] = x_i . z_j, `pitch`, `yaw`,
    `roll` (rad), `omega` (T, 3) inertial body rates (rad/s, body axes), `modal_q` (T, 4n) (m),
    `modal_qdot` (T, 4n) (m/s), `tip_position` (T, 2, 3) body axes relative to the hub's centre
    of mass (m), `tip_deflection` (T, 2, 3) the same minus the undeformed tip, `jacobi` (T,) the
    orbiting-frame energy (J; NaN on elliptic orbits, where it is not defined),
    `true_anomaly` (T,) (rad), `aux` (T, M) the loads' auxiliary states, `num_steps`, the solver settings and the inputs.
    """

    time: np.ndarray
    quaternion: np.ndarray
    dcm: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    roll: np.ndarray
    omega: np.ndarray
    modal_q: np.ndarray
    modal_qdot: np.ndarray
    tip_position: np.ndarray
    tip_deflection: np.ndarray
    jacobi: np.ndarray
    true_anomaly: np.ndarray
    aux: np.ndarray
    num_steps: int
    rtol: float
    atol: float
    solver: str
    max_steps: int
    satellite: Satellite
    orbit: Orbit
    initial: InitialConditions
    config_toml: str = ""

    def to_xarray(self):
        """An ``xarray.Dataset`` with dimension ``time`` (see ``flexsat.io``)."""
        from .io import trajectory_to_dataset

        return trajectory_to_dataset(self)


def _failure_reason(result, coeffs, y_last, max_steps):
    if result == diffrax.RESULTS.event_occurred:
        return (
            "the boom deformation left the range of the small-deformation (second-order) model: "
            "its mass matrix became (nearly) singular, or the state became non-finite"
        )
    if result == diffrax.RESULTS.max_steps_reached:
        reason = (
            f"max_steps = {max_steps} reached (raise simulation.max_steps, loosen rtol/atol, or "
            f"use solver = 'kvaerno5' if the booms are stiff)"
        )
    else:
        reason = f"the solver stopped: {result}"
    if y_last is not None:
        big_n = coeffs.n_coordinates
        s = split_state(y_last, big_n)
        eig_min = float(np.linalg.eigvalsh(np.asarray(mass_matrix(coeffs, s.q)))[0])
        if eig_min <= 0:
            reason += (
                "; the mass matrix lost positive definiteness: the boom deformation left the "
                "range of the small-deformation (second-order) model"
            )
    return reason


def check_simulation_settings(
    orbit: Orbit,
    *,
    duration_s=None,
    orbits=None,
    saves=1001,
    rtol=1e-8,
    atol=1e-10,
    solver="dopri8",
    max_steps=500_000,
) -> float:
    """Check the ``[simulation]`` settings; return the run length in seconds (default one orbit).

    **Raises:** ``ValueError`` naming the offending ``simulation.*`` field and its range.
    """
    if duration_s is not None and orbits is not None:
        raise ValueError("simulation: give either duration (s) or orbits, not both")
    if duration_s is None:
        orbits = 1.0 if orbits is None else orbits
        check_range("simulation.orbits", orbits, gt=0)
        duration_s = float(orbits) * float(orbit.period)
    check_range("simulation.duration", duration_s, gt=0)
    if isinstance(saves, bool) or not isinstance(saves, (int, np.integer)) or saves < 2:
        raise ValueError(f"simulation.saves = {saves!r}: must be an integer >= 2")
    check_range("simulation.rtol", rtol, gt=0, lt=1)
    check_range("simulation.atol", atol, gt=0)
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"simulation.max_steps = {max_steps!r}: must be an integer >= 1")
    if solver not in SOLVERS:
        raise ValueError(f"simulation.solver = {solver!r}: must be one of {', '.join(SOLVERS)}")
    return float(duration_s)


def simulate(
    sat: Satellite,
    orbit: Orbit,
    ic: InitialConditions | None = None,
    *,
    duration_s: float | None = None,
    orbits: float | None = None,
    saves: int = 1001,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    solver: str = "dopri8",
    max_steps: int = 500_000,
    torque_law=None,
    loads=(),
    progress: bool = False,
    config_toml: str = "",
) -> Trajectory:
    """Integrate the satellite's attitude and boom motion.

    **Arguments:**

    - `sat`, `orbit`, `ic`: model and initial conditions (``ic=None``: nominal attitude at rest
      in the orbital frame, undeformed booms).
    - `duration_s` or `orbits`: length of the run (s, or orbital periods); exactly one (default
      one orbit).
    - `saves`: number of equally spaced output times (>= 2), including 0 and the end.
    - `rtol`, `atol`, `solver`, `max_steps`, `torque_law`, `loads`: see ``solve``.
    - `progress`: show a progress bar.

    **Returns:** a ``Trajectory``.

    **Raises:** ``ValueError`` for bad input; ``IntegrationError`` if the solver fails, saying
    the time reached and why.
    """
    ic = InitialConditions() if ic is None else ic
    duration_s = check_simulation_settings(
        orbit,
        duration_s=duration_s,
        orbits=orbits,
        saves=saves,
        rtol=rtol,
        atol=atol,
        solver=solver,
        max_steps=max_steps,
    )
    ts = np.linspace(0.0, float(duration_s), int(saves))
    ys, result, num_steps = solve(
        sat,
        orbit,
        ic,
        ts,
        rtol=rtol,
        atol=atol,
        solver=solver,
        max_steps=int(max_steps),
        torque_law=torque_law,
        loads=tuple(loads),
        progress=progress,
    )
    ys = np.asarray(ys)
    coeffs = coefficients(sat)
    finite = np.all(np.isfinite(ys), axis=1)
    if result != diffrax.RESULTS.successful or not finite.all():
        n_ok = int(np.argmin(finite)) if not finite.all() else len(ts)
        t_reached = ts[n_ok - 1] if n_ok > 0 else 0.0
        y_last = ys[n_ok - 1] if n_ok > 0 else None
        reason = (
            _failure_reason(result, coeffs, y_last, max_steps)
            if result != diffrax.RESULTS.successful
            else "the state became non-finite"
        )
        raise IntegrationError(
            f"integration failed after t = {t_reached:.6g} s of {duration_s:.6g} s "
            f"(last good save {n_ok} of {len(ts)}): {reason}"
        )
    circular = bool(float(orbit.eccentricity) == 0.0)
    dcm, angles, tips, jac = _derived(
        coeffs, orbit, jnp.asarray(ys), jnp.asarray(nominal_dcm(ic.orientation)), circular
    )
    big_n = sat.n_coordinates
    undeformed = np.asarray(coeffs.roots + coeffs.length * coeffs.axes)
    tips = np.asarray(tips)
    return Trajectory(
        time=ts,
        quaternion=ys[:, 0:4],
        dcm=np.asarray(dcm),
        pitch=np.asarray(angles[:, 0]),
        yaw=np.asarray(angles[:, 1]),
        roll=np.asarray(angles[:, 2]),
        omega=ys[:, 4:7],
        modal_q=ys[:, 7 : 7 + big_n],
        modal_qdot=ys[:, 7 + big_n : 7 + 2 * big_n],
        tip_position=tips,
        tip_deflection=tips - undeformed[None],
        jacobi=np.asarray(jac),
        true_anomaly=ys[:, 7 + 2 * big_n],
        aux=ys[:, 8 + 2 * big_n :],
        num_steps=int(num_steps),
        rtol=float(rtol),
        atol=float(atol),
        solver=solver,
        max_steps=int(max_steps),
        satellite=sat,
        orbit=orbit,
        initial=ic,
        config_toml=config_toml,
    )
