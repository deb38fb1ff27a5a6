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

Non-ideal attachment (``Booms.root_stiffness``): with rotational root springs
k_r and dashpots c_r the shapes of each bending plane are those of the boom on its spring
(``_spring_modes``), with phi_a'(0) != 0; nothing above assumes a zero root slope (the
foreshortening integral runs from the root, so it carries the rigid rotation about the hinge and
its gravity-gradient and centrifugal stiffness), but the integrals become per plane. The spring
adds (k_r / L^2) phi'(0) phi'(0)^T to the stiffness and the dashpot (c_r / L^2) phi'(0) phi'(0)^T
to the damping of each boom's coordinates of that plane.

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
from ._satellite import Booms, Satellite, boom_geometry
from ._spring_modes import spring_mode_functions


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
    return _integrals_from_shapes(phi, d1, d2, s, w)


def _integrals_from_shapes(phi, d1, d2, s, w) -> ModalIntegrals:
    """The integrals of shapes sampled at the quadrature nodes ``s`` and, last, at the tip."""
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


def plane_integrals(booms: Booms, n_quad: int = 64):
    """The modal integrals of each bending plane (they differ when the root springs do).

    **Arguments:**

    - `booms`: the booms; clamped roots, or rotational root springs (``root_stiffness``), whose
      dimensionless stiffness kappa = k_r L / EJ of each plane selects its mode shapes
      (the spring-hinged families of ``MODE_SHAPES``).
    - `n_quad`: Gauss-Legendre points.

    **Returns:** `(planes, cross, root_slope)`: `planes` a ``ModalIntegrals`` whose leaves have a
    leading axis [in-plane, out-of-plane]; `cross` (2, 2, n, n) = int phi_a^p phi_b^q ds between
    the planes' shapes (the in-plane and out-of-plane bending of one boom share its mass);
    `root_slope` (2, n) = phi_a'(0) of each plane (zero for a clamped root).
    """
    n = booms.n_modes
    if not booms.root_springs:
        ints = modal_integrals(booms.mode_shape, n, booms.mass_ratio, n_quad)
        planes = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), ints)
        cross = jnp.broadcast_to(ints.A_star, (2, 2, n, n))
        return planes, cross, jnp.zeros((2, n))
    s, w = gauss_legendre(n_quad)
    s, w = jnp.asarray(s), jnp.asarray(w)
    kappa = booms.root_stiffness_planes * booms.length / booms.bending_stiffness
    nodes = jnp.concatenate([s, jnp.ones((1,)), jnp.zeros((1,))])  # quadrature, tip, root

    def shapes(k):
        return spring_mode_functions(booms.mode_shape, n, booms.mass_ratio, k, nodes, n_quad)

    phi, d1, d2, _ = jax.vmap(shapes)(kappa)  # (2, n, n_quad + 2)
    planes = jax.vmap(_integrals_from_shapes, in_axes=(0, 0, 0, None, None))(
        phi[..., :-1], d1[..., :-1], d2[..., :-1], s, w
    )
    cross = jnp.einsum("pam,qbm,m->pqab", phi[..., :-2], phi[..., :-2], w)
    return planes, cross, d1[..., -1]


SHAPE_NODES = 16  # Gauss-Legendre nodes of ``ModeSamples`` (the distributed loads' quadrature)


class ModeSamples(eqx.Module):
    """The assumed mode shapes of each bending plane sampled along the boom, for the models of
    distributed loads and sensors (drag, thermal bending, tip-rate sensors), which must use the
    very shapes of the equations of motion (clamped, or on root springs).

    Shapes: `nodes`, `weights` (m,) a Gauss-Legendre rule on [0, 1] in s = x / L; `phi`, `dphi`
    (2, n, m) phi_a(s) and phi_a'(s) = d phi_a / ds at the nodes, leading axis [in-plane,
    out-of-plane]; `tip` (2, n) phi_a(1); `tip_slope` (2, n) phi_a'(1); `root_slope` (2, n)
    phi_a'(0) (zero for clamped roots).
    """

    nodes: jax.Array
    weights: jax.Array
    phi: jax.Array
    dphi: jax.Array
    tip: jax.Array
    tip_slope: jax.Array
    root_slope: jax.Array


def mode_samples(booms: Booms, n_nodes: int = SHAPE_NODES, n_quad: int = 64) -> ModeSamples:
    """The booms' mode shapes of each plane at ``n_nodes`` Gauss-Legendre nodes, the tip and the
    root (``ModeSamples``); the same shapes as ``plane_integrals`` (``n_quad`` as there)."""
    n = booms.n_modes
    s, w = gauss_legendre(n_nodes)
    s, w = jnp.asarray(s), jnp.asarray(w)
    pts = jnp.concatenate([s, jnp.ones((1,)), jnp.zeros((1,))])  # nodes, tip, root
    if booms.root_springs:
        kappa = booms.root_stiffness_planes * booms.length / booms.bending_stiffness
        phi, d1, _, _ = jax.vmap(
            lambda k: spring_mode_functions(booms.mode_shape, n, booms.mass_ratio, k, pts, n_quad)
        )(kappa)
    else:
        phi, d1, _, _ = mode_functions(booms.mode_shape, n, booms.mass_ratio, pts, n_quad)
        phi, d1 = jnp.stack([phi, phi]), jnp.stack([d1, d1])
    return ModeSamples(
        nodes=s,
        weights=w,
        phi=phi[..., :-2],
        dphi=d1[..., :-2],
        tip=phi[..., -2],
        tip_slope=d1[..., -2],
        root_slope=d1[..., -1],
    )


class Coefficients(eqx.Module):
    """Constant tensors of the (4n+3)-DOF equations, about the deformed satellite's centre of mass.

    Shapes with N = 4n: `theta0` (3, 3), `theta1` (N, 3, 3), `theta2` (N, N, 3, 3) symmetric in
    its first two indices, `g0` (3, N), `g1` (N, 3, N) (G(q)[:, l] = g0[:, l] + q_k g1[k, :, l]),
    `a` (N, N) modal mass with recoil, `a_inv`, `k` (N, N) stiffness, `d` (N, N) damping,
    `mass` total (kg), `c0` (3,) undeformed centre of mass in body axes (m, from P).
    Geometry for outputs: `roots`, `axes`, `inplane` (2, 3), `length`, `phi_tip` (n,),
    `l_ab` (n, n). `integrals`, `phi_tip`, `l_ab` and `boom_frequencies` are those of the
    in-plane bending, which with clamped roots (or equal root springs) serve both planes;
    `plane_integrals` holds them per plane (leading axis [in-plane, out-of-plane]) and
    `root_slope` (2, n) the root slopes phi_a'(0) (zero for clamped roots).
    `bending_stiffness` EJ (N m^2) and `shapes` (``ModeSamples``): what the models of loads and
    sensors read (they take every model quantity from here, never from copies of their own).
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
    plane_integrals: ModalIntegrals
    root_slope: jax.Array
    bending_stiffness: jax.Array
    shapes: ModeSamples
    boom_frequencies: jax.Array
    zeta: jax.Array
    # Packed forms of the tensors above for the force evaluation: every term is a constant
    # matrix times a vector of state monomials, so the hot path is three small matrix products
    # plus fused elementwise work. Symmetric 3x3 tensors keep their 6 independent entries
    # (order ``SYM6``) and the quadratic terms their N(N+1)/2 pairs k <= l (``np.triu_indices``),
    # which halves the work. See ``_dynamics.forces``.
    theta0_6: jax.Array  # (6,)
    lin_rows: jax.Array  # (6 + 3N, N): rows [theta1 (ij; k); g1 (i, l; k)]
    quad_rows: jax.Array  # (6, N(N+1)/2): theta2 (ij; k <= l), off-diagonal pairs doubled
    fq_matrix: jax.Array  # (N, 6 + 6N + 3N + 2N): [theta1 : W | 2 theta2 : q W | gyro | -K | -D]
    # The same terms regrouped for the fused hot path (``_dynamics.accelerations``), A^-1 folded
    # in: everything linear in q is one product rows_q @ q, everything linear in q' one product
    # rows_qd @ q' (the quadratic terms as q . (Theta2 q)), so a force evaluation is two
    # matrix-vector products plus elementwise work. Row blocks:
    #   rows_q:  [theta1 (6) | G1 (3N) | Theta2 (6N) | A^-1 G1 (3N) | A^-1 Theta2 (6N) | A^-1 K (N)]
    #   rows_qd: [theta1 (6) | G1 (3N) | A^-1 G1 (3N) | A^-1 H (3N) | A^-1 D (N)]
    rows_q: jax.Array  # (6 + 19N, N)
    rows_qd: jax.Array  # (6 + 10N, N)
    ainv_g0: jax.Array  # (N, 3): A^-1 G0^T
    ainv_t1w: jax.Array  # (N, 6): A^-1 (theta1 : W weights)

    @property
    def undeformed_tips(self) -> jax.Array:
        """(2, 3) the undeformed tip positions (m, body axes, from the hub's centre of mass)."""
        return self.roots + self.length * self.axes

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
    planes, cross, slope = plane_integrals(booms, n_quad)
    ints = jax.tree_util.tree_map(lambda x: x[0], planes)  # in-plane (both, for clamped roots)
    roots, axes, inplane = boom_geometry(booms)
    x2 = jnp.array([0.0, 1.0, 0.0])

    # Boom moments (dm = m1 ds on [0, 1] plus m2 at s = 1), identical for both booms; a leading
    # plane index p (0 in-plane, 1 out-of-plane), since root springs may differ by plane.
    mb = m1 + m2
    s1 = 0.5 * m1 + m2
    s2 = m1 / 3.0 + m2
    tips = planes.phi_tip  # (2, n)
    mvec = m1 * planes.n_a + m2 * tips  # int phi dm       (seed m^alpha)
    hvec = m1 * planes.n_star + m2 * tips  # int s phi dm
    if booms.root_springs:
        amat = m1 * cross + m2 * jnp.einsum("pa,qb->pqab", tips, tips)  # (seed A^ab), (2, 2, n, n)
    else:  # the same for one shared plane, written so that the clamped result stays bit for bit
        amat1 = m1 * ints.A_star + m2 * jnp.outer(ints.phi_tip, ints.phi_tip)
        amat = jnp.broadcast_to(amat1, (2, 2, n, n))
    pmat = m1 * planes.m_ab + m2 * planes.l_ab  # int Phi dm
    smat = m1 * planes.m_star_ab + m2 * planes.l_ab  # int s Phi dm      (seed m_*^ab)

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
    pk, pl = np.ix_(plane_of, plane_of)
    mvec_k, hvec_k = mvec[plane_of, mode_of], hvec[plane_of, mode_of]

    a1 = dirs * mvec_k[:, None]  # (N, 3): int U_k dm
    r1 = rr_k * mvec_k[:, None] + L * ax_k * hvec_k[:, None]  # int (r - c0) phi_a dm
    aa = amat[pk, pl, mi, mj] * same_boom  # (N, N): int phi_a phi_b dm over a common boom
    p2 = pmat[pk, mi, mj] * same_plane
    s2m = smat[pk, mi, mj] * same_plane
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

    zeta = jnp.broadcast_to(damping_ratio(booms.log_decrement), (n,))
    if booms.root_springs:
        # Per plane: bending plus the root spring's 1/2 k_r (w'(0) / L)^2, structural damping
        # on the modes of the boom on its spring, plus the root dashpot's 1/2 c_r (w'(0)' / L)^2.
        root = jnp.einsum("pa,pb->pab", slope, slope) / L**2
        kr, cr = booms.root_stiffness_planes, booms.root_damping_planes
        stiff = booms.bending_stiffness / L**3 * planes.k_ab + kr[:, None, None] * root
        damp, omega = jax.vmap(_modal_damping, in_axes=(0, 0, None))(
            amat[[0, 1], [0, 1]], stiff, zeta
        )
        damp = damp + cr[:, None, None] * root
        omega_boom = omega[0]
        kmat = jax.scipy.linalg.block_diag(stiff[0], stiff[1], stiff[0], stiff[1])
        dmat = jax.scipy.linalg.block_diag(damp[0], damp[1], damp[0], damp[1])
    else:
        stiff = booms.bending_stiffness / L**3 * ints.k_ab
        damp, omega_boom = _modal_damping(amat[0, 0], stiff, zeta)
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
        plane_integrals=planes,
        root_slope=slope,
        bending_stiffness=jnp.asarray(booms.bending_stiffness, float),
        shapes=mode_samples(booms, n_quad=n_quad),
        boom_frequencies=omega_boom,
        zeta=zeta,
        **_packed(theta0, theta1, theta2, g0, g1, kmat, dmat, a_inv),
    )


SYM6 = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # independent entries of a 3x3 symmetric
_SYM6_FLAT = np.array([3 * i + j for i, j in SYM6])
_SYM6_WEIGHT = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])  # W : S = sum_a weight_a W_a S_a


def _packed(theta0, theta1, theta2, g0, g1, kmat, dmat, a_inv):
    """The packed coefficient matrices of the force evaluation (see ``Coefficients``)."""
    big_n = kmat.shape[0]
    t1 = theta1.reshape(big_n, 9)[:, _SYM6_FLAT]  # (N, 6)
    t2 = theta2.reshape(big_n, big_n, 9)[:, :, _SYM6_FLAT]  # (N, N, 6)
    ku, lu = np.triu_indices(big_n)
    pair_weight = np.where(ku == lu, 1.0, 2.0)
    gyro = g1.reshape(big_n, 3 * big_n) - g1.transpose(2, 1, 0).reshape(big_n, 3 * big_n)
    # G[i, l] = g0[i, l] + q_k g1[k, i, l]: rows (i, l), columns k.
    g_rows = g1.transpose(1, 2, 0).reshape(3 * big_n, big_n)
    # Theta2 q: rows (a, k), columns l, entries theta2[k, l, a] (symmetric in k, l).
    t2_rows = t2.transpose(2, 0, 1).reshape(6 * big_n, big_n)
    # A^-1 G^T[m, i] = sum_k Ainv[m, k] G[i, k]: rows (m, i), columns l (of q_l g1[l, i, k]).
    ag_rows = jnp.einsum("mk,lik->mil", a_inv, g1).reshape(3 * big_n, big_n)
    # A^-1 of the gyroscopic term's first part, sum_l g1[k, i, l] q'_l: rows (m, i), columns l.
    ah_rows = jnp.einsum("mk,kil->mil", a_inv, g1).reshape(3 * big_n, big_n)
    at2_rows = jnp.einsum("mk,kla->aml", a_inv, t2).reshape(6 * big_n, big_n)
    return {
        "theta0_6": theta0.reshape(9)[_SYM6_FLAT],
        "lin_rows": jnp.concatenate([t1.T, g1.transpose(1, 2, 0).reshape(3 * big_n, big_n)]),
        "quad_rows": (t2[ku, lu] * pair_weight[:, None]).T,
        "fq_matrix": jnp.concatenate(
            [
                t1 * _SYM6_WEIGHT,
                2.0 * (t2 * _SYM6_WEIGHT).reshape(big_n, 6 * big_n),
                gyro,
                -kmat,
                -dmat,
            ],
            axis=1,
        ),
        "rows_q": jnp.concatenate([t1.T, g_rows, t2_rows, ag_rows, at2_rows, a_inv @ kmat]),
        "rows_qd": jnp.concatenate([t1.T, g_rows, ag_rows, ah_rows, a_inv @ dmat]),
        "ainv_g0": a_inv @ g0.T,
        "ainv_t1w": a_inv @ (t1 * _SYM6_WEIGHT),
    }


def cantilever_frequencies(sat: Satellite, n: int | None = None):
    """lam_k^2 sqrt(EJ / (m1 L^3)) (rad/s) of the beam families; ``None`` for polynomial shapes."""
    b = sat.booms
    lam = mode_roots(b.mode_shape, n or b.n_modes, b.mass_ratio)
    if lam is None:
        return None
    return lam**2 * jnp.sqrt(b.bending_stiffness / (b.mass * b.length**3))
