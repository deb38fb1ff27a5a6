"""Identification (flexsat.fit): the misfit's reduction vs finite differences, recovery from
synthetic data, bad input. The synthetic record excites the booms with an initial antisymmetric
(S-shaped) in-plane modal displacement, which couples into pitch: without it the decrement and EJ
would leave no trace in the attitude data."""

import diffrax
import jax
import numpy as np
import pytest
import xarray as xr
from helpers import default_like

import flexsat as fs

ORBIT_C = fs.Orbit()
IC = fs.InitialConditions(angles=[0.02, 0.01, 0.0], q=[0.2, 0.05, 0.2, 0.0])


def _synthetic(sat, orbit, ic, times, rng, noise=0.01):
    ys, result, _ = fs.solve(sat, orbit, ic, times)
    assert result == diffrax.RESULTS.successful
    obs = fs.observables(fs.coefficients(sat), ys)
    p = np.asarray(obs["pitch"])
    sig = noise * np.sqrt(np.mean(p**2))
    return {"pitch": p + sig * rng.standard_normal(p.shape)}, sig


@pytest.fixture(scope="module")
def short_data():
    rng = np.random.default_rng(1)
    times = np.sort(rng.uniform(0.0, 60.0, 40))
    sat = default_like(n_modes=1, log_decrement=0.03)
    data, sig = _synthetic(sat, ORBIT_C, IC, times, rng)
    return fs.observations(times, data, sigma={"pitch": sig})


def test_misfit_reduction_value_and_gradient_on_a_fixed_trajectory(short_data):
    """The misfit's reduction of predicted observables (no solve: its gradient through the
    solve is tests/numerics/test_simulate.py's): L = sum(((pred - data) / sigma)^2) / (2 m)
    over the m data up to t_end, and its gradient with respect to the prediction matches
    central differences, over the whole record and over a window."""
    from flexsat._studies._fit import loss_of_residuals, residuals_of_observables

    data = np.asarray(short_data.values["pitch"])
    times = np.asarray(short_data.times)
    sig = 1.0 / float(short_data.weights["pitch"][0])
    # A fixed prediction off the data by a few sigma, and a direction to differentiate along.
    pred = data + 3 * sig * np.sin(times / 7.0)
    v = np.cos(times / 5.0)

    def loss(p, t_end):
        r = residuals_of_observables({"pitch": p}, short_data, t_end)
        return loss_of_residuals(r, short_data, t_end)

    for t_end in (times[-1], times[20]):
        inwin = times <= t_end
        expected = 0.5 * np.mean(((pred - data)[inwin] / sig) ** 2)
        np.testing.assert_allclose(float(loss(jax.numpy.asarray(pred), t_end)), expected,
                                   rtol=1e-12)  # fmt: skip
        g = np.asarray(jax.grad(loss)(jax.numpy.asarray(pred), t_end))
        assert np.all(g[~inwin] == 0.0)  # the data after the window do not count
        # L is quadratic in the prediction: the central difference is exact but for rounding
        # (~1e-16 L / h, measured 7e-10 relative at h = 1e-6 sigma).
        h = 1e-6 * sig
        fd = (float(loss(pred + h * v, t_end)) - float(loss(pred - h * v, t_end))) / (2 * h)
        assert abs(fd) > 0.1 / sig  # a derivative worth testing (measured 0.8 / sigma)
        np.testing.assert_allclose(float(g @ v), fd, rtol=3e-9)


@pytest.mark.verify
def test_fit_recovers_decrement_and_stiffness():
    # Truth: decrement 0.03, EJ 5 N m^2; 1 % noise on pitch; start 2x wrong for both.
    rng = np.random.default_rng(0)
    times = np.sort(rng.uniform(0.0, 200.0, 200))
    true = default_like(n_modes=1, log_decrement=0.03, EJ=5.0)
    ic = fs.InitialConditions(angles=[0.02, 0.0, 0.0], q=[0.2, 0.0, 0.2, 0.0])
    data, sig = _synthetic(true, ORBIT_C, ic, times, rng)
    obs = fs.observations(times, data, sigma={"pitch": sig})
    guess = default_like(n_modes=1, log_decrement=0.06, EJ=10.0)
    res = fs.fit(
        guess,
        ORBIT_C,
        ic,
        obs,
        "log_decrement,bending_stiffness",
        stages=(0.07, 0.2, 0.5, 1.0),
        max_steps=60,
    )
    assert res.converged, res.message
    delta, ej = res.estimate
    assert abs(delta - 0.03) <= 0.05 * 0.03
    assert abs(ej - 5.0) <= 0.01 * 5.0
    assert np.all(np.abs(res.estimate - [0.03, 5.0]) <= 3 * res.standard_error)
    assert np.all(res.standard_error > 0)
    assert res.loss_history[0] > 10 * res.loss_history[-1]
    np.testing.assert_allclose(res.initial, [0.06, 10.0])


@pytest.mark.verify
def test_fit_adam_with_bounds_not_converged_returns_best(short_data):
    guess = default_like(n_modes=1, log_decrement=0.03, EJ=5.5)
    with pytest.warns(UserWarning, match="did not converge"):
        res = fs.fit(
            guess,
            ORBIT_C,
            IC,
            short_data,
            ["bending_stiffness"],
            optimizer="adam",
            learning_rate=0.02,
            max_steps=4,
            bounds={"bending_stiffness": (5.2, 6.0)},
            rtol=1e-8,
            atol=1e-10,
        )
    assert not res.converged
    assert 5.2 <= res.estimate[0] <= 6.0
    assert len(res.loss_history) == 4
    assert res.estimate[0] < 5.5
    # The best point is returned: the misfit recomputed at the estimate (a separate evaluation,
    # and the residual form of final_loss a third) is the lowest in the history and below the
    # misfit at the guess, which is the history's first entry.
    kw = {"rtol": 1e-8, "atol": 1e-10}
    at_guess = float(fs.misfit(guess, ORBIT_C, IC, short_data, ["bending_stiffness"], **kw))
    at_best = float(fs.misfit(*res.model, short_data, ["bending_stiffness"], **kw))
    np.testing.assert_allclose(res.loss_history[0], at_guess, rtol=1e-10)
    # The misfit is the reduction of the model's predicted observables (the reduction's
    # gradient: the test above; the solve's: tests/numerics/test_simulate.py).
    from flexsat._studies._fit import (
        FIT_SETTINGS,
        loss_of_residuals,
        predicted_observables,
        residuals_of_observables,
    )

    t_end = short_data.times[-1]
    pred = predicted_observables(res.model, short_data.times, FIT_SETTINGS.replace(**kw))
    r = residuals_of_observables(pred, short_data, t_end)
    np.testing.assert_allclose(float(loss_of_residuals(r, short_data, t_end)), at_best,
                               rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(at_best, min(res.loss_history), rtol=1e-10)
    np.testing.assert_allclose(res.final_loss, at_best, rtol=1e-8)
    assert at_best < 0.99 * at_guess


def _ds(times, **vars_):
    return xr.Dataset(
        {k: ("time", np.asarray(v)) for k, v in vars_.items()}, coords={"time": times}
    )


def test_bad_input_one_line_errors(short_data):
    sat = default_like(n_modes=1, log_decrement=0.03)
    with pytest.raises(ValueError, match="unknown parameter 'stiffness'") as e:
        fs.fit(sat, ORBIT_C, IC, short_data, "stiffness")
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match=r"log_decrement\[3\].*not in the model"):
        fs.fit(sat, ORBIT_C, IC, short_data, "log_decrement[3]")
    with pytest.raises(ValueError, match="no usable variables"):
        fs.observations_from_dataset(_ds([0.0, 1.0], jacobi=[1.0, 2.0]))
    with pytest.raises(ValueError, match="no usable variables"):
        fs.observations_from_dataset(_ds([0.0, 1.0], pitch=[np.nan, np.nan]))
    with pytest.raises(ValueError, match="strictly increasing"):
        fs.observations([0.0, 2.0, 1.0], {"pitch": [0.0, 0.1, 0.2]})
    with pytest.raises(ValueError, match="stages"):
        fs.fit(sat, ORBIT_C, IC, short_data, "tip_mass", stages=(0.5,))
    with pytest.raises(ValueError, match="bounds"):
        fs.fit(sat, ORBIT_C, IC, short_data, "tip_mass", bounds={"length": (1, 2)})
    undamped = default_like(n_modes=1, log_decrement=0.0)
    with pytest.raises(ValueError, match="log space"):
        fs.fit(undamped, ORBIT_C, IC, short_data, "log_decrement")


def test_fit_cli_bad_input(tmp_path, capsys):
    from flexsat.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text("[booms]\nmodes = 1\n")
    data = tmp_path / "d.nc"
    _ds([0.0, 1.0, 2.0], jacobi=[1.0, 2.0, 3.0]).to_netcdf(data, engine="h5netcdf")
    assert main(["fit", str(cfg), str(data), "--params", "bending_stiffness"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no usable variables" in err and "\n" not in err
    _ds([0.0, 2.0, 1.0], pitch=[0.0, 0.1, 0.2]).to_netcdf(data, engine="h5netcdf", mode="w")
    assert main(["fit", str(cfg), str(data), "--params", "bending_stiffness"]) == 2
    assert "strictly increasing" in capsys.readouterr().err
    _ds([0.0, 1.0, 2.0], pitch=[0.0, 0.1, 0.2]).to_netcdf(data, engine="h5netcdf", mode="w")
    assert main(["fit", str(cfg), str(data), "--params", "stiffness"]) == 2
    assert "unknown parameter" in capsys.readouterr().err


def test_fit_reports_each_iteration_when_asked(short_data):
    # progress=callable: one line per iteration with the loss the history records; the
    # library's default prints nothing. The problem of the test above (its compiled step is
    # reused), two iterations.
    lines = []
    guess = default_like(n_modes=1, log_decrement=0.03, EJ=5.5)
    with pytest.warns(UserWarning, match="did not converge"):
        res = fs.fit(
            guess, ORBIT_C, IC, short_data, ["bending_stiffness"], optimizer="adam",
            learning_rate=0.02, max_steps=2, bounds={"bending_stiffness": (5.2, 6.0)},
            rtol=1e-8, atol=1e-10, progress=lines.append,
        )  # fmt: skip
    # Around the iterations: the compilation before them, the stage's end and the standard
    # errors after them (tests/interface/test_practitioner_output.py checks the bar).
    assert lines[0] == "flexsat: fit: compiling ..."
    assert lines[-1].startswith("flexsat: fit: standard errors")
    iterations = [x for x in lines if " iteration " in x]
    assert len(iterations) == res.iterations == 2
    for k, (line, loss) in enumerate(zip(iterations, res.loss_history), start=1):
        assert line.startswith(f"flexsat: fit stage 1/1 iteration {k}: loss {loss:.6g}, ")
        assert "max |grad|" in line


def test_fit_bar_waits_out_the_compilation_and_ends_full_when_converged_early(
    short_data, monkeypatch, capsys
):
    # progress=True on a terminal: the bar says "compiling" until the first iteration is done,
    # goes to 100% when the fit converges early (a tolerance met at once, iteration 1 of 10),
    # and names the standard errors computed after the iterations. The problem of the test
    # above (its compiled step and Jacobian are reused).
    from flexsat._numerics import _progress

    monkeypatch.setattr(_progress, "stderr_is_terminal", lambda: True)
    guess = default_like(n_modes=1, log_decrement=0.03, EJ=5.5)
    res = fs.fit(
        guess, ORBIT_C, IC, short_data, ["bending_stiffness"], optimizer="adam",
        learning_rate=0.02, max_steps=10, bounds={"bending_stiffness": (5.2, 6.0)},
        gtol=1e30, rtol=1e-8, atol=1e-10, progress=True,
    )  # fmt: skip
    assert res.converged and res.iterations == 1
    shown = capsys.readouterr().err
    assert "flexsat: fit (compiling)" in shown.split("first step (compilation included)")[0]
    assert "flexsat: fit (standard errors: the Jacobian of the residuals at the estimate)" in shown
    last = shown.rstrip().rsplit("\r", 1)[-1]
    assert "100%" in last and "10/10" in last, last
