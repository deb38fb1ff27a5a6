"""Time integration with diffrax: the one jit boundary around the solver, and the results.

``solve`` is the pure, differentiable and vmappable core (it returns the saved states and the
solver's result code); ``simulate`` is the user entry point: it checks the inputs, integrates,
raises ``IntegrationError`` saying when and why an integration failed, and returns a
``Trajectory`` whose derived outputs (angles, tip positions, Jacobi integral) are computed from
the saved states.
"""

from __future__ import annotations

import contextlib
import functools
import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._physics._attitude import nominal_dcm
from .._physics._checks import check_range, require_x64
from .._physics._coefficients import Coefficients, coefficients
from .._physics._dynamics import (
    inertia_tensor,
    jacobi_integral,
    mass_matrix,
    split_state,
    vector_field,
)
from .._physics._initial import InitialConditions
from .._physics._observables import state_observables
from .._physics._orbit import Orbit
from .._physics._satellite import Satellite
from ._exports import exported
from ._inputs import check_model, check_save_times, guarded, refuse_traced
from ._monitor import BudgetError, HostMonitor
from ._problem import MODEL_MARGIN, _out_of_range_event, _problem, _start_margin
from ._progress import reporter
from ._segments import _integrate_in_segments, _return_freed_memory
from ._settings import EXPONENTIAL_SOLVERS, SolverSettings, resolve_settings, run_length_s


class IntegrationError(RuntimeError):
    """An integration that did not reach its final time."""


def solve(
    sat: Satellite,
    orbit: Orbit,
    ic: InitialConditions,
    ts,
    *,
    settings: SolverSettings | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    solver: str | None = None,
    max_steps: int | None = None,
    torque_law=None,
    loads=(),
    adjoint=None,
):
    """Integrate the equations of motion and return the states at times ``ts``.

    Pure and differentiable in every array of ``sat``, ``orbit`` and ``ic``; vmappable. It reports
    no progress (it runs under ``jit``, ``grad`` and ``vmap``); ``simulate`` does.

    **Arguments:**

    - `sat`, `orbit`, `ic`: the model and its initial conditions.
    - `ts`: increasing save times (s) from 0; the integration runs from 0 to ``ts[-1]``.
    - `settings`: the integrator's ``SolverSettings`` (static; default ``SolverSettings()``),
      the way to pass solver settings; `rtol`, `atol`, `solver`, `max_steps` are shorthand
      that, where given, overrides its fields (``resolve_settings``).
    - `torque_law`: callable Module ``(t, state, dcm, coeffs, orbit) -> torque (3,)`` in N m,
      body axes (``flexsat.NoTorque``); ``None`` for no control torque.
    - `loads`: a tuple of ``flexsat.Load`` models (environment, controllers with states); their
      auxiliary states are appended to the state after the true anomaly.
    - `adjoint`: a diffrax adjoint; default ``RecursiveCheckpointAdjoint`` (checkpointed reverse
      mode).

    **Returns:** `(ys, result, num_steps)`: states (len(ts), 8 + 8n + M), diffrax's ``RESULTS`` code
    and the number of steps taken. Unreached saves are ``inf``.

    **Raises:** ``ValueError`` (one line, naming the field) for a model out of the constructors'
    ranges, a NaN, a wrong shape, or save times that are not finite or decrease; checked before
    tracing. Under ``jit`` or ``vmap`` the same checks run inside the program, and an invalid
    model fails with the field's message (``EquinoxRuntimeError``).
    """
    require_x64("solve")
    traced = check_model("solve", sat, orbit, ic) + check_save_times(ts)
    if traced:
        ts = guarded(jnp.asarray(ts, float), traced)
    settings = resolve_settings(settings, rtol=rtol, atol=atol, solver=solver, max_steps=max_steps)
    return _solve(sat, orbit, ic, ts, settings, torque_law, tuple(loads), adjoint)[:3]


def solve_with_error_ratio(
    sat, orbit, ic, ts, settings: SolverSettings, torque_law=None, loads=(), per_sample=False
):
    """``solve``'s `(ys, result, num_steps)` and the largest local error estimate of its steps
    relative to the tolerance (``ExpRK4``; NaN for the other solvers). `per_sample` (static):
    the call is vmapped with a model per sample (then the exponential solver's linear part is
    one per sample too, and its products are fused loops: ``_exponential._matvec``)."""
    return _solve(sat, orbit, ic, ts, settings, torque_law, tuple(loads), None, per_sample)


@eqx.filter_jit
def _solve(
    sat,
    orbit,
    ic,
    ts,
    settings: SolverSettings,
    torque_law,
    loads,
    adjoint,
    fused=False,
):
    params, y0, linear, minors0 = _problem(sat, orbit, ic, settings, torque_law, loads, fused)
    ts = jnp.asarray(ts, float)
    fixed = settings.fixed_steps
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        settings.diffrax_solver(linear),
        t0=0.0,
        t1=ts[-1],
        dt0=ts[-1] / fixed if fixed else None,
        y0=y0,
        args=params,
        # The exponential solver's state holds its largest local error ratio (``ExpRK4``).
        saveat=diffrax.SaveAt(ts=ts, solver_state=linear is not None),
        stepsize_controller=settings.stepsize_controller(),
        # Fixed steps: N steps, and one more for the rounding of t0 + k h at the end.
        max_steps=fixed + 1 if fixed else settings.max_steps,
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
        throw=False,
        event=_out_of_range_event(params, minors0),
    )
    ratio = sol.solver_state[1] if linear is not None else jnp.nan
    return sol.ys, sol.result, sol.stats["num_steps"], ratio


# Saves per batch of the derived outputs: the vectorised observables and Jacobi integral hold
# intermediates (inertia tensors, mass matrices) of several times a save's size, so long runs
# take them a batch at a time and the peak memory stays proportional to the output. 2048: a
# batch's intermediates are a few tens of MB at most, and 200,001 saves take no longer than
# with larger batches (about 1 s on 2 cores).
DERIVED_BATCH = 2048


@functools.partial(jax.jit, static_argnums=(3, 4))
def _derived_batch(coeffs: Coefficients, orbit: Orbit, ys, orientation: str, circular: bool):
    def one(y):
        obs = state_observables(coeffs, y, orientation)
        jac = jacobi_integral(coeffs, orbit, y) if circular else jnp.nan
        return obs, jac

    return jax.vmap(one)(ys)


def _derived(coeffs: Coefficients, orbit: Orbit, ys, orientation: str, circular: bool):
    """The observables and the Jacobi integral of every save (numpy): in one program up to
    ``DERIVED_BATCH`` saves, else a batch at a time (every batch of that shape, the last one
    padded, so that one compiled program serves them all)."""
    n = ys.shape[0]
    if n <= DERIVED_BATCH:
        out = _derived_batch(coeffs, orbit, jnp.asarray(ys), orientation, circular)
        return jax.tree_util.tree_map(np.asarray, out)
    # Each batch's values copied into arrays of the whole run's length as it is done (the
    # batches never exist all at once beside the result).
    whole = None
    for start in range(0, n, DERIVED_BATCH):
        batch = np.asarray(ys[start : start + DERIVED_BATCH])
        m = batch.shape[0]
        if m < DERIVED_BATCH:
            batch = np.concatenate([batch, np.repeat(batch[-1:], DERIVED_BATCH - m, axis=0)])
        out = _derived_batch(coeffs, orbit, jnp.asarray(batch), orientation, circular)
        if whole is None:
            whole = jax.tree_util.tree_map(lambda a: np.empty((n, *a.shape[1:]), a.dtype), out)

        def fill(dest, part, start=start, m=m):
            dest[start : start + m] = np.asarray(part)[:m]

        jax.tree_util.tree_map(fill, whole, out)
    return whole


class Trajectory(eqx.Module):
    """Results of ``simulate``; arrays along a leading time axis. ``to_xarray()`` exports them.

    Fields: `time` (s), `quaternion` (T, 4), `dcm` (T, 3, 3) C[i, j] = x_i . z_j, `pitch`, `yaw`,
    `roll` (rad), `omega` (T, 3) inertial body rates (rad/s, body axes), `modal_q` (T, 4n) (m),
    `modal_qdot` (T, 4n) (m/s), `tip_position` (T, 2, 3) body axes relative to the hub's centre
    of mass (m), `tip_deflection` (T, 2, 3) the same minus the undeformed tip, `jacobi` (T,) the
    orbiting-frame energy (J; NaN on elliptic orbits, where it is not defined),
    `true_anomaly` (T,) (rad), `aux` (T, M) the loads' auxiliary states, `num_steps`,
    `settings` (the run's ``SolverSettings``; its fields are also readable one by one:
    `rtol`, `atol`, `solver`, `max_steps`, `fixed_steps`) and the inputs.

    Built with ``settings=``; the single keywords ``rtol=``, ``atol=``, ``solver=``,
    ``max_steps=``, ``fixed_steps=`` are shorthand for it (``resolve_settings``).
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
    settings: SolverSettings = eqx.field(static=True)
    satellite: Satellite
    orbit: Orbit
    initial: InitialConditions
    config_toml: str = ""
    stats: str = ""  # the solver's: accepted and rejected steps, segments, result

    def __init__(self, *, settings: SolverSettings | None = None, **fields):
        shorthand = {k: fields.pop(k) for k in _SETTINGS_SHORTHAND if k in fields}
        self.settings = resolve_settings(settings, **shorthand)
        unknown = [k for k in fields if k not in _TRAJECTORY_FIELDS]
        if unknown:
            raise TypeError(f"Trajectory got unexpected keyword arguments: {', '.join(unknown)}")
        for name, value in fields.items():
            setattr(self, name, value)

    # The settings' fields one by one (read-only), as before the run held one object.
    rtol = property(lambda self: self.settings.rtol)
    atol = property(lambda self: self.settings.atol)
    solver = property(lambda self: self.settings.solver)
    max_steps = property(lambda self: self.settings.max_steps)
    fixed_steps = property(lambda self: self.settings.fixed_steps)

    def to_xarray(self):
        """An ``xarray.Dataset`` with dimension ``time`` (see ``flexsat.io``)."""
        return exported("trajectory.to_xarray")(self)


_SETTINGS_SHORTHAND = ("rtol", "atol", "solver", "max_steps", "fixed_steps")
_TRAJECTORY_FIELDS = frozenset(Trajectory.__dataclass_fields__)


def _failure_reason(result, coeffs, y_last, max_steps, solver="exprk4"):
    if result == diffrax.RESULTS.event_occurred:
        return (
            "the boom deformation left the range of the small-deformation (second-order) model: "
            "its mass matrix became (nearly) singular, or the state became non-finite"
        )
    if result == diffrax.RESULTS.max_steps_reached:
        hint = (
            "solver = 'dopri8' for rtol below 1e-10 or booms excited for the whole run"
            if solver in EXPONENTIAL_SOLVERS
            else "solver = 'exprk4' if the booms are stiff"
        )
        reason = (
            f"max_steps = {max_steps} reached (raise simulation.max_steps, loosen rtol/atol, or "
            f"use {hint})"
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


@contextlib.contextmanager
def _budget_as_integration_error():
    try:
        yield
    except BudgetError as err:
        raise IntegrationError(f"integration stopped early: {err}") from None


def _check_start(coeffs: Coefficients, ic: InitialConditions) -> None:
    """Refuse, before compiling, an initial deformation outside the model's range."""
    for name, v in (("attitude.modal_q", ic.q), ("attitude.modal_qdot", ic.qdot)):
        if v is not None:
            check_range(name, v)
    if ic.q is None:
        return
    q = np.asarray(ic.q, float)
    margin = float(_start_margin(coeffs, jnp.asarray(q)))
    if not margin >= MODEL_MARGIN:
        shown = np.array2string(q, precision=4, separator=", ", threshold=8)
        raise ValueError(
            f"attitude.modal_q = {shown}: outside the range of the small-deformation "
            "(second-order) model, whose mass matrix is not positive definite there (margin "
            f"{margin:.3g} of the undeformed booms'); start with smaller modal deflections"
        )


# Stability limits of the explicit solvers along the imaginary axis, h omega_max (generous:
# the controllers of the adaptive runs measured here settle at 3.6-3.9 for Dopri8); the
# exponential and implicit solvers have none.
_STABILITY_LIMIT = {"dopri8": 6.0, "dopri5": 4.0, "tsit5": 4.0}


def _check_budget(coeffs: Coefficients, settings: SolverSettings, duration_s: float) -> None:
    """Refuse, before compiling, a run whose step count the top bending frequency alone puts
    beyond ``max_steps`` (explicit solvers: their step is bounded by its stability)."""
    limit = _STABILITY_LIMIT.get(settings.solver)
    if limit is None or settings.fixed_steps:
        return
    a_inv_k = np.asarray(coeffs.a_inv) @ np.asarray(coeffs.k)
    omega_max = float(np.sqrt(max(np.max(np.linalg.eigvals(a_inv_k).real), 0.0)))
    needed = duration_s * omega_max / limit
    if needed > settings.max_steps:
        raise ValueError(
            f"simulation.max_steps = {settings.max_steps}: solver {settings.solver!r} needs at "
            f"least {needed:.3g} steps for this run (its stability bounds the step to "
            f"{limit:g} / {omega_max:.4g} rad/s, the top bending frequency); use solver = "
            "'exprk4' (steps set by accuracy), fewer booms.modes, or raise simulation.max_steps"
        )


def _warn_if_unstable(coeffs: Coefficients, orbit: Orbit, ic: InitialConditions, law) -> None:
    """Warn when the nominal orientation is an unstable equilibrium of the rigid satellite
    (closed-form gravity-gradient conditions; ``flexsat.modes`` gives the flexible analysis).

    Judged only where the conditions apply: circular orbit, no control torque, principal axes
    along the orbital frame."""
    if law is not None or float(orbit.eccentricity) != 0.0:
        return
    c_nom = nominal_dcm(ic.orientation)
    theta = np.asarray(inertia_tensor(coeffs, jnp.zeros(coeffs.n_coordinates)))
    inertia = c_nom.T @ theta @ c_nom  # orbital axes: z1 along track, z2 normal, z3 vertical
    i1, i2, i3 = np.diag(inertia)
    if np.abs(inertia - np.diag(np.diag(inertia))).max() > 1e-9 * np.trace(inertia):
        return
    k1, k3 = (i2 - i3) / i1, (i2 - i1) / i3
    pitch = k1 > k3
    roll_yaw = k1 * k3 > 0 and 1 + 3 * k1 + k1 * k3 > 4 * np.sqrt(k1 * k3)
    if not (pitch and roll_yaw):
        which = " and ".join(n for n, ok in (("pitch", pitch), ("roll-yaw", roll_yaw)) if not ok)
        warnings.warn(
            f"the nominal orientation {ic.orientation!r} is an unstable equilibrium ({which}; "
            f"inertia ratios k1 = {k1:.4g}, k3 = {k3:.4g}): the attitude will leave it "
            "(`flexsat modes` for the linear analysis)",
            UserWarning,
            stacklevel=3,
        )


def _anomaly_fraction(orbit: Orbit, duration_s: float):
    """Map the fraction of the run's time done to the fraction of its true-anomaly sweep done."""
    e = float(orbit.eccentricity)
    if e == 0.0:
        return None
    n = float(orbit.mean_motion)
    nu0 = float(orbit.true_anomaly)
    e0 = 2.0 * np.arctan2(np.sqrt(1 - e) * np.sin(nu0 / 2), np.sqrt(1 + e) * np.cos(nu0 / 2))
    m0 = e0 - e * np.sin(e0)

    def swept(m):  # true anomaly at mean anomaly m, unwrapped (revolutions counted)
        revs = np.round(m / (2 * np.pi))
        mm = m - 2 * np.pi * revs  # in [-pi, pi], where nu(mm) is continuous and in [-pi, pi]
        ecc = mm + e * np.sin(mm) if e < 0.8 else np.copysign(np.pi, mm)
        for _ in range(60):  # Newton on Kepler's equation
            ecc -= (ecc - e * np.sin(ecc) - mm) / (1 - e * np.cos(ecc))
        nu = 2.0 * np.arctan2(np.sqrt(1 + e) * np.sin(ecc / 2), np.sqrt(1 - e) * np.cos(ecc / 2))
        return 2 * np.pi * revs + nu

    start, total = swept(m0), swept(m0 + n * duration_s) - swept(m0)
    return lambda p: (swept(m0 + n * duration_s * p) - start) / total


def simulate(
    sat: Satellite,
    orbit: Orbit,
    ic: InitialConditions | None = None,
    *,
    duration_s: float | None = None,
    orbits: float | None = None,
    saves: int = 1001,
    settings: SolverSettings | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    solver: str | None = None,
    max_steps: int | None = None,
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
    - `settings` (the way to pass solver settings; `rtol`, `atol`, `solver`, `max_steps` are
      shorthand overriding its fields), `torque_law`, `loads`: see ``solve``.
    - `progress`: ``True`` for progress on stderr (a bar on a terminal, else a line every
      tenth of the run), or a callable taking each line of progress text.

    **Returns:** a ``Trajectory``.

    **Raises:** ``ValueError`` for bad input (a model out of the constructors' ranges, a NaN or a
    wrong shape, named in one line; a start outside the model's range, an explicit
    solver whose stability alone needs more than ``max_steps``; a call under ``jax.jit``,
    ``vmap`` or ``grad``, where ``solve`` is the function to use; ``PrecisionError`` if 64-bit
    JAX is off); ``IntegrationError`` if the solver fails or cannot finish within ``max_steps``,
    saying the time reached and why; ``KeyboardInterrupt`` within a fraction of a second of a
    Ctrl-C, also while XLA integrates.

    Warns (``UserWarning``) when the nominal orientation is an unstable equilibrium of the rigid
    satellite (the classical gravity-gradient stability conditions on its inertia).
    """
    require_x64("simulate")
    refuse_traced(
        "simulate",
        "use flexsat.solve there (pure, differentiable and vmappable; simulate checks and "
        "reports on the host)",
        sat,
        orbit,
        ic,
        duration_s,
        orbits,
        saves,
    )
    ic = InitialConditions() if ic is None else ic
    check_model("simulate", sat, orbit, ic)
    duration_s = run_length_s(orbit, duration_s=duration_s, orbits=orbits, saves=saves)
    settings = resolve_settings(settings, rtol=rtol, atol=atol, solver=solver, max_steps=max_steps)
    ts = np.linspace(0.0, float(duration_s), int(saves))
    coeffs = coefficients(sat)
    _check_start(coeffs, ic)
    _check_budget(coeffs, settings, duration_s)
    _warn_if_unstable(coeffs, orbit, ic, torque_law)
    report = reporter(progress, "simulate", percent=True)
    host = HostMonitor(duration_s, settings.max_steps, _anomaly_fraction(orbit, duration_s), report)
    with _budget_as_integration_error(), host:
        ys, result, counts = _integrate_in_segments(
            sat, orbit, ic, ts, settings, torque_law, tuple(loads), host
        )
        num_steps = int(counts[0])
    finite = np.all(np.isfinite(ys), axis=1)
    if result != diffrax.RESULTS.successful or not finite.all():
        n_ok = int(np.argmin(finite)) if not finite.all() else len(ts)
        t_reached = ts[n_ok - 1] if n_ok > 0 else 0.0
        y_last = ys[n_ok - 1] if n_ok > 0 else None
        reason = (
            _failure_reason(result, coeffs, y_last, settings.max_steps, settings.solver)
            if result != diffrax.RESULTS.successful
            else "the state became non-finite"
        )
        raise IntegrationError(
            f"integration failed after t = {t_reached:.6g} s of {duration_s:.6g} s "
            f"(last good save {n_ok} of {len(ts)}): {reason}"
        )
    circular = bool(float(orbit.eccentricity) == 0.0)
    obs, jac = _derived(coeffs, orbit, ys, ic.orientation, circular)
    _return_freed_memory()  # the batches' buffers
    big_n = sat.n_coordinates
    return Trajectory(
        time=ts,
        quaternion=ys[:, 0:4],
        dcm=obs["dcm"],
        pitch=obs["pitch"],
        yaw=obs["yaw"],
        roll=obs["roll"],
        omega=ys[:, 4:7],
        modal_q=ys[:, 7 : 7 + big_n],
        modal_qdot=ys[:, 7 + big_n : 7 + 2 * big_n],
        tip_position=obs["tip_position"],
        tip_deflection=obs["tip_deflection"],
        jacobi=np.asarray(jac),
        true_anomaly=ys[:, 7 + 2 * big_n],
        aux=ys[:, 8 + 2 * big_n :],
        num_steps=int(num_steps),
        settings=settings,
        satellite=sat,
        orbit=orbit,
        initial=ic,
        config_toml=config_toml,
        stats=(
            f"{int(counts[1])} accepted, {int(counts[2])} rejected, in {host.calls} "
            f"segment{'s' if host.calls != 1 else ''}; result: {result}"
        ),
    )
