"""Whole runs on eccentric orbits against the rigid body's forced planar pitch equation.

Reference, written and integrated here (scipy's DOP853 at rtol 1e-12, in the true anomaly nu):
Beletsky's equation of the planar pitch libration of a rigid body on an elliptic orbit,

    (1 + e cos nu) psi'' - 2 e sin nu (psi' + 1) + 3 k sin psi cos psi = 0,   ' = d/dnu,

with k = (I1 - I3) / I2 for flexsat's ``along_track`` orientation. Derivation in flexsat's
conventions (README "Frames and conventions"): pitch psi is a rotation about the orbit normal z2,
the axis about which the orbital frame turns at nu' (time derivative), so the body's inertial
angle about z2 is nu + psi. With x3 along the local vertical at psi = 0, the unit radius vector
in body axes is k = (-sin psi, 0, cos psi) and the gravity-gradient torque about x2 is
(3 mu / r^3) (k x I k)_2 = -(3 mu / r^3)(I1 - I3) sin psi cos psi, so
I2 (nu + psi)^.. = -(3 mu / r^3)(I1 - I3) sin psi cos psi. Changing the variable to nu with
nu^. = h / r^2, r = p / (1 + e cos nu), gives the equation above (mu / (r^3 nu^.^2) = r / p).

The inertia I is the composite rigid inertia of the satellite about its centre of mass, built
here from point masses: the hub (mass and principal inertia), each boom a uniform rod (40
Gauss points) and the tip masses, at the positions of the README's frames (roots (-R2, 0, +-R1),
axes (-sin g, 0, +-cos g)). Nothing comes from flexsat's coefficients. The true anomaly of each
saved time comes from Kepler's equation, solved here.
"""

import functools

import numpy as np
import pytest
import scipy.integrate

import flexsat as fs

HUB_MASS, HUB_J = 50.0, np.array([20.0, 25.0, 15.0])
L, M1, M2, R2, R1, G = 10.0, 1.0, 2.0, 0.3, 0.5, 0.2  # offset and swept booms: I1 != I2
A_ORBIT = 1.2e7  # m: perigee above the Earth at e = 0.2
NU0, PSI0 = 0.4, 0.1  # rad: start off perigee, pitched, at rest in the orbital frame
SETTINGS = {"rtol": 1e-10, "atol": 1e-12}


def composite_inertia():
    """Rigid inertia tensor (3, 3) about the centre of mass, body axes."""
    x, w = np.polynomial.legendre.leggauss(40)
    s, ds = 0.5 * (x + 1) * L, 0.5 * w * L
    points, masses = [np.zeros(3)], [HUB_MASS]
    for sign in (1.0, -1.0):
        root = np.array([-R2, 0.0, sign * R1])
        axis = np.array([-np.sin(G), 0.0, sign * np.cos(G)])
        points += [root + si * axis for si in s] + [root + L * axis]
        masses += list(M1 / L * ds) + [M2]
    points, masses = np.array(points), np.array(masses)
    r = points - masses @ points / masses.sum()
    # Hub: its own inertia plus the parallel-axis term (it sits at r[0]); the rest point masses.
    return (
        np.diag(HUB_J)
        + np.sum(masses * np.sum(r**2, axis=1)) * np.eye(3)
        - np.einsum("i,ij,ik->jk", masses, r, r)
    )


def true_anomaly(t, e, nu0, n):
    """nu(t) from Kepler's equation (Newton), starting at nu0; unwrapped."""
    e0 = 2 * np.arctan(np.sqrt((1 - e) / (1 + e)) * np.tan(nu0 / 2))
    mean = e0 - e * np.sin(e0) + n * t
    ecc = mean.copy()
    for _ in range(30):
        ecc -= (ecc - e * np.sin(ecc) - mean) / (1 - e * np.cos(ecc))
    nu = 2 * np.arctan2(np.sqrt(1 + e) * np.sin(ecc / 2), np.sqrt(1 - e) * np.cos(ecc / 2))
    return np.unwrap(nu)


def beletsky_pitch(e, k, nus):
    """psi at the true anomalies `nus` (ascending from NU0), psi(NU0) = PSI0, psi'(NU0) = 0."""

    def rhs(nu, y):
        psi, dpsi = y
        return [
            dpsi,
            (2 * e * np.sin(nu) * (dpsi + 1) - 3 * k * np.sin(psi) * np.cos(psi))
            / (1 + e * np.cos(nu)),
        ]

    sol = scipy.integrate.solve_ivp(
        rhs,
        (NU0, nus[-1]),
        [PSI0, 0.0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        dense_output=True,
    )
    return sol.sol(nus)[0]


@functools.cache
def pitch_error(e, ej):
    """max |pitch - Beletsky| (rad) over 2 orbits, and the run's largest |yaw|, |roll|."""
    sat = fs.Satellite(
        fs.Hub(HUB_MASS, HUB_J), fs.Booms(L, M1, M2, ej, G, [R2, R1], 0.0, n_modes=1)
    )
    orbit = fs.Orbit(fs.EARTH_MU, A_ORBIT, e, NU0)
    ic = fs.InitialConditions(angles=[PSI0, 0.0, 0.0])  # rates 0: psi' = 0
    traj = fs.simulate(sat, orbit, ic, orbits=2.0, saves=201, **SETTINGS)
    nus = true_anomaly(traj.time, e, NU0, float(orbit.mean_motion))
    inertia = composite_inertia()
    k = (inertia[0, 0] - inertia[2, 2]) / inertia[1, 1]
    ref = beletsky_pitch(e, k, nus)
    assert np.max(np.abs(ref)) > 1.4 * PSI0  # the eccentricity forces the libration
    out_of_plane = max(np.max(np.abs(traj.yaw)), np.max(np.abs(traj.roll)))
    return float(np.max(np.abs(traj.pitch - ref))), float(out_of_plane)


def test_composite_inertia_is_principal_in_body_axes():
    # The mirror symmetry x3 -> -x3 keeps the body axes principal (so pitch stays planar).
    inertia = composite_inertia()
    np.testing.assert_allclose(inertia - np.diag(np.diag(inertia)), 0.0, atol=1e-12)
    assert inertia[1, 1] > inertia[0, 0] > inertia[2, 2]


@pytest.mark.parametrize("e", [0.05, 0.2])
def test_rigid_limit_pitch_follows_beletsky_equation(e):
    # EJ = 1e7 N m^2: first bending frequency ~1e4 orbital rates, flexible correction
    # ~ 1e-10 rad (the 1/EJ law below); what remains is the integrator's error at rtol 1e-10
    # over ~1e4 steps: measured 7e-11 rad (e = 0.05) and 7.5e-10 rad (e = 0.2) on pitch
    # amplitudes of 0.15 and 0.38 rad (2-core CPU).
    err, out_of_plane = pitch_error(e, 1e7)
    assert err < 5e-9
    assert out_of_plane < 1e-6  # a planar start stays planar


def test_flexible_correction_falls_as_one_over_bending_stiffness():
    # The booms' quasi-static bending under the eccentric forcing changes the inertia by
    # ~ (n / omega_boom)^2 ~ 1 / EJ, so the departure from the rigid equation is ~ 1 / EJ:
    # measured 7.2e-8 rad at EJ = 1e3 and 5.5e-9 at 1e4 (e = 0.05; 1.44e-7 and 1.47e-8 at
    # e = 0.2), i.e. the agreement is limited by flexibility there, not by the reference.
    soft, stiff = pitch_error(0.05, 1e3)[0], pitch_error(0.05, 1e4)[0]
    rigid = pitch_error(0.05, 1e7)[0]
    assert soft > 20 * rigid
    assert 5 < soft / stiff < 20
