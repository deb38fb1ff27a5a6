"""Stability maps (``flexsat._stability``, ``flexsat stability``) against the classical rigid-body
regions (Lagrange, DeBra-Delp) and the closed-form rigid growth rates, written out here."""

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import flexsat as fs
from flexsat._studies import _stability as stab
from flexsat.cli import main

N_RATE = float(fs.Orbit().mean_motion)
# The stability-map page of the documentation (these examples were the README's).
README = Path(__file__).parents[2] / "docs" / "studies" / "stability.md"


def _boom_inertia(length, boom_mass, tip_mass, r1):
    """Closed form: two straight thin booms along x3 from roots at +-r1 (uniform rod + tip mass),
    about x1 and x2; none about x3."""
    rod = boom_mass * ((r1 + length) ** 3 - r1**3) / (3 * length)
    b = 2 * (rod + tip_mass * (r1 + length) ** 2)
    return np.array([b, b, 0.0])


def _expected_status(k1, k3, j2_hub, booms):
    """0 ok, 1 singular, 2 non-physical, from I1 = I2 (1 - k3)/(1 - k1 k3),
    I3 = I2 (1 - k1)/(1 - k1 k3), J_hub = I - I_booms, and whether ``Hub`` accepts J_hub."""
    i2 = j2_hub + booms[1]
    status = np.zeros(k1.shape, int)
    for idx in np.ndindex(k1.shape):
        den = 1 - k1[idx] * k3[idx]
        if den == 0:
            status[idx] = 1
            continue
        total = np.array([i2 * (1 - k3[idx]) / den, i2, i2 * (1 - k1[idx]) / den])
        try:
            fs.Hub(1.0, total - booms)
        except ValueError:
            status[idx] = 2
    return status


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


def test_readme_rigid_map_on_the_full_square(tmp_path, capsys):
    """The README's rigid-limit example (its TOML and command, run as written but for the output
    paths) on [-1, 1]^2: masks against the closed-form hub inertia, stable points against the
    Lagrange and DeBra-Delp regions away from the boundaries, NetCDF coordinates and units."""
    text = README.read_text()
    toml = re.search(r"cat > rigid.toml <<'EOF'\n(.*?)\nEOF\n", text, re.S).group(1)
    cmd = re.search(r"^flexsat stability rigid.toml (.*) --out map.nc --plot map.png$", text, re.M)
    cfg, out = tmp_path / "rigid.toml", tmp_path / "map.nc"
    cfg.write_text(toml)
    assert main(["stability", str(cfg), *cmd.group(1).split(), "--out", str(out), "--no-plot"]) == 0
    printed = capsys.readouterr().out
    with xr.open_dataset(out) as ds:
        ds = ds.load()
    assert ds["status"].dims == ("k1", "k3")
    assert ds["k1"].attrs["units"] == "1" and ds["k3"].attrs["units"] == "1"
    k1, k3 = np.meshgrid(ds["k1"].values, ds["k3"].values, indexing="ij")
    np.testing.assert_allclose(ds["k1"].values, np.linspace(-1, 1, 41), atol=1e-15)
    # README config: 1 m booms of 10 g from r1 = 0.5 m with 50 g tips, J2 = 100 kg m^2
    status = _expected_status(k1, k3, 100.0, _boom_inertia(1.0, 0.01, 0.05, 0.5))
    np.testing.assert_array_equal(ds["status"].values, status)
    assert (status == 1).sum() == 2 and (status == 2).sum() > 80  # both corners; three edges
    masked = status != 0
    assert not ds["stable"].values[masked].any()
    assert np.isnan(ds["max_real_part"].values[masked]).all()
    assert np.isnan(ds["min_damping"].values[masked]).all()
    assert np.isfinite(ds["max_real_part"].values[~masked]).all()
    stable = ds["stable"].values.astype(bool)
    n_ok, n_st = int((~masked).sum()), int(stable.sum())
    assert (
        f"1681 points: {n_st} stable, {n_ok - n_st} unstable, {int(masked.sum())} masked "
        f"(singular: 2, non-physical hub inertia: {(status == 2).sum()})" in printed
    )
    # Away from the boundaries (0.03: under the 0.05 grid step, so only points on or next to
    # a curve drop out) the classification is the textbook one.
    with np.errstate(invalid="ignore"):
        curve = 1 + 3 * k1 + k1 * k3 - 4 * np.sqrt(k1 * k3)
    near = (np.abs(k1) < 0.03) | (np.abs(k3) < 0.03) | (np.abs(k1 - k3) < 0.03)
    near |= (k1 * k3 > 0) & (np.abs(curve) < 0.03)
    far = ~near & ~masked
    expected = _classical(k1, k3)
    np.testing.assert_array_equal(stable[far], expected[far])
    assert (expected & far & (k1 > 0)).sum() >= 100  # Lagrange
    assert (expected & far & (k1 < 0)).sum() >= 5  # DeBra-Delp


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
    out, png = tmp_path / "map.nc", tmp_path / "map.png"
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
    with xr.open_dataset(out) as ds:
        ds = ds.load()
    # coordinates named after the parameters, in their SI units, values as given
    assert ds["stable"].dims == ("bending_stiffness", "control.rate_gain")
    assert ds["bending_stiffness"].attrs["units"] == "N m^2"
    assert ds["control.rate_gain"].attrs["units"] == "N m s"
    np.testing.assert_allclose(ds["bending_stiffness"].values, [2.0, 200.0, 2e4], rtol=1e-12)
    np.testing.assert_allclose(ds["control.rate_gain"].values, [0.1, 4.0], rtol=1e-12)
    assert (ds["status"].values == 0).all()  # nothing to mask: the hub is untouched
    stable = ds["stable"].values.astype(bool)
    assert stable[-1].all()  # EJ = 2e4 N m^2: near-rigid, stable at both gains
    assert stable[0, 0] and not stable[0, 1]  # EJ = 2: stable at 0.1 N m s, unstable at 4
    assert png.stat().st_size > 1000
    capsys.readouterr()
    assert main(["stability", str(cfg), "--grid", "nonsense=0:1:2", "--grid", "k1=0:1:2"]) == 2
    assert "nonsense" in capsys.readouterr().err
    bad = ["stability", "--grid", "control.rate_gain=0:1:2", "--grid", "k1=0:1:2"]
    assert main(bad) == 2  # no [control] table in the default config
    assert "control.rate_gain" in capsys.readouterr().err


def test_readme_default_satellite_command_masks_the_non_physical_points(tmp_path, capsys):
    """The README's command on the default configuration exits 0 (no NaN reaches LAPACK) and
    reports the masked points; the JSON marks them, with null growth rates."""
    command = "flexsat stability --grid k1=-1:1:11 --grid k3=-1:1:11"
    assert command in README.read_text()
    out = tmp_path / "map.json"
    assert main([*command.split()[1:], "--out", str(out), "--no-plot"]) == 0
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    k1, k3 = np.meshgrid(*data["values"], indexing="ij")
    # default satellite: 15 m booms of 0.3 kg from r1 = 0.5 m with 5 kg tips, J2 = 12 kg m^2
    status = _expected_status(k1, k3, 12.0, _boom_inertia(15.0, 0.3, 5.0, 0.5))
    n_sing, n_phys = int((status == 1).sum()), int((status == 2).sum())
    assert n_sing == 2 and n_phys > 100
    np.testing.assert_array_equal(np.array(data["status"]), status)
    assert data["status_names"] == ["ok", "singular", "non-physical hub inertia"]
    assert data["units"]["k1"] == data["units"]["k3"] == "1"
    assert data["schema"] == "flexsat-stability-1" and data["flexsat_version"] == fs.__version__
    masked = status != 0
    assert not np.array(data["stable"])[masked].any()
    assert all(v is None for v in np.array(data["max_real_part_rad_s"], object)[masked])
    assert all(v is None for v in np.array(data["min_damping"], object)[masked])
    assert all(v is not None for v in np.array(data["max_real_part_rad_s"], object)[~masked])
    assert (
        f"121 points: {int(np.sum(data['stable']))} stable, "
        f"{int((~masked).sum()) - int(np.sum(data['stable']))} unstable, "
        f"{n_sing + n_phys} masked (singular: {n_sing}, non-physical hub inertia: {n_phys})"
        in printed
    )
    zeta = np.array(data["min_damping"], object)[~masked].astype(float)
    assert f"least-damped zeta  {zeta.min():.4g} .. {zeta.max():.4g} (valid points)" in printed


def test_stability_map_reports_points_done_when_asked():
    # 3 x 3 points in batches of 4: a line after each batch, counting to the valid points.
    lines = []
    res = stab.stability_map(
        _rigid_sat(), fs.Orbit(), {"k1": [0.3, 0.5, 0.7], "k3": [0.1, 0.2, 0.3]}, chunk=4,
        progress=lines.append,
    )  # fmt: skip
    n_valid = int(res.valid.sum())
    assert n_valid > 4
    done = [int(x.split("stability ")[1].split(" of ")[0]) for x in lines]
    assert done == list(range(4, n_valid, 4)) + [n_valid]
    assert all(f" of {n_valid} points done" in x for x in lines)


def test_progress_is_a_bar_on_a_terminal(monkeypatch):
    # progress=True on a terminal: one tqdm bar counting the valid points, not a line per batch.
    import io

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    err = Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    res = stab.stability_map(
        _rigid_sat(), fs.Orbit(), {"k1": [0.3, 0.5, 0.7], "k3": [0.1, 0.2, 0.3]}, chunk=4,
        progress=True,
    )  # fmt: skip
    n_valid = int(res.valid.sum())
    text = err.getvalue()
    assert "flexsat: stability" in text and f"{n_valid}/{n_valid}" in text, text
    assert "flexsat: stability 4 of" not in text  # no per-batch lines
    assert text.count("\n") <= 1
