"""Cross-check of the seed's printed coefficients and scalar equations against flexsat's tensors.

The seed is T.V. Kharitonova, PMM 30(3), 1966 (OCR'd translation in
shared/seed/kharitonova-1966-pmm-30-3.txt). Every "seed" quantity below is written out
independently from the printed (2.9)/(2.19)/(2.23)/(2.26) (or, where the print is garbled, from
the corrected form, with the printed version quoted in a comment) and evaluated with flexsat's
(2.10) integrals; it is then compared with the corresponding entry of ``flexsat.coefficients`` or
with ``flexsat.forces`` on small states. See docs/seed_crosscheck.md for the verdict table.

Like with like:
- the seed measures positions from the satellite's centre of mass C, flexsat from the hub's centre
  of mass P and takes its tensors about the undeformed centre of mass c0: the satellite here is
  chosen with R2 = -L (m1/2 + m2) sin g / (m1 + m2), so that c0 = 0 and C = P;
- flexsat's free-body tensors carry the hub-recoil terms -(...)a^k a^l / M that the print keeps in
  its translational (V_C) terms; they are stripped explicitly with the seed's a^alpha;
- coordinate order: flexsat [q_1..q_n, q_{n+1}..q_{2n}, q*_1..q*_n, q*_{n+1}..q*_{2n}].
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs

jax.config.update("jax_enable_x64", True)

N_MODES = 2
G = 0.4  # mounting angle (rad), a swept configuration
L, M0, M1, M2, EJ, R1 = 15.0, 100.0, 2.0, 5.0, 5.0, 0.5
R2 = -L * (M1 / 2 + M2) * np.sin(G) / (M1 + M2)  # puts the undeformed centre of mass at P
HUB_J = [10.0, 12.0, 8.0]
RTOL = 1e-10

sg, cg = np.sin(G), np.cos(G)
i1, i2, i3 = np.eye(3)


def sym(u, v):
    """The symmetric dyad u v + v u."""
    return np.outer(u, v) + np.outer(v, u)


class Seed:
    """The seed's (2.9) quantities, written from the print, evaluated with flexsat's (2.10)."""

    def __init__(self, ints, n):
        n_a, ns, tip = (np.asarray(x) for x in (ints.n_a, ints.n_star, ints.phi_tip))
        a_star, l_ab = np.asarray(ints.A_star), np.asarray(ints.l_ab)
        m_ab, ms_ab = np.asarray(ints.m_ab), np.asarray(ints.m_star_ab)
        self.n = n
        self.M = M0 + 2 * (M1 + M2)
        # (2.9): m^a = m1 n^a + m2 phi_a(1), m_*^ab = m1 m^ab + m2 l^ab,
        #        A^ab = m1 A_*^ab + m2 phi_a(1) phi_b(1)
        self.m = M1 * n_a + M2 * tip
        self.mstar = M1 * m_ab + M2 * l_ab
        self.A = M1 * a_star + M2 * np.outer(tip, tip)
        # (2.9): g_1^a = m1 (R1 n^a + L cos g n_*^a) + m2 (R1 + L cos g) phi_a(1)
        #        g_2^a = m1 (R2 n^a + L sin g n_*^a) + m2 (R2 + L sin g) phi_a(1)
        self.g1 = M1 * (R1 * n_a + L * cg * ns) + M2 * (R1 + L * cg) * tip
        self.g2 = M1 * (R2 * n_a + L * sg * ns) + M2 * (R2 + L * sg) * tip
        # Printed "g^a = cos g g_1^a + sin g g_3^a": g_3 is an OCR slip for g_2 (there is no g_3).
        self.g = cg * self.g1 + sg * self.g2
        # d_1, d_2 are used in the printed Q^{ab} and (2.23) but their definitions are lost in
        # the OCR. Reconstructed by analogy with g_1, g_2 (first moments of the foreshortening,
        # the 1/L of U^{ab} = L^-1 (i1 sin g - i3 cos g) int_0^s phi' phi' absorbed):
        self.d1 = (M1 * (R1 * m_ab + L * cg * ms_ab) + M2 * (R1 + L * cg) * l_ab) / L
        self.d2 = (M1 * (R2 * m_ab + L * sg * ms_ab) + M2 * (R2 + L * sg) * l_ab) / L
        # Lambda components. Printed (legible):
        #   Lambda_22^a = m^a (R1 sin g - R2 cos g),  Lambda_13^a = (cos g g_1^a - sin g g_2^a)/2,
        #   Lambda_12^{n+a} = -g_2^a / 2,  Lambda_23^{n+a} = g_1^a / 2
        # (the last two printed with garbled labels "Lambda_13^{n+a}", "Lambda_43^{n+a}").
        self.L22 = self.m * (R1 * sg - R2 * cg)
        self.L13 = 0.5 * (cg * self.g1 - sg * self.g2)
        self.L12n = -0.5 * self.g2
        self.L23n = 0.5 * self.g1
        # Garbled in the print ("Lambda_2^a = -i(1i Lambda_33^a - cos g g_2^a"); reconstructed:
        self.L11 = sg * self.g1
        self.L33 = -cg * self.g2
        # G^{ab} = m_*^{ab} L^-1 (R1 sin g - R2 cos g)  (printed, legible)
        self.Gab = self.mstar / L * (R1 * sg - R2 * cg)

    # ---- index helpers: flexsat coordinate of seed q_a, q_{n+a}, q*_a, q*_{n+a}
    def idx(self, boom, plane, a):
        return (2 * boom + plane) * self.n + a

    def a_vec(self, boom, plane, a):
        """(2.9): a_1^a = m^a (i1 cos g + i3 sin g), a_2^a = m^a (-i1 cos g + i3 sin g),
        a_i^{n+a} = m^a i2."""
        if plane == 1:
            return self.m[a] * i2
        return self.m[a] * (i1 * cg + i3 * sg if boom == 0 else -i1 * cg + i3 * sg)

    def all_a(self):
        out = np.zeros((4 * self.n, 3))
        for b in range(2):
            for p in range(2):
                for a in range(self.n):
                    out[self.idx(b, p, a)] = self.a_vec(b, p, a)
        return out

    def Lambda(self, boom, plane, a):
        """Lambda^k as a 3x3 tensor, from the printed component forms.

        Printed:   Lambda_1^a = i1i1 L11 + i2i2 L22 + i3i3 L33 - (i1i3 + i3i1) L13
                   Lambda_2^a = -i1i1 L11 - i2i2 L22 + i3i3 L33 - (i1i3 + i3i1) L13   <- garbled
                   Lambda_1^{n+a} = -(i1i2 + i2i1) L12^{n+a} - (i3i2 + i2i3) L23^{n+a}
                   Lambda_2^{n+a} = -(i1i2 + i2i1) L12^{n+a} + (i3i2 + i2i3) L23^{n+a}
        Correction: the i3i3 term of Lambda_2^a must be -i3i3 L33 (boom 2 is the mirror image of
        boom 1 in x3 with its in-plane direction reversed, so Lambda_2 = -S Lambda_1 S,
        S = diag(1, 1, -1): all diagonal entries flip). The print's own (2.11) and (2.19) use
        L33 with y_a = q_a - q*_a, i.e. as antisymmetric between the booms, as corrected here.
        """
        s = 1.0 if boom == 0 else -1.0
        if plane == 0:
            diag = np.diag([self.L11[a], self.L22[a], self.L33[a]])
            return s * diag - sym(i1, i3) * self.L13[a]
        return -sym(i1, i2) * self.L12n[a] - s * sym(i3, i2) * self.L23n[a]

    def Q(self, boom, pk, a, pl, b):
        """Q^{kl} (same boom) from the printed component forms (recoil-free).

        Printed, legible:
          Q_1^{a,n+b} = Q_1^{n+a,b} = -1/2 A^{ab} [(i1i2 + i2i1) cos g + (i2i3 + i3i2) sin g]
          Q_2^{a,n+b} = Q_2^{n+a,b} =  1/2 A^{ab} [(i1i2 + i2i1) cos g - (i2i3 + i3i2) sin g]
            (the second printed with the label "Q_3^{a,n+b}")
          Q_11^{ab} = sin^2 g A^{ab} - cos g d_1^{ab},  Q_33^{ab} = cos^2 g A^{ab} - sin g d_2^{ab}
        Garbled (reconstructed from (1.16) with (2.7)-(2.8), in the printed pattern
        Q_1^{ab} = i1i1 Q11 + i2i2 Q22 + i3i3 Q33 - (i1i3 + i3i1) Q13, Q_2 with Q13 -> -Q13):
          Q_22^{ab} = A^{ab} - sin g d_2^{ab} - cos g d_1^{ab}   (= Q_11^{ab} + Q_33^{ab})
          Q_13^{ab} = sin g cos g A^{ab} + (cos g d_2^{ab} + sin g d_1^{ab}) / 2
          Q_11^{n+a,n+b} = A - cos g d_1, Q_22^{n+a,n+b} = -sin g d_2 - cos g d_1,
          Q_33^{n+a,n+b} = A - sin g d_2, Q_13^{n+a,n+b} = (cos g d_2 + sin g d_1) / 2.
        """
        A, d1, d2 = self.A[a, b], self.d1[a, b], self.d2[a, b]
        s = 1.0 if boom == 0 else -1.0
        if pk != pl:
            if boom == 0:
                return -0.5 * A * (sym(i1, i2) * cg + sym(i2, i3) * sg)
            return 0.5 * A * (sym(i1, i2) * cg - sym(i2, i3) * sg)
        if pk == 0:
            q11, q22, q33 = sg**2 * A - cg * d1, A - sg * d2 - cg * d1, cg**2 * A - sg * d2
            q13 = sg * cg * A + 0.5 * (cg * d2 + sg * d1)
        else:
            q11, q22, q33 = A - cg * d1, -sg * d2 - cg * d1, A - sg * d2
            q13 = 0.5 * (cg * d2 + sg * d1)
        return np.diag([q11, q22, q33]) - s * sym(i1, i3) * q13

    def G_alpha(self, boom, plane, a):
        """(2.9): G_i^a = g^a i2, G_1^{n+a} = -i1 g_1^a - i3 g_2^a, G_2^{n+a} = i1 g_1^a - i3 g_2^a."""
        if plane == 0:
            return self.g[a] * i2
        return (-i1 if boom == 0 else i1) * self.g1[a] - i3 * self.g2[a]

    def G_kl(self, boom, pk, a, pl, b):
        """G^{kl} = Gamma^{kl} + int r x U^{kl} dm (seed (1.16)), same boom, k = (pk, a), l = (pl, b).

        Printed, legible:
          G_1^{ba} = G_1^{n+b,n+a} = G^{ab} i2,   G_2^{ba} = G_2^{n+b,n+a} = -G^{ab} i2
          Gamma_1^{a,n+b} = A^{ab} (i3 cos g - i1 sin g)
          Gamma_2^{a,n+b} = -A^{ab} (i3 cos g + i1 sin g)
          G_2^{n+b,a} = Gamma_2^{n+b,a} = A^{ab} (i3 cos g + i1 sin g)
        Printed, wrong: "G_1^{n+b,a} = Gamma_1^{n+b,a} = A^{ab} (i3 cos g + i1 sin g)" (a copy of
          the boom-2 line). Gamma^{n+b,a} = -Gamma^{a,n+b} (cross product), so the correct form
          is G_1^{n+b,a} = A^{ab} (i1 sin g - i3 cos g).
        """
        A = self.A[a, b]
        if pk == pl:
            return (1.0 if boom == 0 else -1.0) * self.Gab[a, b] * i2
        if pk == 0:  # Gamma^{a, n+b}
            return A * (i3 * cg - i1 * sg) if boom == 0 else -A * (i3 * cg + i1 * sg)
        # Gamma^{n+b, a}
        return A * (i1 * sg - i3 * cg) if boom == 0 else A * (i3 * cg + i1 * sg)


@pytest.fixture(scope="module")
def setup():
    sat = fs.Satellite(
        fs.Hub(M0, HUB_J),
        fs.Booms(
            length=L,
            mass=M1,
            tip_mass=M2,
            bending_stiffness=EJ,
            mount_angle=G,
            root_offset=[R2, R1],
            n_modes=N_MODES,
        ),
    )
    c = fs.coefficients(sat)
    ints = jax.jit(fs.modal_integrals, static_argnums=(0, 1))("clamped_free_tip", N_MODES, M2 / M1)
    return sat, c, Seed(ints, N_MODES), ints


def close(actual, expected, rtol=RTOL, scale=None):
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = scale if scale is not None else max(np.max(np.abs(expected)), 1e-300)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def coords(seed):
    """(boom, plane, mode) for every flexsat coordinate index."""
    return [(b, p, a) for b in range(2) for p in range(2) for a in range(seed.n)]


# ------------------------------------------------------------------------------------------------
# Setup sanity: C = P, total mass, undeformed inertia (seed (1.6), the A, B, C of (2.11)-(2.13))
# ------------------------------------------------------------------------------------------------


def test_centre_of_mass_at_hub_origin(setup):
    _, c, seed, _ = setup
    np.testing.assert_allclose(np.asarray(c.c0), 0.0, atol=1e-12)
    close(c.mass, seed.M)


def test_theta0_principal_moments(setup):
    """Theta^C of (1.6) about C = P by independent quadrature: diag(A, B, C), no products."""
    _, c, _, _ = setup
    s, w = np.polynomial.legendre.leggauss(8)
    s, w = 0.5 * (s + 1), 0.5 * w
    theta = np.diag(HUB_J)
    for root, e in [((-R2, 0, R1), (-sg, 0, cg)), ((-R2, 0, -R1), (-sg, 0, -cg))]:
        pts = np.asarray(root) + L * np.outer(np.append(s, 1.0), e)
        dm = np.append(M1 * w, M2)
        for p, m in zip(pts, dm):
            theta = theta + m * (p @ p * np.eye(3) - np.outer(p, p))
    close(c.theta0, theta)
    assert abs(float(c.theta0[0, 2])) < 1e-9 * float(c.theta0[0, 0])


# ------------------------------------------------------------------------------------------------
# (2.9) coefficients against flexsat's tensors
# ------------------------------------------------------------------------------------------------


def test_a_alpha(setup):
    """a^a = int U^a dm (2.9) against Coefficients.a1."""
    _, c, seed, _ = setup
    close(c.a1, seed.all_a())


def test_a_alpha_beta(setup):
    """(2.9): a_1^{ab} = a_1^{n+a,n+b} = m_*^{ab} L^-1 (i1 sin g - i3 cos g),
    a_2^{ab} = a_2^{n+a,n+b} = m_*^{ab} L^-1 (i1 sin g + i3 cos g), a_i^{a,n+b} = 0, and
    nothing between the booms; against Coefficients.a2 (N, N, 3)."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    expect = np.zeros((big_n, big_n, 3))
    for b, p, a in coords(seed):
        for b2, p2, bb in coords(seed):
            if b == b2 and p == p2:
                e = i1 * sg - i3 * cg if b == 0 else i1 * sg + i3 * cg
                expect[seed.idx(b, p, a), seed.idx(b2, p2, bb)] = seed.mstar[a, bb] / L * e
    close(c.a2, expect)


def test_A_alpha_beta_with_recoil(setup):
    """(2.9): A^{ab} = A_i^{ab} = A_i^{n+a,n+b} = m1 A_*^{ab} + m2 phi_a(1) phi_b(1),
    A_i^{a,n+b} = 0. flexsat's modal mass is the free-body one, A - a^k.a^l / M."""
    _, c, seed, _ = setup
    expect = np.kron(np.eye(4), seed.A)
    av = seed.all_a()
    close(c.a, expect - av @ av.T / seed.M)
    close(np.asarray(c.a) + av @ av.T / seed.M, expect)


def test_G_alpha(setup):
    """G^a = int r x U^a dm (2.9) with g_1, g_2, g against Coefficients.g0 (3, N)."""
    _, c, seed, _ = setup
    expect = np.stack([seed.G_alpha(b, p, a) for b, p, a in coords(seed)], axis=1)
    close(c.g0, expect)


def test_g_is_G_component(setup):
    """g^a = cos g g_1^a + sin g g_2^a (printed "... + sin g g_3^a", an OCR slip) is the x2
    component of G_1^a; the printed g_1, g_2 are minus / plus the x1 / x3 components of
    G_1^{n+a}."""
    _, c, seed, _ = setup
    n = seed.n
    g0 = np.asarray(c.g0)
    close(g0[1, :n], seed.g)
    close(-g0[0, n : 2 * n], seed.g1)
    close(-g0[2, n : 2 * n], seed.g2)


def test_Lambda(setup):
    """theta1 = 2 Lambda^k against the printed Lambda components (boom 2 corrected, see
    Seed.Lambda)."""
    _, c, seed, _ = setup
    for b, p, a in coords(seed):
        close(
            np.asarray(c.theta1[seed.idx(b, p, a)]) / 2,
            seed.Lambda(b, p, a),
            scale=np.max(np.abs(c.theta1)),
        )


def test_Lambda_printed_components(setup):
    """Entry by entry: Lambda_22^a = m^a (R1 sin g - R2 cos g), Lambda_13^a = (cos g g_1 - sin g g_2)/2
    (enters with a minus sign, as printed), Lambda_12^{n+a} = -g_2/2, Lambda_23^{n+a} = g_1/2."""
    _, c, seed, _ = setup
    n = seed.n
    lam = np.asarray(c.theta1) / 2
    close(lam[:n, 1, 1], seed.L22)
    close(-lam[:n, 0, 2], seed.L13)
    close(-lam[n : 2 * n, 0, 1], seed.L12n)
    close(-lam[n : 2 * n, 1, 2], seed.L23n)
    # boom 2: Lambda_2^{n+a} has +(i3i2 + i2i3) L23
    close(lam[3 * n :, 1, 2], seed.L23n)
    # the printed Lambda_22 and the g-form agree: m (R1 sin - R2 cos) = sin g g_1 - cos g g_2
    close(seed.L22, sg * seed.g1 - cg * seed.g2)


def test_Lambda_2_printed_i3i3_sign_is_wrong(setup):
    """The printed Lambda_2^a has "+ i3i3 Lambda_33^a": flexsat has -Lambda_33 (mirror symmetry)."""
    _, c, seed, _ = setup
    n = seed.n
    lam2 = np.asarray(c.theta1[2 * n : 3 * n]) / 2
    close(lam2[:, 2, 2], -seed.L33)
    assert np.all(np.abs(lam2[:, 2, 2] - seed.L33) > 1e-3 * np.abs(seed.L33))


def _recoil_dyadic(av, M):
    """Recoil part of Theta2: -[(a_k.a_l) E - (a_k a_l + a_l a_k)/2] / M."""
    dots = av @ av.T
    outer = np.einsum("ki,lj->klij", av, av)
    return -(dots[..., None, None] * np.eye(3) - 0.5 * (outer + outer.transpose(0, 1, 3, 2))) / M


def test_Q_alpha_beta(setup):
    """theta2 (recoil stripped) against Q^{kl} from the printed / reconstructed components; zero
    between the booms (the seed's Q has no cross-boom entries)."""
    _, c, seed, _ = setup
    av = seed.all_a()
    th2 = np.asarray(c.theta2) - _recoil_dyadic(av, seed.M)
    scale = np.max(np.abs(th2))
    for b, p, a in coords(seed):
        for b2, p2, bb in coords(seed):
            k, l = seed.idx(b, p, a), seed.idx(b2, p2, bb)
            expect = seed.Q(b, p, a, p2, bb) if b == b2 else np.zeros((3, 3))
            close(th2[k, l], expect, scale=scale)


def test_Q_printed_entries(setup):
    """The legible printed entries alone: Q_11^{ab} = sin^2 g A - cos g d_1,
    Q_33^{ab} = cos^2 g A - sin g d_2, Q^{a,n+b} = -A/2 [(i1i2+i2i1) cos g + (i2i3+i3i2) sin g]."""
    _, c, seed, _ = setup
    n = seed.n
    av = seed.all_a()
    th2 = np.asarray(c.theta2) - _recoil_dyadic(av, seed.M)
    blk = th2[:n, :n]
    close(blk[:, :, 0, 0], sg**2 * seed.A - cg * seed.d1)
    close(blk[:, :, 2, 2], cg**2 * seed.A - sg * seed.d2)
    mix = th2[:n, n : 2 * n]
    close(mix[:, :, 0, 1], -0.5 * seed.A * cg)
    close(mix[:, :, 1, 2], -0.5 * seed.A * sg)
    mix2 = th2[2 * n : 3 * n, 3 * n :]
    close(mix2[:, :, 0, 1], 0.5 * seed.A * cg)
    close(mix2[:, :, 1, 2], -0.5 * seed.A * sg)


def test_G_kl_and_Gamma(setup):
    """g1[k, :, l] = G^{kl} = Gamma^{kl} + int r x U^{kl} dm (recoil -a^k x a^l / M stripped)
    against the printed G^{ab} i2, Gamma^{a,n+b}, Gamma^{n+b,a} (G_1^{n+b,a} corrected)."""
    _, c, seed, _ = setup
    av = seed.all_a()
    g1 = np.asarray(c.g1).transpose(0, 2, 1) + np.cross(av[:, None, :], av[None, :, :]) / seed.M
    scale = np.max(np.abs(g1))
    for b, p, a in coords(seed):
        for b2, p2, bb in coords(seed):
            k, l = seed.idx(b, p, a), seed.idx(b2, p2, bb)
            expect = seed.G_kl(b, p, a, p2, bb) if b == b2 else np.zeros(3)
            close(g1[k, l], expect, scale=scale)


def test_G1_n_beta_alpha_printed_form_is_wrong(setup):
    """Printed "G_1^{n+b,a} = A^{ab} (i3 cos g + i1 sin g)": the i3 sign is wrong."""
    _, c, seed, _ = setup
    n = seed.n
    g1 = np.asarray(c.g1).transpose(0, 2, 1)
    av = seed.all_a()
    g1 = g1 + np.cross(av[:, None, :], av[None, :, :]) / seed.M
    block = g1[n : 2 * n, :n]  # k = n+b (out-of-plane), l = a (in-plane), boom 1
    close(block[:, :, 2], -seed.A.T * cg)
    assert np.all(np.sign(block[:, :, 2]) == -np.sign(seed.A.T * cg))
    close(block[:, :, 0], seed.A.T * sg)


def test_recoil_is_the_only_cross_boom_coupling(setup):
    """The free-body tensors couple the two booms only through the -a a / M recoil."""
    _, c, seed, _ = setup
    n, av, M = seed.n, seed.all_a(), seed.M
    close(
        np.asarray(c.a)[: 2 * n, 2 * n :],
        -(av @ av.T)[: 2 * n, 2 * n :] / M,
        scale=np.max(np.abs(seed.A)),
    )
    close(
        np.asarray(c.theta2)[: 2 * n, 2 * n :],
        _recoil_dyadic(av, M)[: 2 * n, 2 * n :],
        scale=np.max(np.abs(c.theta2)),
    )


def _beam_roots_numpy(n, mu):
    """Roots of 1 + cos l cosh l + mu l (cos l sinh l - sin l cosh l) = 0 (numpy bisection)."""
    f = lambda x: 1 / np.cosh(x) + np.cos(x) + mu * x * (np.cos(x) * np.tanh(x) - np.sin(x))
    grid = np.linspace(1e-3, (2 * n - 1) * np.pi / 2 + 0.5, 20001)
    idx = np.nonzero(np.sign(f(grid[:-1])) != np.sign(f(grid[1:])))[0][:n]
    lo, hi = grid[idx], grid[idx + 1]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        same = np.sign(f(mid)) == np.sign(f(lo))
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return 0.5 * (lo + hi)


def test_elastic_coefficients_2_25(setup):
    """c^{ab} = EJ/L^3 int phi_a'' phi_b'' ds (2.25); for the exact tip-mass normal modes also
    = EJ/L^3 lam_a^4 A^{ab} / m1 (orthogonality), an independent check of the integral."""
    _, c, seed, ints = setup
    cab = EJ / L**3 * np.asarray(ints.k_ab)
    close(c.k, np.kron(np.eye(4), cab))
    lam = _beam_roots_numpy(N_MODES, M2 / M1)
    close(cab, EJ / L**3 * lam[:, None] ** 4 * seed.A / M1, rtol=1e-8)


# ------------------------------------------------------------------------------------------------
# Scalar equations against flexsat.forces on small states
# ------------------------------------------------------------------------------------------------

K_VEC = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])  # (delta_1, delta_2, delta_3)
MU_R3 = 2.0e-6  # mu / r^3 (1/s^2)
MU_R2 = 1.3  # mu / r^2, only in the print's translational terms (arbitrary here)


@jax.jit
def _forces_jit(c, w, q, qd, k, mu_r3):
    f_w, f_q, _, _ = fs.forces(c, w, q, qd, k, mu_r3, jnp.zeros(3))
    return f_w, f_q


_jac_q = jax.jit(jax.jacfwd(_forces_jit, argnums=2))
_jac_qd = jax.jit(jax.jacfwd(_forces_jit, argnums=3))


def _forces(c, w, q, qd, k=K_VEC, mu_r3=MU_R3):
    """flexsat.forces (f_w, f_q) with zero control torque."""
    return _forces_jit(
        c, jnp.asarray(w), jnp.asarray(q), jnp.asarray(qd), jnp.asarray(k), jnp.asarray(mu_r3)
    )


def _jacobians(c, w, k=K_VEC, mu_r3=MU_R3):
    """d(f_w, f_q)/dq and d(f_w, f_q)/dq' at q = q' = 0."""
    z = jnp.zeros(c.a.shape[0])
    args = (c, jnp.asarray(w), z, z, jnp.asarray(k), jnp.asarray(mu_r3))
    (jwq, jqq), (jwd, jqd) = _jac_q(*args), _jac_qd(*args)
    return [np.asarray(a) for a in (jwq, jqq, jwd, jqd)]


def _xy(seed, q):
    """Seed (2.14) combinations x_a, y_a, x_{n+a}, y_{n+a} of a flexsat coordinate vector."""
    n = seed.n
    qb1, qb1n, qb2, qb2n = q[:n], q[n : 2 * n], q[2 * n : 3 * n], q[3 * n :]
    return qb1 + qb2, qb1 - qb2, qb1n + qb2n, qb1n - qb2n


def _print_2_19_lambda(seed, k, q, mu_r3):
    """(2.19), the terms of first order in q, 6 mu/r^3 Lambda terms, from the print.

    m_1: -6 mu/r^3 sum [d2 d3 (L22 - L33) y + d1 d2 L13 x + (d2^2 - d3^2) L23^{n} y_n - d1 d3 L12^{n} x_n]
    m_2: -6 mu/r^3 sum [d1 d3 (L33 - L11) y + d2 d3 L12^{n} x_n + (d3^2 - d1^2) L13 x - d1 d2 L23^{n} y_n]
    m_3: -6 mu/r^3 sum [d1 d2 (L11 - L22) y + d1 d3 L23^{n} y_n + (d1^2 - d2^2) L12^{n} x_n - d2 d3 L13 x]
    Printed m_3 has "(Lambda_11 - Lambda_23)": Lambda_23 is a slip for Lambda_22 (corrected here).
    """
    d1, d2, d3 = k
    x, y, xn, yn = _xy(seed, q)
    L11, L22, L33, L13, L12, L23 = seed.L11, seed.L22, seed.L33, seed.L13, seed.L12n, seed.L23n
    m1 = (
        d2 * d3 * (L22 - L33) @ y
        + d1 * d2 * L13 @ x
        + (d2**2 - d3**2) * L23 @ yn
        - d1 * d3 * L12 @ xn
    )
    m2 = (
        d1 * d3 * (L33 - L11) @ y
        + d2 * d3 * L12 @ xn
        + (d3**2 - d1**2) * L13 @ x
        - d1 * d2 * L23 @ yn
    )
    m3 = (
        d1 * d2 * (L11 - L22) @ y
        + d1 * d3 * L23 @ yn
        + (d1**2 - d2**2) * L12 @ xn
        - d2 * d3 * L13 @ x
    )
    return -6.0 * mu_r3 * np.array([m1, m2, m3])


def _print_2_19_translational(seed, k, q, mu_r2):
    """(2.19): mu/r^2 sum m^a [d2 sin g x - d3 x_n], [-d1 sin g x + d3 cos g y], [-d2 cos g y + d1 x_n]."""
    d1, d2, d3 = k
    x, y, xn, _ = _xy(seed, q)
    m = seed.m
    return mu_r2 * np.array(
        [
            m @ (d2 * sg * x - d3 * xn),
            m @ (-d1 * sg * x + d3 * cg * y),
            m @ (-d2 * cg * y + d1 * xn),
        ]
    )


def test_gravity_torque_rigid_part_2_19(setup):
    """(2.19) at q = 0: 3 mu/r^3 ((C - B) d2 d3, (A - C) d1 d3, (B - A) d1 d2)."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    f_w, _ = _forces(c, np.zeros(3), np.zeros(big_n), np.zeros(big_n))
    A, B, C = np.diag(np.asarray(c.theta0))
    d1, d2, d3 = K_VEC
    close(f_w, 3 * MU_R3 * np.array([(C - B) * d2 * d3, (A - C) * d1 * d3, (B - A) * d1 * d2]))


def test_gravity_torque_linear_part_2_19(setup):
    """d(tau_g)/dq at q = 0 against the printed 6 mu/r^3 Lambda terms of (2.19) (m_3 corrected).
    flexsat has no mu/r^2 terms: see test_translational_terms_of_2_19_are_balanced."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    jac = _jacobians(c, np.zeros(3))[0]
    expect = np.stack([_print_2_19_lambda(seed, K_VEC, e, MU_R3) for e in np.eye(big_n)], axis=1)
    close(jac, expect)
    # and on a small state the full torque agrees to first order
    q = 1e-4 * np.linspace(-1, 1, big_n)
    f0 = _forces(c, np.zeros(3), np.zeros(big_n), np.zeros(big_n))[0]
    f1 = _forces(c, np.zeros(3), q, np.zeros(big_n))[0]
    close(np.asarray(f1) - np.asarray(f0), _print_2_19_lambda(seed, K_VEC, q, MU_R3), rtol=1e-3)


def test_printed_m3_of_2_19_with_lambda_23_disagrees(setup):
    """As printed, m_3 carries d1 d2 (Lambda_11 - Lambda_23) y: it does not match flexsat."""
    _, c, seed, _ = setup
    n = seed.n
    jac = _jacobians(c, np.zeros(3))[0]
    d1, d2, _ = K_VEC
    # d m_3 / d q_a (boom 1 in-plane, y = q - q*), printed vs corrected: only the L22 / L23 slot differs
    dy_printed = -6 * MU_R3 * (d1 * d2 * (seed.L11 - seed.L23n))
    dy_correct = -6 * MU_R3 * (d1 * d2 * (seed.L11 - seed.L22))
    dm3_dy = 0.5 * (jac[2, :n] - jac[2, 2 * n : 3 * n])
    close(dm3_dy, dy_correct, scale=np.max(np.abs(jac)))
    assert np.max(np.abs(dm3_dy - dy_printed)) > 1e-3 * np.max(np.abs(dm3_dy))


def test_translational_terms_of_2_19_are_balanced(setup):
    """The mu/r^2 terms of (2.19) are (mu/r^2) k x sum a^a q_a (2.18, with the print's "mu/r^3"
    there read as mu/r^2); the print's torque equation also carries -sum q_a a^a x (V_C' + w x V_C)
    (1.14), and with the orbital acceleration V_C' + w x V_C = -(mu/r^2) k the two cancel. flexsat,
    about the deformed centre of mass, has neither."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    q = np.linspace(-1, 1, big_n)
    aq = np.asarray(c.a1).T @ q
    printed = _print_2_19_translational(seed, K_VEC, q, MU_R2)
    close(printed, MU_R2 * np.cross(K_VEC, aq))
    inertial = -np.cross(
        seed.all_a().T @ q, -MU_R2 * K_VEC
    )  # -a q x (V_C' + w x V_C), a from (2.9)
    close(printed + inertial, 0.0, scale=np.max(np.abs(printed)))


def test_printed_prefactors_of_2_18_are_wrong(setup):
    """(2.18) as printed: m_g = ... + (mu/r^3) k x sum a^a q_a - 1/(6 mu/r^3) k.sum Lambda^a q_a x k.

    - The first prefactor: the term must cancel -sum q_a a^a x (V_C' + w x V_C) of (1.14), with the
      Keplerian acceleration -(mu/r^2) k, at every radius (and the print's own (2.19) writes it with
      mu/r^2, test_translational_terms_of_2_19_are_balanced). With mu/r^3 it does not.
    - The second: (2.16)'s -3 mu/r^3 k.(Theta + Theta^+) x k with Theta^+ = 2 sum Lambda^a q_a gives
      -6 mu/r^3; flexsat's exact d(tau_g)/dq (the closed-form gravity-gradient torque of the deformed
      body) and the print's own (2.19) bracket agree with -6 mu/r^3, not with 1/(6 mu/r^3)."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    q = np.linspace(-1, 1, big_n)
    aq = seed.all_a().T @ q
    mu = 3.986e14
    for r in (6.8e6, 4.2e7):
        inertial = -np.cross(aq, -(mu / r**2) * K_VEC)
        close((mu / r**2) * np.cross(K_VEC, aq) + inertial, 0.0, scale=np.max(np.abs(inertial)))
        printed = (mu / r**3) * np.cross(K_VEC, aq)
        assert np.max(np.abs(printed + inertial)) > 0.5 * np.max(np.abs(inertial))

    def lam_term(factor, q):
        lam_q = sum(seed.Lambda(b, p, a) * q[seed.idx(b, p, a)] for b, p, a in coords(seed))
        return factor * np.cross(lam_q @ K_VEC, K_VEC)

    jac = _jacobians(c, np.zeros(3))[0]  # gravity only: w = 0, q' = 0
    exact = jac @ q
    close(lam_term(-6 * MU_R3, q), exact, scale=np.max(np.abs(jac)))
    close(lam_term(-6 * MU_R3, q), _print_2_19_lambda(seed, K_VEC, q, MU_R3))
    printed = lam_term(-1 / (6 * MU_R3), q)
    assert np.max(np.abs(printed - exact)) > 1e3 * np.max(np.abs(exact))


def _print_2_23(seed, k, q, mu_r3):
    """(2.23) without its mu/r^2 (translational, balanced) terms: the four combinations
    (Q_a + Q*_a, Q_a - Q*_a, Q_{n+a} + Q*_{n+a}, Q_{n+a} - Q*_{n+a}) as functions of x, y.

    Printed (legible, with d_1, d_2 as reconstructed in Seed):
      Q_a + Q*_a: 3mu/r^3 sum_b {-(d2 D1^2 s + d1 D3^2 c) x + D1 D3 (d2 c + d1 s) y
                  + A [(D1^2 c^2 + D3^2 s^2) x + 2 D1 D3 c s y + D2 (D1 c y_n + D3 s x_n)]}
                  + mu/r^3 [-sum Q22 x + 6 D1 D3 (c g1 - s g2)]
      Q_a - Q*_a: same with x <-> y (x_n <-> y_n in the last bracket; printed "Lambda^{ab}" for A^{ab},
                  an OCR slip) + mu/r^3 [-sum Q22 y + 6 (D3^2 s g1 - D1^2 c g2) - 2 (R1 s - R2 c) m]
      Q_{n+a} + Q*_{n+a}: 3mu/r^3 sum {-(D1^2 s d2 + D3^2 d1 c) x_n + D1 D3 (c d2 + s d1) y_n
                  + A D2 [D1 c y + D3 s x + D2 x_n]} - mu/r^3 [sum Q22 x_n + 6 D1 D2 g2]
      Q_{n+a} - Q*_{n+a}: same with x <-> y - mu/r^3 [sum Q22 y_n - 6 D2 D3 g1]
    (D_i are the direction cosines delta_i; Q22 is the in-plane Q_22^{ab} = A - s d2 - c d1.)
    """
    D1, D2, D3 = k
    x, y, xn, yn = _xy(seed, q)
    A, d1, d2 = seed.A, seed.d1, seed.d2
    Q22 = A - sg * d2 - cg * d1
    p = -(d2 * D1**2 * sg + d1 * D3**2 * cg)
    r = D1 * D3 * (d2 * cg + d1 * sg)
    u = A * (D1**2 * cg**2 + D3**2 * sg**2)
    v = A * 2 * D1 * D3 * cg * sg
    s_ = 3 * mu_r3 * (p @ x + r @ y + u @ x + v @ y + A @ (D2 * (D1 * cg * yn + D3 * sg * xn)))
    s_ += mu_r3 * (-Q22 @ x + 6 * D1 * D3 * (cg * seed.g1 - sg * seed.g2))
    d_ = 3 * mu_r3 * (p @ y + r @ x + u @ y + v @ x + A @ (D2 * (D1 * cg * xn + D3 * sg * yn)))
    d_ += mu_r3 * (
        -Q22 @ y
        + 6 * (D3**2 * sg * seed.g1 - D1**2 * cg * seed.g2)
        - 2 * (R1 * sg - R2 * cg) * seed.m
    )
    sn = 3 * mu_r3 * (p @ xn + r @ yn + A @ (D2 * (D1 * cg * y + D3 * sg * x + D2 * xn)))
    sn -= mu_r3 * (Q22 @ xn + 6 * D1 * D2 * seed.g2)
    dn = 3 * mu_r3 * (p @ yn + r @ xn + A @ (D2 * (D1 * cg * x + D3 * sg * y + D2 * yn)))
    dn -= mu_r3 * (Q22 @ yn - 6 * D2 * D3 * seed.g1)
    return np.concatenate([s_, d_, sn, dn])


def _combine(seed, f):
    """flexsat generalized forces -> (Q + Q*, Q - Q*, Q_n + Q*_n, Q_n - Q*_n)."""
    return np.concatenate(_xy(seed, np.asarray(f)))


def _recoil_gravity(seed, k, q, mu_r3):
    """The free-body recoil part of the gravity forces: (mu / M r^3) [a_k.a_l - 3 (k.a_k)(k.a_l)] q_l
    (the print's -a^a.F/M with the tidal part of F; absent from (2.23))."""
    av = seed.all_a()
    ka = av @ k
    return mu_r3 / seed.M * ((av @ av.T) - 3 * np.outer(ka, ka)) @ q


def test_modal_gravity_forces_2_23(setup):
    """Gravity generalized forces (EJ and rates removed): flexsat's f_q at q = 0 and its Jacobian
    against (2.23) without the mu/r^2 terms, after removing the free-body recoil part."""
    _, c, seed, ints = setup
    big_n = 4 * seed.n
    z = np.zeros(big_n)
    kmat = np.kron(np.eye(4), EJ / L**3 * np.asarray(ints.k_ab))

    def grav(q):
        f = np.asarray(_forces(c, np.zeros(3), q, z)[1]) + kmat @ q  # remove elastic -K q (2.26)
        return f - _recoil_gravity(seed, K_VEC, q, MU_R3)

    scale = np.max(np.abs(_print_2_23(seed, K_VEC, z, MU_R3)))
    close(_combine(seed, grav(z)), _print_2_23(seed, K_VEC, z, MU_R3))
    jac = _jacobians(c, np.zeros(3))[1]
    jac = (
        jac
        + kmat
        - np.stack([_recoil_gravity(seed, K_VEC, e, MU_R3) for e in np.eye(big_n)], axis=1)
    )
    const = _print_2_23(seed, K_VEC, z, MU_R3)
    for j, e in enumerate(np.eye(big_n)):
        close(_combine(seed, jac[:, j]), _print_2_23(seed, K_VEC, e, MU_R3) - const, scale=scale)


def test_translational_terms_of_2_23_are_balanced(setup):
    """The mu/r^2 terms of (2.23) are -(mu/r^2) k.(a^a + sum a^{ab} q_b) (2.22); the print's (1.15)
    carries -(a^a + sum a^{ab} q_b).(V_C' + w x V_C), which with V_C' + w x V_C = -(mu/r^2) k
    cancels them exactly. Printed (combinations):
      -mu/r^2 [2 m sin g D3 + L^-1 sum m_* (sin g D1 x - cos g D3 y)]
      -mu/r^2 [2 m cos g D1 + L^-1 sum m_* (sin g D1 y - cos g D3 x)]
      -mu/r^2 [2 m D2 + L^-1 sum m_* (sin g D1 x_n - cos g D3 y_n)]
      -mu/(r^3 L) sum m_* (sin g D1 y_n - cos g D3 x_n)   <- printed r^3: must be r^2
    The first three lines agree with (2.22) (k.(a_1 + a_2) = 2 m sin g D3, k.(a_1 - a_2) =
    2 m cos g D1, ...); the last line's mu/r^3 is a slip for mu/r^2 (its L^-1 m_* a^{ab} term is of
    the same kind as the lines above)."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    D1, D2, D3 = K_VEC
    q = np.linspace(-1, 1, big_n)
    x, y, xn, yn = _xy(seed, q)
    ms, m = seed.mstar, seed.m
    printed = -MU_R2 * np.concatenate(
        [
            2 * m * sg * D3 + ms @ (sg * D1 * x - cg * D3 * y) / L,
            2 * m * cg * D1 + ms @ (sg * D1 * y - cg * D3 * x) / L,
            2 * m * D2 + ms @ (sg * D1 * xn - cg * D3 * yn) / L,
            ms @ (sg * D1 * yn - cg * D3 * xn) / L,  # corrected prefactor mu/r^2
        ]
    )
    a1, a2 = np.asarray(c.a1), np.asarray(c.a2)
    from_code = -MU_R2 * (a1 @ K_VEC + np.einsum("klj,l,j->k", a2, q, K_VEC))
    close(printed, _combine(seed, from_code))
    # The balancing within the print alone: (1.15)'s -(a^a + sum a^{ab} q_b).(V_C' + w x V_C),
    # with the orbital acceleration -(mu/r^2) k and the a^a, a^{ab} of the printed (2.9),
    # cancels the printed mu/r^2 lines of (2.23).
    inertial = -(seed.all_a() + np.einsum("klj,l->kj", _seed_a2(seed), q)) @ (-MU_R2 * K_VEC)
    close(printed + _combine(seed, inertial), 0.0, scale=np.max(np.abs(printed)))


def _seed_a2(seed):
    """(2.9) a^{ab} as flexsat's (N, N, 3) array: a_1^{ab} = a_1^{n+a,n+b} = m_*^{ab} L^-1
    (i1 sin g - i3 cos g), a_2^{ab} likewise with +i3 cos g, zero across planes and booms."""
    big_n = 4 * seed.n
    out = np.zeros((big_n, big_n, 3))
    for b, p, a in coords(seed):
        for bb in range(seed.n):
            e = i1 * sg - i3 * cg if b == 0 else i1 * sg + i3 * cg
            out[seed.idx(b, p, a), seed.idx(b, p, bb)] = seed.mstar[a, bb] / L * e
    return out


def test_printed_mu_r3_of_2_23_last_line_does_not_balance(setup):
    """As printed, the last mu-line of (2.23) is -mu/(r^3 L) sum m_*(sin g d1 y_n - cos g d3 x_n).
    The term it must cancel, the y_n combination of -(sum a^{ab} q_b).(V_C' + w x V_C) of (1.15)
    with the Keplerian acceleration -(mu/r^2) k of the centre of mass, scales as 1/r^2: the
    printed 1/r^3 leaves a residual at every radius but one (r = 1 m); the corrected mu/r^2
    cancels it at every radius."""
    _, _, seed, _ = setup
    n = seed.n
    q = np.linspace(-1, 1, 4 * seed.n)
    _, _, xn, yn = _xy(seed, q)
    ms = seed.mstar
    mu = 3.986e14
    for r in (6.8e6, 4.2e7):
        mu_r2, mu_r3 = mu / r**2, mu / r**3
        inertial = -np.einsum("klj,l->kj", _seed_a2(seed), q) @ (-mu_r2 * K_VEC)
        target = _combine(seed, inertial)[3 * n :]  # the Q_{n+a} - Q*_{n+a} combination
        bracket = ms @ (sg * K_VEC[0] * yn - cg * K_VEC[2] * xn) / L
        close(-mu_r2 * bracket + target, 0.0, scale=np.max(np.abs(target)))
        printed = -mu_r3 * bracket
        assert np.max(np.abs(printed + target)) > 0.5 * np.max(np.abs(target))


def test_elastic_forces_2_26(setup):
    """(2.26): F_a + F*_a = -sum c x_b, F_a - F*_a = -sum c y_b, likewise for n+a; flexsat's f_q
    with no gravity, no rotation, no rates is exactly the elastic force."""
    _, c, seed, ints = setup
    big_n = 4 * seed.n
    q = 1e-3 * np.array([1.0, -0.4, 0.7, 0.2, -0.3, 0.9, 0.5, -0.8])[:big_n]
    _, f_q = _forces(c, np.zeros(3), q, np.zeros(big_n), mu_r3=0.0)
    cab = EJ / L**3 * np.asarray(ints.k_ab)
    x, y, xn, yn = _xy(seed, q)
    close(_combine(seed, f_q), -np.concatenate([cab @ x, cab @ y, cab @ xn, cab @ yn]))


# ------------------------------------------------------------------------------------------------
# (2.11)-(2.13) and (2.15): the legible rotational terms (no gravity)
# ------------------------------------------------------------------------------------------------

W = np.array([0.011, -0.007, 0.013])


def _print_211_213_w_q(seed, w, q):
    """Left-hand sides of (2.11)-(2.13): the terms ~ w w q (from w x Theta^+ w).

    (2.11): 2 w2 w3 (L33 - L22) y + 2 (w3^2 - w2^2) L23^n y_n - 2 w1 w2 L13 x + 2 w1 w3 L12^n x_n
    (2.12): 2 w1 w3 (L11 - L33) y + 2 (w1^2 - w3^2) L13 x - 2 w2 w3 L12^n x_n + 2 w1 w2 L23^n y_n
       printed "- 2 (w1^2 - w3^2) sum L13 x": the sign is wrong.
    (2.13): 2 w1 w2 (L22 - L11) y + 2 (w2^2 - w1^2) L12^n x_n - 2 w1 w3 L23^n y_n + 2 w2 w3 L13 x
       printed "-(2 w2' + w1 w3) sum L23 y_n" (factor 2 lost on w1 w3) and
       "(2 w2' - w1') sum L12 x_n" (garbled: 2 (w2^2 - w1^2)).
    (The w' parts, 2 Lambda q . w', are the theta1 entries tested above; the -2 w1 w2 L13 x,
    +2 w1 w3 L12 x_n of (2.11) are printed inside "-2 (w3' + w1 w2)", "-2 (w2' - w1 w3)".)
    """
    w1, w2, w3 = w
    x, y, xn, yn = _xy(seed, q)
    L11, L22, L33, L13, L12, L23 = seed.L11, seed.L22, seed.L33, seed.L13, seed.L12n, seed.L23n
    r1 = (
        2 * w2 * w3 * (L33 - L22) @ y
        + 2 * (w3**2 - w2**2) * L23 @ yn
        - 2 * w1 * w2 * L13 @ x
        + 2 * w1 * w3 * L12 @ xn
    )
    r2 = (
        2 * w1 * w3 * (L11 - L33) @ y
        + 2 * (w1**2 - w3**2) * L13 @ x
        - 2 * w2 * w3 * L12 @ xn
        + 2 * w1 * w2 * L23 @ yn
    )
    r3 = (
        2 * w1 * w2 * (L22 - L11) @ y
        + 2 * (w2**2 - w1**2) * L12 @ xn
        - 2 * w1 * w3 * L23 @ yn
        + 2 * w2 * w3 * L13 @ x
    )
    return np.array([r1, r2, r3])


def _print_211_213_w_qdot(seed, w, qd):
    """Left-hand sides of (2.11)-(2.13): the terms ~ w q' (Theta^+' w + w x G q').

    (2.11): 2 w1 L11 y' - w3 (2 L13 + g) x' - w2 (2 L12^n + g2) x_n'     <- last term missing in print
    (2.12): 2 w2 L22 y' - w1 (2 L12^n - g2) x_n' - w3 (2 L23^n + g1) y_n'  (as printed)
    (2.13): 2 w3 L33 y' - w1 (2 L13 - g) x' - w2 (2 L23^n - g1) y_n'
       printed "- w3 sum (2 L11 - g) x'" (w3 for w1, L11 for L13), last term missing.
    """
    w1, w2, w3 = w
    x, y, xn, yn = _xy(seed, qd)
    L11, L22, L33, L13, L12, L23 = seed.L11, seed.L22, seed.L33, seed.L13, seed.L12n, seed.L23n
    g, g1, g2 = seed.g, seed.g1, seed.g2
    r1 = 2 * w1 * L11 @ y - w3 * (2 * L13 + g) @ x - w2 * (2 * L12 + g2) @ xn
    r2 = 2 * w2 * L22 @ y - w1 * (2 * L12 - g2) @ xn - w3 * (2 * L23 + g1) @ yn
    r3 = 2 * w3 * L33 @ y - w1 * (2 * L13 - g) @ x - w2 * (2 * L23 - g1) @ yn
    return np.array([r1, r2, r3])


def test_rotational_terms_2_11_to_2_13(setup):
    """flexsat's f_w = -(Theta' w + w x (Theta w + G q')) + ...: its parts linear in q and in q'
    against the (corrected) printed left-hand sides of (2.11)-(2.13)."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    jq, _, jqd, _ = _jacobians(c, W, mu_r3=0.0)
    eq = np.stack([_print_211_213_w_q(seed, W, e) for e in np.eye(big_n)], axis=1)
    eqd = np.stack([_print_211_213_w_qdot(seed, W, e) for e in np.eye(big_n)], axis=1)
    close(jq, -eq)
    close(jqd, -eqd)


def _from_2_9_rotational(seed, w):
    """The same left-hand-side terms from the vector form of (1.14) with the printed (2.9)
    tensors alone: d/dt(Theta w + G q') + w x (Theta w + G q') with Theta^+ = 2 sum Lambda^k q_k,
    G q' = sum G^k q_k' (w' = 0, q'' = 0), per coordinate k:
    w-w-q: w x (2 Lambda^k w); w-q': 2 Lambda^k w + w x G^k."""
    cols_q, cols_qd = [], []
    for b, p, a in coords(seed):
        lam, gk = seed.Lambda(b, p, a), seed.G_alpha(b, p, a)
        cols_q.append(np.cross(w, 2 * lam @ w))
        cols_qd.append(2 * lam @ w + np.cross(w, gk))
    order = np.argsort([seed.idx(b, p, a) for b, p, a in coords(seed)])
    return np.stack(cols_q, axis=1)[:, order], np.stack(cols_qd, axis=1)[:, order]


def test_printed_2_12_and_2_13_slips_fail(setup):
    """The garbled prints of (2.12) and (2.13), implemented as printed, against two references:
    the vector form of the torque equation with the print's own (2.9) Lambda and G (independent
    of flexsat) and flexsat's exact Jacobians. The corrected forms match both; each printed slip
    alone breaks the match:
      (2.12) "- 2 (w1^2 - w3^2) L13 x"                 (should be +)
      (2.13) "-(2 w2' + w1 w3) L23 y_n"  at w' = 0     (should be -2 w1 w3)
      (2.13) "(2 w2' - w1') L12 x_n"     at w' = 0     (should be 2 (w2^2 - w1^2))
      (2.13) "- w3 (2 L11 - g) x'"                     (should be -w1 (2 L13 - g)), and
             the missing term -w2 (2 L23 - g1) y_n'."""
    _, c, seed, _ = setup
    big_n = 4 * seed.n
    w1, w2, w3 = W
    L11, L13, L12, L23 = seed.L11, seed.L13, seed.L12n, seed.L23n
    ref_q, ref_qd = _from_2_9_rotational(seed, W)
    jq, _, jqd, _ = _jacobians(c, W, mu_r3=0.0)
    close(ref_q, -jq, scale=np.max(np.abs(jq)))
    close(ref_qd, -jqd, scale=np.max(np.abs(jqd)))
    eye = np.eye(big_n)
    corrected_q = np.stack([_print_211_213_w_q(seed, W, e) for e in eye], axis=1)
    corrected_qd = np.stack([_print_211_213_w_qdot(seed, W, e) for e in eye], axis=1)
    close(corrected_q, ref_q, scale=np.max(np.abs(ref_q)))
    close(corrected_qd, ref_qd, scale=np.max(np.abs(ref_qd)))

    def xy(e):
        return _xy(seed, e)

    # Each slip: (equation row, the printed minus the corrected term, as a function of e).
    slips_q = {
        "2.12 L13 sign": (1, lambda e: -4 * (w1**2 - w3**2) * L13 @ xy(e)[0]),
        "2.13 w1 w3 L23": (2, lambda e: (-w1 * w3 + 2 * w1 * w3) * L23 @ xy(e)[3]),
        "2.13 L12 x_n": (2, lambda e: -2 * (w2**2 - w1**2) * L12 @ xy(e)[2]),
    }
    slips_qd = {
        "2.13 w3 L11 x'": (
            2,
            lambda e: (
                (-w3 * (2 * L11 - seed.g) + w1 * (2 * L13 - seed.g)) @ xy(e)[0]
                + w2 * (2 * L23 - seed.g1) @ xy(e)[3]
            ),
        ),
    }
    for slips, corrected, ref in ((slips_q, corrected_q, ref_q), (slips_qd, corrected_qd, ref_qd)):
        for name, (row, delta) in slips.items():
            printed = corrected.copy()
            printed[row] += np.array([delta(e) for e in eye])
            err = np.max(np.abs(printed - ref))
            assert err > 1e-2 * np.max(np.abs(ref[row])), name


def test_centrifugal_terms_2_15(setup):
    """(2.15) at q = q' = 0 (w only, no gravity): the modal forces w.Lambda^a.w combined,
      x-eq: -4 w1 w3 L13; y-eq: 2 (w1^2 L11 + w2^2 L22 + w3^2 L33);
      x_n-eq: 2 g2 w1 w2 (printed 2 g2 (w3' + w1 w2)); y_n-eq: -2 g1 w2 w3 (printed 2 g1 (w1' - w2 w3)).
    The y-eq's printed "+ 2 g_2^a w3'" has no counterpart: G_1^a = G_2^a = g^a i2, so no w' term
    survives in Q_a - Q*_a (checked on flexsat's g0 below). And the terms linear in q:
      x-eq: sum [(w1^2 Q11 + w2^2 Q22 + w3^2 Q33) x - 2 w1 w3 Q13 y] (as printed; recoil stripped)."""
    _, c, seed, ints = setup
    big_n, n = 4 * seed.n, seed.n
    z = jnp.zeros(big_n)
    w1, w2, w3 = W
    _, f_q = _forces(c, W, z, z, mu_r3=0.0)
    expect = np.concatenate(
        [
            -4 * w1 * w3 * seed.L13,
            2 * (w1**2 * seed.L11 + w2**2 * seed.L22 + w3**2 * seed.L33),
            2 * seed.g2 * w1 * w2,
            -2 * seed.g1 * w2 * w3,
        ]
    )
    close(_combine(seed, f_q), expect)
    g0 = np.asarray(c.g0)
    np.testing.assert_allclose(
        g0[:, :n] - g0[:, 2 * n : 3 * n], 0.0, atol=1e-12 * np.max(np.abs(g0))
    )
    # linear in q, in-plane x-equation
    av = seed.all_a()
    rec = _recoil_dyadic(av, seed.M)
    jac = _jacobians(c, W, mu_r3=0.0)[1]
    kmat = np.kron(np.eye(4), EJ / L**3 * np.asarray(ints.k_ab))  # elastic -K q (2.26)
    jac = jac + kmat - np.einsum("i,klij,j->kl", W, rec, W)
    A, d1, d2 = seed.A, seed.d1, seed.d2
    Q11, Q22, Q33 = sg**2 * A - cg * d1, A - sg * d2 - cg * d1, cg**2 * A - sg * d2
    Q13 = sg * cg * A + 0.5 * (cg * d2 + sg * d1)
    row_x = jac[:n] + jac[2 * n : 3 * n]  # d(Q_a + Q*_a)/dq
    d_dx = 0.5 * (row_x[:, :n] + row_x[:, 2 * n : 3 * n])
    d_dy = 0.5 * (row_x[:, :n] - row_x[:, 2 * n : 3 * n])
    close(d_dx, w1**2 * Q11 + w2**2 * Q22 + w3**2 * Q33, scale=np.max(np.abs(jac)))
    close(d_dy, -2 * w1 * w3 * Q13, scale=np.max(np.abs(jac)))


def test_in_plane_equation_cross_plane_terms_2_15(setup):
    """The x-equation of (2.15) (Q_a + Q*_a) has, as printed,
      -sin g (w1' + w2 w3) sum A x_n + cos g (w3' - w1 w3) sum A y_n.
    The w' parts come from -w'.G^{n+b,a} q_{n+b} (2.9): they agree with flexsat's G(q) only with
    the corrected G_1^{n+b,a} = A (i1 sin g - i3 cos g), i.e. the print's own (2.15) uses the
    corrected form. The w^2 parts come from w.Q^{a,n+b}.w: -sin g w2 w3 A x_n agrees; the printed
    "w1 w3" in the y_n term is a slip for w1 w2 (-cos g w1 w2 A y_n), as in the other three
    equations of (2.15)."""
    _, c, seed, ints = setup
    big_n, n = 4 * seed.n, seed.n
    av = seed.all_a()
    A = seed.A
    # w' terms: rows (a) + (a*) of G(q)^T for q out-of-plane only (left-hand side, recoil stripped)
    for j in range(n):
        for which in (0, 1):  # x_n = e_j (q_n = q*_n = 1/2) or y_n = e_j (q_n = -q*_n = 1/2)
            q = np.zeros(big_n)
            q[n + j], q[3 * n + j] = 0.5, (0.5 if which == 0 else -0.5)
            gq = np.asarray(fs.mass_matrix(c, jnp.asarray(q)))[:3, 3:]
            gq = gq - np.asarray(c.g0)  # the q-part of G(q)
            gq = gq + np.einsum("k,kli->il", q, np.cross(av[:, None, :], av[None, :, :])) / seed.M
            lhs = gq[:, :n] + gq[:, 2 * n : 3 * n]  # (3, n): w' coefficient in Q_a + Q*_a
            expect = np.outer(i1 * sg, A[:, j]) if which == 0 else np.outer(-i3 * cg, A[:, j])
            close(lhs, expect, scale=np.max(np.abs(A)))
    # w^2 terms
    w1, w2, w3 = W
    kmat = np.kron(np.eye(4), EJ / L**3 * np.asarray(ints.k_ab))
    jac = (
        _jacobians(c, W, mu_r3=0.0)[1]
        + kmat
        - np.einsum("i,klij,j->kl", W, _recoil_dyadic(av, seed.M), W)
    )
    row_x = jac[:n] + jac[2 * n : 3 * n]
    d_dxn = 0.5 * (row_x[:, n : 2 * n] + row_x[:, 3 * n :])
    d_dyn = 0.5 * (row_x[:, n : 2 * n] - row_x[:, 3 * n :])
    close(d_dxn, -sg * w2 * w3 * A, scale=np.max(np.abs(jac)))
    close(d_dyn, -cg * w1 * w2 * A, scale=np.max(np.abs(jac)))
    assert np.max(np.abs(d_dyn - (-cg * w1 * w3 * A))) > 1e-3 * np.max(np.abs(d_dyn))
