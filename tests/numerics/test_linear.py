"""Linearised dynamics against closed forms and independent Galerkin models built here.

Frequencies come from the eigenvalues of ``flexsat.state_matrix``; every expected value is
computed in this file from the physics (cantilever roots, rigid-body inertia, the classical
roll-yaw quartic, a clamped boom under the orbital tension field, hub translation recoil,
Euler-Bernoulli cantilever deflection)."""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import flexsat as fs

_state_matrix = eqx.filter_jit(fs.state_matrix)
_mode_functions = jax.jit(fs.mode_functions, static_argnums=(0, 1))
A_ORBIT = 7178137.0
N_DEFAULT = np.sqrt(fs.EARTH_MU / A_ORBIT**3)


def _orbit_with_rate(n_rate):
    """A circular orbit of the default radius whose mean motion is ``n_rate`` (rad/s)."""
    return fs.Orbit(mu=n_rate**2 * A_ORBIT**3, semi_major_axis=A_ORBIT)


def _sat(
    n=3,
    shape="clamped_free_tip",
    hub_mass=100.0,
    inertia=(50.0, 60.0, 40.0),
    L=10.0,
    m1=1.0,
    m2=1.0,
    EJ=100.0,
    g=0.0,
    offset=(0.0, 0.5),
):
    return fs.Satellite(
        fs.Hub(hub_mass, list(inertia)),
        fs.Booms(
            length=L,
            mass=m1,
            tip_mass=m2,
            bending_stiffness=EJ,
            mount_angle=g,
            root_offset=list(offset),
            n_modes=n,
            mode_shape=shape,
        ),
    )


def _eigs(sat, orbit, orientation="along_track"):
    a, _ = _state_matrix(sat, orbit, orientation)
    return np.linalg.eigvals(np.asarray(a))


def _frequencies(sat, orbit, lo, orientation="along_track"):
    """Sorted oscillation frequencies (rad/s) above ``lo``."""
    lam = _eigs(sat, orbit, orientation)
    f = np.sort(lam[lam.imag > 0].imag)
    return f[f > lo]


def _gauss(n=96):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1), 0.5 * w


def _boom_matrices(shape, n, mu, m1, m2, EJ, L):
    """Clamped boom mass and stiffness matrices in the given shapes, by 96-point quadrature,
    plus the shape samples (phi' at the nodes, phi at the tip) for further integrals."""
    s, w = _gauss()
    phi, d1, d2, _ = (np.asarray(x) for x in _mode_functions(shape, n, mu, jnp.asarray(s)))
    tip = np.asarray(_mode_functions(shape, n, mu, jnp.ones(1))[0])[:, 0]
    mass = m1 * (phi * w) @ phi.T + m2 * np.outer(tip, tip)
    stiff = EJ / L**3 * (d2 * w) @ d2.T
    first = m1 * phi @ w + m2 * tip  # int phi dm
    return mass, stiff, first, s, w, d1, tip


def _gen_freqs(k, m):
    return np.sqrt(scipy.linalg.eigh(k, m, eigvals_only=True))


# --- cantilever limit --------------------------------------------------------------------------


@pytest.mark.parametrize("m2", [0.0, 3.0])
def test_cantilever_limit(m2):
    # Hub 1e9 kg and 1e12 kg m^2, orbit rate 1e-6 rad/s: recoil ~ m1 / m0 ~ 1e-9, rotational
    # coupling ~ m L^2 / J ~ 1e-9, tension ~ (n / omega)^2 ~ 1e-12, all far below 1e-7.
    n, m1, L, EJ = 3, 2.0, 10.0, 200.0
    sat = _sat(n=n, hub_mass=1e9, inertia=(1.0e12, 1.2e12, 0.8e12), L=L, m1=m1, m2=m2, EJ=EJ)
    freqs = _frequencies(sat, _orbit_with_rate(1e-6), lo=1e-3)
    lam = np.asarray(fs.beam_roots(n, jnp.asarray(m2 / m1)))
    expected = lam**2 * np.sqrt(EJ / (m1 * L**3))
    assert len(freqs) == 4 * n  # two booms x two planes per cantilever mode
    np.testing.assert_allclose(freqs, np.repeat(expected, 4), rtol=1e-7)


@pytest.mark.verify
def test_cantilever_with_cantilever_shapes_converges_from_above():
    # Shapes without the tip mass are only admissible for the tip-mass problem: Rayleigh-Ritz
    # gives upper bounds that fall towards the exact root as n grows.
    m1, m2, L, EJ = 2.0, 3.0, 10.0, 200.0
    exact = float(fs.beam_roots(1, jnp.asarray(m2 / m1))[0]) ** 2 * np.sqrt(EJ / (m1 * L**3))
    first = []
    for n in (1, 3):
        sat = _sat(
            n=n,
            shape="clamped_free",
            hub_mass=1e9,
            inertia=(1.0e12, 1.2e12, 0.8e12),
            L=L,
            m1=m1,
            m2=m2,
            EJ=EJ,
        )
        first.append(_frequencies(sat, _orbit_with_rate(1e-6), lo=1e-3)[0])
    assert first[0] > first[1] > exact * (1 - 1e-9)
    assert (first[1] - exact) / exact < 1e-3  # three cantilever shapes resolve the tip mass well


# --- rigid limit -------------------------------------------------------------------------------


def _rigid_inertia(J, m1, m2, L, R1):
    """Total principal inertia of the straight dumbbell (g = 0, R2 = 0, centre of mass at P)."""
    b = m1 * (R1**2 + R1 * L + L**2 / 3) + m2 * (R1 + L) ** 2
    return np.array([J[0] + 2 * b, J[1] + 2 * b, J[2]])


def _roll_yaw_quartic(inertia, n_rate):
    """Roots s of s^4 + s^2 n^2 (1 + 3 k1 + k1 k3) + 4 k1 k3 n^4 = 0.

    Derivation (orbital frame z1 along track, z2 normal, z3 radial; small angles th_i about the
    body axes): w = (th1' + n th3, n + th2', th3' - n th1), k = (-th2, th1, 1); Euler's equations
    with tau = 3 n^2 k x I k give th1'' + n (1 - k1) th3' + 4 n^2 k1 th1 = 0 and
    th3'' - n (1 - k3) th1' + n^2 k3 th3 = 0, k1 = (I2 - I3)/I1, k3 = (I2 - I1)/I3, whose
    determinant is the quartic (Hughes, Spacecraft Attitude Dynamics, sec. 9.3)."""
    i1, i2, i3 = inertia
    k1, k3 = (i2 - i3) / i1, (i2 - i1) / i3
    return (
        np.roots([1.0, 0.0, n_rate**2 * (1 + 3 * k1 + k1 * k3), 0.0, 4 * k1 * k3 * n_rate**4]),
        k1,
        k3,
    )


RIGID = {"hub_mass": 50.0, "L": 10.0, "m1": 1.0, "m2": 2.0, "EJ": 1e7, "offset": (0.0, 0.5)}


@pytest.mark.parametrize("J", [(20.0, 25.0, 15.0), (2.0, 30.0, 29.0)])
def test_rigid_limit_lagrange_region(J):
    # EJ = 1e7: bending at ~150 rad/s, 1e5 times the orbital rate; flexibility corrections
    # ~ (n / omega)^2 ~ 1e-10. Eigenvalue accuracy ~ eps |A| / n ~ 1e-9.
    sat = _sat(n=1, inertia=J, **RIGID)
    inertia = _rigid_inertia(J, 1.0, 2.0, 10.0, 0.5)
    assert inertia[1] > inertia[0] > inertia[2]  # the Lagrange region
    n_rate = N_DEFAULT
    att = _frequencies(sat, fs.Orbit(), lo=0.0)[:3]
    lam = _eigs(sat, fs.Orbit())
    assert lam.real.max() < 1e-9 * n_rate  # neutrally stable (no damping)
    pitch = n_rate * np.sqrt(3 * (inertia[0] - inertia[2]) / inertia[1])
    roots, _k1, _k3 = _roll_yaw_quartic(inertia, n_rate)
    assert np.all(np.abs(roots.real) < 1e-12 * n_rate)  # the quartic is stable here too
    roll_yaw = np.sort(roots[roots.imag > 0].imag)
    np.testing.assert_allclose(att, np.sort(np.concatenate([[pitch], roll_yaw])), rtol=1e-6)


def test_rigid_limit_unstable_outside_lagrange_region():
    J = (25.0, 20.0, 15.0)  # I1 > I2: k3 < 0 < k1, one real positive root of the quartic
    sat = _sat(n=1, inertia=J, **RIGID)
    inertia = _rigid_inertia(J, 1.0, 2.0, 10.0, 0.5)
    roots, k1, k3 = _roll_yaw_quartic(inertia, N_DEFAULT)
    assert k1 * k3 < 0
    growth = roots.real.max()
    assert growth > 0.1 * N_DEFAULT
    lam = _eigs(sat, fs.Orbit())
    np.testing.assert_allclose(lam.real.max(), growth, rtol=1e-6)
    with pytest.warns(UserWarning, match="unstable"):
        modes = fs.modes(sat, fs.Orbit())
    assert not modes.stable


def test_rigid_limit_debra_delp_region():
    # k1, k3 < 0 with 1 + 3 k1 + k1 k3 > 4 sqrt(k1 k3) (DeBra and Delp 1961), and I1 > I3 for
    # pitch: a hub-dominated satellite with I1 > I3 > I2. Light, short, stiff booms.
    J = (100.0, 66.33, 67.33)
    m1, L = 0.01, 1.0
    sat = _sat(n=1, inertia=J, hub_mass=50.0, L=L, m1=m1, m2=0.0, EJ=10.0, offset=(0.0, 0.5))
    inertia = _rigid_inertia(J, m1, 0.0, L, 0.5)
    roots, k1, k3 = _roll_yaw_quartic(inertia, N_DEFAULT)
    assert k1 < 0 and k3 < 0 and 1 + 3 * k1 + k1 * k3 > 4 * np.sqrt(k1 * k3)
    assert inertia[0] > inertia[2]
    lam = _eigs(sat, fs.Orbit())
    assert lam.real.max() < 1e-9 * N_DEFAULT
    pitch = N_DEFAULT * np.sqrt(3 * (inertia[0] - inertia[2]) / inertia[1])
    roll_yaw = np.sort(roots[roots.imag > 0].imag)
    att = _frequencies(sat, fs.Orbit(), lo=0.0)[:3]
    np.testing.assert_allclose(att, np.sort(np.concatenate([[pitch], roll_yaw])), rtol=1e-6)


# --- convergence in n --------------------------------------------------------------------------


@pytest.mark.verify
def test_frequencies_converge_with_n():
    # A light hub (recoil and rotation coupling active) and a negligible orbit rate, so the system
    # is M q'' + K q = 0 with nested polynomial subspaces: by the Rayleigh-Ritz (Poincare)
    # separation theorem every eigenvalue is non-increasing in n.
    orbit = _orbit_with_rate(1e-7)
    kw = {
        "hub_mass": 5.0,
        "inertia": (4.0, 5.0, 3.0),
        "L": 10.0,
        "m1": 1.0,
        "m2": 1.0,
        "EJ": 100.0,
        "g": 0.3,
        "offset": (0.2, 0.5),
    }
    lows = []
    for n in (1, 2, 3, 4):
        lows.append(_frequencies(_sat(n=n, shape="polynomial", **kw), orbit, lo=1e-4)[:4])
    lows = np.array(lows)
    assert np.all(np.diff(lows, axis=0) <= 1e-12 * lows[:-1])
    # The exact tip-mass eigenfunctions with n = 5 are a far better basis: a near-converged
    # reference. Polynomial frequencies are upper bounds, and their errors fall monotonically.
    ref = _frequencies(_sat(n=5, **kw), orbit, lo=1e-4)[:4]
    err = lows - ref
    assert np.all(err > -1e-9 * ref)
    assert np.all(np.diff(err, axis=0) <= 1e-12 * ref)
    assert np.all(err[-1] < 1e-2 * err[0])  # two orders of magnitude at least from n = 1 to 4
    np.testing.assert_allclose(lows[-1], ref, rtol=3e-4)  # n = 4 polynomials: ~1e-4 off at worst


# --- gravity-gradient and centrifugal tension --------------------------------------------------


@pytest.mark.parametrize("ratio", [5.0, 20.0])
def test_vertical_boom_tension_stiffening(ratio):
    # A hub of 1e9 kg and 1e12 kg m^2 clamps the booms; a soft boom whose cantilever frequency is
    # `ratio` times the orbital rate. Independent model: in the orbiting frame (Hill's equations)
    # a boom along the radius feels the tension T(y) = int_y^L 3 n^2 x3 dm and, out of plane,
    # the restoring field -n^2 x2; in-plane along-track forces cancel (tidal -n^2 + centrifugal
    # +n^2). Galerkin in the same shapes: K_in = Kb + K_T, K_out = Kb + K_T + n^2 M,
    # K_T = (1/L) int T(s) phi_a' phi_b' ds.
    n, L, m1, m2, R1 = 3, 20.0, 1.0, 1.0, 0.5
    n_rate = N_DEFAULT
    lam1 = float(fs.beam_roots(1, jnp.asarray(m2 / m1))[0])
    EJ = (ratio * n_rate / lam1**2) ** 2 * m1 * L**3
    sat = _sat(
        n=n,
        hub_mass=1e9,
        inertia=(1.0e12, 1.2e12, 0.8e12),
        L=L,
        m1=m1,
        m2=m2,
        EJ=EJ,
        offset=(0.0, R1),
    )
    freqs = _frequencies(sat, fs.Orbit(), lo=2.0 * n_rate)
    mass, stiff, _, s, w, d1, _ = _boom_matrices("clamped_free_tip", n, m2 / m1, m1, m2, EJ, L)
    tension = 3 * n_rate**2 * (m1 * (R1 * (1 - s) + L * (1 - s**2) / 2) + m2 * (R1 + L))
    k_t = (d1 * (tension * w)) @ d1.T / L
    f_in = _gen_freqs(stiff + k_t, mass)
    f_out = _gen_freqs(stiff + k_t + n_rate**2 * mass, mass)
    expected = np.sort(np.concatenate([f_in, f_in, f_out, f_out]))
    assert len(freqs) == 4 * n
    # The clamped-boom reference neglects hub motion (~1e-9) and the O(q^2) shift of the centre of
    # mass in the potential (~ m_boom / m_hub); 1e-6 relative is conservative.
    np.testing.assert_allclose(freqs, expected, rtol=1e-6)
    cantilever = _gen_freqs(stiff, mass)[0]
    shift = (freqs[0] ** 2 - cantilever**2) / n_rate**2
    assert shift > 0.5  # stiffened, by an O(n^2) amount (~ a few n^2 for these booms)


# --- hub recoil --------------------------------------------------------------------------------


def test_hub_recoil_raises_symmetric_modes():
    # Light hub (2 kg) with a huge inertia: the antisymmetric (rotation-coupled) modes stay at
    # the cantilever frequencies, the symmetric ones (both booms bent the same way, the centre of
    # mass moved) are raised by the hub's translation. Independent model: hub translation u plus
    # the common modal coordinates q of both booms, T = 1/2 M_tot u'^2 + 2 u' a.q' + q'.A q', so
    # with momentum conservation the symmetric modal mass is A - 2 a a^T / M_tot.
    n, L, m1, m2, EJ, m0 = 3, 10.0, 1.0, 2.0, 100.0, 2.0
    sat = _sat(
        n=n,
        hub_mass=m0,
        inertia=(1.0e12, 1.2e12, 0.8e12),
        L=L,
        m1=m1,
        m2=m2,
        EJ=EJ,
        offset=(0.0, 0.5),
    )
    freqs = _frequencies(sat, _orbit_with_rate(1e-7), lo=1e-4)
    mass, stiff, first, *_ = _boom_matrices("clamped_free_tip", n, m2 / m1, m1, m2, EJ, L)
    m_tot = m0 + 2 * (m1 + m2)
    cant = _gen_freqs(stiff, mass)
    sym = _gen_freqs(stiff, mass - 2 * np.outer(first, first) / m_tot)
    expected = np.sort(np.concatenate([cant, cant, sym, sym]))
    np.testing.assert_allclose(freqs, expected, rtol=1e-7)  # same basis: exact to ~1e-9
    assert sym[0] > 1.2 * cant[0]  # "well above" the cantilever frequency
    # The one-mode, two-mass estimate omega_sym / omega_c = sqrt(A11 / (A11 - 2 a1^2 / M_tot)),
    # good to the few per cent that the higher modes contribute.
    est = cant[0] * np.sqrt(mass[0, 0] / (mass[0, 0] - 2 * first[0] ** 2 / m_tot))
    assert abs(sym[0] / est - 1) < 0.05


# --- swept booms: static deflection ------------------------------------------------------------

SWEPT = {
    "n": 6,
    "hub_mass": 100.0,
    "inertia": (50.0, 60.0, 40.0),
    "L": 10.0,
    "m1": 1.0,
    "m2": 1.0,
    "EJ": 100.0,
    "offset": (0.2, 0.5),
}


def _cantilever_tip_deflection(g, n_rate, L=10.0, m1=1.0, m2=1.0, EJ=100.0, R1=0.5):
    """Euler-Bernoulli tip deflection along t1 of boom 1 under the orbital load.

    In the orbital frame the load per unit mass is 3 n^2 x3 e3 (Hill; the x1 parts cancel and
    the booms lie in x2 = 0), with x3 = R1 + y cos g from the centre of mass (on x3 = 0 by the
    mirror symmetry). Along t1 = (cos g, 0, sin g): q(y) = (m1/L) 3 n^2 sin g (R1 + y cos g) and a
    tip force P = 3 n^2 m2 sin g (R1 + L cos g). Tip deflections: P L^3 / 3EJ (tip load),
    q0 L^4 / 8EJ (uniform q0), 11 q1 L^4 / 120 EJ (linear load rising to q1 at the tip)."""
    a = m1 / L * 3 * n_rate**2 * np.sin(g) * R1
    b = m1 / L * 3 * n_rate**2 * np.sin(g) * np.cos(g)
    p = 3 * n_rate**2 * m2 * np.sin(g) * (R1 + L * np.cos(g))
    return p * L**3 / (3 * EJ) + a * L**4 / (8 * EJ) + 11 * b * L**5 / (120 * EJ)


@functools.cache
def _equilibrium_tip_fn():
    def tip(g, ej):
        b = dict(SWEPT)
        b["EJ"] = ej
        sat = _sat(g=g, **b)
        eq = fs.equilibrium(sat, fs.Orbit())
        t1 = jnp.stack([jnp.cos(g), 0.0, jnp.sin(g)])
        return eq.tip_deflection[0] @ t1, eq

    return jax.jit(tip)


@pytest.mark.parametrize("g", [0.4, -0.25])
def test_swept_boom_static_deflection(g):
    d, eq = _equilibrium_tip_fn()(jnp.asarray(g), jnp.asarray(100.0))
    expected = _cantilever_tip_deflection(g, N_DEFAULT)
    assert np.sign(float(d)) == np.sign(g)  # pulled towards the local vertical
    # Tolerance: six exact clamped modes leave ~1e-5 of a static tip deflection; the tension
    # stiffening ignored by the closed form is T L^2 / EJ ~ 3 n^2 (m2 + m1/2) L^3 / EJ ~ 5e-5;
    # the moving centre of mass is second order in a 1e-3 m deflection. 5e-4 covers both.
    assert abs(float(d) / expected - 1) < 5e-4
    assert float(eq.residual) < 1e-12
    # Mirror symmetry: boom 2 is boom 1 reflected in x3 = 0.
    tips = np.asarray(eq.tip_deflection)
    np.testing.assert_allclose(
        tips[1], tips[0] * np.array([1, 1, -1]), atol=1e-12 * np.abs(tips).max()
    )


def test_equilibrium_derivative_wrt_stiffness():
    g, ej = jnp.asarray(0.4), 100.0
    grad = jax.jit(jax.grad(lambda e: _equilibrium_tip_fn()(g, e)[0]))(jnp.asarray(ej))
    h = 1e-3 * ej  # central differences: truncation ~ (h / EJ)^2 ~ 1e-6 of the slope
    f = _equilibrium_tip_fn()
    fd = (float(f(g, jnp.asarray(ej + h))[0]) - float(f(g, jnp.asarray(ej - h))[0])) / (2 * h)
    assert abs(float(grad) / fd - 1) < 1e-5
    # And the physics: the deflection scales as 1 / EJ to the same few 1e-5.
    d = float(f(g, jnp.asarray(ej))[0])
    assert abs(float(grad) / (-d / ej) - 1) < 5e-4


def test_equilibrium_with_a_neutral_direction_stays_finite():
    """I1 = I2 makes yaw neutral (singular static Jacobian); the equilibrium must still be the
    symmetric undeformed one (straight booms, nominal attitude, by symmetry), not NaN."""
    sat = fs.Satellite(
        fs.Hub(100.0, [1e12, 1e12, 1e12]),
        fs.Booms(15.0, 0.3, 5.0, 5.0, 0.0, [0.0, 0.5], 0.0, 2),
    )
    eq = fs.equilibrium(sat, fs.Orbit())
    assert np.all(np.isfinite(np.asarray(eq.q)))
    np.testing.assert_allclose(np.asarray(eq.q), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.asarray(eq.quaternion)), [1, 0, 0, 0], atol=1e-12)


@pytest.mark.verify
def test_linearize_predicts_small_motions_of_the_nonlinear_model():
    """expm(A t) x0 from ``linearize`` against a nonlinear simulation of a tiny perturbation
    (a 1 mm in-plane deflection of boom 1): they agree to second order in the amplitude."""
    sat = fs.Satellite(
        fs.Hub(100.0, [10.0, 12.0, 8.0]),
        fs.Booms(15.0, 0.3, 5.0, 5.0, 0.0, [0.0, 0.5], 0.05, 1),
    )
    orbit = fs.Orbit()
    a_mat, _eq = fs.linearize(sat, orbit)
    big_n = 4
    q0 = np.zeros(big_n)
    q0[0] = 1e-3
    ic = fs.InitialConditions(q=q0)
    ts = np.linspace(0.0, 300.0, 7)
    traj = fs.simulate(sat, orbit, ic, duration_s=300.0, saves=7, rtol=1e-11, atol=1e-14)
    x0 = np.concatenate([np.zeros(6), q0, np.zeros(big_n)])
    for t, q_sim in zip(ts, traj.modal_q):
        x_lin = scipy.linalg.expm(np.asarray(a_mat) * t) @ x0
        # Amplitude 1e-3 m: nonlinear terms are O(1e-6) of it relative to the 15 m boom.
        np.testing.assert_allclose(q_sim, x_lin[6 : 6 + big_n], atol=1e-8)
