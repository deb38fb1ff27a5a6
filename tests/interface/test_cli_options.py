"""The command line's study options, each checked on what it changes in the result written:
``fit --variables/--optimizer/--learning-rate/--max-steps/--stages/--sigma`` and
``stability --tol``. Tiny models (one mode, a twentieth of an orbit), in this process."""

from __future__ import annotations

import json

import numpy as np
import pytest


import flexsat as fs
from flexsat.cli import main
from flexsat.config import load_config
from flexsat.io import load_results


# One mode, 0.02 orbits, 11 saves, Tsit5 at rtol 1e-6: the cheapest compile of a fit's gradient.
TINY_TOML = """\
[booms]
modes = 1

[simulation]
orbits = 0.02
saves = 11
rtol = 1e-6
atol = 1e-8
solver = "tsit5"
"""


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    """Noise-free observations: a short run of the default (5 kg tip mass) one-mode satellite."""
    root = tmp_path_factory.mktemp("options")
    (root / "truth.toml").write_text(TINY_TOML)
    data = root / "data.nc"
    assert main(["--quiet", "simulate", str(root / "truth.toml"), "--out", str(data),
                 "--no-plot"]) == 0  # fmt: skip
    return root, data


@pytest.mark.verify
def test_fit_options_reach_the_fit(record, capsys):
    """Every option shows in the JSON: two stages (--stages) of exactly 3 Adam iterations
    (--max-steps) each; Adam's steps of 0.01 in log tip mass (--learning-rate) bound how far the
    estimate moves from the 6 kg guess; the data are pitch and roll only (--variables) with
    sigma 1e-3 rad (--sigma): n_data and the final misfit, recomputed here from the data file
    and a simulation at the estimate, say so."""
    root, data = record
    guess = root / "guess.toml"
    guess.write_text(TINY_TOML.replace("[booms]\n", "[booms]\ntip_mass = 6.0\n"))
    out = root / "fit.json"
    argv = ["--quiet", "fit", str(guess), str(data), "--params", "tip_mass",
            "--variables", "pitch,roll", "--optimizer", "adam", "--learning-rate", "0.01",
            "--max-steps", "3", "--stages", "0.5,1", "--sigma", "1e-3",
            "--out", str(out), "--no-plot"]  # fmt: skip
    assert main(argv) == 0
    res = json.loads(out.read_text())
    ds = load_results(data)
    t = ds["time"].values
    np.testing.assert_allclose(res["stage_ends_s"], [0.5 * t[-1], t[-1]], rtol=1e-12)
    assert res["iterations"] == 6 and len(res["loss_history"]) == 6
    assert res["message"] == f"max_steps = 3 reached in the stage ending at {t[-1]:g} s"
    assert not res["converged"]
    estimate = res["parameters"]["tip_mass"]["estimate"]
    assert res["parameters"]["tip_mass"]["initial"] == 6.0
    # Adam moves log(m) by at most about the learning rate per iteration, and its first step by
    # exactly that; the best point of the last stage is at most 6 steps from the guess, and at
    # least 1 (the misfit falls toward 5 kg).
    assert 6.0 * np.exp(-6 * 0.01 * 1.001) <= estimate <= 6.0 * np.exp(-0.01 * 0.999)
    assert res["n_data"] == 2 * t.size  # pitch and roll, every save
    # The misfit at the estimate over the whole record: 1/2 mean(((model - data) / sigma)^2).
    cfg = load_config(guess)
    sat = cfg.satellite
    import equinox as eqx

    at = eqx.tree_at(lambda s: s.booms.tip_mass, sat, np.asarray(estimate))
    run = fs.simulate(at, cfg.orbit, cfg.initial, orbits=cfg.orbits, saves=cfg.saves,
                      settings=cfg.settings)  # fmt: skip
    r = np.concatenate([(run.pitch - ds["pitch"].values) / 1e-3,
                        (run.roll - ds["roll"].values) / 1e-3])  # fmt: skip
    # Same solver and settings on the same times: agreement to the solver's tolerance.
    np.testing.assert_allclose(res["final_loss"], 0.5 * np.mean(r**2), rtol=1e-6)
    assert "NOT converged" in capsys.readouterr().out


@pytest.mark.verify
def test_stability_tol_decides_which_points_are_stable(tmp_path, capsys):
    """``--tol`` moves the line between stable and unstable: at the default 1e-6 the rigid
    satellite is unstable where k1 < 0; with --tol just above the smallest growth rate found
    there (in units of the orbital rate), exactly the points growing no faster are stable."""
    cfg = tmp_path / "tip.toml"
    # The tip-sensor rate loop (tests/studies/test_stability.py): soft booms at a high gain grow.
    cfg.write_text('[booms]\nmodes = 1\n[control]\nrate_gain = 1.0\nrate_sensor = "tip"\n')
    grid = ["--grid", "bending_stiffness=2:2e4:3:log", "--grid", "control.rate_gain=0.1:4:2"]

    def run(*extra):
        out = tmp_path / f"map{len(extra)}.json"
        assert main(["--quiet", "stability", str(cfg), *grid, "--out", str(out), "--no-plot",
                     *extra]) == 0  # fmt: skip
        return json.loads(out.read_text())

    default = run()
    n = default["orbital_rate_rad_s"]
    growth = np.array(default["max_real_part_rad_s"], float)
    stable = np.array(default["stable"])
    assert default["tol"] == 1e-6
    np.testing.assert_array_equal(stable, growth <= 1e-6 * n)
    assert stable.any() and not stable.all()
    unstable_rates = np.sort(growth[~stable])
    tol = float(unstable_rates[0] / n * 1.001)
    assert len(unstable_rates) == 1 or unstable_rates[1] > tol * n  # one point changes side
    loose = run("--tol", f"{tol!r}")
    assert loose["tol"] == tol
    np.testing.assert_array_equal(loose["max_real_part_rad_s"], default["max_real_part_rad_s"])
    np.testing.assert_array_equal(np.array(loose["stable"]), growth <= tol * n)
    assert np.sum(loose["stable"]) == np.sum(stable) + 1
    assert f"(stable: max Re(lambda) <= {tol:g} n)" in capsys.readouterr().out
