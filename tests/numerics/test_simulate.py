"""Time integration: conservation laws, dissipation, the rigid pitch libration, gradients of a
trajectory loss against finite differences, failure reporting, solver agreement."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs


def _sat(n=1, EJ=5.0, tip_mass=2.0, log_decrement=0.0, mount_angle=0.3, L=10.0):
    # Boom frequency ~ lam^2 sqrt(EJ / (m1 L^3)): with these defaults ~0.1 rad/s, ~100 orbital
    # rates: flexible enough to couple, cheap enough to integrate for a few orbits.
    return fs.Satellite(
        fs.Hub(20.0, [8.0, 10.0, 6.0]),
        fs.Booms(
            length=L,
            mass=0.5,
            tip_mass=tip_mass,
            bending_stiffness=EJ,
            mount_angle=mount_angle,
            root_offset=[0.1, 0.4],
            log_decrement=log_decrement,
            n_modes=n,
        ),
    )


def _ic(n=1, pitch=0.1, orientation="along_track", q_amp=0.02):
    q = q_amp * np.cos(np.arange(4 * n) + 0.3)
    return fs.InitialConditions(
        angles=[pitch, 0.05, -0.04], rates=[1e-4, -2e-4, 5e-5], q=q, orientation=orientation
    )


@pytest.mark.verify
def test_jacobi_integral_conserved_five_orbits():
    traj = fs.simulate(
        _sat(), fs.Orbit(), _ic(), orbits=5.0, saves=201, rtol=1e-12, atol=1e-14, solver="dopri8"
    )
    h = traj.jacobi
    # The model's equations are the exact Lagrange equations of its energies, so h is a first
    # integral; what remains is the integrator's error at rtol 1e-12 over ~1e4 steps (Dopri8:
    # the explicit reference for tolerances this tight).
    assert np.all(np.isfinite(h))
    assert np.max(np.abs(h - h[0])) < 1e-9 * abs(h[0])
    # A unit quaternion stays unit: the kinematics preserve |q| and the error does not drift.
    assert np.max(np.abs(np.linalg.norm(traj.quaternion, axis=1) - 1)) < 1e-10
    assert np.max(np.abs(traj.pitch)) > 0.05  # the run did librate


@pytest.mark.verify
def test_jacobi_integral_at_the_default_settings():
    """Undamped booms, the default satellite and attitude, default solver settings (the
    exponential integrator at rtol 1e-8): the Jacobi integral drifts less than 1e-8 of itself
    over five orbits."""
    from flexsat.config import load_config

    cfg = load_config(None)
    b = cfg.satellite.booms
    booms = fs.Booms(
        length=b.length,
        mass=b.mass,
        tip_mass=b.tip_mass,
        bending_stiffness=b.bending_stiffness,
        root_offset=b.root_offset,
        log_decrement=0.0,
        n_modes=b.n_modes,
    )
    sat = fs.Satellite(cfg.satellite.hub, booms)
    traj = fs.simulate(sat, cfg.orbit, cfg.initial, orbits=5.0, saves=501)
    assert traj.solver == "exprk4" and traj.rtol == 1e-8
    h = traj.jacobi
    assert np.max(np.abs(h - h[0])) < 1e-8 * abs(h[0])
    # Not trivially: the booms and the attitude moved.
    assert np.max(np.abs(traj.modal_q)) > 1e-5 and np.max(np.abs(traj.pitch)) > 0.05


@pytest.mark.verify
def test_jacobi_integral_radial_orientation():
    traj = fs.simulate(
        _sat(),
        fs.Orbit(),
        _ic(orientation="radial", pitch=0.02),
        orbits=0.3,
        saves=31,
        rtol=1e-12,
        atol=1e-14,
    )
    assert np.max(np.abs(traj.jacobi - traj.jacobi[0])) < 1e-9 * abs(traj.jacobi[0])
    # The nominal radial DCM at the start: x1 = z3, x2 = z2, x3 = -z1 (at zero angles).
    np.testing.assert_allclose(traj.pitch[0], 0.02, atol=1e-12)


def test_jacobi_integral_decays_with_damping():
    sat = _sat(log_decrement=0.3)
    traj = fs.simulate(
        sat, fs.Orbit(), _ic(q_amp=0.05), orbits=0.5, saves=3201, rtol=1e-11, atol=1e-13
    )
    h = traj.jacobi
    # dh/dt = -q'.D q' <= 0 (D positive semi-definite): non-increasing at every save...
    assert np.all(np.diff(h) <= 1e-12 * abs(h[0]))
    assert h[-1] < h[0] - 1e-3 * abs(h[0] - h[-1]) - 1e-12 * abs(h[0])
    # ... and by exactly the dissipated power: h(t) - h(0) = -int q'.D q' dt. Trapezoid rule on
    # 3201 saves, ~50 per period of the fastest (hub-recoil) mode: quadrature error ~2e-4.
    d = np.asarray(fs.coefficients(sat).d)
    power = np.einsum("ti,ij,tj->t", traj.modal_qdot, d, traj.modal_qdot)
    dissipated = (
        np.trapezoid(power, traj.time) if hasattr(np, "trapezoid") else np.trapz(power, traj.time)
    )
    assert dissipated > 0
    assert abs((h[0] - h[-1]) / dissipated - 1) < 1e-3


def test_pitch_libration_of_stiff_satellite_matches_rigid_frequency():
    # Stiff booms (omega_boom ~ 80 n) and a small pitch: the rigid pitch frequency
    # n sqrt(3 (I1 - I3) / I2) with the total inertia about the centre of mass.
    sat = fs.Satellite(
        fs.Hub(20.0, [8.0, 10.0, 6.0]),
        fs.Booms(
            length=10.0,
            mass=0.5,
            tip_mass=2.0,
            bending_stiffness=5.0,
            root_offset=[0.0, 0.4],
            n_modes=1,
        ),
    )
    orbit = fs.Orbit()
    ic = fs.InitialConditions(angles=[0.01, 0.0, 0.0])
    traj = fs.simulate(sat, orbit, ic, orbits=2.0, saves=4001, rtol=1e-10, atol=1e-12)
    b = 0.5 * (0.16 + 0.4 * 10 + 100 / 3) + 2.0 * 10.4**2
    i1, i2, i3 = 8 + 2 * b, 10 + 2 * b, 6.0
    expected = float(orbit.mean_motion) * np.sqrt(3 * (i1 - i3) / i2)
    # Period from the upward zero crossings of pitch (linear interpolation between saves).
    p, t = traj.pitch, traj.time
    idx = np.where((p[:-1] < 0) & (p[1:] >= 0))[0]
    tc = t[idx] - p[idx] * (t[idx + 1] - t[idx]) / (p[idx + 1] - p[idx])
    period = np.mean(np.diff(tc))
    # Flexibility lowers the frequency by ~ (I_tip / I) (omega_p / omega_boom)^2 ~ 1e-4;
    # the zero-crossing estimate over 3 cycles is good to ~1e-5.
    assert abs(2 * np.pi / period / expected - 1) < 1e-3


# --- gradients through the solver --------------------------------------------------------------
# The reverse-mode gradient through a whole adaptive solve of the default (exponential) solver,
# for parameters of each part of the model: the satellite (EJ, which also enters the solver's
# linear part, tip mass, damping), the orbit and the attitude; against an independent Dopri8
# reference with the booms excited: tests/numerics/test_settings.py. The studies' objectives
# (design, fit) are checked as reductions of a fixed run (tests/studies/test_design.py,
# test_fit.py); the fixed-step gradient is tests/numerics/test_entry_properties.py's.

HALF_ORBIT = float(fs.Orbit().period) / 2
TS = np.linspace(0.0, HALF_ORBIT, 41)


def _loss(params):
    sat = fs.Satellite(
        fs.Hub(20.0, [8.0, 10.0, 6.0]),
        fs.Booms(
            length=10.0,
            mass=0.5,
            tip_mass=params["tip_mass"],
            bending_stiffness=params["EJ"],
            mount_angle=0.3,
            root_offset=[0.1, 0.4],
            log_decrement=params["log_decrement"],
            n_modes=1,
        ),
    )
    orbit = fs.Orbit(eccentricity=params["eccentricity"])
    ic = fs.InitialConditions(angles=jnp.stack([params["pitch"], 0.02, 0.0]))
    ys, _, _ = fs.solve(sat, orbit, ic, TS, rtol=1e-12, atol=1e-14)

    def pitch(y):
        return fs.angles_from_dcm(fs.dcm_from_quat(y[:4]))[0]

    return jnp.mean(jax.vmap(pitch)(ys) ** 2)


BASE = {"log_decrement": 0.2, "EJ": 2.0, "tip_mass": 2.0, "eccentricity": 0.05, "pitch": 0.1}


def _base():
    return {k: jnp.asarray(v) for k, v in BASE.items()}


@functools.cache
def _grad_and_loss():
    base = _base()
    grad = jax.jit(jax.grad(_loss))(base)
    return {k: float(v) for k, v in grad.items()}, jax.jit(_loss)


@pytest.mark.verify
@pytest.mark.parametrize("name", list(BASE))
def test_trajectory_gradient_vs_finite_difference(name):
    grad, loss = _grad_and_loss()
    # Relative step 1e-4 (eccentricity: absolute 1e-5): truncation ~ h^2 ~ 1e-8..1e-6, noise at
    # rtol 1e-12 divided by h ~ 1e-8, both well under the tolerances below. The damping's effect on
    # pitch is ~1e-6 of the loss, so its difference needs a large step to rise above the solver
    # noise: a fourth-order five-point stencil with h = 5% (truncation ~ h^4 ~ 1e-5 relative at
    # most; the loss is smooth on the scale of the decrement itself). Even so the solver noise
    # (~1e-14 of the loss at rtol 1e-12, over h) limits that difference to ~1e-5 relative.
    h = {"eccentricity": 1e-5, "log_decrement": 0.05 * BASE[name]}.get(name, 1e-4 * BASE[name])

    def at(v):
        p = {k: jnp.asarray(x) for k, x in BASE.items()}
        p[name] = jnp.asarray(v)
        return float(loss(p))

    x0 = BASE[name]
    if name == "log_decrement":
        fd = (-at(x0 + 2 * h) + 8 * at(x0 + h) - 8 * at(x0 - h) + at(x0 - 2 * h)) / (12 * h)
    else:
        fd = (at(x0 + h) - at(x0 - h)) / (2 * h)
    # The loss depends on every parameter, well above the solver's noise (~1e-14 of the loss):
    # |d ln L / d ln p| measured 1.1e-6 (log_decrement, the weakest), 4.9e-4 (EJ), 0.044
    # (tip_mass), 0.15 (eccentricity), 2.1 (pitch).
    assert abs(x0 * fd) > 5e-7 * float(loss(_base()))
    # A few times the measured |grad - fd| / |fd|: 1.2e-5 (log_decrement), 1.5e-6 (EJ), 5e-8
    # (tip_mass), 1.4e-7 (eccentricity), 1.3e-8 (pitch).
    tol = {"log_decrement": 5e-5, "EJ": 1e-5}.get(name, 1e-6)
    assert abs(grad[name] - fd) < tol * abs(fd)


# --- failure reporting and solvers -------------------------------------------------------------


def test_integration_failure_raises():
    with pytest.raises(fs.IntegrationError, match="max_steps") as info:
        fs.simulate(_sat(), fs.Orbit(), _ic(), orbits=0.2, saves=11, max_steps=3)
    msg = str(info.value)
    assert "t = " in msg and "of" in msg


@pytest.mark.verify
def test_kvaerno5_agrees_with_dopri8():
    sat, orbit, ic = _sat(), fs.Orbit(), _ic()
    duration = 300.0  # a few boom periods
    a = fs.simulate(
        sat, orbit, ic, duration_s=duration, saves=11, rtol=1e-10, atol=1e-12, solver="dopri8"
    )
    b = fs.simulate(
        sat, orbit, ic, duration_s=duration, saves=11, rtol=1e-8, atol=1e-10, solver="kvaerno5"
    )
    # The implicit solver at rtol 1e-8: global error ~ 1e2 rtol over the run, so 1e-5 of scale.
    for x, y in [(a.quaternion, b.quaternion), (a.omega, b.omega), (a.modal_q, b.modal_q)]:
        assert np.max(np.abs(x - y)) < 1e-5 * np.max(np.abs(x))


def test_runs_of_other_lengths_reuse_the_compiled_segments():
    # simulate integrates in segments of at most SEGMENT_STEPS steps: a run of another length,
    # and the segments after the first, must call the programs already compiled (the run length
    # is traced, not static; the first segment's state has the later ones' types).
    from flexsat import config
    from flexsat._numerics import _segments as _simulate

    cfg = config.load_config(None)
    fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=0.5, saves=11)
    sizes = (
        _simulate._segment._cached._cache_size(),
        _simulate._start_segments._cached._cache_size(),
    )
    traj = fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=3, saves=11)
    assert traj.num_steps > _simulate.SEGMENT_STEPS  # two segments at least
    assert (
        _simulate._segment._cached._cache_size(),
        _simulate._start_segments._cached._cache_size(),
    ) == sizes


def test_segmented_simulate_takes_the_steps_of_one_solve():
    # simulate integrates in segments of at most SEGMENT_STEPS steps (host work in between);
    # the segments must continue the one integration exactly: the same steps, bit for bit, as
    # one diffrax solve over the whole run.
    from flexsat import config
    from flexsat._numerics import _segments as _simulate

    cfg = config.load_config(None)
    traj = fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=6, saves=31)
    assert traj.num_steps > 2 * _simulate.SEGMENT_STEPS  # three segments at least
    ys, _, steps = fs.solve(cfg.satellite, cfg.orbit, cfg.initial, traj.time)
    assert int(steps) == traj.num_steps
    big_n = 4 * cfg.satellite.booms.n_modes
    ys = np.asarray(ys)
    np.testing.assert_array_equal(traj.quaternion, ys[:, 0:4])
    np.testing.assert_array_equal(traj.modal_q, ys[:, 7 : 7 + big_n])
    np.testing.assert_array_equal(traj.modal_qdot, ys[:, 7 + big_n : 7 + 2 * big_n])


@pytest.mark.verify
def test_long_runs_save_through_a_window_with_the_values_of_one_solve(monkeypatch):
    """A run of more saves than ``SAVE_WINDOW`` gives each segment a window of the saves from
    the first not yet made (buffers of the window's size, whatever the run's length); a segment
    whose steps pass its window's end runs again in a larger one. The saves are, bit for bit,
    those of one solve over the whole run, in every state component."""
    from flexsat import config
    from flexsat._numerics import _segments

    monkeypatch.setattr(_segments, "SEGMENT_STEPS", 50)  # about 23 saves a segment
    monkeypatch.setattr(_segments, "SAVE_WINDOW", 12)
    windows = []
    segment = _segments._segment

    def spy(params, linear, minors0, ts, *args):
        windows.append(ts.shape[0])
        return segment(params, linear, minors0, ts, *args)

    monkeypatch.setattr(_segments, "_segment", spy)
    cfg = config.load_config(None)
    traj = fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=3, saves=501)
    assert windows[0] == 12 and 12 < max(windows) < 501  # a window, grown once it overflowed
    assert len(windows) > traj.num_steps // 50  # a segment ran again in the larger window
    ys, _, steps = fs.solve(cfg.satellite, cfg.orbit, cfg.initial, traj.time)
    assert int(steps) == traj.num_steps
    ys = np.asarray(ys)
    big_n = 4 * cfg.satellite.booms.n_modes
    np.testing.assert_array_equal(traj.quaternion, ys[:, 0:4])
    np.testing.assert_array_equal(traj.omega, ys[:, 4:7])
    np.testing.assert_array_equal(traj.modal_q, ys[:, 7 : 7 + big_n])
    np.testing.assert_array_equal(traj.modal_qdot, ys[:, 7 + big_n : 7 + 2 * big_n])
    np.testing.assert_array_equal(traj.true_anomaly, ys[:, 7 + 2 * big_n])


@pytest.mark.verify
def test_long_runs_derive_their_outputs_a_batch_at_a_time_with_the_same_values(monkeypatch):
    """The observables and the Jacobi integral of a long run are computed a batch of saves at a
    time (bounded memory); batched (7 saves a batch, the last one padded) they equal the outputs
    of one program over every save, to rounding (1e-14), in angles, tips and energy."""
    from flexsat._numerics import _simulate

    args = (_sat(), fs.Orbit(), _ic())
    whole = fs.simulate(*args, duration_s=200.0, saves=30)
    monkeypatch.setattr(_simulate, "DERIVED_BATCH", 7)
    batched = fs.simulate(*args, duration_s=200.0, saves=30)
    assert len(batched.time) == 30
    for name in ("dcm", "pitch", "yaw", "roll", "tip_position", "tip_deflection", "jacobi"):
        np.testing.assert_allclose(getattr(batched, name), getattr(whole, name), rtol=1e-14,
                                   atol=1e-15, err_msg=name)
