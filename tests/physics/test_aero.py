"""The optional [aero] load: atmosphere, drag torque and generalized forces.

Independent references: the closed-form torque of a rigid dumbbell (box faces, uniform
cylinders, spheres summed by hand), a brute-force numpy discretisation of the deformed, rotating
satellite with the generalized forces from the virtual work of a finite displacement, the
cantilever's static tip deflection under a uniform load plus a tip force, direct evaluation of the
density formulas, the static pitch offset of the rigid-body gravity-gradient stiffness, and
finite differences for the gradient.
"""

import functools
import tomllib

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs
from flexsat._physics._aero import (
    AeroLoad,
    ExponentialAtmosphere,
    TabulatedAtmosphere,
    aero_forces,
    aero_load,
)
from flexsat.config import parse_config

R400 = fs.EARTH_RADIUS + 400e3
ATM400 = ExponentialAtmosphere(2.803e-12, 400e3, 58.515e3)  # Vallado Table 8-4, 400-450 km


def _state(sat, q=None, qd=None, omega=(0.0, 0.0, 0.0), nu=0.0):
    big_n = sat.n_coordinates
    q = jnp.zeros(big_n) if q is None else jnp.asarray(q)
    qd = jnp.zeros(big_n) if qd is None else jnp.asarray(qd)
    return fs.State(jnp.array([1.0, 0, 0, 0]), jnp.asarray(omega, float), q, qd, jnp.asarray(nu))


@functools.partial(jax.jit, static_argnums=(0, 1))
def _shapes(mode_shape, n, mass_ratio, s):
    return fs.mode_functions(mode_shape, n, mass_ratio, s)[0]


def _random_dcm(rng):
    a, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return a * np.sign(np.linalg.det(a))


def _kq(load, orbit, nu=0.0):
    h = float(np.linalg.norm(np.asarray(orbit.frame(nu)[0]))) - fs.EARTH_RADIUS
    return 0.5 * float(load.atmosphere.density(h)) * float(load.drag_coefficient)


# -- atmosphere ---------------------------------------------------------------------------------


def test_exponential_density_and_altitude():
    atm = ExponentialAtmosphere(3.0e-12, 400e3, 60e3)
    h = np.array([300e3, 400e3, 555e3, 900e3])
    np.testing.assert_allclose(
        np.asarray(atm.density(jnp.asarray(h))), 3.0e-12 * np.exp(-(h - 400e3) / 60e3), rtol=1e-14
    )
    # Altitude from the orbit: r = a (1 + e) at apogee of an eccentric, inclined orbit.
    orbit = fs.Orbit(semi_major_axis=7.0e6, eccentricity=0.02, inclination=1.0, raan=0.3)
    sat = default_like(n_modes=1)
    out = aero_forces(
        aero_load(sat, atmosphere=atm),
        _state(sat, nu=np.pi),
        jnp.eye(3),
        fs.coefficients(sat),
        orbit,
    )
    h_apo = 7.0e6 * 1.02 - fs.EARTH_RADIUS
    np.testing.assert_allclose(float(out.altitude), h_apo, rtol=1e-12)
    np.testing.assert_allclose(
        float(out.density), 3.0e-12 * np.exp(-(h_apo - 400e3) / 60e3), rtol=1e-12
    )


def test_tabulated_density_log_linear():
    hs = np.array([300e3, 400e3, 500e3, 700e3])
    rhos = np.array([2.4e-11, 2.8e-12, 5.2e-13, 3.6e-14])
    atm = TabulatedAtmosphere(hs, rhos)
    np.testing.assert_allclose(np.asarray(atm.density(jnp.asarray(hs))), rhos, rtol=1e-13)
    # Log-linear: the midpoint density is the geometric mean of its neighbours.
    mids = 0.5 * (hs[1:] + hs[:-1])
    np.testing.assert_allclose(
        np.asarray(atm.density(jnp.asarray(mids))), np.sqrt(rhos[1:] * rhos[:-1]), rtol=1e-13
    )
    h = np.linspace(310e3, 690e3, 17)
    np.testing.assert_allclose(
        np.asarray(atm.density(jnp.asarray(h))), np.exp(np.interp(h, hs, np.log(rhos))), rtol=1e-13
    )
    # Beyond the table: the end segment's exponential, rho_K (rho_K / rho_K-1)^((h - h_K) / dh).
    np.testing.assert_allclose(
        float(atm.density(800e3)), rhos[3] * (rhos[3] / rhos[2]) ** (100e3 / 200e3), rtol=1e-13
    )


# -- torque: rigid dumbbell, closed form --------------------------------------------------------


def _dumbbell_closed_form(sat, load, v, kq):
    """r x F summed over the hub's lit faces, two uniform cylinders (at mid-length) and two
    spheres, about the undeformed centre of mass; every element sees the same velocity v."""
    bm = sat.booms
    m1, m2, L = float(bm.mass), float(bm.tip_mass), float(bm.length)
    roots, axes, _ = (np.asarray(x) for x in fs.boom_geometry(bm))
    mass = float(sat.total_mass)
    cm = ((m1 + m2) * roots.sum(0) + L * (0.5 * m1 + m2) * axes.sum(0)) / mass
    speed = np.linalg.norm(v)
    torque, force = np.zeros(3), np.zeros(3)
    abc = np.asarray(load.hub_size)
    areas = np.array([abc[1] * abc[2], abc[0] * abc[2], abc[0] * abc[1]])
    for i in range(3):  # the face whose outward normal points along +-v_i
        centre = np.asarray(load.hub_offset).copy()
        centre[i] += 0.5 * abc[i] * np.sign(v[i])
        f = -kq * areas[i] * abs(v[i]) / speed * speed * v
        torque += np.cross(centre - cm, f)
        force += f
    d, tip_d = float(load.boom_diameter), float(load.tip_diameter)
    for b in range(2):
        f = -kq * d * L * np.linalg.norm(np.cross(v / speed, axes[b])) * speed * v
        torque += np.cross(roots[b] + 0.5 * L * axes[b] - cm, f)
        f_tip = -kq * np.pi * tip_d**2 / 4 * speed * v
        torque += np.cross(roots[b] + L * axes[b] - cm, f_tip)
        force += f + f_tip
    return torque, force


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rigid_dumbbell_torque_closed_form(seed):
    rng = np.random.default_rng(seed)
    sat = default_like(n_modes=1, EJ=1e9, mount_angle=0.3, root_offset=[0.4, 0.5])
    orbit = fs.Orbit(semi_major_axis=R400)
    load = aero_load(
        sat, atmosphere=ATM400, hub_size=[0.8, 0.6, 0.9], hub_offset=[0.05, -0.1, 0.2],
        boom_diameter=0.02, tip_diameter=0.3,
    )  # fmt: skip
    coeffs = fs.coefficients(sat)
    vc = float(np.sqrt(orbit.mu / orbit.semi_major_axis))
    for _ in range(3):
        dcm = _random_dcm(rng)
        out = aero_forces(load, _state(sat), jnp.asarray(dcm), coeffs, orbit)
        v = dcm[:, 0] * vc  # circular orbit: the flow is -z1, in body axes C z1
        np.testing.assert_allclose(np.asarray(out.velocity), v, rtol=1e-12)
        torque, force = _dumbbell_closed_form(sat, load, v, _kq(load, orbit))
        # Gauss-Legendre is exact for the uniform boom load; only rounding remains.
        np.testing.assert_allclose(
            np.asarray(out.torque), torque, rtol=1e-11, atol=1e-12 * np.abs(torque).max()
        )
        np.testing.assert_allclose(np.asarray(out.force), force, rtol=1e-11)


def test_symmetric_dumbbell_has_no_torque():
    # Booms along x3, hub box centred on P = C: the satellite is symmetric under inversion through
    # C, so a uniform flow in any direction gives no torque (but a drag force).
    rng = np.random.default_rng(3)
    sat = default_like(n_modes=1, EJ=1e9, root_offset=[0.0, 0.5])
    orbit = fs.Orbit(semi_major_axis=R400)
    load = aero_load(sat, atmosphere=ATM400)
    coeffs = fs.coefficients(sat)
    for dcm in [np.eye(3)] + [_random_dcm(rng) for _ in range(4)]:
        out = aero_forces(load, _state(sat), jnp.asarray(dcm), coeffs, orbit)
        scale = float(np.linalg.norm(out.force)) * 15.0
        assert scale > 0
        assert float(np.abs(out.torque).max()) < 1e-13 * scale


def test_corotating_atmosphere():
    # Equatorial prograde circular orbit: the corotating air moves at omega_E a along track.
    sat = default_like(n_modes=1)
    orbit = fs.Orbit(semi_major_axis=R400, true_anomaly=0.7)
    coeffs = fs.coefficients(sat)
    vc = float(np.sqrt(orbit.mu / orbit.semi_major_axis))
    for corot, expect in ((False, vc), (True, vc - 7.2921159e-5 * R400)):
        load = aero_load(sat, atmosphere=ATM400, corotating=corot)
        out = aero_forces(load, _state(sat, nu=0.7), jnp.eye(3), coeffs, orbit)
        np.testing.assert_allclose(np.asarray(out.velocity), [expect, 0, 0], rtol=1e-12, atol=1e-9)


# -- deformed, rotating satellite: brute-force reference ----------------------------------------


def _brute_force(sat, load, q, qd, w, v_c, kq, nseg=3000):
    """Torque, force and generalized forces by the midpoint rule on nseg segments per boom; the
    CoM and all velocities from finite displacements of the positions, Q_k = sum F . d rho/d q_k
    (virtual work of the frozen forces)."""
    bm = sat.booms
    n, L = bm.n_modes, float(bm.length)
    m0, m1, m2 = float(sat.hub.mass), float(bm.mass), float(bm.tip_mass)
    roots, axes, inplane = (np.asarray(x) for x in fs.boom_geometry(bm))
    s = (np.arange(nseg) + 0.5) / nseg
    ds = 1e-6
    pts = np.concatenate([s, s - ds, s + ds, [1.0]])
    phi = np.asarray(_shapes(bm.mode_shape, n, bm.mass_ratio, jnp.asarray(pts)))
    x2 = np.array([0.0, 1.0, 0.0])

    def positions(qv):
        qb = np.asarray(qv).reshape(2, 2, n)
        p = []
        for b in range(2):
            defl = np.outer(qb[b, 0] @ phi, inplane[b]) + np.outer(qb[b, 1] @ phi, x2)
            p.append(roots[b] + L * pts[:, None] * axes[b] + defl)
        p = np.stack(p)  # (2, 3 nseg + 1, 3)
        cm = (m1 * p[:, :nseg].mean(1).sum(0) + m2 * p[:, -1].sum(0)) / (m0 + 2 * (m1 + m2))
        return p, cm

    p, cm = positions(q)
    p_rate = positions(q + qd)[0] - p  # positions are linear in q
    cm_rate = positions(q + qd)[1] - cm
    body, tang = p[:, :nseg], (p[:, 2 * nseg : 3 * nseg] - p[:, nseg : 2 * nseg]) / (2 * ds * L)
    vel = v_c + np.cross(w, body - cm) + p_rate[:, :nseg] - cm_rate
    fb = (
        -kq
        * float(load.boom_diameter)
        * np.linalg.norm(np.cross(vel, tang), axis=-1)[..., None]
        * vel
        * L
        / nseg
    )
    tip = p[:, -1]
    vt = v_c + np.cross(w, tip - cm) + p_rate[:, -1] - cm_rate
    ft = -kq * np.pi * float(load.tip_diameter) ** 2 / 4 * np.linalg.norm(vt, axis=-1)[:, None] * vt
    hub = np.asarray(load.hub_offset)
    vh = v_c + np.cross(w, hub - cm) - cm_rate
    abc = np.asarray(load.hub_size)
    areas = np.array([abc[1] * abc[2], abc[0] * abc[2], abc[0] * abc[1]])
    centres = hub + np.diag(0.5 * abc * np.sign(vh))
    fh = -kq * (areas * np.abs(vh))[:, None] * vh[None, :]  # one row per lit face

    def work(qv):
        pp, c = positions(qv)
        return (
            np.sum(fb * (pp[:, :nseg] - c))
            + np.sum(ft * (pp[:, -1] - c))
            + np.sum(fh * (centres - c))
        )

    w0 = work(q)
    gen = np.array([work(q + np.eye(len(q))[k]) - w0 for k in range(len(q))])
    torque = (
        np.cross(body - cm, fb).sum((0, 1))
        + np.cross(tip - cm, ft).sum(0)
        + np.cross(centres - cm, fh).sum(0)
    )
    return torque, fb.sum((0, 1)) + ft.sum(0) + fh.sum(0), gen


def test_deformed_rotating_against_brute_force():
    rng = np.random.default_rng(7)
    sat = default_like(
        n_modes=2, hub_mass=20.0, inertia=[3.0, 3.0, 2.0], mount_angle=0.2, root_offset=[0.3, 0.4]
    )
    big_n = sat.n_coordinates
    orbit = fs.Orbit(semi_major_axis=R400, inclination=0.9)
    load = aero_load(sat, atmosphere=ATM400, hub_offset=[0.1, 0.05, -0.2], corotating=True)
    coeffs = fs.coefficients(sat)
    q = rng.normal(size=big_n) * 0.2  # 0.2 m of bending
    qd = rng.normal(size=big_n) * 30.0  # bending rates comparable to the flow speed
    w = rng.normal(size=3) * 5.0  # rad/s: rotation speeds w L ~ 100 m/s, so they show
    dcm = _random_dcm(rng)
    out = aero_forces(load, _state(sat, q, qd, w, nu=0.4), jnp.asarray(dcm), coeffs, orbit)
    torque, force, gen = _brute_force(
        sat, load, q, qd, w, np.asarray(out.velocity), _kq(load, orbit, 0.4)
    )
    # Midpoint rule on 3000 segments: relative error ~ 1e-7.
    np.testing.assert_allclose(np.asarray(out.force), force, rtol=1e-6)
    np.testing.assert_allclose(
        np.asarray(out.torque), torque, rtol=1e-6, atol=1e-6 * np.abs(torque).max()
    )
    np.testing.assert_allclose(
        np.asarray(out.generalized_force), gen, rtol=1e-6, atol=1e-6 * np.abs(gen).max()
    )


# -- generalized forces: the cantilever's static deflection -------------------------------------


@pytest.mark.parametrize(
    ("mode_shape", "n_modes", "rtol"),
    # Polynomials s^2..s^4 contain the exact static shapes (a quartic and a cubic); the beam
    # modes converge, the tip fastest (4 modes: 4e-8 at the tip, 4e-5 at mid-span).
    [("polynomial", 3, [1e-9, 1e-9]), ("clamped_free_tip", 4, [1e-4, 1e-6])],
)
def test_cantilever_static_deflection(mode_shape, n_modes, rtol):
    # A huge hub: the booms are clamped cantilevers and the recoil -F.a_k / M vanishes. Flow
    # along x1 bends boom 1 in its plane (t1 = x1), flow along x2 out of it.
    L, EJ, d, tip_d = 15.0, 5.0, 0.0127, 0.2
    sat = fs.Satellite(
        fs.Hub(1e12, [1e12, 1e12, 1e12]),
        fs.Booms(L, 0.3, 5.0, EJ, root_offset=[0.0, 0.5], n_modes=n_modes, mode_shape=mode_shape),
    )
    orbit = fs.Orbit(semi_major_axis=R400)
    load = aero_load(sat, atmosphere=ATM400, boom_diameter=d, tip_diameter=tip_d)
    coeffs = fs.coefficients(sat)
    vc = float(np.sqrt(orbit.mu / orbit.semi_major_axis))
    kq = _kq(load, orbit)
    w_load, p_tip = kq * d * vc**2, kq * np.pi * tip_d**2 / 4 * vc**2
    s = np.array([0.5, 1.0])
    # w s^2 (6 - 4 s + s^2) L^4 / 24 EJ + P s^2 (3 - s) L^3 / 6 EJ; at the tip w L^4/8EJ + P L^3/3EJ.
    exact = w_load * L**4 * s**2 * (6 - 4 * s + s**2) / (24 * EJ) + p_tip * L**3 * s**2 * (
        3 - s
    ) / (6 * EJ)
    phi = np.asarray(_shapes(mode_shape, n_modes, sat.booms.mass_ratio, jnp.asarray(s)))
    k_boom = np.asarray(coeffs.k)[:n_modes, :n_modes]
    rot_z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # body x2 = z1
    for dcm, plane in ((np.eye(3), 0), (rot_z, 1)):
        out = aero_forces(load, _state(sat), jnp.asarray(dcm), coeffs, orbit)
        gen = np.asarray(out.generalized_force)
        qs = np.linalg.solve(k_boom, gen[plane * n_modes : (plane + 1) * n_modes])
        assert np.all(np.abs(-(qs @ phi) / exact - 1.0) < np.asarray(rtol))
        assert abs(exact[1] - (w_load * L**4 / (8 * EJ) + p_tip * L**3 / (3 * EJ))) < 1e-14


# -- in the equations of motion -----------------------------------------------------------------


@pytest.mark.verify
def test_drag_in_equations_of_motion_and_gradient():
    # A hub box 0.3 m above the centre of mass: the drag gives a pitch torque tau2, balanced by the
    # gravity-gradient stiffness 3 n^2 (I1 - I3) at pitch psi = tau2 / (3 n^2 (I1 - I3)). Started
    # there, the satellite stays there (up to the small boom sag and the torque's variation);
    # without the torque, or with its sign reversed, it would librate by |psi| or 2 |psi|.
    sat = default_like(n_modes=1, log_decrement=0.5)
    orbit = fs.Orbit(semi_major_axis=R400)
    load = aero_load(sat, atmosphere=ATM400, hub_offset=[0.0, 0.0, 0.3])
    coeffs = fs.coefficients(sat)
    tau = aero_forces(load, _state(sat), jnp.eye(3), coeffs, orbit).torque
    theta = np.asarray(coeffs.theta0)
    psi = float(tau[1]) / (3 * float(orbit.mean_motion) ** 2 * (theta[0, 0] - theta[2, 2]))
    assert psi < -1e-3  # the drag tips the top (the hub side) backwards
    ts = jnp.linspace(0.0, 0.5 * float(orbit.period), 26)
    ic = fs.InitialConditions(angles=[psi, 0.0, 0.0])

    def pitch(cd):
        ld = eqx.tree_at(lambda m: m.drag_coefficient, load, jnp.asarray(cd, float))
        ys, _, _ = fs.solve(
            sat, orbit, ic, ts, loads=(ld,), rtol=1e-8, atol=1e-10, max_steps=20000,
            adjoint=diffrax.ForwardMode(),
        )  # fmt: skip
        return -jnp.arcsin(jax.vmap(fs.dcm_from_quat)(ys[:, :4])[:, 0, 2])  # C[0, 2] = -sin(psi)

    # One compilation serves the trajectory, its C_D-derivative (forward mode) and the finite
    # differences (the primal output of the same function).
    pitch_and_tangent = eqx.filter_jit(lambda cd: jax.jvp(pitch, (cd,), (jnp.ones(()),)))
    cd, eps = 2.2, 0.05
    p0, dp = (np.asarray(x) for x in pitch_and_tangent(jnp.asarray(cd)))
    assert np.all(np.isfinite(p0))
    assert np.max(np.abs(p0 - psi)) < 0.03 * abs(psi)
    fd = (
        np.asarray(pitch_and_tangent(jnp.asarray(cd + eps))[0])
        - np.asarray(pitch_and_tangent(jnp.asarray(cd - eps))[0])
    ) / (2 * eps)
    # The pitch is nearly linear in C_D, so the central difference's truncation error is
    # negligible; the solver's tolerance-level noise over 2 eps limits the agreement.
    np.testing.assert_allclose(dp, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())
    # Against rigid libration theory: raising C_D moves the equilibrium by psi / C_D, about which
    # the pitch librates at n sqrt(3 (I1 - I3) / I2): d psi / d C_D = psi / C_D (1 - cos w t).
    w_pitch = float(orbit.mean_motion) * np.sqrt(3 * (theta[0, 0] - theta[2, 2]) / theta[1, 1])
    theory = psi / cd * (1 - np.cos(w_pitch * np.asarray(ts)))
    np.testing.assert_allclose(dp, theory, atol=0.05 * abs(psi) / cd)


# -- configuration ------------------------------------------------------------------------------


def test_config_table():
    cfg = parse_config({})
    assert cfg.loads == ()
    cfg = parse_config(
        {"aero": {"drag_coefficient": 2.0, "corotating": True, "hub_size": [1, 1, 1]}}
    )
    (load,) = cfg.loads
    assert isinstance(load, AeroLoad) and load.corotating
    assert float(load.drag_coefficient) == 2.0
    assert float(load.atmosphere.reference_density) == 1.170e-14
    table = [[300e3, 2.4e-11], [500e3, 5.2e-13], [900e3, 5.0e-15]]
    cfg = parse_config({"aero": {"density_table": table}})
    assert isinstance(cfg.loads[0].atmosphere, TabulatedAtmosphere)
    assert "density_table" in cfg.to_toml()
    assert parse_config(tomllib.loads(cfg.to_toml())).raw["aero"] == cfg.raw["aero"]


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ({"drag_coefficient": -1.0}, "aero.drag_coefficient"),
        ({"scale_height": 0.0}, "aero.scale_height"),
        ({"hub_size": [1.0, 1.0]}, "aero.hub_size"),
        ({"tip_diameter": -0.1}, "aero.tip_diameter"),
        ({"corotating": 1}, "aero.corotating"),
        ({"density_table": [[400e3, 1e-12], [300e3, 1e-11]]}, "aero.density_table"),
        ({"density_table": [[400e3, 1e-12], [500e3, -1.0]]}, "aero.density_table"),
        ({"density_table": [[400e3, 1e-12]]}, "aero.density_table"),
        (
            {"density_table": [[4e5, 1e-12], [5e5, 1e-13]], "scale_height": 6e4},
            "aero.density_table",
        ),
        ({"drag": 2.2}, "aero.drag"),
    ],
)
def test_config_bad_input(table, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[")) as err:
        parse_config({"aero": table})
    assert "\n" not in str(err.value)
