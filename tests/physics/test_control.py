"""Control torque laws (``flexsat._control``) and the closed-loop linear analysis.

Independent facts: the rigid-body closed-loop characteristic polynomials derived here by hand,
energy balances (the rate of the Jacobi integral equals the control power), the dipole field's
closed forms and its potential-field identities, and the growth rate of a nonlinear simulation.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import flexsat as fs
from flexsat import config as fconfig
from flexsat._physics import _control as ctl

_state_matrix = fs.linearize  # the library's jitted state_matrix (its cache is shared with modes)
N_RATE = float(fs.Orbit().mean_motion)


def _sat(EJ=5.0, n=1, ld=0.03, J=(10.0, 12.0, 8.0), L=15.0, m1=0.3, m2=5.0):
    return fs.Satellite(fs.Hub(100.0, list(J)), fs.Booms(L, m1, m2, EJ, 0.0, [0.0, 0.5], ld, n))


def _law(sat, orbit, gain, sensor, h=0.0):
    """Rate damping plus a pitch wheel (one pytree structure per sensor: shared compilations)."""
    rate = ctl.rate_damping(sat, orbit, jnp.broadcast_to(jnp.asarray(gain, float), (3,)), sensor)
    return fs._physics._dynamics.SumTorque((rate, ctl.BiasWheel(h)))


def _rigid_inertia(J, m1, m2, L, R1):
    """Total inertia of the straight dumbbell about its centre of mass (g = 0, R2 = 0)."""
    b = m1 * (R1**2 + R1 * L + L**2 / 3) + m2 * (R1 + L) ** 2
    return np.array([J[0] + 2 * b, J[1] + 2 * b, J[2]])


def _rigid_closed_loop_roots(inertia, n, gains, h):
    """Roots of the rigid closed loop with rate damping K (per axis) and a pitch wheel h x2.

    Small angles th about the body axes, w_rel = th', w = (th1' + n th3, n + th2', th3' - n th1),
    k = (-th2, th1, 1). Euler with the wheel, I w' + w x (I w + h x2) = 3 n^2 k x I k - K th',
    to first order:
      pitch: I2 s^2 + K2 s + 3 n^2 (I1 - I3) = 0;
      roll:  I1 th1'' + K1 th1' + n b th3' + [4 n^2 (I2 - I3) + n h] th1 = 0,
      yaw:   I3 th3'' + K3 th3' - n b th1' + [n^2 (I2 - I1) + n h] th3 = 0,
    with b = I1 + I3 - I2 - h / n, so (I1 s^2 + K1 s + a1)(I3 s^2 + K3 s + a3) + n^2 b^2 s^2 = 0.
    """
    i1, i2, i3 = inertia
    k1, k2, k3 = gains
    pitch = np.roots([i2, k2, 3 * n**2 * (i1 - i3)])
    a1 = 4 * n**2 * (i2 - i3) + n * h
    a3 = n**2 * (i2 - i1) + n * h
    b = i1 + i3 - i2 - h / n
    quartic = np.polymul([i1, k1, a1], [i3, k3, a3]) + np.array([0, 0, n**2 * b**2, 0, 0])
    return np.concatenate([pitch, np.roots(quartic)])


@pytest.mark.parametrize(
    "gains, h", [((30.0, 50.0, 20.0), 0.0), ((0.0, 0.0, 0.0), 0.4), ((5.0, 8.0, 3.0), -0.1)]
)
def test_rigid_closed_loop_matches_closed_form(gains, h):
    # EJ = 1e7 on 10 m booms: bending at ~150 rad/s, 1e5 n; flexible corrections ~ (n/omega)^2.
    J, m1, m2, L = (20.0, 25.0, 15.0), 1.0, 2.0, 10.0
    sat = _sat(EJ=1e7, ld=0.0, J=J, L=L, m1=m1, m2=m2)
    orbit = fs.Orbit()
    a, _ = _state_matrix(sat, orbit, "along_track", _law(sat, orbit, jnp.asarray(gains), "hub", h))
    lam = np.linalg.eigvals(np.asarray(a))
    att = lam[np.argsort(np.abs(lam))[:6]]
    expected = _rigid_closed_loop_roots(_rigid_inertia(J, m1, m2, L, 0.5), N_RATE, gains, h)
    key = lambda z: (round(z.real / N_RATE, 4), round(z.imag / N_RATE, 4))
    att, expected = sorted(att, key=key), sorted(expected, key=key)
    # Eigenvalue accuracy ~1e-9 n (the stiff booms set |A|); the boom flexibility shifts a root
    # of size s by ~ s (s / omega_bend)^2 <~ 1e-6 s for the fastest (K / I ~ 1 rad/s) roots.
    # Both are far below the O(n) differences between the roots.
    np.testing.assert_allclose(att, expected, rtol=1e-5, atol=1e-6 * N_RATE)


@pytest.mark.verify
def test_tip_sensor_destabilizes_flexible_booms_only():
    """Rate damping K = 2 N m s of the default satellite: collocated (hub) sensing damps every
    mode; the non-collocated tip sensor drives the antisymmetric bending modes unstable; the same
    tip-sensor loop on rigid booms (EJ = 1e6) is stable, as the rigid closed form says (the tip
    frames then turn with the hub)."""
    orbit = fs.Orbit()
    flex, rigid = _sat(EJ=5.0), _sat(EJ=1e6)

    def max_re(sat, sensor):
        a, _ = _state_matrix(sat, orbit, "along_track", _law(sat, orbit, 2.0, sensor))
        return np.linalg.eigvals(np.asarray(a)).real.max() / N_RATE

    assert max_re(flex, "hub") < -1e-4
    assert max_re(rigid, "tip") < -1e-4
    assert max_re(flex, "tip") > 1.0  # a growth rate of several n
    with pytest.warns(UserWarning, match="unstable"):
        m = fs.modes(flex, orbit, "along_track", _law(flex, orbit, 2.0, "tip"))
    bad = [lab for lab, z in zip(m.labels, m.damping_ratios) if z < 0]
    assert bad and all("antisymmetric bending" in lab for lab in bad)


def _linear_coordinates(traj, eq):
    """(dtheta, dw, q, q') of the simulated states, dtheta from quat_eq^-1 (x) quat."""
    quat = np.asarray(traj.quaternion)
    assert np.allclose(np.asarray(eq.quaternion), [1, 0, 0, 0], atol=1e-12)
    dth = 2.0 * quat[:, 1:] / quat[:, :1]
    dw = np.asarray(traj.omega) - np.asarray(eq.omega)
    return np.concatenate([dth, dw, traj.modal_q, traj.modal_qdot], axis=1)


@pytest.mark.verify
def test_unstable_growth_rate_matches_nonlinear_simulation():
    # Start on the real part of the unstable eigenvector and project the nonlinear motion on its
    # left eigenvector: c(t) = l.x(t) = (eps/2) exp(lambda t) while the motion stays linear.
    sat, orbit = _sat(EJ=5.0), fs.Orbit()
    law = _law(sat, orbit, 3.0, "tip")
    a, eq = fs.linearize(sat, orbit, "along_track", law)
    lam, vr = scipy.linalg.eig(np.asarray(a))
    i = int(np.argmax(lam.real + 1e-9 * (lam.imag > 0)))
    left = np.linalg.inv(vr)[i]
    x0 = np.real(vr[:, i])
    x0 = 1e-6 * x0 / np.abs(x0[6:10]).max()  # 1 um of bending: linear to ~1e-7
    th, dw = x0[:3], x0[3:6]
    rates = dw + N_RATE * np.cross(th, [0.0, 1.0, 0.0])  # w_rel to first order
    ic = fs.InitialConditions(angles=[th[1], th[2], th[0]], rates=rates, q=x0[6:10], qdot=x0[10:])
    ts = np.linspace(0.0, 120.0, 13)
    traj = fs.simulate(
        sat, orbit, ic, duration_s=120.0, saves=13, rtol=1e-11, atol=1e-16, torque_law=law
    )
    c = _linear_coordinates(traj, eq) @ left
    growth = np.polyfit(ts, np.log(np.abs(c)), 1)[0]
    assert lam[i].real > 5 * N_RATE  # growth ~ e^4 over the run
    # The angles-from-rotation-vector start and the quaternion read-out are first-order exact;
    # the ~1e-4 of neighbouring modes' leakage they cause bounds the fit at ~1e-4 relative.
    assert abs(growth / lam[i].real - 1) < 2e-3


def _random_state(key, sat, orbit, scale=1.0):
    k1, k2, k3, k4 = jax.random.split(key, 4)
    big_n = sat.n_coordinates
    quat = jnp.array([1.0, 0.0, 0.0, 0.0]) + 0.2 * jax.random.normal(k1, (4,))
    quat = quat / jnp.linalg.norm(quat)
    w = N_RATE * (jnp.array([0.0, 1.0, 0.0]) + 2.0 * jax.random.normal(k2, (3,)))
    q = 0.05 * scale * jax.random.normal(k3, (big_n,))
    qd = 0.01 * scale * jax.random.normal(k4, (big_n,))
    return jnp.concatenate([quat, w, q, qd, jnp.array([0.7])])


@eqx.filter_jit
def _jacobi_rate(sat, orbit, law, y, jac=fs.jacobi_integral):
    c = fs.coefficients(sat)
    params = fs.Params(c, orbit, law)
    f = fs.vector_field(0.0, y, params)
    return jax.jvp(lambda yy: jac(c, orbit, yy), (y,), (f,))[1], c


def test_energy_balance_of_the_control_laws(getkey):
    """Circular orbit, no structural damping, all three laws at once: the wheel's orbiting-frame
    energy J_w = J - nu' (C z2) . h_w changes at the control power of the other two,
    dJ_w/dt = (M_rate + M_mag) . w_rel, with M_rate . w_rel = -w_rel . K w_rel and, unlimited,
    M_mag . w_rel = -k |w_rel x B|^2 (both <= 0: dissipative)."""
    sat = _sat(EJ=5.0, ld=0.0, n=1)
    orbit = fs.Orbit(inclination=1.2, raan=0.3)
    y = _random_state(getkey(), sat, orbit)
    s = fs.split_state(y, sat.n_coordinates)
    dcm = fs.dcm_from_quat(s.quaternion)
    w_rel = ctl.relative_rate(orbit, s, dcm)
    gains, h = jnp.array([3.0, 5.0, 2.0]), 0.5
    rate = ctl.rate_damping(sat, orbit, gains)
    mag = ctl.MagneticDamper(1e6, orbit, max_dipole=0.05)
    wheel = ctl.BiasWheel(h)
    law = fs._physics._dynamics.SumTorque((rate, mag, wheel))
    got = _jacobi_rate(
        sat, orbit, law, y, lambda cc, o, yy: ctl.wheel_jacobi_integral(cc, o, yy, h)
    )[0]
    p_rate = -w_rel @ (gains * w_rel)
    p_mag = mag(0.0, s, dcm, None, orbit) @ w_rel
    p_wheel = wheel(0.0, s, dcm, None, orbit) @ w_rel  # not zero: why J alone is not conserved
    assert float(p_rate) < 0 and float(p_mag) < 0
    assert abs(float(p_wheel)) > 1e-3 * abs(float(p_rate + p_mag))  # 1e3 x the tolerance below
    # dJ/dt sums terms up to ~1e3 times larger that cancel: ~1e-8 relative round-off.
    assert abs(float(got / (p_rate + p_mag)) - 1) < 1e-6
    unlimited = ctl.MagneticDamper(1e6, orbit)
    b = unlimited.field_body(0.0, s, dcm, orbit)
    p_free = unlimited(0.0, s, dcm, None, orbit) @ w_rel
    np.testing.assert_allclose(p_free, -1e6 * jnp.sum(jnp.cross(w_rel, b) ** 2), rtol=1e-12)
    assert 0 < float(p_mag / p_free) < 1  # the limited dipole removes less energy


def test_tilted_dipole_field():
    field = ctl.TiltedDipole(greenwich_angle=0.4)
    b0 = 1e-7 * ctl.EARTH_DIPOLE_MOMENT / fs.EARTH_RADIUS**3  # equatorial field, ~3.05e-5 T
    assert 2.9e-5 < b0 < 3.2e-5
    m = np.asarray(field.moment_eci(100.0))
    axis = -m / np.linalg.norm(m)  # geomagnetic north
    r = 7.0e6
    # On the axis B = 2 B0 (R/r)^3 along m (pointing down over the north magnetic pole).
    b_axis = np.asarray(field.field_eci(100.0, jnp.asarray(r * axis)))
    np.testing.assert_allclose(b_axis, -2 * b0 * (fs.EARTH_RADIUS / r) ** 3 * axis, rtol=1e-12)
    # On the magnetic equator B = -B0 (R/r)^3 along m, i.e. northward.
    eq_dir = np.cross(axis, [1.0, 0.0, 0.0])
    eq_dir /= np.linalg.norm(eq_dir)
    b_eq = np.asarray(field.field_eci(100.0, jnp.asarray(r * eq_dir)))
    np.testing.assert_allclose(b_eq, b0 * (fs.EARTH_RADIUS / r) ** 3 * axis, rtol=1e-12)
    # A potential field: divergence- and curl-free (symmetric, traceless Jacobian).
    jac = np.asarray(jax.jacfwd(lambda x: field.field_eci(0.0, x))(jnp.array([4e6, -5e6, 3e6])))
    scale = np.abs(jac).max()
    assert abs(np.trace(jac)) < 1e-12 * scale
    np.testing.assert_allclose(jac, jac.T, atol=1e-12 * scale)
    # The axis: 11 deg from ECI z, turning with the Earth once per sidereal day.
    assert abs(np.degrees(np.arccos(axis[2])) - 11.0) < 1e-9
    day = 2 * np.pi / ctl.EARTH_ROTATION_RATE
    np.testing.assert_allclose(field.moment_eci(day), field.moment_eci(0.0), rtol=1e-9)


def test_control_table():
    cfg = fconfig.parse_config(
        {"control": {"rate_gain": [1.0, 2.0, 3.0], "wheel_momentum": 0.2, "bdot_gain": 1e5}}
    )
    kinds = sorted(type(x).__name__ for x in cfg.torque_law.laws)
    assert kinds == ["BiasWheel", "MagneticDamper", "RateDamping"]
    assert fconfig.parse_config({}).torque_law is None  # off unless given
    assert isinstance(fconfig.parse_config({"control": {}}).torque_law, fs.NoTorque)
    for table, field in [
        ({"rate_gain": -1.0}, "control.rate_gain"),
        ({"rate_gain": [1.0, 2.0]}, "control.rate_gain"),
        ({"rate_sensor": "boom"}, "control.rate_sensor"),
        ({"bdot_gain": -1.0}, "control.bdot_gain"),
        ({"max_dipole": 0.0}, "control.max_dipole"),
        ({"dipole_tilt": 4.0}, "control.dipole_tilt"),
        ({"gain": 1.0}, "control.gain"),
    ]:
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            fconfig.parse_config({"control": table})


def test_gradient_of_closed_loop_growth_rate_wrt_gain():
    """d Re(lambda)/dK of the tip-sensor instability: the first-order eigenvalue perturbation
    l (dA/dK) r / (l r) with dA/dK by forward-mode AD through the linearisation, against central
    differences of the eigenvalue itself."""
    sat, orbit = _sat(EJ=5.0), fs.Orbit()

    def amat(k):
        return fs.linearize(sat, orbit, "along_track", _law(sat, orbit, k, "tip"))[0]

    def unstable(k):
        lam, vr = scipy.linalg.eig(np.asarray(amat(jnp.asarray(k))))
        i = int(np.argmax(lam.real + 1e-9 * (lam.imag > 0)))
        return lam[i], vr[:, i], np.linalg.inv(vr)[i]

    k0, h = 3.0, 1e-4
    _, r, left = unstable(k0)
    da = np.asarray(jax.jvp(amat, (jnp.asarray(k0),), (jnp.asarray(1.0),))[1])
    grad = (left @ da @ r) / (left @ r)
    fd = (unstable(k0 + h)[0] - unstable(k0 - h)[0]) / (2 * h)
    assert fd.real > 1.0 * N_RATE  # the growth rate rises with the gain
    assert abs(grad / fd - 1) < 1e-5  # truncation ~ (h / k)^2 ~ 1e-9, eigenvalue round-off
