"""The ``radial`` orientation (x1 = z3, x2 = z2, x3 = -z1: booms along track) against closed forms.

Rigid limit. Small rotations th about the orbital axes of a rigid body whose principal axes are
along track (inertia I_a), normal (I_n) and radial (I_r), on a circular orbit of rate n
(Hughes, Spacecraft Attitude Dynamics, sec. 9.3, re-derived for this labelling): the gravity
torque about the normal is -3 n^2 (I_a - I_r) th_n, so

    pitch:     omega^2 = 3 n^2 (I_a - I_r) / I_n,
    roll-yaw:  s^4 + s^2 n^2 (1 + 3 k_a + k_a k_r) + 4 k_a k_r n^4 = 0,
               k_a = (I_n - I_r) / I_a,  k_r = (I_n - I_a) / I_r,

stable where I_a > I_r (pitch), k_a k_r > 0 and 1 + 3 k_a + k_a k_r > 4 sqrt(k_a k_r)
(Lagrange region: I_n > I_a > I_r; DeBra-Delp region: k_a, k_r < 0). In the ``radial``
orientation the along-track axis is body x3, the normal x2 and the radial x1, so
I_a = I3, I_n = I2, I_r = I1: the straight dumbbell (I3 small) is unstable in pitch, with growth
rate n sqrt(3 (I1 - I3) / I2), and a hub whose own I3 dominates can be stable. The inertia is the
composite rigid inertia (hub plus uniform rods plus tip masses) written here.

Flexible. Booms along track on an inert hub fixed in the orbital frame feel Hill's field
(-3/2 n^2 x_r^2 + 1/2 n^2 x_n^2 per unit mass, centrifugal included): no axial load (the
along-track component is zero, so no geometric stiffness), a transverse load +3 n^2 u per unit
mass for a radial (in-plane) deflection u and -n^2 w for a normal (out-of-plane) one. Both are
proportional to the mass distribution, tip mass included, so the clamped-free-tip modes stay the
exact eigenfunctions and every eigenvalue shifts exactly: omega^2 = omega_c^2 - 3 n^2 in plane,
omega_c^2 + n^2 out of plane, omega_c = lam^2 sqrt(EJ / (m1 L^3)). (Coriolis forces of a
transverse motion act along the boom or vanish: second order for an inextensible bar.) Roots
offset radially by R2 put the booms in a uniform in-plane load 3 n^2 (-R2) per unit mass: the
cantilever's static tip deflection w L^4 / 8EJ + P L^3 / 3EJ.
"""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs

A_ORBIT = 7178137.0
N_RATE = float(fs.Orbit().mean_motion)


def _sat(J, hub_mass=50.0, L=10.0, m1=1.0, m2=2.0, EJ=1e7, offset=(0.0, 0.5), n=2):
    return fs.Satellite(
        fs.Hub(hub_mass, list(J)), fs.Booms(L, m1, m2, EJ, 0.0, list(offset), 0.0, n)
    )


def _rigid_inertia(J, m1, m2, L, R1):
    """Composite principal inertia of the straight dumbbell (g = 0, R2 = 0: centre of mass at
    the hub's), rods of mass m1 from R1 to R1 + L along x3, tip masses at R1 + L."""
    b = m1 * (R1**2 + R1 * L + L**2 / 3) + m2 * (R1 + L) ** 2
    return np.array([J[0] + 2 * b, J[1] + 2 * b, J[2]])


def _closed_form(inertia, n_rate):
    """(pitch eigenvalues, roll-yaw eigenvalues, verdict) of the radial orientation."""
    i_r, i_n, i_a = inertia  # body x1 radial, x2 normal, x3 along track
    k_a, k_r = (i_n - i_r) / i_a, (i_n - i_a) / i_r
    w2 = 3 * n_rate**2 * (i_a - i_r) / i_n
    pitch = np.array([1j, -1j]) * np.sqrt(complex(w2))
    roll_yaw = np.roots(
        [1.0, 0.0, n_rate**2 * (1 + 3 * k_a + k_a * k_r), 0.0, 4 * k_a * k_r * n_rate**4]
    )
    disc = 1 + 3 * k_a + k_a * k_r
    stable = i_a > i_r and k_a * k_r > 0 and disc > 4 * np.sqrt(k_a * k_r)
    return pitch, roll_yaw, bool(stable), (k_a, k_r)


def _modes(sat, orbit):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unstable equilibria warn; the test checks `stable`
        return fs.modes(sat, orbit, "radial")


def _attitude_eigenvalues(m):
    """The 6 attitude eigenvalues (both signs) from ``Modes``, lowest |lambda| first."""
    lam = m.eigenvalues[:3]
    return np.concatenate([lam, np.where(lam.imag == 0, -lam, np.conj(lam))])


CASES = {
    # name: (hub inertia, boom overrides, region). EJ puts the first bending frequency near
    # 1e4-1e5 n: flexible corrections ~ (n / omega_b)^2 <= 1e-8, and the state matrix no stiffer
    # than it needs to be (its eigenvalues are good to ~ eps |A| / |lambda|).
    "dumbbell": ((20.0, 25.0, 15.0), {"EJ": 1e7}, "pitch unstable"),
    "dumbbell, I1 > I2": ((25.0, 20.0, 15.0), {"EJ": 1e7}, "pitch and roll-yaw unstable"),
    "hub-dominated": ((5.0, 38.0, 40.0), {"L": 2.0, "m1": 0.1, "m2": 0.5, "EJ": 1e3}, "Lagrange"),
    "DeBra-Delp": (
        (67.33, 66.33, 100.0),
        {"L": 1.0, "m1": 0.01, "m2": 0.0, "EJ": 10.0},
        "DeBra-Delp",
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_rigid_limit_attitude_modes_and_verdict(name):
    # Measured agreement of every attitude eigenvalue: 2e-9 relative or better.
    J, kw, region = CASES[name]
    p = {"L": 10.0, "m1": 1.0, "m2": 2.0, **kw}
    m = _modes(_sat(J, **kw), fs.Orbit())
    inertia = _rigid_inertia(J, p["m1"], p["m2"], p["L"], 0.5)
    pitch, roll_yaw, stable, (k_a, k_r) = _closed_form(inertia, N_RATE)
    if region == "Lagrange":
        assert inertia[1] > inertia[2] > inertia[0]
    if region == "DeBra-Delp":
        assert k_a < 0 and k_r < 0 and inertia[2] > inertia[0]
    if region.startswith("pitch"):
        assert inertia[0] > inertia[2]  # booms along track: pitch unstable
    assert m.stable is stable
    assert stable is (region in ("Lagrange", "DeBra-Delp"))
    expected = np.concatenate([pitch, roll_yaw])
    got = _attitude_eigenvalues(m)
    # Match each closed-form root to the nearest model eigenvalue (all distinct here).
    for root in expected:
        nearest = got[np.argmin(np.abs(got - root))]
        assert abs(nearest - root) < 2e-8 * abs(root), (root / N_RATE, nearest / N_RATE)
    if not stable:
        growth = max(pitch.real.max(), roll_yaw.real.max())
        np.testing.assert_allclose(m.max_real_part, growth, rtol=1e-7)
    assert all(lab in ("pitch", "roll/yaw") for lab in m.labels[:3])


def test_equilibrium_is_the_undeformed_radial_attitude():
    # Straight booms along track, R2 = 0: Hill's field has no along-track component and the
    # boom axes have no radial or normal offset, so no load: the relative equilibrium is the
    # nominal attitude (x1 = z3, x2 = z2, x3 = -z1) at the orbital rate, booms undeformed, for
    # soft booms as well as stiff ones.
    for ej in (1e7, 5.0):
        eq = _modes(_sat((20.0, 25.0, 15.0), EJ=ej, n=2), fs.Orbit()).equilibrium
        dcm = np.asarray(fs.dcm_from_quat(eq.quaternion))
        nominal = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        np.testing.assert_allclose(dcm, nominal, atol=1e-12)
        np.testing.assert_allclose(eq.omega, [0.0, N_RATE, 0.0], rtol=0, atol=1e-15)
        assert np.max(np.abs(np.asarray(eq.q))) < 1e-15
        assert np.max(np.abs(np.asarray(eq.tip_deflection))) < 1e-15


@pytest.mark.parametrize("rate_factor", [3.0, 10.0])
def test_along_track_boom_frequencies_in_the_tidal_field(rate_factor):
    # Default booms (L = 15 m, 0.3 kg, 5 kg tips, EJ = 5) on a 1e12 kg hub, the orbital rate
    # raised so that the first clamped frequency is 9.5 n or 2.9 n: the tidal shift is 1.7% or
    # 21% of the in-plane frequency. Measured agreement: 1.9e-9 relative at worst (the
    # antisymmetric modes' coupling to the hub, boom inertia / hub inertia ~ 1e-9; 1.9e-6 with a
    # 1e9 kg hub).
    n_rate = rate_factor * N_RATE
    orbit = fs.Orbit(n_rate**2 * A_ORBIT**3, A_ORBIT)
    L, m1, m2, ej, n = 15.0, 0.3, 5.0, 5.0, 2
    hub = fs.Hub(1e12, [1.2e12, 1.5e12, 1e12])
    sat = fs.Satellite(hub, fs.Booms(L, m1, m2, ej, 0.0, [0.0, 0.5], 0.0, n))
    m = _modes(sat, orbit)
    lam = np.asarray(jax.jit(fs.beam_roots, static_argnums=0)(n, jnp.asarray(m2 / m1)))
    clamped = lam**2 * np.sqrt(ej / (m1 * L**3))
    in_plane = np.sqrt(clamped**2 - 3 * n_rate**2)
    out_of_plane = np.sqrt(clamped**2 + n_rate**2)
    got = m.frequencies_rad_s[3:]
    labels = m.labels[3:]
    for family, expected in (("in-plane", in_plane), ("out-of-plane", out_of_plane)):
        sel = np.array([lab.startswith(family) for lab in labels])
        np.testing.assert_allclose(got[sel], np.repeat(expected, 2), rtol=1e-8)
    # The shift is resolved: the first in-plane pair is 1.7% (21%) below the plain cantilever.
    assert got[0] < (1 - 1e-2) * clamped[0]


def test_radially_offset_booms_bow_under_the_tidal_load():
    # Roots offset radially (R2 = 0.5 m: the boom axes at x1 = z3 = -R2 from the centre of
    # mass of a 1e12 kg hub): Hill's radial field 3 n^2 x_r loads each boom transversely, in
    # plane, uniformly: w = 3 n^2 (-R2) m1 / L per unit length and P = 3 n^2 (-R2) m2 at the
    # tip, so both tips move along x1 (towards the Earth) by the cantilever's
    # w L^4 / 8EJ + P L^3 / 3EJ, a bow that leaves the attitude nominal. The closed form omits
    # the field's own stiffness -3 n^2 m u (relative 3 n^2 / omega_1^2 = 3.3e-5 at EJ = 500,
    # omega_1 ~ 300 n) and the two-mode truncation (< 3e-7: the departure scales as 1 / EJ,
    # 3.67e-5 at EJ = 500, 3.47e-6 at 5000). Tolerance 1e-4.
    L, m1, m2, r2, ej = 15.0, 0.3, 5.0, 0.5, 500.0
    hub = fs.Hub(1e12, [1.2e12, 1.5e12, 1e12])
    sat = fs.Satellite(hub, fs.Booms(L, m1, m2, ej, 0.0, [r2, 0.5], 0.0, 2))
    eq = _modes(sat, fs.Orbit()).equilibrium
    tips = np.asarray(eq.tip_deflection)
    expected = -3 * N_RATE**2 * r2 * (m1 * L**3 / (8 * ej) + m2 * L**3 / (3 * ej))
    np.testing.assert_allclose(tips[:, 0], expected, rtol=1e-4)
    # No out-of-plane part; along the boom only the foreshortening, second order (~u^2 / L).
    assert np.max(np.abs(tips[:, 1])) < 1e-15
    assert np.max(np.abs(tips[:, 2])) < 10 * expected**2 / L
    nominal = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(np.asarray(fs.dcm_from_quat(eq.quaternion)), nominal, atol=1e-12)
