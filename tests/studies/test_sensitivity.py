"""Sensitivities (flexsat.sensitivity): finite differences and the signs of known physics."""

import json

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs

ORBIT = fs.Orbit()


@pytest.fixture(scope="module")
def sens():
    # A swept boom (mount angle 0.1 rad) so that the equilibrium tip deflection is not zero.
    # Every physical parameter, 201 saves: the same compiled program as the CLI test below.
    sat = default_like(n_modes=1, log_decrement=0.03, mount_angle=0.1)
    return sat, fs.sensitivity(sat, ORBIT, outputs="frequencies,tip_deflection", saves=201)


COLS = {"bending_stiffness": 7, "tip_mass": 6, "mount_angle": 8}


@pytest.mark.verify
def test_frequencies_match_modes(sens):
    sat, s = sens
    m = fs.modes(sat, ORBIT)
    np.testing.assert_allclose(s.values[:7], m.frequencies_rad_s, rtol=1e-10)
    assert m.labels[3].endswith("bending")


def test_first_bending_frequency_physics(sens):
    _, s = sens
    rows = {lab: (n, raw) for lab, n, raw in s.ranked(3)}  # position 3: frequency[4]
    # rises with EJ; for a cantilever with a tip mass omega ~ sqrt(EJ / (m2 L^3)): exponents
    # 1/2, -1/2 (less the boom's own mass share) and -3/2; the gravity-gradient stiffening
    # lowers the EJ exponent slightly below 1/2.
    assert 0.45 < rows["bending_stiffness"][0] < 0.5
    assert -0.5 < rows["tip_mass"][0] < -0.4
    assert -1.55 < rows["length"][0] < -1.4
    assert rows["bending_stiffness"][1] > 0 and rows["tip_mass"][1] < 0


def test_sensitivity_matches_central_differences(sens):
    sat, s = sens
    assert [s.parameter_labels[c] for c in COLS.values()] == list(COLS)

    @eqx.filter_jit
    def out(x):
        sp = eqx.tree_at(
            lambda t: (t.booms.bending_stiffness, t.booms.tip_mass, t.booms.mount_angle),
            sat,
            (x[0], x[1], x[2]),
        )
        f = fs.natural_frequencies(sp, ORBIT)
        tip = fs.equilibrium(sp, ORBIT).tip_deflection[0]
        return jnp.concatenate([f, tip])

    x0 = np.array([5.0, 5.0, 0.1])
    for j, col in enumerate(COLS.values()):
        h = 1e-4 * x0[j]
        e = np.zeros(3)
        e[j] = h
        fd = np.asarray(out(x0 + e) - out(x0 - e)) / (2 * h)
        raw = s.jacobian[:, col]
        scale = np.abs(fd).max()
        # relative to the column's largest entry: entries that vanish by symmetry are ~0 in both
        assert np.max(np.abs(raw - fd)) <= 1e-5 * scale, (j, raw, fd)
        assert scale > 0
    # normalized = raw * p / y
    np.testing.assert_allclose(s.normalized[3, 7], s.jacobian[3, 7] * 5.0 / s.values[3])


def test_frequencies_are_numbered_as_the_modes_table(sens):
    """frequency[k] is the mode numbered k in the ``modes`` table (from 1), named by its label;
    out-of-range k is an error naming the range; "frequency[k]" strings warn of the change."""
    sat, s = sens
    m = fs.modes(sat, ORBIT)
    assert s.output_labels[:7] == [f"frequency[{k}]" for k in range(1, 8)]
    for k in range(1, 8):
        i = s.index(f"frequency[{k}]")
        np.testing.assert_allclose(s.values[i], m.frequencies_rad_s[k - 1], rtol=1e-10)
        assert s.name(f"frequency[{k}]") == f"frequency[{k}] ({m.labels[k - 1]})"
        assert s.index(f"frequency[{k}] ({m.labels[k - 1]})") == i  # the full name is accepted
    assert s.index(3) == 3  # an int stays a 0-based position
    for bad in ("frequency[0]", "frequency[8]"):
        with pytest.raises(ValueError, match=r"frequency\[1\] \.\. frequency\[7\]"):
            s.index(bad)
    from flexsat._studies import _sensitivity

    _sensitivity._WARNED_NUMBERING.clear()
    with pytest.warns(FutureWarning, match="numbered from 1"):
        rows = s.ranked("frequency[4]")
    assert [r[0] for r in rows] == [r[0] for r in s.ranked(3)]


def test_sensitivity_units(sens):
    """Units per output and parameter; the raw Jacobian's are their ratio; normalized is 1."""
    _, s = sens
    units = s.as_dict()["units"]
    assert units["outputs"]["frequency[1]"] == "rad/s"
    assert units["outputs"]["tip_deflection[x1]"] == "m"
    assert units["parameters"]["bending_stiffness"] == "N m^2"
    assert units["parameters"]["hub_inertia[1]"] == "kg m^2"
    i, j = s.index("frequency[4]"), s.parameter_labels.index("bending_stiffness")
    assert units["jacobian"][i][j] == "rad/s/(N m^2)"
    i, j = s.index("tip_deflection[x1]"), s.parameter_labels.index("length")
    assert units["jacobian"][i][j] == "1"  # m / m
    assert units["normalized"] == "1"


def test_unknown_names():
    sat = default_like(n_modes=1)
    with pytest.raises(ValueError, match="unknown output"):
        fs.sensitivity(sat, ORBIT, outputs="speed")
    with pytest.raises(ValueError, match="unknown parameter"):
        fs.sensitivity(sat, ORBIT, params=["colour"])


def test_sensitivity_cli(tmp_path, capsys):
    from flexsat.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text("[booms]\nmodes = 1\n")
    png = tmp_path / "s.png"
    argv = ["sensitivity", str(cfg), "--outputs", "frequencies,tip_deflection", "--plot", str(png)]
    assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    # the default: the first bending mode, named as in the modes table (numbered from 1)
    assert out[0].startswith("frequency[4] (") and "bending" in out[0].split("=")[0]
    assert "rad/s" in out[0]
    ranked = [line.split()[0] for line in out[2:] if line.strip() and not line.startswith("plot")]
    assert len(ranked) == 14
    assert ranked[0] == "length"  # omega ~ L^-3/2 dominates
    assert png.stat().st_size > 0
    assert main([*argv, "--rank", "frequency[8]", "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexsat: error: --rank") and "frequency[1] .. frequency[7]" in err
    assert main([*argv, "--rank", "frequency[2]", "--json", "--no-plot"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["schema"] == "flexsat-sensitivity-1" and doc["flexsat_version"] == fs.__version__
    assert doc["ranked_by"] == "frequency[2]" and doc["units"]["normalized"] == "1"
    assert doc["output_names"][1].startswith("frequency[2] (")
    assert main(["sensitivity", str(cfg), "--outputs", "speed"]) == 2
    assert "unknown output" in capsys.readouterr().err


def test_sensitivity_reports_its_block_when_asked():
    lines = []
    sat = default_like(n_modes=1, log_decrement=0.03, mount_angle=0.1)
    fs.sensitivity(sat, ORBIT, outputs="tip_deflection", params=["tip_mass"], progress=lines.append)
    assert len(lines) == 2
    assert "3 outputs (tip_deflection) in 1 parameters (tip_mass)" in lines[0]
    assert "Jacobian done" in lines[1]
