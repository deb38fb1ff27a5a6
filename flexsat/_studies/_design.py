"""Design: gradient-based sizing of the booms (length, tip mass; optionally EJ, mounting angle).

Problem: minimize f(x) / f(x0) subject to g_i(x) <= 0 and bounds, where x are the design
variables and f one of ``OBJECTIVES`` over a run of K orbits (typically eccentric, where the orbit
forces the libration):

- ``rms_pointing``: sqrt(mean(pitch^2 + yaw^2 + roll^2)) (rad);
- ``peak_pointing``: max over the saves of sqrt(pitch^2 + yaw^2 + roll^2) (rad);
- ``tip_deflection``: RMS magnitude of the boom-tip deflection (m;
  ``_observables.rms_tip_deflection``).

The boom's mass per metre is held at its material value (the start's ``mass / length``), so a
longer boom is heavier. Constraints (each optional, normalized to O(1)):

- mass budget: total mass / budget - 1 <= 0;
- frequency ratio: 1 - omega_b / (ratio n) <= 0, with omega_b the first boom bending frequency
  (the fourth natural frequency: the three lowest are the libration modes when the booms are
  stiffer than the orbit) and n the mean motion.

Constraint method: the augmented Lagrangian (Powell-Hestenes-Rockafellar) for inequalities,
L = f + sum_i [max(0, lambda_i + rho g_i)^2 - lambda_i^2] / (2 rho), minimized by L-BFGS or Adam
in the transformed space of ``flexsat._numerics._parameters`` (log space; bounds by a logistic map, so they
hold at every iterate), then lambda_i <- max(0, lambda_i + rho g_i) and rho grows while the
violation does not shrink. It converges to a KKT point with exact multipliers and without the
ill-conditioning of a pure penalty; the multipliers say which constraints are active.
"""

from __future__ import annotations

import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics._inputs import check_model
from .._numerics._parameters import (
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
from .._physics._observables import observables, rms_tip_deflection
from ._optim import init_state, optimizer_by_name, optimizer_step
from .._numerics._progress import reporter
from ._sensitivity import natural_frequencies

OBJECTIVES = ("rms_pointing", "peak_pointing", "tip_deflection")
_OBJECTIVE_UNITS = {"rms_pointing": "rad", "peak_pointing": "rad", "tip_deflection": "m"}
DESIGN_VARIABLES = ("length", "tip_mass", "bending_stiffness", "mount_angle")


def objective_of_observables(name: str, obs: dict):
    """The design objective `name` (one of ``OBJECTIVES``, module docstring) of a run's
    observables `obs` (``observables``: ``pitch``, ``yaw``, ``roll`` (T,) rad,
    ``tip_deflection`` (T, 2, 3) m); a scalar, rad or m."""
    if name == "tip_deflection":
        return rms_tip_deflection(obs["tip_deflection"])
    ang2 = obs["pitch"] ** 2 + obs["yaw"] ** 2 + obs["roll"] ** 2
    return jnp.sqrt(jnp.mean(ang2) if name == "rms_pointing" else jnp.max(ang2))


class DesignProblem(eqx.Module):
    """The design problem: objective and constraints as pure functions of the design vector x.

    Build with ``design_problem``; ``objective(x)`` (the raw objective, SI), ``constraints(x)``
    (normalized g, <= 0 feasible), ``model(x)``.
    """

    base: tuple
    params: tuple = eqx.field(static=True)
    objective_name: str = eqx.field(static=True)
    ts: jax.Array
    mass_per_length: jax.Array
    mass_budget: jax.Array | None
    frequency_ratio: jax.Array | None
    settings: SolverSettings = eqx.field(static=True)

    def model(self, x):
        model = set_vector(self.base, self.params, x)
        sat = model[0]
        sat = eqx.tree_at(lambda s: s.booms.mass, sat, self.mass_per_length * sat.booms.length)
        return (sat, model[1], model[2])

    def objective(self, x):
        sat, orbit, ic = self.model(x)
        ys, result, _ = solve(sat, orbit, ic, self.ts, settings=self.settings)
        obs = observables(coefficients(sat), ys, ic.orientation)
        val = objective_of_observables(self.objective_name, obs)
        return jnp.where(result == diffrax.RESULTS.successful, val, jnp.inf)

    def first_bending_frequency(self, x):
        sat, orbit, ic = self.model(x)
        return natural_frequencies(sat, orbit, ic.orientation)[3]

    def constraints(self, x):
        sat, orbit, _ = self.model(x)
        g = []
        if self.mass_budget is not None:
            g.append(sat.total_mass / self.mass_budget - 1.0)
        if self.frequency_ratio is not None:
            n_rate = orbit.mean_motion
            g.append(1.0 - self.first_bending_frequency(x) / (self.frequency_ratio * n_rate))
        return jnp.stack(g) if g else jnp.zeros(0)

    @property
    def constraint_names(self) -> list[str]:
        out = []
        if self.mass_budget is not None:
            out.append("mass_budget")
        if self.frequency_ratio is not None:
            out.append("frequency_ratio")
        return out


def check_design_names(objective: str, variables) -> list[str]:
    """The design `variables` (a comma-separated string or a sequence) as a list, after checking
    them and `objective` against ``DESIGN_VARIABLES`` and ``OBJECTIVES`` (also the ``[design]``
    table's check, ``parse_config``).

    **Raises:** ``ValueError`` (one line naming the key) for an unknown objective or variable.
    """
    if objective not in OBJECTIVES:
        raise ValueError(
            f"design.objective = {objective!r}: must be one of {', '.join(OBJECTIVES)}"
        )
    if isinstance(variables, str):
        variables = [s.strip() for s in variables.split(",") if s.strip()]
    for v in variables:
        if v not in DESIGN_VARIABLES:
            raise ValueError(
                f"design.variables: {v!r} is not a design variable ({', '.join(DESIGN_VARIABLES)})"
            )
    return list(variables)


def design_problem(
    sat,
    orbit,
    ic=None,
    *,
    variables=("length", "tip_mass"),
    objective: str = "rms_pointing",
    orbits: float = 1.0,
    saves: int = 101,
    mass_budget: float | None = None,
    min_frequency_ratio: float | None = None,
    settings: SolverSettings | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    solver: str | None = None,
) -> DesignProblem:
    """The ``DesignProblem`` of a model (see the module docstring for the terms).

    `settings`: the solver's ``SolverSettings`` (default ``SolverSettings()``), the way to pass
    solver settings; `rtol`, `atol`, `solver` are shorthand that, where given, overrides its
    fields (``resolve_settings``).

    **Raises:** ``ValueError`` for an unknown objective or variable, or a non-positive budget,
    ratio or run length.
    """
    require_x64("design_problem")
    model = model_tuple(sat, orbit, ic)
    check_model("design_problem", *model)
    variables = check_design_names(objective, variables)
    prm = parse_parameters(variables, model)
    for name, v in (
        ("design.mass_budget", mass_budget),
        ("design.min_frequency_ratio", min_frequency_ratio),
        ("design.orbits", orbits),
    ):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r}: must be finite and > 0")
    if isinstance(saves, bool) or int(saves) < 2:
        raise ValueError(f"design.saves = {saves!r}: must be an integer >= 2")
    ts = jnp.linspace(0.0, float(orbits) * float(orbit.period), int(saves))
    return DesignProblem(
        base=model,
        params=tuple(prm),
        objective_name=objective,
        ts=ts,
        mass_per_length=sat.booms.mass / sat.booms.length,
        mass_budget=None if mass_budget is None else jnp.asarray(float(mass_budget)),
        frequency_ratio=None
        if min_frequency_ratio is None
        else jnp.asarray(float(min_frequency_ratio)),
        settings=resolve_settings(settings, rtol=rtol, atol=atol, solver=solver),
    )


def _lagrangian(z, transform, problem: DesignProblem, f0, lam, rho):
    x = transform.to_physical(z)
    f = problem.objective(x) / f0
    g = problem.constraints(x)
    pen = jnp.sum(jnp.maximum(0.0, lam + rho * g) ** 2 - lam**2) / (2.0 * rho)
    return f + pen


@eqx.filter_jit
def _step(opt, z, state, transform, problem, f0, lam, rho, is_lbfgs):
    def f(zz):
        return _lagrangian(zz, transform, problem, f0, lam, rho)

    return optimizer_step(opt, z, state, f, is_lbfgs)


@eqx.filter_jit
def _evaluate(problem: DesignProblem, x):
    return problem.objective(x), problem.constraints(x)


@dataclasses.dataclass(frozen=True)
class DesignResult:
    """The outcome of ``design``: `labels`, `initial`, `optimum` (design vectors, SI),
    `objective_initial`, `objective_optimum`, `constraint_names`, `constraints` (g at the
    optimum, <= 0 feasible), `multipliers` (> 0: active), `active` (names of the active
    constraints and bounds), `history` (objective / objective_initial per iteration),
    `violation_history`, `converged`, `message`, `model` ((sat, orbit, ic) at the optimum)."""

    labels: list
    initial: np.ndarray
    optimum: np.ndarray
    objective_initial: float
    objective_optimum: float
    constraint_names: list
    constraints: np.ndarray
    multipliers: np.ndarray
    active: list
    history: list
    violation_history: list
    converged: bool
    message: str
    model: tuple
    total_mass: float
    active_bounds: list = dataclasses.field(default_factory=list)
    projected_gradient: float = float("nan")
    objective_name: str = ""
    violation_initial: float = 0.0

    def as_dict(self) -> dict:
        obj_unit = _OBJECTIVE_UNITS.get(self.objective_name, "?")
        return {
            "variables": {
                lab: {"initial": float(a), "optimum": float(b)}
                for lab, a, b in zip(self.labels, self.initial, self.optimum)
            },
            "objective_initial": self.objective_initial,
            "objective_optimum": self.objective_optimum,
            "constraints": {
                n: {"g": float(g), "multiplier": float(m)}
                for n, g, m in zip(self.constraint_names, self.constraints, self.multipliers)
            },
            "active": list(self.active),
            "total_mass_kg": self.total_mass,
            "active_bounds": list(self.active_bounds),
            "projected_gradient": self.projected_gradient,
            "history": [float(h) for h in self.history],
            "violation_history": [float(v) for v in self.violation_history],
            "converged": self.converged,
            "message": self.message,
            "objective": self.objective_name,
            "units": {
                "variables": {lab: unit_of(lab) for lab in self.labels},
                "objective_initial": obj_unit,
                "objective_optimum": obj_unit,
                "constraints.g": "1 (normalized: <= 0 feasible)",
                "constraints.multiplier": "1",
                "total_mass_kg": "kg",
                "history": "1 (objective / objective_initial)",
                "violation_history": "1 (max normalized g, 0 when feasible)",
                "projected_gradient": "1 (max over variables of |dL/dx| x scale, L normalized)",
            },
        }


def projected_gradient(
    transform, z, grad_z, x, bounds, labs, near: float = 1e-3, pinned: float = 1e-2
):
    """The stationarity measure of a bounded design point and the bounds it sits on.

    The optimizer works in the transformed space z (log and logistic maps), where the gradient
    of the (augmented) Lagrangian vanishes at a bound whatever the physics wants; so the gradient
    is taken back to the physical variables, dL/dx = (dL/dz) / (dx/dz), and projected: a
    component that pushes a variable out through a bound it sits on (within `near` of the
    bound's span) is zeroed. A variable within `pinned` of a bound's span that the gradient
    pushes out through it counts as on the bound too: the logistic map slows the iterates as
    they approach it, so they stall short of it. The measure is max_i |dL/dx_i| s_i, with s_i
    the span of the
    bounds (or |x_i| unbounded), so it is the change of L (normalized by the start's objective)
    across the allowed range.

    **Returns:** `(measure, on_bounds)`, `on_bounds` e.g. ``["length >= 5", "tip_mass >= 0.5"]``.
    """
    dxdz = np.asarray(jax.jvp(transform.to_physical, (z,), (jnp.ones_like(z),))[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        gx = np.where(np.abs(dxdz) > 0, grad_z / dxdz, 0.0)
    gx = np.where(np.isfinite(gx), gx, 0.0)
    scale = np.maximum(np.abs(x), 1e-12)
    on_bounds = []
    for i, lab in enumerate(labs):
        for key, (lo, hi) in (bounds or {}).items():
            if key != lab:
                continue
            span = (hi - lo) if lo is not None and hi is not None else abs(x[i])
            scale[i] = span
            # Descent goes along -dL/dx: out through the lower bound when dL/dx > 0.
            d_lo = x[i] - lo if lo is not None else np.inf
            d_hi = hi - x[i] if hi is not None else np.inf
            at_lo = d_lo <= near * span or (d_lo <= pinned * span and gx[i] > 0)
            at_hi = d_hi <= near * span or (d_hi <= pinned * span and gx[i] < 0)
            if at_lo and gx[i] >= 0:
                on_bounds.append(f"{lab} >= {lo:g}")
                gx[i] = 0.0
            elif at_hi and gx[i] <= 0:
                on_bounds.append(f"{lab} <= {hi:g}")
                gx[i] = 0.0
    return float(np.max(np.abs(gx) * scale, initial=0.0)), on_bounds


def design(
    problem: DesignProblem,
    *,
    bounds: dict | None = None,
    optimizer: str = "lbfgs",
    learning_rate: float = 0.02,
    inner_steps: int = 30,
    outer_steps: int = 8,
    rho: float = 10.0,
    tol: float = 1e-4,
    gtol: float = 1e-3,
    progress=False,
) -> DesignResult:
    """Solve a ``DesignProblem`` by the augmented Lagrangian (see the module docstring).

    **Arguments:** `bounds` {variable: (lo, hi)}; `optimizer` ``"lbfgs"`` or ``"adam"``;
    `inner_steps` iterations per subproblem; `outer_steps` multiplier updates; `rho` the initial
    penalty; `tol` feasibility (max g) and step (relative change of x) tolerance; `gtol` the
    stationarity tolerance on the projected gradient (``projected_gradient``); `progress`
    ``True`` for a line per iteration on stderr (outer and inner iteration, the augmented
    objective, the constraint violation), or a callable taking that line.

    **Returns:** a ``DesignResult``: ``converged`` only when the point is feasible, the steps
    have stalled and the projected gradient of the Lagrangian is below `gtol` (a point on its
    bounds is stationary when the gradient only pushes it further out; those bounds are listed
    in ``active_bounds``, in ``active`` and in the message). Otherwise ``converged = False`` with
    a message; the last feasible-most point is returned.
    """
    require_x64("design")
    check_model("design", *problem.base)
    x0 = np.asarray(get_vector(problem.base, problem.params))
    transform = make_transform(problem.params, x0, bounds)
    opt = optimizer_by_name(optimizer, float(learning_rate))
    is_lbfgs = optimizer == "lbfgs"
    f0_val, g0 = _evaluate(problem, jnp.asarray(x0))
    f0 = float(f0_val)
    if not np.isfinite(f0) or f0 <= 0:
        raise ValueError(f"design: the objective at the start is {f0}; cannot normalize by it")
    n_g = len(problem.constraint_names)
    lam = jnp.zeros(n_g)
    rho_v = float(rho)
    z = transform.to_internal(jnp.asarray(x0))
    history, viol_hist = [], []
    converged, message = False, f"outer_steps = {outer_steps} reached"
    prev_x = x0
    prev_viol = np.inf
    grad = jnp.zeros_like(z)
    pg = np.inf
    on_bounds: list = []
    report = reporter(progress, "design", total=int(outer_steps) * int(inner_steps), compiling=True)
    for outer in range(int(outer_steps)):
        state = init_state(opt, z)
        for inner in range(int(inner_steps)):
            z_new, state, value, grad = _step(
                opt,
                z,
                state,
                transform,
                problem,
                jnp.asarray(f0),
                lam,
                jnp.asarray(rho_v),
                is_lbfgs,
            )
            if report is not None:
                report(
                    f"outer {outer + 1}/{outer_steps} inner {inner + 1}: augmented objective "
                    f"{float(value):.6g} (last violation {prev_viol if outer else float('nan'):.3g})"
                )
            if not np.isfinite(float(value)):
                break
            z = z_new
            if float(jnp.max(jnp.abs(grad))) < 1e-9:
                break
        x = transform.to_physical(z)
        fx, g = _evaluate(problem, x)
        g = np.asarray(g)
        history.append(float(fx) / f0)
        viol = float(np.max(g, initial=0.0))
        viol_hist.append(viol)
        if report is not None:  # an outer step whose inner loop ended early: on to the next
            report.update(
                (outer + 1) * int(inner_steps),
                f"outer {outer + 1}/{outer_steps} done: objective {float(fx) / f0:.6g} "
                f"(of the start's), constraint violation {viol:.3g}",
            )
        lam = jnp.maximum(0.0, lam + rho_v * jnp.asarray(g))
        x_np = np.asarray(x)
        step = float(np.max(np.abs(x_np - prev_x) / np.maximum(np.abs(prev_x), 1e-12)))
        prev_x = x_np
        pg, on_bounds = projected_gradient(
            transform, z, np.asarray(grad), np.asarray(x), bounds, labels(problem.params)
        )
        if viol <= tol and step <= tol:
            if pg <= gtol:
                converged, message = True, "feasible and stationary (projected gradient)"
            else:
                message = (
                    f"the steps stalled, but the projected gradient {pg:.3g} > {gtol:g}: "
                    "not a stationary point"
                )
            break
        if viol > 0.25 * prev_viol:
            rho_v *= 4.0
        prev_viol = viol
    if report is not None:
        report.finish(f"finished: {message}")  # converged early: the bar to its end
        report.close()
    x = transform.to_physical(z)
    fx, g = _evaluate(problem, x)
    g = np.asarray(g)
    lam = np.asarray(lam)
    labs = labels(problem.params)
    active = [n for n, gi, li in zip(problem.constraint_names, g, lam) if li > 0 or gi > -tol]
    active += [b for b in on_bounds if b not in active]
    if on_bounds:
        message += "; on bounds: " + ", ".join(on_bounds)
    model = problem.model(x)
    return DesignResult(
        labels=labs,
        initial=x0,
        optimum=np.asarray(x),
        objective_initial=f0,
        objective_optimum=float(fx),
        constraint_names=problem.constraint_names,
        constraints=g,
        multipliers=lam,
        active=active,
        history=history,
        violation_history=viol_hist,
        converged=converged,
        message=message,
        model=model,
        total_mass=float(model[0].total_mass),
        active_bounds=on_bounds,
        projected_gradient=float(pg),
        objective_name=problem.objective_name,
        violation_initial=float(np.max(np.asarray(g0), initial=0.0)),
    )


def evaluate(problem: DesignProblem, x) -> tuple[float, np.ndarray]:
    """(objective, constraints) at a design vector x (SI): for grid scans and checks."""
    require_x64("evaluate_design")
    f, g = _evaluate(problem, jnp.asarray(x, float))
    return float(f), np.asarray(g)


__all__ = [
    "DESIGN_VARIABLES",
    "OBJECTIVES",
    "check_design_names",
    "DesignProblem",
    "projected_gradient",
    "DesignResult",
    "design",
    "design_problem",
    "evaluate",
]
