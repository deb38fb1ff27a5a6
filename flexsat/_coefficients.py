"""Modal integrals and the constant coefficient tensors of the equations of motion.

Model (seed (1.12), (1.16), (2.1)-(2.10), (2.24)-(2.25); physics notes sections 4-5). A point of
boom b at dimensionless arc length s sits, in body axes relative to the hub's centre of mass P, at

    p = r + sum_k U_k q_k + 1/2 sum_kl U_kl q_k q_l,     r = r0_b + L s e_b,

with U_k = t_b phi_a(s) (in-plane modes) or x2 phi_a(s) (out-of-plane modes) and the
foreshortening of the inextensible bar U_kl = -(e_b / L) int_0^s phi_a' phi_b' ds' for two modes of
the same boom and plane (zero otherwise). The N = 4n modal coordinates are ordered
[boom 1 in-plane (n), boom 1 out-of-plane (n), boom 2 in-plane (n), boom 2 out-of-plane (n)].

Every quantity is taken about the instantaneous centre of mass C of the deformed satellite
(the free-body treatment, notes section 4): with c(q) = (1/M) int p dm, rho = p - c. To second
order in (q, q'), exactly, the kinetic energy relative to C is

    T = 1/2 w.Theta(q).w + w.G(q) q' + 1/2 q'.A q',
    Theta(q) = Theta0 + sum_k Theta1_k q_k + sum_kl Theta2_kl q_k q_l,
    G(q)     = G0 + sum_k q_k G1_k,

and the gravity-gradient potential is V = (mu / 2 r^3)(3 k.Theta(q).k - tr Theta(q)). The
recoil of the hub enters as the -a_k a_l / M terms (a_k = int U_k dm): A = A_boom - a a^T / M and
likewise in Theta2 and G1. This is the exact free-body result; the print instead keeps the
acceleration of the reference point and "balances" it against the gravity terms that depend on
the displacement of the centre of mass (end of seed section 2), which to this order is the same
thing written in other variables.

Modal integrals (2.10) by Gauss-Legendre quadrature on [0, 1]; the double integrals reduce to
single ones: int_0^1 ds int_0^s f = int_0^1 (1 - s) f ds, int_0^1 s ds int_0^s f =
int_0^1 (1 - s^2)/2 f ds. Everything here runs once per parameter set, outside the force
evaluation, and is differentiable in every physical parameter.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._modes import gauss_legendre, mode_functions, mode_roots
from ._satellite import Satellite, boom_geometry


class ModalIntegrals(eqx.Module):
    """The seed's (2.10) integrals of one bending plane, shapes (n,) or (n, n).

    `n_a` = int phi, `n_star` = int s phi, `l_a` = int phi', `phi_tip` = phi(1),
    `A_star` = int phi phi, `l_ab` = int phi' phi', `m_ab` = int ds int_0^s phi' phi',
    `m_star_ab` = int s ds int_0^s phi' phi', `k_ab` = int phi'' phi'' (so c = EJ / L^3 k_ab).
    """

    n_a: jax.Array
    n_star: jax.Array
    l_a: jax.Array
    phi_tip: jax.Array
    A_star: jax.Array
    l_ab: jax.Array
    m_ab: jax.Array
    m_star_ab: jax.Array
    k_ab: jax.Array


def modal_integrals(mode_shape: str, n: int, mass_ratio, n_quad: int = 64) -> ModalIntegrals:
    """Compute the (2.10) and (2.25) integrals by ``n_quad``-point Gauss-Legendre quadrature."""
    s, w = gauss_legendre(n_quad)
    s, w = jnp.asarray(s), jnp.asarray(w)
    phi, d1, d2, _ = mode_functions(
        mode_shape, n, mass_ratio, jnp.concatenate([s, jnp.ones((1,))]), n_quad
    )
    tip = phi[:, -1:]
    phi, d1, d2 = phi[:, :-1], d1[:, :-1], d2[:, :-1]
    pp = jnp.einsum("am,bm,m->abm", d1, d1, w)  # phi_a' phi_b' w at the nodes
    return ModalIntegrals(
        n_a=phi @ w,
        n_star=phi @ (s * w),
        l_a=d1 @ w,
        phi_tip=tip[:, 0],
        A_star=jnp.einsum("am,bm,m->ab", phi, phi, w),
        l_ab=pp.sum(-1),
        m_ab=pp @ (1.0 - s),
        m_star_ab=pp @ (0.5 * (1.0 - s**2)),
        k_ab=jnp.einsum("am,bm,m->ab", d2, d2, w),
    )


class Coefficients(eqx.Module):
    """Constant tensors of the (4n+3)-DOF equations, about the deformed satellite's centre of mass.

    Shapes with N = 4n: `theta0` (3, 3), `theta1` (N, 3, 3), `theta2` (N, N, 3, 3) symmetric in
    its first two indices, `g0` (3, N), `g1` (N, 3, N) (G(q)[:, l] = g0[:, l] + q_k g1[k, :, l]),
    `a` (N, N) modal mass with recoil, `a_inv`, `k` (N, N) stiffness, `d` (N, N) damping,
    `mass` total (kg), `c0` (3,) undeformed centre of mass in body axes (m, from P).
    Geometry for outputs: `roots`, `axes`, `inplane` (2, 3), `length`, `phi_tip` (n,),
    `l_ab` (n, n).
    """

    theta0: jax.Array
    theta1: jax.Array
    theta2: jax.Array
    g0: jax.Array
    g1: jax.Array
    a: jax.Array
    a_inv: jax.Array
    k: jax.Array
    d: jax.Array
    mass: jax.Array
    c0: jax.Array
    a1: jax.Array
    a2: jax.Array
    roots: jax.Array
    axes: jax.Array
    inplane: jax.Array
    length: jax.Array
    phi_tip: jax.Array
    l_ab: jax.Array
    integrals: ModalIntegrals
    boom_frequencies: jax.Array
    zeta: jax.Array
    # Packed forms of the tensors above for the force evaluation: every term is a constant
    # matrix times a vector of state monomials, so the hot path is three matrix products (GEMMs
    # under vmap) plus small fused elementwise work. See ``_dynamics.forces``.
    lin_rows: jax.Array  # (9 + 3N + 3, N): rows [theta1 (ij; k); g1 (i, l; k); g0 (i; l)]
    quad_rows: jax.Array  # (12, N^2): rows [theta2 (ij; k l); g1 (i; k l)]
    fq_matrix: jax.Array  # (N, 9 + 9N + 3N + 2N): [theta1 | 2 theta2 | gyroscopic | -K | -D]

    @property
    def n_coordinates(self) -> int:
        return self.a.shape[0]


def damping_ratio(log_decrement):
    """zeta = delta / sqrt(4 pi^2 + delta^2), the damping ratio of a logarithmic decrement."""
    return log_decrement / jnp.sqrt(4.0 * jnp.pi**2 + log_decrement**2)


def _modal_damping(m_boom, k_boom, zeta):
    """C = M Phi diag(2 zeta w) Phi^T M for the clamped boom's modes (K Phi = M Phi w^2)."""
    chol = jnp.linalg.cholesky(m_boom)
    linv = jax.scipy.linalg.solve_triangular(chol, jnp.eye(m_boom.shape[0]), lower=True)
    w2, v = jnp.linalg.eigh(linv @ k_boom @ linv.T)
    phi = linv.T @ v  # M-orthonormal mode shapes, ascending frequency
    mp = m_boom @ phi
    omega = jnp.sqrt(jnp.maximum(w2, 0.0))
    return (mp * (2.0 * zeta * omega)) @ mp.T, omega


@eqx.filter_jit
def coefficients(sat: Satellite, n_quad: int = 64) -> Coefficients:
    """Assemble every constant coefficient of the equations of motion (differentiable).

    **Arguments:**

    - `sat`: the satellite.
    - `n_quad`: Gauss-Legendre points for the modal integrals.

    **Returns:** a ``Coefficients`` pytree.
    """
    booms, hub = sat.booms, sat.hub
    n = booms.n_modes
    big_n = 4 * n
    L, m1, m2 = booms.length, booms.mass, booms.tip_mass
    ints = modal_integrals(booms.mode_shape, n, booms.mass_ratio, n_quad)
    roots, axes, inplane = boom_geometry(booms)
    x2 = jnp.array([0.0, 1.0, 0.0])

    # Boom moments (dm = m1 ds on [0, 1] plus m2 at s = 1), identical for both booms.
    mb = m1 + m2
    s1 = 0.5 * m1 + m2
    s2 = m1 / 3.0 + m2
    mvec = m1 * ints.n_a + m2 * ints.phi_tip  # int phi dm       (seed m^alpha)
    hvec = m1 * ints.n_star + m2 * ints.phi_tip  # int s phi dm
    amat = m1 * ints.A_star + m2 * jnp.outer(ints.phi_tip, ints.phi_tip)  # (seed A^ab)
    pmat = m1 * ints.m_ab + m2 * ints.l_ab  # int Phi dm
    smat = m1 * ints.m_star_ab + m2 * ints.l_ab  # int s Phi dm      (seed m_*^ab)

    total_mass = hub.mass + 2.0 * mb
    c0 = (mb * roots.sum(0) + L * s1 * axes.sum(0)) / total_mass
    rr = roots - c0  # boom roots relative to the undeformed centre of mass

    # Undeformed inertia about c0.
    eye = jnp.eye(3)
    theta0 = jnp.diag(hub.inertia) + hub.mass * (c0 @ c0 * eye - jnp.outer(c0, c0))
    for b in range(2):
        sm = (
            mb * jnp.outer(rr[b], rr[b])
            + L * s1 * (jnp.outer(rr[b], axes[b]) + jnp.outer(axes[b], rr[b]))
            + L**2 * s2 * jnp.outer(axes[b], axes[b])
        )
        theta0 = theta0 + jnp.trace(sm) * eye - sm

    # Per-column data of the N coordinates.
    boom_of = np.repeat(np.arange(2), 2 * n)  # (N,)
    plane_of = np.tile(np.repeat(np.arange(2), n), 2)  # 0 in-plane, 1 out-of-plane
    mode_of = np.tile(np.arange(n), 4)
    dirs = jnp.stack([inplane[b] if p == 0 else x2 for b, p in zip(boom_of, plane_of)])  # (N, 3)
    same_boom = jnp.asarray(boom_of[:, None] == boom_of[None, :], float)
    same_plane = jnp.asarray(
        (boom_of[:, None] == boom_of[None, :]) & (plane_of[:, None] == plane_of[None, :]), float
    )
    ax_k = axes[boom_of]  # (N, 3)
    rr_k = rr[boom_of]
    mi, mj = np.ix_(mode_of, mode_of)

    a1 = dirs * mvec[mode_of][:, None]  # (N, 3): int U_k dm
    r1 = rr_k * mvec[mode_of][:, None] + L * ax_k * hvec[mode_of][:, None]  # int (r - c0) phi_a dm
    aa = amat[mi, mj] * same_boom  # (N, N): int phi_a phi_b dm over a common boom
    p2 = pmat[mi, mj] * same_plane
    s2m = smat[mi, mj] * same_plane
    a2 = -(p2[:, :, None] * ax_k[:, None, :]) / L  # (N, N, 3): int U_kl dm
    # int (r - c0) (x) U_kl dm = R2_kl (x) e_b with R2_kl:
    r2 = -(p2[:, :, None] * rr_k[:, None, :] + L * s2m[:, :, None] * ax_k[:, None, :]) / L

    def sym_outer(u, v):
        return 0.5 * (jnp.einsum("...i,...j->...ij", u, v) + jnp.einsum("...i,...j->...ij", v, u))

    def inertia_like(u, v):
        """(u.v) E - (u v^T + v u^T)/2, batched."""
        return jnp.einsum("...i,...i->...", u, v)[..., None, None] * eye - sym_outer(u, v)

    theta1 = 2.0 * inertia_like(r1, dirs)  # 2 Lambda^k
    dd = jnp.broadcast_to(dirs[:, None, :], (big_n, big_n, 3))
    dl = jnp.broadcast_to(dirs[None, :, :], (big_n, big_n, 3))
    ek = jnp.broadcast_to(ax_k[:, None, :], (big_n, big_n, 3))
    a1k = jnp.broadcast_to(a1[:, None, :], (big_n, big_n, 3))
    a1l = jnp.broadcast_to(a1[None, :, :], (big_n, big_n, 3))
    theta2 = (
        aa[..., None, None] * inertia_like(dd, dl)
        + inertia_like(r2, ek)
        - inertia_like(a1k, a1l) / total_mass
    )

    g0 = jnp.cross(r1, dirs).T  # (3, N): int (r - c0) x U_l dm
    g1 = (
        jnp.cross(r2, ek) + aa[..., None] * jnp.cross(dd, dl) - jnp.cross(a1k, a1l) / total_mass
    )  # (N_k, N_l, 3)
    g1 = jnp.transpose(g1, (0, 2, 1))  # (N_k, 3, N_l)

    amod = aa * jnp.einsum("ki,li->kl", dirs, dirs) - a1 @ a1.T / total_mass
    a_inv = jnp.linalg.inv(amod)

    stiff = booms.bending_stiffness / L**3 * ints.k_ab
    zeta = jnp.broadcast_to(damping_ratio(booms.log_decrement), (n,))
    damp, omega_boom = _modal_damping(amat, stiff, zeta)
    kmat = jnp.kron(jnp.eye(4), stiff)
    dmat = jnp.kron(jnp.eye(4), damp)

    return Coefficients(
        theta0=theta0,
        theta1=theta1,
        theta2=theta2,
        g0=g0,
        g1=g1,
        a=amod,
        a_inv=a_inv,
        k=kmat,
        d=dmat,
        mass=total_mass,
        c0=c0,
        a1=a1,
        a2=a2,
        roots=roots,
        axes=axes,
        inplane=inplane,
        length=L,
        phi_tip=ints.phi_tip,
        l_ab=ints.l_ab,
        integrals=ints,
        boom_frequencies=omega_boom,
        zeta=zeta,
        lin_rows=jnp.concatenate(
            [
                theta1.transpose(1, 2, 0).reshape(9, big_n),
                g1.transpose(1, 2, 0).reshape(3 * big_n, big_n),
                g0,
            ]
        ),
        quad_rows=jnp.concatenate(
            [
                theta2.transpose(2, 3, 0, 1).reshape(9, big_n**2),
                g1.transpose(1, 0, 2).reshape(3, big_n**2),
            ]
        ),
        fq_matrix=jnp.concatenate(
            [
                theta1.reshape(big_n, 9),
                2.0 * theta2.reshape(big_n, 9 * big_n),
                g1.reshape(big_n, 3 * big_n) - g1.transpose(2, 1, 0).reshape(big_n, 3 * big_n),
                -kmat,
                -dmat,
            ],
            axis=1,
        ),
    )


def cantilever_frequencies(sat: Satellite, n: int | None = None):
    """lam_k^2 sqrt(EJ / (m1 L^3)) (rad/s) of the beam families; ``None`` for polynomial shapes."""
    b = sat.booms
    lam = mode_roots(b.mode_shape, n or b.n_modes, b.mass_ratio)
    if lam is None:
        return None
    return lam**2 * jnp.sqrt(b.bending_stiffness / (b.mass * b.length**3))
