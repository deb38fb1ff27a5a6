"""Stability maps (``flexsat._stability``, ``flexsat stability``) against the classical rigid-body
regions (Lagrange, DeBra-Delp) and the closed-form rigid growth rates, written out here."""

import json

import numpy as np
import pytest

import flexsat as fs
from flexsat._studies import _stability as stab
from flexsat.cli import main

N_RATE = float(fs.Orbit().mean_motion)


def _rigid_sat():
    # A hub-dominated satellite with light, short, stiff booms (bending ~110 rad/s, 1e5 n): the
    # rigid limit, the inertia ratios set through the hub (I2 = 100 kg m^2 kept).
    return fs.Satellite(
        fs.Hub(50.0, [100.0, 100.0, 100.0]), fs.Booms(1.0, 0.01, 0.0, 10.0, 0.0, [0.0, 0.5], 0.0, 1)
    )


def _classical(k1, k3):
    """Textbook conditions (Hughes sec. 9.3): pitch k1 > k3; roll-yaw k1 k3 > 0 and
    1 + 3 k1 + k1 k3 > 4 sqrt(k1 k3)."""
    return (k1 > k3) & (k1 * k3 > 0) & (1 + 3 * k1 + k1 * k3 > 4 * np.sqrt(np.abs(k1 * k3)))


def _growth(k1, k3, n):
    """Largest Re of the rigid roots: pitch s^2 + 3 n^2 (k1 - k3)/(1 - k1 k3) ... written from I."""
    i2 = 100.0
    i1, i3 = i2 * (1 - k3) / (1 - k1 * k3), i2 * (1 - k1) / (1 - k1 * k3)
    pitch = np.roots([1.0, 0.0, 3 * n**2 * (i1 - i3) / i2])
    quartic = np.roots([1.0, 0.0, n**2 * (1 + 3 * k1 + k1 * k3), 0.0, 4 * k1 * k3 * n**4])
    return max(pitch.real.max(), quartic.real.max())


def test_rigid_map_reproduces_the_classical_regions():
    # Each boundary straddled at +-0.03: pitch (k1 = k3 at 0.5 and -0.5), roll-yaw k1 k3 = 0 (both
    # axes), and the DeBra-Delp curve (at k1 = -0.1 it crosses k3 = -0.336; at k1 = -0.25,
    # k3 = -0.0490).
    k1 = np.array([-0.53, -0.25, -0.13, -0.1, -0.07, -0.04, 0.03, 0.47, 0.53])
    k3 = np.array([-0.5, -0.37, -0.31, -0.08, -0.03, -0.02, 0.01, 0.5])
    res = stab.stability_map(_rigid_sat(), fs.Orbit(), {"k1": k1, "k3": k3})
    kk1, kk3 = np.meshgrid(k1, k3, indexing="ij")
    expected = _classical(kk1, kk3)
    assert expected.sum() >= 10 and (~expected).sum() >= 10
    # Marginal (undamped) stable points: Re ~ round-off (<1e-9 n); unstable ones grow at
    # >~ 0.01 n. The tolerance 1e-6 n sits between them by three orders of magnitude each way.
    np.testing.assert_array_equal(res.stable, expected)
    assert np.all(res.max_real_part[expected] < 1e-9 * N_RATE)
    growth = np.vectorize(_growth)(kk1, kk3, N_RATE)
    np.testing.assert_allclose(
        res.max_real_part[~expected], growth[~expected], rtol=1e-6, atol=1e-9 * N_RATE
    )
    assert np.all(np.abs(res.min_damping[expected]) < 1e-8)  # undamped: zeta = 0
    assert np.all(res.min_damping[~expected] < 0)
    # Both sides of the DeBra-Delp curve at k1 = -0.1: stable above it, unstable below.
    i = list(k1).index(-0.1)
    assert res.stable[i, list(k3).index(-0.31)] and not res.stable[i, list(k3).index(-0.37)]
    # The plotted DeBra-Delp curve solves 1 + 3 k1 + k1 k3 = 4 sqrt(k1 k3).
    kb = np.array([-0.3, -0.2, -0.1, -0.05])
    kc = stab.classical_boundaries(kb)
    np.testing.assert_allclose(1 + 3 * kb + kb * kc, 4 * np.sqrt(kb * kc), rtol=1e-12)


def test_parse_grid():
    name, v = stab.parse_grid("bending_stiffness=1:100:3:log")
    assert name == "bending_stiffness"
    np.testing.assert_allclose(v, [1.0, 10.0, 100.0])
    assert stab.parse_grid("hub_inertia[0] = -1:1:5")[0] == "hub_inertia[0]"
    for bad in ["k1=0:1", "k1=1:0:5", "k1=0:1:1", "k1=a:1:3", "k1=0:1:3:log", "=0:1:3"]:
        with pytest.raises(ValueError, match="--grid"):
            stab.parse_grid(bad)


def test_stability_cli_flexible_loop(tmp_path, capsys):
    """``flexsat stability`` on the tip-sensor rate loop: stiff booms stable at every gain, soft
    booms unstable at high gain; JSON and PNG written; bad names are one-line errors."""
    cfg = tmp_path / "tip.toml"
    cfg.write_text('[booms]\nmodes = 1\n[control]\nrate_gain = 1.0\nrate_sensor = "tip"\n')
    out, png = tmp_path / "map.json", tmp_path / "map.png"
    argv = [
        str(cfg),
        "--grid",
        "bending_stiffness=2:2e4:3:log",
        "--grid",
        "control.rate_gain=0.1:4:2",
        "--out",
        str(out),
        "--plot",
        str(png),
    ]
    assert main(["stability", *argv]) == 0
    data = json.loads(out.read_text())
    stable = np.array(data["stable"])
    assert stable[-1].all()  # EJ = 2e4 N m^2: near-rigid, stable at both gains
    assert stable[0, 0] and not stable[0, 1]  # EJ = 2: stable at 0.1 N m s, unstable at 4
    assert png.stat().st_size > 1000
    capsys.readouterr()
    assert main(["stability", str(cfg), "--grid", "nonsense=0:1:2", "--grid", "k1=0:1:2"]) == 2
    assert "nonsense" in capsys.readouterr().err
    bad = ["stability", "--grid", "control.rate_gain=0:1:2", "--grid", "k1=0:1:2"]
    assert main(bad) == 2  # no [control] table in the default config
    assert "control.rate_gain" in capsys.readouterr().err
