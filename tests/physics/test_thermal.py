"""Solar thermal bending (flexsat._thermal, flexsat._sun): closed forms and independent models."""

import functools
import math
import tomllib
import types

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs
from flexsat._physics._dynamics import Params, State, join_state, split_state
from flexsat._physics._sun import annual_sun_direction, illumination
from flexsat._physics._thermal import STEFAN_BOLTZMANN, default_time_constant, thermal_bending
from flexsat.config import parse_config

R_E = fs.EARTH_RADIUS
A_ORBIT = 7178137.0


def _c_by_hand(alpha_t, alpha_s, flux, radius, k, h, eps, t_m):
    """The tube's steady curvature in full perpendicular sunlight, written out again."""
    return (
        alpha_t
        * alpha_s
        * flux
        * radius
        / (2 * (k * h + 4 * eps * 5.670374419e-8 * t_m**3 * radius**2))
    )


# ---------------------------------------------------------------------------------------------
# The tube model against a numerical solution of the wall's heat conduction


def test_tube_curvature_and_time_constant_vs_ring_conduction():
    # Finite-volume ring: rho c h T' = (k h / R^2) T_phiphi + a S max(cos phi, 0) - g (T - T_m),
    # g = 4 eps sigma T_m^3. Its bending curvature alpha_T int T y dA / I and the decay of that
    # curvature are computed from the discretised field, not from the first-harmonic formula.
    alpha_t, alpha_s, flux = 2.0e-5, 0.5, 1361.0
    radius, k, h, eps, t_m, rho, c = 0.01, 10.0, 1.0e-4, 0.8, 290.0, 2700.0, 900.0
    m = 360
    phi = (np.arange(m) + 0.5) * 2 * np.pi / m
    dphi = 2 * np.pi / m
    g = 4 * eps * STEFAN_BOLTZMANN * t_m**3
    lap = (np.roll(np.eye(m), 1, 0) + np.roll(np.eye(m), -1, 0) - 2 * np.eye(m)) / dphi**2
    op = k * h / radius**2 * lap - g * np.eye(m)
    src = alpha_s * flux * np.maximum(np.cos(phi), 0.0)
    temp = np.linalg.solve(-op, src)  # perturbation about T_m
    y = radius * np.cos(phi)  # towards the Sun
    inertia = np.pi * radius**3 * h

    def curvature(t_field):
        return alpha_t * np.sum(t_field * y * radius * h * dphi) / inertia

    load = thermal_bending(
        default_like(n_modes=1),
        absorptivity=alpha_s,
        solar_flux=flux,
        expansion_coefficient=alpha_t,
        conductivity=k,
        wall_thickness=h,
        tube_radius=radius,
        emissivity=eps,
        mean_temperature=t_m,
        density=rho,
        specific_heat=c,
    )
    # the radiation term is ~1/3 of the conduction one here, so both are exercised
    assert 0.2 < g * radius**2 / (k * h) < 0.5
    # discretisation error of the ring is O(dphi^2) ~ 1e-5
    assert float(load.curvature_coefficient()) == pytest.approx(curvature(temp), rel=1e-4)
    # The hot side (phi = 0, facing the Sun) is the longer one: the curvature is away from it.
    assert curvature(temp) > 0 and temp[0] > temp[m // 2]

    # Transient from isothermal: the curvature rises as 1 - exp(-t / tau).
    tau = float(load.time_constant)
    assert tau == pytest.approx(default_time_constant(h, radius, k, eps, t_m, rho, c))
    lam, vec = np.linalg.eigh(op / (rho * c * h))  # symmetric: T(t) = (I - e^{At}) T_ss
    for t in (0.3 * tau, tau, 2.5 * tau):
        t_field = temp - vec @ (np.exp(lam * t) * (vec.T @ temp))
        assert curvature(t_field) / curvature(temp) == pytest.approx(
            1 - math.exp(-t / tau), abs=2e-4
        )


# ---------------------------------------------------------------------------------------------
# Static deflection of a sunlit cantilever: kappa x^2 / 2


@functools.partial(jax.jit, static_argnums=(0,))
def _static_deflection(n, kappa, s):
    """w(s) of K q = Q on boom 1 in-plane, from the model's own modal stiffness and force."""
    sat = default_like(n_modes=n)
    ints = fs.modal_integrals(sat.booms.mode_shape, n, sat.booms.mass_ratio)
    stiffness = sat.booms.bending_stiffness / sat.booms.length**3 * ints.k_ab  # coeffs.k's block
    load = thermal_bending(sat)
    force = load.generalized_force(jnp.stack([kappa, 0.0, 0.0, 0.0]), fs.coefficients(sat))
    q = jnp.linalg.solve(stiffness, force[:n])
    return q @ fs.mode_functions(sat.booms.mode_shape, n, sat.booms.mass_ratio, s)[0], force[n:]


def test_static_cantilever_shape_converges_to_closed_form():
    kappa, length = 2.0e-3, 15.0
    s = np.linspace(0.0, 1.0, 41)
    exact = kappa * (length * s) ** 2 / 2
    tip, shape_err = [], []
    for n in (1, 2, 4):
        w, others = (np.asarray(a) for a in _static_deflection(n, kappa, jnp.asarray(s)))
        assert np.all(others == 0.0)  # only boom 1 in-plane is loaded
        tip.append(abs(w[-1] / exact[-1] - 1))
        shape_err.append(np.max(np.abs(w - exact)) / exact[-1])
    # The Ritz solution converges monotonically to kappa x^2 / 2 (the polynomial shapes, which
    # contain s^2, give it exactly: see the next test). Measured for the default tip-mass modes:
    # tip 1.1e-3, 1.3e-4, 1.5e-5; shape 7.3e-2, 1.4e-2, 3.2e-3 of the tip deflection.
    assert np.all(np.diff(tip) < 0) and np.all(np.diff(shape_err) < 0)
    assert tip[-1] < 5e-5 and shape_err[-1] < 5e-3


def test_static_thermal_bow_balances_the_full_equations_of_motion():
    # Polynomial modes phi = s^2, s^3: the exact static shape w = kappa x^2 / 2 is q = (kappa L^2 / 2,
    # 0). Put both booms in it, with the curvatures at their steady values, on an orbit with
    # negligible gravity: every acceleration of the full vector field must vanish, while without
    # the thermal load the same deflection springs back. Tips must sit away from the Sun.
    sat = default_like(n_modes=2, mode_shape="polynomial", mount_angle=0.3)
    orbit = fs.Orbit(mu=1.0, semi_major_axis=A_ORBIT)  # ~no gravity gradient, ~no frame rotation
    coeffs = fs.coefficients(sat)
    sun_body = np.array([0.6, 0.48, 0.64])  # attitude = orbital frame at nu = 0, i = 0:
    sun_eci = np.array([sun_body[2], sun_body[0], sun_body[1]])  # (z3, z1, z2) = ECI (x, y, z)
    load = thermal_bending(sat, sun_direction=list(sun_eci))
    quat = jnp.array([1.0, 0.0, 0.0, 0.0])
    big_n = coeffs.n_coordinates
    state0 = State(quat, jnp.zeros(3), jnp.zeros(big_n), jnp.zeros(big_n), jnp.array(0.0), None)
    kappa = load.steady_curvature(0.0, state0, jnp.eye(3), coeffs, orbit)

    c = _c_by_hand(17e-6, 0.3, 1361.0, 6.35e-3, 105.0, 6e-5, 0.05, 300.0)
    length = 15.0
    for b in range(2):
        # curvature vector -C (s - (s.e) e): away from the Sun, of size C sin(beta)
        e = np.asarray(coeffs.axes[b])
        s_perp = sun_body - (sun_body @ e) * e
        vec = kappa[2 * b] * np.asarray(coeffs.inplane[b]) + kappa[2 * b + 1] * np.array([0, 1, 0])
        np.testing.assert_allclose(vec, -c * s_perp, rtol=1e-12, atol=1e-15)
    q = np.zeros(big_n)
    q[0::2] = np.asarray(kappa) * length**2 / 2  # coordinate of s^2 of each boom and plane
    y = join_state(
        State(quat, jnp.zeros(3), jnp.asarray(q), jnp.zeros(big_n), jnp.array(0.0), kappa)
    )

    def accelerations(loads):
        params = Params(coeffs, orbit, fs.NoTorque(), loads)
        yy = y if loads else y[: 8 + 2 * big_n]
        ydot = split_state(jax.jit(fs.vector_field)(0.0, yy, params), big_n)
        return np.concatenate([ydot.omega, ydot.qdot])

    with_load = accelerations((load,))
    without = accelerations(())
    assert np.max(np.abs(without)) > 1e-4  # the bow is far from the unloaded equilibrium
    assert np.max(np.abs(with_load)) < 1e-10 * np.max(np.abs(without))
    # Tip displacement: transverse part -C L^2 / 2 s_perp (the foreshortening is along the boom)
    tips = np.asarray(fs.tip_positions(coeffs, jnp.asarray(q)))
    for b in range(2):
        e = np.asarray(coeffs.axes[b])
        d = tips[b] - np.asarray(coeffs.roots[b] + length * coeffs.axes[b])
        s_perp = sun_body - (sun_body @ e) * e
        np.testing.assert_allclose(d - (d @ e) * e, -c * length**2 / 2 * s_perp, rtol=1e-10)


# ---------------------------------------------------------------------------------------------
# Incidence, shadow and ephemeris


def test_curvature_follows_sine_of_incidence(getkey):
    sat = default_like(n_modes=1, mount_angle=0.4)
    coeffs = fs.coefficients(sat)
    orbit = fs.Orbit(true_anomaly=0.0)
    load0 = thermal_bending(sat)
    c = float(load0.curvature_coefficient())
    big_n = coeffs.n_coordinates
    dirs = jax.random.normal(getkey(), (20, 3))
    st = State(jnp.array([1.0, 0, 0, 0]), jnp.zeros(3), jnp.zeros(big_n), jnp.zeros(big_n), 0.3)
    r, _, z = (np.asarray(a) for a in orbit.frame(0.3))
    steady = jax.jit(lambda ld: ld.steady_curvature(0.0, st, jnp.eye(3), coeffs, orbit))
    n_dark = n_used = 0
    for s_eci in np.asarray(dirs):
        load = eqx.tree_at(lambda ld: ld.sun_direction, load0, jnp.asarray(s_eci))
        s_hat = s_eci / np.linalg.norm(s_eci)
        rho = np.sqrt(r @ r - (r @ s_hat) ** 2)
        if min(abs(r @ s_hat), abs(rho - R_E)) < 40 * float(load.shadow_width):
            continue  # compare with the exact cylinder only away from its smoothed wall
        n_used += 1
        lit = 0.0 if (r @ s_hat < 0 and rho < R_E) else 1.0
        n_dark += lit == 0.0
        kappa = np.asarray(steady(load))
        s_body = np.asarray(z).T @ s_hat
        for b in range(2):
            beta = math.acos(np.clip(s_body @ np.asarray(coeffs.axes[b]), -1, 1))
            assert np.hypot(kappa[2 * b], kappa[2 * b + 1]) == pytest.approx(
                lit * c * math.sin(beta), rel=1e-9, abs=1e-12
            )
    assert 0 < n_dark < n_used and n_used >= 15  # both cases were seen


def test_shadow_cylinder_and_eclipse_fraction():
    sun = jnp.array([1.0, 0.0, 0.0])
    w = 7000.0
    # deep inside / outside the cylinder
    assert float(illumination(jnp.array([-A_ORBIT, 0.0, 0.0]), sun, w)) < 1e-12
    assert float(illumination(jnp.array([A_ORBIT, 0.0, 0.0]), sun, w)) == 1.0
    assert float(illumination(jnp.array([0.0, A_ORBIT, 0.0]), sun, w)) == pytest.approx(
        1.0, abs=1e-12
    )
    # on the cylinder's wall, behind the Earth: half lit
    edge = jnp.array([-3.0e6, 0.0, R_E])
    assert float(illumination(edge, sun, w)) == pytest.approx(0.5, abs=1e-6)
    # Circular orbit with the Sun in its plane: eclipse fraction asin(R_E / a) / pi.
    orbit = fs.Orbit(semi_major_axis=A_ORBIT, inclination=0.7, raan=0.4)
    nu = jnp.linspace(0.0, 2 * np.pi, 200001)[:-1]
    normal = orbit.perifocal_to_inertial()[:, 2]
    s_in_plane = jnp.cross(normal, jnp.array([0.3, -1.0, 0.2]))
    s_in_plane = s_in_plane / jnp.linalg.norm(s_in_plane)
    r = jax.vmap(lambda v: orbit.frame(v)[0])(nu)
    lit = jax.vmap(lambda x: illumination(x, s_in_plane, w))(r)
    # the smooth edge is antisymmetric about the wall to O((w / a)^2); the grid step is 3e-5 rad
    assert float(1 - lit.mean()) == pytest.approx(math.asin(R_E / A_ORBIT) / math.pi, abs=1e-4)


def test_annual_ephemeris_equinoxes_and_solstices():
    # 2000: March equinox 20 Mar 07:35 UT, June solstice 21 Jun 01:48, September equinox
    # 22 Sep 17:28, December solstice 21 Dec 13:37 (day of year from 1 January 0h).
    almanac = {"mar": 79.32, "jun": 172.08, "sep": 265.73, "dec": 355.57}
    days = np.linspace(0.0, 366.0, 366 * 24 + 1)
    s = np.asarray(jax.vmap(lambda d: annual_sun_direction(d, 0.0))(jnp.asarray(days)))
    decl = np.degrees(np.arcsin(s[:, 2]))
    assert decl.max() == pytest.approx(23.44, abs=1e-3)
    # the mean Sun (no equation of the centre) is within 2.5 days of the true one
    assert abs(days[np.argmax(decl)] - almanac["jun"]) < 2.5
    assert abs(days[np.argmin(decl)] - almanac["dec"]) < 2.5
    up = np.nonzero((decl[:-1] < 0) & (decl[1:] >= 0))[0]
    down = np.nonzero((decl[:-1] > 0) & (decl[1:] <= 0))[0]
    assert abs(days[up[0]] - almanac["mar"]) < 2.5 and abs(days[down[0]] - almanac["sep"]) < 2.5
    # the run time advances it: t = 10 days from day 100 is day 110
    np.testing.assert_allclose(
        annual_sun_direction(100.0, 10 * 86400.0), annual_sun_direction(110.0, 0.0), atol=1e-14
    )


# ---------------------------------------------------------------------------------------------
# Lag: first-order response into and out of eclipse against its closed form


def test_lag_through_eclipse_matches_closed_form():
    # Attitude held at the orbital frame (C = I), equatorial circular orbit, Sun along +x ECI.
    # Boom 1 in-plane steady curvature is C sin(nu) in sunlight and 0 in shadow,
    # nu in (pi - b, pi + b), b = asin(R_E / a). tau kappa' = kappa* - kappa from kappa(0) = 0.
    sat = default_like(n_modes=1)
    coeffs = fs.coefficients(sat)
    nu0 = np.pi / 2
    orbit = fs.Orbit(semi_major_axis=A_ORBIT, true_anomaly=nu0)
    tau = 300.0
    load = thermal_bending(sat, time_constant=tau, shadow_width=1.0)
    c = float(load.curvature_coefficient())
    n = float(orbit.mean_motion)
    big_n = coeffs.n_coordinates

    def rhs(t, kappa, args):
        st = State(
            jnp.array([1.0, 0, 0, 0]),
            n * jnp.array([0.0, 1.0, 0.0]),
            jnp.zeros(big_n),
            jnp.zeros(big_n),
            nu0 + n * t,
            kappa,
        )
        return load(t, st, kappa, jnp.eye(3), coeffs, orbit)[2]

    b = math.asin(R_E / A_ORBIT)
    t_in, t_out = (np.pi - b - nu0) / n, (np.pi + b - nu0) / n
    ts = np.linspace(0.0, (1.5 * np.pi + 0.6 - nu0) / n, 400)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rhs),
        diffrax.Tsit5(),
        0.0,
        ts[-1],
        1.0,
        jnp.zeros(4),
        saveat=diffrax.SaveAt(ts=jnp.asarray(ts)),
        stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-14, jump_ts=[t_in, t_out]),
        max_steps=100000,
    )
    kap = np.asarray(sol.ys)

    wt = n * tau

    def forced(t):  # particular solution of tau k' + k = C sin(nu0 + n t)
        th = nu0 + n * t
        return c / (1 + wt**2) * (np.sin(th) - wt * np.cos(th))

    k_in = forced(t_in) + (0 - forced(0)) * math.exp(-t_in / tau)
    k_out = k_in * math.exp(-(t_out - t_in) / tau)
    expected = np.where(
        ts < t_in,
        forced(ts) - forced(0) * np.exp(-ts / tau),
        np.where(
            ts < t_out,
            k_in * np.exp(-(ts - t_in) / tau),
            forced(ts) + (k_out - forced(t_out)) * np.exp(-(ts - t_out) / tau),
        ),
    )
    # smoothing of the shadow edge over 1 m (~1e-4 s) and the solver: 1e-7 of C
    np.testing.assert_allclose(kap[:, 0], expected, atol=1e-7 * c)
    np.testing.assert_allclose(kap[:, 2], -expected, atol=1e-7 * c)
    np.testing.assert_allclose(kap[:, [1, 3]], 0.0, atol=1e-12 * c)
    assert 0.5 * c < k_in and k_out < 0.2 * k_in  # a real step in and a real decay


# ---------------------------------------------------------------------------------------------
# Differentiability through the simulation


@pytest.mark.verify
def test_thermally_driven_libration_and_gradient_vs_finite_differences():
    # Demonstration case and differentiability in one compiled function: swept booms (g = 0.3)
    # make the thermal bow asymmetric about the orbit normal, so the heating drives pitch;
    # the equatorial orbit with the Sun at +x passes through the shadow at nu in (2.05, 4.24).
    sat = default_like(n_modes=1, mount_angle=0.3, log_decrement=0.1)
    orbit = fs.Orbit(semi_major_axis=A_ORBIT, true_anomaly=1.6)
    ic = fs.InitialConditions(angles=[0.0, 0.0, 0.0])
    ts = jnp.linspace(0.0, 4000.0, 41)  # into the shadow at ~430 s, out at ~2540 s

    @jax.jit
    def run(x):
        load = thermal_bending(sat, absorptivity=x[0], time_constant=x[1], shadow_width=2e4)
        ys, _, _ = fs.solve(
            sat,
            orbit,
            ic,
            ts,
            loads=(load,),
            rtol=1e-10,
            atol=1e-12,
            solver="tsit5",
            adjoint=diffrax.ForwardMode(),
        )
        pitch = 2 * jnp.arcsin(ys[:, 2])  # about x2 (= orbit normal in the nominal attitude)
        return pitch, ys[:, 7]  # and boom 1's in-plane coordinate (m)

    x0 = jnp.array([0.3, 30.0])
    pitch0, _ = run(jnp.array([0.0, 30.0]))  # no absorbed flux: the swept booms' own drift
    pitch = np.asarray(run(x0)[0])
    assert np.max(np.abs(pitch)) > 30 * np.max(np.abs(np.asarray(pitch0)))
    assert np.max(np.abs(pitch)) > 1e-3  # rad: a libration of the order of 0.1 deg

    def final(x):
        p, q = run(x)
        return jnp.stack([q[-1], p[-1]])

    for direction in (jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0])):
        _, jvp = jax.jvp(final, (x0,), (direction,))
        h = 1e-4 * float(jnp.abs(x0 @ direction))
        fd = (final(x0 + h * direction) - final(x0 - h * direction)) / (2 * h)
        assert np.all(np.abs(np.asarray(jvp)) > 0)
        # central differences at h / x = 1e-4 with rtol 1e-10 solves: ~1e-6 relative
        np.testing.assert_allclose(np.asarray(jvp), np.asarray(fd), rtol=1e-5)


# ---------------------------------------------------------------------------------------------
# Configuration


def test_config_table_builds_the_load_and_is_off_by_default():
    assert parse_config({}).loads == ()
    cfg = parse_config(tomllib.loads("[thermal]\nabsorptivity = 0.2\ntime_constant = 5.0\n"))
    (load,) = cfg.loads
    assert float(load.absorptivity) == 0.2 and float(load.time_constant) == 5.0
    assert "thermal" in cfg.raw and tomllib.loads(cfg.to_toml())["thermal"]["absorptivity"] == 0.2
    annual = parse_config({"thermal": {"sun_model": "annual", "day_of_year": 172.0}}).loads[0]
    assert annual.sun_model == "annual"


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ({"absorptivity": 1.5}, "thermal.absorptivity"),
        ({"conductivity": 0.0}, "thermal.conductivity"),
        ({"time_constant": -1.0}, "thermal.time_constant"),
        ({"wall_thickness": 0.1}, "thermal.wall_thickness"),
        ({"shadow_width": 0.0}, "thermal.shadow_width"),
        ({"sun_direction": [0.0, 0.0, 0.0]}, "thermal.sun_direction"),
        ({"sun_direction": [1.0, 0.0]}, "thermal.sun_direction"),
        ({"sun_model": "fixed"}, "thermal.sun_model"),
        ({"sun_model": "annual", "day_of_year": 400.0}, "thermal.day_of_year"),
        ({"day_of_year": 10.0}, "thermal.day_of_year"),
        ({"density": -1.0}, "thermal.density"),
        ({"colour": 1.0}, "thermal.colour"),
    ],
)
def test_bad_input_names_the_field(table, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")) as err:
        parse_config({"thermal": table})
    assert "\n" not in str(err.value)


def test_thermal_curvature_named_in_results_dataset():
    # The NetCDF layout names the thermal columns of Trajectory.aux (checked on a stand-in
    # trajectory: a simulation would cost another compilation).
    from flexsat._interface._io import _aux_variables

    cfg = parse_config(tomllib.loads("[booms]\nmodes = 1\n[thermal]\ntime_constant = 10.0\n"))
    aux = np.arange(12.0).reshape(3, 4)
    out = _aux_variables(types.SimpleNamespace(aux=aux), cfg.to_toml())
    dims, values, attrs = out["thermal_curvature"]
    assert dims == ("time", "boom", "bending_plane") and attrs["units"] == "1/m"
    assert values[1, 1, 0] == aux[1, 2]  # boom 2 in-plane
    assert _aux_variables(types.SimpleNamespace(aux=aux[:, :3]), cfg.to_toml()) == {}
    assert _aux_variables(types.SimpleNamespace(aux=aux), parse_config({}).to_toml()) == {}
