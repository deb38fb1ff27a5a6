"""The one solver-settings object: its checks, its use by every entry point, and one compilation
for equal settings."""

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"rtol": 0.0}, ["simulation.rtol", "> 0"]),
        ({"rtol": 1.0}, ["simulation.rtol", "< 1"]),
        ({"atol": -1.0}, ["simulation.atol", "> 0"]),
        ({"solver": "euler"}, ["simulation.solver", "dopri8"]),
        ({"max_steps": 0}, ["simulation.max_steps", ">= 1"]),
        ({"max_steps": 2.5}, ["simulation.max_steps", "integer"]),
        ({"fixed_steps": -1}, ["simulation.fixed_steps", ">= 0"]),
        ({"fixed_steps": 100, "solver": "dopri8"}, ["simulation.fixed_steps", "'exprk4'"]),
    ],
)
def test_bad_settings_name_the_field(kwargs, words):
    with pytest.raises(ValueError) as info:
        fs.SolverSettings(**kwargs)
    assert all(w in str(info.value) for w in words) and "\n" not in str(info.value)


def test_equal_settings_are_one_static_argument():
    a, b = (
        fs.SolverSettings(rtol=1e-6, max_steps=1000),
        fs.SolverSettings(1e-6, 1e-9, "exprk4", 1000),
    )
    assert a == b and hash(a) == hash(b)
    assert a.replace(rtol=None) is a and a.replace(rtol=1e-7).rtol == 1e-7


def test_settings_and_keywords_give_the_same_run():
    """``settings=`` and the individual keywords are two spellings of one run; the config's
    settings are those of its [simulation] table."""
    sat = default_like(n_modes=1)
    orbit, ic = fs.Orbit(), fs.InitialConditions(angles=[0.1, 0.0, 0.0])
    kw = {"orbits": 0.05, "saves": 11}
    one = fs.simulate(sat, orbit, ic, settings=fs.SolverSettings(rtol=1e-7, solver="tsit5"), **kw)
    two = fs.simulate(sat, orbit, ic, rtol=1e-7, solver="tsit5", **kw)
    np.testing.assert_array_equal(one.pitch, two.pitch)
    assert one.settings == two.settings and one.rtol == 1e-7 and one.solver == "tsit5"
    from flexsat.config import parse_config

    cfg = parse_config({"simulation": {"rtol": 1e-9, "solver": "tsit5", "max_steps": 1234}})
    assert cfg.settings == fs.SolverSettings(1e-9, 1e-9, "tsit5", 1234)
    # One more compilation (another tolerance), to show that the config's settings run and
    # reach the solver.
    three = fs.simulate(sat, orbit, ic, settings=cfg.settings, **kw)
    assert three.settings == cfg.settings and np.all(np.isfinite(three.pitch))
    assert np.max(np.abs(three.pitch - one.pitch)) > 0  # the settings reach the solver


@pytest.mark.verify
def test_exponential_solver_gradient_matches_central_differences():
    """d q1(300 s) / d EJ through ``solver = "exprk4"`` (its linear part held constant), booms
    excited, against central differences of tight Dopri8 runs (an independent reference: the
    derivative of the solution, not of the method); the adaptive solver at rtol 1e-9 is within
    1e-5 of the derivative. One mode and 300 s: the smallest run whose derivative stands well
    above the difference's error."""
    import jax

    sat = default_like(n_modes=1, log_decrement=0.03)
    orbit = fs.Orbit()
    ic = fs.InitialConditions(angles=[0.1, 0.02, 0.05], q=np.full(4, 1e-3))
    ts = jnp.array([0.0, 300.0])
    exp = fs.SolverSettings(rtol=1e-9, atol=1e-12, solver="exprk4")
    tight = fs.SolverSettings(rtol=1e-12, atol=1e-15, max_steps=2_000_000)

    def q1(ej, settings):
        s = eqx.tree_at(lambda m: m.booms.bending_stiffness, sat, ej)
        ys, _, _ = fs.solve(s, orbit, ic, ts, settings=settings)
        return ys[-1, 7]

    # q1(EJ) oscillates (the bending phase moves with EJ): a five-point stencil, truncation
    # ~eps^4 q1^(5) ~ 1e-11 relative at eps = 5e-4 (the three-point one is off by 3e-6).
    ej, eps = 5.0, 5e-4
    f = [q1(ej + k * eps, tight) for k in (-2, -1, 1, 2)]
    fd = (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * eps)
    grad = jax.grad(q1)(ej, exp)
    assert abs(float(fd)) > 5e-6  # a derivative worth testing (measured 1.33e-5)
    # Measured |grad - fd| / |fd| = 5.0e-6 (the frozen linear part's error at rtol 1e-9).
    np.testing.assert_allclose(float(grad), float(fd), rtol=1e-5)


@pytest.mark.verify
def test_exponential_solver_under_vmap_equals_the_single_solves():
    """A Monte Carlo chunk with ``solver = "exprk4"`` (each sample's own linear part, computed
    inside the vmapped program) gives each sample's single solve."""
    from flexsat._studies._montecarlo_kernel import solve_batch, stack

    orbit = fs.Orbit()
    sats = [default_like(n_modes=1, EJ=ej) for ej in (3.0, 5.0, 9.0)]
    ics = [fs.InitialConditions(angles=[a, 0.0, 0.02]) for a in (0.05, 0.1, 0.2)]
    ts = jnp.linspace(0.0, 300.0, 7)
    settings = fs.SolverSettings(rtol=1e-7, atol=1e-9, solver="exprk4")
    ys, code, steps, _ = solve_batch(stack(sats), orbit, stack(ics), ts, settings, (False, True))
    assert (np.asarray(code) == 0).all()
    for k in range(3):
        one, _, n = fs.solve(sats[k], orbit, ics[k], ts, settings=settings)
        # vmapped and single programs round differently; far inside the tolerance
        np.testing.assert_allclose(np.asarray(ys[k]), np.asarray(one), rtol=1e-9, atol=1e-12)
        assert int(steps[k]) == int(n)


@pytest.mark.verify
def test_exponential_solver_error_ratio_and_fixed_steps():
    """The exponential solver's recorded local error ratio is the PID controller's own measure
    (every accepted adaptive step has ratio <= 1, and the largest is near 1: the controller
    steps as far as the tolerance allows), and with fixed steps the solution converges to the
    adaptive one as the steps shrink, with the ratio falling at the estimator's order."""
    from flexsat._numerics._simulate import solve_with_error_ratio

    sat = default_like(n_modes=1, log_decrement=0.05)
    orbit, ic = fs.Orbit(), fs.InitialConditions(angles=[0.1, 0.02, 0.05])
    ts = jnp.linspace(0.0, 0.25 * float(orbit.period), 26)
    tight = fs.SolverSettings(rtol=1e-12, atol=1e-15, solver="dopri8", max_steps=10**6)
    ref, _, _ = fs.solve(sat, orbit, ic, ts, settings=tight)
    adaptive = fs.SolverSettings()
    ys, result, steps, ratio = solve_with_error_ratio(sat, orbit, ic, ts, adaptive)
    assert result == diffrax.RESULTS.successful
    assert 0.3 < float(ratio) <= 1.0
    errors, ratios = [], []
    for n in (256, 512, 1024):
        ys_f, result_f, steps_f, ratio_f = solve_with_error_ratio(
            sat, orbit, ic, ts, adaptive.replace(fixed_steps=n)
        )
        assert result_f == diffrax.RESULTS.successful and int(steps_f) == n
        errors.append(float(np.max(np.abs(np.asarray(ys_f) - np.asarray(ref)))))
        ratios.append(float(ratio_f))
    # Halving the step (once the boom transient is resolved, from ~100 steps per quarter
    # orbit): the error falls ~2^4 (the method's order), the error ratio ~2^3 (the
    # estimator's).
    for a, b in zip(errors, errors[1:]):
        assert 10.0 < a / b < 30.0, errors
    for a, b in zip(ratios, ratios[1:]):
        assert 5.0 < a / b < 12.0, ratios
