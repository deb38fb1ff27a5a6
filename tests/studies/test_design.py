"""Design (flexsat.design): gradients vs finite differences, and the optimum vs a grid scan."""

import equinox as eqx
import jax
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs

# Half an orbit of an eccentric orbit from the nominal attitude at rest: the orbit forces the
# libration, and more tip mass (more inertia about the pitch and roll axes) reduces it.
ORBIT_E = fs.Orbit(semi_major_axis=7.4e6, eccentricity=0.05)
IC = fs.InitialConditions()


@eqx.filter_jit
def _constraint_jacobian(pb, x):
    return jax.jacfwd(pb.constraints)(x)


@pytest.fixture(scope="module")
def problem():
    sat = default_like(n_modes=1, log_decrement=0.03)
    return fs.design_problem(
        sat,
        ORBIT_E,
        IC,
        variables=["tip_mass"],
        objective="rms_pointing",
        orbits=0.5,
        saves=21,
        mass_budget=111.0,
        rtol=1e-8,
        atol=1e-10,
    )


def _fixed_observables():
    """A fixed run's observables (no solve), 11 saves: librating angles and tip deflections."""
    t = np.linspace(0.0, 1.0, 11)
    angles = {
        "pitch": 0.05 * np.cos(3.0 * t) + 0.01,
        "yaw": 0.02 * np.sin(2.0 * t + 0.3),
        "roll": 0.01 * np.cos(5.0 * t + 1.0),
    }
    k = np.arange(6.0).reshape(2, 3)
    tips = 0.03 * np.cos(4.0 * t[:, None, None] + k) + 0.002 * k
    return {**angles, "tip_deflection": tips}


@pytest.mark.parametrize("objective", ["rms_pointing", "peak_pointing", "tip_deflection"])
def test_objective_reductions_value_and_gradient_on_a_fixed_trajectory(objective):
    """Each objective's reduction of a run's observables (no solve: the gradient through the
    solve is tests/numerics/test_simulate.py's) is its formula (module docstring of
    flexsat._studies._design), and its gradient with respect to every observable array matches
    central differences along a direction."""
    from flexsat._studies._design import objective_of_observables

    obs = _fixed_observables()
    a2 = obs["pitch"] ** 2 + obs["yaw"] ** 2 + obs["roll"] ** 2
    expected = {
        "rms_pointing": np.sqrt(np.mean(a2)),
        "peak_pointing": np.sqrt(np.max(a2)),
        "tip_deflection": np.sqrt(np.mean(np.sum(obs["tip_deflection"] ** 2, axis=(1, 2)) / 2)),
    }[objective]

    def f(o):
        return objective_of_observables(objective, o)

    np.testing.assert_allclose(float(f(obs)), expected, rtol=1e-14)
    g = jax.grad(f)({k: jax.numpy.asarray(v) for k, v in obs.items()})
    rng = np.random.default_rng(3)
    v = {k: rng.standard_normal(x.shape) for k, x in obs.items()}
    # Smooth in the observables (the peak's save is unique): truncation ~ (h |v|)^2 relative,
    # rounding ~ 1e-16 f / h at h = 1e-6; measured |directional - fd| / |fd|: 1.0e-9 (rms,
    # tip), 6e-11 (peak).
    h = 1e-6
    plus = {k: obs[k] + h * v[k] for k in obs}
    minus = {k: obs[k] - h * v[k] for k in obs}
    fd = (float(f(plus)) - float(f(minus))) / (2 * h)
    directional = sum(float(np.sum(np.asarray(g[k]) * v[k])) for k in obs)
    assert abs(fd) > 1e-3 * expected  # a derivative worth testing
    np.testing.assert_allclose(directional, fd, rtol=5e-9)
    if objective != "tip_deflection":  # the angles' objectives do not see the tips ...
        assert not np.any(np.asarray(g["tip_deflection"]))
    else:  # ... nor the tips' the angles
        assert not any(np.any(np.asarray(g[k])) for k in ("pitch", "yaw", "roll"))


@pytest.mark.verify
def test_constraint_gradients_match_central_differences():
    sat = default_like(n_modes=1, log_decrement=0.03)
    pb = fs.design_problem(
        sat,
        fs.Orbit(),
        variables=["length", "tip_mass"],
        mass_budget=120.0,
        min_frequency_ratio=20.0,
    )
    g = eqx.filter_jit(pb.constraints)
    x0 = np.array([15.0, 5.0])
    jc = np.asarray(_constraint_jacobian(pb, x0))
    for i in range(2):
        h = 1e-4 * x0[i]
        e = np.zeros(2)
        e[i] = h
        fdc = (np.asarray(g(x0 + e)) - np.asarray(g(x0 - e))) / (2 * h)
        np.testing.assert_allclose(jc[:, i], fdc, rtol=1e-5)
    # more length or tip mass: heavier, and a lower bending frequency
    assert np.all(jc > 0)


@pytest.mark.verify
def test_design_reaches_grid_optimum_within_budget(problem):
    grid = np.arange(1.0, 8.01, 0.5)
    vals = [fs.evaluate_design(problem, [m]) for m in grid]
    feasible = [(f, m) for (f, g), m in zip(vals, grid) if np.all(g <= 0)]
    f_best, m_best = min(feasible)
    res = fs.design(problem, bounds={"tip_mass": (1.0, 8.0)}, inner_steps=10, outer_steps=5)
    (m_opt,) = res.optimum
    assert abs(m_opt - m_best) <= 0.5  # the grid's resolution
    assert res.total_mass <= 111.0 * (1 + 1e-5)  # feasible to the design tolerance
    assert res.objective_optimum <= f_best * (1 + 1e-6)
    assert res.active == ["mass_budget"]
    assert res.converged, res.message


def test_projected_gradient_sees_the_bounds():
    """At a bound the gradient in the optimizer's (logistic) space vanishes whatever the physics
    wants: the measure takes it back to the variables and zeroes only the components that push
    out through a bound the point sits on."""
    from flexsat._numerics._parameters import make_transform, parse_parameters
    from flexsat._studies._design import projected_gradient

    model = (default_like(n_modes=1), fs.Orbit(), IC)
    params = parse_parameters(["length", "tip_mass"], model)
    bounds = {"length": (5.0, 25.0), "tip_mass": (0.5, 10.0)}
    tr = make_transform(params, np.array([15.0, 5.0]), bounds)
    labs = ["length", "tip_mass"]

    def at(x, grad_x):  # the z-space gradient the optimizer would see for dL/dx = grad_x
        z = tr.to_internal(jax.numpy.asarray(x))
        dxdz = jax.jvp(tr.to_physical, (z,), (jax.numpy.ones_like(z),))[1]
        grad_z = np.asarray(grad_x) * np.asarray(dxdz)
        return projected_gradient(tr, z, grad_z, np.asarray(x), bounds, labs)

    # the corner (5 m, 0.5 kg) with the gradient pushing both lower: stationary, on both bounds
    pg, on = at([5.0 + 1e-4, 0.5 + 1e-5], [0.3, 0.2])
    assert pg == 0.0 and on == ["length >= 5", "tip_mass >= 0.5"]
    # the same point with the length gradient pointing inside: not stationary (0.3 x span 20 m)
    pg, on = at([5.0 + 1e-4, 0.5 + 1e-5], [-0.3, 0.2])
    np.testing.assert_allclose(pg, 0.3 * 20.0, rtol=1e-6)
    assert on == ["tip_mass >= 0.5"]
    # an interior point: the plain gradient, scaled by the spans
    pg, on = at([15.0, 5.0], [1e-3, -2e-3])
    np.testing.assert_allclose(pg, max(1e-3 * 20.0, 2e-3 * 9.5), rtol=1e-6)
    assert on == []


def test_design_convergence_figure_has_labels():
    """Objective and constraint violation per iteration (0: the start), labelled, the bounds
    the optimum sits on named."""
    import types

    from flexsat.plots import design_convergence_figure

    res = types.SimpleNamespace(
        history=[0.8, 0.7],
        violation_history=[0.01, 0.0],
        violation_initial=0.0,
        objective_name="rms_pointing",
        active_bounds=["length >= 5"],
    )
    fig = design_convergence_figure(res)
    ax_f, ax_g = fig.axes
    (line,) = ax_f.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), [0, 1, 2])
    np.testing.assert_array_equal(line.get_ydata(), [1.0, 0.8, 0.7])
    assert "objective" in ax_f.get_ylabel() and "rms_pointing" in ax_f.get_ylabel()
    assert "constraint violation" in ax_g.get_ylabel()
    assert ax_g.get_xlabel().startswith("outer iteration")
    assert "length >= 5" in ax_f.get_title()


@pytest.mark.verify  # ~40 s on two cores: the fixture's augmented Lagrangian compiles
def test_design_on_a_bound_says_so(problem):
    """More tip mass lowers the libration here, so with tip_mass <= 5.05 kg (the mass budget
    allows 5.2) the optimum is that bound: the result names it, and it is stationary only on
    the projected gradient."""
    res = fs.design(problem, bounds={"tip_mass": (3.0, 5.05)}, inner_steps=10, outer_steps=4)
    (m_opt,) = res.optimum
    assert m_opt > 5.0
    assert res.active_bounds == ["tip_mass <= 5.05"]
    assert "tip_mass <= 5.05" in res.active and "on bounds: tip_mass <= 5.05" in res.message
    d = res.as_dict()
    assert d["active_bounds"] == ["tip_mass <= 5.05"]
    assert d["units"]["variables"]["tip_mass"] == "kg"


def test_bad_design_input():
    sat = default_like(n_modes=1)
    with pytest.raises(ValueError, match="design.objective"):
        fs.design_problem(sat, ORBIT_E, objective="beauty")
    with pytest.raises(ValueError, match="design.variables"):
        fs.design_problem(sat, ORBIT_E, variables=["hub_mass"])
    with pytest.raises(ValueError, match="design.mass_budget"):
        fs.design_problem(sat, ORBIT_E, mass_budget=-1.0)


def test_design_table_parses_and_round_trips():
    import tomllib

    from flexsat.config import DESIGN_TOML_EXAMPLE, load_config, parse_config

    cfg = parse_config(tomllib.loads(DESIGN_TOML_EXAMPLE))
    assert cfg.design["bounds"] == {"length": [5.0, 25.0], "tip_mass": [0.5, 10.0]}
    assert cfg.design["variables"] == ["length", "tip_mass"]
    assert parse_config(tomllib.loads(cfg.to_toml())).raw == cfg.raw
    assert load_config(None).design is None and "design" not in load_config(None).raw
    for bad, text in (
        ({"design": {"colour": 1}}, "design.colour: unknown key"),
        ({"design": {"bounds": {"length": [3.0, 1.0]}}}, "design.bounds.length"),
        ({"design": {"variables": "length"}}, "design.variables"),
    ):
        with pytest.raises(ValueError, match=text):
            parse_config(bad)


def test_design_cli_bad_input(tmp_path, capsys):
    from flexsat.cli import main

    path = tmp_path / "c.toml"
    path.write_text("[booms]\nmodes = 1\n")
    assert main(["design", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexsat: error:") and "[design]" in err and "\n" not in err
    path.write_text('[design]\nobjective = "beauty"\n')
    assert main(["design", str(path)]) == 2
    assert "design.objective" in capsys.readouterr().err


@pytest.mark.verify
def test_design_reports_outer_and_inner_iterations_when_asked(problem):
    lines = []
    res = fs.design(
        problem, bounds={"tip_mass": (1.0, 8.0)}, inner_steps=2, outer_steps=1,
        progress=lines.append,
    )  # fmt: skip
    inner = [x for x in lines if " inner " in x]
    outer = [x for x in lines if " done: " in x]
    assert [x.split(":")[1].strip() for x in inner] == [
        "design outer 1/1 inner 1",
        "design outer 1/1 inner 2",
    ]
    assert len(outer) == 1 and "constraint violation" in outer[0]
    assert f"objective {res.history[0]:.6g}" in outer[0]
