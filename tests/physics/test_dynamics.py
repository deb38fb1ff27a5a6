"""The equations of motion against a second formulation written here from the physics notes.

The reference builds the deformed satellite point by point (Gauss nodes along each boom, the
tip masses, the hub), takes every quantity about the instantaneous centre of mass, forms the
exact kinetic, gravity-gradient and elastic energies, truncates them to second order in (q, q')
jointly by a Taylor expansion in a scalar eps (q -> eps q, q' -> eps q', orders 0..2 kept, eps = 1),
and derives Lagrange's equations by autodiff: Euler-Poincare for the rotation,
d/dt(dT/dw) + w x dT/dw = tau with tau = k x dV/dk, and for the modes
d/dt(dT/dq') - dT/dq = -dV/dq - D q'. None of the model's coefficient tensors are used; only the
mode shapes (tested in test_modes.py) are shared.
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from helpers import rel_err

import flexsat as fs

N_OUT, N_IN = 48, 40  # reference quadrature (the model uses 64-point single integrals)
X2 = np.array([0.0, 1.0, 0.0])


_mode_functions = jax.jit(fs.mode_functions, static_argnums=(0, 1))
mass_matrix = jax.jit(fs.mass_matrix)
forces = jax.jit(fs.forces)
inertia_tensor = jax.jit(fs.inertia_tensor)


def _gauss(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


class Reference(eqx.Module):
    """The second formulation for one satellite. An equinox Module so that its arrays are
    traced arguments under ``eqx.filter_jit`` rather than constants folded by the compiler."""

    n: int = eqx.field(static=True)
    L: float
    m0: float
    J: np.ndarray
    m1: float
    m2: float
    EJ: float
    r0: np.ndarray
    e: np.ndarray
    t: np.ndarray
    s_pts: np.ndarray
    m_pts: np.ndarray
    phi: np.ndarray
    fs_ab: np.ndarray
    kb: np.ndarray
    mass_boom: np.ndarray
    total_mass: float
    dmat: np.ndarray

    def __init__(self, sat: fs.Satellite):
        b, h = sat.booms, sat.hub
        self.n = n = b.n_modes
        self.L = L = float(b.length)
        self.m0, self.J = float(h.mass), np.asarray(h.inertia, float)
        self.m1, self.m2 = float(b.mass), float(b.tip_mass)
        self.EJ = float(b.bending_stiffness)
        g = float(b.mount_angle)
        r2, r1 = (float(v) for v in b.root_offset)
        # Geometry straight from the notes, section 2.
        self.r0 = np.array([[-r2, 0.0, r1], [-r2, 0.0, -r1]])
        self.e = np.array([[-np.sin(g), 0.0, np.cos(g)], [-np.sin(g), 0.0, -np.cos(g)]])
        self.t = np.array([[np.cos(g), 0.0, np.sin(g)], [-np.cos(g), 0.0, np.sin(g)]])
        mu = float(b.mass_ratio)
        shape = b.mode_shape

        def modes(s):
            return [np.asarray(v) for v in _mode_functions(shape, n, mu, jnp.asarray(s))]

        so, wo = _gauss(N_OUT)
        si, wi = _gauss(N_IN)
        # Mass points along a boom: Gauss nodes (mass m1 w_j) and the tip (m2) at s = 1.
        self.s_pts = np.concatenate([so, [1.0]])
        self.m_pts = np.concatenate([self.m1 * wo, [self.m2]])
        self.phi = modes(self.s_pts)[0]  # (n, P)
        # Inner integral int_0^s phi_a' phi_b' ds' by its own Gauss rule on [0, s].
        inner_s = self.s_pts[:, None] * si[None, :]  # (P, N_IN)
        d1 = modes(inner_s.ravel())[1].reshape(n, len(self.s_pts), N_IN)
        self.fs_ab = np.einsum("apk,bpk,k,p->pab", d1, d1, wi, self.s_pts)  # (P, n, n)
        # Elastic: K = EJ / L^3 int phi'' phi'' by the outer rule.
        d2 = modes(so)[2]
        self.kb = self.EJ / L**3 * (d2 * wo) @ d2.T
        self.mass_boom = self.m1 * (self.phi[:, :-1] * wo) @ self.phi[
            :, :-1
        ].T + self.m2 * np.outer(self.phi[:, -1], self.phi[:, -1])
        self.total_mass = self.m0 + 2 * (self.m1 + self.m2)
        # D from its definition: 2 zeta omega in each boom's mass-normalised clamped modes.
        delta = np.broadcast_to(np.asarray(b.log_decrement, float), (n,))
        zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
        w2, phi = scipy.linalg.eigh(self.kb, self.mass_boom)  # phi^T M phi = I, ascending
        mp = self.mass_boom @ phi
        db = mp @ np.diag(2 * zeta * np.sqrt(w2)) @ mp.T  # phi^T db phi = diag(2 zeta omega)
        self.dmat = np.kron(np.eye(4), db)

    # ---- exact kinematics -------------------------------------------------------------------
    def points(self, q):
        """Positions (body axes, from the hub centre P) of all mass points, and their masses."""
        n = self.n
        qb = q.reshape(2, 2, n)
        pos = []
        for b in range(2):
            w = qb[b, 0] @ self.phi
            v = qb[b, 1] @ self.phi
            short = jnp.einsum("pab,a,b->p", self.fs_ab, qb[b, 0], qb[b, 0]) + jnp.einsum(
                "pab,a,b->p", self.fs_ab, qb[b, 1], qb[b, 1]
            )
            p = (
                self.r0[b][None, :]
                + self.L * self.s_pts[:, None] * self.e[b][None, :]
                + w[:, None] * self.t[b][None, :]
                + v[:, None] * X2[None, :]
                - short[:, None] * self.e[b][None, :] / (2 * self.L)
            )
            pos.append(p)
        hub = jnp.zeros((1, 3), dtype=q.dtype)
        masses = jnp.concatenate([jnp.array([self.m0]), self.m_pts, self.m_pts])
        return jnp.concatenate([hub] + pos), masses

    def kinetic_exact(self, w, q, qd):
        pos, m = self.points(q)
        vel = jax.jvp(lambda x: self.points(x)[0], (q,), (qd,))[1]
        c = m @ pos / self.total_mass
        cd = m @ vel / self.total_mass
        rho, rhod = pos - c, vel - cd
        v = jnp.cross(w[None, :], rho) + rhod
        return 0.5 * jnp.sum(m * jnp.sum(v * v, -1)) + 0.5 * w @ (self.J * w)

    def inertia_exact(self, q):
        pos, m = self.points(q)
        rho = pos - m @ pos / self.total_mass
        r2 = jnp.sum(rho * rho, -1)
        return jnp.diag(self.J) + jnp.einsum(
            "p,pij->ij", m, r2[:, None, None] * jnp.eye(3) - rho[:, :, None] * rho[:, None, :]
        )

    def gravity_exact(self, k, q, mu_r3):
        th = self.inertia_exact(q)
        return 0.5 * mu_r3 * (3.0 * k @ th @ k - jnp.trace(th))

    def elastic(self, q):
        qb = q.reshape(4, self.n)
        return 0.5 * jnp.einsum("ia,ab,ib->", qb, self.kb, qb)

    # ---- second-order truncation in (q, q') by Taylor expansion in eps -----------------------
    @staticmethod
    def truncate2(f):
        """f(eps) -> f(0) + f'(0) + f''(0) / 2, the order-2 Taylor polynomial at eps = 1."""
        zero, one = jnp.zeros(()), jnp.ones(())

        def d1(e):
            return jax.jvp(f, (e,), (one,))[1]

        return f(zero) + d1(zero) + 0.5 * jax.jvp(d1, (zero,), (one,))[1]

    def kinetic(self, w, q, qd):
        return self.truncate2(lambda e: self.kinetic_exact(w, e * q, e * qd))

    def potential(self, k, q, mu_r3):
        return self.truncate2(lambda e: self.gravity_exact(k, e * q, mu_r3)) + self.elastic(q)

    def inertia2(self, q):
        return self.truncate2(lambda e: self.inertia_exact(e * q))

    # ---- Lagrange's equations in quasi-velocities -------------------------------------------
    def mass_matrix(self, q):
        n3 = 3 + 4 * self.n

        def t_of_z(z):
            return self.kinetic(z[:3], q, z[3:])

        return jax.hessian(t_of_z)(jnp.zeros(n3))

    def forces(self, w, q, qd, k, mu_r3, torque):
        grad_t = jax.grad(self.kinetic, argnums=(0, 1, 2))
        # (dT/dw, dT/dq, dT/dq') and their rates along q' at fixed (w, q'): the velocity-dependent
        # parts of d/dt(dT/dw) and d/dt(dT/dq'), one reverse pass and one forward pass.
        (h, dT_dq, _), (dh_q, _, dqd_q) = jax.jvp(lambda x: grad_t(w, x, qd), (q,), (qd,))
        # tau = k x dV/dk (a body rotation d(theta) changes k by k x d(theta)).
        dv_dk, dv_dq = jax.grad(self.potential, argnums=(0, 1))(k, q, mu_r3)
        f_w = jnp.cross(k, dv_dk) + torque - dh_q - jnp.cross(w, h)
        f_q = dT_dq - dqd_q - dv_dq - self.dmat @ qd
        return f_w, f_q


def make_sat(
    n,
    mode_shape="clamped_free_tip",
    mount_angle=0.0,
    root_offset=(0.0, 0.4),
    log_decrement=0.0,
    tip_mass=1.0,
):
    # O(1) parameters so that every term of the equations has a comparable size and a wrong
    # coefficient anywhere shows up far above roundoff.
    hub = fs.Hub(6.0, [2.0, 2.5, 1.5])
    booms = fs.Booms(
        length=2.5,
        mass=1.5,
        tip_mass=tip_mass,
        bending_stiffness=40.0,
        mount_angle=mount_angle,
        root_offset=list(root_offset),
        log_decrement=log_decrement,
        n_modes=n,
        mode_shape=mode_shape,
    )
    return fs.Satellite(hub, booms)


CASES = {
    "dumbbell_n1": {"n": 1},
    "swept_n3_damped": {
        "n": 3,
        "mount_angle": 0.4,
        "root_offset": (0.3, 0.5),
        "log_decrement": 0.3,
    },
    "polynomial_swept_n3": {
        "n": 3,
        "mode_shape": "polynomial",
        "mount_angle": -0.3,
        "root_offset": (-0.2, 0.6),
        "log_decrement": [0.1, 0.2, 0.4],
    },
    "clamped_free_n2_no_tip": {
        "n": 2,
        "mode_shape": "clamped_free",
        "mount_angle": 0.4,
        "root_offset": (0.25, 0.3),
        "tip_mass": 0.0,
    },
}


@functools.cache
def _case(name):
    kw = dict(CASES[name])
    sat = make_sat(**kw)
    ref = Reference(sat)
    ref_mass = eqx.filter_jit(ref.mass_matrix)
    jitted = eqx.filter_jit(ref.forces)

    def ref_forces(w, q, qd, k, mu_r3, torque):
        # One dtype signature for every call, so the reference compiles once per case.
        return jitted(*(jnp.asarray(x, jnp.float64) for x in (w, q, qd, k, mu_r3, torque)))

    return sat, fs.coefficients(sat), ref, ref_mass, ref_forces


@functools.cache
def _ref_inertia(name):
    return eqx.filter_jit(_case(name)[2].inertia2)


def _random_state(key, n_coord, scale_q=0.15):
    k1, k2, k3, k4, k5 = jax.random.split(key, 5)
    w = jax.random.normal(k1, (3,))
    q = scale_q * jax.random.normal(k2, (n_coord,))
    qd = jax.random.normal(k3, (n_coord,))
    k = jax.random.normal(k4, (3,))
    k = k / jnp.linalg.norm(k)
    torque = jax.random.normal(k5, (3,))
    return w, q, qd, k, torque


def _quat_to_dcm_reference(quat):
    """C = R(q)^T with R the textbook active rotation of the unit quaternion (scalar first)."""
    q0, q1, q2, q3 = np.asarray(quat) / np.linalg.norm(quat)
    r = np.array(
        [
            [1 - 2 * (q2**2 + q3**2), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
            [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1**2 + q3**2), 2 * (q2 * q3 - q0 * q1)],
            [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1**2 + q2**2)],
        ]
    )
    return r.T


# Relative agreement: both sides are exact to roundoff (the reference's quadrature is exact to
# ~1e-15 for these smooth shapes); 1e-10 leaves headroom for sums of O(100) terms.
RTOL = 1e-10


@pytest.mark.verify
@pytest.mark.parametrize("name", list(CASES))
def test_mass_matrix_matches_reference(name, getkey):
    sat, coeffs, _ref, ref_mass, _ = _case(name)
    big_n = sat.n_coordinates
    m0_ref = np.asarray(ref_mass(jnp.zeros(big_n)))
    m0 = np.asarray(mass_matrix(coeffs, jnp.zeros(big_n)))
    assert rel_err(m0, m0_ref) < RTOL
    for _ in range(2):
        q = 0.2 * jax.random.normal(getkey(), (big_n,))
        m_ref = np.asarray(ref_mass(q))
        m = np.asarray(mass_matrix(coeffs, q))
        assert rel_err(m, m_ref) < RTOL
        # The q-dependent part on its own scale, so that an error in Theta1/Theta2/G1 cannot hide
        # behind the large undeformed inertia.
        assert rel_err(m - m0, m_ref - m0_ref) < 1e-9
        # Inertia tensor to second order against the reference's truncated deformed inertia.
        assert rel_err(inertia_tensor(coeffs, q), _ref_inertia(name)(q)) < RTOL


@pytest.mark.verify
@pytest.mark.parametrize("name", ["dumbbell_n1", "swept_n3_damped", "polynomial_swept_n3"])
def test_forces_match_reference(name, getkey):
    sat, coeffs, _ref, _, ref_forces = _case(name)
    big_n = sat.n_coordinates
    for _ in range(3):
        w, q, qd, k, torque = _random_state(getkey(), big_n)
        mu_r3 = 0.7
        f_w, f_q, th, g = forces(coeffs, w, q, qd, k, mu_r3, torque)
        r_w, r_q = ref_forces(w, q, qd, k, mu_r3, torque)
        assert rel_err(f_w, r_w) < RTOL
        assert rel_err(f_q, r_q) < RTOL
        m = np.asarray(mass_matrix(coeffs, q))
        np.testing.assert_allclose(np.asarray(th), m[:3, :3], rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(np.asarray(g), m[:3, 3:], rtol=1e-14, atol=1e-14)
    # Each physical effect alone (the others switched off), so that one large term cannot mask
    # an error in a small one: gravity only, gyroscopic only, elastic/damping only.
    w, q, qd, k, torque = _random_state(getkey(), big_n)
    zero3, zero_n = jnp.zeros(3), jnp.zeros(big_n)
    for args in [
        (zero3, q, zero_n, k, 1.3, zero3),  # gravity gradient at a deformed state
        (w, q, zero_n, k, 0.0, zero3),  # centrifugal loading of the deformed booms
        (zero3, q, qd, k, 0.0, zero3),  # velocity terms, elastic and damping forces
        (w, zero_n, qd, k, 0.0, zero3),  # gyroscopic coupling at the undeformed state
    ]:
        f_w, f_q, _, _ = forces(coeffs, *args)
        r_w, r_q = ref_forces(*args)
        scale = max(np.max(np.abs(r_w)), np.max(np.abs(r_q)))
        assert np.max(np.abs(np.asarray(f_w) - np.asarray(r_w))) < RTOL * scale
        assert np.max(np.abs(np.asarray(f_q) - np.asarray(r_q))) < RTOL * scale


@pytest.mark.parametrize("orientation", ["along_track", "radial"])
@pytest.mark.parametrize("name", ["swept_n3_damped", "polynomial_swept_n3"])
def test_vector_field_matches_reference(name, orientation, getkey):
    sat, coeffs, _ref, ref_mass, ref_forces = _case(name)
    big_n = sat.n_coordinates
    orbit = fs.Orbit(mu=0.6 * 1.2e7**3, semi_major_axis=1.2e7, eccentricity=0.3, true_anomaly=0.0)
    params = fs.Params(coeffs, orbit, fs.NoTorque())
    for i in range(2):
        key = getkey()
        w, q, qd, _, _ = _random_state(key, big_n)
        angles = 0.5 * jax.random.normal(jax.random.fold_in(key, 7), (3,))
        quat = fs.quat_from_angles(angles[0], angles[1], angles[2], orientation)
        nu = 0.8 + 1.7 * i
        y = jnp.concatenate([quat, w, q, qd, jnp.array([nu])])
        dy = np.asarray(fs.vector_field(0.0, y, params))
        # Independent orbit quantities: r = p / (1 + e cos nu), nu' = sqrt(mu p) / r^2.
        p = 1.2e7 * (1 - 0.3**2)
        r = p / (1 + 0.3 * np.cos(nu))
        mu_r3 = 0.6 * 1.2e7**3 / r**3
        nudot = np.sqrt(0.6 * 1.2e7**3 * p) / r**2
        dcm = _quat_to_dcm_reference(quat)
        k = dcm[:, 2]
        r_w, r_q = ref_forces(w, q, qd, jnp.asarray(k), mu_r3, jnp.zeros(3))
        acc = np.linalg.solve(np.asarray(ref_mass(q)), np.concatenate([r_w, r_q]))
        assert rel_err(dy[4:7], acc[:3]) < 1e-9  # one linear solve more: cond(M) ~ 1e2
        assert rel_err(dy[7 + big_n : 7 + 2 * big_n], acc[3:]) < 1e-9
        np.testing.assert_array_equal(dy[7 : 7 + big_n], np.asarray(qd))
        assert abs(dy[-1] - nudot) < 1e-13 * nudot
        # Attitude kinematics: C' = -[w_rel x] C with w_rel = w - nu' C z2.
        w_rel = np.asarray(w) - nudot * dcm[:, 1]
        cdot = jax.jvp(fs.dcm_from_quat, (quat,), (jnp.asarray(dy[:4]),))[1]
        wx = np.array(
            [[0, -w_rel[2], w_rel[1]], [w_rel[2], 0, -w_rel[0]], [-w_rel[1], w_rel[0], 0]]
        )
        np.testing.assert_allclose(np.asarray(cdot), -wx @ dcm, atol=1e-12)
        np.testing.assert_allclose(np.asarray(fs.dcm_from_quat(quat)), dcm, atol=1e-14)


def test_damping_matrix_definition():
    # Per-mode decrements, shapes that are not the clamped eigenmodes (polynomial), n = 3.
    sat, coeffs, ref, _, _ = _case("polynomial_swept_n3")
    n = sat.n_modes
    delta = np.array([0.1, 0.2, 0.4])
    zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
    w2, phi = scipy.linalg.eigh(ref.kb, ref.mass_boom)
    d = np.asarray(coeffs.d)
    for blk in range(4):
        db = d[blk * n : (blk + 1) * n, blk * n : (blk + 1) * n]
        # In the boom's own mass-normalised modal coordinates the damping is diag(2 zeta omega).
        # The polynomial basis has cond(M) ~ 1e5: entries good to ~1e-11 of the largest.
        target = np.diag(2 * zeta * np.sqrt(w2))
        np.testing.assert_allclose(phi.T @ db @ phi, target, rtol=1e-9, atol=1e-10 * target.max())
    # No coupling between booms or planes.
    mask = np.kron(np.eye(4), np.ones((n, n)))
    assert np.all(d[mask == 0] == 0)
    np.testing.assert_allclose(
        np.asarray(coeffs.k), np.kron(np.eye(4), ref.kb), rtol=1e-11, atol=1e-11 * ref.kb.max()
    )
    # The boom frequencies reported are those clamped-mode frequencies.
    np.testing.assert_allclose(np.asarray(coeffs.boom_frequencies), np.sqrt(w2), rtol=1e-10)


def test_damping_ratio_of_decrement():
    # A free damped oscillation x ~ exp(-zeta w t) cos(w sqrt(1 - zeta^2) t) decays by
    # exp(delta) per damped period: delta = 2 pi zeta / sqrt(1 - zeta^2).
    for delta in [0.01, 0.3, 2.0]:
        zeta = float(fs.damping_ratio(jnp.asarray(delta)))
        assert abs(2 * np.pi * zeta / np.sqrt(1 - zeta**2) - delta) < 1e-13 * max(delta, 1)


@pytest.mark.parametrize("name", ["dumbbell_n1", "swept_n3_damped"])
def test_mass_matrix_spd(name, getkey):
    sat, coeffs, _, _, _ = _case(name)
    big_n = sat.n_coordinates
    # The second-order M(q) is only guaranteed definite for small deformation (q << L): the
    # dropped O(q^2) terms of the exact kinetic energy matter along the near-singular direction
    # "rotate the body, counter-bend the booms". 1e-3 m is small for L = 2.5 m.
    for q in [jnp.zeros(big_n), 1e-3 * jax.random.normal(getkey(), (big_n,))]:
        m = np.asarray(mass_matrix(coeffs, q))
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-13 * np.abs(m).max())
        assert np.linalg.eigvalsh(m)[0] > 1e-6 * np.abs(m).max()  # kinetic energy > 0


@pytest.mark.parametrize("orientation", ["along_track", "radial"])
@pytest.mark.parametrize("name", ["dumbbell_n1", "swept_n3_damped"])
def test_gravity_torque_undeformed_closed_form(name, orientation, getkey):
    # Undeformed satellite: tau = 3 n^2 k x I k, with I the rigid inertia about the centre of
    # mass computed here by hand (hub + uniform bars + tip points, parallel axis theorem).
    sat, coeffs, ref, _, _ = _case(name)
    m1, m2, L = ref.m1, ref.m2, ref.L
    pts, masses = [np.zeros(3)], [ref.m0]
    for b in range(2):
        pts.append(ref.r0[b] + L * ref.e[b])
        masses.append(m2)
    c = (
        sum(m * p for m, p in zip(masses, pts))
        + m1 * sum(ref.r0[b] + 0.5 * L * ref.e[b] for b in range(2))
    ) / ref.total_mass
    inertia = np.diag(ref.J) + ref.m0 * (c @ c * np.eye(3) - np.outer(c, c))
    for b in range(2):
        tip = ref.r0[b] + L * ref.e[b] - c
        inertia += m2 * (tip @ tip * np.eye(3) - np.outer(tip, tip))
        mid = ref.r0[b] + 0.5 * L * ref.e[b] - c  # a uniform bar: about its midpoint m L^2/12
        e = ref.e[b]
        inertia += m1 * (mid @ mid * np.eye(3) - np.outer(mid, mid)) + m1 * L**2 / 12 * (
            np.eye(3) - np.outer(e, e)
        )
    np.testing.assert_allclose(
        np.asarray(coeffs.theta0), inertia, rtol=1e-12, atol=1e-12 * inertia.max()
    )
    np.testing.assert_allclose(np.asarray(coeffs.c0), c, atol=1e-14)
    n_rate = 1.1e-3
    big_n = sat.n_coordinates
    for _ in range(3):
        angles = 0.6 * jax.random.normal(getkey(), (3,))
        quat = fs.quat_from_angles(angles[0], angles[1], angles[2], orientation)
        k = _quat_to_dcm_reference(quat)[:, 2]
        f_w, _, _, _ = forces(
            coeffs,
            jnp.zeros(3),
            jnp.zeros(big_n),
            jnp.zeros(big_n),
            jnp.asarray(k),
            n_rate**2,
            jnp.zeros(3),
        )
        tau = 3 * n_rate**2 * np.cross(k, inertia @ k)
        np.testing.assert_allclose(np.asarray(f_w), tau, rtol=1e-10, atol=1e-12 * np.abs(tau).max())


def test_jit_equals_no_jit_and_vmap_equals_loop(getkey):
    sat, coeffs, _, _, _ = _case("swept_n3_damped")
    big_n = sat.n_coordinates
    orbit = fs.Orbit(eccentricity=0.1)
    params = fs.Params(coeffs, orbit, fs.NoTorque())
    ys = []
    for _ in range(4):
        key = getkey()
        w, q, qd, _, _ = _random_state(key, big_n, scale_q=0.05)
        quat = fs.quat_from_angles(0.1, -0.2, 0.3)
        ys.append(jnp.concatenate([quat, 1e-3 * w, q, 1e-3 * qd, jnp.array([0.4])]))
    ys = jnp.stack(ys)
    loop = np.stack([np.asarray(fs.vector_field(0.0, y, params)) for y in ys])
    jitted = jax.jit(fs.vector_field)
    jit_loop = np.stack([np.asarray(jitted(0.0, y, params)) for y in ys])
    vm = np.asarray(jax.jit(jax.vmap(fs.vector_field, in_axes=(None, 0, None)))(0.0, ys, params))
    # XLA may reorder floating-point sums under jit/vmap: agreement to a few ulps of the scale.
    for other in (jit_loop, vm):
        np.testing.assert_allclose(other, loop, rtol=1e-12, atol=1e-14 * np.abs(loop).max())


@pytest.mark.parametrize("name", ["swept_n3_damped", "polynomial_swept_n3"])
def test_fused_accelerations_equal_forces_then_solve(name, getkey):
    """The hot path (forces regrouped, A^-1 folded in) against the textbook grouping: the
    right-hand side f of ``forces`` and a dense solve with M(q), with a control torque and a
    load's generalized force; and its Schur complement against M(q)'s."""
    from flexsat._physics._dynamics import accelerations, schur_complement

    sat, coeffs, _, _, _ = _case(name)
    big_n = sat.n_coordinates
    for _ in range(3):
        key = getkey()
        w, q, qd, _, _ = _random_state(key, big_n)
        k = jax.random.normal(jax.random.fold_in(key, 3), (3,))
        k = k / jnp.linalg.norm(k)
        torque = jax.random.normal(jax.random.fold_in(key, 4), (3,))
        fq_load = jax.random.normal(jax.random.fold_in(key, 5), (big_n,))
        f_w, f_q, _, _ = fs.forces(coeffs, w, q, qd, k, 0.7, torque)
        m = np.asarray(fs.mass_matrix(coeffs, q))
        ref = np.linalg.solve(m, np.concatenate([f_w, f_q + fq_load]))
        wdot, qdd = accelerations(coeffs, w, q, qd, k, 0.7, torque, fq_load)
        # A dense solve against a block elimination: both exact to ~cond(M) ulps (polynomial
        # modes make M(q) worse conditioned than the beam families).
        tol = 1e-13 * np.linalg.cond(m)
        assert rel_err(np.asarray(wdot), ref[:3]) < tol
        assert rel_err(np.asarray(qdd), ref[3:]) < tol
        schur = m[:3, :3] - m[:3, 3:] @ np.linalg.solve(m[3:, 3:], m[3:, :3])
        # Theta - G A^-1 G^T cancels: agreement to roundoff of the largest entry.
        np.testing.assert_allclose(
            np.asarray(schur_complement(coeffs, q)), schur, atol=1e-11 * np.abs(schur).max()
        )


@pytest.mark.parametrize("name", ["dumbbell_n1", "swept_n3_damped"])
def test_solve_accelerations_satisfies_the_equations_of_motion(name, getkey):
    """``solve_accelerations`` (a block elimination on the 3x3 attitude block) returns the z' for
    which M(q) z' = f: the mass matrix and the forces (each checked against the second
    formulation above) times its answer give back the forces, and a dense solve agrees."""
    sat = make_sat(**CASES[name])
    coeffs = fs.coefficients(sat)
    for _ in range(3):
        w, q, qd, k, torque = _random_state(getkey(), sat.n_coordinates)
        f_w, f_q, th, g = forces(coeffs, w, q, qd, k, 0.7, torque)
        wdot, qdd = jax.jit(fs.solve_accelerations)(coeffs, f_w, f_q, th, g)
        m = np.asarray(mass_matrix(coeffs, q))
        f = np.concatenate([np.asarray(f_w), np.asarray(f_q)])
        z = np.concatenate([np.asarray(wdot), np.asarray(qdd)])
        # Exact to roundoff: the residual is cond(M) ulps of the forces at most.
        tol = 1e-13 * np.linalg.cond(m)
        assert rel_err(m @ z, f) < tol
        assert rel_err(z, np.linalg.solve(m, f)) < tol
