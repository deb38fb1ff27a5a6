"""The (4n+3)-DOF equations of motion: mass matrix, forces and the ODE vector field.

Unknowns: the body's inertial angular velocity w (body axes, rad/s) and the N = 4n modal
coordinates q (m). With T = 1/2 z.M(q).z, z = (w, q'),

    M(q) = [[Theta(q), G(q)], [G(q)^T, A]],

(``_coefficients``) and V = V_gravity + 1/2 q.K q, Lagrange's equations in the quasi-velocities
w (Euler-Poincare form for the rotation; seed (1.14)-(1.15)) read

    Theta w' + G q'' = tau_g + M^C - Theta' w - G' q' - w x (Theta w + G q'),
    G^T w' + A q''  = dT/dq - dV/dq - G'^T w - D q',

with Theta' = sum_k q'_k dTheta/dq_k, dT/dq_k = 1/2 w.dTheta/dq_k.w + w.dG/dq_k q',
tau_g = (3 mu / r^3) k x Theta(q) k the gravity-gradient torque (seed (2.16)-(2.18)),
dV_g/dq_k = (mu / 2 r^3)(3 k.dTheta/dq_k.k - tr dTheta/dq_k) the gravity generalized forces with
the geometric stiffness of the foreshortening (seed (2.21)-(2.22)), K q the elastic forces
(2.24)-(2.26) and D q' the modal damping from the decrements. k = C z3 is the unit radius vector in
body axes. These are exact Lagrange equations of the second-order energies, so the Jacobi
integral is conserved exactly on circular orbits without damping.

State vector y (flat, float64): [quaternion (4), w (3), q (N), q' (N), true anomaly nu (1),
auxiliary states of the loads (M)]. M = 0 unless an environment or controller model with states
of its own (a boom's thermal lag, say) is switched on; see ``AbstractLoad``. Torque laws
(``AbstractTorqueLaw``) give the control torque M^C.

The hot path (``accelerations``) regroups the precomputed tensors so that everything linear in
q is one matrix-vector product and everything linear in q' another (the quadratic terms as
q . (Theta2 q)), with the constant A^-1 folded into the rows, and solves the (3+N) system by its
block structure (a 3x3 Schur complement inverted in closed form): no general linear algebra.
``forces`` and ``solve_accelerations`` are the same equations in their textbook grouping (the
right-hand side f, then the solve), kept as the reference the hot path is tested against.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from equinox import AbstractClassVar

from ._attitude import dcm_from_quat, quat_rate
from ._coefficients import _SYM6_WEIGHT, Coefficients
from ._orbit import Orbit


class State(eqx.Module):
    """A view of the flat state vector. `quaternion` (4,), `omega` (3,) inertial body rates
    (rad/s, body axes), `q` (N,) modal coordinates (m), `qdot` (N,), `true_anomaly` (rad),
    `aux` (M,) the loads' auxiliary states (empty by default)."""

    quaternion: jax.Array
    omega: jax.Array
    q: jax.Array
    qdot: jax.Array
    true_anomaly: jax.Array
    aux: jax.Array | None = None


def split_state(y, n_coordinates: int) -> State:
    big_n = n_coordinates
    return State(
        y[0:4],
        y[4:7],
        y[7 : 7 + big_n],
        y[7 + big_n : 7 + 2 * big_n],
        y[7 + 2 * big_n],
        y[8 + 2 * big_n :],
    )


def join_state(s: State):
    aux = jnp.zeros(0, s.omega.dtype) if s.aux is None else s.aux
    return jnp.concatenate(
        [s.quaternion, s.omega, s.q, s.qdot, jnp.atleast_1d(s.true_anomaly), aux]
    )


class AbstractTorqueLaw(eqx.Module):
    """Base class of the guidance/damping torque laws M^C.

    A torque law is a callable (an ``eqx.Module``, so that its gains are differentiable)
    ``(t, state, dcm, coeffs, orbit) -> torque (3,)`` (N m, body axes): `state` a ``State``,
    `dcm` the orbital-to-body matrix, `coeffs` the satellite's ``Coefficients`` and `orbit` its
    ``Orbit``: every model quantity a law needs comes from these arguments. Subclasses are final
    and implement ``__call__``; any callable of that signature is accepted where a law is.
    """

    @abc.abstractmethod
    def __call__(self, t, state: State, dcm, coeffs, orbit):
        """**Returns:** the torque (3,) (N m, body axes)."""


class NoTorque(AbstractTorqueLaw):
    """The default torque law M^C = 0 (see ``AbstractTorqueLaw``)."""

    def __call__(self, t, state: State, dcm, coeffs, orbit):
        return jnp.zeros(3, state.omega.dtype)


class SumTorque(AbstractTorqueLaw):
    """The sum of several torque laws ``(t, state, dcm, coeffs, orbit) -> torque (3,)``."""

    laws: tuple

    def __call__(self, t, state: State, dcm, coeffs, orbit):
        return sum((law(t, state, dcm, coeffs, orbit) for law in self.laws), jnp.zeros(3))


def torque_law_or_none(law):
    """`law` as a torque law ``(t, state, dcm, coeffs, orbit) -> torque``: ``NoTorque`` for
    ``None``, else `law` itself."""
    return NoTorque() if law is None else law


class AbstractLoad(eqx.Module):
    """Base class of the optional external-load models (environment torques, generalized forces
    on the bending coordinates, controllers with states of their own).

    A load contributes a torque (N m, body axes) to the attitude equation and a generalized
    force (N, per modal coordinate) to the bending equations, and may carry `n_aux` auxiliary
    states of its own (appended to the state vector after the true anomaly, in the order of
    ``Params.loads``) with their time derivatives. Subclasses are final: they set the class
    attribute `n_aux` and implement ``initial_aux`` and ``__call__``. Everything must be pure
    JAX (jit-, vmap- and grad-friendly).
    """

    n_aux: AbstractClassVar[int]  # number of auxiliary states (a class attribute)

    @abc.abstractmethod
    def initial_aux(self, coeffs, orbit):
        """The auxiliary states at t = 0, shape (n_aux,)."""

    @abc.abstractmethod
    def __call__(self, t, state: State, aux, dcm, coeffs, orbit):
        """**Returns:** `(torque (3,), generalized_force (N,), aux_dot (n_aux,))`."""


# The public name of the load base class (``flexsat.Load``).
Load = AbstractLoad


def loads_initial_aux(loads, coeffs, orbit):
    """The concatenated initial auxiliary states of a tuple of loads, shape (M,)."""
    parts = [jnp.asarray(load.initial_aux(coeffs, orbit), float).reshape(-1) for load in loads]
    return jnp.concatenate(parts) if parts else jnp.zeros(0)


def _apply_loads(loads, t, s: State, dcm, c, orbit):
    """Sum of the loads' torques and generalized forces, and their aux-state derivatives."""
    torque = jnp.zeros(3, s.omega.dtype)
    fq = jnp.zeros_like(s.q)
    aux_dots = []
    start = 0
    for load in loads:
        m = int(load.n_aux)
        aux = s.aux[start : start + m]
        tq, f, ad = load(t, s, aux, dcm, c, orbit)
        torque = torque + tq
        fq = fq + f
        aux_dots.append(jnp.asarray(ad, float).reshape(m))
        start += m
    aux_dot = jnp.concatenate(aux_dots) if aux_dots else jnp.zeros(0, s.omega.dtype)
    return torque, fq, aux_dot


_SYM3_FROM_6 = np.array([0, 3, 4, 3, 1, 5, 4, 5, 2])  # SYM6 entries -> row-major 3x3
_SYM6_EYE = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])  # the identity's SYM6 entries


def _sym3(v6):
    """The symmetric 3x3 matrix of its 6 entries in ``SYM6`` order."""
    return v6[_SYM3_FROM_6].reshape(3, 3)


def _sym_outer6(u, v):
    """The ``SYM6`` entries of u v^T (3-vectors), by static slices."""
    return jnp.concatenate([u * v, u[:1] * v[1:], u[1:2] * v[2:]])


def _energy_weights6(w, k, mu_r3):
    """The ``SYM6`` entries of W = w w^T / 2 - (mu / 2 r^3)(3 k k^T - E), whose contraction
    W : dTheta/dq_k is the part of dT/dq_k - dV_g/dq_k that comes through Theta(q)."""
    return 0.5 * _sym_outer6(w, w) - (0.5 * mu_r3) * (3.0 * _sym_outer6(k, k) - _SYM6_EYE)


def _pairs(u, v):
    """u_k v_l for the pairs k <= l in ``np.triu_indices`` order (the packed quadratic
    monomials); static slices rather than a gather, so it fuses into one elementwise kernel."""
    return jnp.concatenate([u[k] * v[k:] for k in range(u.shape[0])])


def inertia_tensor(c: Coefficients, q):
    """Theta(q), the inertia tensor about the deformed satellite's centre of mass (kg m^2)."""
    return _sym3(c.theta0_6 + c.lin_rows[:6] @ q + c.quad_rows @ _pairs(q, q))


def coupling_matrix(c: Coefficients, q):
    """G(q) (3, N), the attitude-flexure inertia coupling."""
    big_n = q.shape[0]
    return c.g0 + (c.lin_rows[6:] @ q).reshape(3, big_n)


def mass_matrix(c: Coefficients, q):
    """The (3+N) x (3+N) generalized mass matrix M(q) for z = (w, q')."""
    th = inertia_tensor(c, q)
    g = coupling_matrix(c, q)
    return jnp.block([[th, g], [g.T, c.a]])


def _inv3(s):
    """Closed-form inverse of a 3x3 matrix (batched-friendly; no LAPACK call)."""
    cof = jnp.stack(
        [
            jnp.cross(s[1], s[2]),
            jnp.cross(s[2], s[0]),
            jnp.cross(s[0], s[1]),
        ]
    )  # rows: cofactors -> adjugate^T
    det = s[0] @ cof[0]
    return cof.T / det


def gravity_parameters(orbit: Orbit, nu):
    """(mu / r^3, nu') at true anomaly nu."""
    r = orbit.radius(nu)
    return orbit.mu / r**3, orbit.true_anomaly_rate(nu)


def forces(c: Coefficients, w, q, qd, k, mu_r3, torque):
    """Right-hand side f = (f_w, f_q) of M(q) z' = f.

    **Arguments:** coefficients; `w` (3,) inertial body rate; `q`, `qd` (N,); `k` (3,) unit
    radius vector in body axes; `mu_r3` = mu / r^3 (1/s^2); `torque` (3,) control torque (N m).

    **Returns:** `(f_w (3,), f_q (N,), theta (3, 3), g (3, N))`; the last two are M(q)'s blocks.
    """
    big_n = q.shape[0]
    # Constant matrices times state monomials: three small matrix products in all.
    lin = c.lin_rows @ jnp.stack([q, qd], axis=1)  # (6 + 3N, 2)
    quad = c.quad_rows @ jnp.stack([_pairs(q, q), _pairs(q, qd) + _pairs(qd, q)], axis=1)  # (6, 2)
    th = _sym3(c.theta0_6 + lin[:6, 0] + quad[:, 0])
    thdot = _sym3(lin[:6, 1] + quad[:, 1])  # sum_k dTheta/dq_k q'_k
    g = c.g0 + lin[6:, 0].reshape(3, big_n)  # G(q)
    gdot = lin[6:, 1].reshape(3, big_n)  # G'(q) = sum_k q'_k G1_k
    h = _mv(th, w) + _mv(g, qd)
    tau_g = 3.0 * mu_r3 * jnp.cross(k, _mv(th, k))
    f_w = tau_g + torque - _mv(thdot, w) - _mv(gdot, qd) - jnp.cross(w, h)
    # dT/dq - dV_g/dq through Theta is W : dTheta/dq_k, W = w w^T / 2 - (mu/2r^3)(3 k k^T - E)
    # (its 6 independent entries; the weights of the off-diagonal ones are in fq_matrix); the
    # q'-terms combine into the gyroscopic matrix (dG/dq_k q').w - G'^T w.
    w6 = _energy_weights6(w, k, mu_r3)
    feats = jnp.concatenate(
        [w6, (q[:, None] * w6[None, :]).reshape(-1), (w[:, None] * qd[None, :]).reshape(-1), q, qd]
    )
    f_q = c.fq_matrix @ feats
    return f_w, f_q, th, g


def _mv(a, x):
    """Small matrix-vector product as a fused multiply-reduce (no dot kernel; fast under vmap)."""
    return jnp.sum(a * x, axis=-1)


def solve_accelerations(c: Coefficients, f_w, f_q, th, g):
    """Solve M(q) (w', q'') = (f_w, f_q) by the Schur complement on the 3x3 attitude block."""
    xf = c.a_inv @ jnp.concatenate([g.T, f_q[:, None]], axis=1)  # A^-1 [G^T | f_q], (N, 4)
    gx = jnp.sum(g[:, :, None] * xf[None, :, :], axis=1)  # G A^-1 [G^T | f_q], (3, 4)
    schur = th - gx[:, :3]
    wdot = _mv(_inv3(schur), f_w - gx[:, 3])
    qdd = xf[:, 3] - _mv(xf[:, :3], wdot)
    return wdot, qdd


def _theta_g_ag(c: Coefficients, lq, q):
    """Theta(q), G(q), A^-1 G(q)^T and Theta2 q from lq = rows_q @ q (``accelerations``)."""
    n = q.shape[0]
    t2q = lq[6 + 3 * n : 6 + 9 * n].reshape(6, n)  # (Theta2 q)[a, k]
    th = _sym3(c.theta0_6 + lq[:6] + jnp.sum(t2q * q, axis=1))
    g = c.g0 + lq[6 : 6 + 3 * n].reshape(3, n)
    ag = c.ainv_g0 + lq[6 + 9 * n : 6 + 12 * n].reshape(n, 3)
    return th, g, ag, t2q


def _schur(th, g, ag):
    """Theta - G (A^-1 G^T), from the three blocks of ``_theta_g_ag``."""
    return th - jnp.sum(g[:, :, None] * ag[None, :, :], axis=1)


def schur_complement(c: Coefficients, q):
    """Theta(q) - G(q) A^-1 G(q)^T (3, 3), the attitude Schur complement of M(q); M(q) is
    positive definite iff it is (A is)."""
    return _schur(*_theta_g_ag(c, c.rows_q @ q, q)[:3])


def accelerations(c: Coefficients, w, q, qd, k, mu_r3, torque, load_fq=None):
    """(w', q'') of the equations of motion: ``forces`` and ``solve_accelerations`` fused.

    The hot path of ``vector_field``. The same terms as ``forces`` regrouped (``Coefficients``'
    `rows_q`, `rows_qd`): everything linear in q is one matrix-vector product and everything
    linear in q' another; the quadratic terms are q . (Theta2 q), and A^-1 is folded into the
    rows, so the q-equations arrive already multiplied by A^-1 and the solve is the 3x3 Schur
    complement alone. Under ``vmap`` that is two batched products where the unfused form has
    four, and no packing of monomials.

    **Arguments:** as ``forces``, plus `load_fq` (N,) generalized forces of the loads (or None).

    **Returns:** `(w' (3,), q'' (N,))`.
    """
    n = q.shape[0]
    lq = c.rows_q @ q
    ld = c.rows_qd @ qd
    th, g, ag, t2q = _theta_g_ag(c, lq, q)  # ag = A^-1 G^T
    thdot = _sym3(ld[:6] + 2.0 * jnp.sum(t2q * qd, axis=1))
    gdot = ld[6 : 6 + 3 * n].reshape(3, n)
    at2q = lq[6 + 12 * n : 6 + 18 * n].reshape(6, n)  # A^-1 (Theta2 q), [a, m]
    akq = lq[6 + 18 * n :]
    agdot = ld[6 + 3 * n : 6 + 6 * n].reshape(n, 3)  # A^-1 G'^T
    ah = ld[6 + 6 * n : 6 + 9 * n].reshape(n, 3)
    adqd = ld[6 + 9 * n :]
    h = _mv(th, w) + _mv(g, qd)
    tau_g = 3.0 * mu_r3 * jnp.cross(k, _mv(th, k))
    f_w = tau_g + torque - _mv(thdot, w) - _mv(gdot, qd) - jnp.cross(w, h)
    w6 = _energy_weights6(w, k, mu_r3)
    w6w = w6 * _SYM6_WEIGHT
    # A^-1 f_q: the Theta-derivative terms, the gyroscopic terms, elastic and damping forces.
    af = (
        _mv(c.ainv_t1w, w6)
        + 2.0 * jnp.sum(w6w[:, None] * at2q, axis=0)
        + _mv(ah - agdot, w)
        - akq
        - adqd
    )
    if load_fq is not None:
        af = af + c.a_inv @ load_fq
    wdot = _mv(_inv3(_schur(th, g, ag)), f_w - _mv(g, af))
    return wdot, af - _mv(ag, wdot)


class Params(eqx.Module):
    """Everything the vector field needs: coefficients, orbit, torque law and optional loads
    (a tuple of ``AbstractLoad``; their auxiliary states follow the true anomaly in the state)."""

    coeffs: Coefficients
    orbit: Orbit
    torque_law: eqx.Module
    loads: tuple = ()


def vector_field(t, y, params: Params):
    """dy/dt of the flat state (see module docstring); pure, jit- and vmap-friendly."""
    c = params.coeffs
    s = split_state(y, c.n_coordinates)
    dcm = dcm_from_quat(s.quaternion)
    mu_r3, nudot = gravity_parameters(params.orbit, s.true_anomaly)
    k = dcm[:, 2]
    w_rel = s.omega - nudot * dcm[:, 1]
    torque = params.torque_law(t, s, dcm, c, params.orbit)
    if params.loads:
        load_torque, load_fq, aux_dot = _apply_loads(params.loads, t, s, dcm, c, params.orbit)
        torque = torque + load_torque
    wdot, qdd = accelerations(
        c, s.omega, s.q, s.qdot, k, mu_r3, torque, load_fq if params.loads else None
    )
    parts = [aux_dot] if params.loads else []
    return jnp.concatenate(
        [quat_rate(s.quaternion, w_rel), wdot, s.qdot, qdd, jnp.atleast_1d(nudot), *parts]
    )


def energies(c: Coefficients, orbit: Orbit, y):
    """Kinetic, gravity-gradient and elastic energy (J) and the angular momentum H (body axes).

    V_gravity omits the constant -mu M / r of the centre of mass.
    """
    s = split_state(y, c.n_coordinates)
    dcm = dcm_from_quat(s.quaternion)
    mu_r3, nudot = gravity_parameters(orbit, s.true_anomaly)
    k = dcm[:, 2]
    th = inertia_tensor(c, s.q)
    g = coupling_matrix(c, s.q)
    h = th @ s.omega + g @ s.qdot
    kinetic = 0.5 * s.omega @ th @ s.omega + s.omega @ g @ s.qdot + 0.5 * s.qdot @ c.a @ s.qdot
    grav = 0.5 * mu_r3 * (3.0 * k @ th @ k - jnp.trace(th))
    elastic = 0.5 * s.q @ c.k @ s.q
    return kinetic, grav, elastic, h, nudot * dcm[:, 1]


def jacobi_integral(c: Coefficients, orbit: Orbit, y):
    """h = T + V - Omega . H, the energy in the orbiting frame (J); conserved on circular orbits
    without damping or control torque (Omega = nu' z2 the frame's angular velocity)."""
    kinetic, grav, elastic, h, omega_frame = energies(c, orbit, y)
    return kinetic + grav + elastic - omega_frame @ h


def tip_positions(c: Coefficients, q):
    """Tip positions of both booms, body axes, relative to the hub's centre of mass (2, 3) (m)."""
    n = c.phi_tip.shape[0]
    qb = q.reshape(2, 2, n)  # boom, plane, mode
    tip, lab = c.plane_integrals.phi_tip, c.plane_integrals.l_ab  # per plane (root springs)
    inp = qb[:, 0] @ tip[0]
    out = qb[:, 1] @ tip[1]
    shorten = (
        0.5
        / c.length
        * (
            jnp.einsum("ba,ac,bc->b", qb[:, 0], lab[0], qb[:, 0])
            + jnp.einsum("ba,ac,bc->b", qb[:, 1], lab[1], qb[:, 1])
        )
    )
    x2 = jnp.array([0.0, 1.0, 0.0])
    deflection = inp[:, None] * c.inplane + out[:, None] * x2 - shorten[:, None] * c.axes
    return c.undeformed_tips + deflection
